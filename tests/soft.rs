//! Soft-body leaves: the single-leaf push agrees with the chain model, the leaf touches, moves
//! and springs back, calibration hits its target sag at several mesh resolutions, the settled
//! soft scene is the labelled one, trials repeat bitwise, and the damage proxy is live. Their
//! speed against the chains is a benchmark: `sgdor bench push --model rapier-chain --model rapier-soft`.

use parry3d::math::Vec3;
use sgdor::plant::Scene;
use sgdor::sim::push::{PushParams, PushPlan, execute};
use sgdor::sim::soft::{SoftOptions, SoftScene};
use sgdor::sim::{PhysicsOptions, PushTask, Robot, SimScene, TrialRun};
use std::collections::HashMap;

use crate::common;
use crate::common::{ONE_LEAF, ONE_LEAF_FRUIT, one_leaf_case as case, one_leaf_scene};

const LEAF: u32 = ONE_LEAF;
const FRUIT: u32 = ONE_LEAF_FRUIT;

#[test]
fn soft_single_leaf_push_matches_the_chain_gain_touches_and_springs_back() {
    let c = case(&one_leaf_scene());
    let chain = execute(&c.sim, &c.robot, &c.plan, &c.params, LEAF).trial_run(&c.sim);
    assert!(chain.failure.is_none(), "{:?}", chain.failure);
    let soft = SoftScene::build(&c.sim, &[LEAF], &SoftOptions::default()).unwrap();
    let cal = soft.calibrations()[0];
    eprintln!("calibration: {cal:?} (error {:+.1} %)", 100.0 * cal.error());
    let t0 = std::time::Instant::now();
    let (run, back) = soft.execute_and_retract(&c.sim, &c.robot, &c.plan, &c.params, LEAF, FRUIT, 1.5);
    eprintln!("soft trial + retract: {:.2} s, {} push steps", t0.elapsed().as_secs_f64(), run.steps);
    assert!(run.failure.is_none(), "{:?}", run.failure);
    assert_eq!(run.steps, chain.steps, "both models see the same finger motion");
    assert!(run.touched, "the finger never touched the soft leaf");
    assert!(run.max_impulse > 0.0);
    assert!(run.max_joint_deg > 10.0, "the push barely moved the soft blade ({:.1}°)", run.max_joint_deg);
    let (gc, gs) = (c.gain(&chain), c.gain(&run));
    eprintln!(
        "single leaf: gain chain {gc:.3} soft {gs:.3}; largest rotation chain {:.1}° soft {:.1}°; peak stress {:?}; {:.2} mm from rest after retracting",
        chain.max_joint_deg,
        run.max_joint_deg,
        run.peak_stress,
        back.unwrap_or(f32::NAN) * 1e3
    );
    assert!((gs - gc).abs() < 0.1, "soft gain {gs:.3} vs chain {gc:.3}");
    let stress = run.peak_stress.expect("a soft leaf reports its peak stress");
    assert!(stress.is_finite() && stress > 0.0, "peak stress {stress}");
    let back = back.expect("the pushed leaf is soft");
    assert!(back < 0.003, "soft blade {:.2} mm from rest 1.5 s after the finger left", back * 1e3);
}

