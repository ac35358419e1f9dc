//! Stage 8: scripted scenario sweeps.
//!
//! A scenario file (`scenarios/*.toml`) fixes the generator, labels, rankers and push settings,
//! plus `[sweep]` axes: dotted setting paths with lists of values. The sweep is the product of
//! the axes times the seed replicates; each cell is generated, labelled, ranked (and pushed) on
//! its own, recorded when finished, and the final CSVs are rebuilt from the finished cells in
//! cell order, so a resumed or sharded-then-merged sweep yields the same bytes as one clean run.

pub mod cells;
pub mod episodes;
pub mod rows;
pub mod run;
pub mod scenario;
pub mod shared;

pub use cells::{Cell, expand_cells};
pub use run::{CELL_RANKER, SweepOptions, SweepPlots, merge_sweeps, run_sweep};
pub use scenario::{Scenario, load_scenario};
