//! Consumers on observations: unobserved leaves rank last, an observation that sees everything
//! scores as the complete cloud, a split leaf maps back to its organ, training on observations,
//! a missing observation is a one-line error, and a sweep with `[observe]`.

use sgdor::dataset::scene_file::read_labels;
use sgdor::dataset::{
    GenerateOptions, GeneratorConfig, ObservedScene, SplitChoice, generate_dataset, load_scene, scene_dir_name,
};
use sgdor::graph::nodes::{ground_truth_class, nodes_from_cloud};
use sgdor::observe::run::{ObserveOptions, observation_dir, observe_dataset};
use sgdor::observe::{NoiseConfig, observe_dataset_with};
use sgdor::occlusion::{K, LabelVariant};
use sgdor::plant::config::CountSpan;
use sgdor::rank::eval::{EvalOptions, EvalOutput, QueryResult, evaluate};
use sgdor::rank::{Ranker, SceneInput, baseline::NearestRanker};
use std::path::{Path, PathBuf};

use crate::common::{sgdor, without, write_observation};

/// One row of two stems: small scenes an observation can see completely.
fn small_rows() -> GeneratorConfig {
    let mut c = GeneratorConfig::default();
    c.plant.row.rows = CountSpan(1, 1);
    c.plant.row.stems_per_row = CountSpan(2, 2);
    c
}

fn generate(dir: &Path, scenes: u32, seed: u64, config: GeneratorConfig) -> PathBuf {
    let mut o = GenerateOptions::new(dir.join("ds"), scenes, seed);
    o.config = config;
    o.val_fraction = 0.34;
    generate_dataset(&o).unwrap();
    o.out
}

fn eval(dir: &Path, rankers: &[String], observation: Option<&str>) -> EvalOutput {
    evaluate(&EvalOptions {
        dir: dir.to_path_buf(),
        rankers: rankers.to_vec(),
        split: SplitChoice::All,
        variant: LabelVariant::Zbuf,
        observation: observation.map(str::to_string),
        queries_of: None,
        progress: false,
    })
    .unwrap()
}

fn observe(dir: &Path, name: &str, views: &str, camera: &str, segmentation: &str) -> ObserveOptions {
    ObserveOptions {
        dir: dir.to_path_buf(),
        views: views.to_string(),
        camera: camera.to_string(),
        segmentation: segmentation.to_string(),
        name: name.to_string(),
        config: None,
        images: false,
        split: sgdor::dataset::SplitChoice::All,
        progress: false,
    }
}

/// The shipped checkpoint as a ranker name, where this build has the network.
fn shipped_model() -> Vec<String> {
    if cfg!(feature = "learn") {
        vec![format!("model:{}", Path::new(env!("CARGO_MANIFEST_DIR")).join("models/sgdor-cpu").display())]
    } else {
        Vec::new()
    }
}

#[test]
fn an_unobserved_candidate_ranks_last_for_every_ranker_held_to_the_cloud() {
    let t = tempfile::tempdir().unwrap();
    let ds = generate(t.path(), 1, 8, GeneratorConfig::default());
    let sd = ds.join("scenes").join(scene_dir_name(0));
    let loaded = load_scene(&sd).unwrap();
    let labels = read_labels(&sd, &loaded.file, LabelVariant::Zbuf).unwrap();
    // The leaf with the largest mass of any query: the oracle ranks it first there.
    let (fruit, k, leaf) = labels
        .fruits
        .iter()
        .flat_map(|f| (0..K).flat_map(move |k| f.candidates.iter().map(move |c| (f.fruit, k, c.leaf, c.mass[k]))))
        .max_by(|a, b| a.3.total_cmp(&b.3))
        .map(|(f, k, l, _)| (f, k, l))
        .unwrap();
    write_observation(&sd, "hidden", &without(&loaded.cloud, leaf), &|i| i);
    let mut rankers: Vec<String> =
        ["silhouette", "frontal", "nearest", "random", "oracle-mass-observed", "oracle-exclusive-observed"]
            .map(String::from)
            .to_vec();
    rankers.extend(shipped_model());
    rankers.push("oracle-mass".into());
    let top = |q: &QueryResult| q.ranked[0].0;
    let on_complete = eval(&ds, &rankers, None);
    let query =
        |r: &EvalOutput, i: usize| r.queries[i].iter().find(|q| q.fruit == fruit && q.direction == k).cloned().unwrap();
    // On the complete cloud the silhouette ranks the leaf above others in that query, so the
    // rule has something to change.
    let sil = query(&on_complete, 0);
    let at = sil.ranked.iter().position(|x| x.0 == leaf).unwrap();
    assert!(at + 1 < sil.ranked.len(), "{:?}", sil.ranked);
    let r = eval(&ds, &rankers, Some("hidden"));
    assert_eq!(r.coverage.fruits, r.coverage.fruits_seen, "every fruit is seen");
    assert_eq!(
        r.coverage.candidates - r.coverage.candidates_seen,
        labels.fruits.iter().filter(|f| f.candidates.iter().any(|c| c.leaf == leaf)).count()
    );
    let mut checked = 0;
    for (i, name) in rankers.iter().enumerate() {
        for q in r.queries[i].iter().filter(|q| q.candidates.iter().any(|c| c.leaf == leaf)) {
            if name == "oracle-mass" {
                continue;
            }
            let (last, score) = *q.ranked.last().unwrap();
            assert!(last == leaf && score.is_nan(), "{name}: fruit {} k {}: {:?}", q.fruit, q.direction, q.ranked);
            checked += 1;
        }
    }
    assert!(checked >= (rankers.len() - 1) * K, "{checked} queries checked");
    // The full oracle still ranks it first: it is the bound of the metric, not of what is seen.
    let oracle = rankers.len() - 1;
    assert_eq!(top(&query(&r, oracle)), leaf);
    assert_eq!(r.rows[oracle].ndcg3, Some(1.0));
    assert!(r.rows[4].ndcg3.unwrap() < 1.0, "the observed oracle loses the hidden leaf");
}

