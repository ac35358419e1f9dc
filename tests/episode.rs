//! Closed-loop episodes: a two-leaf fruit that the oracle reveals in exactly two pushes, an
//! episode that cannot succeed, the ranker re-run on the changed state, identical bytes across
//! runs and thread counts, and bad input.

use parry3d::math::Vec3;
use sgdor::cloud::{CloudConfig, sample_scene};
use sgdor::dataset::{LoadedScene, SceneFile};
use sgdor::episode::state::{current_labels, observe};
use sgdor::episode::{EpisodeQuery, EpisodeScene, EpisodeStop, Observer, Picker, run_episode};
use sgdor::occlusion::{LabelParams, SceneLabels, label_zbuffer};
use sgdor::plant::builders::{self, LeafShapeParams};
use sgdor::plant::{BladeShape, Organ, OrganClass, OrganParams, Scene};
use sgdor::rank::parse_ranker;
use sgdor::sim::measure::Renderer;
use sgdor::sim::push::PushParams;
use sgdor::sim::{PhysicsOptions, Robot, SimScene};

use crate::common;
use crate::common::{dataset, one_leaf_scene, sgdor, stderr, tree};

/// [`one_leaf_scene`] with a second leaf: the first leaf's mirror image about the plane of the
/// stem and the fruit, so the two hang over the fruit from either side.
fn two_leaf_scene(azimuth: f32) -> Scene {
    let mut scene = one_leaf_scene();
    let stem = builders::stem(Vec3::ZERO, 1.0, 0.008, 0.004, 0.0, 0.0, 1.0, Vec3::ZERO);
    let (socket_axis, r) = builders::stem_point_at_height(&stem.axis, &stem.radii, 0.62);
    let mut leaves = Vec::new();
    for (i, az) in [azimuth, -azimuth].into_iter().enumerate() {
        let socket = socket_axis + Vec3::new(az.cos(), az.sin(), 0.0) * (0.8 * r);
        let lp = LeafShapeParams {
            shape: BladeShape::Ovate,
            blade_length: 0.12,
            blade_width: 0.05,
            petiole_length: 0.06,
            petiole_radius: 0.0015,
            azimuth: az,
            elevation: 0.2,
            midrib_curvature: 0.5,
            droop: 0.5,
            twist: 0.0,
            cupping: 0.05,
        };
        let (mesh, skeleton) = builders::leaf(socket, &lp);
        leaves.push(Organ {
            id: 3 + i as u32,
            class: OrganClass::Leaf,
            plant: 0,
            parent: Some(0),
            socket,
            skeleton,
            params: OrganParams::Leaf {
                shape: BladeShape::Ovate,
                blade_length: 0.12,
                blade_width: 0.05,
                petiole_length: 0.06,
                petiole_radius: 0.0015,
                azimuth_deg: az.to_degrees() as f64,
                elevation_deg: 0.2f64.to_degrees(),
                midrib_curvature_deg: 0.5f64.to_degrees(),
                droop_deg: 0.5f64.to_degrees(),
                twist_deg: 0.0,
                cupping: 0.05,
            },
            mesh,
        });
    }
    scene.organs.truncate(3);
    scene.organs.extend(leaves);
    scene
}

/// A scene built in memory, ready for episodes.
struct Case {
    loaded: LoadedScene,
    labels: SceneLabels,
    sim: SimScene,
    renderer: Renderer,
    robot: Robot,
}

impl Case {
    fn new(scene: Scene) -> Self {
        let cfg = CloudConfig::default();
        let cloud = sample_scene(&scene, &cfg);
        let labels = label_zbuffer(&scene, &cloud, &LabelParams::new(cfg.voxel_size as f32)).unwrap();
        let robot = Robot::finger().unwrap();
        let sim = SimScene::build(&scene, &robot, &PhysicsOptions::default()).unwrap();
        let renderer = Renderer::new(&sim, &robot, &cfg);
        let file = SceneFile::new(0, &scene, &cloud, cfg.voxel_size);
        let loaded = LoadedScene { dir: std::path::PathBuf::from("two-leaf"), file, scene, cloud };
        Self { loaded, labels, sim, renderer, robot }
    }

