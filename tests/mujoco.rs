#![cfg(feature = "mujoco")]
//! The MuJoCo backend against Rapier on the same plans: the single-leaf push gives the same
//! gain, both settle onto the labelled geometry, trials are reproducible, a blow-up is a
//! failure, and generated scenes compile; push and hold clears the single leaf, stops a stiff
//! one on the force limit and repeats bitwise. Their speed is a benchmark:
//! `sgdor bench push --model rapier-chain --model mujoco-chain`.

use parry3d::math::Vec3;
use sgdor::cloud::{CloudConfig, sample_scene};
use sgdor::occlusion::{LabelParams, label_zbuffer};
use sgdor::plant::{PlantConfig, Scene, generate_scene};
use sgdor::sim::measure::Renderer;
use sgdor::sim::mujoco::{FingerDrive, MjOptions, MjScene, MjSettle};
use sgdor::sim::push::{PushParams, StopReason, execute, plan_push};
use sgdor::sim::{PhysicsOptions, PushTask, Robot, SimScene, TrialRun};

use crate::common;
use crate::common::{one_leaf_case, one_leaf_scene};

#[test]
fn mujoco_single_leaf_push_gains_what_rapier_gains() {
    let s = one_leaf_case(&one_leaf_scene());
    let params = PushParams { primitive: sgdor::sim::Primitive::Sweep, ..PushParams::default() };
    let rapier = execute(&s.sim, &s.robot, &s.plan, &params, 3).trial_run(&s.sim);
    assert!(rapier.failure.is_none(), "{:?}", rapier.failure);
    let mj = MjScene::build(&s.sim, &s.robot, &MjOptions::default()).unwrap();
    let run = mj.execute(&s.sim, &s.robot, &s.plan, &params, 3);
    assert!(run.failure.is_none(), "{:?}", run.failure);
    assert!(run.touched, "the finger never touched the leaf in MuJoCo");
    assert_eq!(run.steps, rapier.steps, "both backends step the same trajectory");
    assert!(run.posed[3].is_some(), "the pushed leaf did not move");
    let (gr, gm) = (s.gain(&rapier), s.gain(&run));
    eprintln!(
        "single leaf: gain rapier {gr:.3}, mujoco {gm:.3}; max joint {:.1} / {:.1} deg; max impulse {:.2e} / {:.2e} N·s",
        rapier.max_joint_deg, run.max_joint_deg, rapier.max_impulse, run.max_impulse
    );
    assert!((gr - gm).abs() < 0.1, "gain rapier {gr:.3} vs mujoco {gm:.3}");
    assert!(run.max_joint_deg > 10.0, "the push barely moved the leaf in MuJoCo ({}°)", run.max_joint_deg);
    // The velocity-driven finger pushes the leaf the same way.
    let driven =
        MjScene::build(&s.sim, &s.robot, &MjOptions { finger: FingerDrive::Driven, ..MjOptions::default() }).unwrap();
    let dv = driven.execute(&s.sim, &s.robot, &s.plan, &params, 3);
    assert!(dv.failure.is_none(), "{:?}", dv.failure);
    let gd = s.gain(&dv);
    eprintln!(
        "single leaf, driven finger: gain {gd:.3}, max joint {:.1} deg, max impulse {:.2e} N·s",
        dv.max_joint_deg, dv.max_impulse
    );
    assert!(dv.touched && (gr - gd).abs() < 0.1, "driven finger: gain {gd:.3} vs rapier {gr:.3}");
}

fn generated() -> Scene {
    generate_scene(&PlantConfig::default(), 7)
}

#[test]
fn mujoco_settles_onto_the_labelled_geometry() {
    let robot = Robot::finger().unwrap();
    for (name, scene) in [("one leaf", one_leaf_scene()), ("generated", generated())] {
        let sim = SimScene::build(&scene, &robot, &PhysicsOptions::default()).unwrap();
        let mj = MjScene::build(&sim, &robot, &MjOptions::default()).unwrap();
        let r = mj.settle_report();
        let a = mj.armature_stats();
        eprintln!(
            "{name}: mujoco settle mean {:.3} mm (leaves {:.3}), max {:.3} mm, {} awake; rapier mean {:.3} mm, max {:.3} mm; armature on {}/{} joints (max frequency drop {:.1} %)",
            r.mean_displacement * 1e3,
            r.leaf_mean_displacement * 1e3,
            r.max_displacement * 1e3,
            r.awake,
            sim.settle.mean_displacement * 1e3,
            sim.settle.max_displacement * 1e3,
            a.with_armature,
            a.joints,
            a.max_frequency_drop * 100.0
        );
        assert!(r.vertices > 0);
        assert!(r.mean_displacement < 0.002, "{name}: mean settle displacement {:.2} mm", r.mean_displacement * 1e3);
    }
}

