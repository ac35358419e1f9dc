//! The label data structure shared by every variant, and the per-pixel bookkeeping that turns
//! depth-ordered occluder lists into union / potential / exclusive / mass fractions.
//!
//! Every variant (voxel z-buffer, ray casts) only has to say, per silhouette pixel, which
//! organs lie in front of the fruit and in what order; [`DirectionTally`] applies the
//! definitions of docs/design.md#label-definitions, so the variants cannot drift apart in how they count.

use super::frame::{FruitFrame, K};
use crate::error::UnknownName;
use crate::plant::{OrganClass, Scene};
use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Layers of the z-buffer that carry occlusion mass (Z = 3, docs/design.md#label-definitions).
pub const MASS_LAYERS: usize = 3;
/// Potentials and masses below this are set to 0 (eps_pot = 0.02, docs/design.md#label-definitions).
pub const EPS_POT: f32 = 0.02;
/// Leaves whose centroid is within this distance of the fruit centroid are candidates, metres.
pub const CANDIDATE_RADIUS: f32 = 0.2;
/// Stored fractions are rounded to this step, so JSON carries at most 6 decimals.
pub const ROUND_STEP: f64 = 1e-6;

/// Which labeller produced a label set.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelVariant {
    /// Voxel z-buffer (the training labels).
    #[default]
    Zbuf,
    /// Orthographic rays through pixel centres against the meshes.
    OrthoJ0,
    /// As `ortho_j0`, view direction tilted by 5° about a seeded axis.
    OrthoJ1,
    /// Pinhole camera 0.4 m from the fruit centre.
    PerspJ0,
    /// As `persp_j0`, view direction tilted by 5°.
    PerspJ1,
    /// Push-outcome labels: the z-buffer labels with, per push query, the simulated visibility
    /// gain of pushing each candidate alone from the settled state (`sgdor label DIR --variant
    /// push`, computed by the push benchmark's trials in `sim::push_labels`; docs/design.md#push-outcome-labels).
    Push,
}

impl LabelVariant {
    /// All variants, z-buffer first, push last.
    pub const ALL: [LabelVariant; 6] =
        [Self::Zbuf, Self::OrthoJ0, Self::OrthoJ1, Self::PerspJ0, Self::PerspJ1, Self::Push];
    /// The variants computed from the geometry alone (every one but `push`, which is simulated).
    pub const GEOMETRIC: [LabelVariant; 5] = [Self::Zbuf, Self::OrthoJ0, Self::OrthoJ1, Self::PerspJ0, Self::PerspJ1];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Zbuf => "zbuf",
            Self::OrthoJ0 => "ortho_j0",
            Self::OrthoJ1 => "ortho_j1",
            Self::PerspJ0 => "persp_j0",
            Self::PerspJ1 => "persp_j1",
            Self::Push => "push",
        }
    }

    /// File name of a stand-alone label set, `labels_NAME.json` (the z-buffer labels also live
    /// inside `scene.json`; this name is for every variant written separately).
    pub fn file_name(self) -> String {
        format!("labels_{}.json", self.name())
    }

    /// Whether the view direction is jittered (`_j1`).
    pub fn jittered(self) -> bool {
        matches!(self, Self::OrthoJ1 | Self::PerspJ1)
    }
}

impl fmt::Display for LabelVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LabelVariant {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| UnknownName::new("label variant", s, &Self::ALL.map(Self::name)))
    }
}

/// Labelling settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabelParams {
    /// Voxel size = pixel size, metres.
    pub voxel_size: f32,
    /// Gate for potentials and masses ([`EPS_POT`]; 0 keeps raw values).
    pub eps_pot: f32,
    /// Candidate radius ([`CANDIDATE_RADIUS`]).
    pub candidate_radius: f32,
}

impl LabelParams {
    /// The settings of docs/design.md#label-definitions for voxel size `voxel_size`.
    pub fn new(voxel_size: f32) -> Self {
        Self { voxel_size, eps_pot: EPS_POT, candidate_radius: CANDIDATE_RADIUS }
    }

