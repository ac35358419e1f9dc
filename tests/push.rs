//! The push benchmark: a single leaf pushed off a fruit, its return to rest, reproducible
//! outputs, no NaN over many generated-scene trials, rankers' order, and bad input.

use parry3d::math::Vec3;
use sgdor::cloud::{CloudConfig, sample_scene};
use sgdor::occlusion::{LabelParams, label_zbuffer};
use sgdor::sim::measure::Renderer;
use sgdor::sim::push::{PushParams, StopReason, clip_leaf, execute, execute_primitive, plan_push, push_on, retract};
use sgdor::sim::trials::{PushOptions, queries_csv, run_push, trials_csv};
use sgdor::sim::{PhysicsOptions, PushTask, Robot, SimScene};
use std::process::Command;

use crate::common;
use crate::common::{dataset, one_leaf_scene, sgdor};

#[test]
fn a_single_leaf_pushed_sideways_clears_its_exclusive_share_and_springs_back() {
    let scene = one_leaf_scene();
    let cfg = CloudConfig::default();
    let cloud = sample_scene(&scene, &cfg);
    let labels = label_zbuffer(&scene, &cloud, &LabelParams::new(0.004)).unwrap();
    let f = &labels.fruits[0];
    let leaf = &f.candidates[0];
    assert_eq!(leaf.leaf, 3);
    // The direction in which the leaf hides most of the fruit.
    let k = (0..18).max_by(|&a, &b| leaf.exclusive[a].total_cmp(&leaf.exclusive[b])).unwrap();
    let excl = leaf.exclusive[k] as f64;
    assert!(excl > 0.3, "test scene: the leaf hides only {excl} of the fruit (k = {k})");
    let robot = Robot::finger().unwrap();
    let sim = SimScene::build(&scene, &robot, &PhysicsOptions::default()).unwrap();
    assert!(sim.settle.mean_displacement < 0.002, "{:?}", sim.settle);
    let r = Renderer::new(&sim, &robot, &cfg);
    let d = f.frame.direction(k);
    let before = r.render(&sim, &sim.world, 2, d, None).unwrap();
    assert!((before.union() - f.union[k] as f64).abs() < 0.05, "settled U {} vs label {}", before.union(), f.union[k]);
    // The finger is rendered as its own occluder, never as part of U.
    let c = Vec3::from_array(f.frame.origin);
    let over = r.render(&sim, &sim.world, 2, d, Some(robot.tip_pose(c + d * 0.2, robot.tip_rotation(-d)))).unwrap();
    assert!(over.robot_share() > 0.02, "finger over the fruit covers {}", over.robot_share());
    assert_eq!(over.union_px, before.union_px);
    let params = PushParams { primitive: sgdor::sim::Primitive::Sweep, ..PushParams::default() };
    let plan = plan_push(&r, &before, 2, d, 3, &robot, &params).expect("the leaf is in view");
    assert!(plan.sweep.dot(d).abs() < 1e-4, "the sweep lies in the view plane");
    let mut run = execute(&sim, &robot, &plan, &params, 3);
    assert!(run.failure.is_none(), "{:?}", run.failure);
    assert!(run.touched);
    let after = r.render(&sim, &run.world, 2, d, Some(run.robot_pose)).unwrap();
    let gain = before.union() - after.union();
    eprintln!("single leaf: exclusive {excl:.3}, gain {gain:.3}, U {:.3} -> {:.3}", before.union(), after.union());
    assert!(
        gain >= 0.8 * excl,
        "gain {gain:.3} < 0.8 × exclusive {excl:.3} (U {:.3} → {:.3})",
        before.union(),
        after.union()
    );
    let (angle, failure) = retract(&sim, &robot, &mut run, &plan, &params, 3, 1.5);
    assert!(failure.is_none(), "{failure:?}");
    assert!(run.max_joint_deg > 10.0, "the push barely moved the leaf ({}°)", run.max_joint_deg);
    eprintln!(
        "single leaf: largest joint angle {:.1} deg during the push, {angle:.2} deg from rest after retracting",
        run.max_joint_deg
    );
    assert!(angle < 2.0, "leaf {angle:.2}° from rest after the finger retracted");
}

