//! The push benchmark on observations (`--observation`): pushes are planned on the observed
//! points, a leaf the cameras did not see is not pushed, a copy of the complete cloud plans as
//! the complete scene does, and an unknown observation is a one-line error.

use parry3d::math::Vec3;
use sgdor::dataset::{load_scene, scene_dir_name};
use sgdor::sim::trials::{PushOptions, prepare, run_model, trials_csv};
use sgdor::sim::{PhysicsModel, PushPlan};
use std::collections::BTreeMap;

use crate::common::{dataset, sgdor, stderr, without, write_observation};

type Plans = BTreeMap<(u32, u32, usize, u32), PushPlan>;

fn options(ds: &std::path::Path, observation: Option<&str>) -> PushOptions {
    let mut o = PushOptions::new(ds.to_path_buf(), vec!["oracle-exclusive".into(), "silhouette".into()]);
    o.queries_per_scene = Some(4);
    o.observation = observation.map(str::to_string);
    o
}

fn plans(o: &PushOptions) -> Plans {
    let p = prepare(o, &[PhysicsModel::default()]).unwrap();
    p.plans().map(|(s, f, k, l, plan)| ((s, f, k, l), *plan)).collect()
}

#[test]
fn a_copy_of_the_complete_cloud_plans_the_pushes_of_the_complete_scene() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 2, 11);
    for i in 0..2 {
        let sd = ds.join("scenes").join(scene_dir_name(i));
        write_observation(&sd, "copy", &load_scene(&sd).unwrap().cloud, &|i| i);
    }
    let complete = plans(&options(&ds, None));
    let copy = plans(&options(&ds, Some("copy")));
    assert!(complete.len() >= 4, "{} pushes", complete.len());
    // The same candidates are pushed: the copy's view is the labels' z-buffer of the labelled
    // cloud, the complete scene's that of the settled one (0.03 mm apart).
    let keys = |p: &Plans| p.keys().copied().collect::<Vec<_>>();
    assert_eq!(keys(&copy), keys(&complete));
    for (key, a) in &complete {
        let b = &copy[key];
        // Measured on these scenes: targets within 0.35 mm, sweeps within 0.03, the observed
        // socket (nearest approach of leaf and stem points) within 2.7 mm of the true one.
        assert!((a.target - b.target).length() < 0.001, "{key:?}: target {:?} vs {:?}", a.target, b.target);
        assert!((a.sweep - b.sweep).length() < 0.05, "{key:?}: sweep {:?} vs {:?}", a.sweep, b.sweep);
        assert!(
            (a.pivot.unwrap() - b.pivot.unwrap()).length() < 0.005,
            "{key:?}: pivot {:?} vs {:?}",
            a.pivot,
            b.pivot
        );
        assert_eq!(a.d, b.d);
    }
}

#[test]
fn a_leaf_the_cameras_did_not_see_is_ranked_last_and_not_pushed() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 12);
    let sd = ds.join("scenes").join(scene_dir_name(0));
    let loaded = load_scene(&sd).unwrap();
    let complete = options(&ds, None);
    let pushed = plans(&complete);
    // The leaf pushed in the most queries, hidden from the observation.
    let mut count: BTreeMap<u32, usize> = BTreeMap::new();
    for k in pushed.keys() {
        *count.entry(k.3).or_default() += 1;
    }
    let (&leaf, _) = count.iter().max_by_key(|(l, n)| (**n, std::cmp::Reverse(**l))).unwrap();
    write_observation(&sd, "hidden", &without(&loaded.cloud, leaf), &|i| i);
    let o = options(&ds, Some("hidden"));
    let hidden = plans(&o);
    assert!(!hidden.is_empty());
    assert!(hidden.keys().all(|k| k.3 != leaf), "leaf {leaf} was pushed although unseen");
    // Every other push is still planned (the copy test bounds how the plans move).
    let others = |p: &Plans| p.keys().filter(|k| k.3 != leaf).count();
    assert_eq!(others(&hidden), others(&pushed));
    let out = run_model(&o, &prepare(&o, &[PhysicsModel::default()]).unwrap(), PhysicsModel::default()).unwrap();
    for q in out.queries.iter().filter(|q| q.ranker == "silhouette") {
        assert!(q.picks.iter().take(q.picks.len().saturating_sub(1)).all(|&l| l != leaf), "{q:?}");
    }
    // The full oracle is not held to the cloud: it still names the leaf first where it hides
    // most, and gains nothing there (the leaf cannot be planned, so it is not pushed).
    let mut checked = 0;
    for q in out.queries.iter().filter(|q| q.ranker == "oracle-exclusive" && q.picks.first() == Some(&leaf)) {
        assert_eq!((q.gain[0], q.best[0]), (Some(0.0), 0.0), "{q:?}");
        checked += 1;
    }
    assert!(checked > 0, "no query where the oracle picks leaf {leaf} first");
    let a = trials_csv(&out.trials).unwrap();
    let b = trials_csv(
        &run_model(&o, &prepare(&o, &[PhysicsModel::default()]).unwrap(), PhysicsModel::default()).unwrap().trials,
    )
    .unwrap();
    assert_eq!(a, b, "two runs, identical bytes");
}

