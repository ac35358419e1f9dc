//! Push-outcome labels: equal (bitwise) to the push benchmark's own trial gains for the same
//! pushes, deterministic over runs and thread counts, resumable; the push evaluation variant;
//! the pushability ranker; a training step on the push rank target; bad input.

use crate::common::{dataset, sgdor, stderr};
use sgdor::dataset::scene_file::{read_push_labels, read_scene_file};
use sgdor::occlusion::{K, LabelVariant};
use sgdor::rank::eval::{EvalOptions, evaluate};
use sgdor::sim::push_labels::{PushLabelOptions, label_push_dataset, scene_push_labels};
use sgdor::sim::{PushOptions, Robot, run_push};

/// A stricter query threshold than the benchmark's 0.3 keeps the pushes of a test few.
const MIN_UNION: f32 = 0.6;

#[test]
fn push_labels_are_the_benchmarks_gains_deterministic_and_resumable() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 17);
    let mut opts = PushLabelOptions::new(ds.clone());
    opts.min_union = MIN_UNION;
    let r = label_push_dataset(&opts).unwrap();
    assert_eq!((r.scenes, r.skipped, r.failures), (1, 0, 0), "{r:?}");
    assert!(r.pushes >= 5 && r.queries >= 3, "only {} pushes in {} queries", r.pushes, r.queries);
    let sdir = ds.join("scenes/00000");
    let path = sdir.join("labels_push.json");
    let bytes = std::fs::read(&path).unwrap();

    // The labels in memory, and the file is exactly their text.
    let m = sgdor::dataset::manifest::read_manifest(&ds).unwrap();
    let robot = Robot::finger().unwrap();
    let labels = scene_push_labels(&opts, 0, &robot, &m.config.cloud).unwrap();
    assert_eq!(bytes, serde_json::to_vec(&labels).unwrap());
    let info = labels.push.as_ref().unwrap();
    assert_eq!((info.physics.as_str(), info.primitive.as_str(), info.min_union), ("rapier-chain", "hold", MIN_UNION));
    // The file reads back, checked against the scene's z-buffer labels.
    let file = read_scene_file(&sdir).unwrap();
    let back = read_push_labels(&sdir, &file).unwrap();
    assert_eq!(back.without_push(), labels.without_push());
    for (a, b) in back.fruits.iter().flat_map(|f| &f.candidates).zip(labels.fruits.iter().flat_map(|f| &f.candidates)) {
        for (x, y) in a.gain.unwrap().iter().zip(b.gain.unwrap()) {
            assert!(
                x.is_some() == y.is_some() && x.zip(y).is_none_or(|(x, y)| (x - y).abs() <= 1e-15),
                "{y:?} read back as {x:?}"
            );
        }
    }

    // The benchmark's own trials of the same queries: every push label is its trial's gain,
    // bit for bit, and every push query's settled union its trial's U before.
    let mut bench = PushOptions::new(ds.clone(), vec!["oracle-exclusive".into()]);
    bench.min_union = MIN_UNION;
    let out = run_push(&bench).unwrap();
    assert_eq!(out.trials.len(), info.pushes as usize);
    for tr in &out.trials {
        let f = labels.fruit(tr.fruit).unwrap();
        let c = f.candidates.iter().find(|c| c.leaf == tr.leaf).unwrap();
        let g = c.gain.unwrap()[tr.direction];
        assert_eq!(g.map(f64::to_bits), Some(tr.gain.to_bits()), "{tr:?}");
        assert_eq!(f.push_union.unwrap()[tr.direction].map(f64::to_bits), Some(tr.u_before.to_bits()));
    }
    let labelled: usize =
        labels.fruits.iter().flat_map(|f| &f.candidates).map(|c| c.gain.unwrap().iter().flatten().count()).sum();
    assert_eq!(labelled, out.trials.len(), "a push label without a benchmark trial");
    let queries: usize = labels.fruits.iter().map(|f| (0..K).filter(|&k| f.is_push_query(k)).count()).sum();
    assert_eq!(queries, out.queries.iter().filter(|q| q.ranker == "sim-oracle").count());

    // Resume: the scene is up to date and skipped, the file untouched.
    let r2 = label_push_dataset(&opts).unwrap();
    assert_eq!((r2.skipped, r2.pushes), (1, 0));
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    // Made again on one thread by the binary: the same bytes.
    std::fs::remove_file(&path).unwrap();
    let ds_s = ds.to_str().unwrap();
    let o = sgdor(&["--threads", "1", "label", ds_s, "--variant", "push", "--min-union", "0.6"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("pushes/s"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&path).unwrap(), bytes, "labels_push.json differs between runs / thread counts");
    // Other settings are another fingerprint (a rerun with them relabels).
    let mut other = opts.clone();
    other.push.max_push = 0.1;
    assert_ne!(other.fingerprint(), opts.fingerprint());
    assert_eq!(sgdor(&["check", ds_s]).status.code(), Some(0), "sgdor check refuses the push labels");

    // Capped at 2 queries per scene: the benchmark's `--queries 2` queries, each labelled with the
    // uncapped run's gains bit for bit (every push starts from the settled state); the others
    // unlabelled; the cap recorded and fingerprinted.
    assert!(queries > 2, "only {queries} push queries: the cap checks nothing");
    let mut capped = opts.clone();
    capped.queries_per_scene = Some(2);
    assert_ne!(capped.fingerprint(), opts.fingerprint());
    let few = scene_push_labels(&capped, 0, &robot, &m.config.cloud).unwrap();
    assert_eq!(few.push.as_ref().unwrap().queries_per_scene, Some(2));
    let mut bench2 = bench.clone();
    bench2.queries_per_scene = Some(2);
    let out2 = run_push(&bench2).unwrap();
    let picked: Vec<(u32, usize)> =
        out2.queries.iter().filter(|q| q.ranker == "sim-oracle").map(|q| (q.fruit, q.direction)).collect();
    assert_eq!(picked.len(), 2);
    let mut pushes = 0;
    for (f, full) in few.fruits.iter().zip(&labels.fruits) {
        for k in 0..K {
            assert_eq!(f.is_push_query(k), picked.contains(&(f.fruit, k)), "fruit {} direction {k}", f.fruit);
            for (c, cf) in f.candidates.iter().zip(&full.candidates) {
                let (g, gf) = (c.gain.unwrap()[k], cf.gain.unwrap()[k]);
                if f.is_push_query(k) {
                    assert_eq!(
                        g.map(f64::to_bits),
                        gf.map(f64::to_bits),
                        "fruit {} leaf {} direction {k}",
                        f.fruit,
                        c.leaf
                    );
                    pushes += g.is_some() as usize;
                } else {
                    assert_eq!(g, None);
                }
            }
        }
    }
    assert_eq!(pushes, few.push.as_ref().unwrap().pushes as usize);
    let o = sgdor(&["label", ds_s, "--variant", "push", "--queries", "0"]);
    let e = stderr(&o);
    assert!(!o.status.success() && e.trim().lines().count() == 1 && e.contains("--queries"), "{e}");

    // Evaluation against the push labels: the queries are the push queries.
    let eval = evaluate(&EvalOptions {
        dir: ds.clone(),
        rankers: vec!["oracle-exclusive".into(), "pushability".into(), "silhouette".into()],
        split: sgdor::dataset::SplitChoice::All,
        variant: LabelVariant::Push,
        observation: None,
        queries_of: None,
        progress: false,
    })
    .unwrap();
    for row in &eval.rows {
        assert_eq!(row.pairs, queries, "{row:?}");
        assert!(row.mass_at_k3.is_none());
        let n = row.ndcg3.unwrap();
        assert!((0.0..=1.0).contains(&n), "{row:?}");
    }
    // (Against the labels as read back: serde_json, without its `float_roundtrip` feature, may
    // read a 17-digit gain 1 ulp off the text.)
    for q in &eval.queries[0] {
        let f = back.fruit(q.fruit).unwrap();
        for rc in &q.candidates {
            let c = f.candidates.iter().find(|c| c.leaf == rc.leaf).unwrap();
            assert_eq!(rc.gain, c.gain.unwrap()[q.direction].map_or(0.0, |g| g.max(0.0)));
        }
    }

    // Bad input: one-line errors, nothing written.
    std::fs::remove_file(&path).unwrap();
    for (args, needle) in [
        (vec!["--min-union", "2"], "--min-union"),
        (vec!["--min-union", "NaN"], "--min-union"),
        (vec!["--max-push=-1"], "--max-push"),
        (vec!["--primitive", "poke"], "--primitive"),
    ] {
        let mut a = vec!["label", ds_s, "--variant", "push"];
        a.extend(args);
        let o = sgdor(&a);
        let e = stderr(&o);
        assert!(!o.status.success() && e.trim().lines().count() == 1 && e.contains(needle), "{a:?}: {e}");
        assert!(!path.exists());
    }
    let o = sgdor(&["label", ds_s, "--variant", "ortho_j0", "--primitive", "hold"]);
    assert!(!o.status.success() && stderr(&o).contains("--primitive"), "{}", stderr(&o));
    let o =
        sgdor(&["eval", ds_s, "--ranker", "oracle-mass", "--variant", "push", "--split", "all", "--out", "/dev/null"]);
    assert!(!o.status.success() && stderr(&o).contains("labels_push.json"), "{}", stderr(&o));
}

