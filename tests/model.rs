//! The SG-DOR network: shapes, gradients, overfitting one scene, checkpoints, determinism,
//! resume, and bad input.
#![cfg(feature = "learn")]

use sgdor::dataset::{GenerateOptions, GeneratorConfig, generate_dataset, load_scene, scene_dir_name};
use sgdor::model::checkpoint::{CONFIG_FILE, WEIGHTS_FILE};
use sgdor::model::input::{Augment, SceneSource, sample_points, source_from_scene};
use sgdor::model::losses::Stage;
use sgdor::model::net::{PreparedBatch, QueryMode};
use sgdor::model::{Model, ModelConfig};
use sgdor::occlusion::K;
use sgdor::plant::config::CountSpan;
use sgdor::train::optim::AdamW;
use sgdor::train::{TrainOptions, data, train, train_step, validation_metrics};
use std::path::Path;
use std::process::Command;
use std::sync::Arc;

/// Small rows (one row of two stems, ~40 organs) keep many training steps fast.
fn small_rows() -> GeneratorConfig {
    let mut c = GeneratorConfig::default();
    c.plant.row.rows = CountSpan(1, 1);
    c.plant.row.stems_per_row = CountSpan(2, 2);
    c
}

fn dataset(dir: &Path, scenes: u32, labels: bool) {
    let opts = GenerateOptions {
        out: dir.to_path_buf(),
        scenes,
        seed: 11,
        config: small_rows(),
        val_fraction: 0.34,
        force: false,
        resume: false,
        labels,
        progress: false,
    };
    generate_dataset(&opts).unwrap();
}

fn source(dir: &Path, index: u32) -> Arc<SceneSource> {
    let m = sgdor::dataset::manifest::read_manifest(dir).unwrap();
    data::load_sources(dir, &m, &[index]).unwrap().remove(0)
}

/// The cpu preset with a lighter encoder, so that many steps stay fast in tests.
fn test_config() -> ModelConfig {
    let mut c = ModelConfig::cpu();
    c.train.batch = 1;
    c.train.val_scenes = 1;
    c
}

fn batch(cfg: &ModelConfig, src: &Arc<SceneSource>, aug: Augment) -> PreparedBatch {
    let pts = sample_points(src, cfg.encoder.points, aug, 5);
    PreparedBatch::new(cfg, vec![src.clone()], vec![pts])
}

#[test]
fn output_shapes_on_a_generated_scene() {
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), 1, true);
    let src = source(t.path(), 0);
    let cfg = test_config();
    let model = Model::new(&cfg, 0).unwrap();
    let b = batch(&cfg, &src, Augment::NONE);
    let out = model.net.forward(&b, Stage::Full, QueryMode::Labels, false).unwrap();
    let n = src.nodes.len() as i64;
    let e = out.graphs[0].edges.len() as i64;
    let f = src.targets.as_ref().unwrap().fruits.len() as i64;
    let l = out.max_leaves as i64;
    assert!(n > 15 && e > n && f > 0 && l > 0, "{n} nodes, {e} edges, {f} fruits, {l} leaves");
    assert_eq!(out.local_logits.size(), [n, 4]);
    let h = out.heads.as_ref().unwrap();
    assert_eq!(h.node_logits.size(), [n, 4]);
    assert_eq!(h.offset.size(), [n, 3]);
    assert_eq!(h.extent.size(), [n, 3]);
    assert_eq!(h.exist_logits.size(), [e]);
    assert_eq!(h.rel_logits.size(), [e, 3]);
    let o = out.occl.as_ref().unwrap();
    assert_eq!(o.union_logits.size(), [f, K as i64]);
    assert_eq!(o.potential_logits.size(), [f, K as i64, l]);
    assert_eq!(o.rank_logits.size(), [f, K as i64, l]);
    assert_eq!(o.attention.size(), [f, K as i64, l]);
    // Attention sums to 1 over real candidates of fruits that have any.
    let sums =
        Vec::<f32>::try_from(o.attention.sum_dim_intlist([2].as_slice(), false, tch::Kind::Float).view([-1])).unwrap();
    let fr = &src.targets.as_ref().unwrap().fruits;
    for (i, fruit) in fr.iter().enumerate() {
        let expect = if fruit.leaves.iter().any(|x| x.is_some()) { 1.0 } else { 0.0 };
        for k in 0..K {
            assert!((sums[i * K + k] - expect).abs() < 1e-4, "fruit {i} dir {k}: {}", sums[i * K + k]);
        }
    }
    // Every variant builds and runs.
    for (v, _) in sgdor::model::VARIANTS {
        let c = test_config().with_variant(v).unwrap();
        let m = Model::new(&c, 0).unwrap();
        let o = m.net.forward(&batch(&c, &src, Augment::NONE), Stage::Full, QueryMode::Predicted, false).unwrap();
        assert_eq!(o.occl.unwrap().union_logits.size()[1], K as i64, "variant {v}");
    }
}

