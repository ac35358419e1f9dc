//! PointNet++ with multi-scale grouping (MSG) on per-instance point sets.
//!
//! The index work (farthest point sampling, ball queries) runs in Rust over instances with
//! rayon, ahead of the forward pass (it only depends on the points); the shared MLPs, gathers
//! and max-pools run in libtorch on the whole batch of instances at once.

use super::config::{EncoderConfig, SaLevel};
use super::formulation::Formulation;
use rayon::prelude::*;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Scale of coordinates fed to the group-all MLP (centred instance coordinates / 0.1 m).
pub const GLOBAL_SCALE: f64 = 0.1;

/// Farthest point sampling of `npoint` indices from `pts`, starting at index 0 (sampled points
/// are already in random order). Ties keep the lowest index. `npoint ≤ pts.len()`.
pub fn farthest_point_sampling(pts: &[[f32; 3]], npoint: usize) -> Vec<usize> {
    let n = pts.len();
    let mut out = Vec::with_capacity(npoint);
    if n == 0 || npoint == 0 {
        return out;
    }
    let mut dist = vec![f32::INFINITY; n];
    let mut cur = 0usize;
    for _ in 0..npoint.min(n) {
        out.push(cur);
        let c = pts[cur];
        let mut best = (f32::NEG_INFINITY, 0usize);
        for (i, p) in pts.iter().enumerate() {
            let d = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2);
            if d < dist[i] {
                dist[i] = d;
            }
            if dist[i] > best.0 {
                best = (dist[i], i);
            }
        }
        cur = best.1;
    }
    while out.len() < npoint {
        out.push(out[out.len() % n.max(1)]);
    }
    out
}

/// Ball query: for each centre, the first `nsample` point indices (ascending) within `radius`,
/// padded by repeating the first hit (the nearest point if none is within the radius).
pub fn ball_query(pts: &[[f32; 3]], centres: &[[f32; 3]], radius: f32, nsample: usize) -> Vec<usize> {
    let r2 = radius * radius;
    let mut out = Vec::with_capacity(centres.len() * nsample);
    for c in centres {
        let start = out.len();
        let mut nearest = (f32::INFINITY, 0usize);
        for (i, p) in pts.iter().enumerate() {
            let d = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2);
            if d < nearest.0 {
                nearest = (d, i);
            }
            if d <= r2 && out.len() - start < nsample {
                out.push(i);
            }
        }
        let first = if out.len() > start { out[start] } else { nearest.1 };
        while out.len() - start < nsample {
            out.push(first);
        }
    }
    out
}

/// Index tensors of one MSG level for a batch of instances (flat into the batch).
#[derive(Debug)]
pub struct LevelIndex {
    /// Centroid indices into the level's input points, flat over the batch: `[B·npoint]`.
    pub centroids: Vec<i64>,
    /// Per scale, group member indices flat over the batch: `[B·npoint·nsample]`.
    pub groups: Vec<Vec<i64>>,
}

/// All precomputed indices of the encoder for a batch of instances.
#[derive(Debug)]
pub struct EncoderIndex {
    /// Instances in the batch.
    pub instances: usize,
    /// One entry per level.
    pub levels: Vec<LevelIndex>,
}

/// Computes FPS and ball-query indices for every instance (rayon over instances).
/// `points` is `[B][N_p]` centred coordinates.
pub fn encoder_index(cfg: &EncoderConfig, points: &[Vec<[f32; 3]>]) -> EncoderIndex {
    // Per instance, per level: the sampled centre indices and each centre's ball-query group.
    type LevelGroups = (Vec<usize>, Vec<Vec<usize>>);
    let per_instance: Vec<Vec<LevelGroups>> = points
        .par_iter()
        .map(|pts| {
            let mut cur: Vec<[f32; 3]> = pts.clone();
            let mut levels = Vec::with_capacity(cfg.levels.len());
            for l in &cfg.levels {
                let cidx = farthest_point_sampling(&cur, l.npoint);
                let centres: Vec<[f32; 3]> = cidx.iter().map(|&i| cur[i]).collect();
                let groups =
                    l.radii.iter().zip(&l.nsample).map(|(&r, &ns)| ball_query(&cur, &centres, r, ns)).collect();
                levels.push((cidx, groups));
                cur = centres;
            }
            levels
        })
        .collect();
    let b = points.len();
    let mut levels = Vec::with_capacity(cfg.levels.len());
    let mut n_in = cfg.points;
    for (li, l) in cfg.levels.iter().enumerate() {
        let mut centroids = Vec::with_capacity(b * l.npoint);
        let mut groups: Vec<Vec<i64>> = l.nsample.iter().map(|ns| Vec::with_capacity(b * l.npoint * ns)).collect();
        for (bi, inst) in per_instance.iter().enumerate() {
            let base = (bi * n_in) as i64;
            centroids.extend(inst[li].0.iter().map(|&i| base + i as i64));
            for (s, g) in inst[li].1.iter().enumerate() {
                groups[s].extend(g.iter().map(|&i| base + i as i64));
            }
        }
        levels.push(LevelIndex { centroids, groups });
        n_in = l.npoint;
    }
    EncoderIndex { instances: b, levels }
}

