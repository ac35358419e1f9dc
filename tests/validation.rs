//! What bad values and file contents get (issue 14, kinds 5–7): runaway quantities are refused
//! before any work, files read back are checked (labels, parents, PLY counts, URDF origins,
//! split entries, ranking rows), and every error is one line naming the file and field.

use serde_json::Value;
use std::path::{Path, PathBuf};

use crate::common::{dataset, sgdor};

/// Copies the dataset folder `src` to `dst` (two levels: manifest and scene folders).
fn copy_dataset(src: &Path, dst: &Path) {
    for entry in walk(src) {
        let rel = entry.strip_prefix(src).unwrap();
        let to = dst.join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(&entry, &to).unwrap();
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}

fn read_json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

fn write_json(p: &Path, v: &Value) {
    std::fs::write(p, serde_json::to_vec_pretty(v).unwrap()).unwrap();
}

/// Runs `sgdor ARGS`, asserting exit 2 and one `error:` line that contains every needle.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let o = sgdor(args);
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    assert!(e.starts_with("error: "), "{args:?}: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: multi-line: {e}");
    for n in needles {
        assert!(e.contains(n), "{args:?}: `{n}` missing in {e}");
    }
    e
}

/// `sgdor eval DIR --ranker R --split all --out OUT`, refused with the needles; nothing written.
fn eval_refused(ds: &Path, ranker: &str, needles: &[&str]) {
    let out = ds.join("eval-out.csv");
    refused(
        &["eval", ds.to_str().unwrap(), "--ranker", ranker, "--split", "all", "--out", out.to_str().unwrap()],
        needles,
    );
    assert!(!out.exists(), "output written after an error");
}

/// A fresh copy of the shared dataset in `root/name`, edited by `edit(copy)`. The copy's
/// manifest is made a format-1 one (no file records), so what reads it meets the edited
/// contents rather than the size check that would refuse any edited file first.
fn edited(base: &Path, root: &Path, name: &str, edit: impl FnOnce(&Path)) -> PathBuf {
    let ds = root.join(name);
    copy_dataset(base, &ds);
    let mp = ds.join("manifest.json");
    let mut m = read_json(&mp);
    m["format"] = Value::from(sgdor::dataset::manifest::MANIFEST_FORMAT_V1);
    m.as_object_mut().unwrap().remove("scene_files");
    write_json(&mp, &m);
    edit(&ds);
    ds
}

#[test]
fn runaway_quantities_are_refused_before_any_work() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    let o = out.to_str().unwrap();
    refused(&["generate", "--scenes", "4000000000", "--out", o], &["--scenes", "1000000"]);
    refused(&["generate", "--scenes", "400000", "--out", o], &["--allow-large", "400000"]);
    let cfg = t.path().join("fine.toml");
    std::fs::write(&cfg, "[cloud]\nvoxel_size = 1e-9\n").unwrap();
    refused(&["generate", "--scenes", "2", "--out", o, "--config", cfg.to_str().unwrap()], &["cloud.voxel_size"]);
    std::fs::write(&cfg, "[plant.placement]\nmax_attempts = 4000000000\n").unwrap();
    refused(&["generate", "--scenes", "2", "--out", o, "--config", cfg.to_str().unwrap()], &["max_attempts"]);
    // A finer voxel costs its square: 500 scenes at 0.5 mm are 32,000 default scenes.
    std::fs::write(&cfg, "[cloud]\nvoxel_size = 0.0005\n").unwrap();
    refused(&["generate", "--scenes", "500", "--out", o, "--config", cfg.to_str().unwrap()], &["--allow-large"]);
    assert!(!out.exists(), "refused runs wrote {}", out.display());

    let base = "name = \"t\"\nseed = 1\nrankers = [\"random\"]\n";
    for (extra, needles) in [
        ("[push]\nspeed = 1e-9\n", &["push.speed"][..]),
        ("[push]\nhold = 1e9\n", &["push.hold"]),
        ("[push]\ndistance = 5.0\n", &["push.distance"]),
        ("seeds = 4000000000\n", &["seeds"]),
        ("scenes = 4000000000\n", &["scenes"]),
        (
            "[sweep]\n\"push.min_union\" = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]\n\"push.queries_per_scene\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n\"scenes\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n\"val_fraction\" = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]\n\"push.hold\" = [0.1, 0.2]\n",
            &["cells"],
        ),
        ("scenes = 30000\n", &["--allow-large"]),
    ] {
        // `seeds`/`scenes` lines must come before any table: put them first.
        let text = if extra.starts_with('[') { format!("{base}{extra}") } else { format!("{extra}{base}") };
        let p = t.path().join("s.toml");
        std::fs::write(&p, text).unwrap();
        let so = t.path().join("sweep-out");
        refused(&["sweep", p.to_str().unwrap(), "--out", so.to_str().unwrap()], needles);
        assert!(!so.exists(), "{extra}: sweep wrote output");
    }
}