    /// The same without the eps gate (raw fractions; for invariants and diagnostics).
    pub fn raw(voxel_size: f32) -> Self {
        Self { eps_pot: 0.0, ..Self::new(voxel_size) }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<()> {
        if !(self.voxel_size.is_finite() && self.voxel_size > 0.0) {
            bail!("voxel size {} must be positive", self.voxel_size);
        }
        if !(self.eps_pot.is_finite() && (0.0..1.0).contains(&self.eps_pot)) {
            bail!("eps_pot {} must lie in [0, 1)", self.eps_pot);
        }
        if !(self.candidate_radius.is_finite() && self.candidate_radius >= 0.0) {
            bail!("candidate radius {} must be non-negative", self.candidate_radius);
        }
        Ok(())
    }
}

/// Labels of one candidate leaf of one fruit, per direction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeafLabels {
    /// Leaf organ id.
    pub leaf: u32,
    /// Fraction of silhouette pixels the leaf occludes at any depth (eps-gated).
    pub potential: [f32; K],
    /// Fraction of silhouette pixels where it is the only leaf occluder (raw, never gated).
    pub exclusive: [f32; K],
    /// Fraction of silhouette pixels where it is among the first 3 leaf occluders (eps-gated).
    pub mass: [f32; K],
    /// Push labels only (always present there, absent in every other variant): per direction the
    /// simulated visibility gain U before − U after of pushing this leaf alone from the settled
    /// state; `null` where the direction is no push query of the fruit, the leaf covers nothing
    /// of the fruit in the settled view (not pushed), or its push failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<[Option<f64>; K]>,
}

/// Labels of one fruit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FruitLabels {
    /// Fruit organ id.
    pub fruit: u32,
    /// Fruit centroid (the frame origin) and axes.
    pub frame: FruitFrame,
    /// Silhouette size in pixels per direction (the denominator of every fraction).
    pub silhouette_px: [u32; K],
    /// Fraction of silhouette pixels with at least one leaf occluder (any leaf of the scene).
    pub union: [f32; K],
    /// Fraction of silhouette pixels with any occluder (every organ class, other fruits too).
    pub union_all: [f32; K],
    /// Candidate leaf with the largest (gated) mass; ties → lowest id; `None` if all are 0.
    pub dominant: [Option<u32>; K],
    /// Candidate leaves (centroid within the candidate radius), ascending id.
    pub candidates: Vec<LeafLabels>,
    /// Push labels only (always present there): per direction the fruit's union in the settled,
    /// re-rendered view where the direction is a push query (labelled union ≥ the run's
    /// `min_union`, some candidate), `null` elsewhere. The push queries are the non-null entries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub push_union: Option<[Option<f64>; K]>,
}

impl LeafLabels {
    /// The push relevance along direction `k` (push labels): the gain clamped at 0, and 0 where
    /// the leaf was not pushed or its push failed (none of them reveals anything); 0 in every
    /// other variant.
    pub fn push_relevance(&self, k: usize) -> f64 {
        self.gain.and_then(|g| g[k]).map_or(0.0, |g| g.max(0.0))
    }
}

impl FruitLabels {
    /// Whether direction `k` is a push query of this fruit (push labels only).
    pub fn is_push_query(&self, k: usize) -> bool {
        self.push_union.is_some_and(|u| u[k].is_some())
    }
}

/// How a push label set was simulated (`labels_push.json` only): what a resumed run compares
/// before it keeps a scene's file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushLabelInfo {
    /// Physics model label (`rapier-chain`, `rapier-soft`, `mujoco-chain`).
    pub physics: String,
    /// Push primitive (`hold` or `sweep`).
    pub primitive: String,
    /// Push queries need a labelled (z-buffer) union of at least this.
    pub min_union: f32,
    /// SHA-256 (hex) of every setting of the run (primitive, physics and engine parameters,
    /// robot, queries): equal settings, equal fingerprint.
    pub fingerprint: String,
    /// Pushes simulated in this scene.
    pub pushes: u32,
    /// Of them, failed (a blow-up; their gain is `null`).
    pub failures: u32,
    /// At most this many push queries per scene were simulated (evenly spaced over its
    /// eligible ones, as `sgdor push --queries`); absent: every eligible query.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub queries_per_scene: Option<u32>,
}