/// Shared MLP over the last dimension: Linear → LayerNorm → ReLU per layer.
#[derive(Debug)]
pub struct SharedMlp {
    layers: Vec<(nn::Linear, nn::LayerNorm)>,
}

impl SharedMlp {
    /// Widths `input → widths[0] → …`.
    pub fn new(p: nn::Path, input: usize, widths: &[usize]) -> Self {
        let mut layers = Vec::new();
        let mut c = input as i64;
        for (i, &w) in widths.iter().enumerate() {
            let lin = nn::linear(&p / format!("lin{i}"), c, w as i64, Default::default());
            let ln = nn::layer_norm(&p / format!("ln{i}"), vec![w as i64], Default::default());
            layers.push((lin, ln));
            c = w as i64;
        }
        Self { layers }
    }

    /// The MLP on `[…, G, C]` groups, max-pooled over the group axis `G` → `[…, W]`.
    ///
    /// `Factored` pools before the last ReLU (ReLU is monotone, so `max ∘ ReLU = ReLU ∘ max`
    /// and the gradient is the same: zero where the maximum is not positive) and with `max`
    /// instead of `amax` (one scatter backward instead of the tie-splitting mask; ties between
    /// distinct positive activations aside, duplicates from the ball query's padding are the
    /// same point, whose gradient sums to the same either way). `first` is the first layer's
    /// pre-activation when the caller computed it (see [`SharedMlp::first_weight`]).
    fn forward_max_pool(&self, xs: &Tensor, first: Option<Tensor>, formulation: Formulation) -> Tensor {
        let axis = xs.dim() as i64 - 2;
        if formulation == Formulation::Direct {
            return self.forward(xs).amax([axis], false);
        }
        let n = self.layers.len();
        let mut x = xs.shallow_clone();
        for (i, (lin, ln)) in self.layers.iter().enumerate() {
            x = match (i, &first) {
                (0, Some(pre)) => pre.apply(ln),
                _ => x.apply(lin).apply(ln),
            };
            if i + 1 < n {
                x = x.relu();
            }
        }
        x.max_dim(axis, false).0.relu()
    }

    /// Columns `start..start + len` of the first layer's weight (a view, `[W₀, len]`) and its bias.
    fn first_weight(&self, start: i64, len: i64) -> (Tensor, Option<&Tensor>) {
        let lin = &self.layers[0].0;
        (lin.ws.narrow(1, start, len), lin.bs.as_ref())
    }
}

impl Module for SharedMlp {
    fn forward(&self, xs: &Tensor) -> Tensor {
        let mut x = xs.shallow_clone();
        for (lin, ln) in &self.layers {
            x = x.apply(lin).apply(ln).relu();
        }
        x
    }
}

/// One MSG set-abstraction level.
#[derive(Debug)]
struct SaModule {
    radii: Vec<f64>,
    nsample: Vec<usize>,
    npoint: usize,
    mlps: Vec<SharedMlp>,
}

impl SaModule {
    fn new(p: nn::Path, l: &SaLevel, in_feat: usize) -> Self {
        let mlps =
            l.mlps.iter().enumerate().map(|(s, m)| SharedMlp::new(&p / format!("scale{s}"), in_feat + 3, m)).collect();
        Self { radii: l.radii.iter().map(|&r| r as f64).collect(), nsample: l.nsample.clone(), npoint: l.npoint, mlps }
    }

    fn out_dim(l: &SaLevel) -> usize {
        l.mlps.iter().map(|m| *m.last().unwrap_or(&0)).sum()
    }

