//! Measurement of a finished push: the fruit's view re-rendered with the posed organs.

use super::*;
use crate::plant::OrganClass;
use crate::sim::measure::Render;
use crate::sim::model::TrialRun;
use crate::sim::physics::SimScene;
use anyhow::Result;
use parry3d::math::Vec3;
use std::collections::HashMap;

/// Share of `after`'s silhouette newly covered by leaves other than `leaf`.
pub(super) fn others_into_view(sim: &SimScene, before: &Render, after: &Render, leaf: u32) -> f64 {
    let is_other_leaf =
        |o: u32| o != leaf && sim.scene.organs.get(o as usize).is_some_and(|x| x.class == OrganClass::Leaf);
    let mut had: HashMap<(i32, i32), bool> = HashMap::new();
    let bw = before.view.width.max(1);
    for (i, p) in before.view.pixels.iter().enumerate() {
        if let Some(list) = p {
            let key = ((i % bw) as i32 + before.view.origin_px[0], (i / bw) as i32 + before.view.origin_px[1]);
            had.insert(key, list.iter().any(|&o| is_other_leaf(o)));
        }
    }
    let aw = after.view.width.max(1);
    let mut n = 0u32;
    for (i, p) in after.view.pixels.iter().enumerate() {
        if let Some(list) = p {
            let key = ((i % aw) as i32 + after.view.origin_px[0], (i / aw) as i32 + after.view.origin_px[1]);
            if list.iter().any(|&o| is_other_leaf(o)) && !had.get(&key).copied().unwrap_or(false) {
                n += 1;
            }
        }
    }
    if after.silhouette == 0 { 0.0 } else { n as f64 / after.silhouette as f64 }
}

/// Measures a finished push: re-renders the fruit's view with the posed organs.
pub(super) fn measure_trial(
    work: &SceneWork,
    q: &Query,
    ci: usize,
    run: &TrialRun,
    primitive: Primitive,
) -> Result<TrialRow> {
    let sim = &work.sim;
    let c = &q.candidates[ci];
    let u_before = q.before.union();
    let mut row = TrialRow {
        scene: work.index,
        fruit: q.fruit,
        direction: q.k,
        leaf: c.leaf,
        u_label: q.u_label,
        u_before,
        u_after: u_before,
        gain: 0.0,
        finger_occlusion: 0.0,
        others_into_view: 0.0,
        fruit_displacement_mm: 0.0,
        max_joint_deg: run.max_joint_deg as f64,
        max_impulse: run.max_impulse as f64,
        touched: run.touched,
        potential: c.potential,
        exclusive: c.exclusive,
        mass: c.mass,
        steps: run.steps,
        peak_stress: run.peak_stress.map(|x| x as f64),
        failure: run.failure.clone(),
        primitive,
        stop: run.stop,
        travel_mm: (run.travel * 1000.0) as f64,
        final_joint_deg: run.final_joint_deg.map(|x| x as f64),
        peak_force_n: run.peak_force as f64,
        peak_force_other_n: run.peak_force_other as f64,
    };
    if run.failure.is_some() {
        return Ok(row);
    }
    let after = work.renderer.render_posed(sim, &run.posed, q.fruit, q.d, Some(run.robot_pose))?;
    row.u_after = after.union();
    row.gain = u_before - row.u_after;
    row.finger_occlusion = after.robot_share();
    row.others_into_view = others_into_view(sim, &q.before, &after, c.leaf);
    let centroid = |v: &[Vec3]| v.iter().copied().sum::<Vec3>() / v.len().max(1) as f32;
    let settled = sim.posed_vertices(&sim.world, q.fruit);
    let now = run.posed.get(q.fruit as usize).and_then(|p| p.as_deref()).unwrap_or(&settled);
    row.fruit_displacement_mm = ((centroid(now) - centroid(&settled)).length() * 1000.0) as f64;
    Ok(row)
}