#[test]
fn an_observation_that_sees_everything_scores_as_the_complete_cloud() {
    let t = tempfile::tempdir().unwrap();
    let ds = generate(t.path(), 2, 5, small_rows());
    let mut rankers: Vec<String> =
        ["silhouette", "frontal", "nearest", "random", "oracle-mass-observed"].map(String::from).to_vec();
    rankers.extend(shipped_model());
    let complete = eval(&ds, &rankers, None);
    // The complete cloud itself, as an observation: the same rows exactly.
    for i in 0..2 {
        let sd = ds.join("scenes").join(scene_dir_name(i));
        write_observation(&sd, "copy", &load_scene(&sd).unwrap().cloud, &|i| i);
    }
    let copy = eval(&ds, &rankers, Some("copy"));
    assert_eq!(copy.rows, complete.rows);
    assert_eq!(copy.queries, complete.queries);
    // A real gt observation from every side, noise-free, up to grazing incidence: it sees nearly
    // all of the surface. Its points are means of pixel hits, not of surface samples, and ~0.5 %
    // of the surface (inside leaf clusters) stays hidden, so the figures agree within tolerance,
    // not exactly.
    let views = t.path().join("views.toml");
    std::fs::write(
        &views,
        "[aisle]\nsides = \"both\"\ndistance = 0.5\nspacing_along = 0.12\nspacing_height = 0.12\n\
         [query]\ndistance = 0.3\nmin_union = 0.0\n",
    )
    .unwrap();
    let exact = sgdor::observe::run::ObserveConfig {
        noise: NoiseConfig { gaussian: false, max_incidence_deg: 89.9, ..NoiseConfig::default() },
        ..Default::default()
    };
    let rep = observe_dataset_with(&observe(&ds, "all", views.to_str().unwrap(), "d435", "gt"), Some(&exact)).unwrap();
    for c in 0..4 {
        assert!(rep.totals.seen_fraction(c) > 0.97, "class {c}: {}", rep.totals.seen_fraction(c));
    }
    let seen = eval(&ds, &rankers, Some("all"));
    assert_eq!(seen.coverage.fruits_seen, seen.coverage.fruits);
    assert_eq!(seen.coverage.candidates_seen, seen.coverage.candidates);
    for (a, b) in complete.rows.iter().zip(&seen.rows) {
        assert_eq!((a.queries, a.pairs), (b.queries, b.pairs));
        let near = |x: Option<f64>, y: Option<f64>, tol: f64, what: &str| match (x, y) {
            (Some(x), Some(y)) => assert!((x - y).abs() <= tol, "{}: {what} {x} vs {y}", a.ranker),
            (x, y) => assert_eq!(x.is_some(), y.is_some(), "{}: {what}", a.ranker),
        };
        near(a.ndcg3, b.ndcg3, 0.01, "NDCG@3");
        near(a.r1, b.r1, 0.05, "R@1");
        near(a.mae_high, b.mae_high, 0.02, "MAE U_high");
        near(a.occl_dir_f1, b.occl_dir_f1, 0.05, "Occl Dir F1");
        near(a.mae_dc, b.mae_dc, 0.002, "MAE Δc");
    }
}

