//! One scene folder: `scene.json` (organs, attachments, stats), `cloud.ply`, `meshes.ply`.

use crate::cloud::PointCloud;
use crate::cloud::ply::{self, SceneMeshes};
use crate::occlusion::{LabelVariant, SceneLabels};
use crate::plant::organ::Organ;
use crate::plant::scene::{Attachment, PlacementStats};
use crate::plant::{OrganClass, OrganMesh, OrganParams, Scene};
use anyhow::{Context, Result, bail};
use parry3d::math::Vec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Format tag of `scene.json` files written by this version.
pub const SCENE_FORMAT: &str = "sgdor-scene/1";

/// Folder name of scene `index` under `DIR/scenes/`.
pub fn scene_dir_name(index: u32) -> String {
    format!("{index:05}")
}

/// One organ's record in `scene.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrganRecord {
    /// Instance id (matches `instance` in both PLY files).
    pub id: u32,
    /// Class name.
    pub class: OrganClass,
    /// Class id (0 stem, 1 leaf, 2 peduncle, 3 fruit).
    pub class_id: u8,
    /// Plant (stem) index.
    pub plant: u32,
    /// Parent organ id; null for stems.
    pub parent: Option<u32>,
    /// Attachment point on the parent (stems: base on the ground), metres.
    pub socket: [f32; 3],
    /// Area-weighted centroid of the complete mesh, metres.
    pub centroid: [f32; 3],
    /// Axis-aligned extent (max − min) of the complete mesh, metres.
    pub extent: [f32; 3],
    /// Axis-aligned bounds of the complete mesh: minimum corner.
    pub bbox_min: [f32; 3],
    /// Axis-aligned bounds: maximum corner.
    pub bbox_max: [f32; 3],
    /// Organ axis polyline (see `plant::Organ::skeleton`).
    pub skeleton: Vec<[f32; 3]>,
    /// Points of this organ in `cloud.ply`.
    pub points: u32,
    /// Generator parameters.
    pub params: OrganParams,
}

/// Scene-level statistics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneStats {
    /// Placement counts (accepted, rejected attempts, dropped) per class.
    pub placement: PlacementStats,
    /// Points in `cloud.ply`.
    pub points: u32,
    /// Triangles in `meshes.ply`.
    pub triangles: u32,
}

/// Contents of `scene.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Format tag, [`SCENE_FORMAT`].
    pub format: String,
    /// Scene index in its dataset.
    pub index: u32,
    /// Scene seed.
    pub seed: u64,
    /// Voxel size of `cloud.ply`, metres.
    pub voxel_size: f64,
    /// Organs in id order.
    pub organs: Vec<OrganRecord>,
    /// Ground-truth attachment edges.
    pub attachments: Vec<Attachment>,
    /// Statistics.
    pub stats: SceneStats,
    /// Voxel z-buffer occlusion labels (absent when generated with `--no-labels`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<SceneLabels>,
}

fn arr(v: Vec3) -> [f32; 3] {
    v.to_array()
}

impl SceneFile {
    /// Builds the record of a generated scene and its cloud.
    pub fn new(index: u32, scene: &Scene, cloud: &PointCloud, voxel_size: f64) -> Self {
        let mut counts = vec![0u32; scene.organs.len()];
        for &i in &cloud.instance {
            if let Some(c) = counts.get_mut(i as usize) {
                *c += 1;
            }
        }
        let organs = scene
            .organs
            .iter()
            .map(|o| {
                let (lo, hi) = o.mesh.bounds();
                OrganRecord {
                    id: o.id,
                    class: o.class,
                    class_id: o.class.id(),
                    plant: o.plant,
                    parent: o.parent,
                    socket: arr(o.socket),
                    centroid: arr(o.centroid()),
                    extent: arr(hi - lo),
                    bbox_min: arr(lo),
                    bbox_max: arr(hi),
                    skeleton: o.skeleton.iter().map(|p| arr(*p)).collect(),
                    points: counts[o.id as usize],
                    params: o.params.clone(),
                }
            })
            .collect();
        SceneFile {
            format: SCENE_FORMAT.to_string(),
            index,
            seed: scene.seed,
            voxel_size,
            organs,
            attachments: scene.attachments(),
            stats: SceneStats {
                placement: scene.stats,
                points: cloud.len() as u32,
                triangles: scene.organs.iter().map(|o| o.mesh.faces.len() as u32).sum(),
            },
            labels: None,
        }
    }
}