#[test]
fn a_hand_edited_manifest_is_checked_like_fresh_settings() {
    let t = tempfile::tempdir().unwrap();
    let base = dataset(t.path(), 3, 4);
    type Edit = fn(&mut Value);
    let edits: [(&str, Edit, &str); 4] = [
        ("voxel", |m| m["config"]["cloud"]["voxel_size"] = 1e-9.into(), "config.cloud.voxel_size"),
        ("dup", |m| m["split"]["train"] = serde_json::json!([0, 0, 1, 2]), "split.train"),
        (
            "overlap",
            |m| {
                m["split"]["train"] = serde_json::json!([0, 1, 2]);
                m["split"]["val"] = serde_json::json!([2]);
            },
            "both",
        ),
        ("beyond", |m| m["split"]["train"] = serde_json::json!([0, 1, 7]), "split.train"),
    ];
    for (name, edit, needle) in edits {
        let ds = edited(&base, t.path(), name, |ds| {
            let mut m = read_json(&ds.join("manifest.json"));
            edit(&mut m);
            write_json(&ds.join("manifest.json"), &m);
        });
        eval_refused(&ds, "oracle-mass", &["manifest.json", needle]);
    }
}

/// Edits `scene.json` of scene 0 with `edit`.
fn edit_scene(ds: &Path, edit: impl FnOnce(&mut Value)) {
    let p = ds.join("scenes/00000/scene.json");
    let mut v = read_json(&p);
    edit(&mut v);
    write_json(&p, &v);
}

