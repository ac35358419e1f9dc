//! What output folders and files get from careless or hostile use (issue 14, kinds 1–4): no data
//! loss (`--force` replaces only sgdor outputs), one writer per folder (locks), verified resume
//! and `sgdor check`, no partial output after an error, and a kill -9 storm during generate and
//! during a sweep that ends byte-identical to a clean run, whole folder compared.

use sgdor::util::lock::FolderLock;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{sgdor, stderr};

const CONFIG: &str = "[plant.row]\nrows = 1\nstems_per_row = [2, 3]\n";

const SCENARIO: &str = r#"
name = "storm"
seed = 3
seeds = 2
scenes = 2
rankers = ["oracle-mass", "silhouette", "random"]
[plant.row]
rows = 1
stems_per_row = [2, 3]
[push]
queries_per_scene = 2
[sweep]
"plant.leaf.per_node" = [1, 2]
"#;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `sgdor ARGS` fails with exit 2 and one `error:` line containing every needle.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let o = sgdor(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: not one line: {e}");
    assert!(e.starts_with("error: "), "{e}");
    for n in needles {
        assert!(e.contains(n), "{args:?}: `{n}` not in: {e}");
    }
    e
}

/// Every file under `dir` (hidden ones included) as (relative path, bytes), sorted, and every
/// folder as (path, None).
fn tree(dir: &Path) -> Vec<(PathBuf, Option<Vec<u8>>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            if p.is_dir() {
                out.push((rel, None));
                stack.push(p);
            } else {
                out.push((rel, Some(std::fs::read(&p).unwrap())));
            }
        }
    }
    out.sort();
    out
}

/// Asserts two folders hold the same entries with the same bytes, naming the first difference.
fn assert_same_tree(a: &Path, b: &Path) {
    let (ta, tb) = (tree(a), tree(b));
    let names = |t: &[(PathBuf, Option<Vec<u8>>)]| t.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&ta), names(&tb), "{} and {} hold different entries", a.display(), b.display());
    for (x, y) in ta.iter().zip(&tb) {
        assert!(x.1 == y.1, "{} differs between {} and {}", x.0.display(), a.display(), b.display());
    }
}

struct Fixture {
    t: tempfile::TempDir,
    config: PathBuf,
}

impl Fixture {
    fn new() -> Self {
        let t = tempfile::tempdir().unwrap();
        let config = t.path().join("small.toml");
        std::fs::write(&config, CONFIG).unwrap();
        Self { t, config }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.t.path().join(name)
    }

