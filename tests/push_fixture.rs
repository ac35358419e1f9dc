//! The v1 push primitive (the straight sweep) reproduces the trials written before the engine
//! refactor of issue 15 (tests/fixtures/push-v1, provenance in its README), byte for byte on the
//! v1 columns of the first push of each query.

use std::path::Path;

use crate::common::sgdor;

const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/push-v1");

/// The rows of `csv` projected onto `header`'s columns, as text; rows of later pushes of a query
/// (a `step` column above 1, where there is one) are left out.
fn project(csv: &[u8], header: &[String]) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_reader(csv);
    let names: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let col = |n: &str| names.iter().position(|h| h == n);
    let idx: Vec<usize> =
        header.iter().map(|h| col(h).unwrap_or_else(|| panic!("no column {h} in {names:?}"))).collect();
    let step = col("step");
    r.records()
        .map(|rec| rec.unwrap())
        .filter(|rec| step.is_none_or(|s| &rec[s] == "1"))
        .map(|rec| idx.iter().map(|&i| rec[i].to_string()).collect())
        .collect()
}

fn check(ds: &Path, out: &Path, fixture: &str, extra: &[&str]) {
    let ds_s = ds.to_str().unwrap();
    let out_s = out.to_str().unwrap();
    let mut args = vec!["push", ds_s, "--ranker", "oracle-exclusive", "--ranker", "random", "--primitive", "sweep"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out_s]);
    let o = sgdor(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = std::fs::read(Path::new(FIXTURE).join(fixture)).unwrap();
    let mut r = csv::Reader::from_reader(want.as_slice());
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let got = project(&std::fs::read(out.join("trials.csv")).unwrap(), &header);
    let want = project(&want, &header);
    assert_eq!(got.len(), want.len(), "{fixture}: {} first-push rows, the fixture has {}", got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(g, w, "{fixture}: columns {header:?}");
    }
}

#[test]
fn the_sweep_primitive_reproduces_the_v1_trials_of_every_physics_model() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    let cfg = Path::new(FIXTURE).join("generator.toml");
    let o = sgdor(&[
        "generate",
        "--scenes",
        "2",
        "--seed",
        "7",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        ds.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check(&ds, &tmp.path().join("rc"), "trials-rapier-chain.csv", &["--queries", "8"]);
    check(&ds, &tmp.path().join("rs"), "trials-rapier-soft.csv", &["--queries", "2", "--leaf-model", "soft"]);
    if cfg!(feature = "mujoco") {
        check(&ds, &tmp.path().join("mc"), "trials-mujoco-chain.csv", &["--queries", "8", "--backend", "mujoco"]);
    }
}
