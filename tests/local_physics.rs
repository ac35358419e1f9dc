//! Local physics (src/sim/local.rs): a trial world freezes the bodies out of reach of its pushes
//! (when it reaches a large settled island), keeps every handle valid, and on the default canopy
//! gives the whole-scene trials bit for bit.

use crate::common;

use parry3d::math::{Rotation, Vec3};
use sgdor::dataset::load_scene;
use sgdor::sim::local::{LocalPhysics, organs_in_reach};
use sgdor::sim::trials::{PushOptions, run_push};
use sgdor::sim::{PhysicsOptions, PushPlan, Robot, SimScene};

#[test]
fn local_trials_are_the_whole_scene_trials_bit_for_bit_on_default_scenes() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = common::dataset(tmp.path(), 2, 7);
    let mut opts = PushOptions::new(ds, vec!["oracle-exclusive".into()]);
    opts.queries_per_scene = Some(6);
    opts.progress = false;
    opts.physics.local = LocalPhysics::on();
    let local = run_push(&opts).unwrap();
    opts.physics.local = LocalPhysics::whole_scene();
    let whole = run_push(&opts).unwrap();
    assert!(!local.trials.is_empty());
    assert_eq!(local.trials.len(), whole.trials.len());
    for (a, b) in local.trials.iter().zip(&whole.trials) {
        assert_eq!((a.scene, a.fruit, a.direction, a.leaf), (b.scene, b.fruit, b.direction, b.leaf));
        for (x, y) in [(a.gain, b.gain), (a.u_after, b.u_after), (a.max_joint_deg, b.max_joint_deg)] {
            assert_eq!(x.to_bits(), y.to_bits(), "scene {} fruit {} leaf {}: {x} vs {y}", a.scene, a.fruit, a.leaf);
        }
    }
}

#[test]
fn a_trial_world_keeps_every_handle_and_freezes_only_out_of_reach_bodies_at_their_settled_poses() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = common::dataset(tmp.path(), 1, 3);
    let loaded = load_scene(&ds.join("scenes").join("00000")).unwrap();
    let robot = Robot::finger().unwrap();
    let opts = PhysicsOptions {
        local: LocalPhysics { enabled: true, margin: 0.0, min_island: 0 },
        ..PhysicsOptions::default()
    };
    let sim = SimScene::build(&loaded.scene, &robot, &opts).unwrap();
    // A push of every leaf, along +x beside it (every island is cut: `min_island` 0).
    let leaves: Vec<u32> = loaded
        .scene
        .organs
        .iter()
        .filter(|o| o.class == sgdor::plant::OrganClass::Leaf && !sim.organ_parts[o.id as usize].is_empty())
        .map(|o| o.id)
        .collect();
    assert!(!leaves.is_empty());
    let mut froze_any = false;
    for &leaf in &leaves {
        let p = sim.organ_parts[leaf as usize][0];
        let at = sim.world.bodies[sim.parts[p].body].translation();
        let plan = PushPlan {
            target: at,
            waypoints: [at + Vec3::new(0.0, -0.05, 0.0), at, at + Vec3::new(0.05, 0.0, 0.0)],
            rotation: Rotation::IDENTITY,
            sweep: Vec3::X,
            d: Vec3::NEG_Y,
            pivot: Some(at),
        };
        let reach = organs_in_reach(&sim, &[(leaf, &plan)], 0.0);
        assert!(reach[leaf as usize]);
        let world = sim.trial_world(&[(leaf, &plan)]);
        let in_reach: std::collections::HashSet<_> = sim
            .organ_parts
            .iter()
            .enumerate()
            .filter(|(o, _)| reach[*o])
            .flat_map(|(_, ps)| ps.iter().map(|&p| sim.parts[p].body))
            .collect();
        for (o, parts) in sim.organ_parts.iter().enumerate() {
            for &p in parts {
                let h = sim.parts[p].body;
                let (settled, trial) = (&sim.world.bodies[h], world.bodies.get(h).expect("every handle stays valid"));
                assert_eq!(settled.position(), trial.position(), "organ {o}: a trial world starts settled");
                let frozen = settled.is_dynamic() && !trial.is_dynamic();
                froze_any |= frozen;
                if reach[o] {
                    assert_eq!(settled.is_dynamic(), trial.is_dynamic(), "organ {o} is in reach");
                }
                assert_eq!(
                    frozen,
                    !in_reach.contains(&h) && settled.is_dynamic(),
                    "organ {o}: frozen iff out of reach"
                );
            }
        }
        let whole = SimScene { local: LocalPhysics::whole_scene(), ..sim.clone() };
        let w = whole.trial_world(&[(leaf, &plan)]);
        assert!(sim.parts.iter().all(|p| w.bodies[p.body].body_type() == sim.world.bodies[p.body].body_type()));

        // Woken by a push, the pushed leaf's island is stepped without the frozen bodies: they
        // stay out of Rapier's awake set (a body only turned fixed stays in its sleeping chunk and
        // wakes with it), and their colliders stay where they were.
        let mut world = world;
        let pushed = sim.parts[p].body;
        world.islands.wake_up(&mut world.bodies, pushed, true);
        world.step(&mut rapier3d::prelude::PhysicsPipeline::new(), &sim.filter);
        let awake: Vec<_> = world.islands.active_bodies().collect();
        assert!(awake.contains(&pushed));
        for h in awake {
            assert!(!world.bodies[h].is_fixed(), "leaf {leaf}: a frozen body is stepped");
            assert!(
                in_reach.contains(&h) || world.bodies[h].is_kinematic(),
                "leaf {leaf}: a body out of reach is stepped"
            );
        }
        for p in &sim.parts {
            if in_reach.contains(&p.body) {
                continue;
            }
            for &c in sim.world.bodies[p.body].colliders() {
                assert_eq!(world.colliders[c].position(), sim.world.colliders[c].position(), "a frozen collider moved");
                assert!(world.colliders[c].is_enabled());
            }
        }
    }
    assert!(froze_any, "no push of scene 0 cut an island: the test checks nothing");
}