    fn scene<'a>(&'a self, observer: &'a Observer) -> EpisodeScene<'a> {
        EpisodeScene {
            index: 0,
            loaded: &self.loaded,
            labels: &self.labels,
            sim: &self.sim,
            renderer: &self.renderer,
            robot: &self.robot,
            observer,
        }
    }
}

/// The direction in which both leaves of the two-leaf scene hide at least a quarter of the
/// fruit each (so neither push alone can reveal it), the one where the smaller share is largest.
fn two_leaf_direction(labels: &SceneLabels) -> usize {
    let f = &labels.fruits[0];
    assert_eq!(f.candidates.len(), 2, "both leaves are candidates");
    let k = (0..18)
        .filter(|&k| f.union[k] >= 0.3)
        .max_by(|&a, &b| {
            let m = |k: usize| f.candidates[0].potential[k].min(f.candidates[1].potential[k]);
            m(a).total_cmp(&m(b))
        })
        .expect("a direction with union >= 0.3");
    let (p0, p1) = (f.candidates[0].potential[k], f.candidates[1].potential[k]);
    eprintln!("two-leaf scene: direction {k}, union {:.3}, potentials {p0:.3} {p1:.3}", f.union[k]);
    assert!(p0.min(p1) > 0.3, "test scene: a leaf hides only {:.3} of the fruit along direction {k}", p0.min(p1));
    k
}

#[test]
fn the_oracle_reveals_a_fruit_behind_two_leaves_in_exactly_two_pushes() {
    let case = Case::new(two_leaf_scene(0.35));
    let k = two_leaf_direction(&case.labels);
    let observer = Observer::Complete;
    let scene = case.scene(&observer);
    let q = EpisodeQuery { fruit: 2, k };
    let oracle = parse_ranker("oracle-exclusive").unwrap();
    let params = PushParams::default();
    for picker in [Picker::Ranker(oracle.as_ref()), Picker::GreedySim] {
        let ep = run_episode(&scene, q, picker, &params, 3, false).unwrap();
        eprintln!("{}: U {:.3}, steps {:?}, stop {:?}", picker.name(), ep.u_start, ep.steps, ep.stop);
        assert_eq!(ep.stop, EpisodeStop::Revealed, "{}: {:?}", picker.name(), ep.steps);
        assert_eq!(ep.steps.len(), 2, "{}: {:?}", picker.name(), ep.steps);
        assert!(ep.steps.iter().all(|s| s.failure.is_none()), "{:?}", ep.steps);
        assert!(ep.steps[0].u_after >= 0.25, "one push already revealed the fruit: {:?}", ep.steps);
        assert!(ep.u_final() < 0.25);
        assert_ne!(ep.steps[0].leaf, ep.steps[1].leaf);
        assert_eq!(ep.steps[1].u_before, ep.steps[0].u_after, "a step starts where the last one left");
    }
    // With one push allowed it cannot succeed: it stops at N with the fruit still hidden.
    let ep = run_episode(&scene, q, Picker::Ranker(oracle.as_ref()), &params, 1, false).unwrap();
    assert_eq!(ep.steps.len(), 1);
    assert_eq!(ep.stop, EpisodeStop::MaxPushes);
    assert!(!ep.revealed() && ep.pushes_to_reveal().is_none());
    assert!(ep.u_final() >= 0.25, "{:?}", ep.steps);
}

