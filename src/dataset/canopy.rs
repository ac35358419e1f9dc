//! Canopy statistics: how dense a dataset's foliage is, and how much of it stands in front of the
//! fruits. `canopy.csv` holds one row per scene and a final `mean` row; `sgdor generate` writes it
//! after the scenes, and `sgdor summary` writes it when it is missing (a dataset made by an
//! older version). Definitions: `docs/design.md ("Canopies")`.
//!
//! * `lai`: one-sided blade area of all leaves (petioles excluded) / footprint area
//!   ([`crate::plant::layout`]: Σ row length × row pitch).
//! * `top_cover`: fraction of the footprint's pixels (voxel size, orthographic from +z, pixel
//!   centres) whose vertical ray hits a leaf ([`crate::occlusion::cover`]).
//! * `leaves_per_stem`: leaves / stems.
//! * `union_max`, `union_mean`: per fruit, the largest and the mean z-buffer union U over the 18
//!   directions, averaged over the scene's fruits.
//! * Push queries: fruit-directions with U ≥ [`PUSH_MIN_UNION`] (the push benchmark's default
//!   eligibility). `push_union`: their mean U. `occluders_N`: share of them with exactly N
//!   candidate leaves of (eps-gated) potential > 0, N = 0…5, and `occluders_6_plus` with six or
//!   more; `occluders_2_plus`: share with at least two (something to rank).
//!
//! The `mean` row: scene-level figures (`lai` … `fruits`) are means over scenes; `union_max` and
//! `union_mean` are means over all fruits of the dataset; `push_queries` is the mean per scene;
//! `push_union` and the shares pool all push queries of the dataset. Union figures are empty
//! for a dataset without z-buffer labels, query figures where there is no push query.

use super::manifest::read_manifest;
use super::scene_file::{load_scene, read_labels, scene_dir_name};
use crate::occlusion::cover::{TopCover, top_cover};
use crate::occlusion::{K, LabelVariant, SceneLabels};
use crate::plant::mesh::{PART_BLADE_INNER, PART_BLADE_OUTER};
use crate::plant::{Layout, OrganClass, Scene, scene_layout};
use crate::util::write_atomic;
use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// File name of the canopy statistics in a dataset folder.
pub const CANOPY_CSV: &str = "canopy.csv";
/// Fruit-directions with at least this z-buffer union are push queries.
pub const PUSH_MIN_UNION: f32 = 0.3;
/// Occluder-count bins: 0, 1, …, 5 and ≥ 6.
pub const OCCLUDER_BINS: usize = 7;

/// Label-derived sums of one scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LabelSums {
    /// Fruits with labels.
    pub fruits: u32,
    /// Σ over fruits of max_k U.
    pub union_max: f64,
    /// Σ over fruits of mean_k U.
    pub union_mean: f64,
    /// Push queries.
    pub queries: u32,
    /// Σ of U over push queries.
    pub query_union: f64,
    /// Push queries per occluder-count bin.
    pub occluders: [u32; OCCLUDER_BINS],
}

/// Canopy figures of one scene, as sums and counts so that a dataset can pool them.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneCanopy {
    /// Scene index.
    pub index: u32,
    /// One-sided blade area of all leaves, m².
    pub blade_area: f64,
    /// Footprint area, m².
    pub footprint_area: f64,
    /// Top-view pixels of the footprint, and those a leaf covers.
    pub cover: TopCover,
    /// Stems.
    pub stems: u32,
    /// Leaves.
    pub leaves: u32,
    /// Fruits.
    pub fruits: u32,
    /// From the z-buffer labels, when the scene has them.
    pub labels: Option<LabelSums>,
}

/// Sums the label figures of a scene.
pub fn label_sums(labels: &SceneLabels) -> LabelSums {
    let mut s = LabelSums::default();
    for f in &labels.fruits {
        s.fruits += 1;
        s.union_max += f.union.iter().fold(0.0f32, |m, &u| m.max(u)) as f64;
        s.union_mean += f.union.iter().map(|&u| u as f64).sum::<f64>() / K as f64;
        for k in 0..K {
            if f.union[k] < PUSH_MIN_UNION {
                continue;
            }
            s.queries += 1;
            s.query_union += f.union[k] as f64;
            let n = f.candidates.iter().filter(|c| c.potential[k] > 0.0).count();
            s.occluders[n.min(OCCLUDER_BINS - 1)] += 1;
        }
    }
    s
}

