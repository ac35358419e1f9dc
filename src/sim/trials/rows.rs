//! The rows of the push benchmark's outputs: one per push, per query and ranker, per ranker,
//! and their CSV records.

use crate::metrics::MeanInterval;
use crate::sim::physics::SettleReport;
use crate::sim::push::{Primitive, StopReason};
use crate::util::csv_fields;
use serde::{Deserialize, Serialize};

/// One push (one row of `trials.csv`, its fields the columns).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction 0–17.
    pub direction: usize,
    /// Pushed leaf.
    pub leaf: u32,
    /// Labelled union.
    #[serde(with = "csv_fields::fixed6")]
    pub u_label: f64,
    /// Union in the settled scene's re-render.
    #[serde(with = "csv_fields::fixed6")]
    pub u_before: f64,
    /// Union while the finger holds.
    #[serde(with = "csv_fields::fixed6")]
    pub u_after: f64,
    /// u_before − u_after.
    #[serde(with = "csv_fields::fixed6")]
    pub gain: f64,
    /// Share of the silhouette the robot itself covers while holding.
    #[serde(with = "csv_fields::fixed6")]
    pub finger_occlusion: f64,
    /// Share of the silhouette newly covered by other leaves.
    #[serde(with = "csv_fields::fixed6")]
    pub others_into_view: f64,
    /// Fruit displacement from its settled position, mm.
    #[serde(with = "csv_fields::fixed3")]
    pub fruit_displacement_mm: f64,
    /// Pushed leaf's largest joint rotation, degrees.
    #[serde(with = "csv_fields::fixed3")]
    pub max_joint_deg: f64,
    /// Largest robot contact impulse in one step, N·s.
    #[serde(with = "csv_fields::sci6")]
    pub max_impulse: f64,
    /// Whether the robot touched the pushed leaf.
    #[serde(with = "csv_fields::bit")]
    pub touched: bool,
    /// Labelled potential, exclusive and mass of the leaf.
    #[serde(with = "csv_fields::fixed6")]
    pub potential: f64,
    /// Exclusive label.
    #[serde(with = "csv_fields::fixed6")]
    pub exclusive: f64,
    /// Mass label.
    #[serde(with = "csv_fields::fixed6")]
    pub mass: f64,
    /// Steps simulated.
    pub steps: usize,
    /// Soft leaves: peak edge stress of the pushed blade over its tear threshold (else empty).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub peak_stress: Option<f64>,
    /// Blow-up, engine reset or unreachable target (the trial then counts as gain 0).
    pub failure: Option<String>,
    /// Primitive of the push (`hold` or `sweep`).
    pub primitive: Primitive,
    /// Why the finger stopped: `clear`, `max-push`, `max-force` (hold) or `sweep-end`.
    pub stop: StopReason,
    /// Finger travel along the sweep direction from its start beside the leaf, mm.
    #[serde(with = "csv_fields::fixed3")]
    pub travel_mm: f64,
    /// The pushed leaf's largest joint rotation from its settled pose at the end of the hold,
    /// degrees (empty where the engine does not track it: soft leaves, MuJoCo).
    #[serde(with = "csv_fields::opt_fixed3")]
    pub final_joint_deg: Option<f64>,
    /// Largest contact force of a step (impulse over the step) of the robot on the pushed leaf
    /// (hold; what `--max-force` limits) or on anything (sweep), N.
    #[serde(with = "csv_fields::fixed6")]
    pub peak_force_n: f64,
    /// Hold: largest contact force of a step of the robot on other organs (fruits, peduncles,
    /// other leaves; they do not stop the push), N; 0 for the sweep.
    #[serde(with = "csv_fields::fixed6")]
    pub peak_force_other_n: f64,
}

