//! `sgdor eval`: oracle bounds, baselines' order, the csv: ranker's errors and round trip.

use sgdor::dataset::SplitChoice;
use sgdor::occlusion::LabelVariant;
use sgdor::rank::eval::{EvalOptions, evaluate};
use std::path::Path;
use std::process::Command;

use crate::common::dataset;

fn opts(dir: &Path, rankers: &[&str]) -> EvalOptions {
    EvalOptions {
        dir: dir.to_path_buf(),
        rankers: rankers.iter().map(|s| s.to_string()).collect(),
        split: SplitChoice::All,
        variant: LabelVariant::Zbuf,
        observation: None,
        queries_of: None,
        progress: false,
    }
}

#[test]
fn oracle_is_perfect_and_random_trails_silhouette() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 6, 21);
    let r = evaluate(&opts(&ds, &["oracle-mass", "random", "silhouette", "nearest", "frontal", "oracle-exclusive"]))
        .unwrap();
    let (oracle, random, sil) = (&r.rows[0], &r.rows[1], &r.rows[2]);
    assert!(oracle.queries > 100, "too few ranking queries: {}", oracle.queries);
    assert_eq!(oracle.ndcg3, Some(1.0));
    assert_eq!(oracle.r1, Some(1.0));
    assert_eq!(oracle.r3, Some(1.0));
    assert_eq!(oracle.occl_dir_f1, Some(1.0));
    assert_eq!(oracle.mae_high, Some(0.0));
    let (rn, sn) = (random.ndcg3.unwrap(), sil.ndcg3.unwrap());
    assert!(sn > rn + 0.2, "silhouette {sn} not clearly above random {rn}");
    assert!(sil.r1.unwrap() > random.r1.unwrap() + 0.2);
    // Every ranker is scored on the same queries.
    assert!(r.rows.iter().all(|row| row.queries == oracle.queries && row.pairs == oracle.pairs));
    assert_eq!(r.rows[3].occl_dir_f1, None, "nearest makes no union estimate");
}

