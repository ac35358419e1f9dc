//! A bounded, seeded fuzz run per reader (PLY cloud and meshes, scene.json, manifest, labels,
//! ranking CSV, scenario TOML, URDF): valid files mutated byte- and token-wise, each reader
//! asserted to return `Ok` or a one-line error, never to panic.
//!
//! Each reader gets `SGDOR_FUZZ_ITERS` mutants (default 300, a few seconds in all, so the suite
//! stays fast); `SGDOR_FUZZ_ITERS=100000 cargo nextest run --release --features mujoco -E
//! 'binary(fuzz)'` is the long run. Mutants are drawn from a fixed seed
//! (`SGDOR_FUZZ_SEED` changes it), so a failure names the iteration that reproduces it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use crate::common;

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Values a mutation may put in place of a number: the edges readers have to refuse.
const EXTREMES: [&str; 14] = [
    "0",
    "-1",
    "1e300",
    "-1e300",
    "NaN",
    "nan",
    "inf",
    "1e-9",
    "4294967296",
    "4000000000",
    "-0",
    "1e30",
    "",
    "999999999999",
];

/// One to four random edits of `seed`: byte flips, inserts, deletions, duplicated or dropped
/// ranges, truncation, and a number replaced by one of [`EXTREMES`].
fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let n = b.len().max(1);
        match rng.random_range(0..7) {
            0 => {
                if !b.is_empty() {
                    let i = rng.random_range(0..b.len());
                    b[i] ^= 1 << rng.random_range(0..8);
                }
            }
            1 => {
                let i = rng.random_range(0..=b.len());
                b.insert(i, rng.random());
            }
            2 => {
                let i = rng.random_range(0..n);
                let j = (i + rng.random_range(1..64)).min(b.len());
                if i < j {
                    b.drain(i..j);
                }
            }
            3 => {
                let i = rng.random_range(0..n);
                let j = (i + rng.random_range(1..256)).min(b.len());
                if i < j {
                    let piece = b[i..j].to_vec();
                    let at = rng.random_range(0..=b.len());
                    b.splice(at..at, piece);
                }
            }
            4 => {
                let keep = rng.random_range(0..n);
                b.truncate(keep);
            }
            _ => {
                // Replace the k-th number (a run of digits, '.', '-', 'e') by an extreme value.
                let starts: Vec<usize> = (0..b.len())
                    .filter(|&i| {
                        b[i].is_ascii_digit() && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.'))
                    })
                    .collect();
                if starts.is_empty() {
                    continue;
                }
                let i = starts[rng.random_range(0..starts.len())];
                let mut j = i;
                while j < b.len() && (b[j].is_ascii_digit() || b".-eE+".contains(&b[j])) {
                    j += 1;
                }
                let i = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
                let v = EXTREMES[rng.random_range(0..EXTREMES.len())];
                b.splice(i..j, v.bytes());
            }
        }
    }
    b
}

/// Runs `read` on `iters` mutants of `seed` (and on `seed` itself, which must be accepted);
/// panics name the reader and the iteration. Returns (mutants, refused) counts.
fn fuzz(reader: &str, seed: &[u8], read: &dyn Fn(&[u8]) -> anyhow::Result<()>) -> (u64, u64) {
    read(seed).unwrap_or_else(|e| panic!("{reader}: the unmutated seed is refused: {e:#}"));
    let iters = env_u64("SGDOR_FUZZ_ITERS", 300);
    let base = env_u64("SGDOR_FUZZ_SEED", 14);
    let t = std::time::Instant::now();
    let mut refused = 0;
    for i in 0..iters {
        let mut rng = ChaCha8Rng::seed_from_u64(base ^ (i << 8) ^ reader.len() as u64);
        let bytes = mutate(seed, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| read(&bytes))) {
            Err(_) => panic!("{reader}: iteration {i} (SGDOR_FUZZ_SEED={base}) panicked"),
            Ok(Err(e)) => {
                let line = format!("{e:#}");
                assert!(!line.contains('\n'), "{reader}: iteration {i}: multi-line error: {line}");
                assert!(!line.is_empty(), "{reader}: iteration {i}: empty error");
                refused += 1;
            }
            Ok(Ok(())) => {}
        }
    }
    eprintln!("fuzz {reader}: {iters} mutants, {refused} refused, {:.2} s", t.elapsed().as_secs_f64());
    (iters, refused)
}

/// A three-scene dataset shared by the file-based readers (made once per test binary).
fn fixture() -> std::path::PathBuf {
    static DIR: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let t = DIR.get_or_init(|| {
        let t = tempfile::tempdir().unwrap();
        common::dataset(t.path(), 3, 9);
        t
    });
    t.path().join("ds")
}

fn scene0() -> std::path::PathBuf {
    fixture().join("scenes/00000")
}