/// The canopy figures of a scene with its layout and (optional) z-buffer labels; the top view
/// has pixel size `pixel` (the cloud's voxel size).
pub fn scene_canopy(
    index: u32,
    scene: &Scene,
    layout: &Layout,
    labels: Option<&SceneLabels>,
    pixel: f32,
) -> Result<SceneCanopy> {
    let leaves: Vec<u32> = scene.organs_of(OrganClass::Leaf).map(|o| o.id).collect();
    let blade_area: f64 = scene
        .organs_of(OrganClass::Leaf)
        .map(|o| {
            let m = &o.mesh;
            (0..m.faces.len())
                .filter(|&f| matches!(m.parts.get(f), Some(&PART_BLADE_INNER | &PART_BLADE_OUTER)))
                .map(|f| m.face_area(f) as f64)
                .sum::<f64>()
        })
        .sum();
    let rects: Vec<[f64; 4]> = layout.rows.iter().map(|r| [r.x[0], r.x[1], r.y[0], r.y[1]]).collect();
    let cover = top_cover(scene, &leaves, &rects, pixel)?;
    Ok(SceneCanopy {
        index,
        blade_area,
        footprint_area: layout.footprint_area(),
        cover,
        stems: scene.organs_of(OrganClass::Stem).count() as u32,
        leaves: leaves.len() as u32,
        fruits: scene.organs_of(OrganClass::Fruit).count() as u32,
        labels: labels.map(label_sums),
    })
}

/// One row of `canopy.csv` (a scene, or the dataset's `mean`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CanopyRow {
    /// Scene folder name (`00012`), or `mean`.
    pub scene: String,
    /// Leaf area index: one-sided blade area / footprint area.
    pub lai: f64,
    /// Share of footprint pixels a leaf covers seen from above.
    pub top_cover: f64,
    /// Footprint area, m².
    pub footprint_m2: f64,
    /// Stems.
    pub stems: f64,
    /// Leaves.
    pub leaves: f64,
    /// Leaves per stem.
    pub leaves_per_stem: Option<f64>,
    /// Fruits.
    pub fruits: f64,
    /// Mean over fruits of the largest union over the 18 directions.
    pub union_max: Option<f64>,
    /// Mean over fruits of the mean union over the 18 directions.
    pub union_mean: Option<f64>,
    /// Push queries (U ≥ 0.3).
    pub push_queries: Option<f64>,
    /// Mean union over push queries.
    pub push_union: Option<f64>,
    /// Share of push queries with no candidate leaf of potential > 0.
    pub occluders_0: Option<f64>,
    /// … with exactly one.
    pub occluders_1: Option<f64>,
    /// … with exactly two.
    pub occluders_2: Option<f64>,
    /// … with exactly three.
    pub occluders_3: Option<f64>,
    /// … with exactly four.
    pub occluders_4: Option<f64>,
    /// … with exactly five.
    pub occluders_5: Option<f64>,
    /// … with six or more.
    pub occluders_6_plus: Option<f64>,
    /// … with at least two.
    pub occluders_2_plus: Option<f64>,
}

/// Rounds to 6 decimals, so the file carries stable, short numbers.
fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

fn ratio(n: f64, d: f64) -> Option<f64> {
    (d > 0.0).then(|| r6(n / d))
}

/// Query figures from pooled sums: (push_union, shares per bin, share with ≥ 2).
fn query_figures(l: &LabelSums) -> (Option<f64>, [Option<f64>; OCCLUDER_BINS], Option<f64>) {
    let q = l.queries as f64;
    let shares = std::array::from_fn(|i| ratio(l.occluders[i] as f64, q));
    let multi: u32 = l.occluders[2..].iter().sum();
    (ratio(l.query_union, q), shares, ratio(multi as f64, q))
}

fn row(
    scene: String,
    [lai, top_cover, footprint, stems, leaves, fruits]: [f64; 6],
    union: Option<(f64, f64)>,
    push_queries: Option<f64>,
    labels: Option<&LabelSums>,
) -> CanopyRow {
    let (push_union, shares, multi) = match labels {
        Some(l) => query_figures(l),
        None => (None, [None; OCCLUDER_BINS], None),
    };
    CanopyRow {
        scene,
        lai: r6(lai),
        top_cover: r6(top_cover),
        footprint_m2: r6(footprint),
        stems: r6(stems),
        leaves: r6(leaves),
        leaves_per_stem: ratio(leaves, stems),
        fruits: r6(fruits),
        union_max: union.map(|u| r6(u.0)),
        union_mean: union.map(|u| r6(u.1)),
        push_queries: push_queries.map(r6),
        push_union,
        occluders_0: shares[0],
        occluders_1: shares[1],
        occluders_2: shares[2],
        occluders_3: shares[3],
        occluders_4: shares[4],
        occluders_5: shares[5],
        occluders_6_plus: shares[6],
        occluders_2_plus: multi,
    }
}