#[test]
fn one_full_step_gives_every_parameter_a_gradient() {
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), 1, true);
    let src = source(t.path(), 0);
    for far_field in [false, true] {
        let mut cfg = test_config();
        cfg.occlusion.far_field = far_field;
        let model = Model::new(&cfg, 0).unwrap();
        let b = batch(&cfg, &src, Augment { jitter: 0.002, dropout: 0.2 });
        let out = model.net.forward(&b, Stage::Full, QueryMode::Labels, true).unwrap();
        let tg = sgdor::train::targets::build_targets(&b, &out, &cfg, &[1.0; 4]).unwrap();
        let losses = sgdor::train::targets::compute_losses(&out, &tg, &cfg, Stage::Full);
        for (name, l) in sgdor::model::losses::LOSS_NAMES.iter().zip(losses.values()) {
            assert!(l.double_value(&[]) > 0.0, "loss {name} is zero on a generated scene");
        }
        losses.total(&cfg.loss, Stage::Full).backward();
        let mut missing = Vec::new();
        for (name, v) in model.vs.variables() {
            let g = v.grad();
            if !g.defined() || g.abs().sum(tch::Kind::Double).double_value(&[]) == 0.0 {
                missing.push(name);
            }
        }
        missing.sort();
        assert!(missing.is_empty(), "far_field {far_field}: parameters without gradient: {missing:?}");
    }
}

/// With `far_field` on, the union head reads φ (its first layer has two more input columns, and
/// they get a gradient: a generated scene has leaves in front of its fruits) and nothing else
/// does: with the same weights outside the union head, the network without the switch gives the
/// same rank and potential logits.
#[test]
fn the_far_field_cover_feeds_the_union_head_only() {
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), 1, true);
    let src = source(t.path(), 0);
    let mut cfg = test_config();
    cfg.occlusion.far_field = true;
    let model = Model::new(&cfg, 0).unwrap();
    let b = batch(&cfg, &src, Augment::NONE);
    let out = model.net.forward(&b, Stage::Full, QueryMode::Labels, false).unwrap();
    let o = out.occl.as_ref().unwrap();
    o.union_logits.sum(tch::Kind::Float).backward();
    let vars = model.vs.variables();
    let w = vars.iter().find(|(n, _)| n.contains("ffn_union.lin0.weight")).map(|(_, v)| v).unwrap();
    let a = cfg.occlusion.attn_dim as i64;
    assert_eq!(w.size()[1], 2 * a + 2, "the union head's first layer reads [q ‖ c ‖ φ]");
    let g_phi = w.grad().narrow(1, 2 * a, 2).abs().sum(tch::Kind::Double).double_value(&[]);
    assert!(g_phi > 0.0, "φ's columns get no gradient: φ is all zero on a generated scene");
    // The rank and potential outputs do not read φ: the same weights without the switch (the
    // union head dropped) give the same values.
    let mut plain = cfg.clone();
    plain.occlusion.far_field = false;
    let other = Model::new(&plain, 0).unwrap();
    let theirs = model.vs.variables();
    tch::no_grad(|| {
        for (n, mut v) in other.vs.variables() {
            if !n.contains("ffn_union") {
                v.copy_(&theirs[&n]);
            }
        }
    });
    let out2 = other.net.forward(&b, Stage::Full, QueryMode::Labels, false).unwrap();
    let o2 = out2.occl.as_ref().unwrap();
    assert_eq!(max_diff(&o.rank_logits, &o2.rank_logits).0, 0.0);
    assert_eq!(max_diff(&o.potential_logits, &o2.potential_logits).0, 0.0);
}

/// Largest |a − b| over two float tensors, and the largest |a| (for the message).
fn max_diff(a: &tch::Tensor, b: &tch::Tensor) -> (f64, f64) {
    assert_eq!(a.size(), b.size());
    let d = (a - b).abs().max().double_value(&[]);
    (d, a.abs().max().double_value(&[]))
}