#[test]
fn soft_trials_are_bitwise_repeatable() {
    let c = case(&one_leaf_scene());
    let soft = SoftScene::build(&c.sim, &[LEAF], &SoftOptions::default()).unwrap();
    let again = SoftScene::build(&c.sim, &[LEAF], &SoftOptions::default()).unwrap();
    assert_eq!(
        soft.calibrations().iter().map(|k| k.scale.to_bits()).collect::<Vec<_>>(),
        again.calibrations().iter().map(|k| k.scale.to_bits()).collect::<Vec<_>>()
    );
    let a = soft.execute(&c.sim, &c.robot, &c.plan, &c.params, LEAF, FRUIT);
    let b = again.execute(&c.sim, &c.robot, &c.plan, &c.params, LEAF, FRUIT);
    let bits = |r: &TrialRun| -> Vec<u32> {
        r.posed.iter().flatten().flatten().flat_map(|v| v.to_array()).map(f32::to_bits).collect()
    };
    assert!(!bits(&a).is_empty());
    assert_eq!(bits(&a), bits(&b), "posed vertices differ");
    assert_eq!(
        a.posed.iter().map(Option::is_some).collect::<Vec<_>>(),
        b.posed.iter().map(Option::is_some).collect::<Vec<_>>()
    );
    assert_eq!(
        (a.max_impulse.to_bits(), a.max_joint_deg.to_bits(), a.steps, a.touched),
        (b.max_impulse.to_bits(), b.max_joint_deg.to_bits(), b.steps, b.touched)
    );
    assert_eq!(a.peak_stress.map(f32::to_bits), b.peak_stress.map(f32::to_bits));
    assert_eq!(a.robot_pose, b.robot_pose);
}

#[test]
fn soft_settled_leaf_reproduces_the_labelled_geometry() {
    let c = case(&one_leaf_scene());
    let soft = SoftScene::build(&c.sim, &[LEAF], &SoftOptions::default()).unwrap();
    // A finger that stays far above the row for half a second: the soft blade sits still.
    let far = Vec3::new(0.0, 0.0, 40.0);
    let plan = PushPlan { waypoints: [far, far, far + Vec3::X * 0.01], ..c.plan };
    let params = PushParams { hold: 0.5, ..c.params };
    let run = soft.execute(&c.sim, &c.robot, &plan, &params, LEAF, FRUIT);
    assert!(run.failure.is_none(), "{:?}", run.failure);
    assert!(!run.touched);
    let labelled = &c.sim.scene.organs[LEAF as usize].mesh.vertices;
    let settled = run.posed[LEAF as usize].clone().unwrap_or_else(|| c.sim.posed_vertices(&c.sim.world, LEAF));
    let max = labelled.iter().zip(&settled).map(|(a, b)| (*a - *b).length()).fold(0.0f32, f32::max);
    eprintln!("settled soft leaf: largest vertex displacement from the labelled geometry {:.3} mm", max * 1e3);
    assert!(max < 0.002, "settled soft leaf {:.2} mm from the labelled geometry", max * 1e3);
}

/// Splits every blade triangle of `leaf` into four (edge midpoints shared between triangles).
fn refine_blade(scene: &mut Scene, leaf: usize) {
    let mesh = &mut scene.organs[leaf].mesh;
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let (mut faces, mut parts) = (Vec::new(), Vec::new());
    let old = std::mem::take(&mut mesh.faces);
    let old_parts = std::mem::take(&mut mesh.parts);
    for (f, part) in old.into_iter().zip(old_parts) {
        if part == 0 {
            faces.push(f);
            parts.push(part);
            continue;
        }
        let mut m = [0u32; 3];
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let e = (a.min(b), a.max(b));
            m[k] = *mid.entry(e).or_insert_with(|| {
                mesh.vertices.push((mesh.vertices[a as usize] + mesh.vertices[b as usize]) * 0.5);
                (mesh.vertices.len() - 1) as u32
            });
        }
        for t in [[f[0], m[0], m[2]], [m[0], f[1], m[1]], [m[2], m[1], f[2]], [m[0], m[1], m[2]]] {
            faces.push(t);
            parts.push(part);
        }
    }
    mesh.faces = faces;
    mesh.parts = parts;
}