#[test]
fn an_episode_whose_leaves_cannot_be_moved_stops_at_n_with_success_zero() {
    // Springs so stiff that the force limit stops every push before a leaf moves aside.
    let mut case = Case::new(two_leaf_scene(0.35));
    let physics = PhysicsOptions { leaf_sag_rad: 1e-4, ..PhysicsOptions::default() };
    case.sim = SimScene::build(&case.loaded.scene, &case.robot, &physics).unwrap();
    case.renderer = Renderer::new(&case.sim, &case.robot, &CloudConfig::default());
    let k = two_leaf_direction(&case.labels);
    let observer = Observer::Complete;
    let scene = case.scene(&observer);
    let params = PushParams { max_force: 0.2, ..PushParams::default() };
    let oracle = parse_ranker("oracle-mass").unwrap();
    let ep =
        run_episode(&scene, EpisodeQuery { fruit: 2, k }, Picker::Ranker(oracle.as_ref()), &params, 2, false).unwrap();
    eprintln!("stiff leaves: {:?} {:?}", ep.steps, ep.stop);
    assert!(!ep.revealed());
    assert!(ep.u_final() >= 0.25);
    // Both leaves pushed (or tried), then nothing left or N reached: never more than N pushes.
    assert!(ep.steps.len() <= 2);
    assert!(matches!(ep.stop, EpisodeStop::MaxPushes | EpisodeStop::NoCandidate), "{:?}", ep.stop);
}

#[test]
fn the_ranker_sees_the_changed_state_and_re_ranks_on_it() {
    let case = Case::new(two_leaf_scene(0.35));
    let k = two_leaf_direction(&case.labels);
    let observer = Observer::Complete;
    let scene = case.scene(&observer);
    let q = EpisodeQuery { fruit: 2, k };
    let params = PushParams::default();
    let oracle = parse_ranker("oracle-exclusive").unwrap();
    let ep = run_episode(&scene, q, Picker::Ranker(oracle.as_ref()), &params, 3, true).unwrap();
    assert_eq!(ep.states.len(), ep.steps.len() + 1);
    let first = ep.steps[0].leaf;
    let other = if first == 3 { 4 } else { 3 };
    let fruit = case.labels.fruit(2).unwrap();
    // State after the first push: the pushed leaf's points moved in the cloud the rankers see,
    // and its exclusive share (the oracle's score) fell, the other leaf's rose.
    let settled = sgdor::episode::State {
        world: case.sim.world.clone(),
        posed: ep.states[0].posed.clone(),
        robot_pose: None,
        view: case.renderer.render(&case.sim, &case.sim.world, 2, fruit.frame.direction(k), None).unwrap(),
    };
    let after = sgdor::episode::State {
        world: case.sim.world.clone(),
        posed: ep.states[1].posed.clone(),
        robot_pose: ep.states[1].robot_pose,
        view: case
            .renderer
            .render_posed(&case.sim, &ep.states[1].posed, 2, fruit.frame.direction(k), ep.states[1].robot_pose)
            .unwrap(),
    };
    let cfg = CloudConfig::default();
    let mesh = case.robot.mesh();
    let s0 = observe(&observer, &case.sim, &case.loaded, &cfg, &mesh, &settled).unwrap();
    let s1 = observe(&observer, &case.sim, &case.loaded, &cfg, &mesh, &after).unwrap();
    let centroid = |c: &sgdor::cloud::PointCloud, i: u32| {
        let p = c.points_of(i);
        p.iter().copied().sum::<Vec3>() / p.len() as f32
    };
    let moved = (centroid(&s1.complete, first) - centroid(&s0.complete, first)).length();
    assert!(moved > 0.01, "the pushed leaf's points moved {moved} m in the cloud seen");
    let l0 = current_labels(&case.labels, fruit, k, &case.sim, &settled.view);
    let l1 = current_labels(&case.labels, fruit, k, &case.sim, &after.view);
    let x = |l: &SceneLabels, leaf: u32| l.fruits[0].candidates.iter().find(|c| c.leaf == leaf).unwrap().exclusive[k];
    eprintln!(
        "exclusive before/after the first push: pushed {:.3} -> {:.3}, other {:.3} -> {:.3}",
        x(&l0, first),
        x(&l1, first),
        x(&l0, other),
        x(&l1, other)
    );
    assert!(x(&l1, first) < x(&l0, first));
    assert!(x(&l1, other) > x(&l0, other), "the other leaf now hides the fruit alone where the pushed one was");
}