    fn generate_args<'a>(&'a self, out: &'a Path, scenes: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
        let mut a = vec!["generate", "--scenes", scenes, "--seed", "5", "--config", s(&self.config), "--out", s(out)];
        a.extend_from_slice(extra);
        a
    }

    fn generate(&self, out: &Path, scenes: &str, extra: &[&str]) {
        let o = sgdor(&self.generate_args(out, scenes, extra));
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

#[test]
fn force_replaces_only_an_sgdor_dataset_and_says_what_it_would_delete() {
    let f = Fixture::new();
    // A folder with a manifest.json that is not an sgdor manifest, and a scenes/ of someone else's.
    let other = f.path("other");
    std::fs::create_dir_all(other.join("scenes")).unwrap();
    std::fs::write(other.join("manifest.json"), "{}").unwrap();
    std::fs::write(other.join("scenes/thesis.tex"), "precious").unwrap();
    let before = tree(&other);
    refused(
        &f.generate_args(&other, "2", &["--force"]),
        &["not an sgdor dataset", "would delete", "scenes/ (1 entries)"],
    );
    assert!(tree(&other) == before, "a refused --force changed the folder");
    // A folder of unrelated files: refused too, naming what is there.
    let notes = f.path("notes");
    std::fs::create_dir_all(&notes).unwrap();
    std::fs::write(notes.join("todo.txt"), "x").unwrap();
    refused(&f.generate_args(&notes, "2", &["--force"]), &["not an sgdor dataset", "todo.txt"]);
    assert_eq!(std::fs::read(notes.join("todo.txt")).unwrap(), b"x");
    // An sgdor dataset with extra scene folders is replaced whole; files of the user's beside it stay.
    let ds = f.path("ds");
    f.generate(&ds, "3", &[]);
    std::fs::write(ds.join("README.txt"), "mine").unwrap();
    f.generate(&ds, "2", &["--force"]);
    assert!(!ds.join("scenes/00002").exists());
    assert_eq!(std::fs::read(ds.join("README.txt")).unwrap(), b"mine");
    let clean = f.path("clean");
    f.generate(&clean, "2", &[]);
    std::fs::remove_file(ds.join("README.txt")).unwrap();
    assert_same_tree(&clean, &ds);
}

#[test]
fn a_second_writer_is_refused_naming_the_folder_and_the_holder() {
    let f = Fixture::new();
    let ds = f.path("ds");
    f.generate(&ds, "2", &[]);
    let clean = tree(&ds);
    let pid = format!("pid {}", std::process::id());
    let lock = FolderLock::acquire(&ds).unwrap();
    refused(&f.generate_args(&ds, "2", &["--force"]), &[s(&ds), &pid]);
    refused(&f.generate_args(&ds, "2", &["--resume"]), &[s(&ds), &pid]);
    refused(&["label", s(&ds), "--variant", "ortho_j0"], &[s(&ds), &pid]);
    refused(&["observe", s(&ds), "--name", "o"], &[s(&ds), &pid]);
    drop(lock);
    assert!(tree(&ds) == clean, "refused writers changed the dataset");
    // Push and sweep output folders are locked the same way.
    let push = f.path("push");
    let lock = FolderLock::acquire(&push).unwrap();
    refused(&["push", s(&ds), "--ranker", "random", "--queries", "1", "--out", s(&push)], &[s(&push), &pid]);
    drop(lock);
    let scenario = f.path("s.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let sweep = f.path("sweep");
    let lock = FolderLock::acquire(&sweep).unwrap();
    refused(&["sweep", s(&scenario), "--out", s(&sweep)], &[s(&sweep), &pid]);
    drop(lock);
    assert!(!sweep.exists() && !push.exists(), "refused runs left folders behind");
    // Two real generate runs into one folder at once: one of them is refused, the folder is whole.
    let race = f.path("race");
    let mut a = Command::new(env!("CARGO_BIN_EXE_sgdor"))
        .args(f.generate_args(&race, "6", &[]))
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while !race.join(sgdor::util::lock::LOCK_FILE).exists() && t.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(2));
    }
    let o =
        sgdor(&["generate", "--scenes", "6", "--seed", "6", "--config", s(&f.config), "--out", s(&race), "--force"]);
    let first = a.wait().unwrap();
    assert!(first.success());
    if !o.status.success() {
        assert!(stderr(&o).contains("another sgdor run is writing here"), "{}", stderr(&o));
    }
    assert!(sgdor(&["check", s(&race)]).status.success());
}