fn union_means(l: &LabelSums) -> Option<(f64, f64)> {
    (l.fruits > 0).then(|| (l.union_max / l.fruits as f64, l.union_mean / l.fruits as f64))
}

/// The rows of `canopy.csv`: one per scene (in the given order) and the `mean` row.
pub fn canopy_rows(scenes: &[SceneCanopy]) -> Vec<CanopyRow> {
    let lai = |s: &SceneCanopy| if s.footprint_area > 0.0 { s.blade_area / s.footprint_area } else { 0.0 };
    let mut rows: Vec<CanopyRow> = scenes
        .iter()
        .map(|s| {
            row(
                scene_dir_name(s.index),
                [lai(s), s.cover.fraction(), s.footprint_area, s.stems as f64, s.leaves as f64, s.fruits as f64],
                s.labels.as_ref().and_then(union_means),
                s.labels.as_ref().map(|l| l.queries as f64),
                s.labels.as_ref(),
            )
        })
        .collect();
    let n = scenes.len().max(1) as f64;
    let mean = |f: &dyn Fn(&SceneCanopy) -> f64| scenes.iter().map(f).sum::<f64>() / n;
    // Label figures pool only when every scene has labels.
    let pooled = scenes.iter().try_fold(LabelSums::default(), |mut acc, s| {
        let l = s.labels.as_ref()?;
        acc.fruits += l.fruits;
        acc.union_max += l.union_max;
        acc.union_mean += l.union_mean;
        acc.queries += l.queries;
        acc.query_union += l.query_union;
        for (a, b) in acc.occluders.iter_mut().zip(&l.occluders) {
            *a += b;
        }
        Some(acc)
    });
    rows.push(row(
        "mean".into(),
        [
            mean(&lai),
            mean(&|s| s.cover.fraction()),
            mean(&|s| s.footprint_area),
            mean(&|s| s.stems as f64),
            mean(&|s| s.leaves as f64),
            mean(&|s| s.fruits as f64),
        ],
        pooled.as_ref().and_then(union_means),
        pooled.as_ref().map(|l| l.queries as f64 / n),
        pooled.as_ref(),
    ));
    rows
}

/// `canopy.csv` bytes.
pub fn canopy_csv(rows: &[CanopyRow]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))
}

