//! `sgdor compare-backends` and the physics-model flags: every trial is paired across models,
//! the summaries agree with the per-model runs, and bad model names are refused.

use std::collections::HashMap;

use crate::common::{dataset, sgdor};

fn table(path: &std::path::Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let h = r.headers().unwrap().clone();
    r.records()
        .map(|rec| h.iter().zip(rec.unwrap().iter()).map(|(k, v)| (k.to_string(), v.to_string())).collect())
        .collect()
}

fn num(row: &HashMap<String, String>, k: &str) -> f64 {
    row.get(k).unwrap_or_else(|| panic!("no column {k}")).parse().unwrap_or_else(|e| panic!("{k}: {e}"))
}

#[test]
fn compare_backends_pairs_every_trial_and_its_summary_matches_the_runs() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 11);
    let out = t.path().join("cmp");
    let o = sgdor(&[
        "compare-backends",
        ds.to_str().unwrap(),
        "--ranker",
        "oracle-exclusive",
        "--ranker",
        "random",
        "--queries",
        "3",
        "--model",
        "rapier-chain",
        "--model",
        "rapier-soft",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let chain = table(&out.join("rapier-chain/trials.csv"));
    let soft = table(&out.join("rapier-soft/trials.csv"));
    assert!(!chain.is_empty(), "no trials");
    assert_eq!(chain.len(), soft.len(), "both models run the same trials");
    for (a, b) in chain.iter().zip(&soft) {
        for k in ["scene", "fruit", "direction", "leaf", "u_before"] {
            assert_eq!(a[k], b[k], "same trial, same settled view ({k})");
        }
    }
    for png in ["gain1-by-model.png", "gain-rapier-chain-vs-rapier-soft.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 5000, "{png}: {} bytes", bytes.len());
    }
    let pairs = table(&out.join("pairs.csv"));
    assert_eq!(pairs.len(), chain.len());
    for ((p, a), b) in pairs.iter().zip(&chain).zip(&soft) {
        assert_eq!(p["model_a"], "rapier-chain");
        assert_eq!(p["model_b"], "rapier-soft");
        assert!((num(p, "gain_a") - num(a, "gain")).abs() < 1e-6);
        assert!((num(p, "gain_b") - num(b, "gain")).abs() < 1e-6);
        assert!((num(p, "gain_diff") - (num(b, "gain") - num(a, "gain"))).abs() < 2e-6);
    }
    let cmp = table(&out.join("compare.csv"));
    assert_eq!(cmp.len(), 1);
    let clean: Vec<usize> =
        (0..pairs.len()).filter(|&i| pairs[i]["failed_a"] == "0" && pairs[i]["failed_b"] == "0").collect();
    assert_eq!(num(&cmp[0], "trials") as usize, clean.len());
    let mean = |f: &dyn Fn(usize) -> f64| clean.iter().map(|&i| f(i)).sum::<f64>() / clean.len().max(1) as f64;
    assert!((num(&cmp[0], "mean_gain_a") - mean(&|i| num(&pairs[i], "gain_a"))).abs() < 1e-5);
    assert!((num(&cmp[0], "mean_abs_gain_diff") - mean(&|i| num(&pairs[i], "gain_diff").abs())).abs() < 1e-5);
    // Each model's gain@1 per ranker in rankers.csv is the one in its own summary.csv.
    let rankers = table(&out.join("rankers.csv"));
    for label in ["rapier-chain", "rapier-soft"] {
        let summary = table(&out.join(label).join("summary.csv"));
        for r in &rankers {
            let s = summary.iter().find(|s| s["ranker"] == r["ranker"]).expect("ranker in the summary");
            assert_eq!(s["gain1"], r[&format!("{label}_gain1")]);
        }
        let places: Vec<String> = rankers
            .iter()
            .filter(|r| r["ranker"] != "sim-oracle")
            .map(|r| r[&format!("{label}_place")].clone())
            .collect();
        let mut sorted = places.clone();
        sorted.sort();
        assert_eq!(sorted, vec!["1".to_string(), "2".to_string()], "{label}: places {places:?}");
    }
}

#[test]
fn bad_physics_models_are_refused_in_one_line() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 12);
    let out = t.path().join("x");
    let d = ds.to_str().unwrap();
    let o_s = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["push", d, "--ranker", "random", "--out", o_s, "--backend", "bullet"], "--backend"),
        (vec!["push", d, "--ranker", "random", "--out", o_s, "--leaf-model", "jelly"], "--leaf-model"),
        (vec!["push", d, "--ranker", "random", "--out", o_s, "--backend", "mujoco", "--leaf-model", "soft"], "soft"),
        (vec!["compare-backends", d, "--ranker", "random", "--out", o_s, "--model", "rapier-chain"], "at least two"),
        (
            vec![
                "compare-backends",
                d,
                "--ranker",
                "random",
                "--out",
                o_s,
                "--model",
                "rapier-chain",
                "--model",
                "rapier-chain",
            ],
            "twice",
        ),
        (
            vec![
                "compare-backends",
                d,
                "--ranker",
                "random",
                "--out",
                o_s,
                "--model",
                "rapier-chain",
                "--model",
                "havok-chain",
            ],
            "havok",
        ),
        (vec!["push", d, "--ranker", "random", "--out", o_s, "--mujoco-finger", "telekinesis"], "--mujoco-finger"),
    ];
    for (args, needle) in cases {
        let o = sgdor(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left {}", out.display());
    }
    #[cfg(not(feature = "mujoco"))]
    {
        let o = sgdor(&["push", d, "--ranker", "random", "--out", o_s, "--backend", "mujoco"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("--features mujoco"), "{err}");
    }
}

#[test]
fn a_sweep_over_leaf_models_pushes_the_same_plants_with_each() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("lm.toml");
    std::fs::write(
        &p,
        "name = \"lm\"\nseed = 3\nscenes = 1\nrankers = [\"oracle-exclusive\"]\n[plant.row]\nrows = 1\nstems_per_row = 2\n[push]\nqueries_per_scene = 2\n[sweep]\n\"push.leaf_model\" = [\"chain\", \"soft\"]\n",
    )
    .unwrap();
    let out = t.path().join("out");
    let o = sgdor(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let trials = table(&out.join("trials.csv"));
    let by = |m: &str| trials.iter().filter(|r| r["push.leaf_model"] == m).collect::<Vec<_>>();
    let (chain, soft) = (by("chain"), by("soft"));
    assert!(!chain.is_empty(), "no chain trials");
    assert_eq!(chain.len(), soft.len(), "same plants, same queries, same pushes");
    for (a, b) in chain.iter().zip(&soft) {
        for k in ["scene", "fruit", "direction", "leaf", "u_before"] {
            assert_eq!(a[k], b[k], "{k}");
        }
        assert!(a["peak_stress"].is_empty(), "chains have no stress proxy");
    }
    assert!(
        soft.iter().any(|r| r["peak_stress"].parse::<f64>().is_ok_and(|s| s > 0.0)),
        "soft trials record the stress proxy"
    );
    let summary = table(&out.join("summary.csv"));
    for m in ["chain", "soft"] {
        assert!(
            summary.iter().any(|r| r["push.leaf_model"] == m && r["ranker"] == "oracle-exclusive"),
            "summary row for {m}"
        );
    }
}
