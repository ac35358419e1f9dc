//! Ranking and regression metrics for the occlusion benchmarks.
//!
//! Everything here is a pure function over plain data: no I/O, no global
//! state, so the same code scores SG-DOR, baselines and the push benchmark.
//!
//! Concepts, one file each:
//! - [`ranking`]: per-query predicted ordering, NDCG@k, dominant occluder, R@k.
//! - [`mass`]: Mass@K(Z), the share of occluding mass removed by the top Z leaves.
//! - [`summary`]: [`RankingSummary`], an accumulator of per-query ranking metrics.
//! - [`threshold_f1`]: best F1 over all thresholds (Occl Dir F1, Edge Exist F1).
//! - [`union_mae`]: union-occlusion MAE binned by ground-truth occlusion.
//! - [`regression`]: MAE of 3-vectors (Δc, Δe).
//! - [`bootstrap`]: seeded percentile-bootstrap interval of a mean.
//! - [`wilcoxon`]: Wilcoxon signed-rank test (scipy's default rules).
//! - [`paired`]: paired comparison of two rankers (cluster-bootstrap CI of the mean difference,
//!   Wilcoxon p, win/tie/loss, power), and the rows of `pairs.csv`.

pub mod bootstrap;
pub mod mass;
pub mod paired;
pub mod ranking;
pub mod regression;
pub mod summary;
pub mod threshold_f1;
pub mod union_mae;
pub mod wilcoxon;

pub use bootstrap::{Estimate, MeanInterval, bootstrap_mean_ci95, bootstrap_mean_interval};
pub use mass::{MASS_EPS, mass_at_k, mass_fraction_at_k};
pub use paired::{
    DuplicateQuery, Interval, Keyed, PairRow, PairedComparison, PairedOptions, PairedSample, Pairing, QueryValues,
    RankerQueries, cluster_bootstrap_means, compare_paired, n_for_power, pair_by_query, pair_rows, separated_pairs,
    separates,
};
pub use ranking::{
    QueryMetrics, RankedCandidate, dcg_at_k, dominant_in_top_k, dominant_index, evaluate_query, ndcg_at_3, ndcg_at_k,
    predicted_order,
};
pub use regression::mae_vec3;
pub use summary::{RankingMeans, RankingSummary};
pub use threshold_f1::{BestF1, best_f1, edge_exist_f1, f1_at_threshold, occl_dir_f1};
pub use union_mae::{BinMae, UnionMae, union_mae};
pub use wilcoxon::{WilcoxonMethod, WilcoxonTest, wilcoxon_signed_rank};