/// One query for one ranker (a row of `queries.csv` as a [`QueryRecord`]).
#[derive(Clone, Debug, PartialEq)]
pub struct QueryRow {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction.
    pub direction: usize,
    /// Ranker name.
    pub ranker: String,
    /// Labelled union.
    pub u_label: f64,
    /// Settled union.
    pub u_before: f64,
    /// Candidate leaves.
    pub candidates: usize,
    /// Candidates pushed (covering part of the fruit in view).
    pub pushed: usize,
    /// Top-3 picks.
    pub picks: Vec<u32>,
    /// gain@1..3: U before − U after the ranker's first k picks pushed in order on one world,
    /// each pushed leaf clipped where its push left it (`None` for k ≥ 2 only in files written
    /// before soft leaves ran cumulative pushes; gain@1 is always there).
    pub gain: [Option<f64>; 3],
    /// best@1..3: the best single push (each from the settled scene) among the first k picks.
    pub best: [f64; 3],
    /// Best single-push gain over all candidates.
    pub best_gain: f64,
    /// gain@1 / best gain (None if best < [`MIN_BEST_GAIN`]).
    pub efficiency: Option<f64>,
    /// best − gain@1.
    pub regret: f64,
    /// U after the top-1 push.
    pub u_after_top1: f64,
    /// u_after_top1 < 0.25.
    pub success: bool,
    /// Spearman ρ between the ranker's scores and the simulated gains (pushed candidates).
    pub rho_score: Option<f64>,
    /// Spearman ρ of exclusive, mass, potential labels vs simulated gains.
    pub rho_labels: [Option<f64>; 3],
}

/// Summary of one ranker (a row of `summary.csv` as a [`SummaryRecord`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    /// Ranker name.
    pub ranker: String,
    /// Queries.
    pub queries: usize,
    /// Mean gain@1..3 (cumulative) with 95 % bootstrap intervals.
    pub gain: [Option<MeanInterval>; 3],
    /// Mean best@1..3 (best single push among the first k picks).
    pub best: [Option<f64>; 3],
    /// Mean efficiency with its interval, over queries where it is defined.
    pub efficiency: Option<MeanInterval>,
    /// Queries with a defined efficiency.
    pub efficiency_queries: usize,
    /// Mean regret.
    pub regret: Option<f64>,
    /// Success rate with its interval.
    pub success: Option<MeanInterval>,
    /// Mean per-query Spearman ρ of the ranker's scores vs gains.
    pub rho_score: Option<f64>,
}

/// Label–gain agreement over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LabelCorrelations {
    /// Mean per-query Spearman ρ (exclusive, mass, potential).
    pub per_query: [Option<f64>; 3],
    /// Queries where ρ was defined (exclusive, mass, potential).
    pub queries: [usize; 3],
    /// Spearman ρ pooled over all pushes.
    pub pooled: [Option<f64>; 3],
}

/// Everything a run produced.
#[derive(Clone, Debug)]
pub struct PushOutput {
    /// One row per push, in (scene, fruit, direction, leaf) order.
    pub trials: Vec<TrialRow>,
    /// One row per query and ranker (rankers in the order given, then the sim-oracle).
    pub queries: Vec<QueryRow>,
    /// One row per ranker, then the sim-oracle.
    pub summary: Vec<SummaryRow>,
    /// Paired comparison of every pair of rankers (sim-oracle included) on gain@1, gain@3 and
    /// success over their common queries (`pairs.csv`).
    pub pairs: Vec<crate::metrics::paired::PairRow>,
    /// Label–gain correlations.
    pub correlations: LabelCorrelations,
    /// Settle report per scene.
    pub settle: Vec<(u32, SettleReport)>,
    /// Seconds spent loading and settling scenes.
    pub setup_seconds: f64,
    /// Seconds spent in the single-push trials (physics + re-render).
    pub trial_seconds: f64,
    /// Seconds spent in the cumulative top-k pushes.
    pub cumulative_seconds: f64,
    /// Trials that blew up or were unreachable.
    pub failures: usize,
}