/// A scene's labels from one variant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneLabels {
    /// Which labeller produced them.
    pub variant: LabelVariant,
    /// Voxel size = pixel size, metres.
    pub voxel_size: f32,
    /// The eps gate applied to potentials and masses.
    pub eps_pot: f32,
    /// One entry per fruit, ascending fruit id.
    pub fruits: Vec<FruitLabels>,
    /// Push labels only (always present there): how they were simulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub push: Option<PushLabelInfo>,
}

/// Checks the push fields of one fruit: present with every candidate (push labels) or absent
/// everywhere (other variants); settled unions in [0, 1], gains finite in [−1, 1] and only where
/// the direction is a push query.
fn check_push_fields(f: &FruitLabels, push: bool) -> Result<(), String> {
    if !push {
        if f.push_union.is_some() {
            return Err("field `push_union`: only push labels have it".into());
        }
        if let Some(j) = f.candidates.iter().position(|c| c.gain.is_some()) {
            return Err(format!("field `candidates[{j}].gain`: only push labels have it"));
        }
        return Ok(());
    }
    let Some(u) = &f.push_union else { return Err("field `push_union`: missing in push labels".into()) };
    if let Some(k) = (0..K).find(|&k| u[k].is_some_and(|x| !(x.is_finite() && (0.0..=1.0).contains(&x)))) {
        return Err(format!("field `push_union[{k}]`: {:?} is not a fraction in [0, 1]", u[k]));
    }
    for (j, c) in f.candidates.iter().enumerate() {
        let Some(g) = &c.gain else { return Err(format!("field `candidates[{j}].gain`: missing in push labels")) };
        for k in 0..K {
            match g[k] {
                Some(x) if !(x.is_finite() && (-1.0..=1.0).contains(&x)) => {
                    return Err(format!("field `candidates[{j}].gain[{k}]`: {x} is not a gain in [-1, 1]"));
                }
                Some(_) if u[k].is_none() => {
                    return Err(format!(
                        "field `candidates[{j}].gain[{k}]`: a gain where direction {k} is no push query"
                    ));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// Slack on derived relations between stored fractions (they are rounded to [`ROUND_STEP`]).
const FRACTION_SLACK: f32 = 1e-5;

/// Refuses a fraction that is not a finite number in [0, 1].
fn check_fractions(values: &[f32], field: &str) -> Result<(), String> {
    match values.iter().enumerate().find(|(_, v)| !(v.is_finite() && (0.0..=1.0).contains(*v))) {
        Some((k, v)) => Err(format!("field `{field}[{k}]`: {v} is not a fraction in [0, 1]")),
        None => Ok(()),
    }
}

impl FruitFrame {
    /// Checks that the origin is finite and the axes orthonormal and right-handed (to 1e-3).
    pub fn validate(&self) -> Result<(), String> {
        if let Some(c) = self.origin.iter().find(|c| !(c.is_finite() && c.abs() <= crate::cloud::ply::MAX_COORDINATE)) {
            return Err(format!("field `frame.origin`: {c} is not a finite coordinate within ±1000 m"));
        }
        let [x, y, z] = [self.x, self.y, self.z].map(parry3d::math::Vec3::from_array);
        for (name, a) in [("x", x), ("y", y), ("z", z)] {
            if !(a.is_finite() && (a.length() - 1.0).abs() <= 1e-3) {
                return Err(format!("field `frame.{name}`: {:?} is not a unit vector", a.to_array()));
            }
        }
        if x.dot(y).abs() > 1e-3 || x.dot(z).abs() > 1e-3 || y.dot(z).abs() > 1e-3 {
            return Err("field `frame`: axes x, y, z are not orthogonal".into());
        }
        if (x.cross(y) - z).length() > 1e-3 {
            return Err("field `frame`: axes are not right-handed (z != x × y)".into());
        }
        Ok(())
    }
}

impl SceneLabels {
    /// Checks what a label file read from disk must satisfy, whatever its scene: settings in
    /// range, fractions in [0, 1] (and `union` ≤ `union_all`), orthonormal frames, fruit and
    /// candidate ids ascending without repeats, dominant leaves among the candidates. The error
    /// names the field, as `fruits[i].union[k]`. Whether the ids are organs of the right class
    /// is the scene's check (`dataset::SceneFile::validate`).
    pub fn validate(&self) -> Result<(), String> {
        if !(self.voxel_size.is_finite() && self.voxel_size > 0.0) {
            return Err(format!("field `voxel_size`: {} must be positive", self.voxel_size));
        }
        if !(self.eps_pot.is_finite() && (0.0..1.0).contains(&self.eps_pot)) {
            return Err(format!("field `eps_pot`: {} is outside [0, 1)", self.eps_pot));
        }
        let push = self.variant == LabelVariant::Push;
        if push != self.push.is_some() {
            return Err(if push {
                "field `push`: missing (push labels record how they were simulated)".into()
            } else {
                format!("field `push`: present in {} labels (only push labels have it)", self.variant)
            });
        }
        if let Some(p) = &self.push
            && !(p.min_union.is_finite() && (0.0..=1.0).contains(&p.min_union))
        {
            return Err(format!("field `push.min_union`: {} is outside [0, 1]", p.min_union));
        }
        for (i, f) in self.fruits.iter().enumerate() {
            let at = |e: String| e.replacen("field `", &format!("field `fruits[{i}]."), 1);
            check_push_fields(f, push).map_err(at)?;
            if i > 0 && self.fruits[i - 1].fruit >= f.fruit {
                return Err(format!("field `fruits[{i}].fruit`: {} repeats or is out of ascending order", f.fruit));
            }
            f.frame.validate().map_err(at)?;
            check_fractions(&f.union, "union").map_err(at)?;
            check_fractions(&f.union_all, "union_all").map_err(at)?;
            if let Some(k) = (0..K).find(|&k| f.union[k] > f.union_all[k] + FRACTION_SLACK) {
                return Err(format!(
                    "field `fruits[{i}].union[{k}]`: {} exceeds union_all {} (leaves are among all occluders)",
                    f.union[k], f.union_all[k]
                ));
            }
            for (j, c) in f.candidates.iter().enumerate() {
                if j > 0 && f.candidates[j - 1].leaf >= c.leaf {
                    return Err(format!(
                        "field `fruits[{i}].candidates[{j}].leaf`: {} repeats or is out of ascending order",
                        c.leaf
                    ));
                }
                let at = |e: String| e.replacen("field `", &format!("field `fruits[{i}].candidates[{j}]."), 1);
                check_fractions(&c.potential, "potential").map_err(at)?;
                check_fractions(&c.exclusive, "exclusive").map_err(at)?;
                check_fractions(&c.mass, "mass").map_err(at)?;
            }
            for (k, d) in f.dominant.iter().enumerate() {
                if let Some(d) = d
                    && !f.candidates.iter().any(|c| c.leaf == *d)
                {
                    return Err(format!("field `fruits[{i}].dominant[{k}]`: leaf {d} is not a candidate"));
                }
            }
        }
        Ok(())
    }

    /// The z-buffer labels push labels were made from: these labels with the push fields
    /// (gains, settled unions, run record) dropped and the variant set to `zbuf`.
    pub fn without_push(&self) -> SceneLabels {
        let mut l = self.clone();
        if l.variant == LabelVariant::Push {
            l.variant = LabelVariant::Zbuf;
        }
        l.push = None;
        for f in &mut l.fruits {
            f.push_union = None;
            for c in &mut f.candidates {
                c.gain = None;
            }
        }
        l
    }

    /// The labels of fruit `id`.
    pub fn fruit(&self, id: u32) -> Option<&FruitLabels> {
        self.fruits.iter().find(|f| f.fruit == id)
    }
}

/// Per-scene lookup tables every labeller needs: organ classes and, per fruit, its frame and
/// candidate leaves.
pub(crate) struct LabelSetup {
    pub classes: Vec<OrganClass>,
    pub fruits: Vec<FruitSetup>,
}

/// One fruit's frame and candidate leaves.
pub(crate) struct FruitSetup {
    pub id: u32,
    pub frame: FruitFrame,
    /// Candidate leaf ids, ascending.
    pub candidates: Vec<u32>,
    /// organ id → candidate index (`u32::MAX` for non-candidates).
    pub candidate_of: Vec<u32>,
}

impl LabelSetup {
    pub fn new(scene: &Scene, params: &LabelParams) -> Result<Self> {
        params.validate()?;
        for (i, o) in scene.organs.iter().enumerate() {
            if o.id as usize != i {
                bail!("organ at index {i} has id {}; organ ids must equal their index", o.id);
            }
        }
        let classes: Vec<OrganClass> = scene.organs.iter().map(|o| o.class).collect();
        let leaves: Vec<(u32, parry3d::math::Vec3)> =
            scene.organs_of(OrganClass::Leaf).map(|o| (o.id, o.centroid())).collect();
        let mut fruits = Vec::new();
        for o in scene.organs_of(OrganClass::Fruit) {
            let frame = super::frame::fruit_frame(scene, o.id)?;
            let c = parry3d::math::Vec3::from_array(frame.origin);
            let candidates: Vec<u32> = leaves
                .iter()
                .filter(|(_, lc)| (*lc - c).length() <= params.candidate_radius)
                .map(|(id, _)| *id)
                .collect();
            let mut candidate_of = vec![u32::MAX; scene.organs.len()];
            for (i, id) in candidates.iter().enumerate() {
                candidate_of[*id as usize] = i as u32;
            }
            fruits.push(FruitSetup { id: o.id, frame, candidates, candidate_of });
        }
        Ok(Self { classes, fruits })
    }
}

/// One organ in front of the fruit in one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PixelHit {
    /// Distance from the viewer (smaller = nearer), in the variant's own units.
    pub dist: f32,
    /// Organ id.
    pub organ: u32,
}

/// Sorts one pixel's hits nearest-first, ties by organ id (a total order: the result does not
/// depend on the order they came in).
pub(crate) fn sort_hits(hits: &mut [PixelHit]) {
    hits.sort_unstable_by(|a, b| a.dist.total_cmp(&b.dist).then(a.organ.cmp(&b.organ)));
}

/// Pixel counts of one fruit-direction.
#[derive(Clone, Debug, Default)]
pub(crate) struct DirectionTally {
    pub silhouette: u32,
    pub union: u32,
    pub union_all: u32,
    pub potential: Vec<u32>,
    pub exclusive: Vec<u32>,
    pub mass: Vec<u32>,
}

impl DirectionTally {
    pub fn new(n_candidates: usize) -> Self {
        Self {
            potential: vec![0; n_candidates],
            exclusive: vec![0; n_candidates],
            mass: vec![0; n_candidates],
            ..Default::default()
        }
    }

    /// Counts one silhouette pixel whose occluders are `hits`, each organ at most once
    /// (callers guarantee it). The counts are those of the hits nearest-first, ties by organ id
    /// ([`sort_hits`]), so they do not depend on the order hits were found in. Only the mass
    /// layers depend on the order at all, and only when more than [`MASS_LAYERS`] leaves are
    /// hit, so the hits are sorted (in place) only then: a caller that needs them in order sorts
    /// them itself.
    pub fn add_pixel(&mut self, hits: &mut [PixelHit], classes: &[OrganClass], candidate_of: &[u32]) {
        self.silhouette += 1;
        if hits.is_empty() {
            return;
        }
        self.union_all += 1;
        if hits.iter().filter(|h| classes[h.organ as usize] == OrganClass::Leaf).count() > MASS_LAYERS {
            sort_hits(hits);
        }
        let mut leaves = 0usize;
        let mut only = u32::MAX;
        for h in hits.iter() {
            if classes[h.organ as usize] != OrganClass::Leaf {
                continue;
            }
            let c = candidate_of[h.organ as usize];
            if c != u32::MAX {
                self.potential[c as usize] += 1;
                // Non-candidate leaves still take a layer: layers are physical surfaces.
                if leaves < MASS_LAYERS {
                    self.mass[c as usize] += 1;
                }
            }
            if leaves == 0 {
                only = c;
            }
            leaves += 1;
        }
        if leaves > 0 {
            self.union += 1;
        }
        if leaves == 1 && only != u32::MAX {
            self.exclusive[only as usize] += 1;
        }
    }
}

fn round(x: f32) -> f32 {
    ((x as f64 / ROUND_STEP).round() * ROUND_STEP) as f32
}

fn frac(n: u32, total: u32) -> f32 {
    if total == 0 { 0.0 } else { round(n as f32 / total as f32) }
}

/// Builds a fruit's labels from its 18 tallies: fractions, eps gate, dominant occluder.
pub(crate) fn fruit_labels(setup: &FruitSetup, tallies: &[DirectionTally], eps_pot: f32) -> FruitLabels {
    debug_assert_eq!(tallies.len(), K);
    let gate = |x: f32| if x < eps_pot { 0.0 } else { x };
    let candidates: Vec<LeafLabels> = setup
        .candidates
        .iter()
        .enumerate()
        .map(|(c, &leaf)| LeafLabels {
            leaf,
            potential: std::array::from_fn(|k| gate(frac(tallies[k].potential[c], tallies[k].silhouette))),
            exclusive: std::array::from_fn(|k| frac(tallies[k].exclusive[c], tallies[k].silhouette)),
            mass: std::array::from_fn(|k| gate(frac(tallies[k].mass[c], tallies[k].silhouette))),
            gain: None,
        })
        .collect();
    let dominant = std::array::from_fn(|k| {
        let mut best: Option<(u32, f32)> = None;
        // Candidates are in ascending id order, so a strict > keeps the lowest id on ties.
        for l in &candidates {
            if l.mass[k] > 0.0 && best.is_none_or(|(_, m)| l.mass[k] > m) {
                best = Some((l.leaf, l.mass[k]));
            }
        }
        best.map(|(id, _)| id)
    });
    FruitLabels {
        fruit: setup.id,
        frame: setup.frame,
        silhouette_px: std::array::from_fn(|k| tallies[k].silhouette),
        union: std::array::from_fn(|k| frac(tallies[k].union, tallies[k].silhouette)),
        union_all: std::array::from_fn(|k| frac(tallies[k].union_all, tallies[k].silhouette)),
        dominant,
        candidates,
        push_union: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variant_names_round_trip_and_errors_list_them() {
        for v in LabelVariant::ALL {
            assert_eq!(v.name().parse::<LabelVariant>().unwrap(), v);
            assert_eq!(serde_json::to_string(&v).unwrap(), format!("\"{}\"", v.name()));
        }
        assert_eq!(LabelVariant::PerspJ1.file_name(), "labels_persp_j1.json");
        let e = "ortho".parse::<LabelVariant>().unwrap_err().to_string();
        assert!(e.contains("zbuf, ortho_j0, ortho_j1, persp_j0, persp_j1, push"), "{e}");
    }

    #[test]
    fn tally_counts_layers_exclusive_and_non_candidates() {
        // Organs: 0 stem, 1..=4 leaves (4 is not a candidate), 5 fruit.
        let classes = [
            OrganClass::Stem,
            OrganClass::Leaf,
            OrganClass::Leaf,
            OrganClass::Leaf,
            OrganClass::Leaf,
            OrganClass::Fruit,
        ];
        let candidate_of = [u32::MAX, 0, 1, 2, u32::MAX, u32::MAX];
        let mut t = DirectionTally::new(3);
        let h = |dist, organ| PixelHit { dist, organ };
        // Pixel 1: stem nearest, then non-candidate 4, then 3, 1, 2 → mass for 3 and 1 only.
        t.add_pixel(&mut [h(5.0, 2), h(1.0, 0), h(3.0, 3), h(2.0, 4), h(4.0, 1)], &classes, &candidate_of);
        // Pixel 2: leaf 1 alone behind a stem → exclusive.
        t.add_pixel(&mut [h(1.0, 0), h(2.0, 1)], &classes, &candidate_of);
        // Pixel 3: only the non-candidate leaf → union, no exclusive for anyone.
        t.add_pixel(&mut [h(1.0, 4)], &classes, &candidate_of);
        // Pixel 4: stem only; pixel 5: nothing.
        t.add_pixel(&mut [h(1.0, 0)], &classes, &candidate_of);
        t.add_pixel(&mut [], &classes, &candidate_of);
        assert_eq!((t.silhouette, t.union, t.union_all), (5, 3, 4));
        assert_eq!(t.potential, vec![2, 1, 1]);
        assert_eq!(t.mass, vec![2, 0, 1]);
        assert_eq!(t.exclusive, vec![1, 0, 0]);
    }
}
