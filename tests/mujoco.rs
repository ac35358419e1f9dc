#![cfg(feature = "mujoco")]
//! The MuJoCo backend against Rapier on the same plans: the single-leaf push gives the same
//! gain, both settle onto the labelled geometry, trials are reproducible, a blow-up is a
//! failure, and generated scenes compile. Their speed is a benchmark:
//! `sgdor bench push --model rapier-chain --model mujoco-chain`.

use sgdor::plant::{PlantConfig, Scene, generate_scene};
use sgdor::sim::mujoco::{FingerDrive, MjOptions, MjScene, MjSettle};
use sgdor::sim::push::{PushParams, execute};
use sgdor::sim::{PhysicsOptions, Robot, SimScene, TrialRun};

mod common;
use common::{one_leaf_case, one_leaf_scene};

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