/// The factored formulation (what training and inference run) computes the direct one's
/// function: every output and every parameter's gradient of the full objective within 1e-5, on
/// a fixed batch, for the model and the variants that change the occlusion module's inputs.
/// Dropout is off: the factored occlusion module draws its masks on real pairs only.
#[test]
fn factored_outputs_and_gradients_equal_the_direct_formulation() {
    use sgdor::model::Formulation;
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), 1, true);
    let src = source(t.path(), 0);
    for variant in ["M0", "A1", "B0", "B1", "M0+far_field"] {
        let mut cfg = test_config().with_variant(variant.trim_end_matches("+far_field")).unwrap();
        cfg.occlusion.far_field = variant.ends_with("+far_field");
        let model = Model::new(&cfg, 0).unwrap();
        let b = batch(&cfg, &src, Augment { jitter: 0.002, dropout: 0.2 });
        let run = |form: Formulation| {
            for (_, v) in model.vs.variables() {
                let mut g = v.grad();
                if g.defined() {
                    let _ = g.zero_();
                }
            }
            let out = model.net.forward_with(&b, Stage::Full, QueryMode::Labels, false, form).unwrap();
            let tg = sgdor::train::targets::build_targets(&b, &out, &cfg, &[1.0; 4]).unwrap();
            let losses = sgdor::train::targets::compute_losses(&out, &tg, &cfg, Stage::Full);
            losses.total(&cfg.loss, Stage::Full).backward();
            let o = out.occl.as_ref().unwrap();
            let (f, l) = (o.union_logits.size()[0], out.max_leaves as i64);
            let real = sgdor::train::targets::real_mask(&out, f, l).unsqueeze(1).expand([f, K as i64, l], false);
            let h = out.heads.as_ref().unwrap();
            let mut named: Vec<(String, tch::Tensor)> = vec![
                ("local logits".into(), out.local_logits.detach()),
                ("node logits".into(), h.node_logits.detach()),
                ("offset".into(), h.offset.detach()),
                ("extent".into(), h.extent.detach()),
                ("exist logits".into(), h.exist_logits.detach()),
                ("relation logits".into(), h.rel_logits.detach()),
                ("union logits".into(), o.union_logits.detach()),
                // Padded slots' scores mean nothing (every consumer masks them).
                ("potential logits".into(), o.potential_logits.detach().masked_fill(&real.logical_not(), 0.0)),
                ("rank logits".into(), o.rank_logits.detach()),
                ("attention".into(), o.attention.detach()),
            ];
            let mut vars: Vec<(String, tch::Tensor)> = model.vs.variables().into_iter().collect();
            vars.sort_by(|x, y| x.0.cmp(&y.0));
            named.extend(vars.into_iter().map(|(n, v)| (format!("gradient of {n}"), v.grad().copy())));
            named
        };
        let direct = run(Formulation::Direct);
        let factored = run(Formulation::Factored);
        let mut worst = (0.0, String::new(), 0.0);
        for ((name, a), (_, b)) in direct.iter().zip(&factored) {
            let (d, scale) = max_diff(a, b);
            if d > worst.0 {
                worst = (d, name.clone(), scale);
            }
        }
        eprintln!("{variant}: largest difference {:.2e} ({}, largest |value| {:.2e})", worst.0, worst.1, worst.2);
        assert!(worst.0 <= 1e-5, "{variant}: {} differs by {:.2e} (largest |value| {:.2e})", worst.1, worst.0, worst.2);
    }
}

/// A narrow network (32 wide, 32 points per instance, 2 GNN layers, 1 attention layer, no
/// dropout): a step costs a fraction of the cpu preset's, and the same layers are all there.
fn overfit_config() -> ModelConfig {
    let mut c = test_config();
    c.encoder.points = 32;
    c.encoder.levels[0].npoint = 8;
    c.encoder.global_mlp = vec![64, 64];
    c.local_hidden = 32;
    c.gnn_layers = 2;
    c.gnn_hidden = 32;
    c.head_hidden = 32;
    c.dropout = 0.0;
    c.occlusion.layers = 1;
    c.occlusion.width = 32;
    c.occlusion.heads = 2;
    c.occlusion.ffn = 64;
    c.occlusion.attn_dim = 32;
    c
}

