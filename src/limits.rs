//! Sane ranges of the counts a user gives, and the work budget of a run
//! (docs/design.md#sane-ranges).
//!
//! Two kinds of limit. A **hard range** is refused always: beyond it a run would exhaust memory
//! before doing anything useful (a split of 4·10⁹ scene indices, 10⁶ sweep cells held at once).
//! The **work budget** is refused unless the caller says it means it (`--allow-large`): a run
//! estimated at more than [`WORK_BUDGET`] default-scene equivalents, which is hours of CPU on a
//! workstation, is far more often a typo (`--scenes 20000000`, a voxel size of 0.5 mm on a
//! 1,000-scene sweep) than a plan.

use crate::cloud::CloudConfig;
use crate::plant::PlantConfig;

/// Most scenes in one dataset (hard; its split and per-scene tables are held in memory).
pub const MAX_SCENES: u32 = 1_000_000;
/// Most seed replicates of one scenario (hard).
pub const MAX_SEEDS: u32 = 1_000;
/// Most cells of one sweep (hard; cells are expanded and held before the first runs).
pub const MAX_CELLS: usize = 10_000;
/// Most distinct instances in one point cloud given to the network or a ranker (hard; the
/// graph's candidate pairs grow with the square of it). A generated greenhouse scene has a few
/// hundred organs.
pub const MAX_INSTANCES: usize = 10_000;
/// Work a run may take without `--allow-large`, in default-scene equivalents
/// ([`scene_work`]; one push trial counts as one).
pub const WORK_BUDGET: f64 = 20_000.0;

/// Largest training jitter σ a run may ask for, metres (`--jitter`, `train.jitter`): 5 cm
/// moves a point further than most leaves are wide.
pub const MAX_JITTER: f64 = 0.05;
/// Largest initial learning rate a run may ask for (`--lr`, `train.lr`).
pub const MAX_LR: f64 = 1.0;

/// Checks a training jitter σ: [0, [`MAX_JITTER`]] m.
pub fn check_jitter(j: f64) -> Result<(), String> {
    if j.is_finite() && (0.0..=MAX_JITTER).contains(&j) {
        Ok(())
    } else {
        Err(format!("{j} must lie in [0, {MAX_JITTER}] m"))
    }
}

/// Checks an initial learning rate: (0, [`MAX_LR`]].
pub fn check_lr(lr: f64) -> Result<(), String> {
    if lr.is_finite() && lr > 0.0 && lr <= MAX_LR { Ok(()) } else { Err(format!("{lr} must lie in (0, {MAX_LR}]")) }
}

/// Queries per scene assumed for a push benchmark that pushes every eligible query.
const ALL_QUERIES_PER_SCENE: f64 = 50.0;

/// Estimated cost of generating one scene relative to one of the default configuration: points
/// grow with the inverse square of the voxel size and linearly with the samples per voxel
/// area and with the largest number of stems a scene may hold.
pub fn scene_work(plant: &PlantConfig, cloud: &CloudConfig) -> f64 {
    let d = (PlantConfig::default(), CloudConfig::default());
    let stems = |p: &PlantConfig| {
        p.row.rows.1 as f64
            * p.row.stems_per_row.1 as f64
            * p.stem.training.as_ref().map_or(1.0, |t| t.stems_per_plant.1 as f64)
    };
    let voxel = (d.1.voxel_size / cloud.voxel_size).powi(2);
    voxel * (cloud.samples_per_voxel_area / d.1.samples_per_voxel_area) * (stems(plant) / stems(&d.0))
}

/// Estimated work of a dataset of `scenes` scenes ([`scene_work`] each).
pub fn dataset_work(scenes: u32, plant: &PlantConfig, cloud: &CloudConfig) -> f64 {
    scenes as f64 * scene_work(plant, cloud)
}

/// Estimated push trials of a benchmark over `scenes` scenes with `rankers` rankers, at most
/// `queries_per_scene` queries each (`None`: every eligible one, taken as 50).
pub fn push_trials(scenes: u32, rankers: usize, queries_per_scene: Option<usize>) -> f64 {
    scenes as f64 * rankers as f64 * queries_per_scene.map_or(ALL_QUERIES_PER_SCENE, |q| q as f64)
}

/// Candidate leaves `greedy-sim` pushes per episode step, as estimated: about the mean number of
/// candidates per fruit of the default canopy (6.5 on 120 scenes of seed 0).
pub const GREEDY_PUSHES_PER_STEP: f64 = 7.0;

/// Estimated pushes of closed-loop episodes over `scenes` scenes with `rankers` rankers and
/// `greedy-sim`, `queries_per_scene` episodes each (0: every eligible query, taken as 50), at most
/// `max_pushes` steps: each ranker pushes once per step, `greedy-sim` tries every remaining
/// candidate ([`GREEDY_PUSHES_PER_STEP`]).
pub fn episode_pushes(scenes: u32, rankers: usize, queries_per_scene: usize, max_pushes: usize) -> f64 {
    let q = if queries_per_scene == 0 { ALL_QUERIES_PER_SCENE } else { queries_per_scene as f64 };
    scenes as f64 * q * max_pushes as f64 * (rankers as f64 + GREEDY_PUSHES_PER_STEP)
}

/// Refuses `work` beyond [`WORK_BUDGET`] unless `allow_large`; `what` says what was estimated.
pub fn check_budget(what: &str, work: f64, allow_large: bool) -> Result<(), String> {
    if work.is_finite() && (allow_large || work <= WORK_BUDGET) {
        return Ok(());
    }
    Err(format!(
        "{what} is estimated at {work:.0} default-scene equivalents, beyond the budget of {WORK_BUDGET:.0} \
         (docs/design.md#sane-ranges); pass --allow-large to run it anyway"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_scene_is_one_unit_and_a_finer_voxel_costs_its_square() {
        let (p, c) = (PlantConfig::default(), CloudConfig::default());
        assert_eq!(scene_work(&p, &c), 1.0);
        let fine = CloudConfig { voxel_size: 0.002, ..c };
        assert_eq!(scene_work(&p, &fine), 4.0);
        assert!(scene_work(&PlantConfig::greenhouse(), &CloudConfig::default()) > 1.0);
        assert_eq!(dataset_work(250, &p, &CloudConfig::default()), 250.0);
    }

    #[test]
    fn the_budget_refuses_unless_allowed() {
        assert!(check_budget("x", WORK_BUDGET, false).is_ok());
        let e = check_budget("generating 4000000 scenes", 4e6, false).unwrap_err();
        assert!(e.contains("--allow-large") && e.contains("4000000"), "{e}");
        assert!(check_budget("x", 4e6, true).is_ok());
        assert!(check_budget("x", f64::INFINITY, true).is_err());
        assert_eq!(push_trials(10, 2, None), 1000.0);
    }
}