#[test]
fn per_query_csv_round_trips_through_the_csv_ranker() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 4, 5);
    let out = t.path().join("eval.csv");
    let pq = t.path().join("pq.csv");
    let bin = env!("CARGO_BIN_EXE_sgdor");
    let o = Command::new(bin)
        .args([
            "eval",
            ds.to_str().unwrap(),
            "--ranker",
            "frontal",
            "--split",
            "all",
            "--out",
            out.to_str().unwrap(),
            "--per-query",
            pq.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let direct = evaluate(&opts(&ds, &["frontal"])).unwrap();
    let back = evaluate(&opts(&ds, &[&format!("csv:{}", pq.display())])).unwrap();
    let (a, b) = (&direct.rows[0], &back.rows[0]);
    assert_eq!((a.ndcg3, a.r1, a.r3, a.mass_at_k3), (b.ndcg3, b.r1, b.r3, b.mass_at_k3));
    assert_eq!((a.mae_low, a.mae_mid, a.mae_high, a.occl_dir_f1), (b.mae_low, b.mae_mid, b.mae_high, b.occl_dir_f1));
    // The long layout works too: write one row per leaf from the per-query results.
    let mut long = String::from("scene,fruit,direction,leaf,score,union\n");
    for q in &direct.queries[0] {
        for (leaf, score) in &q.ranked {
            long += &format!(
                "{},{},{},{},{:?},{}\n",
                q.scene,
                q.fruit,
                q.direction,
                leaf,
                score,
                q.union_pred.map(|u| format!("{u:?}")).unwrap_or_default()
            );
        }
    }
    let lp = t.path().join("long.csv");
    std::fs::write(&lp, long).unwrap();
    let c = evaluate(&opts(&ds, &[&format!("csv:{}", lp.display())])).unwrap();
    assert_eq!(
        (a.ndcg3, a.r1, a.mae_high, a.occl_dir_f1),
        (c.rows[0].ndcg3, c.rows[0].r1, c.rows[0].mae_high, c.rows[0].occl_dir_f1)
    );
}

#[test]
fn bad_csv_rankings_name_line_and_column_and_write_nothing() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 2, 9);
    let scene: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ds.join("scenes/00000/scene.json")).unwrap()).unwrap();
    let organs = scene["organs"].as_array().unwrap();
    let id_of = |class: &str| organs.iter().find(|o| o["class"] == class).unwrap()["id"].as_u64().unwrap();
    let (fruit, leaf, stem) = (id_of("fruit"), id_of("leaf"), id_of("stem"));
    let cases = [
        (
            "unknown_scene",
            format!("scene,fruit,direction,leaf,score\n0,{fruit},0,{leaf},0.5\n7,{fruit},0,{leaf},0.5\n"),
            "3",
            "scene",
        ),
        ("unknown_fruit", format!("scene,fruit,direction,leaf,score\n0,{stem},0,{leaf},0.5\n"), "2", "fruit"),
        (
            "unknown_leaf",
            format!("scene,fruit,direction,leaf,score\n0,{fruit},0,{leaf},0.5\n0,{fruit},1,{stem},0.5\n"),
            "3",
            "leaf",
        ),
        ("not_numeric", format!("scene,fruit,direction,leaf,score\n0,{fruit},0,{leaf},high\n"), "2", "score"),
        ("missing_column", format!("scene,fruit,leaf,score\n0,{fruit},{leaf},0.5\n"), "1", "direction"),
        ("bad_direction", format!("scene,fruit,direction,leaf,score\n0,{fruit},18,{leaf},0.5\n"), "2", "direction"),
        ("missing_scores", format!("scene,fruit,direction,leaves\n0,{fruit},0,{leaf}\n"), "1", "scores"),
        ("bad_leaf_id", format!("scene,fruit,direction,leaves,scores\n0,{fruit},0,{leaf};x,0.5;0.2\n"), "2", "leaves"),
        ("short_scores", format!("scene,fruit,direction,leaves,scores\n0,{fruit},0,{leaf},0.5;0.2\n"), "2", "scores"),
        ("bad_union", format!("scene,fruit,direction,leaf,score,union\n0,{fruit},0,{leaf},0.5,1.5\n"), "2", "union"),
        ("bad_scene", format!("scene,fruit,direction,leaf,score\n-1,{fruit},0,{leaf},0.5\n"), "2", "scene"),
    ];
    let bin = env!("CARGO_BIN_EXE_sgdor");
    for (name, text, line, column) in cases {
        let p = t.path().join(format!("{name}.csv"));
        std::fs::write(&p, text).unwrap();
        let out = t.path().join(format!("{name}-eval.csv"));
        let o = Command::new(bin)
            .args([
                "eval",
                ds.to_str().unwrap(),
                "--ranker",
                &format!("csv:{}", p.display()),
                "--split",
                "all",
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains(&format!("{name}.csv:{line}:")) && e.contains(&format!("`{column}`")), "{name}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{name}: {e}");
        assert!(!out.exists(), "{name}: output written");
    }
    let o = Command::new(bin)
        .args(["eval", ds.to_str().unwrap(), "--ranker", "psychic", "--out", t.path().join("x.csv").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("silhouette"));
}

#[test]
fn ray_cast_labels_feed_eval_and_show_renders_the_fruit_view() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 2, 13);
    let bin = env!("CARGO_BIN_EXE_sgdor");
    let o = Command::new(bin).args(["label", ds.to_str().unwrap(), "--variant", "ortho_j0"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(ds.join("scenes/00001/labels_ortho_j0.json").is_file());
    let mut o2 = opts(&ds, &["oracle-mass", "silhouette"]);
    o2.variant = LabelVariant::OrthoJ0;
    let r = evaluate(&o2).unwrap();
    assert_eq!(r.rows[0].ndcg3, Some(1.0), "oracle of the ortho labels is perfect on them");
    // Unknown variant lists the valid ones; a missing variant file names it.
    let o = Command::new(bin).args(["label", ds.to_str().unwrap(), "--variant", "fisheye"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("persp_j1"));
    let mut o3 = opts(&ds, &["oracle-mass"]);
    o3.variant = LabelVariant::PerspJ1;
    assert!(evaluate(&o3).err().unwrap().to_string().contains("labels_persp_j1.json"));
    // The fruit view.
    let scene: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ds.join("scenes/00000/scene.json")).unwrap()).unwrap();
    let fruit = scene["labels"]["fruits"][0]["fruit"].as_u64().unwrap().to_string();
    let png = t.path().join("v.png");
    let o = Command::new(bin)
        .args([
            "show",
            ds.join("scenes/00000").to_str().unwrap(),
            "--fruit",
            &fruit,
            "--dir",
            "0",
            "--out",
            png.to_str().unwrap(),
            "--size",
            "200",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let o = Command::new(bin)
        .args([
            "show",
            ds.join("scenes/00000").to_str().unwrap(),
            "--fruit",
            "0",
            "--dir",
            "0",
            "--out",
            png.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "stem 0 is not a fruit");
}