#[test]
fn the_network_overfits_one_scene() {
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), 1, true);
    let src = source(t.path(), 0);
    let cfg = overfit_config();
    let model = Model::new(&cfg, 0).unwrap();
    let mut opt = AdamW::new(&model.vs, cfg.train.betas, cfg.train.adam_eps, cfg.train.weight_decay);
    let b = batch(&cfg, &src, Augment::NONE);
    let w = data::class_weights(std::slice::from_ref(&src));
    // A learning rate 10× the presets' fits the one scene in 50 steps.
    let lr = 1e-2;
    let (_, first) = train_step(&model, &mut opt, &b, Stage::Full, lr, &w).unwrap();
    let mut last = first;
    for _ in 1..50 {
        last = train_step(&model, &mut opt, &b, Stage::Full, lr, &w).unwrap().1;
    }
    assert!(last < 0.2 * first, "loss {first} → {last}");
    // The scene's own metrics, scored as in training's validation (eval mode, predicted frames,
    // another point sample of the same scene), near perfect.
    let m = validation_metrics(&model, std::slice::from_ref(&src), &w).unwrap();
    assert!(m.ndcg3 > 0.9 && m.local_acc > 0.9 && m.edge_f1 > 0.75, "{m:?}");
}

#[test]
fn save_then_load_gives_identical_outputs_and_same_seed_identical_losses() {
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), 1, true);
    let src = source(t.path(), 0);
    let cfg = test_config();
    let w = [1.0f32; 4];
    let run = || {
        let model = Model::new(&cfg, 3).unwrap();
        let mut opt = AdamW::new(&model.vs, cfg.train.betas, cfg.train.adam_eps, cfg.train.weight_decay);
        let b = batch(&cfg, &src, Augment { jitter: 0.002, dropout: 0.2 });
        let losses: Vec<f64> =
            (0..3).map(|_| train_step(&model, &mut opt, &b, Stage::Full, 1e-3, &w).unwrap().1).collect();
        (model, losses)
    };
    let (model, a) = run();
    let (_, b) = run();
    assert_eq!(a, b, "same seed, different losses");
    let dir = t.path().join("m");
    model.save(&dir).unwrap();
    let loaded = Model::load(&dir).unwrap();
    let bt = batch(&cfg, &src, Augment::NONE);
    let o1 = tch::no_grad(|| model.net.forward(&bt, Stage::Full, QueryMode::LabelsPredictedFrames, false).unwrap());
    let o2 = tch::no_grad(|| loaded.net.forward(&bt, Stage::Full, QueryMode::LabelsPredictedFrames, false).unwrap());
    let eq = |x: &tch::Tensor, y: &tch::Tensor| x.equal(y);
    let (h1, h2) = (o1.heads.unwrap(), o2.heads.unwrap());
    assert!(
        eq(&o1.local_logits, &o2.local_logits) && eq(&h1.exist_logits, &h2.exist_logits) && eq(&h1.offset, &h2.offset)
    );
    let (c1, c2) = (o1.occl.unwrap(), o2.occl.unwrap());
    assert!(eq(&c1.rank_logits, &c2.rank_logits) && eq(&c1.union_logits, &c2.union_logits));
}