#[test]
fn a_leaf_split_by_noisy_segmentation_maps_back_to_its_organ() {
    let t = tempfile::tempdir().unwrap();
    let ds = generate(t.path(), 3, 3, GeneratorConfig::default());
    observe_dataset(&observe(&ds, "noisy", "aisle", "d405", "noisy")).unwrap();
    let mut found = 0;
    for i in 0..3 {
        let sd = ds.join("scenes").join(scene_dir_name(i));
        let loaded = load_scene(&sd).unwrap();
        let all = read_labels(&sd, &loaded.file, LabelVariant::Zbuf).unwrap();
        let seen = ObservedScene::load(&sd, &loaded.cloud, Some("noisy")).unwrap();
        let (labels, _) = sgdor::rank::eval::seen_queries(&all, &seen);
        let nodes = nodes_from_cloud(&seen.cloud, &ground_truth_class);
        let input = SceneInput { index: i, loaded: &loaded, labels: &labels, seen: &seen, nodes: &nodes };
        for f in &labels.fruits {
            let fruit = input.fruit_node(f.fruit).unwrap().centroid;
            let r = NearestRanker.rank_query(&input, f, 0).unwrap();
            for (j, c) in f.candidates.iter().enumerate() {
                let pieces = seen.instances_of(c.leaf);
                if pieces.len() < 2 {
                    continue;
                }
                // Every piece is an instance of its own whose organ is the leaf.
                for &p in pieces {
                    assert_eq!(seen.organ_of(p), Some(c.leaf));
                    assert!(seen.cloud.instance.contains(&p));
                }
                // The leaf scores its best piece.
                let best = pieces
                    .iter()
                    .map(|&p| -((input.node(p).unwrap().centroid - fruit).length() as f64))
                    .fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(r.scores[j], best, "fruit {} leaf {}", f.fruit, c.leaf);
                found += 1;
            }
        }
        // The network's supervision: one query slot per piece, each carrying the leaf's labels.
        #[cfg(feature = "learn")]
        {
            let src = sgdor::model::input::source_from_view(i, &loaded, &seen, Some(&labels)).unwrap();
            let tg = src.targets.as_ref().unwrap();
            for (ft, f) in tg.fruits.iter().zip(&labels.fruits) {
                assert_eq!(ft.fruit, f.fruit);
                for (j, c) in f.candidates.iter().enumerate() {
                    let slots: Vec<usize> = (0..ft.leaves.len()).filter(|&s| ft.candidate[s] == j).collect();
                    let want = seen.instances_of(c.leaf).len().max(1);
                    assert_eq!(slots.len(), want, "fruit {} leaf {}", f.fruit, c.leaf);
                    for &s in &slots {
                        assert_eq!(ft.mass[s], c.mass);
                        if let Some(n) = ft.leaves[s] {
                            assert_eq!(seen.organ_of(src.nodes[n].instance), Some(c.leaf));
                            assert_eq!(tg.class[n], 1, "a leaf piece's class is its organ's");
                        }
                    }
                }
            }
        }
    }
    assert!(found > 0, "no candidate leaf was split: the test saw nothing");
}

