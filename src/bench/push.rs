//! `sgdor bench push`: trials per second of the push benchmark under each physics model, on the
//! same trials of generated scenes, with how far each model's gains lie from the first model's
//! (for the soft leaves against the chains, MuJoCo against Rapier). With `whole_scene`, Rapier's
//! chains run a second time on whole-scene trial worlds, the reference local physics
//! ([`crate::sim::local`]) must reproduce, and the bench reports how far the gains differ.

use crate::dataset::{GenerateOptions, Preset, generate_dataset};
use crate::sim::local::LocalPhysics;
use crate::sim::trials::{PushOptions, prepare, run_model};
use crate::sim::{FingerDrive, PhysicsModel, Primitive};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// What to time.
#[derive(Clone, Debug)]
pub struct PushBenchOptions {
    /// Generated scenes.
    pub scenes: u32,
    /// Queries per scene.
    pub queries: usize,
    /// Dataset seed.
    pub seed: u64,
    /// Robot URDF (default: the bundled finger).
    pub robot: Option<PathBuf>,
    /// Physics models to time, each on the same trials (empty: every model this build has).
    pub models: Vec<PhysicsModel>,
    /// How MuJoCo's finger follows the trajectory (ignored by builds without MuJoCo).
    pub finger: FingerDrive,
    /// Generator preset of the scenes.
    pub preset: Preset,
    /// What Rapier's trial worlds simulate (local physics by default).
    pub local: LocalPhysics,
    /// Also run Rapier's chains on whole-scene trial worlds and compare the gains.
    pub whole_scene: bool,
}

impl PushBenchOptions {
    /// `scenes` scenes of seed `seed`, `queries` queries per scene, the bundled finger, every
    /// model, MuJoCo's default finger.
    pub fn new(scenes: u32, queries: usize, seed: u64) -> Self {
        Self {
            scenes,
            queries,
            seed,
            robot: None,
            models: Vec::new(),
            finger: FingerDrive::default(),
            preset: Preset::Default,
            local: LocalPhysics::default(),
            whole_scene: false,
        }
    }
}

/// How one run's gains compare with another's on the same trials.
#[derive(Clone, Debug)]
pub struct GainAgreement {
    /// The other run's label.
    pub against: String,
    /// Mean |Δgain| over the trials neither run failed.
    pub mean_abs: f64,
    /// Largest |Δgain| over them.
    pub max_abs: f64,
    /// How many of them have bitwise equal gains.
    pub identical: usize,
    /// How many trials neither run failed.
    pub trials: usize,
}

impl GainAgreement {
    fn new(against: String, a: &[Option<f64>], b: &[Option<f64>]) -> Self {
        let pairs: Vec<(f64, f64)> = a.iter().zip(b).filter_map(|(a, b)| Some(((*a)?, (*b)?))).collect();
        let d: Vec<f64> = pairs.iter().map(|(a, b)| (a - b).abs()).collect();
        Self {
            against,
            mean_abs: d.iter().sum::<f64>() / d.len().max(1) as f64,
            max_abs: d.iter().copied().fold(0.0, f64::max),
            identical: pairs.iter().filter(|(a, b)| a.to_bits() == b.to_bits()).count(),
            trials: pairs.len(),
        }
    }
}

/// Result of [`bench_push`] for one physics model.
#[derive(Clone, Debug)]
pub struct PushBench {
    /// The physics model timed (with `, whole scene` for the reference run of local physics).
    pub model: String,
    /// Generator preset of the scenes.
    pub preset: Preset,
    /// The push primitive of the trials.
    pub primitive: Primitive,
    /// Scenes.
    pub scenes: u32,
    /// Pushes simulated and measured.
    pub trials: usize,
    /// Trials that blew up (or had an unreachable target).
    pub failures: usize,
    /// Trials with a non-finite measured value.
    pub non_finite: usize,
    /// The blow-up reasons, one per failed trial.
    pub failure_reasons: Vec<String>,
    /// Seconds in trials.
    pub trial_seconds: f64,
    /// Seconds loading, settling and planning.
    pub setup_seconds: f64,
    /// Mean settle displacement, metres.
    pub settle_displacement: f64,
    /// Mean physics steps per trial.
    pub steps_per_trial: f64,
    /// Rayon threads.
    pub threads: usize,
    /// Mean gain over the trials that did not fail.
    pub mean_gain: f64,
    /// For every model after the first: its gains against the first model's.
    pub against_first: Option<GainAgreement>,
}