#[test]
fn mujoco_trials_are_bitwise_reproducible() {
    let s = one_leaf_case(&one_leaf_scene());
    let params = PushParams { primitive: sgdor::sim::Primitive::Sweep, ..PushParams::default() };
    let a = MjScene::build(&s.sim, &s.robot, &MjOptions::default()).unwrap();
    let b = MjScene::build(&s.sim, &s.robot, &MjOptions::default()).unwrap();
    assert_eq!(a.mjcf(), b.mjcf());
    let runs = [
        a.execute(&s.sim, &s.robot, &s.plan, &params, 3),
        a.execute(&s.sim, &s.robot, &s.plan, &params, 3),
        b.execute(&s.sim, &s.robot, &s.plan, &params, 3),
    ];
    // Posed vertex bits, angle, impulse, touched, steps.
    type Bits = (Vec<Option<Vec<[u32; 3]>>>, u32, u32, bool, usize);
    let bits = |r: &TrialRun| -> Bits {
        (
            r.posed
                .iter()
                .map(|p| {
                    p.as_ref().map(|vs| vs.iter().map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]).collect())
                })
                .collect(),
            r.max_joint_deg.to_bits(),
            r.max_impulse.to_bits(),
            r.touched,
            r.steps,
        )
    };
    assert!(runs[0].posed.iter().any(|p| p.is_some()));
    for r in &runs[1..] {
        assert!(bits(r) == bits(&runs[0]), "MuJoCo trial differs between runs");
    }
    // One shared scene, trials on several threads at once (one MjData each): same bits.
    use rayon::prelude::*;
    let parallel: Vec<TrialRun> =
        (0..4).into_par_iter().map(|_| a.execute(&s.sim, &s.robot, &s.plan, &params, 3)).collect();
    for r in &parallel {
        assert!(bits(r) == bits(&runs[0]), "MuJoCo trial differs when run in parallel");
    }
}

#[test]
fn mujoco_blow_up_is_a_failure_not_a_result() {
    let s = one_leaf_case(&one_leaf_scene());
    let params = PushParams { primitive: sgdor::sim::Primitive::Sweep, ..PushParams::default() };
    // Springs 10⁹ × stiffer at a 50 ms step: the explicit spring integration diverges at once.
    // No settling, so the divergence happens in the trial itself.
    let wild = MjOptions {
        stiffness_scale: 1e9,
        timestep: 0.05,
        settle: MjSettle { rounds: 0, round_time: 0.0, final_time: 0.0 },
        ..MjOptions::default()
    };
    let mj = MjScene::build(&s.sim, &s.robot, &wild).unwrap();
    let run = mj.execute(&s.sim, &s.robot, &s.plan, &params, 3);
    let reason = run.failure.as_deref().expect("a diverged MuJoCo trial was returned as a result");
    assert!(reason.starts_with("mujoco: "), "{reason}");
    for vs in run.posed.iter().flatten() {
        assert!(vs.iter().all(|v| v.is_finite()), "a failed trial handed back non-finite geometry");
    }
    eprintln!("forced blow-up: {reason}");
    // The same model with a settle diverges while settling: the build refuses it.
    let settle = MjOptions { settle: MjSettle { rounds: 1, round_time: 0.5, final_time: 0.5 }, ..wild };
    let e = MjScene::build(&s.sim, &s.robot, &settle).err().expect("a diverging settle must fail the build");
    assert!(format!("{e:#}").contains("settling"), "{e:#}");
}

