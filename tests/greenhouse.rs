//! The `greenhouse` preset and the canopy statistics: placement invariants of dense scenes,
//! byte determinism, presets on the command line and in scenarios, and `canopy.csv`.

use sgdor::dataset::Preset;
use sgdor::plant::placement::organs_intersect;
use sgdor::plant::{OrganClass, OrganParams, Scene, generate_scene};
use std::path::Path;
use std::process::Output;

use crate::common::{sgdor, stderr, tree};

fn greenhouse_scenes() -> Vec<Scene> {
    let cfg = Preset::Greenhouse.config().plant;
    [3u64, 40].iter().map(|&s| generate_scene(&cfg, s)).collect()
}

#[test]
fn greenhouse_scenes_keep_the_placement_invariants() {
    let cfg = Preset::Greenhouse.config().plant;
    let training = cfg.stem.training.clone().unwrap();
    let side = cfg.leaf.side_shoot.clone().unwrap();
    for scene in greenhouse_scenes() {
        // Attachments as in the default generator.
        for o in &scene.organs {
            let parent = o.parent.map(|p| &scene.organs[p as usize]);
            match o.class {
                OrganClass::Stem => assert!(parent.is_none()),
                OrganClass::Leaf | OrganClass::Peduncle => {
                    let p = parent.expect("leaf or peduncle without a stem");
                    assert_eq!((p.class, p.plant), (OrganClass::Stem, o.plant));
                }
                OrganClass::Fruit => assert_eq!(parent.map(|p| p.class), Some(OrganClass::Peduncle)),
            }
        }
        // Plants with 2–3 stems from one base; 1 + 1–2 leaves per node at most.
        let stems: Vec<_> = scene.organs_of(OrganClass::Stem).collect();
        let plants = stems.iter().map(|s| s.plant).max().unwrap() + 1;
        for p in 0..plants {
            let own: Vec<_> = stems.iter().filter(|s| s.plant == p).collect();
            assert!(own.len() as u32 <= training.stems_per_plant.max() && !own.is_empty(), "plant {p}");
            assert!(own.iter().all(|s| (s.socket - own[0].socket).length() < 1e-6), "plant {p}: bases differ");
            // Leaning: the tip is off the base by tan(lean) · height, within the configured lean.
            for s in &own {
                let (base, tip) = (s.skeleton[0], *s.skeleton.last().unwrap());
                let h = (tip.z - base.z) as f64;
                let off = ((tip.x - base.x).powi(2) + (tip.y - base.y).powi(2)).sqrt() as f64;
                let curvature = cfg.stem.curvature.max() * h;
                let lo = training.lean_deg.min().to_radians().tan() * h - curvature;
                let hi = training.lean_deg.max().to_radians().tan() * h + curvature;
                assert!(off >= lo - 1e-4 && off <= hi + 1e-4, "stem {}: tip offset {off} outside [{lo}, {hi}]", s.id);
            }
        }
        for s in &stems {
            let OrganParams::Stem { node_heights, .. } = &s.params else { panic!() };
            let leaves = scene.organs.iter().filter(|o| o.parent == Some(s.id) && o.class == OrganClass::Leaf).count();
            let per_node = cfg.leaf.per_node.max() + side.leaves.max();
            assert!(leaves as u32 <= node_heights.len() as u32 * per_node);
            assert!(leaves as u32 > node_heights.len() as u32, "stem {}: side-shoot leaves missing", s.id);
        }
        for o in scene.organs_of(OrganClass::Leaf) {
            let OrganParams::Leaf { shape, petiole_length, .. } = o.params else { panic!() };
            assert_eq!(shape, sgdor::plant::BladeShape::Ovate);
            let most = cfg.leaf.petiole_length.max() + side.stub_length.max();
            assert!(petiole_length >= cfg.leaf.petiole_length.min() - 1e-9 && petiole_length <= most + 1e-9);
        }
        // No two organs of different plants intersect; fruits touch only their own peduncle.
        let bounds: Vec<_> = scene.organs.iter().map(|o| o.mesh.bounds()).collect();
        let mut checked = 0;
        for a in &scene.organs {
            for b in &scene.organs[a.id as usize + 1..] {
                let must = a.plant != b.plant || a.class == OrganClass::Fruit || b.class == OrganClass::Fruit;
                if !must || a.parent == Some(b.id) || b.parent == Some(a.id) {
                    continue;
                }
                let (la, ha) = bounds[a.id as usize];
                let (lb, hb) = bounds[b.id as usize];
                if la.cmpgt(hb).any() || lb.cmpgt(ha).any() {
                    continue;
                }
                checked += 1;
                assert!(
                    !organs_intersect(a.class, &a.mesh, b.class, &b.mesh),
                    "seed {}: organs {} ({:?}) and {} ({:?}) intersect",
                    scene.seed,
                    a.id,
                    a.class,
                    b.id,
                    b.class
                );
            }
        }
        assert!(checked > 100, "the test checked only {checked} pairs");
    }
}

