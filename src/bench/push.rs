//! `sgdor bench push`: trials per second of the push benchmark under each physics model, on the
//! same trials of generated scenes, with how far each model's gains lie from the first model's
//! (for the soft leaves against the chains, MuJoCo against Rapier).

use crate::dataset::{GenerateOptions, generate_dataset};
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
}

impl PushBenchOptions {
    /// `scenes` scenes of seed `seed`, `queries` queries per scene, the bundled finger, every
    /// model, MuJoCo's default finger.
    pub fn new(scenes: u32, queries: usize, seed: u64) -> Self {
        Self { scenes, queries, seed, robot: None, models: Vec::new(), finger: FingerDrive::default() }
    }
}

/// Result of [`bench_push`] for one physics model.
#[derive(Clone, Debug)]
pub struct PushBench {
    /// The physics model timed.
    pub model: String,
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
    /// For every model after the first: the first model's label, the mean |Δgain| against it
    /// over the trials neither failed, and how many those were.
    pub against_first: Option<(String, f64, usize)>,
}

impl std::fmt::Display for PushBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "push {} ({}): {} trials on {} scenes in {:.2} s on {} threads: {:.1} trials/s ({:.0} steps/trial, {:.0} steps/s); setup {:.2} s ({:.2} s/scene); {} blow-ups{}; {} trials with a non-finite value; settle displacement {:.3} mm; mean gain {:.3}",
            self.model,
            self.primitive,
            self.trials,
            self.scenes,
            self.trial_seconds,
            self.threads,
            self.trials as f64 / self.trial_seconds.max(1e-9),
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
        if let Some((first, d, n)) = &self.against_first {
            write!(f, ", mean |Δgain| against {first} {d:.3} over {n} trials")?;
        }
        Ok(())
    }
}

/// Generates the scenes into a temporary folder and times the push trials of `queries` queries
/// per scene (oracle-exclusive; every occluding candidate is pushed) under each physics model
/// asked for; every model runs the same trials. Setup (settling, planning, building the MuJoCo
/// models, calibrating soft blades) is shared and reported with each model.
pub fn bench_push(opts: &PushBenchOptions) -> Result<Vec<PushBench>> {
    let models = if opts.models.is_empty() { PhysicsModel::available() } else { opts.models.clone() };
    let dir = tempfile::tempdir().context("cannot create a temporary folder")?;
    let ds = dir.path().join("ds");
    generate_dataset(&GenerateOptions::new(ds.clone(), opts.scenes, opts.seed))?;
    let mut o = PushOptions::new(ds, vec!["oracle-exclusive".into()]);
    o.queries_per_scene = Some(opts.queries);
    // Every model runs the same prepared trials, so one primitive for all: push and hold where
    // every model asked for runs it, else the sweep.
    o.push.primitive = if models.iter().all(|m| m.runs(Primitive::Hold)) { Primitive::Hold } else { Primitive::Sweep };
    o.robot = opts.robot.clone();
    #[cfg(feature = "mujoco")]
    {
        o.engines.mujoco.finger = opts.finger;
    }
    let prepared = prepare(&o, &models)?;
    let mut benches = Vec::new();
    let mut first: Option<(String, Vec<Option<f64>>)> = None;
    for m in models {
        let out = run_model(&o, &prepared, m)?;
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
        let against_first = first.as_ref().map(|(label, g0)| {
            let d: Vec<f64> =
                g0.iter().zip(&gains).filter_map(|(a, b)| Some((a.as_ref()? - b.as_ref()?).abs())).collect();
            (label.clone(), d.iter().sum::<f64>() / d.len().max(1) as f64, d.len())
        });
        if first.is_none() {
            first = Some((m.label(), gains));
        }
        benches.push(PushBench {
            model: m.label(),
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
