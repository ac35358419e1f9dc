//! The binary as a user meets it: datasets on disk, determinism, resume, and bad input.

use std::path::Path;
use std::process::{Command, Output};

use crate::common::{sgdor, stderr, tree};

fn generate(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["generate", "--scenes", "4", "--seed", "7", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    sgdor(&args)
}

#[test]
fn same_seed_gives_identical_bytes_whatever_the_threads() {
    let t = tempfile::tempdir().unwrap();
    let (a, b, c) = (t.path().join("a"), t.path().join("b"), t.path().join("c"));
    assert!(generate(&a, &[]).status.success());
    let o = Command::new(env!("CARGO_BIN_EXE_sgdor"))
        .args(["--threads", "1", "generate", "--scenes", "4", "--seed", "7", "--out", b.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let ta = tree(&a);
    assert_eq!(ta.len(), 2 + 4 * 4, "{:?}", ta.iter().map(|x| &x.0).collect::<Vec<_>>());
    assert!(ta == tree(&b), "thread count changed the bytes");
    let o = sgdor(&["generate", "--scenes", "4", "--seed", "8", "--out", c.to_str().unwrap()]);
    assert!(o.status.success());
    let tc = tree(&c);
    for ((pa, ba), (pc, bc)) in ta.iter().zip(&tc) {
        assert_eq!(pa, pc);
        if pa.extension().is_some_and(|e| e == "ply") {
            assert_ne!(ba, bc, "{} identical across seeds", pa.display());
        }
    }
}

#[test]
fn resume_fills_in_missing_scenes_with_the_same_bytes() {
    let t = tempfile::tempdir().unwrap();
    let (full, part) = (t.path().join("full"), t.path().join("part"));
    assert!(generate(&full, &[]).status.success());
    assert!(generate(&part, &[]).status.success());
    // Simulate a kill: one scene never started, one got its PLYs but not scene.json.
    std::fs::remove_dir_all(part.join("scenes/00001")).unwrap();
    std::fs::remove_file(part.join("scenes/00003/scene.json")).unwrap();
    std::fs::write(part.join("scenes/00003/cloud.ply"), b"ply\ntruncated").unwrap();
    let o = generate(&part, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("generated 2 scenes (2 already complete, 1 damaged or unfinished remade)"),
        "{}",
        stderr(&o)
    );
    assert!(tree(&full) == tree(&part), "resumed dataset differs from a clean run");
    // Resuming with other settings is refused.
    let o = sgdor(&["generate", "--scenes", "4", "--seed", "9", "--out", part.to_str().unwrap(), "--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("manifest.json"));
}

#[test]
fn non_empty_folder_needs_force() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join("d");
    assert!(generate(&d, &[]).status.success());
    let o = generate(&d, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not empty"));
    let o = sgdor(&["generate", "--scenes", "2", "--seed", "7", "--out", d.to_str().unwrap(), "--force"]);
    assert!(o.status.success());
    assert_eq!(std::fs::read_dir(d.join("scenes")).unwrap().count(), 2, "stale scenes left after --force");
}

#[test]
fn bad_input_is_one_line_exit_2_and_writes_nothing() {
    let t = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &[&str])] = &[
        ("unknown.toml", "[plant.stem]\nhieght = [0.6, 1.0]\n", &["unknown.toml", "hieght"]),
        ("negative.toml", "[plant.row]\nposition_jitter = -0.01\n", &["negative.toml", "plant.row.position_jitter"]),
        ("nan.toml", "[plant.fruit]\nwidth = [nan, 0.09]\n", &["nan.toml", "plant.fruit.width"]),
        (
            "minmax.toml",
            "[plant.leaf]\nblade_length = [0.2, 0.1]\n",
            &["minmax.toml", "plant.leaf.blade_length", "min"],
        ),
        ("type.toml", "[cloud]\nvoxel_size = \"4mm\"\n", &["type.toml", "voxel_size"]),
        ("section.toml", "[plants]\nx = 1\n", &["section.toml", "plants"]),
    ];
    for (name, text, needles) in cases {
        let cfg = t.path().join(name);
        std::fs::write(&cfg, text).unwrap();
        let out = t.path().join(format!("out-{name}"));
        let o =
            sgdor(&["generate", "--scenes", "2", "--out", out.to_str().unwrap(), "--config", cfg.to_str().unwrap()]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{name}: not one line: {e}");
        for n in *needles {
            assert!(e.contains(n), "{name}: {e:?} lacks {n:?}");
        }
        assert!(!out.exists(), "{name}: output written despite the error");
    }
    // --scenes 0
    let out = t.path().join("zero");
    let o = sgdor(&["generate", "--scenes", "0", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--scenes"));
    assert!(!out.exists());
    // An unwritable folder: a path below a regular file (root can write anywhere else).
    let file = t.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let o = sgdor(&["generate", "--scenes", "1", "--out", file.join("ds").to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("a-file") && e.trim_end().lines().count() == 1, "{e}");
    // A missing config file.
    let o = sgdor(&[
        "generate",
        "--scenes",
        "1",
        "--out",
        t.path().join("m").to_str().unwrap(),
        "--config",
        "/no/such.toml",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/no/such.toml"));
}

#[test]
fn scene_folder_reads_back_and_bad_folders_are_named() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join("d");
    assert!(generate(&d, &[]).status.success());
    let scene_dir = d.join("scenes/00002");
    let loaded = sgdor::dataset::load_scene(&scene_dir).unwrap();
    // Rebuilt meshes and cloud re-serialise to the bytes on disk.
    let meshes = sgdor::dataset::scene_file::scene_meshes(&loaded.scene);
    assert_eq!(
        sgdor::cloud::ply::meshes_to_ply_bytes(&meshes).unwrap(),
        std::fs::read(scene_dir.join("meshes.ply")).unwrap()
    );
    assert_eq!(
        sgdor::cloud::ply::cloud_to_ply_bytes(&loaded.cloud).unwrap(),
        std::fs::read(scene_dir.join("cloud.ply")).unwrap()
    );
    // The regenerated scene equals the loaded one.
    let manifest: sgdor::dataset::Manifest =
        serde_json::from_slice(&std::fs::read(d.join("manifest.json")).unwrap()).unwrap();
    let regenerated = sgdor::plant::generate_scene(&manifest.config.plant, manifest.scene_seed(2));
    assert_eq!(regenerated.organs.len(), loaded.scene.organs.len());
    assert!(
        regenerated
            .organs
            .iter()
            .zip(&loaded.scene.organs)
            .all(|(a, b)| a.mesh == b.mesh && a.class == b.class && a.parent == b.parent)
    );

    // show renders a PNG.
    let png = t.path().join("s.png");
    let o =
        sgdor(&["show", scene_dir.to_str().unwrap(), "--out", png.to_str().unwrap(), "--view", "top", "--size", "300"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");

    // Truncated PLY and missing file: one line naming the file.
    let bytes = std::fs::read(scene_dir.join("cloud.ply")).unwrap();
    std::fs::write(scene_dir.join("cloud.ply"), &bytes[..bytes.len() / 2]).unwrap();
    let o = sgdor(&["show", scene_dir.to_str().unwrap(), "--out", t.path().join("x.png").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cloud.ply") && stderr(&o).trim_end().lines().count() == 1, "{}", stderr(&o));
    assert!(!t.path().join("x.png").exists());
    std::fs::remove_file(scene_dir.join("meshes.ply")).unwrap();
    let o = sgdor(&["show", scene_dir.to_str().unwrap(), "--out", t.path().join("x.png").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("meshes.ply"), "{}", stderr(&o));
}

#[test]
fn fixed_value_flags_list_their_values_and_usage_errors_are_one_line() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("x");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (&["label", "ds", "--variant", "zbuff"], &["--variant", "zbuf, ortho_j0, ortho_j1, persp_j0, persp_j1"]),
        (&["eval", "ds", "--ranker", "random", "--split", "test", "--out", o], &["--split", "val, train, all"]),
        (&["report", "sw", "--table", "5", "--out", o], &["--table", "2, 3, 4"]),
        (&["push", "ds", "--ranker", "random", "--out", o, "--leaf-model", "jelly"], &["--leaf-model", "chain, soft"]),
        (&["compare-backends", "ds", "--ranker", "random", "--out", o, "--model", "x"], &["rapier-chain, rapier-soft"]),
        (&["generate", "--scenes", "2"], &["--out"]),
        (&["generate", "--scenes", "2", "--out", o, "--force", "--resume"], &["--force", "--resume"]),
        (&["generate", "--scenes", "two", "--out", o], &["--scenes", "two"]),
        (&["sweep", "s.toml", "--shard", "1of2"], &["--shard", "I/N"]),
        (&["no-such-command"], &["no-such-command"]),
    ];
    for (args, needles) in cases {
        let r = sgdor(args);
        let e = stderr(&r);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.starts_with("error: ") && e.trim_end().lines().count() == 1, "{args:?}: not one line: {e}");
        for n in *needles {
            assert!(e.contains(n), "{args:?}: {e:?} lacks {n:?}");
        }
        assert!(!out.exists(), "{args:?} wrote output");
    }
    // --help lists the values (help goes to stdout with status 0).
    let r = sgdor(&["push", "--help"]);
    assert!(r.status.success());
    let help = String::from_utf8_lossy(&r.stdout);
    for v in ["[possible values: rapier, mujoco]", "[possible values: chain, soft]", "[possible values: mocap, driven]"]
    {
        assert!(help.contains(v), "push --help lacks {v}: {help}");
    }
}