#[test]
fn episode_outputs_are_identical_across_runs_and_thread_counts() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 2, 7);
    let ds_s = ds.to_str().unwrap();
    let mut outs = Vec::new();
    for (run, threads) in [(0, "1"), (1, "3")] {
        let out = t.path().join(format!("out{run}"));
        let o = sgdor(&[
            "--threads",
            threads,
            "episode",
            ds_s,
            "--ranker",
            "oracle-exclusive",
            "--ranker",
            "nearest",
            "--queries",
            "2",
            "--max-pushes",
            "2",
            "--pictures",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        outs.push(tree(&out));
    }
    assert_eq!(outs[0], outs[1], "episode outputs differ across runs / thread counts");
    let files: Vec<String> = outs[0].iter().map(|(p, _)| p.display().to_string()).collect();
    for f in ["episodes.csv", "outcomes.csv", "summary.csv", "pairs.csv", "success.png"] {
        assert!(files.iter().any(|x| x == f), "{f} missing from {files:?}");
    }
    let csv = String::from_utf8(outs[0].iter().find(|(p, _)| p.ends_with("episodes.csv")).unwrap().1.clone()).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(
        header,
        "ranker,observation,scene,fruit,direction,step,leaf,u_before,u_after,gain,peak_force_n,push_stop,stop,failure"
    );
    assert!(csv.lines().count() > 1, "no episode pushed anything");
    assert!(csv.contains("greedy-sim"));
}

#[test]
fn bad_episode_input_gives_one_line_errors() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 3);
    let ds_s = ds.to_str().unwrap();
    let out = t.path().join("out");
    let out_s = out.to_str().unwrap();
    for (args, want) in [
        (vec!["--ranker", "bogus"], "unknown ranker"),
        (vec!["--ranker", "random", "--max-pushes", "0"], "--max-pushes"),
        (vec!["--ranker", "random", "--observation", "nope"], "nope"),
        (vec!["--ranker", "random", "--min-union", "2"], "--min-union"),
    ] {
        let mut a = vec!["episode", ds_s];
        a.extend(args);
        a.extend(["--out", out_s]);
        let o = sgdor(&a);
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(e.contains(want), "{a:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{e}");
        assert!(!out.join("episodes.csv").exists(), "partial output after {a:?}");
    }
}

#[test]
fn the_closed_loop_oracle_picks_differently_at_step_two_than_the_settled_ranking() {
    // oracle-exclusive re-ranks on the labels of the current state: once its first leaf is out of
    // the way, a leaf that hid the fruit only together with it now hides it alone. Its second
    // pick then differs from the settled ranking's second in some episodes.
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 3, 11);
    let mut o = sgdor::episode::EpisodeOptions::new(ds.clone(), vec!["oracle-exclusive".into()]);
    o.queries_per_scene = Some(6);
    let out = sgdor::episode::run_episodes(&o).unwrap();
    let cloud = sgdor::dataset::manifest::read_manifest(&ds).unwrap().config.cloud;
    let robot = Robot::finger().unwrap();
    let (mut compared, mut differ) = (0, 0);
    for index in 0..3u32 {
        let dir = ds.join("scenes").join(sgdor::dataset::scene_dir_name(index));
        let loaded = sgdor::dataset::load_scene(&dir).unwrap();
        let labels =
            sgdor::dataset::scene_file::read_labels(&dir, &loaded.file, sgdor::occlusion::LabelVariant::Zbuf).unwrap();
        let sim = SimScene::build(&loaded.scene, &robot, &PhysicsOptions::default()).unwrap();
        let r = Renderer::new(&sim, &robot, &cloud);
        for e in out.episodes.iter().filter(|e| e.ranker == "oracle-exclusive" && e.scene == index) {
            let f = labels.fruit(e.fruit).unwrap();
            let settled = r.render(&sim, &sim.world, e.fruit, e.d, None).unwrap();
            let l0 = current_labels(&labels, f, e.direction, &sim, &settled);
            let c = &l0.fruits[0].candidates;
            let mut order: Vec<usize> = (0..c.len()).collect();
            order.sort_by(|&a, &b| {
                c[b].exclusive[e.direction].total_cmp(&c[a].exclusive[e.direction]).then(c[a].leaf.cmp(&c[b].leaf))
            });
            assert_eq!(c[order[0]].leaf, e.steps[0].leaf, "step 1 is the settled state's top pick");
            if e.steps.len() < 2 || e.steps[0].failure.is_some() {
                continue;
            }
            let settled_second = order.iter().map(|&i| c[i].leaf).find(|&l| l != e.steps[0].leaf).unwrap();
            compared += 1;
            differ += (settled_second != e.steps[1].leaf) as usize;
        }
    }
    eprintln!("{differ} of {compared} second picks differ from the settled ranking's");
    assert!(compared > 0, "no episode with a second push");
    assert!(differ > 0, "the oracle never changed its mind after a push ({compared} episodes compared)");
}