impl std::fmt::Display for PushBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "push {} ({}, {} scenes): {} trials on {} scenes in {:.2} s on {} threads: {:.1} trials/s, {:.3} s/trial ({:.0} steps/trial, {:.0} steps/s); setup {:.2} s ({:.2} s/scene); {} blow-ups{}; {} trials with a non-finite value; settle displacement {:.3} mm; mean gain {:.3}",
            self.model,
            self.primitive,
            self.preset.name(),
            self.trials,
            self.scenes,
            self.trial_seconds,
            self.threads,
            self.trials as f64 / self.trial_seconds.max(1e-9),
            self.trial_seconds / self.trials.max(1) as f64,
            self.steps_per_trial,
            self.steps_per_trial * self.trials as f64 / self.trial_seconds.max(1e-9),
            self.setup_seconds,
            self.setup_seconds / self.scenes.max(1) as f64,
            self.failures,
            if self.failure_reasons.is_empty() {
                String::new()
            } else {
                format!(" ({})", self.failure_reasons.join("; "))
            },
            self.non_finite,
            self.settle_displacement * 1000.0,
            self.mean_gain
        )?;
        if let Some(a) = &self.against_first {
            write!(
                f,
                ", against {}: mean |Δgain| {:.3}, max {:.2e}, {} of {} gains bitwise equal",
                a.against, a.mean_abs, a.max_abs, a.identical, a.trials
            )?;
        }
        Ok(())
    }
}

/// Generates the scenes into a temporary folder and times the push trials of `queries` queries
/// per scene (oracle-exclusive; every occluding candidate is pushed) under each physics model
/// asked for; every model runs the same trials. Setup (settling, planning, building the MuJoCo
/// models, calibrating soft blades) is shared and reported with each model. With `whole_scene`
/// the scenes are prepared a second time with whole-scene trial worlds and Rapier's chains run
/// on them, compared with the first model's gains (the local run of Rapier's chains when it
/// comes first, as it does by default).
pub fn bench_push(opts: &PushBenchOptions) -> Result<Vec<PushBench>> {
    let models = if opts.models.is_empty() { PhysicsModel::available() } else { opts.models.clone() };
    let dir = tempfile::tempdir().context("cannot create a temporary folder")?;
    let ds = dir.path().join("ds");
    let mut gen_opts = GenerateOptions::new(ds.clone(), opts.scenes, opts.seed);
    gen_opts.config = opts.preset.config();
    generate_dataset(&gen_opts)?;
    let mut o = PushOptions::new(ds, vec!["oracle-exclusive".into()]);
    o.queries_per_scene = Some(opts.queries);
    // Every model runs the same prepared trials, so one primitive for all: push and hold where
    // every model asked for runs it, else the sweep.
    o.push.primitive = if models.iter().all(|m| m.runs(Primitive::Hold)) { Primitive::Hold } else { Primitive::Sweep };
    o.robot = opts.robot.clone();
    o.physics.local = opts.local;
    #[cfg(feature = "mujoco")]
    {
        o.engines.mujoco.finger = opts.finger;
    }
    let prepared = prepare(&o, &models)?;
    let mut benches = Vec::new();
    let mut first: Option<(String, Vec<Option<f64>>)> = None;
    let mut runs: Vec<(String, crate::sim::PushOutput)> = Vec::new();
    for &m in &models {
        runs.push((m.label(), run_model(&o, &prepared, m)?));
    }
    drop(prepared);
    if opts.whole_scene {
        let m = PhysicsModel::RapierChain;
        let mut whole = o.clone();
        whole.physics.local = LocalPhysics::whole_scene();
        let prepared = prepare(&whole, &[m])?;
        runs.push((format!("{}, whole scene", m.label()), run_model(&whole, &prepared, m)?));
    }
    for (label, out) in runs {
        let steps: usize = out.trials.iter().map(|t| t.steps).sum();
        let non_finite = out
            .trials
            .iter()
            .filter(|t| {
                ![
                    t.u_before,
                    t.u_after,
                    t.gain,
                    t.finger_occlusion,
                    t.others_into_view,
                    t.fruit_displacement_mm,
                    t.max_joint_deg,
                    t.max_impulse,
                ]
                .iter()
                .all(|v| v.is_finite())
            })
            .count();
        let failure_reasons = out
            .trials
            .iter()
            .filter_map(|t| {
                t.failure
                    .as_ref()
                    .map(|f| format!("scene {} fruit {} k {} leaf {}: {f}", t.scene, t.fruit, t.direction, t.leaf))
            })
            .collect();
        // Every model runs the prepared trials in the same order, so trial i is the same push.
        let gains: Vec<Option<f64>> =
            out.trials.iter().map(|t| (t.failure.is_none() && t.gain.is_finite()).then_some(t.gain)).collect();
        let clean: Vec<f64> = gains.iter().flatten().copied().collect();
        let against_first = first.as_ref().map(|(l, g0)| GainAgreement::new(l.clone(), g0, &gains));
        if first.is_none() {
            first = Some((label.clone(), gains));
        }
        benches.push(PushBench {
            model: label,
            preset: opts.preset,
            primitive: o.push.primitive,
            scenes: opts.scenes,
            trials: out.trials.len(),
            failures: out.failures,
            non_finite,
            failure_reasons,
            trial_seconds: out.trial_seconds,
            setup_seconds: out.setup_seconds,
            settle_displacement: out.settle.iter().map(|(_, r)| r.mean_displacement).sum::<f64>()
                / out.settle.len().max(1) as f64,
            steps_per_trial: steps as f64 / out.trials.len().max(1) as f64,
            threads: rayon::current_num_threads(),
            mean_gain: clean.iter().sum::<f64>() / clean.len().max(1) as f64,
            against_first,
        });
    }
    Ok(benches)
}
