//! MAE of 3-vectors: node position offsets Δc and Δe, in metres.

use anyhow::{Result, ensure};

/// Mean absolute error over all nodes and the 3 axes:
/// Σ_n Σ_a |pred[n][a] − truth[n][a]| / (3 · N), in the inputs' unit (metres).
///
/// Averaging per component (not per Euclidean norm) is what docs/design.md#metrics
/// defines. Returns `Ok(None)` for empty inputs (no nodes, no mean)
/// and an error when the slices have different lengths, since pairing nodes
/// by index would then be meaningless. NaN components propagate to a NaN
/// result so a broken prediction is visible rather than silently dropped.
pub fn mae_vec3(pred: &[[f64; 3]], truth: &[[f64; 3]]) -> Result<Option<f64>> {
    ensure!(pred.len() == truth.len(), "mae_vec3: {} predictions but {} ground-truth vectors", pred.len(), truth.len());
    if pred.is_empty() {
        return Ok(None);
    }
    let sum: f64 = pred.iter().zip(truth).flat_map(|(p, t)| (0..3).map(move |a| (p[a] - t[a]).abs())).sum();
    Ok(Some(sum / (3 * pred.len()) as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_mae() {
        // |errors| = (0.1, 0.2, 0.3) and (0, 0, 0.6) → 1.2 / 6 = 0.2.
        let p = [[0.1, -0.2, 0.3], [1.0, 1.0, 1.6]];
        let t = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]];
        let m = mae_vec3(&p, &t).unwrap().unwrap();
        assert!((m - 0.2).abs() < 1e-12, "{m}");
    }

    #[test]
    fn empty_mismatch_and_nan() {
        assert_eq!(mae_vec3(&[], &[]).unwrap(), None);
        assert!(mae_vec3(&[[0.0; 3]], &[]).is_err());
        assert!(mae_vec3(&[[f64::NAN, 0.0, 0.0]], &[[0.0; 3]]).unwrap().unwrap().is_nan());
    }
}