#[test]
fn training_folder_rules_and_eval_uses_the_model() {
    let t = tempfile::tempdir().unwrap();
    let ds = t.path().join("ds");
    dataset(&ds, 3, true);
    let mut cfg = test_config();
    cfg.train.epochs = 3;
    cfg.train.geom_from = 1;
    cfg.train.full_from = 2;
    let opts = |out: &Path, cfg: &ModelConfig, resume| TrainOptions {
        dataset: ds.clone(),
        observation: None,
        out: out.to_path_buf(),
        cfg: cfg.clone(),
        resume,
        init: None,
        progress: false,
        stop_after_epochs: None,
    };
    let full = t.path().join("full");
    train(&opts(&full, &cfg, false)).unwrap();
    let h = std::fs::read_to_string(full.join("history.csv")).unwrap();
    assert_eq!(h.lines().count(), 4, "{h}");
    // Resuming a finished run does nothing and keeps the weights.
    let before = std::fs::read(full.join(WEIGHTS_FILE)).unwrap();
    train(&opts(&full, &cfg, true)).unwrap();
    assert_eq!(before, std::fs::read(full.join(WEIGHTS_FILE)).unwrap());
    let part = full.clone();
    // Resuming with another configuration is refused.
    let mut other = cfg.clone();
    other.gnn_hidden = 64;
    let e = train(&opts(&part, &other, true)).unwrap_err().to_string();
    assert!(e.contains("different configuration"), "{e}");
    // Training into a used folder without resuming is refused, naming the resume setting.
    let e = train(&opts(&full, &cfg, false)).unwrap_err();
    assert_eq!(
        e.downcast_ref::<sgdor::error::SettingError>().map(|s| s.setting),
        Some(sgdor::error::Setting::Resume),
        "{e}"
    );
    assert!(e.to_string().contains("already holds a training run"), "{e}");
    // The model ranker fills the graph metrics.
    let eval = sgdor::rank::eval::evaluate(&sgdor::rank::eval::EvalOptions {
        dir: ds.clone(),
        rankers: vec![format!("model:{}", full.display())],
        split: sgdor::dataset::SplitChoice::All,
        variant: sgdor::occlusion::LabelVariant::Zbuf,
        observation: None,
        queries_of: None,
        progress: false,
    })
    .unwrap();
    let row = &eval.rows[0];
    assert!(
        row.ndcg3.is_some()
            && row.occl_dir_f1.is_some()
            && row.edge_f1.is_some()
            && row.mae_dc.is_some()
            && row.mae_de.is_some(),
        "{row:?}"
    );
}

#[test]
fn resume_from_an_interrupted_run_matches_the_uninterrupted_one() {
    let t = tempfile::tempdir().unwrap();
    let ds = t.path().join("ds");
    dataset(&ds, 3, true);
    let mut cfg = test_config();
    cfg.train.epochs = 3;
    cfg.train.geom_from = 1;
    cfg.train.full_from = 2;
    let opts = |out: &Path, resume, stop| TrainOptions {
        dataset: ds.clone(),
        observation: None,
        out: out.to_path_buf(),
        cfg: cfg.clone(),
        resume,
        init: None,
        progress: false,
        stop_after_epochs: stop,
    };
    let full = t.path().join("full");
    train(&opts(&full, false, None)).unwrap();
    // A run interrupted after epoch 2 (same schedule, T_max = 3), then resumed.
    let part = t.path().join("part");
    train(&opts(&part, false, Some(2))).unwrap();
    let st = std::fs::read_to_string(part.join("state.json")).unwrap();
    assert!(st.contains("\"epochs_done\": 2"), "{st}");
    train(&opts(&part, true, None)).unwrap();
    assert_eq!(
        std::fs::read(full.join(WEIGHTS_FILE)).unwrap(),
        std::fs::read(part.join(WEIGHTS_FILE)).unwrap(),
        "weights differ after resume"
    );
    assert_eq!(
        std::fs::read(full.join("optim.safetensors")).unwrap(),
        std::fs::read(part.join("optim.safetensors")).unwrap()
    );
    let strip = |s: String| {
        s.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != 4)
                    .map(|(_, x)| x.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(
        strip(std::fs::read_to_string(full.join("history.csv")).unwrap()),
        strip(std::fs::read_to_string(part.join("history.csv")).unwrap())
    );
}

#[test]
fn a_run_with_init_starts_from_that_models_weights_and_checks_its_network() {
    let t = tempfile::tempdir().unwrap();
    let ds = t.path().join("ds");
    dataset(&ds, 2, true);
    let mut cfg = test_config();
    cfg.train.epochs = 1;
    let opts = |out: &Path, cfg: &ModelConfig, init: Option<&Path>, resume| TrainOptions {
        dataset: ds.clone(),
        observation: None,
        out: out.to_path_buf(),
        cfg: cfg.clone(),
        resume,
        init: init.map(Path::to_path_buf),
        progress: false,
        stop_after_epochs: None,
    };
    let base = t.path().join("base");
    train(&opts(&base, &cfg, None, false)).unwrap();
    // At learning rate 0 AdamW leaves every weight as it was (decay is lr-scaled too): a run
    // started from `base` ends with base's weights bit for bit; a fresh one with its own seed's.
    let mut frozen = cfg.clone();
    frozen.train.lr = 0.0;
    frozen.train.seed = 9;
    let (tuned, fresh) = (t.path().join("tuned"), t.path().join("fresh"));
    train(&opts(&tuned, &frozen, Some(&base), false)).unwrap();
    train(&opts(&fresh, &frozen, None, false)).unwrap();
    let weights = |d: &Path| std::fs::read(d.join(WEIGHTS_FILE)).unwrap();
    assert_eq!(weights(&tuned), weights(&base), "a run with --init and lr 0 changed the weights");
    assert_ne!(weights(&fresh), weights(&base));
    let st = std::fs::read_to_string(tuned.join("state.json")).unwrap();
    assert!(st.contains(&format!("\"init\": {}", serde_json::to_string(&base.display().to_string()).unwrap())), "{st}");
    assert!(!std::fs::read_to_string(fresh.join("state.json")).unwrap().contains("init"));
    // Resuming needs the same --init.
    let e = train(&opts(&tuned, &frozen, None, true)).unwrap_err();
    assert_eq!(e.downcast_ref::<sgdor::error::SettingError>().map(|s| s.setting), Some(sgdor::error::Setting::Init));
    assert!(e.to_string().contains("started from"), "{e}");
    train(&opts(&tuned, &frozen, Some(&base), true)).unwrap();
    // Another network (variant B0 has no self-attention), or no model folder, is refused before
    // anything is written.
    let b0 = cfg.clone().with_variant("B0").unwrap();
    let other = t.path().join("other");
    let e = train(&opts(&other, &b0, Some(&base), false)).unwrap_err().to_string();
    assert!(e.contains("builds another network") && e.contains("variant M0") && e.contains("variant B0"), "{e}");
    let e = train(&opts(&other, &cfg, Some(&t.path().join("none")), false)).unwrap_err().to_string();
    assert!(e.contains("no such model folder"), "{e}");
    assert!(!other.join("state.json").exists());
    // The binary names the flag.
    let r = sgdor_cli(&[
        "train",
        ds.to_str().unwrap(),
        "--variant",
        "B0",
        "--init",
        base.to_str().unwrap(),
        "--out",
        other.to_str().unwrap(),
    ]);
    one_line_error(&r, "--init");
}

fn sgdor_cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sgdor")).args(args).output().unwrap()
}