#[test]
fn soft_calibration_hits_the_target_sag_at_different_mesh_resolutions() {
    let robot = Robot::finger().unwrap();
    let opts = SoftOptions::default();
    let mut seen = Vec::new();
    for refine in [false, true] {
        let mut scene = one_leaf_scene();
        if refine {
            refine_blade(&mut scene, LEAF as usize);
        }
        let sim = SimScene::build(&scene, &robot, &PhysicsOptions::default()).unwrap();
        let soft = SoftScene::build(&sim, &[LEAF], &opts).unwrap();
        let cal = soft.calibrations()[0];
        eprintln!(
            "{} particles ({} pinned): target {:.2} mm, reference sag {:.2} mm, calibrated {:.2} mm ({:+.1} %) at scale {:.3} (+{} substeps) after {} rounds, {:.0} leaf-steps/s",
            cal.particles,
            cal.pinned,
            cal.target_sag * 1e3,
            cal.reference_sag * 1e3,
            cal.sag * 1e3,
            100.0 * cal.error(),
            cal.scale,
            cal.extra_substeps,
            cal.rounds,
            cal.steps as f64 / cal.seconds
        );
        assert!(cal.error().abs() <= opts.calibration_tolerance, "{cal:?}");
        seen.push(cal);
    }
    assert!(seen[1].particles > 2 * seen[0].particles, "the refined blade has more particles");
}

#[test]
fn soft_options_are_validated() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<SoftScene>();
    let c = case(&one_leaf_scene());
    let bad = SoftOptions { tear_strain: 0.0, ..SoftOptions::default() };
    assert!(SoftScene::build(&c.sim, &[LEAF], &bad).is_err());
    let e = SoftScene::build(&c.sim, &[FRUIT], &SoftOptions::default()).err().unwrap();
    assert!(format!("{e:#}").contains("not a leaf"), "{e:#}");
    // Pushing a leaf the scene did not calibrate is a failed trial, not a silent chain.
    let none = SoftScene::build(&c.sim, &[], &SoftOptions::default()).unwrap();
    let run = none.execute(&c.sim, &c.robot, &c.plan, &c.params, LEAF, FRUIT);
    assert!(run.failure.as_deref().is_some_and(|f| f.contains("not calibrated")), "{:?}", run.failure);
}

/// Push and hold of the single leaf with a soft blade: (exclusive share, gain, run, again).
fn soft_hold(max_push: f32) -> (f64, f64, TrialRun, TrialRun) {
    use sgdor::cloud::{CloudConfig, sample_scene};
    use sgdor::occlusion::{LabelParams, label_zbuffer};
    use sgdor::sim::measure::Renderer;
    let scene = one_leaf_scene();
    let cfg = CloudConfig::default();
    let cloud = sample_scene(&scene, &cfg);
    let labels = label_zbuffer(&scene, &cloud, &LabelParams::new(0.004)).unwrap();
    let f = &labels.fruits[0];
    let leaf = &f.candidates[0];
    let k = (0..18).max_by(|&a, &b| leaf.exclusive[a].total_cmp(&leaf.exclusive[b])).unwrap();
    let robot = Robot::finger().unwrap();
    let sim = SimScene::build(&scene, &robot, &PhysicsOptions::default()).unwrap();
    let r = Renderer::new(&sim, &robot, &cfg);
    let d = f.frame.direction(k);
    let before = r.render(&sim, &sim.world, FRUIT, d, None).unwrap();
    let params = PushParams { max_push, ..PushParams::default() };
    assert_eq!(params.primitive, sgdor::sim::Primitive::Hold);
    let plan = sgdor::sim::push::plan_push(&r, &before, FRUIT, d, LEAF, &robot, &params).expect("leaf in view");
    let soft = SoftScene::build(&sim, &[LEAF], &SoftOptions::default()).unwrap();
    let task =
        PushTask { sim: &sim, renderer: &r, robot: &robot, plan: &plan, params: &params, leaf: LEAF, fruit: FRUIT };
    let run = soft.execute_primitive(&task);
    let again = soft.execute_primitive(&task);
    let after = r.render_posed(&sim, &run.posed, FRUIT, d, Some(run.robot_pose)).unwrap();
    (leaf.exclusive[k] as f64, before.union() - after.union(), run, again)
}