#[test]
fn pushes_are_reproducible_finite_and_oracle_beats_random() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 3, 17);
    let mut opts = PushOptions::new(ds.clone(), vec!["oracle-exclusive".into(), "random".into()]);
    opts.queries_per_scene = Some(12);
    let a = run_push(&opts).unwrap();
    assert!(a.trials.len() > 40, "only {} trials", a.trials.len());
    for r in &a.trials {
        for v in [
            r.u_before,
            r.u_after,
            r.gain,
            r.finger_occlusion,
            r.others_into_view,
            r.fruit_displacement_mm,
            r.max_joint_deg,
            r.max_impulse,
        ] {
            assert!(v.is_finite(), "non-finite value in {r:?}");
        }
    }
    assert_eq!(a.failures, 0, "blow-ups: {:?}", a.trials.iter().filter_map(|t| t.failure.as_ref()).collect::<Vec<_>>());
    let (oracle, random) = (&a.summary[0], &a.summary[1]);
    let (go, gr) = (oracle.gain[0].unwrap().mean, random.gain[0].unwrap().mean);
    assert!(go > gr, "oracle-exclusive gain@1 {go} not above random {gr}");
    // Cumulative pushes: the top three leaves of oracle-exclusive, pushed in order and clipped,
    // reveal more than its top leaf alone.
    let (g1, g3) = (oracle.gain[0].unwrap().mean, oracle.gain[2].unwrap().mean);
    eprintln!("oracle-exclusive: gain@1 {g1:.4}, cumulative gain@3 {g3:.4}, best@3 {:?}", oracle.best[2]);
    assert!(g3 > g1, "oracle-exclusive cumulative gain@3 {g3} not above its gain@1 {g1}");
    // best@k never falls with k, gain@1 is best@1, and the sim-oracle bounds every ranker's
    // gain@1 (its first greedy pick is the best single push).
    let sim = a.summary.last().unwrap();
    for s in &a.summary {
        let b: Vec<f64> = s.best.iter().map(|m| m.unwrap()).collect();
        assert!(b[0] <= b[1] + 1e-12 && b[1] <= b[2] + 1e-12, "{b:?}");
        assert!((s.gain[0].unwrap().mean - b[0]).abs() < 1e-12, "gain@1 {:?} vs best@1 {}", s.gain[0], b[0]);
        assert!(s.gain[0].unwrap().mean <= sim.gain[0].unwrap().mean + 1e-12);
    }
    assert!(sim.efficiency.unwrap().mean > 0.999);
    // Same bytes with the binary, on one thread.
    let out = t.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_sgdor"))
        .args([
            "--threads",
            "1",
            "push",
            ds.to_str().unwrap(),
            "--ranker",
            "oracle-exclusive",
            "--ranker",
            "random",
            "--queries",
            "12",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("gain@1"));
    let bytes = std::fs::read(out.join("trials.csv")).unwrap();
    assert_eq!(bytes, trials_csv(&a.trials).unwrap(), "trials.csv differs between runs / thread counts");
    let bytes = std::fs::read(out.join("queries.csv")).unwrap();
    assert_eq!(bytes, queries_csv(&a.queries).unwrap(), "queries.csv (cumulative pushes) differs between runs");
    assert!(out.join("summary.csv").is_file());
}

