//! `sgdor episode`: closed-loop episodes (observe, rank, push and hold, observe again) and their
//! pictures.

use super::{label_variant, one_of};
use anyhow::Result;
use clap::Args;
use sgdor::dataset::{SplitChoice, observation_choice};
use sgdor::episode::output::{success_curves, summary_table};
use sgdor::episode::picture::write_strips;
use sgdor::episode::{DEFAULT_MAX_PUSHES, EpisodeOptions, run_episodes, write_outputs};
use sgdor::occlusion::LabelVariant;
use sgdor::sim::PushParams;
use sgdor::sim::push::DEFAULT_MAX_FORCE;
use std::path::{Path, PathBuf};

/// `sgdor episode DIR --ranker NAME ... --out DIR`.
#[derive(Args)]
pub struct EpisodeArgs {
    /// Dataset folder.
    dir: PathBuf,
    /// Ranker: oracle-mass, oracle-exclusive, random[:SEED], nearest, frontal, silhouette[:N],
    /// csv:PATH, model:PATH (repeatable); greedy-sim (picks by simulated gain) always runs last.
    #[arg(long = "ranker", required = true)]
    rankers: Vec<String>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Observation whose views and settings are re-rendered on the current state at each step
    /// (default: the complete cloud of the current state; `complete` says so too). Fruits its
    /// stored cloud does not show are no queries.
    #[arg(long, value_name = "NAME")]
    observation: Option<String>,
    /// Pushes per episode at most.
    #[arg(long, default_value_t = DEFAULT_MAX_PUSHES)]
    max_pushes: usize,
    /// At most N scenes of the split (the first ones; default all).
    #[arg(long, value_name = "N")]
    scenes: Option<usize>,
    /// At most N queries per scene (evenly spaced over its eligible ones; default all).
    #[arg(long, value_name = "N")]
    queries: Option<usize>,
    /// Scenes to use.
    #[arg(long, default_value = "all", value_parser = one_of::<SplitChoice>(SplitChoice::ALL.map(|s| s.name())))]
    split: SplitChoice,
    /// Labels defining the queries.
    #[arg(long, default_value = "zbuf", value_parser = label_variant())]
    variant: LabelVariant,
    /// Queries need a labelled union of at least this.
    #[arg(long, default_value_t = 0.3)]
    min_union: f32,
    /// Hold primitive: longest travel of the finger from its start beside the leaf, metres.
    #[arg(long, default_value_t = 0.15)]
    max_push: f32,
    /// Hold primitive: the finger stops when its contact force exceeds this, newtons.
    #[arg(long, default_value_t = DEFAULT_MAX_FORCE)]
    max_force: f32,
    /// Write per episode a strip PNG of the view along d_k before and after each push
    /// (OUT/pictures/).
    #[arg(long)]
    pictures: bool,
}

impl EpisodeArgs {
    /// Runs the episodes, writes the CSVs, the success plot and (with --pictures) the strips.
    pub fn run(self) -> Result<()> {
        let mut o = EpisodeOptions::new(self.dir.clone(), self.rankers.clone());
        o.observation = observation_choice(self.observation.clone());
        o.max_pushes = self.max_pushes;
        o.scenes = self.scenes;
        o.queries_per_scene = self.queries;
        o.split = self.split;
        o.variant = self.variant;
        o.min_union = self.min_union;
        o.push = PushParams { max_push: self.max_push, max_force: self.max_force, ..PushParams::default() };
        o.keep_states = self.pictures;
        o.progress = true;
        o.validate()?;
        let _lock = sgdor::util::lock::FolderLock::acquire(&self.out)?;
        let out = run_episodes(&o)?;
        write_outputs(&self.out, &out)?;
        draw_success(&self.out, &out)?;
        let mut strips = 0;
        if self.pictures {
            strips = write_strips(&self.dir, &self.out, &out)?;
        }
        print!("{}", summary_table(&out));
        eprintln!(
            "{} episodes in {:.1} s; wrote {}{}",
            out.episodes.len(),
            out.seconds,
            self.out.display(),
            if self.pictures { format!(" ({strips} picture strips under pictures/)") } else { String::new() }
        );
        Ok(())
    }
}

/// `success.png`: success@j against the pushes j per ranker.
fn draw_success(out_dir: &Path, out: &sgdor::episode::EpisodeOutput) -> Result<()> {
    let ticks: Vec<String> = (0..=out.max_pushes).map(|j| j.to_string()).collect();
    let path = out_dir.join("success.png");
    let tmp = out_dir.join(".success.png.tmp");
    sgdor::report::plots::line_chart(
        &tmp,
        &format!("Fruit revealed (U < 0.25) within j pushes, seen through `{}`", out.observation),
        "pushes j",
        "success@j",
        &ticks,
        &success_curves(out),
    )?;
    std::fs::rename(&tmp, &path).map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", path.display()))
}