#[test]
fn resume_and_check_verify_sizes_and_digests_and_readers_check_sizes() {
    let f = Fixture::new();
    let (clean, ds) = (f.path("clean"), f.path("ds"));
    f.generate(&clean, "3", &[]);
    f.generate(&ds, "3", &[]);
    let o = sgdor(&["check", s(&ds)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("3 scenes, 9 files hashed"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // Same size, one byte flipped: only the digest sees it.
    let cloud = ds.join("scenes/00001/cloud.ply");
    let mut bytes = std::fs::read(&cloud).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&cloud, &bytes).unwrap();
    let o = sgdor(&["check", s(&ds)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("00001/cloud.ply: SHA-256"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // Truncated: every reader's cheap check refuses it, naming the file.
    std::fs::write(&cloud, &bytes[..bytes.len() / 2]).unwrap();
    refused(&["summary", s(&ds)], &["00001/cloud.ply", "bytes, recorded"]);
    refused(&["eval", s(&ds), "--ranker", "random", "--out", s(&f.path("e.csv"))], &["00001/cloud.ply"]);
    assert!(!f.path("e.csv").exists());
    // Stale temp files of a killed run, a half-written scene and a missing marker; resume repairs all.
    std::fs::write(ds.join(".manifest.json.4242.tmp"), "half").unwrap();
    std::fs::write(ds.join("scenes/00000/.scene.json.4242.tmp"), "half").unwrap();
    std::fs::remove_file(ds.join("scenes/00002/done.json")).unwrap();
    let o = sgdor(&["check", s(&ds)]);
    let report = String::from_utf8_lossy(&o.stdout);
    for needle in ["temp file", "00002/done.json: missing", "00001/cloud.ply: "] {
        assert!(report.contains(needle), "`{needle}` not in {report}");
    }
    let o = sgdor(&f.generate_args(&ds, "3", &["--resume"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("generated 2 scenes (1 already complete, 2 damaged or unfinished remade)"),
        "{}",
        stderr(&o)
    );
    assert_same_tree(&clean, &ds);
    assert!(sgdor(&["check", s(&ds)]).status.success());
    // An interrupted dataset (manifest without records) is refused by readers, with the remedy.
    let m = std::fs::read_to_string(ds.join("manifest.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&m).unwrap();
    let mut v = v.as_object().unwrap().clone();
    v.remove("scene_files");
    std::fs::write(ds.join("manifest.json"), serde_json::to_string_pretty(&v).unwrap()).unwrap();
    refused(&["summary", s(&ds)], &["incomplete", "--resume"]);
    // A stray file in the dataset is a problem for check.
    std::fs::write(clean.join("scenes/stray.bin"), "x").unwrap();
    let o = sgdor(&["check", s(&clean)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stdout).contains("stray.bin: not part of an sgdor dataset"));
}

#[test]
fn label_eval_push_merge_and_sweep_leave_nothing_after_an_error() {
    let f = Fixture::new();
    let ds = f.path("ds");
    f.generate(&ds, "3", &[]);
    // A scene that fails to load (header damaged, size kept) after others labelled: no label file.
    let meshes = ds.join("scenes/00002/meshes.ply");
    let good = std::fs::read(&meshes).unwrap();
    let mut bad = good.clone();
    bad[0] = b'x';
    std::fs::write(&meshes, &bad).unwrap();
    refused(&["label", s(&ds), "--variant", "ortho_j0"], &["00002/meshes.ply"]);
    for i in 0..3 {
        let dir = ds.join(format!("scenes/0000{i}"));
        let names: Vec<String> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(
            names.iter().all(|n| !n.starts_with("labels_") && !n.ends_with(".tmp")),
            "{}: {names:?}",
            dir.display()
        );
    }
    std::fs::write(&meshes, &good).unwrap();
    // eval: one file named as both outputs, and an unwritable per-query path: nothing written.
    let e = f.path("e.csv");
    refused(
        &["eval", s(&ds), "--ranker", "random", "--out", s(&e), "--per-query", s(&e)],
        &["e.csv", "the same file as --out"],
    );
    let blocker = f.path("file");
    std::fs::write(&blocker, "x").unwrap();
    let pq = blocker.join("pq.csv");
    refused(&["eval", s(&ds), "--ranker", "random", "--out", s(&e), "--per-query", s(&pq)], &["pq.csv"]);
    assert!(!e.exists(), "eval left its main CSV after failing on --per-query");
    // An existing file that is not an sgdor eval CSV is not overwritten.
    std::fs::write(&e, "my results\n").unwrap();
    refused(&["eval", s(&ds), "--ranker", "random", "--out", s(&e)], &["e.csv", "refusing to overwrite"]);
    assert_eq!(std::fs::read(&e).unwrap(), b"my results\n");
    // push into a folder whose trials.csv is someone else's: refused, untouched.
    let push = f.path("push");
    std::fs::create_dir_all(&push).unwrap();
    std::fs::write(push.join("trials.csv"), "a,b\n").unwrap();
    refused(&["push", s(&ds), "--ranker", "random", "--queries", "1", "--out", s(&push)], &["trials.csv", "refusing"]);
    assert_eq!(std::fs::read_dir(&push).unwrap().count(), 1);
    // sweep: --jobs 0, an unknown ranker, a foreign folder: nothing written.
    let scenario = f.path("s.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let out = f.path("sw");
    refused(&["sweep", s(&scenario), "--out", s(&out), "--jobs", "0"], &["--jobs"]);
    let typo = f.path("typo.toml");
    std::fs::write(&typo, SCENARIO.replace("\"random\"", "\"randomm\"")).unwrap();
    refused(&["sweep", s(&typo), "--out", s(&out)], &["randomm"]);
    assert!(!out.exists(), "a refused sweep left {}", out.display());
    refused(&["sweep", s(&scenario), "--out", s(&f.path("notes_dir_missing")), "--shard", "2/2"], &["--shard"]);
    let notes = f.path("notes");
    std::fs::create_dir_all(&notes).unwrap();
    std::fs::write(notes.join("todo.txt"), "x").unwrap();
    refused(&["sweep", s(&scenario), "--out", s(&notes)], &["not a sweep folder"]);
    refused(&["merge", s(&notes), "--out", s(&f.path("m"))], &["scenario.toml"]);
    assert!(!f.path("m").exists());
}

/// Runs `args` and kills it with SIGKILL after `delay` (if it is still running); whether it
/// finished first.
fn run_and_kill(args: &[&str], delay: Duration) -> bool {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sgdor"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while t.elapsed() < delay {
        if child.try_wait().unwrap().is_some() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    false
}

/// Delays of a storm: a fixed xorshift sequence in `[lo, hi)` ms, so every CI run kills at the
/// same spread of moments (the machine's speed decides what those moments interrupt).
fn delays(n: usize, lo: u64, hi: u64) -> Vec<Duration> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            Duration::from_millis(lo + x % (hi - lo))
        })
        .collect()
}

#[test]
fn a_kill_9_storm_during_generate_and_sweep_ends_byte_identical_to_a_clean_run() {
    let f = Fixture::new();
    // Generate: 40 kills at 5–400 ms into runs of 8 scenes (plain until a manifest exists, then
    // --resume), then one run to completion.
    let clean = f.path("clean");
    f.generate(&clean, "8", &[]);
    let ds = f.path("ds");
    let (mut kills, mut finished) = (0, 0);
    for d in delays(40, 5, 400) {
        let resume = ds.join("manifest.json").is_file();
        let args = f.generate_args(&ds, "8", if resume { &["--resume"] } else { &[] });
        if run_and_kill(&args, d) {
            finished += 1;
        } else {
            kills += 1;
        }
        if finished > 0 {
            // Finished once: start over so the kills keep landing in a run.
            std::fs::remove_dir_all(&ds).unwrap();
            finished = 0;
        }
    }
    assert!(kills >= 24, "only {kills} of 40 runs were killed (the machine is too fast for these delays)");
    let resume = ds.join("manifest.json").is_file();
    f.generate(&ds, "8", if resume { &["--resume"] } else { &[] });
    assert_same_tree(&clean, &ds);
    assert!(sgdor(&["check", s(&ds)]).status.success());

    // Sweep: 12 kills at 50–1500 ms into a 4-cell sweep, then one run to completion.
    let scenario = f.path("s.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let clean = f.path("sweep_clean");
    let o = sgdor(&["sweep", s(&scenario), "--out", s(&clean)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = f.path("sweep");
    let mut sweep_kills = 0;
    for d in delays(12, 50, 1500) {
        if !run_and_kill(&["sweep", s(&scenario), "--out", s(&out), "--jobs", "2"], d) {
            sweep_kills += 1;
        }
    }
    assert!(sweep_kills >= 6, "only {sweep_kills} of 12 sweeps were killed");
    eprintln!("storm: {kills} of 40 generate runs and {sweep_kills} of 12 sweep runs killed with SIGKILL");
    let o = sgdor(&["sweep", s(&scenario), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_tree(&clean, &out);
}