/// The single-leaf scene pushed with the hold primitive, `params` changed by `set`, with the
/// physics options `physics`; returns (exclusive, gain, run).
fn hold_one_leaf(set: impl Fn(&mut PushParams), physics: PhysicsOptions) -> (f64, f64, sgdor::sim::TrialRun) {
    let scene = one_leaf_scene();
    let cfg = CloudConfig::default();
    let cloud = sample_scene(&scene, &cfg);
    let labels = label_zbuffer(&scene, &cloud, &LabelParams::new(0.004)).unwrap();
    let f = &labels.fruits[0];
    let leaf = &f.candidates[0];
    let k = (0..18).max_by(|&a, &b| leaf.exclusive[a].total_cmp(&leaf.exclusive[b])).unwrap();
    let robot = Robot::finger().unwrap();
    let sim = SimScene::build(&scene, &robot, &physics).unwrap();
    let r = Renderer::new(&sim, &robot, &cfg);
    let d = f.frame.direction(k);
    let before = r.render(&sim, &sim.world, 2, d, None).unwrap();
    let mut params = PushParams::default();
    set(&mut params);
    assert_eq!(params.primitive, sgdor::sim::Primitive::Hold, "hold is the default primitive");
    let plan = plan_push(&r, &before, 2, d, 3, &robot, &params).expect("the leaf is in view");
    let run = execute_primitive(&PushTask {
        sim: &sim,
        renderer: &r,
        robot: &robot,
        plan: &plan,
        params: &params,
        leaf: 3,
        fruit: 2,
    })
    .trial_run(&sim);
    assert!(run.failure.is_none(), "{:?}", run.failure);
    let after = r.render_posed(&sim, &run.posed, 2, d, Some(run.robot_pose)).unwrap();
    (leaf.exclusive[k] as f64, before.union() - after.union(), run)
}

#[test]
fn push_and_hold_clears_a_single_leaf_and_holds_it_for_any_max_push() {
    for max_push in [0.1f32, 0.3] {
        let (excl, gain, run) = hold_one_leaf(|p| p.max_push = max_push, PhysicsOptions::default());
        eprintln!(
            "hold, max push {max_push}: exclusive {excl:.3}, gain {gain:.3}, stop {:?}, travel {:.1} mm, final joint {:?}°, peak force {:.3} N",
            run.stop,
            run.travel * 1000.0,
            run.final_joint_deg,
            run.peak_force
        );
        assert_eq!(run.stop, StopReason::Clear, "max push {max_push}");
        assert!(run.travel < max_push, "travel {} reached the limit {max_push}", run.travel);
        assert!(gain >= 0.9 * excl, "max push {max_push}: gain {gain:.3} < 0.9 × exclusive {excl:.3}");
    }
}

#[test]
fn a_clipped_leaf_stays_where_its_push_left_it_while_the_finger_pushes_the_next() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 2, 17);
    let robot = Robot::finger().unwrap();
    let params = PushParams::default();
    let mut checked = 0;
    for q in common::two_leaf_queries(&ds, &robot, &params) {
        let (index, sim, r, fruit) = (q.index, &q.sim, &q.renderer, q.fruit);
        let [(a, pa), (b, pb)] = q.plans;
        let world = sim.trial_world(&[(a, &pa), (b, &pb)]);
        let first =
            push_on(&PushTask { sim, renderer: r, robot: &robot, plan: &pa, params: &params, leaf: a, fruit }, world);
        assert!(first.failure.is_none(), "{:?}", first.failure);
        let mut world = first.world;
        clip_leaf(sim, &mut world, a);
        let held = sim.posed_vertices(&world, a);
        let second =
            push_on(&PushTask { sim, renderer: r, robot: &robot, plan: &pb, params: &params, leaf: b, fruit }, world);
        assert!(second.failure.is_none(), "{:?}", second.failure);
        assert!(second.touched, "the finger never touched the second leaf");
        assert!(sim.organ_moved(&second.world, &sim.world, b), "the second leaf did not move");
        let drift = held
            .iter()
            .zip(sim.posed_vertices(&second.world, a))
            .map(|(p, q)| (*p - q).length())
            .fold(0.0f32, f32::max);
        eprintln!("scene {index}: clipped leaf {a} moved {:.4} mm while leaf {b} was pushed", drift * 1000.0);
        assert!(drift < 1e-3, "clipped leaf {a} moved {drift} m from its held pose");
        checked += 1;
    }
    assert!(checked > 0, "no query with two leaves to push in the test scenes");
}

