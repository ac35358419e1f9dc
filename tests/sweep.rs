//! `sgdor sweep` and `sgdor merge`: resumable, shardable, byte-stable outputs; bad scenarios.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::sgdor;

const SCENARIO: &str = r#"
name = "t"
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

fn sweep(scenario: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut a = vec!["sweep", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()];
    a.extend_from_slice(extra);
    let o = sgdor(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// The final tables and plots of a sweep folder.
fn finals(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

fn setup() -> (tempfile::TempDir, PathBuf) {
    let t = tempfile::tempdir().unwrap();
    let s = t.path().join("t.toml");
    std::fs::write(&s, SCENARIO).unwrap();
    (t, s)
}

#[test]
fn resume_after_a_kill_gives_identical_outputs() {
    let (t, s) = setup();
    let clean = t.path().join("clean");
    sweep(&s, &clean, &[]);
    let names: Vec<String> = finals(&clean).into_iter().map(|f| f.0).collect();
    for f in [
        "cells.csv",
        "eval.csv",
        "trials.csv",
        "queries.csv",
        "pairs.csv",
        "summary.csv",
        "ndcg3_by_ranker.png",
        "gain1_by_ranker.png",
        "gain1_vs_plant_leaf_per_node.png",
        "label_vs_gain.png",
        "scenario.toml",
    ] {
        assert!(names.contains(&f.to_string()), "{f} missing: {names:?}");
    }
    // A real kill part-way, then a resume.
    let killed = t.path().join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sgdor"))
        .args(["sweep", s.to_str().unwrap(), "--out", killed.to_str().unwrap(), "--jobs", "1"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(400));
    let _ = child.kill();
    let _ = child.wait();
    // Whatever the kill left, no output CSV is truncated: each present one parses whole.
    for entry in walk(&killed) {
        if entry.extension().is_some_and(|e| e == "csv") {
            let mut r = csv::ReaderBuilder::new().flexible(false).from_path(&entry).unwrap();
            assert!(r.records().all(|x| x.is_ok()), "{} is truncated", entry.display());
        }
    }
    // Also simulate a cell that stopped between its CSVs and its marker.
    sweep(&s, &killed, &[]);
    std::fs::remove_file(killed.join("cells/0002/cell.json")).unwrap();
    std::fs::write(killed.join("cells/0002/eval.csv"), b"cell,garbage\n1,").unwrap();
    let o = sweep(&s, &killed, &[]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("1 cells run, 3 already finished"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(finals(&clean) == finals(&killed), "resumed sweep differs from a clean run");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd {
            let p = e.unwrap().path();
            if p.is_dir() { stack.push(p) } else { out.push(p) }
        }
    }
    out
}

#[test]
fn shards_merged_equal_the_unsharded_run() {
    let (t, s) = setup();
    let whole = t.path().join("whole");
    sweep(&s, &whole, &[]);
    let (a, b) = (t.path().join("a"), t.path().join("b"));
    let o = sweep(&s, &a, &["--shard", "0/2"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("merge"));
    assert!(!a.join("summary.csv").exists(), "a shard alone must not write the final tables");
    sweep(&s, &b, &["--shard", "1/2"]);
    let merged = t.path().join("merged");
    let o = sgdor(&["merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(finals(&whole) == finals(&merged), "merged shards differ from the unsharded sweep");
    // Merging an incomplete set is refused.
    let o = sgdor(&["merge", a.to_str().unwrap(), "--out", t.path().join("m2").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not finished"));
}

#[test]
fn a_partial_report_tabulates_the_finished_cells_and_equals_the_full_report_once_all_are_done() {
    let (t, s) = setup();
    let out = t.path().join("out");
    sweep(&s, &out, &["--shard", "0/2"]);
    let (o, arg) = (t.path().join("p.csv"), out.to_str().unwrap());
    let report = |extra: &[&str], csv: &Path| {
        let mut a = vec!["report", arg, "--table", "2", "--ranker", "silhouette", "--out", csv.to_str().unwrap()];
        a.extend_from_slice(extra);
        sgdor(&a)
    };
    // Without --partial an unfinished sweep is refused with the way out named, and nothing written.
    let r = report(&[], &o);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--partial"), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!o.exists());
    let r = report(&["--partial"], &o);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let md = std::fs::read_to_string(o.with_extension("md")).unwrap();
    // Shard 0/2 ran cells 0 and 2 (per_node 1 and 2, replicate 0); cells 1 and 3 are replicate 1.
    assert!(
        md.contains("**Partial:** 2 of 4 cells finished; not yet: plant.leaf.per_node=1 (replicate 1), plant.leaf.per_node=2 (replicate 1)."),
        "{md}"
    );
    // The one row averages the two finished cells' silhouette NDCG@3.
    let eval: Vec<f64> = [0, 2]
        .iter()
        .flat_map(|c| {
            std::fs::read_to_string(out.join(format!("cells/{c:04}/eval.csv")))
                .unwrap()
                .lines()
                .map(String::from)
                .collect::<Vec<_>>()
        })
        .filter(|l| l.contains(",silhouette,zbuf,"))
        .map(|l| l.split(',').nth(9).unwrap().parse().unwrap())
        .collect();
    assert_eq!(eval.len(), 2);
    let row = std::fs::read_to_string(&o).unwrap().lines().nth(1).unwrap().to_string();
    assert!(row.starts_with(&format!("M0,{:.3},", (eval[0] + eval[1]) / 2.0)), "{row} vs {eval:?}");
    // Finished, the partial report is the full one, byte for byte.
    sweep(&s, &out, &[]);
    let full = t.path().join("f.csv");
    assert!(report(&[], &full).status.success());
    assert!(report(&["--partial"], &o).status.success());
    for ext in ["csv", "md"] {
        assert_eq!(
            std::fs::read(full.with_extension(ext)).unwrap(),
            std::fs::read(o.with_extension(ext)).unwrap(),
            "{ext}"
        );
    }
    // The push table needs the finished sweep's pairs.csv.
    let r = sgdor(&["report", arg, "--table", "push", "--partial", "--out", o.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("pairs.csv"));
}

/// Rows of a CSV file keyed by the named columns, each row as column → value.
fn csv_maps(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records().map(|rec| header.iter().cloned().zip(rec.unwrap().iter().map(String::from)).collect()).collect()
}

#[test]
fn the_sweep_pairs_pool_the_replicate_cells_and_merge_and_report_carry_them() {
    let (t, s) = setup();
    let out = t.path().join("out");
    let o = sweep(&s, &out, &[]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("paired (pairs.csv), plant.leaf.per_node=1"));
    let pooled = csv_maps(&out.join("pairs.csv"));
    // Cells 0, 1: per_node 1, replicates 0 and 1; cells 2, 3: per_node 2.
    let cells: Vec<Vec<_>> = (0..4).map(|c| csv_maps(&out.join(format!("cells/{c:04}/pairs.csv")))).collect();
    assert!(!pooled.is_empty());
    for row in &pooled {
        let group = if row["plant.leaf.per_node"] == "1" { [0, 1] } else { [2, 3] };
        let same = |r: &&std::collections::HashMap<String, String>| {
            ["ranker_a", "ranker_b", "metric"].iter().all(|k| r[*k] == row[*k])
        };
        let parts: Vec<_> = group.iter().map(|&c| cells[c].iter().find(same).unwrap()).collect();
        let n: usize = parts.iter().map(|p| p["n"].parse::<usize>().unwrap()).sum();
        assert_eq!(row["n"].parse::<usize>().unwrap(), n, "{row:?}");
        let scenes: usize = parts.iter().map(|p| p["scenes"].parse::<usize>().unwrap()).sum();
        assert_eq!(row["scenes"].parse::<usize>().unwrap(), scenes, "{row:?}");
        // The pooled mean Δ is the n-weighted mean of the cells' means (the pool reads queries.csv,
        // whose gains have 6 decimals; a cell's own pairs come from the unrounded gains).
        if n > 0 {
            let weighted: f64 = parts
                .iter()
                .map(|p| p["n"].parse::<f64>().unwrap() * p["mean_delta"].parse::<f64>().unwrap_or(0.0))
                .sum::<f64>()
                / n as f64;
            let mean: f64 = row["mean_delta"].parse().unwrap();
            assert!((mean - weighted).abs() < 1e-6, "{row:?}: {mean} vs {weighted}");
        }
    }
    // merge carries the cells' pairs files; report prints the pooled table, one row per pair row.
    let merged = t.path().join("merged");
    let o = sgdor(&["merge", out.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for c in 0..4 {
        let p = format!("cells/{c:04}/pairs.csv");
        assert_eq!(std::fs::read(out.join(&p)).unwrap(), std::fs::read(merged.join(&p)).unwrap(), "{p}");
    }
    assert_eq!(std::fs::read(out.join("pairs.csv")).unwrap(), std::fs::read(merged.join("pairs.csv")).unwrap());
    let table = t.path().join("pairs-table.csv");
    let o = sgdor(&["report", merged.to_str().unwrap(), "--table", "push", "--out", table.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = String::from_utf8_lossy(&o.stdout);
    assert_eq!(md.lines().filter(|l| l.starts_with("| 1 |") || l.starts_with("| 2 |")).count(), pooled.len(), "{md}");
    assert_eq!(csv_maps(&table).len(), pooled.len());
}

/// `sgdor ARGS` must fail with exit 2 and a one-line error containing each of `needles`.
fn refused(args: &[&str], needles: &[&str]) {
    let o = sgdor(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
    for n in needles {
        assert!(e.contains(n), "{args:?}: no `{n}` in {e}");
    }
}

#[test]
fn a_renamed_or_missing_column_in_a_cell_file_is_refused_naming_file_and_column() {
    let (t, s) = setup();
    let done = t.path().join("done");
    sweep(&s, &done, &[]);
    let before = finals(&done);
    let (d, merged) = (done.to_str().unwrap(), t.path().join("merged"));
    let m = merged.to_str().unwrap();
    // A renamed column of a cell's push queries (read back by name).
    let q = done.join("cells/0001/queries.csv");
    let good = std::fs::read_to_string(&q).unwrap();
    assert!(good.starts_with("scene,fruit,direction,ranker,"), "{good}");
    std::fs::write(&q, good.replacen("gain1", "gain_1", 1)).unwrap();
    let file = Path::new("cells").join("0001").join("queries.csv");
    let file = file.to_str().unwrap();
    refused(&["merge", d, "--out", m], &[file, "missing column `gain1`", "`gain_1`"]);
    assert!(!merged.exists(), "merge wrote output");
    // The resumed sweep (every cell finished) refuses it the same way and leaves its tables.
    refused(&["sweep", s.to_str().unwrap(), "--out", d], &[file, "`gain1`"]);
    assert!(finals(&done) == before, "final files changed");
    std::fs::write(&q, &good).unwrap();
    // A record of a header-less cell file that lost its last field.
    let eq = done.join("cells/0002/eval_queries.csv");
    let text = std::fs::read_to_string(&eq).unwrap();
    let (first, rest) = text.split_once('\n').unwrap();
    std::fs::write(&eq, format!("{}\n{rest}", first.rsplit_once(',').unwrap().0)).unwrap();
    refused(&["merge", d, "--out", m], &["eval_queries.csv:1:", "missing column `r3`"]);
    assert!(!merged.exists(), "merge wrote output");
}

#[test]
fn bad_scenarios_are_one_line_errors_naming_the_key() {
    let t = tempfile::tempdir().unwrap();
    let base = "name = \"t\"\nseed = 1\nrankers = [\"random\"]\n";
    for (name, extra, needle) in [
        ("unknown", "colour = \"red\"\n", "colour"),
        ("nopath", "[sweep]\n\"plant.stems\" = [3, 6]\n", "plant.stems"),
        ("empty", "[sweep]\n\"plant.row.rows\" = []\n", "plant.row.rows"),
        ("wrongtype", "[sweep]\n\"cloud.voxel_size\" = [\"fine\"]\n", "cloud.voxel_size"),
        ("badranker", "", "psychic"),
        ("badpush", "[push]\ndistance = -0.05\n", "push.distance"),
        ("badminunion", "[push]\nmin_union = 1.5\n", "field `push.min_union`: 1.5 is outside [0, 1]"),
        ("badspeed", "[push]\nspeed = 0.0\n", "field `push.speed`"),
        ("badvalfraction", "val_fraction = 2.0\n", "field `val_fraction`: 2 is outside [0, 1]"),
        ("zeroscenes", "scenes = 0\n", "field `scenes`: 0 is outside [1, 1000000]"),
        ("badsplit", "[eval]\nsplit = \"test\"\n", "field `eval.split`: unknown split `test`; valid: val, train, all"),
        ("badbackend", "[push]\nbackend = \"bullet\"\n", "backend"),
        ("badleafmodel", "[sweep]\n\"push.leaf_model\" = [\"chain\", \"jelly\"]\n", "push.leaf_model"),
        ("mujocosoft", "[push]\nbackend = \"mujoco\"\nleaf_model = \"soft\"\n", "soft"),
        ("badrobot", "robot = \"/no/such.urdf\"\n", "robot"),
        ("badshard", "", "--shard"),
    ] {
        let p = t.path().join(format!("{name}.toml"));
        let text = if name == "badranker" { base.replace("random", "psychic") } else { format!("{base}{extra}") };
        std::fs::write(&p, text).unwrap();
        let out = t.path().join(format!("out-{name}"));
        let mut args = vec!["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()];
        if name == "badshard" {
            args.extend(["--shard", "2/2"]);
        }
        let o = sgdor(&args);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains(needle), "{name}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{name}: {e}");
        assert!(!out.exists(), "{name}: output folder created");
    }
}

#[cfg(feature = "learn")]
#[test]
fn training_sweep_evaluates_its_models_and_reports_table_ii() {
    let t = tempfile::tempdir().unwrap();
    let s = t.path().join("tr.toml");
    std::fs::write(
        &s,
        "name = \"tr\"\nseed = 1\nscenes = 3\nval_fraction = 0.34\nrankers = [\"silhouette\"]\n[plant.row]\nrows = 1\nstems_per_row = 2\n[push]\nenabled = false\n[train]\nenabled = true\nepochs = 1\n[sweep]\n\"train.variant\" = [\"M0\", \"B0\"]\n",
    )
    .unwrap();
    let out = t.path().join("out");
    sweep(&s, &out, &[]);
    let eval = std::fs::read_to_string(out.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().filter(|l| l.contains(",model:cell,")).count(), 2, "{eval}");
    assert!(out.join("cells/0001/model/model.safetensors").is_file());
    let table = t.path().join("t2.csv");
    let o = sgdor(&["report", out.to_str().unwrap(), "--table", "2", "--out", table.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&table).unwrap();
    assert!(
        text.lines().nth(1).unwrap().starts_with("B0,") && text.lines().nth(2).unwrap().starts_with("M0,"),
        "{text}"
    );
    // A rerun finds both cells finished (training included) and rewrites identical tables.
    let before = std::fs::read(out.join("eval.csv")).unwrap();
    let o = sweep(&s, &out, &[]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 cells run, 2 already finished"));
    assert_eq!(before, std::fs::read(out.join("eval.csv")).unwrap());
    // The trained models are drawn on the NDCG@3 charts beside the scenario's rankers (they are
    // not pushed, so no gain@1 chart exists here).
    let r = sgdor::sweep::run_sweep(&sgdor::sweep::SweepOptions {
        scenario: s.clone(),
        out: Some(out.clone()),
        jobs: None,
        shard: None,
        progress: false,
        allow_large: false,
    })
    .unwrap();
    assert_eq!(r.ran, 0);
    let names = |labels: Vec<&str>| labels.iter().map(|l| l.to_string()).collect::<Vec<_>>();
    let bars = r.plots.bars.iter().find(|b| b.file == "ndcg3_by_ranker.png").expect("ndcg3 bars");
    assert_eq!(names(bars.bars.iter().map(|b| b.label.as_str()).collect()), ["silhouette", sgdor::sweep::CELL_RANKER]);
    let line = r.plots.lines.iter().find(|l| l.file == "ndcg3_vs_train_variant.png").expect("ndcg3 line chart");
    let series: Vec<&str> = line.series.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names(series), ["silhouette", sgdor::sweep::CELL_RANKER]);
    let model = &line.series[1].1;
    assert!(model.iter().all(|e| e.as_ref().is_some_and(|e| (0.0..=1.0).contains(&e.mean))), "{model:?}");
    assert!(r.plots.bars.iter().all(|b| b.file != "gain1_by_ranker.png"));
}

#[cfg(feature = "learn")]
#[test]
fn a_training_sweep_pushes_its_model_and_lets_it_pick_in_episodes() {
    let t = tempfile::tempdir().unwrap();
    let s = t.path().join("trp.toml");
    std::fs::write(
        &s,
        "name = \"trp\"\nseed = 1\nscenes = 3\nval_fraction = 0.34\nrankers = [\"random\"]\n[plant.row]\nrows = 1\nstems_per_row = 2\n[push]\nqueries_per_scene = 2\n[train]\nenabled = true\nepochs = 1\n[episode]\nmax_pushes = 1\nqueries_per_scene = 1\n",
    )
    .unwrap();
    let out = t.path().join("out");
    sweep(&s, &out, &[]);
    let cell = sgdor::sweep::CELL_RANKER;
    // The push benchmark ranks the same queries with the cell's model as with the scenario's
    // rankers, under the name of its evaluation rows.
    let queries = csv_maps(&out.join("cells/0000/queries.csv"));
    let of = |r: &str| queries.iter().filter(|q| q["ranker"] == r).count();
    assert!(of(cell) > 0 && of(cell) == of("random"), "{} model:cell, {} random", of(cell), of("random"));
    let summary = csv_maps(&out.join("summary.csv"));
    let names: Vec<&str> = summary.iter().map(|r| r["ranker"].as_str()).collect();
    assert_eq!(names, ["random", "sim-oracle", cell]);
    assert!(summary[2]["gain1"].parse::<f64>().is_ok_and(|g| g.is_finite()), "{:?}", summary[2]);
    let pairs = csv_maps(&out.join("pairs.csv"));
    assert!(pairs.iter().any(|r| r["ranker_a"] == "random" && r["ranker_b"] == cell && r["metric"] == "gain@1"));
    // In episodes it picks after the scenario's rankers, before greedy-sim.
    let pooled = csv_maps(&out.join("episode_summary.csv"));
    let pickers: Vec<&str> = pooled.iter().map(|r| r["ranker"].as_str()).collect();
    assert_eq!(pickers, ["random", cell, "greedy-sim"]);
    assert!(csv_maps(&out.join("episodes.csv")).iter().any(|r| r["ranker"] == cell));
}

#[cfg(feature = "learn")]
#[test]
fn a_training_scenario_needs_no_ranker_of_its_own_and_an_untrained_one_does() {
    let t = tempfile::tempdir().unwrap();
    let s = t.path().join("t0.toml");
    let text = |train: bool| {
        format!(
            "name = \"t0\"\nseed = 1\nscenes = 3\nval_fraction = 0.34\nrankers = []\n[plant.row]\nrows = 1\nstems_per_row = 2\n[push]\nqueries_per_scene = 2\n[train]\nenabled = {train}\nepochs = 1\n"
        )
    };
    // Without training there is nothing to rank: refused before any cell runs, naming the key.
    std::fs::write(&s, text(false)).unwrap();
    let out = t.path().join("refused");
    let o = sgdor(&["sweep", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("field `rankers`: name at least one ranker"), "{err}");
    assert!(!out.join("cells").exists());
    // Training: the cell's model is evaluated and pushed alone, beside the sim-oracle.
    std::fs::write(&s, text(true)).unwrap();
    let out = t.path().join("out");
    sweep(&s, &out, &[]);
    let cell = sgdor::sweep::CELL_RANKER;
    let eval = csv_maps(&out.join("eval.csv"));
    assert!(!eval.is_empty() && eval.iter().all(|r| r["ranker"] == cell), "{eval:?}");
    let summary = csv_maps(&out.join("summary.csv"));
    let names: Vec<&str> = summary.iter().map(|r| r["ranker"].as_str()).collect();
    assert_eq!(names, ["sim-oracle", cell]);
    let pairs = csv_maps(&out.join("pairs.csv"));
    assert!(pairs.iter().any(|r| r["ranker_a"] == "sim-oracle" && r["ranker_b"] == cell && r["metric"] == "gain@1"));
}

#[cfg(feature = "learn")]
#[test]
fn a_training_sweep_checks_its_init_model_before_any_cell_runs() {
    let t = tempfile::tempdir().unwrap();
    let s = t.path().join("ti.toml");
    let out = t.path().join("out");
    let text = |init: &str| {
        format!(
            "name = \"ti\"\nseed = 1\nscenes = 2\nrankers = [\"silhouette\"]\n[push]\nenabled = false\n[train]\nenabled = true\nepochs = 1\ninit = \"{init}\"\n"
        )
    };
    std::fs::write(&s, text(&t.path().join("none").display().to_string())).unwrap();
    let o = sgdor(&["sweep", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("field `train.init`") && e.contains("no such model folder"), "{e}");
    assert!(!out.exists(), "a refused sweep wrote {}", out.display());
    // A model of another network (B0) is refused the same way, naming both variants.
    let b0 = t.path().join("b0");
    sgdor::model::Model::new(&sgdor::model::ModelConfig::cpu().with_variant("B0").unwrap(), 0)
        .unwrap()
        .save(&b0)
        .unwrap();
    std::fs::write(&s, text(&b0.display().to_string())).unwrap();
    let o = sgdor(&["sweep", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("field `train.init`") && e.contains("variant B0") && e.contains("variant M0"), "{e}");
    assert!(!out.exists());
}

/// Every file under `dir` (relative path, bytes), the lock file aside.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<(PathBuf, Vec<u8>)> = walk(dir)
        .into_iter()
        .filter(|p| p.is_file() && p.file_name().is_some_and(|n| n != ".sgdor.lock"))
        .map(|p| (p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

/// Asserts two trees hold the same files with the same bytes, naming the first that differs.
fn same_tree(a: &[(PathBuf, Vec<u8>)], b: &[(PathBuf, Vec<u8>)], what: &str) {
    let names = |t: &[(PathBuf, Vec<u8>)]| t.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(a), names(b), "{what}: the file lists differ");
    for ((p, x), (_, y)) in a.iter().zip(b) {
        assert!(x == y, "{what}: {} differs", p.display());
    }
}

/// The validation fraction a dataset's manifest records, as text.
fn cell_manifest_val_fraction(ds: &Path) -> String {
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(ds.join("manifest.json")).unwrap()).unwrap();
    m["val_fraction"].as_f64().unwrap().to_string()
}

#[test]
fn cells_with_the_same_plants_share_one_dataset_equal_to_generating_it() {
    use std::os::unix::fs::MetadataExt;
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("shared.toml");
    // Two cells that differ only in the evaluated split: same plants, one generation.
    std::fs::write(
        &scenario,
        "name = \"shared\"\nseed = 4\nscenes = 2\nrankers = [\"silhouette\"]\n[push]\nenabled = false\n[sweep]\n\"eval.split\" = [\"train\", \"all\"]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    sweep(&scenario, &out, &[]);
    let (a, b) = (out.join("cells/0000/dataset"), out.join("cells/0001/dataset"));
    let ta = tree(&a);
    assert!(!ta.is_empty());
    same_tree(&ta, &tree(&b), "cell 1's dataset against cell 0's");
    let m = |p: &Path| std::fs::metadata(p.join("scenes/00000/cloud.ply")).unwrap();
    assert_eq!(m(&a).ino(), m(&b).ino(), "cell 1's cloud is not a link to the shared one");
    assert!(!out.join("datasets").exists(), "the shared cache is left behind");
    // The shared dataset is the one `sgdor generate` makes with the cell's seed.
    let cell: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("cells/0000/cell.json")).unwrap()).unwrap();
    let seed = cell["seed"].as_u64().unwrap().to_string();
    let alone = dir.path().join("alone");
    let val = cell_manifest_val_fraction(&a);
    let o = sgdor(&[
        "generate",
        "--scenes",
        "2",
        "--seed",
        &seed,
        "--val-fraction",
        &val,
        "--out",
        alone.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    same_tree(&ta, &tree(&alone), "the shared dataset against `sgdor generate`");
    // A cell made again later (its group's cache gone) regenerates the same data and outputs.
    let before = finals(&out);
    std::fs::remove_file(out.join("cells/0001/cell.json")).unwrap();
    std::fs::remove_dir_all(&b).unwrap();
    sweep(&scenario, &out, &[]);
    same_tree(&ta, &tree(&b), "cell 1's dataset made again");
    assert!(finals(&out) == before, "the final tables changed when cell 1 was made again");
}

#[test]
fn a_sweep_pools_its_cells_episodes_and_merge_carries_them() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("loop.toml");
    std::fs::write(
        &scenario,
        "name = \"loop\"\nseed = 11\nseeds = 2\nscenes = 1\nrankers = [\"oracle-exclusive\", \"random\"]\n[push]\nenabled = false\n[episode]\nmax_pushes = 2\nqueries_per_scene = 2\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = sweep(&scenario, &out, &[]);
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(printed.contains("episode_summary.csv"), "{printed}");
    // episodes.csv: every cell's pushes, after the cell columns.
    let steps = csv_maps(&out.join("episodes.csv"));
    let cell_steps: usize =
        (0..2).map(|c| csv_maps(&out.join(format!("cells/{c:04}/episode/episodes.csv"))).len()).sum();
    assert_eq!(steps.len(), cell_steps);
    assert!(steps.iter().all(|r| r.contains_key("cell") && r.contains_key("replicate")));
    // episode_summary.csv pools the two replicate cells: its counts are their sums and its
    // success@1 the episode-weighted mean of theirs.
    let pooled = csv_maps(&out.join("episode_summary.csv"));
    let cells: Vec<Vec<std::collections::HashMap<String, String>>> =
        (0..2).map(|c| csv_maps(&out.join(format!("cells/{c:04}/episode/summary.csv")))).collect();
    let num = |m: &std::collections::HashMap<String, String>, k: &str| m[k].parse::<f64>().unwrap();
    for ranker in ["oracle-exclusive", "random", "greedy-sim"] {
        let p = pooled.iter().find(|r| r["ranker"] == ranker).unwrap_or_else(|| panic!("{ranker} missing"));
        assert_eq!(p["cells"], "2");
        let per: Vec<&std::collections::HashMap<String, String>> =
            cells.iter().map(|c| c.iter().find(|r| r["ranker"] == ranker).unwrap()).collect();
        let n: f64 = per.iter().map(|r| num(r, "episodes")).sum();
        assert_eq!(num(p, "episodes"), n);
        assert!(n > 0.0, "no {ranker} episodes");
        // (outcomes.csv rounds U to 6 decimals: the pooled means may differ by that rounding.)
        for f in ["success@1", "pushes_to_reveal", "final_union"] {
            let weighted: f64 = per.iter().map(|r| num(r, "episodes") * num(r, f)).sum::<f64>() / n;
            assert!((num(p, f) - weighted).abs() < 2e-6, "{ranker} {f}: pooled {} vs {weighted}", p[f]);
        }
        assert!(num(p, "success@1") <= num(p, "success@2") + 1e-12);
    }
    let pairs = csv_maps(&out.join("episode_pairs.csv"));
    assert!(
        pairs
            .iter()
            .any(|r| r["ranker_a"] == "oracle-exclusive" && r["ranker_b"] == "random" && r["metric"] == "success")
    );
    assert!(out.join("episode_success.png").is_file());
    // Shards merged give the same bytes.
    let (s0, s1, merged) = (dir.path().join("s0"), dir.path().join("s1"), dir.path().join("merged"));
    sweep(&scenario, &s0, &["--shard", "0/2"]);
    sweep(&scenario, &s1, &["--shard", "1/2"]);
    let o = sgdor(&["merge", s0.to_str().unwrap(), s1.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["episodes.csv", "episode_summary.csv", "episode_pairs.csv"] {
        assert!(
            std::fs::read(out.join(f)).unwrap() == std::fs::read(merged.join(f)).unwrap(),
            "{f} differs after merge"
        );
    }
}
