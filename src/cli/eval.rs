//! `sgdor eval`: rankers scored on a dataset split.

use super::{label_variant, one_of};
use anyhow::Result;
use clap::Args;
use sgdor::dataset::SplitChoice;
use sgdor::occlusion::LabelVariant;
use sgdor::rank::eval::{EvalOptions, eval_table, run_eval};
use std::path::PathBuf;

/// `sgdor eval DIR --ranker NAME ... --out CSV`.
#[derive(Args)]
pub struct EvalArgs {
    /// Dataset folder.
    dir: PathBuf,
    /// Ranker: oracle-mass, oracle-exclusive, oracle-mass-observed, oracle-exclusive-observed,
    /// random[:SEED], nearest, frontal, silhouette[:N], pushability, csv:PATH, model:DIR (repeatable).
    #[arg(long = "ranker", required = true)]
    rankers: Vec<String>,
    /// Scenes to evaluate.
    #[arg(long, default_value = "val", value_parser = one_of::<SplitChoice>(SplitChoice::ALL.map(|s| s.name())))]
    split: SplitChoice,
    /// Ground truth (`push`: the push labels' gains as relevance, on their push queries).
    #[arg(long, default_value = "zbuf", value_parser = label_variant())]
    variant: LabelVariant,
    /// Rank on this observation of every scene (`sgdor observe DIR --name NAME`) instead of the
    /// complete cloud (`complete`, the default); labels stay those of the complete geometry.
    #[arg(long, value_name = "NAME")]
    observation: Option<String>,
    /// Score only the queries of the fruits this observation shows (e.g. the complete cloud on
    /// the queries of an observation, for a comparison on the same queries).
    #[arg(long, value_name = "NAME")]
    queries_of: Option<String>,
    /// Metrics CSV, one row per ranker.
    #[arg(long)]
    out: PathBuf,
    /// Per-query CSV, one row per (scene, fruit, direction, ranker); readable as `csv:` ranker.
    #[arg(long)]
    per_query: Option<PathBuf>,
}

impl EvalArgs {
    /// Evaluates, writes the CSVs and prints the table.
    pub fn run(self) -> Result<()> {
        if let Some(pq) = &self.per_query
            && same_file(pq, &self.out)
        {
            anyhow::bail!("--per-query {}: the same file as --out (one would overwrite the other)", pq.display());
        }
        let opts = EvalOptions {
            dir: self.dir,
            rankers: self.rankers,
            split: self.split,
            variant: self.variant,
            observation: sgdor::dataset::observation_choice(self.observation),
            queries_of: sgdor::dataset::observation_choice(self.queries_of),
            progress: true,
        };
        let r = run_eval(&opts, &self.out, self.per_query.as_deref())?;
        print!("{}", eval_table(&r.rows));
        if let Some(name) = &opts.observation {
            eprintln!("{}", r.coverage.summary(name));
        }
        eprintln!("wrote {}", self.out.display());
        Ok(())
    }
}

/// Whether two paths name one file: equal as given, or once their folders are resolved.
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    let resolve = |p: &std::path::Path| {
        let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
        dir.canonicalize().ok().map(|d| d.join(p.file_name().unwrap_or_default()))
    };
    a == b || resolve(a).is_some_and(|x| resolve(b) == Some(x))
}