    /// `xyz` `[B·n, 3]`, `feat` `[B·n, C]` or None → (`[B·npoint, 3]`, `[B·npoint, C']`).
    ///
    /// `Factored` multiplies the feature block of the first layer once per input point and
    /// gathers the products (`W [Δx ‖ f_g] = W_x Δx + (W_f f)_g`; each point is in several groups)
    /// instead of gathering and concatenating the features.
    fn forward(
        &self,
        xyz: &Tensor,
        feat: Option<&Tensor>,
        idx: &LevelIndex,
        b: usize,
        formulation: Formulation,
    ) -> (Tensor, Tensor) {
        let dev = xyz.device();
        let cidx = Tensor::from_slice(&idx.centroids).to_device(dev);
        let new_xyz = xyz.index_select(0, &cidx); // [B·np, 3]
        let mut outs = Vec::with_capacity(self.mlps.len());
        for (s, mlp) in self.mlps.iter().enumerate() {
            let ns = self.nsample[s] as i64;
            let gidx = Tensor::from_slice(&idx.groups[s]).to_device(dev);
            let gx = xyz.index_select(0, &gidx).view([(b * self.npoint) as i64, ns, 3]);
            let rel = (gx - new_xyz.unsqueeze(1)) / self.radii[s];
            let rows = (b * self.npoint) as i64;
            let pooled = match (feat, formulation) {
                (Some(f), Formulation::Direct) => {
                    let c = f.size()[1];
                    let input = Tensor::cat(&[rel, f.index_select(0, &gidx).view([rows, ns, c])], 2);
                    mlp.forward_max_pool(&input, None, formulation)
                }
                (Some(f), Formulation::Factored) => {
                    let (w_x, bias) = mlp.first_weight(0, 3);
                    let (w_f, _) = mlp.first_weight(3, f.size()[1]);
                    let per_point = f.matmul(&w_f.tr()); // [B·n, W₀]
                    let w0 = per_point.size()[1];
                    let mut pre = rel.matmul(&w_x.tr()) + per_point.index_select(0, &gidx).view([rows, ns, w0]);
                    if let Some(bias) = bias {
                        pre += bias;
                    }
                    mlp.forward_max_pool(&rel, Some(pre), formulation)
                }
                (None, _) => mlp.forward_max_pool(&rel, None, formulation),
            };
            outs.push(pooled);
        }
        (new_xyz, Tensor::cat(&outs, 1))
    }
}

/// The PointNet++ MSG encoder: `[B, N_p, 3]` centred points → h^id `[B, D]`.
#[derive(Debug)]
pub struct PointNetMsg {
    points: usize,
    levels: Vec<SaModule>,
    global: SharedMlp,
}

impl PointNetMsg {
    /// Builds the encoder under `p`.
    pub fn new(p: nn::Path, cfg: &EncoderConfig) -> Self {
        let mut in_feat = 0;
        let mut levels = Vec::new();
        for (i, l) in cfg.levels.iter().enumerate() {
            levels.push(SaModule::new(&p / format!("sa{i}"), l, in_feat));
            in_feat = SaModule::out_dim(l);
        }
        let global = SharedMlp::new(&p / "global", in_feat + 3, &cfg.global_mlp);
        Self { points: cfg.points, levels, global }
    }

    /// `points` `[B·N_p, 3]` (metres, centred per instance) with its precomputed `index`.
    pub fn forward(&self, points: &Tensor, index: &EncoderIndex) -> Tensor {
        self.forward_with(points, index, Formulation::Factored)
    }

    /// [`PointNetMsg::forward`] in the given formulation (both compute the same function).
    pub fn forward_with(&self, points: &Tensor, index: &EncoderIndex, formulation: Formulation) -> Tensor {
        let b = index.instances;
        let mut xyz = points.shallow_clone();
        let mut feat: Option<Tensor> = None;
        for (m, idx) in self.levels.iter().zip(&index.levels) {
            let (nx, nf) = m.forward(&xyz, feat.as_ref(), idx, b, formulation);
            xyz = nx;
            feat = Some(nf);
        }
        let n_last = self.levels.last().map(|l| l.npoint).unwrap_or(self.points) as i64;
        let x = xyz / GLOBAL_SCALE;
        let input = match feat {
            Some(f) => Tensor::cat(&[x, f], 1),
            None => x,
        };
        let c = input.size()[1];
        self.global.forward_max_pool(&input.view([b as i64, n_last, c]), None, formulation).to_kind(Kind::Float)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_spreads_and_ball_query_pads() {
        let pts: Vec<[f32; 3]> = (0..10).map(|i| [i as f32, 0.0, 0.0]).collect();
        assert_eq!(farthest_point_sampling(&pts, 3), vec![0, 9, 4]);
        let g = ball_query(&pts, &[[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]], 1.5, 4);
        assert_eq!(g, vec![0, 1, 0, 0, 9, 9, 9, 9]);
    }
}