#[test]
fn mujoco_compiles_a_generated_scene() {
    let robot = Robot::finger().unwrap();
    let sim = SimScene::build(&generated(), &robot, &PhysicsOptions::default()).unwrap();
    let mj = MjScene::build(&sim, &robot, &MjOptions::default()).unwrap();
    let m = mj.model().ffi();
    let dynamic = mj.layout().bodies.iter().filter(|b| b.dynamic).count();
    eprintln!(
        "generated scene: {} organs, {} MuJoCo bodies ({dynamic} dynamic), {} joints, {} geoms, {} exclusions, {} kB of MJCF",
        sim.scene.organs.len(),
        m.nbody,
        m.njnt,
        m.ngeom,
        mj.layout().excluded.len(),
        mj.mjcf().len() / 1000
    );
    assert_eq!(m.njnt as usize, sim.joints.len(), "one ball joint per Rapier joint");
    assert_eq!(mj.layout().joints.len(), sim.joints.len());
    // Every dynamic Rapier body and every stem has its MJCF body, plus the world and the finger.
    assert_eq!(m.nbody as usize, mj.layout().bodies.len() + 2);
    assert!(mj.mjcf().contains(r#"mocap="true""#));
}

/// The single-leaf scene (fruit 2, leaf 3) on `physics`, seen along the direction where the leaf
/// hides most of the fruit alone, for push and hold: the sim, robot, renderer, view, the settled
/// union there and the leaf's exclusive share.
struct HoldCase {
    sim: SimScene,
    robot: Robot,
    renderer: Renderer,
    d: Vec3,
    before: sgdor::sim::measure::Render,
    exclusive: f64,
}

impl HoldCase {
    fn new(physics: PhysicsOptions) -> Self {
        let scene = one_leaf_scene();
        let cfg = CloudConfig::default();
        let cloud = sample_scene(&scene, &cfg);
        let labels = label_zbuffer(&scene, &cloud, &LabelParams::new(0.004)).unwrap();
        let f = &labels.fruits[0];
        let leaf = &f.candidates[0];
        let k = (0..18).max_by(|&a, &b| leaf.exclusive[a].total_cmp(&leaf.exclusive[b])).unwrap();
        let robot = Robot::finger().unwrap();
        let sim = SimScene::build(&scene, &robot, &physics).unwrap();
        let renderer = Renderer::new(&sim, &robot, &cfg);
        let d = f.frame.direction(k);
        let before = renderer.render(&sim, &sim.world, 2, d, None).unwrap();
        Self { sim, robot, renderer, d, before, exclusive: leaf.exclusive[k] as f64 }
    }

    /// Pushes leaf 3 with the hold primitive in MuJoCo; returns the run and its gain.
    fn hold(&self, mj: &MjScene, params: &PushParams) -> (TrialRun, f64) {
        assert_eq!(params.primitive, sgdor::sim::Primitive::Hold);
        let plan = plan_push(&self.renderer, &self.before, 2, self.d, 3, &self.robot, params).expect("leaf in view");
        let run = mj.execute_hold(&PushTask {
            sim: &self.sim,
            renderer: &self.renderer,
            robot: &self.robot,
            plan: &plan,
            params,
            leaf: 3,
            fruit: 2,
        });
        let after = self.renderer.render_posed(&self.sim, &run.posed, 2, self.d, Some(run.robot_pose)).unwrap();
        let gain = self.before.union() - after.union();
        (run, gain)
    }
}

#[test]
fn mujoco_push_and_hold_clears_a_single_leaf_for_any_max_push() {
    let c = HoldCase::new(PhysicsOptions::default());
    let mj = MjScene::build(&c.sim, &c.robot, &MjOptions::default()).unwrap();
    for max_push in [0.1f32, 0.3] {
        let params = PushParams { max_push, ..PushParams::default() };
        let (run, gain) = c.hold(&mj, &params);
        eprintln!(
            "mujoco hold, max push {max_push}: exclusive {:.3}, gain {gain:.3}, stop {:?}, travel {:.1} mm, final joint {:?}°, peak force {:.3} N, {} steps",
            c.exclusive,
            run.stop,
            run.travel * 1000.0,
            run.final_joint_deg,
            run.peak_force,
            run.steps
        );
        assert!(run.failure.is_none(), "{:?}", run.failure);
        assert_eq!(run.stop, StopReason::Clear, "max push {max_push}");
        assert!(run.travel > 0.0 && run.travel < max_push, "travel {} for max push {max_push}", run.travel);
        assert!(gain >= 0.9 * c.exclusive, "max push {max_push}: gain {gain:.3} < 0.9 × exclusive {:.3}", c.exclusive);
        assert!(run.touched && run.peak_force > 0.0 && run.peak_force <= params.max_force);
        assert!(run.final_joint_deg.is_some_and(|a| a > 5.0), "final joint {:?}", run.final_joint_deg);
    }
}

#[test]
fn mujoco_hold_stops_a_very_stiff_leaf_on_the_force_limit() {
    // Springs a thousand times stiffer than the default leaf's, as in tests/push.rs.
    let c = HoldCase::new(PhysicsOptions { leaf_sag_rad: 1e-4, ..PhysicsOptions::default() });
    let mj = MjScene::build(&c.sim, &c.robot, &MjOptions::default()).unwrap();
    let params = PushParams { max_force: 0.5, ..PushParams::default() };
    let (run, _) = c.hold(&mj, &params);
    eprintln!(
        "mujoco stiff leaf: stop {:?}, travel {:.1} mm, peak force {:.3} N",
        run.stop,
        run.travel * 1000.0,
        run.peak_force
    );
    assert!(run.failure.is_none(), "{:?}", run.failure);
    assert_eq!(run.stop, StopReason::MaxForce);
    assert!(run.peak_force > 0.5);
}

#[test]
fn mujoco_hold_trials_are_bitwise_reproducible_across_runs_and_threads() {
    let c = HoldCase::new(PhysicsOptions::default());
    let mj = MjScene::build(&c.sim, &c.robot, &MjOptions::default()).unwrap();
    let params = PushParams::default();
    type Bits = (Vec<Option<Vec<[u32; 3]>>>, [u32; 4], StopReason, usize);
    let bits = |r: &TrialRun| -> Bits {
        (
            r.posed
                .iter()
                .map(|p| {
                    p.as_ref().map(|vs| vs.iter().map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]).collect())
                })
                .collect(),
            [
                r.max_joint_deg.to_bits(),
                r.travel.to_bits(),
                r.peak_force.to_bits(),
                r.final_joint_deg.unwrap().to_bits(),
            ],
            r.stop,
            r.steps,
        )
    };
    let first = c.hold(&mj, &params).0;
    assert!(first.failure.is_none() && first.posed.iter().any(|p| p.is_some()));
    assert!(bits(&c.hold(&mj, &params).0) == bits(&first), "MuJoCo hold trial differs between runs");
    use rayon::prelude::*;
    let parallel: Vec<TrialRun> = (0..4).into_par_iter().map(|_| c.hold(&mj, &params).0).collect();
    for r in &parallel {
        assert!(bits(r) == bits(&first), "MuJoCo hold trial differs when run in parallel");
    }
}

