//! `sgdor push` and `sgdor bench push`: argument structs (clap) and their entry points, so
//! `main.rs` only names the subcommands.

use super::push::PushParams;
use super::robot::DEFAULT_TIP_LINK;
use super::trials::{run_push, summary_table, write_outputs, PushOptions};
use crate::dataset::{generate_dataset, GenerateOptions, GeneratorConfig};
use crate::occlusion::LabelVariant;
use anyhow::{Context, Result};
use std::path::PathBuf;

/// `sgdor push DIR --ranker NAME ... --out DIR`.
#[derive(clap::Args, Debug, Clone)]
pub struct PushArgs {
    /// Dataset folder.
    pub dir: PathBuf,
    /// Ranker: oracle-mass, oracle-exclusive, random[:SEED], nearest, frontal, silhouette[:N],
    /// csv:PATH (repeatable).
    #[arg(long = "ranker", required = true)]
    pub rankers: Vec<String>,
    /// Output folder for trials.csv, queries.csv and summary.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// At most N queries per scene (evenly spaced over its eligible ones; default all).
    #[arg(long)]
    pub queries: Option<usize>,
    /// At most N scenes of the split (the first ones; default all).
    #[arg(long)]
    pub scenes: Option<usize>,
    /// all, train or val.
    #[arg(long, default_value = "all")]
    pub split: String,
    /// Labels defining the queries: zbuf, ortho_j0, ortho_j1, persp_j0, persp_j1.
    #[arg(long, default_value = "zbuf")]
    pub variant: String,
    /// Queries need a labelled union of at least this.
    #[arg(long, default_value_t = 0.3)]
    pub min_union: f32,
    /// Robot URDF (default: the bundled robots/finger.urdf).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Name of the robot's tip link.
    #[arg(long, default_value = DEFAULT_TIP_LINK)]
    pub tip_link: String,
    /// Sweep length past the target point, metres.
    #[arg(long, default_value_t = 0.06)]
    pub push_distance: f32,
    /// Sweep speed, m/s.
    #[arg(long, default_value_t = 0.15)]
    pub speed: f32,
    /// Hold time before measuring, seconds.
    #[arg(long, default_value_t = 0.25)]
    pub hold: f32,
}

impl PushArgs {
    /// The library options these arguments select.
    pub fn options(&self) -> Result<PushOptions> {
        let mut o = PushOptions::new(self.dir.clone(), self.rankers.clone());
        o.split = self.split.parse()?;
        o.variant = self.variant.parse::<LabelVariant>().map_err(|e| anyhow::anyhow!("--variant: {e}"))?;
        o.scenes = self.scenes;
        o.queries_per_scene = self.queries;
        o.min_union = self.min_union;
        o.robot = self.robot.clone();
        o.tip_link = self.tip_link.clone();
        o.push = PushParams { push_distance: self.push_distance, speed: self.speed, hold: self.hold, ..PushParams::default() };
        o.progress = true;
        Ok(o)
    }
}

/// Runs `sgdor push`: trials, CSVs, and the summary table on stdout.
pub fn push_command(args: &PushArgs) -> Result<()> {
    let opts = args.options()?;
    let out = run_push(&opts)?;
    write_outputs(&args.out, &out)?;
    print!("{}", summary_table(&out));
    eprintln!(
        "{} pushes in {:.1} s ({:.1} trials/s; settling {:.1} s); wrote {}",
        out.trials.len(),
        out.trial_seconds,
        out.trials.len() as f64 / out.trial_seconds.max(1e-9),
        out.setup_seconds,
        args.out.display()
    );
    Ok(())
}

/// `sgdor bench push`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchPushArgs {
    /// Generated scenes.
    #[arg(long, default_value_t = 2)]
    pub scenes: u32,
    /// Queries per scene.
    #[arg(long, default_value_t = 25)]
    pub queries: usize,
    /// Dataset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Robot URDF (default: the bundled finger).
    #[arg(long)]
    pub robot: Option<PathBuf>,
}

/// Result of [`bench_push`].
#[derive(Clone, Debug)]
pub struct PushBench {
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
}

impl std::fmt::Display for PushBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "push: {} trials on {} scenes in {:.2} s on {} threads: {:.1} trials/s ({:.0} steps/trial, {:.0} steps/s); setup {:.2} s ({:.2} s/scene); {} blow-ups{}; {} trials with a non-finite value; settle displacement {:.3} mm",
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
            if self.failure_reasons.is_empty() { String::new() } else { format!(" ({})", self.failure_reasons.join("; ")) },
            self.non_finite,
            self.settle_displacement * 1000.0
        )
    }
}

/// Generates `scenes` scenes into a temporary folder and times the push trials of `queries`
/// queries per scene (oracle-exclusive; every occluding candidate is pushed).
pub fn bench_push(args: &BenchPushArgs) -> Result<PushBench> {
    let dir = tempfile::tempdir().context("cannot create a temporary folder")?;
    let ds = dir.path().join("ds");
    let g = GenerateOptions {
        out: ds.clone(),
        scenes: args.scenes,
        seed: args.seed,
        config: GeneratorConfig::default(),
        val_fraction: 0.2,
        force: false,
        resume: false,
        labels: true,
        progress: false,
    };
    generate_dataset(&g)?;
    let mut o = PushOptions::new(ds, vec!["oracle-exclusive".into()]);
    o.queries_per_scene = Some(args.queries);
    o.robot = args.robot.clone();
    let out = run_push(&o)?;
    let steps: usize = out.trials.iter().map(|t| t.steps).sum();
    let non_finite = out
        .trials
        .iter()
        .filter(|t| {
            ![t.u_before, t.u_after, t.gain, t.finger_occlusion, t.others_into_view, t.fruit_displacement_mm, t.max_joint_deg, t.max_impulse].iter().all(|v| v.is_finite())
        })
        .count();
    let failure_reasons = out.trials.iter().filter_map(|t| t.failure.as_ref().map(|f| format!("scene {} fruit {} k {} leaf {}: {f}", t.scene, t.fruit, t.direction, t.leaf))).collect();
    Ok(PushBench {
        scenes: args.scenes,
        trials: out.trials.len(),
        failures: out.failures,
        non_finite,
        failure_reasons,
        trial_seconds: out.trial_seconds,
        setup_seconds: out.setup_seconds,
        settle_displacement: out.settle.iter().map(|(_, r)| r.mean_displacement).sum::<f64>() / out.settle.len().max(1) as f64,
        steps_per_trial: steps as f64 / out.trials.len().max(1) as f64,
        threads: rayon::current_num_threads(),
    })
}
