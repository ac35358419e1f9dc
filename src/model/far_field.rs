//! Far-field cover φ_ik: what the union head reads about leaves outside the candidate set
//! (`occlusion.far_field`, off in the paper's model; docs/design.md#far-field-union-input).
//!
//! The labelled union U_ik counts every leaf of the scene in front of the fruit, but the
//! occlusion module attends only to the candidates (centroid within 0.2 m), and its attention
//! pooling is a convex combination that cannot count. Leaves of the next plant along the row
//! cover much of U: over heavily occluded fruit-directions (U > 0.5) of the default canopy, half
//! have at least 0.3 of U that no candidate covers, and there the shipped checkpoint
//! underestimates U by 0.27 on average, against 0.04 where the candidates cover it all. With
//! the switch on, the union head also reads two numbers per (fruit, direction), measured on the
//! node points the way the `silhouette` ranker measures its union: the fraction of the fruit's
//! projected disc covered by points of leaf nodes in front of the fruit (all of them, and the
//! non-candidates only).
//!
//! The measurement splats every point of the leaf nodes that can reach the fruit's line of sight
//! (a node-level bound skips the others), as the labels and `silhouette` splat theirs; leaves
//! are the nodes of the cloud's leaf class where the cloud has classes, else those the network
//! predicts. It is a fixed function of the cloud (no gradient, no randomness, no training
//! jitter).

use super::input::SceneSource;
use super::net::Query;
use crate::occlusion::K;
use crate::occlusion::view::{fitted_disc_radius, splat, view_basis};
use crate::occlusion::zbuffer::SPLAT_RADIUS;
use crate::plant::OrganClass;
use parry3d::math::Vec3;

/// Width of φ_ik: (cover by every leaf node in front, cover by the non-candidates only).
pub const FAR_FIELD_DIM: usize = 2;
/// Pixel edge of the cover grid, metres: the datasets' voxel size, so one point is one pixel.
pub const FAR_FIELD_PIXEL: f32 = 0.004;

/// One leaf node's points as the measurement reads them.
pub struct FarLeaf {
    /// Node index (scene-local).
    pub node: usize,
    /// Its centroid.
    centroid: Vec3,
    /// Largest distance of its points from the centroid.
    reach: f32,
    /// Its points.
    points: Vec<Vec3>,
}

/// The leaf nodes of `src` (by `classes`, scene-local), ready for [`far_field_cover`].
pub fn far_leaves(src: &SceneSource, classes: &[OrganClass]) -> Vec<FarLeaf> {
    (0..src.nodes.len())
        .filter(|&j| classes.get(j) == Some(&OrganClass::Leaf) && !src.points[j].is_empty())
        .map(|j| {
            let points: Vec<Vec3> = src.points[j].iter().map(|p| Vec3::from_array(*p)).collect();
            let centroid = src.nodes[j].centroid;
            let reach = points.iter().map(|p| (*p - centroid).length()).fold(0.0, f32::max);
            FarLeaf { node: j, centroid, reach, points }
        })
        .collect()
}