#[test]
fn fuzz_cloud_ply() {
    let seed = std::fs::read(scene0().join("cloud.ply")).unwrap();
    // The whole binary cloud is large; a prefix-sized cloud keeps mutants cheap.
    let c = sgdor::cloud::ply::cloud_from_ply_bytes(&seed, "c").unwrap().cloud;
    let k = 40.min(c.len());
    let small = sgdor::cloud::PointCloud {
        points: c.points[..k].to_vec(),
        instance: c.instance[..k].to_vec(),
        class: c.class[..k].to_vec(),
        shoot: c.shoot[..k].to_vec(),
    };
    let bin = sgdor::cloud::ply::cloud_to_ply_bytes(&small).unwrap();
    let read = |b: &[u8]| sgdor::cloud::ply::cloud_from_ply_bytes(b, "cloud.ply").map(|_| ());
    fuzz("cloud.ply (binary)", &bin, &read);
    let mut ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty int instance\nproperty uchar class\nend_header\n".to_vec();
    ascii.extend_from_slice(b"0.1 0.2 0.3 0 1\n1.5 -2 0.25 1 3\n0 0 0 2 0\n");
    fuzz("cloud.ply (ascii)", &ascii, &read);
}

#[test]
fn fuzz_meshes_ply() {
    let m = sgdor::cloud::ply::SceneMeshes {
        vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.25], [0.5, 0.5, 0.5]],
        faces: vec![[0, 1, 2], [1, 3, 2]],
        instance: vec![0, 1],
        part: vec![0, 2],
    };
    let bin = sgdor::cloud::ply::meshes_to_ply_bytes(&m).unwrap();
    fuzz("meshes.ply", &bin, &|b| sgdor::cloud::ply::meshes_from_ply_bytes(b, "meshes.ply").map(|_| ()));
}

#[test]
fn fuzz_scene_json() {
    let seed = std::fs::read(scene0().join("scene.json")).unwrap();
    fuzz("scene.json", &seed, &|b| {
        let text = std::str::from_utf8(b).map_err(|e| anyhow::anyhow!("scene.json: {e}"))?;
        sgdor::dataset::scene_file::scene_file_from_str(text, "scene.json").map(|_| ())
    });
}

#[test]
fn fuzz_manifest_and_scene_folder() {
    let t = tempfile::tempdir().unwrap();
    let ds = t.path();
    let seed = std::fs::read(fixture().join("manifest.json")).unwrap();
    fuzz("manifest.json", &seed, &|b| {
        std::fs::write(ds.join("manifest.json"), b)?;
        // The reader of the file itself; the scene files' size check needs the scenes.
        sgdor::dataset::manifest::read_manifest_unchecked(ds).map(|_| ())
    });
}

#[test]
fn fuzz_labels_json() {
    let t = tempfile::tempdir().unwrap();
    let dir = t.path();
    let file = sgdor::dataset::scene_file::read_scene_file(&scene0()).unwrap();
    let labels = file.labels.clone().unwrap();
    let mut bare = file.clone();
    bare.labels = None;
    let seed = serde_json::to_vec_pretty(&labels).unwrap();
    let variant = sgdor::occlusion::LabelVariant::Zbuf;
    fuzz("labels_zbuf.json", &seed, &|b| {
        std::fs::write(dir.join(variant.file_name()), b)?;
        sgdor::dataset::scene_file::read_labels(dir, &bare, variant).map(|_| ())
    });
}

#[test]
fn fuzz_ranking_csv() {
    let t = tempfile::tempdir().unwrap();
    let file = sgdor::dataset::scene_file::read_scene_file(&scene0()).unwrap();
    let f = &file.labels.as_ref().unwrap().fruits[0];
    let leaves: Vec<u32> =
        file.organs.iter().filter(|o| o.class == sgdor::plant::OrganClass::Leaf).map(|o| o.id).take(3).collect();
    let mut text = "scene,fruit,direction,leaf,score,union\n".to_string();
    for (k, l) in leaves.iter().enumerate() {
        text += &format!("0,{},{k},{l},0.{k}5,0.5\n", f.fruit);
    }
    let path = t.path().join("r.csv");
    let name = format!("csv:{}", path.display());
    let scenes = [0, 1, 2];
    fuzz("ranking CSV", text.as_bytes(), &|b| {
        std::fs::write(&path, b)?;
        // The reader, and its check of the rows against the scenes a run evaluates.
        let r = sgdor::rank::parse_ranker(&name)?;
        r.check(&scenes)
    });
}

#[test]
fn fuzz_scenario_toml() {
    let seed = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/quickstart.toml")).unwrap();
    fuzz("scenario TOML", &seed, &|b| {
        let text = std::str::from_utf8(b).map_err(|e| anyhow::anyhow!("s.toml: {e}"))?;
        let s = sgdor::sweep::scenario::parse_scenario(text, "s.toml")?;
        sgdor::sweep::expand_cells(&s).map(|_| ())
    });
}

#[test]
fn fuzz_urdf() {
    for (name, urdf) in
        [("finger.urdf", sgdor::sim::robot::FINGER_URDF), ("gantry.urdf", sgdor::sim::robot::GANTRY_URDF)]
    {
        fuzz(name, urdf.as_bytes(), &|b| {
            let text = std::str::from_utf8(b).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
            sgdor::sim::Robot::from_urdf_str(text, "tip").map(|_| ())
        });
    }
}
