//! The command line of the `sgdor` binary (not part of the library): clap argument structs,
//! one file per group of subcommands, each turning its flags into the library's options and
//! printing what the library returns.
//!
//! * [`dataset`]: `generate`, `label`, `summary`, `show`, `default-config`;
//! * [`eval`]: `sgdor eval`;
//! * [`observe`]: `sgdor observe`;
//! * [`push`]: `push`, `compare-backends`;
//! * [`episode`]: `sgdor episode` (closed-loop episodes);
//! * [`sweep`]: `sweep`, `merge`, `report`;
//! * [`model`] (feature `learn`): `train`, `predict`;
//! * [`bench`]: `bench generate|label|agreement|observe|push|train`.
//!
//! Errors: the library names a bad setting in its own terms ([`sgdor::error::SettingError`]);
//! [`flag`] renames it to the flag that set it, and [`error_line`] prints the whole chain on one
//! line. Clap's own usage errors are printed on one line too ([`usage_error`]).

mod bench;
mod dataset;
mod episode;
mod eval;
#[cfg(feature = "learn")]
mod model;
mod observe;
mod push;
mod sweep;

use anyhow::Result;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use sgdor::error::Setting;
use std::str::FromStr;

/// Occlusion reasoning harness for sweet-pepper canopies.
#[derive(Parser)]
#[command(name = "sgdor", version, about, long_about = None)]
pub struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a dataset of pepper-row scenes (meshes, clouds, ground truth).
    Generate(dataset::GenerateArgs),
    /// Render a picture of a generated scene.
    Show(dataset::ShowArgs),
    /// Label every scene of a dataset with one variant (writes labels_NAME.json per scene).
    Label(dataset::LabelArgs),
    /// Observe every scene through RGB-D cameras (writes DIR/scenes/NNNNN/observed/NAME/).
    Observe(observe::ObserveArgs),
    /// Score rankers on a dataset split: NDCG@3, R@1, R@3, Mass@K, union MAE, Occl Dir F1.
    Eval(eval::EvalArgs),
    /// Run a scenario sweep (generate → label → rank → eval per cell), resumable and shardable.
    Sweep(sweep::SweepArgs),
    /// Join the outputs of sharded sweeps into one folder and write the final tables and plots.
    Merge(sweep::MergeArgs),
    /// Push benchmark: push each ranker's top leaves (Rapier or MuJoCo, leaf chains or soft
    /// leaves) and measure the visibility gain.
    Push(push::PushArgs),
    /// Run the same push trials under several physics models (Rapier chains, Rapier soft leaves,
    /// MuJoCo) and write per-trial differences and their summary.
    CompareBackends(push::CompareArgs),
    /// Closed-loop episodes: observe, rank, push and hold the top leaf not yet pushed, observe
    /// again, until the fruit is revealed (U < 0.25) or N pushes were made.
    Episode(episode::EpisodeArgs),
    /// Train SG-DOR on a dataset (writes config.json, model.safetensors, history.csv into OUT).
    #[cfg(feature = "learn")]
    Train(model::TrainArgs),
    /// Infer the scene graph of a scene folder or an instance-segmented PLY.
    #[cfg(feature = "learn")]
    Predict(model::PredictArgs),
    /// The paper's tables (II, III, IV) from a sweep that trained models, as CSV and Markdown.
    Report(sweep::ReportArgs),
    /// Throughput benchmarks.
    Bench {
        #[command(subcommand)]
        what: bench::BenchCommand,
    },
    /// Summarise a dataset: organs per class, points, placement rejections, canopy statistics
    /// (from DIR/canopy.csv; computed and written there when missing).
    Summary(dataset::SummaryArgs),
    /// Print a preset's generator config as TOML.
    DefaultConfig(dataset::DefaultConfigArgs),
    /// Verify a dataset: manifest, every scene's files against their recorded sizes and SHA-256,
    /// scenes and labels read back, no stray or temp files (exit 2 on any problem).
    Check(dataset::CheckArgs),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    if let Some(n) = cli.threads {
        if n == 0 {
            anyhow::bail!("--threads: must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
    }
    match cli.command {
        Command::Generate(a) => a.run(),
        Command::Show(a) => a.run(),
        Command::Label(a) => a.run(),
        Command::Observe(a) => a.run(),
        Command::Eval(a) => a.run(),
        Command::Sweep(a) => a.run(),
        Command::Merge(a) => a.run(),
        Command::Push(a) => a.run(),
        Command::CompareBackends(a) => a.run(),
        Command::Episode(a) => a.run(),
        #[cfg(feature = "learn")]
        Command::Train(a) => a.run(),
        #[cfg(feature = "learn")]
        Command::Predict(a) => a.run(),
        Command::Report(a) => a.run(),
        Command::Bench { what } => what.run(),
        Command::Summary(a) => a.run(),
        Command::DefaultConfig(a) => a.run(),
        Command::Check(a) => a.run(),
    }
}

/// The flag that sets a library setting, where one does.
fn flag(setting: Setting) -> Option<String> {
    let f = match setting {
        Setting::Scenes => "--scenes",
        Setting::ValFraction => "--val-fraction",
        Setting::Resume => "--resume",
        Setting::Init => "--init",
        Setting::Rankers => "--ranker",
        Setting::MinUnion => "--min-union",
        Setting::QueriesPerScene => "--queries",
        Setting::PushDistance => "--push-distance",
        Setting::Primitive => "--primitive",
        Setting::MaxPush => "--max-push",
        Setting::MaxForce => "--max-force",
        Setting::Speed => "--speed",
        Setting::Hold => "--hold",
        Setting::Backend => "--backend",
        Setting::LeafModel => "--leaf-model",
        Setting::PhysicsModels => "--model",
        Setting::Shard => "--shard",
        Setting::Jobs => "--jobs",
        Setting::Fruit => "--fruit",
        Setting::Direction => "--dir",
        Setting::ObservationName => "--name",
        Setting::Views => "--views",
        Setting::Camera => "--camera",
        Setting::Segmentation => "--segmentation",
        Setting::Observation => "--observation",
        Setting::ApproachSpeed | Setting::Standoff | Setting::Clearance => return None,
    };
    Some(f.to_string())
}

/// A failed command as one line (without the `error: ` prefix): the error chain joined by ": ",
/// every refused setting named by its flag.
pub fn error_line(e: &anyhow::Error) -> String {
    sgdor::error::one_line(e, flag)
}

/// Prints a clap error and exits: help and version as clap prints them, a usage error (bad
/// value, missing argument) as one line on stderr, `error: ...`, exit status 2.
pub fn usage_error(e: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    eprintln!("{}", one_line_usage(&e.render().to_string()));
    std::process::exit(2);
}

/// Clap's multi-line usage error on one line: indented lines continue the line before them
/// (joined by a space), other lines are joined by "; ".
fn one_line_usage(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        if !out.is_empty() {
            out += if line.starts_with(char::is_whitespace) { " " } else { "; " };
        }
        out += line.trim();
    }
    out
}