/// Refuses a point that is not finite or lies beyond [`ply::MAX_COORDINATE`].
fn check_point(p: &[f32; 3], field: &str) -> Result<(), String> {
    match p.iter().find(|c| !(c.is_finite() && c.abs() <= ply::MAX_COORDINATE)) {
        Some(c) => Err(format!("field `{field}`: {c} is not a finite coordinate within ±{} m", ply::MAX_COORDINATE)),
        None => Ok(()),
    }
}

impl SceneFile {
    /// Checks what the rest of sgdor relies on: organ ids equal to their index, class ids
    /// matching the class, finite coordinates within ±[`ply::MAX_COORDINATE`], bounds that are
    /// ordered, parents that exist and form no cycle (stems have none, every other organ one),
    /// attachments exactly those the parents imply, point counts that add up, a voxel size in
    /// the generator's range, and labels (when present) that pass [`SceneLabels::validate`]
    /// and name fruits and candidate leaves of this scene. The error names the field, as
    /// `organs[3].parent`.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.organs.len();
        if n > crate::limits::MAX_INSTANCES {
            return Err(format!(
                "field `organs`: {n} organs, beyond the {} a scene may have",
                crate::limits::MAX_INSTANCES
            ));
        }
        let cloud = crate::cloud::CloudConfig { voxel_size: self.voxel_size, ..Default::default() };
        cloud.validate().map_err(|e| e.replace("cloud.voxel_size", "voxel_size"))?;
        for (k, o) in self.organs.iter().enumerate() {
            let at = |f: &str| format!("organs[{k}].{f}");
            if o.id as usize != k {
                return Err(format!("field `{}`: expected {k}, found {}", at("id"), o.id));
            }
            if o.class_id != o.class.id() {
                return Err(format!("field `{}`: {} does not match class {:?}", at("class_id"), o.class_id, o.class));
            }
            for (f, p) in [("socket", &o.socket), ("centroid", &o.centroid), ("bbox_min", &o.bbox_min)] {
                check_point(p, &at(f))?;
            }
            check_point(&o.bbox_max, &at("bbox_max"))?;
            check_point(&o.extent, &at("extent"))?;
            if (0..3).any(|i| o.bbox_min[i] > o.bbox_max[i] || o.extent[i] < 0.0) {
                return Err(format!(
                    "field `{}`: bounds are not ordered (bbox_min > bbox_max or extent < 0)",
                    at("bbox_max")
                ));
            }
            for (i, p) in o.skeleton.iter().enumerate() {
                check_point(p, &at(&format!("skeleton[{i}]")))?;
            }
            match (o.class, o.parent) {
                (OrganClass::Stem, Some(p)) => {
                    return Err(format!("field `{}`: a stem has no parent, found {p}", at("parent")));
                }
                (OrganClass::Stem, None) => {}
                (_, None) => return Err(format!("field `{}`: a {:?} needs a parent organ", at("parent"), o.class)),
                (_, Some(p)) if p as usize >= n => {
                    return Err(format!("field `{}`: unknown organ {p} (the scene has {n})", at("parent")));
                }
                (_, Some(p)) if p as usize == k => {
                    return Err(format!("field `{}`: organ {k} is its own parent", at("parent")));
                }
                _ => {}
            }
        }
        for (k, o) in self.organs.iter().enumerate() {
            let mut cur = o.parent;
            let mut steps = 0;
            while let Some(p) = cur {
                steps += 1;
                if steps > n {
                    return Err(format!("field `organs[{k}].parent`: the parents of organ {k} form a cycle"));
                }
                cur = self.organs[p as usize].parent;
            }
        }
        for (i, a) in self.attachments.iter().enumerate() {
            if a.parent as usize >= n || a.child as usize >= n {
                return Err(format!(
                    "field `attachments[{i}]`: {} → {} names an unknown organ (the scene has {n})",
                    a.parent, a.child
                ));
            }
        }
        let implied: Vec<Attachment> = self
            .organs
            .iter()
            .filter_map(|o| {
                let parent = o.parent?;
                let kind = match o.class {
                    OrganClass::Leaf => crate::plant::scene::AttachmentKind::StemLeaf,
                    OrganClass::Peduncle => crate::plant::scene::AttachmentKind::StemPeduncle,
                    OrganClass::Fruit => crate::plant::scene::AttachmentKind::PeduncleFruit,
                    OrganClass::Stem => return None,
                };
                Some(Attachment { parent, child: o.id, kind })
            })
            .collect();
        if let Some(i) =
            (0..self.attachments.len().max(implied.len())).find(|&i| self.attachments.get(i) != implied.get(i))
        {
            return Err(format!(
                "field `attachments[{i}]`: does not match the organs' parents (expected {}, found {})",
                implied.get(i).map_or("none".to_string(), |a| format!("{} → {}", a.parent, a.child)),
                self.attachments.get(i).map_or("none".to_string(), |a| format!("{} → {}", a.parent, a.child)),
            ));
        }
        let points: u64 = self.organs.iter().map(|o| o.points as u64).sum();
        if points != self.stats.points as u64 {
            return Err(format!(
                "field `stats.points`: {} but the organs' points add up to {points}",
                self.stats.points
            ));
        }
        if let Some(l) = &self.labels {
            self.check_labels(l).map_err(|e| e.replacen("field `", "field `labels.", 1))?;
        }
        Ok(())
    }

    /// Checks a label set against this scene: [`SceneLabels::validate`], fruit ids that are
    /// fruits and candidate ids that are leaves of this scene.
    pub fn check_labels(&self, labels: &SceneLabels) -> Result<(), String> {
        labels.validate()?;
        let class = |id: u32| self.organs.get(id as usize).map(|o| o.class);
        for (i, f) in labels.fruits.iter().enumerate() {
            if class(f.fruit) != Some(OrganClass::Fruit) {
                return Err(format!("field `fruits[{i}].fruit`: organ {} is not a fruit of this scene", f.fruit));
            }
            for (j, c) in f.candidates.iter().enumerate() {
                if class(c.leaf) != Some(OrganClass::Leaf) {
                    return Err(format!(
                        "field `fruits[{i}].candidates[{j}].leaf`: organ {} is not a leaf of this scene",
                        c.leaf
                    ));
                }
            }
        }
        Ok(())
    }
}

