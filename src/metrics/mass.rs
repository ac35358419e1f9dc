//! Mass@K(Z): how much of a fruit's occluding mass the ranker's top Z leaves
//! account for, averaged over viewing directions.

use super::ranking::{RankedCandidate, gains_valid, predicted_order};

/// Epsilon added to each direction's total mass in the Mass@K denominator.
///
/// It makes a direction without occluding mass score 0 instead of 0/0, exactly
/// as docs/design.md#metrics defines it.
pub const MASS_EPS: f64 = 1e-9;

/// Mass fraction of one direction k: (Σ m over the `z` leaves ranked first) /
/// (Σ_j m_ijk + [`MASS_EPS`]).
///
/// An empty slice (or all-zero masses) gives 0/(0 + 1e-9) = 0. The result lies
/// in [0, 1). Returns `None` if a gain is negative or non-finite.
pub fn mass_fraction_at_k(cands: &[RankedCandidate], z: usize) -> Option<f64> {
    if !gains_valid(cands) {
        return None;
    }
    let total: f64 = cands.iter().map(|c| c.gain).sum();
    let top: f64 = predicted_order(cands).into_iter().take(z).map(|i| cands[i].gain).sum();
    Some(top / (total + MASS_EPS))
}

/// Mass@K(Z) of one fruit: mean over directions of [`mass_fraction_at_k`].
///
/// `directions[k]` holds the candidates of direction k; directions with no
/// candidates are still counted and contribute 0, so the mean is over *all*
/// directions given. Returns `None` when `directions` is empty (the mean is
/// undefined) or any direction has an invalid gain.
pub fn mass_at_k<D: AsRef<[RankedCandidate]>>(directions: &[D], z: usize) -> Option<f64> {
    if directions.is_empty() {
        return None;
    }
    let mut sum = 0.0;
    for d in directions {
        sum += mass_fraction_at_k(d.as_ref(), z)?;
    }
    Some(sum / directions.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn c(leaf: u32, gain: f64, score: f64) -> RankedCandidate {
        RankedCandidate { leaf, gain, score }
    }

    #[test]
    fn hand_computed_two_directions_and_an_empty_one() {
        // Direction 0: masses 0.6 (score .1), 0.3 (score .9), 0.1 (score .5).
        //   Top-1 = leaf 1 → 0.3 / (1.0 + 1e-9); top-2 adds leaf 2 → 0.4/(1+1e-9).
        // Direction 1: single leaf of mass 0.2 → top-1 = 0.2/(0.2+1e-9) ≈ 1.
        // Direction 2: no candidates → 0.
        let d0 = vec![c(0, 0.6, 0.1), c(1, 0.3, 0.9), c(2, 0.1, 0.5)];
        let d1 = vec![c(5, 0.2, 0.0)];
        let d2: Vec<RankedCandidate> = vec![];
        let dirs = [d0, d1, d2];
        let m1 = mass_at_k(&dirs, 1).unwrap();
        let e1 = (0.3 / (1.0 + 1e-9) + 0.2 / (0.2 + 1e-9) + 0.0) / 3.0;
        assert!((m1 - e1).abs() < 1e-12, "{m1} vs {e1}");
        let m2 = mass_at_k(&dirs, 2).unwrap();
        let e2 = (0.4 / (1.0 + 1e-9) + 0.2 / (0.2 + 1e-9)) / 3.0;
        assert!((m2 - e2).abs() < 1e-12);
        assert_eq!(mass_fraction_at_k(&[], 3), Some(0.0));
        assert_eq!(mass_fraction_at_k(&[c(0, 0.0, 1.0)], 3), Some(0.0));
    }

    #[test]
    fn empty_or_invalid_input_is_none() {
        let none: [Vec<RankedCandidate>; 0] = [];
        assert_eq!(mass_at_k(&none, 1), None);
        assert_eq!(mass_at_k(&[vec![c(0, f64::INFINITY, 0.0)]], 1), None);
    }

    #[test]
    fn property_mass_in_unit_interval_and_monotone_in_z() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        for _ in 0..2000 {
            let n_dirs = rng.random_range(1..8);
            let dirs: Vec<Vec<RankedCandidate>> = (0..n_dirs)
                .map(|_| {
                    let n = rng.random_range(0..10);
                    (0..n)
                        .map(|j| {
                            let gain = if rng.random_bool(0.3) { 0.0 } else { rng.random::<f64>() };
                            let score = if rng.random_bool(0.05) { f64::NAN } else { rng.random() };
                            c(j, gain, score)
                        })
                        .collect()
                })
                .collect();
            let mut prev = 0.0;
            for z in 0..12 {
                let m = mass_at_k(&dirs, z).unwrap();
                assert!((0.0..=1.0).contains(&m), "Mass@K {m}");
                // Taking more leaves can only add mass.
                assert!(m >= prev - 1e-15, "not monotone: {prev} → {m}");
                prev = m;
            }
        }
    }
}