#[test]
fn mujoco_clipped_leaf_stays_where_its_push_left_it_while_the_finger_pushes_the_next() {
    let t = tempfile::tempdir().unwrap();
    let ds = common::dataset(t.path(), 2, 17);
    let robot = Robot::finger().unwrap();
    let params = PushParams::default();
    let mut checked = 0;
    for q in common::two_leaf_queries(&ds, &robot, &params) {
        let (index, sim, r, fruit) = (q.index, &q.sim, &q.renderer, q.fruit);
        let mj = MjScene::build(sim, &robot, &MjOptions::default()).unwrap();
        let [(a, pa), (b, pb)] = q.plans;
        let (first, state, _) = mj.push_cumulative(
            &mj.settled_state(),
            &PushTask { sim, renderer: r, robot: &robot, plan: &pa, params: &params, leaf: a, fruit },
        );
        assert!(first.failure.is_none(), "{:?}", first.failure);
        let Some(held) = first.posed[a as usize].clone() else { continue };
        let mut state = state.expect("a clean push hands its state on");
        mj.clip(sim, &mut state, a);
        assert_eq!(state.clipped(), vec![a]);
        let (second, _, step_drift) = mj.push_cumulative(
            &state,
            &PushTask { sim, renderer: r, robot: &robot, plan: &pb, params: &params, leaf: b, fruit },
        );
        assert!(second.failure.is_none(), "{:?}", second.failure);
        assert!(second.touched, "the finger never touched the second leaf");
        assert!(second.posed[b as usize].is_some(), "the second leaf did not move");
        let end = second.posed[a as usize].as_ref().expect("the clipped leaf stays where it was pushed");
        let drift = held.iter().zip(end).map(|(p, q)| (*p - *q).length()).fold(0.0f32, f32::max);
        eprintln!(
            "scene {index}: clipped leaf {a} at {:.4} mm from its held pose after leaf {b} was pushed (at most {:.4} mm within a step)",
            drift * 1000.0,
            step_drift * 1000.0
        );
        assert!(drift < 1e-3, "clipped leaf {a} moved {drift} m from its held pose");
        assert!(step_drift < 1e-3, "clipped leaf {a} moved {step_drift} m within a step");
        checked += 1;
    }
    assert!(checked > 0, "no query with two leaves to push in the test scenes");
}

#[test]
fn mujoco_cumulative_pushes_give_the_same_bytes_on_one_thread_and_many() {
    let t = tempfile::tempdir().unwrap();
    let ds = common::dataset(t.path(), 2, 17);
    let run = |threads: &str, out: &str| {
        let out = t.path().join(out);
        let (d, o) = (ds.to_str().unwrap(), out.to_str().unwrap());
        let args = ["--threads", threads, "push", d, "--ranker", "oracle-exclusive", "--ranker", "random"];
        let r = common::sgdor(&[&args[..], &["--queries", "6", "--backend", "mujoco", "--out", o]].concat());
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        (std::fs::read(out.join("trials.csv")).unwrap(), std::fs::read(out.join("queries.csv")).unwrap())
    };
    let (one, many) = (run("1", "one"), run("2", "many"));
    assert!(one == many, "MuJoCo trials or cumulative queries differ between thread counts");
    // The cumulative columns are filled, and gain@k never needs a push that did not happen.
    let mut r = csv::Reader::from_reader(one.1.as_slice());
    let h = r.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap_or_else(|| panic!("no column {n}"));
    let (g1, g3) = (col("gain1"), col("gain3"));
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert!(!rows.is_empty());
    assert!(rows.iter().all(|x| !x[g3].is_empty()), "gain@3 empty on MuJoCo");
    assert!(rows.iter().any(|x| x[g3].parse::<f64>().unwrap() > x[g1].parse::<f64>().unwrap()));
}