#[test]
fn on_an_observation_a_fruit_it_does_not_show_is_no_episode() {
    // Two stored observations of the same scene: the complete cloud, and the complete cloud
    // without the fruit with the most eligible queries. Their cameras are left empty, so the
    // robot sees nothing once the episode starts: only the choice of queries can differ.
    let t = tempfile::tempdir().unwrap();
    // One row of two stems keeps the queries (and greedy-sim's pushes) few.
    let mut g = sgdor::dataset::GenerateOptions::new(t.path().join("ds"), 1, 7);
    g.config.plant.row.rows = sgdor::plant::config::CountSpan(1, 1);
    g.config.plant.row.stems_per_row = sgdor::plant::config::CountSpan(2, 2);
    sgdor::dataset::generate_dataset(&g).unwrap();
    let ds = g.out;
    let sd = ds.join("scenes").join(sgdor::dataset::scene_dir_name(0));
    let loaded = sgdor::dataset::load_scene(&sd).unwrap();
    let labels =
        sgdor::dataset::scene_file::read_labels(&sd, &loaded.file, sgdor::occlusion::LabelVariant::Zbuf).unwrap();
    let eligible = sgdor::episode::eligible_queries(&labels, 0.3, None);
    let hidden = labels
        .fruits
        .iter()
        .map(|f| f.fruit)
        .max_by_key(|&f| (eligible.iter().filter(|q| q.fruit == f).count(), std::cmp::Reverse(f)))
        .unwrap();
    assert!(eligible.iter().any(|q| q.fruit == hidden), "the scene has no eligible query to drop");
    common::write_observation(&sd, "all", &loaded.cloud, &|i| i);
    common::write_observation(&sd, "no-fruit", &common::without(&loaded.cloud, hidden), &|i| i);
    let run = |name: &str| {
        let mut o = sgdor::episode::EpisodeOptions::new(ds.clone(), vec!["nearest".into()]);
        o.observation = Some(name.into());
        o.max_pushes = 1;
        let out = sgdor::episode::run_episodes(&o).unwrap();
        let mut qs: Vec<(u32, usize)> =
            out.episodes.iter().filter(|e| e.ranker == "nearest").map(|e| (e.fruit, e.direction)).collect();
        qs.sort_unstable();
        (qs, out.revealed_at_start)
    };
    let (all, revealed_all) = run("all");
    let (shown, revealed_shown) = run("no-fruit");
    assert!(all.iter().any(|q| q.0 == hidden), "the fruit's queries run when it is seen: {all:?}");
    assert!(!shown.iter().any(|q| q.0 == hidden), "a fruit the observation does not show was queried: {shown:?}");
    let rest: Vec<_> = all.iter().copied().filter(|q| q.0 != hidden).collect();
    assert_eq!(shown, rest, "every other query stays");
    assert!(revealed_shown <= revealed_all);
}