/// φ_ik of query `q` along each of its frame's directions: the covered fractions of the fruit's
/// projected disc (radius: the 95th percentile of its points' projected distances from the
/// frame origin) by the points of `leaves` nearer the viewer than the origin, all of them and
/// those of non-candidates (not among `q.leaves`). Zero for a fruit without points.
pub fn far_field_cover(src: &SceneSource, leaves: &[FarLeaf], q: &Query) -> [[f32; FAR_FIELD_DIM]; K] {
    let mut out = [[0.0; FAR_FIELD_DIM]; K];
    let fruit = &src.points[q.fruit];
    if fruit.is_empty() {
        return out;
    }
    let s = FAR_FIELD_PIXEL;
    let c = Vec3::from_array(q.frame.origin);
    let is_far: Vec<bool> = leaves.iter().map(|l| !q.leaves.contains(&Some(l.node))).collect();
    for (k, d) in q.frame.directions().into_iter().enumerate() {
        let (u, v) = view_basis(d);
        let project = |p: Vec3| ((p - c).dot(u) / s, (p - c).dot(v) / s);
        let Some(r) = fitted_disc_radius(fruit.iter().map(|p| Vec3::from_array(*p)), project) else { break };
        // Grid index x holds pixel x − h (centre x − h + 0.5); the disc holds the centres within r.
        let h = r.ceil() as i32 + 1;
        let side = (2 * h) as usize;
        let centre = |x: i32| (x - h) as f32 + 0.5;
        let in_disc = |x: i32, y: i32| centre(x).powi(2) + centre(y).powi(2) <= r * r;
        let mut any = vec![false; side * side];
        let mut far = vec![false; side * side];
        for (leaf, &is_far) in leaves.iter().zip(&is_far) {
            if (leaf.centroid - c).dot(d) + leaf.reach <= 0.0 {
                continue;
            }
            let (a, b) = project(leaf.centroid);
            let lim = r + leaf.reach / s + SPLAT_RADIUS + 1.0;
            if a * a + b * b > lim * lim {
                continue;
            }
            for &p in &leaf.points {
                if (p - c).dot(d) <= 0.0 {
                    continue;
                }
                let (a, b) = project(p);
                if a * a + b * b > (r + SPLAT_RADIUS + 1.0).powi(2) {
                    continue;
                }
                splat(a, b, SPLAT_RADIUS, &mut |px, py| {
                    let (x, y) = (px + h, py + h);
                    if (0..2 * h).contains(&x) && (0..2 * h).contains(&y) && in_disc(x, y) {
                        let i = x as usize * side + y as usize;
                        any[i] = true;
                        far[i] |= is_far;
                    }
                });
            }
        }
        let mut disc = 0u32;
        let (mut n_any, mut n_far) = (0u32, 0u32);
        for x in 0..2 * h {
            for y in 0..2 * h {
                if in_disc(x, y) {
                    disc += 1;
                    let i = x as usize * side + y as usize;
                    n_any += any[i] as u32;
                    n_far += far[i] as u32;
                }
            }
        }
        let n = disc.max(1) as f32;
        out[k] = [n_any as f32 / n, n_far as f32 / n];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Node;
    use crate::occlusion::frame_from_axis;

    fn node(class: OrganClass, pts: &[[f32; 3]]) -> Node {
        let c = pts.iter().fold(Vec3::ZERO, |a, p| a + Vec3::from_array(*p)) / pts.len() as f32;
        Node { instance: 0, class, centroid: c, extent: Vec3::ZERO, points: pts.len() }
    }

    /// A square grid of points at 4 mm spacing in the plane through `centre` spanned by `a`, `b`.
    fn square(centre: Vec3, a: Vec3, b: Vec3, half: f32) -> Vec<[f32; 3]> {
        let n = (half / FAR_FIELD_PIXEL).round() as i32;
        let mut v = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                v.push((centre + a * (i as f32 * FAR_FIELD_PIXEL) + b * (j as f32 * FAR_FIELD_PIXEL)).to_array());
            }
        }
        v
    }

    /// A fruit (a flat disc of points facing direction 0) and two leaf squares in front of it
    /// along d_0: `near` (a candidate) covering its upper half and `far` (not one) covering all
    /// of it, or only `near`.
    fn scene(with_far: bool) -> (SceneSource, Query) {
        let frame = frame_from_axis(Vec3::ZERO, &[]);
        let d = frame.directions()[0];
        let (u, v) = view_basis(d);
        let fruit: Vec<[f32; 3]> =
            square(Vec3::ZERO, u, v, 0.04).into_iter().filter(|p| Vec3::from_array(*p).length() <= 0.04).collect();
        // The upper half of the disc: points from v = 4 mm (one pixel, so that the splats reach
        // about the middle line) to past the rim.
        let near: Vec<[f32; 3]> = square(d * 0.05 + v * 0.03, u, v, 0.06)
            .into_iter()
            .filter(|p| (Vec3::from_array(*p) - d * 0.05).dot(v) >= 0.0039)
            .collect();
        let mut nodes = vec![node(OrganClass::Fruit, &fruit), node(OrganClass::Leaf, &near)];
        let mut points = vec![fruit, near];
        if with_far {
            let far = square(d * 0.5, u, v, 0.08);
            nodes.push(node(OrganClass::Leaf, &far));
            points.push(far);
        }
        // A leaf behind the fruit covers nothing.
        let behind = square(-d * 0.1, u, v, 0.08);
        nodes.push(node(OrganClass::Leaf, &behind));
        points.push(behind);
        let src = SceneSource { index: 0, nodes, points, has_classes: true, targets: None };
        let q = Query { fruit: 0, frame, leaves: vec![Some(1)], target: None };
        (src, q)
    }

    #[test]
    fn covers_what_is_in_front_and_splits_off_the_non_candidates() {
        let (src, q) = scene(false);
        let classes: Vec<OrganClass> = src.nodes.iter().map(|n| n.class).collect();
        let phi = far_field_cover(&src, &far_leaves(&src, &classes), &q)[0];
        // The candidate covers the upper half of the disc but its first pixel row (its nearest
        // points are 6 mm above the middle line, their splats reach 2.5 mm): about 0.44.
        assert!((0.40..0.50).contains(&phi[0]), "near only: {phi:?}");
        assert_eq!(phi[1], 0.0, "no non-candidate in front: {phi:?}");
        let (src, q) = scene(true);
        let classes: Vec<OrganClass> = src.nodes.iter().map(|n| n.class).collect();
        let phi = far_field_cover(&src, &far_leaves(&src, &classes), &q)[0];
        assert_eq!(phi, [1.0, 1.0], "the far square covers the whole disc");
        // Seen from the opposite side, only the leaf behind is in front.
        let k_back = (0..K).max_by(|&a, &b| {
            (-q.frame.directions()[a].dot(q.frame.directions()[0]))
                .total_cmp(&-q.frame.directions()[b].dot(q.frame.directions()[0]))
        });
        let back = far_field_cover(&src, &far_leaves(&src, &classes), &q)[k_back.unwrap_or(0)];
        assert!(back[0] > 0.9 && back[1] > 0.9, "the leaf behind covers the fruit from the back: {back:?}");
    }

    #[test]
    fn a_leaf_predicted_as_another_class_is_not_read() {
        let (src, q) = scene(true);
        let mut classes: Vec<OrganClass> = src.nodes.iter().map(|n| n.class).collect();
        classes[2] = OrganClass::Stem;
        let phi = far_field_cover(&src, &far_leaves(&src, &classes), &q)[0];
        assert_eq!(phi[1], 0.0);
        assert!(phi[0] < 0.50);
    }
}