#[test]
fn the_contact_is_planned_on_the_observed_part_of_the_leaf() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 12);
    let sd = ds.join("scenes").join(scene_dir_name(0));
    let loaded = load_scene(&sd).unwrap();
    let pushed = plans(&options(&ds, None));
    let (&(_, _, _, leaf), full) = pushed.iter().next().unwrap();
    // Keep only the leaf's points farther than 4 cm from its socket: the petiole base, where it
    // joins the stem, is not observed.
    let socket = loaded.scene.organs[leaf as usize].socket;
    let c = &loaded.cloud;
    let mut cloud = sgdor::cloud::PointCloud::default();
    for i in 0..c.len() {
        if c.instance[i] != leaf || (Vec3::from_array(c.points[i]) - socket).length() > 0.04 {
            cloud.points.push(c.points[i]);
            cloud.instance.push(c.instance[i]);
            cloud.class.push(c.class[i]);
            cloud.shoot.push(c.shoot[i]);
        }
    }
    write_observation(&sd, "tip", &cloud, &|i| i);
    let tip = plans(&options(&ds, Some("tip")));
    let on_tip: Vec<_> = tip.iter().filter(|(k, _)| k.3 == leaf).collect();
    assert!(!on_tip.is_empty(), "leaf {leaf} is still seen, so still pushed");
    for (key, p) in on_tip {
        // The target is an observed point of the leaf, and the socket is unknown: the hold
        // moves straight (no pivot), where the complete scene turns about it.
        assert!((p.target - socket).length() > 0.04, "{key:?}: target {:?}", p.target);
        let observed =
            cloud.points.iter().zip(&cloud.instance).any(|(q, &i)| i == leaf && Vec3::from_array(*q) == p.target);
        assert!(observed, "{key:?}: the target is not an observed point");
        assert_eq!(p.pivot, None, "{key:?}");
    }
    assert_eq!(full.pivot, Some(socket));
}

#[test]
fn an_unknown_observation_is_one_line_and_writes_nothing() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 3);
    let out = t.path().join("out");
    let o = sgdor(&[
        "push",
        ds.to_str().unwrap(),
        "--ranker",
        "silhouette",
        "--observation",
        "nosuch",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(e.contains("nosuch") && e.contains("00000"), "{e}");
    assert!(!out.exists());
}

#[test]
fn queries_of_pushes_the_complete_scene_on_the_queries_of_an_observation() {
    let t = tempfile::tempdir().unwrap();
    let ds = dataset(t.path(), 1, 12);
    let sd = ds.join("scenes").join(scene_dir_name(0));
    let loaded = load_scene(&sd).unwrap();
    let queried = |o: &PushOptions| -> Vec<(u32, u32, usize)> {
        let out = run_model(o, &prepare(o, &[PhysicsModel::default()]).unwrap(), PhysicsModel::default()).unwrap();
        let mut q: Vec<_> =
            out.queries.iter().filter(|q| q.ranker == "silhouette").map(|q| (q.scene, q.fruit, q.direction)).collect();
        q.sort_unstable();
        q
    };
    let all = options(&ds, None);
    let complete = queried(&all);
    // The observation misses the fruit of the first query.
    let fruit = complete[0].1;
    write_observation(&sd, "nofruit", &without(&loaded.cloud, fruit), &|i| i);
    let mut seen = all.clone();
    seen.observation = Some("nofruit".into());
    let mut same = all.clone();
    same.queries_of = Some("nofruit".into());
    let (on_seen, on_same) = (queried(&seen), queried(&same));
    assert!(!on_seen.is_empty());
    assert!(on_seen.iter().all(|q| q.1 != fruit), "{on_seen:?}");
    assert_eq!(on_same, on_seen, "the complete scene pushed on the observation's queries");
}