#[test]
fn a_missing_observation_is_one_line_naming_the_scene_and_nothing_is_written() {
    let t = tempfile::tempdir().unwrap();
    let ds = generate(t.path(), 2, 4, small_rows());
    let d = ds.to_str().unwrap();
    let out = t.path().join("e.csv");
    let check = |o: std::process::Output, what: &str| {
        let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert_eq!(err.lines().count(), 1, "{what}: {err}");
        assert!(err.starts_with("error: --observation: ") && err.contains("missing-name"), "{what}: {err}");
        assert!(err.contains(&format!("scenes/{}", scene_dir_name(0))), "{what}: {err}");
    };
    check(
        sgdor(&[
            "eval",
            d,
            "--split",
            "all",
            "--ranker",
            "random",
            "--observation",
            "missing-name",
            "--out",
            out.to_str().unwrap(),
        ]),
        "eval",
    );
    assert!(!out.exists());
    let sd = ds.join("scenes").join(scene_dir_name(0));
    let g = t.path().join("g.json");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/sgdor-cpu");
    if cfg!(feature = "learn") {
        let m = t.path().join("m");
        check(
            sgdor(&["train", d, "--observation", "missing-name", "--epochs", "1", "--out", m.to_str().unwrap()]),
            "train",
        );
        assert!(!m.exists());
        check(
            sgdor(&[
                "predict",
                sd.to_str().unwrap(),
                "--observation",
                "missing-name",
                "--model",
                model.to_str().unwrap(),
                "--out",
                g.to_str().unwrap(),
            ]),
            "predict",
        );
        assert!(!g.exists());
    }
    // A bad name is refused the same way.
    let o = sgdor(&["eval", d, "--ranker", "random", "--observation", "../up", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.starts_with("error: --observation: `../up`"), "{err}");
    assert!(!out.exists());
}

#[cfg(feature = "learn")]
#[test]
fn training_on_an_observation_runs_and_its_loss_falls() {
    use sgdor::model::input::{Augment, sample_points};
    use sgdor::model::losses::Stage;
    use sgdor::model::net::PreparedBatch;
    use sgdor::model::{Model, ModelConfig};
    use sgdor::train::optim::AdamW;
    use sgdor::train::{TrainOptions, data, train, train_step};

    let t = tempfile::tempdir().unwrap();
    let ds = generate(t.path(), 3, 11, small_rows());
    // The observation item 6 trains on: one-sided aisle scans, D405, noisy segmentation.
    observe_dataset(&observe(&ds, "aisle-noisy", "aisle", "d405", "noisy")).unwrap();
    let m = sgdor::dataset::manifest::read_manifest(&ds).unwrap();
    let src = data::load_observed_sources(&ds, &m, &[0], Some("aisle-noisy")).unwrap().remove(0);
    let complete = data::load_sources(&ds, &m, &[0]).unwrap().remove(0);
    assert!(
        src.nodes.len() != complete.nodes.len() || src.points != complete.points,
        "the network sees the observation"
    );
    // A narrow network, a few steps at a high rate on the one observed scene: the loss falls.
    let mut cfg = ModelConfig::cpu();
    cfg.train.batch = 1;
    cfg.encoder.points = 32;
    cfg.encoder.levels[0].npoint = 8;
    cfg.encoder.global_mlp = vec![64, 64];
    cfg.local_hidden = 32;
    cfg.gnn_layers = 2;
    cfg.gnn_hidden = 32;
    cfg.head_hidden = 32;
    cfg.dropout = 0.0;
    cfg.occlusion.layers = 1;
    cfg.occlusion.width = 32;
    cfg.occlusion.heads = 2;
    cfg.occlusion.ffn = 64;
    cfg.occlusion.attn_dim = 32;
    let model = Model::new(&cfg, 0).unwrap();
    let mut opt = AdamW::new(&model.vs, cfg.train.betas, cfg.train.adam_eps, cfg.train.weight_decay);
    let pts = sample_points(&src, cfg.encoder.points, Augment::NONE, 5);
    let b = PreparedBatch::new(&cfg, vec![src.clone()], vec![pts]);
    let w = data::class_weights(std::slice::from_ref(&src));
    let (_, first) = train_step(&model, &mut opt, &b, Stage::Full, 1e-2, &w).unwrap();
    let mut last = first;
    for _ in 1..25 {
        last = train_step(&model, &mut opt, &b, Stage::Full, 1e-2, &w).unwrap().1;
    }
    assert!(last < 0.5 * first, "loss {first} → {last}");
    // `train` on the observation: two epochs, the observation recorded, a resume on the complete
    // clouds refused.
    cfg.train.epochs = 2;
    cfg.train.geom_from = 0;
    cfg.train.full_from = 1;
    cfg.train.val_scenes = 1;
    let out = t.path().join("m");
    let opts = |observation: Option<&str>, resume| TrainOptions {
        dataset: ds.clone(),
        observation: observation.map(str::to_string),
        out: out.clone(),
        cfg: cfg.clone(),
        resume,
        init: None,
        progress: false,
        stop_after_epochs: Some(1),
    };
    let r = train(&opts(Some("aisle-noisy"), false)).unwrap();
    assert!(r.last_total.is_finite() && r.last_val.is_some());
    let state = std::fs::read_to_string(out.join("state.json")).unwrap();
    assert!(state.contains("\"observation\": \"aisle-noisy\""), "{state}");
    let e = train(&opts(None, true)).unwrap_err();
    assert!(e.to_string().contains("not the complete clouds"), "{e}");
    let r = train(&TrainOptions { stop_after_epochs: None, ..opts(Some("aisle-noisy"), true) }).unwrap();
    assert_eq!(r.epochs, 2);
    // The trained model ranks the observation; eval reports its offset and extent errors there.
    let e = eval(&ds, &[format!("model:{}", out.display())], Some("aisle-noisy"));
    assert!(e.rows[0].ndcg3.is_some() && e.rows[0].mae_dc.is_some() && e.rows[0].mae_de.is_some(), "{:?}", e.rows[0]);
}

#[test]
fn a_scenario_with_observe_sweeps_segmentation_byte_deterministically() {
    let t = tempfile::tempdir().unwrap();
    let scenario = t.path().join("o.toml");
    std::fs::write(
        &scenario,
        r#"
name = "o"
seed = 4
scenes = 2
rankers = ["oracle-mass-observed", "silhouette", "frontal", "random"]
[plant.row]
rows = 1
stems_per_row = 2
[push]
enabled = false
[observe]
views = "aisle"
camera = "d405"
[observe.rates]
merge_probability = 0.5
[sweep]
"observe.segmentation" = ["gt", "noisy"]
"#,
    )
    .unwrap();
    let run = |out: &Path, jobs: &str| {
        let o = sgdor(&["sweep", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", jobs]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (a, b) = (t.path().join("a"), t.path().join("b"));
    run(&a, "1");
    run(&b, "2");
    let files = |root: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        let mut v = Vec::new();
        let mut stack = vec![root.to_path_buf()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    v.push((p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&p).unwrap()));
                }
            }
        }
        v.sort();
        v
    };
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa.iter().map(|f| &f.0).collect::<Vec<_>>(), fb.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((p, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(x == y, "{} differs between --jobs 1 and 2", p.display());
    }
    // Each cell observed its dataset with its own segmentation, and ranked on it.
    for (cell, seg) in [(0, "gt"), (1, "noisy")] {
        let s = a.join(format!("cells/{cell:04}/dataset/scenes/00000/observed/cell/settings.json"));
        let text = std::fs::read_to_string(&s).unwrap();
        assert!(text.contains(&format!("\"{seg}\"")), "{}: {text}", s.display());
    }
    let eval = std::fs::read_to_string(a.join("eval.csv")).unwrap();
    let rows: Vec<&str> = eval.lines().skip(1).collect();
    assert_eq!(rows.len(), 8, "{eval}");
    assert!(
        rows[..4].iter().all(|r| r.starts_with("0,gt,0,")) && rows[4..].iter().all(|r| r.starts_with("1,noisy,0,"))
    );
    // Merged leaves are lost to the observed oracle under the noisy segmentation only.
    let ndcg = |r: &str| r.split(',').nth(9).unwrap().parse::<f64>().unwrap();
    assert_eq!(ndcg(rows[0]), 1.0);
    assert!(ndcg(rows[4]) < 1.0, "{}", rows[4]);
    // A bad key is refused naming it.
    std::fs::write(&scenario, "name = \"o\"\nseed = 4\nrankers = [\"random\"]\n[observe]\ncamera = \"d999\"\n")
        .unwrap();
    let o = sgdor(&["sweep", scenario.to_str().unwrap(), "--out", t.path().join("c").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("observe.camera") && err.contains("d999"), "{err}");
}

#[test]
fn a_scenario_sweeps_the_observation_key_from_the_complete_clouds_to_an_observation() {
    let t = tempfile::tempdir().unwrap();
    let scenario = t.path().join("k.toml");
    let head = r#"
name = "k"
seed = 4
scenes = 2
rankers = ["oracle-mass-observed", "silhouette", "random"]
[plant.row]
rows = 1
stems_per_row = 2
[push]
enabled = false
"#;
    let run = |text: &str, out: &Path| {
        std::fs::write(&scenario, text).unwrap();
        let o = sgdor(&["sweep", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(out.join("eval.csv")).unwrap()
    };
    // No [observe] section: `observation` names an observation made with the defaults.
    let swept = run(&format!("{head}[sweep]\nobservation = [\"complete\", \"aisle\"]\n"), &t.path().join("s"));
    let complete = run(head, &t.path().join("c"));
    let observed = run(&format!("observation = \"aisle\"\n{head}"), &t.path().join("o"));
    let rows = |csv: &str| csv.lines().skip(1).map(str::to_string).collect::<Vec<_>>();
    let (swept, complete, observed) = (rows(&swept), rows(&complete), rows(&observed));
    assert_eq!((swept.len(), complete.len(), observed.len()), (6, 3, 3), "{swept:?}");
    // A cell's rows are those of the unswept scenario with its value, after the axis columns
    // (`cell, observation, replicate` against `cell, replicate`).
    let tail = |r: &str, skip: usize| r.splitn(skip + 1, ',').nth(skip).unwrap().to_string();
    for (i, r) in swept.iter().enumerate() {
        let (want, prefix) = if i < 3 { (&complete[i], "0,complete,0,") } else { (&observed[i - 3], "1,aisle,0,") };
        assert!(r.starts_with(prefix), "{r}");
        assert_eq!(tail(r, 3), tail(want, 2), "cell row {i}");
    }
    assert_ne!(tail(&swept[1], 3), tail(&swept[4], 3), "silhouette sees something else on the observation");
    let obs = |cell: &str| t.path().join(format!("s/cells/{cell}/dataset/scenes/00000/observed"));
    assert!(!obs("0000").exists());
    let settings = std::fs::read_to_string(obs("0001").join("aisle/settings.json")).unwrap();
    assert!(settings.contains("\"d405\""), "{settings}");
    // `complete` is no observation's name; an observation key is checked like `observe.name`.
    for (top, end, needle) in
        [("observation = \"../x\"\n", "", "observation"), ("", "[observe]\nname = \"complete\"\n", "observe.name")]
    {
        std::fs::write(&scenario, format!("{top}{head}{end}")).unwrap();
        let o = sgdor(&["sweep", scenario.to_str().unwrap(), "--out", t.path().join("bad").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.code() == Some(2) && err.contains(needle) && err.lines().count() == 1, "{needle}: {err}");
        assert!(!t.path().join("bad").exists(), "{needle}");
    }
    // On the command line `--observation complete` is the complete clouds.
    let ds = t.path().join("c/cells/0000/dataset");
    let (a, b) = (t.path().join("a.csv"), t.path().join("b.csv"));
    for (out, extra) in [(&a, None), (&b, Some("complete"))] {
        let mut args = vec!["eval", ds.to_str().unwrap(), "--split", "all", "--ranker", "silhouette"];
        args.extend(["--out", out.to_str().unwrap()]);
        if let Some(x) = extra {
            args.extend(["--observation", x]);
        }
        let o = sgdor(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn observe_split_val_observes_only_the_validation_scenes() {
    let t = tempfile::tempdir().unwrap();
    let ds = generate(t.path(), 3, 4, small_rows());
    let mut o = observe(&ds, "v", "aisle", "d405", "gt");
    o.split = SplitChoice::Val;
    let r = observe_dataset(&o).unwrap();
    let val = sgdor::dataset::manifest::read_manifest(&ds).unwrap().split.val;
    assert_eq!(r.observed as usize, val.len());
    assert!(!val.is_empty() && val.len() < 3);
    for i in 0..3 {
        let done = observation_dir(&ds.join("scenes").join(scene_dir_name(i)), "v").join("done.json");
        assert_eq!(done.exists(), val.contains(&i), "scene {i}");
    }
    let e = evaluate(&EvalOptions {
        dir: ds.clone(),
        rankers: vec!["silhouette".into()],
        split: SplitChoice::Val,
        variant: LabelVariant::Zbuf,
        observation: Some("v".into()),
        queries_of: None,
        progress: false,
    });
    let observed = e.unwrap_or_else(|e| panic!("the validation split is observed: {e:#}"));
    // `queries_of`: the complete cloud scored on the queries of the fruits the observation shows.
    let on = |queries_of: Option<&str>| {
        evaluate(&EvalOptions {
            dir: ds.clone(),
            rankers: vec!["silhouette".into()],
            split: SplitChoice::Val,
            variant: LabelVariant::Zbuf,
            observation: None,
            queries_of: queries_of.map(str::to_string),
            progress: false,
        })
        .unwrap()
    };
    let (all, same) = (on(None), on(Some("v")));
    let key = |q: &QueryResult| (q.scene, q.fruit, q.direction);
    let keys = |o: &EvalOutput| o.queries[0].iter().map(key).collect::<Vec<_>>();
    assert_eq!(keys(&same), keys(&observed));
    assert_eq!(same.rows[0].queries, observed.rows[0].queries);
    let complete: std::collections::BTreeMap<_, _> = all.queries[0].iter().map(|q| (key(q), q)).collect();
    for q in &same.queries[0] {
        assert_eq!(format!("{q:?}"), format!("{:?}", complete[&key(q)]), "the complete cloud's own result");
    }
}