#[test]
fn soft_push_and_hold_clears_a_single_leaf_and_repeats_bitwise() {
    for max_push in [0.1f32, 0.3] {
        let (excl, gain, run, again) = soft_hold(max_push);
        eprintln!(
            "soft hold, max push {max_push}: exclusive {excl:.3}, gain {gain:.3}, stop {:?}, travel {:.1} mm, final blade rotation {:?}°, peak force {:.3} N, {} steps",
            run.stop,
            run.travel * 1000.0,
            run.final_joint_deg,
            run.peak_force,
            run.steps
        );
        assert!(run.failure.is_none(), "{:?}", run.failure);
        assert_eq!(run.stop, sgdor::sim::StopReason::Clear, "max push {max_push}");
        assert!(run.travel > 0.0 && run.travel < max_push);
        assert!(gain >= 0.9 * excl, "max push {max_push}: gain {gain:.3} < 0.9 × exclusive {excl:.3}");
        assert!(run.touched && run.peak_force > 0.0);
        let bits = |r: &TrialRun| {
            let posed: Vec<Option<Vec<[u32; 3]>>> = r
                .posed
                .iter()
                .map(|p| {
                    p.as_ref().map(|vs| vs.iter().map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]).collect())
                })
                .collect();
            (posed, r.travel.to_bits(), r.peak_force.to_bits(), r.stop, r.steps)
        };
        assert!(bits(&run) == bits(&again), "soft hold trial differs between runs");
    }
}

#[test]
fn soft_clipped_leaf_stays_where_its_push_left_it_while_the_finger_pushes_the_next() {
    let t = tempfile::tempdir().unwrap();
    let ds = common::dataset(t.path(), 2, 17);
    let robot = Robot::finger().unwrap();
    let params = PushParams::default();
    let mut checked = 0;
    for q in common::two_leaf_queries(&ds, &robot, &params) {
        let (index, sim, r, fruit) = (q.index, &q.sim, &q.renderer, q.fruit);
        let [(a, pa), (b, pb)] = q.plans;
        let soft = SoftScene::build(sim, &[a, b], &SoftOptions::default()).unwrap();
        let root = soft.cumulative_root(sim, fruit, &[a, b]).unwrap();
        let (first, state) = soft.push_cumulative(
            &root,
            &PushTask { sim, renderer: r, robot: &robot, plan: &pa, params: &params, leaf: a, fruit },
        );
        assert!(first.failure.is_none(), "{:?}", first.failure);
        let Some(held) = first.posed[a as usize].clone() else { continue };
        let state = state.expect("a clean push hands its state on");
        let (second, _) = soft.push_cumulative(
            &state,
            &PushTask { sim, renderer: r, robot: &robot, plan: &pb, params: &params, leaf: b, fruit },
        );
        assert!(second.failure.is_none(), "{:?}", second.failure);
        assert!(second.touched, "the finger never touched the second leaf");
        assert!(second.posed[b as usize].is_some(), "the second leaf did not move");
        let end = second.posed[a as usize].as_ref().expect("the clipped leaf stays where it was pushed");
        let drift = held.iter().zip(end).map(|(p, q)| (*p - *q).length()).fold(0.0f32, f32::max);
        eprintln!("scene {index}: clipped soft leaf {a} moved {:.4} mm while leaf {b} was pushed", drift * 1000.0);
        assert!(drift < 1e-3, "clipped soft leaf {a} moved {drift} m from its held pose");
        // The same two pushes again give the same bits.
        let (again, state2) = soft.push_cumulative(
            &root,
            &PushTask { sim, renderer: r, robot: &robot, plan: &pa, params: &params, leaf: a, fruit },
        );
        let (again2, _) = soft.push_cumulative(
            &state2.unwrap(),
            &PushTask { sim, renderer: r, robot: &robot, plan: &pb, params: &params, leaf: b, fruit },
        );
        assert!(
            again.posed == first.posed && again2.posed == second.posed,
            "cumulative soft pushes differ between runs"
        );
        checked += 1;
    }
    assert!(checked > 0, "no query with two leaves to push in the test scenes");
}