#[test]
fn a_very_stiff_leaf_stops_the_hold_on_the_force_limit() {
    // Springs a thousand times stiffer than the default leaf's (sag 0.1 mrad instead of ~0.1 rad).
    let physics = PhysicsOptions { leaf_sag_rad: 1e-4, ..PhysicsOptions::default() };
    let (_, _, run) = hold_one_leaf(|p| p.max_force = 0.5, physics);
    eprintln!(
        "stiff leaf: stop {:?}, travel {:.1} mm, peak force {:.3} N",
        run.stop,
        run.travel * 1000.0,
        run.peak_force
    );
    assert_eq!(run.stop, StopReason::MaxForce);
    assert!(run.peak_force > 0.5);
}

#[test]
fn bad_input_gives_one_line_errors() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 3);
    let out = t.path().join("out");
    let (d, o) = (ds.to_str().unwrap(), out.to_str().unwrap());
    let check = |args: &[&str], want: &str| {
        let r = sgdor(args);
        assert_eq!(r.status.code(), Some(2), "{args:?} should fail");
        let e = String::from_utf8_lossy(&r.stderr).trim_end().to_string();
        assert_eq!(e.lines().count(), 1, "{args:?}: not one line: {e}");
        assert!(e.contains(want), "{args:?}: `{e}` lacks `{want}`");
    };
    // Settings the library refuses, named by the flag that set them.
    check(&["push", d, "--ranker", "random", "--out", o, "--min-union", "1.5"], "--min-union: 1.5 is outside [0, 1]");
    check(
        &["push", d, "--ranker", "random", "--out", o, "--push-distance=-0.01"],
        "--push-distance: -0.01 is outside (0, 0.3]",
    );
    check(&["push", d, "--ranker", "random", "--out", o, "--speed", "0"], "--speed: 0 is outside [0.01, 2]");
    check(&["push", d, "--ranker", "random", "--out", o, "--max-push", "0"], "--max-push: 0 is outside (0, 0.5]");
    check(&["push", d, "--ranker", "random", "--out", o, "--max-force=-1"], "--max-force: -1 is outside (0, 100]");
    check(&["push", d, "--ranker", "random", "--out", o, "--primitive", "poke"], "--primitive");
    check(&["push", d, "--ranker", "random", "--out", o, "--queries", "0"], "--queries: must be at least 1");
    check(&["push", d, "--ranker", "random:x", "--out", o], "--ranker: random:x: seed `x`");
    // A URDF without the named tip link, and one whose tip is a mesh.
    let finger = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/finger.urdf")).unwrap();
    let urdf = t.path().join("finger.urdf");
    std::fs::write(&urdf, &finger).unwrap();
    check(
        &["push", d, "--ranker", "random", "--out", o, "--robot", urdf.to_str().unwrap(), "--tip-link", "nail"],
        "no link named `nail`",
    );
    let mesh = t.path().join("mesh.urdf");
    std::fs::write(
        &mesh,
        finger.replace(r#"<capsule radius="0.008" length="0.02"/>"#, r#"<mesh filename="tip.stl"/>"#),
    )
    .unwrap();
    check(
        &["push", d, "--ranker", "random", "--out", o, "--robot", mesh.to_str().unwrap()],
        "unsupported tip geometry",
    );
    // A ranker that names no leaves for a query: a rankings CSV without the queries.
    let csv = t.path().join("rank.csv");
    std::fs::write(&csv, "scene,fruit,direction,leaf,score\n").unwrap();
    check(&["push", d, "--ranker", &format!("csv:{}", csv.display()), "--out", o], "names no leaves");
    // A scene without meshes.
    std::fs::remove_file(ds.join("scenes/00000/meshes.ply")).unwrap();
    check(&["push", d, "--ranker", "random", "--out", o], "meshes.ply");
    assert!(!out.join("trials.csv").exists());
}

#[test]
fn a_scene_whose_organs_have_no_faces_is_refused() {
    let mut scene = one_leaf_scene();
    scene.organs[3].mesh = Default::default();
    let e = SimScene::build(&scene, &Robot::finger().unwrap(), &PhysicsOptions::default()).err().unwrap();
    assert!(format!("{e:#}").contains("no mesh faces"), "{e:#}");
}