#[cfg(feature = "learn")]
#[test]
fn a_training_step_on_push_gains_lowers_the_push_rank_loss() {
    use sgdor::model::config::RankTarget;
    use sgdor::model::input::{Augment, sample_points};
    use sgdor::model::losses::Stage;
    use sgdor::model::{Model, ModelConfig, PreparedBatch};
    use sgdor::train::{data, optim::AdamW, train_step};

    let t = tempfile::tempdir().unwrap();
    let mut cfg = sgdor::dataset::GeneratorConfig::default();
    cfg.plant.row.rows = sgdor::plant::config::CountSpan(1, 1);
    cfg.plant.row.stems_per_row = sgdor::plant::config::CountSpan(2, 2);
    let ds = t.path().join("ds");
    let mut g = sgdor::dataset::GenerateOptions::new(ds.clone(), 1, 11);
    g.config = cfg;
    sgdor::dataset::generate_dataset(&g).unwrap();
    let mut opts = PushLabelOptions::new(ds.clone());
    opts.min_union = 0.5;
    label_push_dataset(&opts).unwrap();
    let m = sgdor::dataset::manifest::read_manifest(&ds).unwrap();
    let src = data::load_target_sources(&ds, &m, &[0], None, RankTarget::Push).unwrap().remove(0);
    let mass = data::load_sources(&ds, &m, &[0]).unwrap().remove(0);
    let ft = &src.targets.as_ref().unwrap().fruits;
    assert!(
        ft.iter().any(|f| f.mass.iter().any(|m| m.iter().any(|&g| g > 0.0))),
        "no positive push gain to rank by in the test scene"
    );
    // The union and potential targets are the occlusion labels'.
    for (a, b) in ft.iter().zip(&mass.targets.as_ref().unwrap().fruits) {
        assert_eq!((a.union, &a.potential), (b.union, &b.potential));
    }
    let mut mc = ModelConfig::cpu();
    mc.train.batch = 1;
    mc.encoder.points = 32;
    mc.encoder.levels[0].npoint = 8;
    mc.dropout = 0.0;
    mc.loss.rank_target = RankTarget::Push;
    let model = Model::new(&mc, 0).unwrap();
    let mut opt = AdamW::new(&model.vs, mc.train.betas, mc.train.adam_eps, mc.train.weight_decay);
    let pts = sample_points(&src, mc.encoder.points, Augment::NONE, 5);
    let b = PreparedBatch::new(&mc, vec![src.clone()], vec![pts]);
    let w = data::class_weights(std::slice::from_ref(&src));
    let (first, _) = train_step(&model, &mut opt, &b, Stage::Full, 1e-2, &w).unwrap();
    let mut last = first;
    for _ in 1..25 {
        last = train_step(&model, &mut opt, &b, Stage::Full, 1e-2, &w).unwrap().0;
    }
    // Index 7: the listwise rank loss.
    assert!(first[7] > 0.0 && last[7] < 0.9 * first[7], "push rank loss {} → {}", first[7], last[7]);
}