fn one_line_error(o: &std::process::Output, needle: &str) {
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "not one line: {e}");
    assert!(e.contains(needle), "`{needle}` not in: {e}");
}

#[test]
fn bad_checkpoints_and_unlabelled_datasets_give_one_line_errors() {
    let t = tempfile::tempdir().unwrap();
    let ds = t.path().join("ds");
    dataset(&ds, 1, true);
    let scene = ds.join("scenes").join(scene_dir_name(0));
    let out = t.path().join("g.json");
    let (s, o) = (scene.to_str().unwrap(), out.to_str().unwrap());
    // Missing checkpoint.
    let r = sgdor_cli(&["predict", s, "--model", t.path().join("none").to_str().unwrap(), "--out", o]);
    one_line_error(&r, "no such model folder");
    // A valid checkpoint predicts.
    let m = t.path().join("m");
    Model::new(&test_config(), 0).unwrap().save(&m).unwrap();
    let r = sgdor_cli(&["predict", s, "--model", m.to_str().unwrap(), "--out", o]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let g: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(g["nodes"].as_array().unwrap().len(), load_scene(&scene).unwrap().file.organs.len());
    // Corrupt weights.
    let bad = t.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::copy(m.join(CONFIG_FILE), bad.join(CONFIG_FILE)).unwrap();
    std::fs::write(bad.join(WEIGHTS_FILE), b"not a safetensors file at all").unwrap();
    one_line_error(
        &sgdor_cli(&["predict", s, "--model", bad.to_str().unwrap(), "--out", o]),
        "not a valid safetensors file",
    );
    // Config that does not match the weights (other width), and one this version cannot read.
    let text = std::fs::read_to_string(m.join(CONFIG_FILE)).unwrap();
    std::fs::write(bad.join(CONFIG_FILE), text.replace("\"gnn_hidden\": 128", "\"gnn_hidden\": 64")).unwrap();
    std::fs::copy(m.join(WEIGHTS_FILE), bad.join(WEIGHTS_FILE)).unwrap();
    one_line_error(
        &sgdor_cli(&["predict", s, "--model", bad.to_str().unwrap(), "--out", o]),
        "does not match its config.json",
    );
    std::fs::write(bad.join(CONFIG_FILE), text.replace("\"gnn_layers\"", "\"gnn_depth\"")).unwrap();
    one_line_error(
        &sgdor_cli(&["predict", s, "--model", bad.to_str().unwrap(), "--out", o]),
        "does not match this version",
    );
    // As a ranker too.
    let ev = t.path().join("e.csv");
    one_line_error(
        &sgdor_cli(&[
            "eval",
            ds.to_str().unwrap(),
            "--ranker",
            &format!("model:{}", bad.display()),
            "--out",
            ev.to_str().unwrap(),
        ]),
        "--ranker: model:",
    );
    // A dataset without labels.
    let nl = t.path().join("nl");
    dataset(&nl, 1, false);
    one_line_error(
        &sgdor_cli(&["train", nl.to_str().unwrap(), "--out", t.path().join("x").to_str().unwrap()]),
        "no occlusion labels",
    );
    // Unknown preset / variant: clap's one-line usage error, listing the valid values.
    let r =
        sgdor_cli(&["train", ds.to_str().unwrap(), "--preset", "gpu", "--out", t.path().join("y").to_str().unwrap()]);
    one_line_error(&r, "invalid value 'gpu' for '--preset");
    one_line_error(&r, "paper, cpu");
    let r =
        sgdor_cli(&["train", ds.to_str().unwrap(), "--variant", "A9", "--out", t.path().join("y").to_str().unwrap()]);
    one_line_error(&r, "invalid value 'A9' for '--variant");
    one_line_error(&r, "M0, B0");
    // Out-of-range rates and jitter: refused before anything is written.
    for (flag, v) in
        [("--lr", "0"), ("--lr", "-1e-3"), ("--lr", "NaN"), ("--lr", "3"), ("--jitter", "-0.001"), ("--jitter", "1")]
    {
        let out = t.path().join("z");
        let r = sgdor_cli(&["train", ds.to_str().unwrap(), &format!("{flag}={v}"), "--out", out.to_str().unwrap()]);
        one_line_error(&r, &format!("{flag}: {}", v.parse::<f64>().unwrap()));
        assert!(!out.exists(), "{flag} {v}: nothing written");
    }
}

#[test]
fn predict_reads_a_robot_ply_without_classes() {
    let t = tempfile::tempdir().unwrap();
    let ds = t.path().join("ds");
    dataset(&ds, 1, true);
    let loaded = load_scene(&ds.join("scenes").join(scene_dir_name(0))).unwrap();
    // A robot's cloud: x, y, z, instance only, instances interleaved.
    let mut ply = String::from("ply\nformat ascii 1.0\nelement vertex ");
    let n = loaded.cloud.len();
    ply += &format!("{n}\nproperty float x\nproperty float y\nproperty float z\nproperty int instance\nend_header\n");
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| (i % 7, i));
    for i in order {
        let p = loaded.cloud.points[i];
        ply += &format!("{} {} {} {}\n", p[0], p[1], p[2], loaded.cloud.instance[i]);
    }
    let path = t.path().join("robot.ply");
    std::fs::write(&path, ply).unwrap();
    let m = t.path().join("m");
    Model::new(&test_config(), 0).unwrap().save(&m).unwrap();
    let model = Model::load(&m).unwrap();
    let g = sgdor::model::predict::predict(&model, &path, None).unwrap();
    assert_eq!(g.nodes.len(), loaded.file.organs.len());
    for f in &g.fruits {
        assert_eq!(f.directions.len(), K);
    }
    let src = source_from_scene(0, &loaded, None).unwrap();
    assert_eq!(src.nodes.len(), g.nodes.len());
}

#[test]
fn the_shipped_checkpoint_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/sgdor-cpu");
    let m = Model::load(&dir).unwrap();
    assert_eq!((m.net.cfg.preset.as_str(), m.net.cfg.variant.as_str()), ("cpu", "M0"));
    assert_eq!(m.net.cfg, ModelConfig::cpu(), "models/sgdor-cpu no longer matches the cpu preset");
    let h = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert_eq!(h.lines().count(), m.net.cfg.train.epochs + 1);
    // The far-field checkpoints are the cpu preset with the switch on.
    let mut want = ModelConfig::cpu();
    want.occlusion.far_field = true;
    for name in ["sgdor-cpu-aisle-far", "sgdor-cpu-aisle-both"] {
        let far = Model::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(name)).unwrap();
        assert_eq!(far.net.cfg, want, "models/{name} no longer matches the cpu preset with far_field");
    }
}