#[test]
fn labels_and_organ_records_are_checked_when_read() {
    let t = tempfile::tempdir().unwrap();
    let base = dataset(t.path(), 2, 9);
    let v = read_json(&base.join("scenes/00000/scene.json"));
    let organs = v["organs"].as_array().unwrap();
    let first = |class: &str| organs.iter().position(|o| o["class"] == class).unwrap();
    let (leaf, stem) = (first("leaf"), first("stem"));
    assert!(!v["labels"]["fruits"].as_array().unwrap().is_empty());
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        ("union", Box::new(|v| v["labels"]["fruits"][0]["union"][3] = 5.0.into()), "labels.fruits[0].union[3]"),
        (
            "mass",
            Box::new(|v| {
                let c = &mut v["labels"]["fruits"][0]["candidates"];
                if c.as_array().unwrap().is_empty() {
                    v["labels"]["fruits"][0]["union_all"][0] = (-0.5).into();
                } else {
                    c[0]["mass"][2] = (-0.5).into();
                }
            }),
            "-0.5",
        ),
        ("frame", Box::new(|v| v["labels"]["fruits"][0]["frame"]["x"] = serde_json::json!([0.0, 0.0, 0.0])), "frame.x"),
        (
            "cycle",
            Box::new(move |v| {
                // A leaf made a stem's parent: stems have none.
                v["organs"][stem]["parent"] = leaf.into();
            }),
            "parent",
        ),
        (
            "loop",
            Box::new(move |v| {
                // Two leaves each other's parent (no stem involved).
                let other = v["organs"].as_array().unwrap().iter().rposition(|o| o["class"] == "leaf").unwrap();
                v["organs"][leaf]["parent"] = other.into();
                v["organs"][other]["parent"] = leaf.into();
            }),
            "cycle",
        ),
        ("unknown", Box::new(|v| v["attachments"][0]["parent"] = 4000.into()), "attachments[0]"),
        ("huge", Box::new(|v| v["organs"][0]["centroid"][0] = 1e30.into()), "organs[0].centroid"),
    ];
    for (name, edit, needle) in cases {
        let ds = edited(&base, t.path(), name, |ds| edit_scene(ds, edit));
        eval_refused(&ds, "oracle-mass", &["scenes/00000/scene.json", needle]);
    }
    // A stand-alone label file is held to the same rules.
    let ds = edited(&base, t.path(), "labelfile", |ds| {
        let mut v = read_json(&ds.join("scenes/00000/scene.json"));
        let mut labels = v["labels"].take();
        labels["fruits"][0]["union_all"][0] = 7.into();
        v.as_object_mut().unwrap().remove("labels");
        write_json(&ds.join("scenes/00000/scene.json"), &v);
        write_json(&ds.join("scenes/00000/labels_zbuf.json"), &labels);
    });
    eval_refused(&ds, "oracle-mass", &["labels_zbuf.json", "fruits[0].union_all[0]"]);
}

#[test]
fn ply_counts_faces_and_coordinates_are_checked() {
    use sgdor::cloud::ply;
    let t = tempfile::tempdir().unwrap();
    let base = dataset(t.path(), 2, 9);
    let cloud_bytes = std::fs::read(base.join("scenes/00000/cloud.ply")).unwrap();
    let n = ply::cloud_from_ply_bytes(&cloud_bytes, "c").unwrap().cloud.len();
    let recount = |bytes: &[u8], from: usize, to: usize| {
        let text = String::from_utf8_lossy(bytes);
        let old = format!("element vertex {from}\n");
        let at = text.find(&old).unwrap();
        let mut out = bytes[..at].to_vec();
        out.extend_from_slice(format!("element vertex {to}\n").as_bytes());
        out.extend_from_slice(&bytes[at + old.len()..]);
        out
    };
    // Header count smaller than the payload: refused, not read short.
    let e = ply::cloud_from_ply_bytes(&recount(&cloud_bytes, n, n - 1), "cloud.ply").err().unwrap().to_string();
    assert!(e.contains("cloud.ply") && e.contains("data after"), "{e}");
    let e = ply::cloud_from_ply_bytes(&recount(&cloud_bytes, n, n + 1), "cloud.ply").err().unwrap().to_string();
    assert!(e.contains("cloud.ply") && e.contains("truncated"), "{e}");
    let ds = edited(&base, t.path(), "short", |ds| {
        std::fs::write(ds.join("scenes/00000/cloud.ply"), recount(&cloud_bytes, n, n - 1)).unwrap();
    });
    eval_refused(&ds, "oracle-mass", &["scenes/00000/cloud.ply", "data after"]);

    // Coordinates beyond ±1000 m (f32 products would overflow or lose the millimetres).
    let mut c = ply::cloud_from_ply_bytes(&cloud_bytes, "c").unwrap().cloud;
    c.points[3][1] = 1e30;
    let e = ply::cloud_from_ply_bytes(&ply::cloud_to_ply_bytes(&c).unwrap(), "cloud.ply").err().unwrap().to_string();
    assert!(e.contains("vertex 3") && e.contains("1000"), "{e}");

    // An organ whose faces are gone would occlude nothing: refused, naming meshes.ply.
    let ds = edited(&base, t.path(), "nofaces", |ds| {
        let p = ds.join("scenes/00000/meshes.ply");
        let mut m = ply::read_meshes(&p).unwrap();
        let keep: Vec<usize> = (0..m.faces.len()).filter(|&i| m.instance[i] != 1).collect();
        m.faces = keep.iter().map(|&i| m.faces[i]).collect();
        m.part = keep.iter().map(|&i| m.part[i]).collect();
        m.instance = keep.iter().map(|&i| m.instance[i]).collect();
        std::fs::write(&p, ply::meshes_to_ply_bytes(&m).unwrap()).unwrap();
        edit_scene(ds, |v| v["stats"]["triangles"] = (m.faces.len() as u64).into());
    });
    eval_refused(&ds, "oracle-mass", &["scenes/00000/meshes.ply", "organ 1 has no faces"]);

    // A fruit's points removed from the cloud: the counts disagree with scene.json, and the
    // error names the scene folder's cloud.ply (it used to be "fruit 15 has no points in
    // cloud.ply", no scene named).
    let v = read_json(&base.join("scenes/00000/scene.json"));
    let fruit = v["organs"].as_array().unwrap().iter().position(|o| o["class"] == "fruit").unwrap() as u32;
    let ds = edited(&base, t.path(), "nofruitpoints", |ds| {
        let p = ds.join("scenes/00000/cloud.ply");
        let c = ply::read_cloud(&p).unwrap().cloud;
        let keep: Vec<usize> = (0..c.len()).filter(|&i| c.instance[i] != fruit).collect();
        let c2 = sgdor::cloud::PointCloud {
            points: keep.iter().map(|&i| c.points[i]).collect(),
            instance: keep.iter().map(|&i| c.instance[i]).collect(),
            class: keep.iter().map(|&i| c.class[i]).collect(),
            shoot: keep.iter().map(|&i| c.shoot[i]).collect(),
        };
        std::fs::write(&p, ply::cloud_to_ply_bytes(&c2).unwrap()).unwrap();
    });
    eval_refused(&ds, "silhouette", &["scenes/00000/cloud.ply", "points, but scene.json says"]);
}