/// Reads `canopy.csv`.
pub fn read_canopy_csv(path: &Path) -> Result<Vec<CanopyRow>> {
    let mut r = csv::Reader::from_path(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut rows = Vec::new();
    for (i, rec) in r.deserialize().enumerate() {
        rows.push(rec.map_err(|e| anyhow::anyhow!("{}: row {}: {e}", path.display(), i + 1))?);
    }
    Ok(rows)
}

/// Computes the canopy figures of every scene of the dataset at `dir` from its files.
pub fn dataset_canopy(dir: &Path) -> Result<Vec<SceneCanopy>> {
    let m = read_manifest(dir)?;
    (0..m.scenes).into_par_iter().map(|i| scene_canopy_on_disk(dir, &m, i)).collect()
}

/// The canopy figures of scene `index` of the dataset at `dir` (manifest `m`), from its files.
pub fn scene_canopy_on_disk(dir: &Path, m: &super::Manifest, index: u32) -> Result<SceneCanopy> {
    let sdir = dir.join("scenes").join(scene_dir_name(index));
    let loaded = load_scene(&sdir)?;
    let layout = scene_layout(&m.config.plant, m.scene_seed(index));
    let labels = match &loaded.file.labels {
        Some(l) => Some(l.clone()),
        None if sdir.join(LabelVariant::Zbuf.file_name()).is_file() => {
            Some(read_labels(&sdir, &loaded.file, LabelVariant::Zbuf)?)
        }
        None => None,
    };
    scene_canopy(index, &loaded.scene, &layout, labels.as_ref(), m.config.cloud.voxel_size as f32)
        .with_context(|| format!("{}: canopy statistics", sdir.display()))
}

/// Writes `DIR/canopy.csv` for `scenes` (all of the dataset's, in index order).
pub fn write_canopy_csv(dir: &Path, scenes: &[SceneCanopy]) -> Result<Vec<CanopyRow>> {
    let rows = canopy_rows(scenes);
    write_atomic(&dir.join(CANOPY_CSV), &canopy_csv(&rows)?)?;
    Ok(rows)
}

/// The dataset's canopy rows: `DIR/canopy.csv` when it holds a row per scene and the mean row,
/// else computed from the scene files and written there.
pub fn dataset_canopy_rows(dir: &Path) -> Result<Vec<CanopyRow>> {
    let m = read_manifest(dir)?;
    let path = dir.join(CANOPY_CSV);
    if path.is_file() {
        let rows = read_canopy_csv(&path)?;
        if rows.len() == m.scenes as usize + 1 && rows.last().is_some_and(|r| r.scene == "mean") {
            return Ok(rows);
        }
    }
    write_canopy_csv(dir, &dataset_canopy(dir)?)
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map(|v| format!("{v:.digits$}")).unwrap_or_else(|| "-".into())
}

fn pct(x: Option<f64>) -> String {
    x.map(|v| format!("{:.0}%", 100.0 * v)).unwrap_or_else(|| "-".into())
}

/// The `mean` row as a few terminal lines.
pub fn canopy_table(mean: &CanopyRow) -> String {
    let mut out = format!(
        "canopy: LAI {:.2}, top cover {:.3}, footprint {:.2} m², {:.1} stems, {} leaves per stem, {:.1} fruits per scene\n",
        mean.lai,
        mean.top_cover,
        mean.footprint_m2,
        mean.stems,
        opt(mean.leaves_per_stem, 1),
        mean.fruits
    );
    out += &format!(
        "union over 18 directions per fruit: max {}, mean {}; push queries (U ≥ {PUSH_MIN_UNION}): {} per scene, mean U {}\n",
        opt(mean.union_max, 3),
        opt(mean.union_mean, 3),
        opt(mean.push_queries, 1),
        opt(mean.push_union, 3)
    );
    out += &format!(
        "occluders (potential > 0) per push query: 0 {}, 1 {}, 2 {}, 3 {}, 4 {}, 5 {}, ≥6 {}; ≥2 {}\n",
        pct(mean.occluders_0),
        pct(mean.occluders_1),
        pct(mean.occluders_2),
        pct(mean.occluders_3),
        pct(mean.occluders_4),
        pct(mean.occluders_5),
        pct(mean.occluders_6_plus),
        pct(mean.occluders_2_plus)
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::occlusion::{FruitFrame, FruitLabels, LeafLabels};
    use crate::plant::mesh::{OrganMesh, PART_PETIOLE};
    use crate::plant::{Organ, OrganParams, PlacementStats, RowFootprint};
    use parry3d::math::Vec3;

    /// A flat horizontal rectangle `[x0, x1] × [y0, y1]` at height `z`, two triangles of `part`.
    fn rect(x0: f32, x1: f32, y0: f32, y1: f32, z: f32, part: u8) -> OrganMesh {
        OrganMesh {
            vertices: vec![Vec3::new(x0, y0, z), Vec3::new(x1, y0, z), Vec3::new(x1, y1, z), Vec3::new(x0, y1, z)],
            faces: vec![[0, 1, 2], [0, 2, 3]],
            parts: vec![part; 2],
        }
    }

    fn leaf(id: u32, mesh: OrganMesh) -> Organ {
        Organ {
            id,
            class: OrganClass::Leaf,
            plant: 0,
            parent: None,
            socket: Vec3::ZERO,
            skeleton: vec![Vec3::ZERO, Vec3::Z],
            params: OrganParams::Leaf {
                shape: crate::plant::BladeShape::Ovate,
                blade_length: 0.2,
                blade_width: 0.1,
                petiole_length: 0.0,
                petiole_radius: 0.001,
                azimuth_deg: 0.0,
                elevation_deg: 0.0,
                midrib_curvature_deg: 0.0,
                droop_deg: 0.0,
                twist_deg: 0.0,
                cupping: 0.0,
            },
            mesh,
        }
    }

    fn layout(x: [f64; 2], y: [f64; 2]) -> Layout {
        Layout { plants: Vec::new(), rows: vec![RowFootprint { x, y }] }
    }

    /// One flat 0.2 m × 0.1 m blade over a 0.6 m × 0.4 m footprint, its edges between pixel
    /// centres: LAI = cover = 0.02 / 0.24 = 1/12 exactly (1,250 of 15,000 pixels at 4 mm).
    #[test]
    fn one_flat_leaf_gives_the_exact_lai_and_cover() {
        let fp = layout([-0.2, 0.4], [-0.1, 0.3]);
        let scene =
            Scene { seed: 0, organs: vec![leaf(0, rect(0.0, 0.2, 0.0, 0.1, 0.5, 1))], stats: Default::default() };
        let c = scene_canopy(0, &scene, &fp, None, 0.004).unwrap();
        assert!((c.blade_area - 0.02).abs() < 1e-7, "{}", c.blade_area);
        assert!((c.footprint_area - 0.24).abs() < 1e-12);
        assert_eq!(c.cover, TopCover { pixels: 15_000, covered: 1_250 });
        let rows = canopy_rows(&[c]);
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].lai, rows[0].top_cover), (0.083333, 0.083333));
        assert_eq!(rows[1].scene, "mean");
        assert_eq!(rows[1].lai, 0.083333);
        assert_eq!((rows[0].union_max, rows[0].push_union, rows[0].leaves_per_stem), (None, None, None));

        // A second blade straight above doubles the LAI, not the cover; a petiole-only leaf adds
        // cover but no blade area; a blade half outside the footprint adds all its area to the
        // LAI and only its inside half to the cover.
        let organs = vec![
            leaf(0, rect(0.0, 0.2, 0.0, 0.1, 0.5, 1)),
            leaf(1, rect(0.0, 0.2, 0.0, 0.1, 0.7, 2)),
            leaf(2, rect(-0.2, -0.1, 0.2, 0.3, 0.6, PART_PETIOLE)),
            leaf(3, rect(0.3, 0.5, 0.2, 0.3, 0.6, 1)),
        ];
        let scene = Scene { seed: 0, organs, stats: PlacementStats::default() };
        let c = scene_canopy(0, &scene, &fp, None, 0.004).unwrap();
        assert!((c.blade_area - 0.06).abs() < 1e-7, "{}", c.blade_area);
        // 1,250 + 25 × 25 (petiole leaf) + 25 × 25 (the inside half of the last blade).
        assert_eq!(c.cover.covered, 1_250 + 625 + 625);
        assert_eq!(c.leaves, 4);
    }

    fn fruit(union: [f32; K], potentials: &[[f32; K]]) -> FruitLabels {
        FruitLabels {
            fruit: 9,
            frame: FruitFrame { origin: [0.0; 3], x: [1.0, 0.0, 0.0], y: [0.0, 1.0, 0.0], z: [0.0, 0.0, 1.0] },
            silhouette_px: [100; K],
            union,
            union_all: union,
            dominant: [None; K],
            candidates: potentials
                .iter()
                .enumerate()
                .map(|(i, p)| LeafLabels { leaf: i as u32, potential: *p, exclusive: [0.0; K], mass: *p, gain: None })
                .collect(),
            push_union: None,
        }
    }

    #[test]
    fn push_queries_bin_their_occluders() {
        // Direction 0: U 0.5, leaves with potential > 0: 3 → bin 3. Direction 1: U 0.3 (a push
        // query) with none → bin 0. Direction 2: U 0.29, not a query. All others U 0.
        let mut union = [0.0; K];
        (union[0], union[1], union[2]) = (0.5, 0.3, 0.29);
        let mut p = [[0.0f32; K]; 4];
        for leaf in p.iter_mut().take(3) {
            leaf[0] = 0.1;
        }
        p[3][2] = 0.2;
        let labels = SceneLabels {
            variant: LabelVariant::Zbuf,
            voxel_size: 0.004,
            eps_pot: 0.02,
            fruits: vec![fruit(union, &p)],
            push: None,
        };
        let s = label_sums(&labels);
        assert_eq!((s.fruits, s.queries), (1, 2));
        assert_eq!(s.occluders, [1, 0, 0, 1, 0, 0, 0]);
        assert!((s.union_max - 0.5).abs() < 1e-6 && (s.union_mean - 1.09 / K as f64).abs() < 1e-6);
        assert!((s.query_union - 0.8).abs() < 1e-6);
        let (push_union, shares, multi) = query_figures(&s);
        assert_eq!((push_union, shares[0], shares[3], multi), (Some(0.4), Some(0.5), Some(0.5), Some(0.5)));
    }

    #[test]
    fn the_csv_reads_back_equal() {
        let fp = layout([0.0, 1.0], [0.0, 1.0]);
        let scene =
            Scene { seed: 0, organs: vec![leaf(0, rect(0.0, 0.5, 0.0, 0.5, 0.5, 1))], stats: Default::default() };
        let rows = canopy_rows(&[scene_canopy(3, &scene, &fp, None, 0.004).unwrap()]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(CANOPY_CSV);
        std::fs::write(&path, canopy_csv(&rows).unwrap()).unwrap();
        assert_eq!(read_canopy_csv(&path).unwrap(), rows);
        assert_eq!(rows[0].scene, "00003");
    }
}