/// A value parser over the names of a library type: `--help` lists `values`, and the type's own
/// `FromStr` turns the name into the value (so the library needs no clap).
fn one_of<T>(values: impl IntoIterator<Item = impl Into<PossibleValue>>) -> impl TypedValueParser<Value = T>
where
    T: FromStr + Clone + Send + Sync + 'static,
    T::Err: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
{
    PossibleValuesParser::new(values).try_map(|s: String| s.parse::<T>())
}

/// [`one_of`] over label variants.
fn label_variant() -> impl TypedValueParser<Value = sgdor::occlusion::LabelVariant> {
    one_of(sgdor::occlusion::LabelVariant::ALL.map(|v| v.name()))
}

/// [`one_of`] over physics model labels (a bare backend name means its chain model).
fn physics_model() -> impl TypedValueParser<Value = sgdor::sim::PhysicsModel> {
    one_of(sgdor::sim::PhysicsModel::LABELS.map(|l| {
        let v = PossibleValue::new(l);
        match l.strip_suffix("-chain") {
            Some(backend) => v.alias(backend),
            None => v,
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn usage_errors_fold_onto_one_line() {
        let e = Cli::try_parse_from(["sgdor", "push", "d", "--ranker", "random", "--out", "o", "--backend", "bullet"])
            .err()
            .unwrap();
        let line = one_line_usage(&e.render().to_string());
        assert!(!line.contains('\n'), "{line}");
        assert!(line.starts_with("error: invalid value 'bullet' for '--backend"), "{line}");
        assert!(line.contains("rapier") && line.contains("mujoco"), "{line}");
        let e = Cli::try_parse_from(["sgdor", "generate", "--scenes", "2"]).err().unwrap();
        let line = one_line_usage(&e.render().to_string());
        assert!(line.contains("--out") && !line.contains('\n'), "{line}");
    }

    #[test]
    fn every_flag_named_exists() {
        let mut names = std::collections::BTreeSet::new();
        fn walk(c: &clap::Command, names: &mut std::collections::BTreeSet<String>) {
            for a in c.get_arguments() {
                if let Some(l) = a.get_long() {
                    names.insert(format!("--{l}"));
                }
            }
            for s in c.get_subcommands() {
                walk(s, names);
            }
        }
        walk(&Cli::command(), &mut names);
        use Setting::*;
        for s in [
            Scenes,
            ValFraction,
            Resume,
            Rankers,
            MinUnion,
            QueriesPerScene,
            PushDistance,
            Primitive,
            MaxPush,
            MaxForce,
            Speed,
            Hold,
            Backend,
            LeafModel,
            PhysicsModels,
            Shard,
            Jobs,
            Fruit,
            Direction,
        ] {
            let f = flag(s).unwrap();
            assert!(names.contains(&f), "{s}: no flag {f}");
        }
    }
}