/// One row of `queries.csv`: a [`QueryRow`] with its arrays spread over named columns.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QueryRecord {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction.
    pub direction: usize,
    /// Ranker name.
    pub ranker: String,
    /// Labelled union.
    #[serde(with = "csv_fields::fixed6")]
    pub u_label: f64,
    /// Settled union.
    #[serde(with = "csv_fields::fixed6")]
    pub u_before: f64,
    /// Candidate leaves.
    pub candidates: usize,
    /// Candidates pushed.
    pub pushed: usize,
    /// Top-3 picks, `;`-joined.
    #[serde(with = "csv_fields::ids")]
    pub picks: Vec<u32>,
    /// gain@1 (the top pick pushed from the settled scene).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1: Option<f64>,
    /// gain@2: the top two picks pushed in order on one world, the first clipped (empty in files
    /// written before soft leaves ran cumulative pushes).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain2: Option<f64>,
    /// gain@3: the top three picks pushed in order.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain3: Option<f64>,
    /// best@1: the top pick's single-push gain (= gain@1).
    #[serde(with = "csv_fields::fixed6")]
    pub best1: f64,
    /// best@2: the best single push among the top two picks.
    #[serde(with = "csv_fields::fixed6")]
    pub best2: f64,
    /// best@3: the best single push among the top three picks.
    #[serde(with = "csv_fields::fixed6")]
    pub best3: f64,
    /// Best single-push gain.
    #[serde(with = "csv_fields::fixed6")]
    pub best_gain: f64,
    /// gain@1 / best gain.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency: Option<f64>,
    /// best − gain@1.
    #[serde(with = "csv_fields::fixed6")]
    pub regret: f64,
    /// U after the top-1 push.
    #[serde(with = "csv_fields::fixed6")]
    pub u_after_top1: f64,
    /// u_after_top1 < 0.25.
    #[serde(with = "csv_fields::bit")]
    pub success: bool,
    /// Spearman ρ of the ranker's scores vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_score: Option<f64>,
    /// Spearman ρ of the exclusive label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_exclusive: Option<f64>,
    /// Spearman ρ of the mass label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_mass: Option<f64>,
    /// Spearman ρ of the potential label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_potential: Option<f64>,
}

impl From<&QueryRow> for QueryRecord {
    fn from(r: &QueryRow) -> Self {
        Self {
            scene: r.scene,
            fruit: r.fruit,
            direction: r.direction,
            ranker: r.ranker.clone(),
            u_label: r.u_label,
            u_before: r.u_before,
            candidates: r.candidates,
            pushed: r.pushed,
            picks: r.picks.clone(),
            gain1: r.gain[0],
            gain2: r.gain[1],
            gain3: r.gain[2],
            best1: r.best[0],
            best2: r.best[1],
            best3: r.best[2],
            best_gain: r.best_gain,
            efficiency: r.efficiency,
            regret: r.regret,
            u_after_top1: r.u_after_top1,
            success: r.success,
            rho_score: r.rho_score,
            rho_exclusive: r.rho_labels[0],
            rho_mass: r.rho_labels[1],
            rho_potential: r.rho_labels[2],
        }
    }
}

impl From<QueryRecord> for QueryRow {
    fn from(r: QueryRecord) -> Self {
        Self {
            scene: r.scene,
            fruit: r.fruit,
            direction: r.direction,
            ranker: r.ranker,
            u_label: r.u_label,
            u_before: r.u_before,
            candidates: r.candidates,
            pushed: r.pushed,
            picks: r.picks,
            gain: [r.gain1, r.gain2, r.gain3],
            best: [r.best1, r.best2, r.best3],
            best_gain: r.best_gain,
            efficiency: r.efficiency,
            regret: r.regret,
            u_after_top1: r.u_after_top1,
            success: r.success,
            rho_score: r.rho_score,
            rho_labels: [r.rho_exclusive, r.rho_mass, r.rho_potential],
        }
    }
}

/// One row of `summary.csv`: a [`SummaryRow`], its intervals spread over `_lo`/`_hi` columns,
/// closed by the run's label–gain correlations (the same in every row).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SummaryRecord {
    /// Ranker name.
    pub ranker: String,
    /// Queries.
    pub queries: usize,
    /// Mean gain@1.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1: Option<f64>,
    /// Its 95 % interval, low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1_hi: Option<f64>,
    /// Mean gain@2.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain2: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain2_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain2_hi: Option<f64>,
    /// Mean gain@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain3: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain3_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain3_hi: Option<f64>,
    /// Mean best@1 (= gain@1).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub best1: Option<f64>,
    /// Mean best@2 (best single push among the first two picks).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub best2: Option<f64>,
    /// Mean best@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub best3: Option<f64>,
    /// Mean efficiency.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency_hi: Option<f64>,
    /// Queries with a defined efficiency.
    pub efficiency_queries: usize,
    /// Mean regret.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub regret: Option<f64>,
    /// Success rate.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success_hi: Option<f64>,
    /// Mean per-query ρ of the ranker's scores vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_score: Option<f64>,
    /// Mean per-query ρ of the exclusive label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_exclusive: Option<f64>,
    /// Mean per-query ρ of the mass label.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_mass: Option<f64>,
    /// Mean per-query ρ of the potential label.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_potential: Option<f64>,
    /// ρ of the exclusive label pooled over all pushes.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_exclusive_pooled: Option<f64>,
    /// ρ of the mass label, pooled.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_mass_pooled: Option<f64>,
    /// ρ of the potential label, pooled.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_potential_pooled: Option<f64>,
}