fn generate(out: &Path, threads: &str) -> Output {
    let o = sgdor(&[
        "--threads",
        threads,
        "generate",
        "--preset",
        "greenhouse",
        "--scenes",
        "3",
        "--seed",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    o
}

#[test]
fn the_greenhouse_preset_is_byte_deterministic_across_thread_counts() {
    let t = tempfile::tempdir().unwrap();
    let (a, b) = (t.path().join("a"), t.path().join("b"));
    generate(&a, "1");
    generate(&b, "2");
    let ta = tree(&a);
    assert_eq!(ta.len(), 2 + 3 * 4, "{:?}", ta.iter().map(|x| &x.0).collect::<Vec<_>>());
    assert!(ta == tree(&b), "thread count changed the bytes");
    // The manifest records the resolved preset, and the canopy file has a row per scene + mean.
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("manifest.json")).unwrap()).unwrap();
    assert!(m["config"]["plant"]["stem"]["training"].is_object());
    let canopy = std::fs::read_to_string(a.join("canopy.csv")).unwrap();
    assert_eq!(canopy.lines().count(), 1 + 3 + 1);
    assert!(canopy.lines().last().unwrap().starts_with("mean,"));

    // `summary` prints the canopy figures; with canopy.csv gone it writes the same file again.
    let before = std::fs::read(a.join("canopy.csv")).unwrap();
    std::fs::remove_file(a.join("canopy.csv")).unwrap();
    let o = sgdor(&["summary", a.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("LAI") && text.contains("top cover") && text.contains("occluders"), "{text}");
    assert_eq!(std::fs::read(a.join("canopy.csv")).unwrap(), before);
}

#[test]
fn default_config_prints_each_preset_and_reads_back() {
    for p in Preset::ALL {
        let o = sgdor(&["default-config", "--preset", p.name()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let cfg: sgdor::dataset::GeneratorConfig = toml::from_str(&String::from_utf8_lossy(&o.stdout)).unwrap();
        assert_eq!(cfg, p.config());
    }
}

#[test]
fn bad_presets_are_one_line_errors_and_write_nothing() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    let o = sgdor(&["generate", "--preset", "glasshouse", "--scenes", "1", "--out", out.to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "not one line: {e}");
    assert!(e.contains("--preset") && e.contains("'glasshouse'") && e.contains("greenhouse"), "{e}");
    assert!(!out.exists());
    for args in [&["default-config", "--preset", "x"][..], &["bench", "generate", "--preset", "x"][..]] {
        let o = sgdor(args);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("'x'") && stderr(&o).trim_end().lines().count() == 1, "{}", stderr(&o));
    }
    // A preset key of the wrong type in a config laid over the preset names file and key.
    let cfg = t.path().join("g.toml");
    std::fs::write(&cfg, "[plant.stem.training]\nstems_per_plant = \"two\"\n").unwrap();
    let o = sgdor(&[
        "generate",
        "--preset",
        "greenhouse",
        "--config",
        cfg.to_str().unwrap(),
        "--scenes",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("g.toml") && e.contains("stems_per_plant") && e.trim_end().lines().count() == 1, "{e}");
    assert!(!out.exists());

    // Scenarios: an unknown preset, and a preset that is not a string.
    for (text, needles) in [
        ("preset = \"glasshouse\"\n", &["field `preset`", "`glasshouse`"][..]),
        ("preset = 3\n", &["preset = 3", "string"][..]),
    ] {
        let s = t.path().join("s.toml");
        std::fs::write(&s, format!("name = \"s\"\nseed = 1\nrankers = [\"random\"]\n{text}")).unwrap();
        let sweep_out = t.path().join("sweep");
        let o = sgdor(&["sweep", s.to_str().unwrap(), "--out", sweep_out.to_str().unwrap()]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert_eq!(e.trim_end().lines().count(), 1, "not one line: {e}");
        assert!(e.contains("s.toml"), "{e}");
        for n in needles {
            assert!(e.contains(n), "{e:?} lacks {n:?}");
        }
        assert!(!sweep_out.exists());
    }
}

#[test]
fn a_scenario_preset_is_overridden_key_by_key() {
    let text = "name = \"s\"\nseed = 1\nrankers = [\"random\"]\npreset = \"greenhouse\"\n\
                [plant.row]\nstems_per_row = 2\n[plant.stem.training]\nstems_per_plant = 3\n\
                [sweep]\n\"plant.row.path_width\" = [0.6, 0.8]\n";
    let s = sgdor::sweep::scenario::parse_scenario(text, "s.toml").unwrap();
    let g = Preset::Greenhouse.config().plant;
    assert_eq!(s.plant.row.stems_per_row, sgdor::plant::CountSpan(2, 2));
    assert_eq!(s.plant.row.plant_density, g.row.plant_density);
    assert_eq!(s.plant.stem.training.as_ref().unwrap().stems_per_plant, sgdor::plant::CountSpan(3, 3));
    assert_eq!(s.plant.stem.training.as_ref().unwrap().lean_deg, g.stem.training.as_ref().unwrap().lean_deg);
    assert_eq!(s.plant.leaf, g.leaf);
    let cells = sgdor::sweep::cells::expand_cells(&s).unwrap();
    assert_eq!(cells.len(), 2);
    assert_eq!(cells[1].scenario.plant.row.path_width, Some(sgdor::plant::Span(0.8, 0.8)));
    assert_eq!(cells[1].scenario.plant.leaf, g.leaf);
    // Without a preset the same overrides start from the defaults.
    let plain = sgdor::sweep::scenario::parse_scenario(&text.replace("preset = \"greenhouse\"\n", ""), "s.toml");
    assert_ne!(plain.unwrap().plant.leaf, g.leaf);
}

#[test]
fn shipped_scenarios_load_and_the_benchmarks_use_the_greenhouse_preset() {
    let mut names = Vec::new();
    for e in std::fs::read_dir("scenarios").unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let s = sgdor::sweep::load_scenario(&p).unwrap_or_else(|e| panic!("{}: {e:#}", p.display()));
            if ["push-distance", "crowding"].contains(&s.name.as_str()) {
                assert_eq!(s.preset.as_deref(), Some("greenhouse"), "{}", p.display());
                assert!(s.plant.stem.training.is_some() && s.plant.leaf.side_shoot.is_some());
            }
            names.push(s.name);
        }
    }
    assert!(names.contains(&"push-distance".to_string()) && names.contains(&"crowding".to_string()));
}