/// All organ meshes of a scene concatenated in id order, as written to `meshes.ply`.
pub fn scene_meshes(scene: &Scene) -> SceneMeshes {
    let mut m = SceneMeshes::default();
    for o in &scene.organs {
        let base = m.vertices.len() as u32;
        m.vertices.extend(o.mesh.vertices.iter().map(|v| v.to_array()));
        m.faces.extend(o.mesh.faces.iter().map(|f| [f[0] + base, f[1] + base, f[2] + base]));
        m.instance.extend(std::iter::repeat_n(o.id, o.mesh.faces.len()));
        m.part.extend_from_slice(&o.mesh.parts);
    }
    m
}

/// A scene read back from its folder.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// Folder it was read from.
    pub dir: PathBuf,
    /// `scene.json`.
    pub file: SceneFile,
    /// The scene with its organ meshes rebuilt from `meshes.ply`.
    pub scene: Scene,
    /// `cloud.ply`.
    pub cloud: PointCloud,
}

/// Reads `scene.json`.
pub fn read_scene_file(dir: &Path) -> Result<SceneFile> {
    let path = dir.join("scene.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    scene_file_from_str(&text, &path.display().to_string())
}

/// Parses and checks ([`SceneFile::validate`]) the text of a `scene.json`; `name` (usually the
/// path) starts every error.
pub fn scene_file_from_str(text: &str, name: &str) -> Result<SceneFile> {
    let file: SceneFile = serde_json::from_str(text).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    if file.format != SCENE_FORMAT {
        bail!("{name}: field `format`: expected \"{SCENE_FORMAT}\", found \"{}\"", file.format);
    }
    file.validate().map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    Ok(file)
}

/// Reads a scene folder: `scene.json`, `meshes.ply` and `cloud.ply`, checking that they agree.
pub fn load_scene(dir: &Path) -> Result<LoadedScene> {
    let file = read_scene_file(dir)?;
    let mesh_path = dir.join("meshes.ply");
    let meshes = ply::read_meshes(&mesh_path)?;
    let cloud_path = dir.join("cloud.ply");
    let cloud = ply::read_cloud(&cloud_path)?.cloud;
    let n = file.organs.len();
    let mut per_organ: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (f, &inst) in meshes.instance.iter().enumerate() {
        match per_organ.get_mut(inst as usize) {
            Some(list) => list.push(f),
            None => bail!("{}: face {f} names instance {inst}, but scene.json has {n} organs", mesh_path.display()),
        }
    }
    if let Some(i) = cloud.instance.iter().position(|&i| i as usize >= n) {
        bail!(
            "{}: point {i} names instance {}, but scene.json has {n} organs",
            cloud_path.display(),
            cloud.instance[i]
        );
    }
    if cloud.len() != file.stats.points as usize {
        bail!("{}: {} points, but scene.json says {}", cloud_path.display(), cloud.len(), file.stats.points);
    }
    if meshes.faces.len() != file.stats.triangles as usize {
        bail!("{}: {} faces, but scene.json says {}", mesh_path.display(), meshes.faces.len(), file.stats.triangles);
    }
    let mut counts = vec![0u32; n];
    for &i in &cloud.instance {
        counts[i as usize] += 1;
    }
    if let Some(k) = (0..n).find(|&k| counts[k] != file.organs[k].points) {
        bail!(
            "{}: organ {k} has {} points, but scene.json says {}",
            cloud_path.display(),
            counts[k],
            file.organs[k].points
        );
    }
    let mut organs = Vec::with_capacity(n);
    for (k, rec) in file.organs.iter().enumerate() {
        let faces = &per_organ[k];
        if faces.is_empty() {
            // An organ without faces would silently occlude nothing and be labelled all zeros.
            bail!("{}: organ {k} has no faces", mesh_path.display());
        }
        let mut mesh = OrganMesh::default();
        {
            let lo = faces.iter().flat_map(|&f| meshes.faces[f]).min().unwrap_or(0);
            let hi = faces.iter().flat_map(|&f| meshes.faces[f]).max().unwrap_or(0);
            mesh.vertices = meshes.vertices[lo as usize..=hi as usize].iter().map(|v| Vec3::from_array(*v)).collect();
            mesh.faces = faces.iter().map(|&f| meshes.faces[f].map(|i| i - lo)).collect();
            mesh.parts = faces.iter().map(|&f| meshes.part[f]).collect();
        }
        organs.push(Organ {
            id: rec.id,
            class: rec.class,
            plant: rec.plant,
            parent: rec.parent,
            socket: Vec3::from_array(rec.socket),
            skeleton: rec.skeleton.iter().map(|p| Vec3::from_array(*p)).collect(),
            params: rec.params.clone(),
            mesh,
        });
    }
    let scene = Scene { seed: file.seed, organs, stats: file.stats.placement };
    Ok(LoadedScene { dir: dir.to_path_buf(), file, scene, cloud })
}

/// Reads the labels of `variant` for a scene folder: the z-buffer labels from `scene.json` (or
/// `labels_zbuf.json` for a dataset generated with `--no-labels`), the ray-cast variants and the
/// push labels from `labels_NAME.json` (written by `sgdor label`).
pub fn read_labels(dir: &Path, file: &SceneFile, variant: LabelVariant) -> Result<SceneLabels> {
    let path = dir.join(variant.file_name());
    if variant == LabelVariant::Zbuf {
        if let Some(l) = &file.labels {
            return Ok(l.clone());
        }
        if !path.is_file() {
            bail!(
                "{}: field `labels`: missing (dataset generated with --no-labels; run `sgdor label DIR --variant zbuf`)",
                dir.join("scene.json").display()
            );
        }
    }
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!("{}: cannot read (run `sgdor label DIR --variant {variant}` first)", path.display())
    })?;
    let labels: SceneLabels = serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if labels.variant != variant {
        bail!("{}: field `variant`: expected {variant}, found {}", path.display(), labels.variant);
    }
    file.check_labels(&labels).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(labels)
}

/// Reads a scene folder's push labels (`labels_push.json`, [`read_labels`]) and checks that they
/// were made from the scene's current z-buffer labels (their occlusion fields equal them), so
/// that a consumer pairing the two (evaluation on push labels, training on push gains) cannot
/// mix a relabelled scene with stale gains.
pub fn read_push_labels(dir: &Path, file: &SceneFile) -> Result<SceneLabels> {
    let push = read_labels(dir, file, LabelVariant::Push)?;
    let zbuf = read_labels(dir, file, LabelVariant::Zbuf)?;
    if push.without_push() != zbuf {
        bail!(
            "{}: made from other z-buffer labels than this scene's (relabelled since?); run `sgdor label DIR --variant push` again",
            dir.join(LabelVariant::Push.file_name()).display()
        );
    }
    Ok(push)
}