impl SummaryRecord {
    /// The row of one ranker's summary in a run with label correlations `c`.
    pub fn new(r: &SummaryRow, c: &LabelCorrelations) -> Self {
        let mean = |m: Option<MeanInterval>| m.map(|m| m.mean);
        let lo = |m: Option<MeanInterval>| m.map(|m| m.lo);
        let hi = |m: Option<MeanInterval>| m.map(|m| m.hi);
        Self {
            ranker: r.ranker.clone(),
            queries: r.queries,
            gain1: mean(r.gain[0]),
            gain1_lo: lo(r.gain[0]),
            gain1_hi: hi(r.gain[0]),
            gain2: mean(r.gain[1]),
            gain2_lo: lo(r.gain[1]),
            gain2_hi: hi(r.gain[1]),
            gain3: mean(r.gain[2]),
            gain3_lo: lo(r.gain[2]),
            gain3_hi: hi(r.gain[2]),
            best1: r.best[0],
            best2: r.best[1],
            best3: r.best[2],
            efficiency: mean(r.efficiency),
            efficiency_lo: lo(r.efficiency),
            efficiency_hi: hi(r.efficiency),
            efficiency_queries: r.efficiency_queries,
            regret: r.regret,
            success: mean(r.success),
            success_lo: lo(r.success),
            success_hi: hi(r.success),
            rho_score: r.rho_score,
            rho_exclusive: c.per_query[0],
            rho_mass: c.per_query[1],
            rho_potential: c.per_query[2],
            rho_exclusive_pooled: c.pooled[0],
            rho_mass_pooled: c.pooled[1],
            rho_potential_pooled: c.pooled[2],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::csv_rows::assert_round_trip;

    #[test]
    fn push_rows_round_trip() {
        let t = TrialRow {
            scene: 1,
            fruit: 12,
            direction: 17,
            leaf: 30,
            u_label: 0.5,
            u_before: 0.4375,
            u_after: 0.25,
            gain: 0.1875,
            finger_occlusion: 0.015625,
            others_into_view: 0.0,
            fruit_displacement_mm: 1.25,
            max_joint_deg: 12.5,
            max_impulse: 0.0015,
            touched: true,
            potential: 0.375,
            exclusive: 0.125,
            mass: 0.25,
            steps: 240,
            peak_stress: Some(0.5),
            failure: None,
            primitive: Primitive::Hold,
            stop: StopReason::MaxForce,
            travel_mm: 42.5,
            final_joint_deg: Some(30.25),
            peak_force_n: 1.5,
            peak_force_other_n: 3.25,
        };
        let failed =
            TrialRow { failure: Some("blow-up, \"reset\"".into()), peak_stress: None, touched: false, ..t.clone() };
        assert_round_trip(&[t, failed]);
        let q = QueryRow {
            scene: 1,
            fruit: 12,
            direction: 3,
            ranker: "silhouette".into(),
            u_label: 0.5,
            u_before: 0.4375,
            candidates: 6,
            pushed: 4,
            picks: vec![30, 31, 7],
            gain: [Some(0.125), Some(0.25), None],
            best: [0.125, 0.25, 0.25],
            best_gain: 0.3125,
            efficiency: Some(0.4),
            regret: 0.1875,
            u_after_top1: 0.3125,
            success: false,
            rho_score: Some(-0.5),
            rho_labels: [Some(1.0), None, Some(0.25)],
        };
        let records = [QueryRecord::from(&q)];
        assert_round_trip(&records);
        assert_eq!(QueryRow::from(records[0].clone()), q);
        let m = |x: f64| Some(MeanInterval { mean: x, lo: x - 0.125, hi: x + 0.125 });
        let summary = SummaryRow {
            ranker: "random".into(),
            queries: 24,
            gain: [m(0.25), m(0.5), None],
            best: [Some(0.25), Some(0.375), None],
            efficiency: m(0.75),
            efficiency_queries: 20,
            regret: Some(0.0625),
            success: None,
            rho_score: None,
        };
        let c = LabelCorrelations { per_query: [Some(0.5), None, Some(0.25)], queries: [3, 0, 3], pooled: [None; 3] };
        assert_round_trip(&[SummaryRecord::new(&summary, &c), SummaryRecord::default()]);
    }
}