/// A URDF of the bundled finger with `edit` applied to its text.
fn finger_with(edit: impl Fn(&str) -> String) -> String {
    edit(sgdor::sim::robot::FINGER_URDF)
}

#[test]
fn urdf_origins_and_tip_sizes_are_checked() {
    use sgdor::sim::Robot;
    Robot::from_urdf_str(sgdor::sim::robot::FINGER_URDF, "tip").unwrap();
    Robot::from_urdf_str(sgdor::sim::robot::GANTRY_URDF, "tip").unwrap();
    for (text, needle) in [
        (finger_with(|s| s.replacen("capsule radius=\"0.008\"", "capsule radius=\"1e300\"", 2)), "capsule radius"),
        (finger_with(|s| s.replacen("capsule radius=\"0.008\"", "capsule radius=\"0.9\"", 2)), "contact radius"),
        (finger_with(|s| s.replacen("<origin xyz=\"0 0 0.018\"", "<origin xyz=\"0 NaN 0.018\"", 2)), "origin xyz"),
        (finger_with(|s| s.replacen("<origin xyz=\"0 0 0.018\"", "<origin xyz=\"0 1e300 0.018\"", 2)), "origin xyz"),
    ] {
        let e =
            format!("{:#}", Robot::from_urdf_str(&text, "tip").err().unwrap_or_else(|| panic!("{needle}: accepted")));
        assert!(e.contains(needle) && !e.contains('\n'), "{needle}: {e}");
    }
}

#[test]
fn ranking_csv_rows_outside_the_split_duplicates_and_conflicts_are_refused() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 5, 9);
    let m = read_json(&ds.join("manifest.json"));
    let train = m["split"]["train"][0].as_u64().unwrap();
    let val = m["split"]["val"][0].as_u64().unwrap();
    let v = read_json(&ds.join(format!("scenes/{val:05}/scene.json")));
    let organs = v["organs"].as_array().unwrap();
    let id_of = |class: &str| organs.iter().position(|o| o["class"] == class).unwrap();
    let (fruit, leaf) = (id_of("fruit"), id_of("leaf"));
    let h = "scene,fruit,direction,leaf,score,union\n";
    for (name, text, split, needles) in [
        (
            "outside",
            format!("{h}{val},{fruit},0,{leaf},0.5,\n{train},{fruit},0,{leaf},0.5,\n"),
            "val",
            &["outside.csv:3:", "`scene`"][..],
        ),
        (
            "dup",
            format!("{h}{val},{fruit},0,{leaf},0.5,\n{val},{fruit},0,{leaf},0.7,\n"),
            "val",
            &["dup.csv:3:", "line 2"],
        ),
        (
            "conflict",
            format!("{h}{val},{fruit},0,{leaf},0.5,0.2\n{val},{fruit},0,{},0.4,0.3\n", leaf + 1),
            "val",
            &["conflict.csv:3:", "`union`"],
        ),
        (
            "mixed",
            format!(
                "scene,fruit,direction,ranker,leaves,scores\n{val},{fruit},0,a,{leaf},0.5\n{val},{fruit},1,b,{leaf},0.5\n"
            ),
            "val",
            &["mixed.csv:3:", "`ranker`"],
        ),
    ] {
        let p = t.path().join(format!("{name}.csv"));
        std::fs::write(&p, text).unwrap();
        let out = t.path().join("e.csv");
        refused(
            &[
                "eval",
                ds.to_str().unwrap(),
                "--ranker",
                &format!("csv:{}", p.display()),
                "--split",
                split,
                "--out",
                out.to_str().unwrap(),
            ],
            needles,
        );
        assert!(!out.exists());
    }
    refused(
        &["eval", ds.to_str().unwrap(), "--ranker", "csv:", "--out", t.path().join("e.csv").to_str().unwrap()],
        &["csv:PATH"],
    );
    refused(
        &["eval", ds.to_str().unwrap(), "--ranker", "model:", "--out", t.path().join("e.csv").to_str().unwrap()],
        &["model:PATH"],
    );
}

#[test]
fn usage_errors_for_negative_counts_are_one_line() {
    refused(&["generate", "--scenes", "-3", "--out", "x"], &["-3"]);
    refused(&["sweep", "scenarios/quickstart.toml", "--jobs", "-1"], &["-1"]);
    refused(&["push", "x", "--ranker", "random", "--queries", "-2"], &["-2"]);
}

#[test]
fn a_cloud_of_too_many_instances_is_refused_by_predict() {
    let t = tempfile::tempdir().unwrap();
    let n = sgdor::limits::MAX_INSTANCES as u32 + 1;
    let c = sgdor::cloud::PointCloud {
        points: (0..n).map(|i| [i as f32 * 1e-3, 0.0, 0.0]).collect(),
        instance: (0..n).collect(),
        class: vec![1; n as usize],
        shoot: vec![0; n as usize],
    };
    let p = t.path().join("many.ply");
    std::fs::write(&p, sgdor::cloud::ply::cloud_to_ply_bytes(&c).unwrap()).unwrap();
    let e = sgdor::model::predict::read_input(&p, None).err().unwrap().to_string();
    assert!(e.contains("many.ply") && e.contains("instances"), "{e}");
}

#[test]
fn per_query_and_metrics_files_must_differ() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 2, 3);
    let e = t.path().join("e.csv");
    let e2 = t.path().join(".").join("e.csv");
    let args = ["eval", ds.to_str().unwrap(), "--ranker", "random", "--split", "all", "--out", e.to_str().unwrap()];
    refused(&[&args[..], &["--per-query", e2.to_str().unwrap()]].concat(), &["--per-query", "--out"]);
    assert!(!e.exists());
}
