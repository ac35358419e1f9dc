//! Instance segmentation of the observed voxels.
//!
//! * `gt`: the instance of a point is the organ its pixel hit; instance ids are organ ids.
//! * `noisy`, on the observed voxels of each organ (the fused cloud, as a 3-D instance
//!   segmentation of a reconstruction sees it), in this order:
//!   1. split: a leaf whose observed voxels form several connected pieces (26-neighbourhood on
//!      the voxel grid) becomes one instance per piece (`split_leaves`, default on);
//!   2. merge: two pieces of different leaves touch when a voxel of one is the same as or
//!      26-adjacent to a voxel of the other; each touching pair, in ascending (piece, piece)
//!      order, is merged with probability `merge_probability` (default 0.2), transitively;
//!      pieces are numbered by organ id, then by their smallest voxel key;
//!   3. drop: instances with fewer than `min_points` voxels (default 10) are removed.
//!
//!   Instances are then numbered 0, 1, … by (mapped organ, smallest voxel key). The merge draws
//!   come from `ChaCha8(derive_seed(scene seed ^ SEGMENT_SALT, 0))`.
//!
//! Every observed instance maps to the ground-truth organ holding most of its voxels (ties: the
//! lower organ id); that mapping is for scoring only. The class of an observed instance is the
//! class of its mapped organ (so a merged leaf pair is one leaf, and classes are never noisy).

use super::fuse::OrganVoxel;
use crate::error::{Setting, SettingError, UnknownName};
use crate::plant::OrganClass;
use crate::util::FastMap as HashMap;
use crate::util::derive_seed;
use anyhow::{Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt;

/// Salt of the segmentation stream.
pub const SEGMENT_SALT: u64 = 0x0B5E_5E61_0000_0003;

/// Error rates of the noisy segmentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoisyRates {
    /// Instances with fewer voxels are dropped.
    pub min_points: u32,
    /// Split leaves seen in disconnected pieces.
    pub split_leaves: bool,
    /// Probability that two touching leaf pieces are merged.
    pub merge_probability: f64,
}

impl Default for NoisyRates {
    fn default() -> Self {
        Self { min_points: 10, split_leaves: true, merge_probability: 0.2 }
    }
}

impl NoisyRates {
    /// Checks the fields (`what` prefixes errors).
    pub fn validate(&self, what: &str) -> Result<()> {
        if !(self.merge_probability.is_finite() && (0.0..=1.0).contains(&self.merge_probability)) {
            bail!("{what}: field `segmentation.merge_probability`: {} is outside [0, 1]", self.merge_probability);
        }
        Ok(())
    }
}

/// Which segmentation an observation uses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Segmentation {
    /// Instance = organ hit.
    Gt,
    /// Split, merged and dropped instances at the given rates.
    Noisy(NoisyRates),
}

impl Segmentation {
    /// Every segmentation's name.
    pub const NAMES: [&'static str; 2] = ["gt", "noisy"];

    /// Parses `gt` or `noisy` (with `rates` for the latter).
    pub fn parse(name: &str, rates: NoisyRates) -> Result<Self> {
        match name {
            "gt" => Ok(Self::Gt),
            "noisy" => Ok(Self::Noisy(rates)),
            _ => Err(SettingError::new(
                Setting::Segmentation,
                UnknownName::new("segmentation", name, &Self::NAMES).to_string(),
            )
            .into()),
        }
    }

    /// `gt` or `noisy`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Gt => "gt",
            Self::Noisy(_) => "noisy",
        }
    }
}

impl fmt::Display for Segmentation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One observed instance and the ground truth behind it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceRecord {
    /// Instance id in the observed `cloud.ply`.
    pub instance: u32,
    /// The ground-truth organ holding most of its voxels (for scoring only).
    pub organ: u32,
    /// Class id (that of `organ`).
    pub class: u8,
    /// Voxels (points) of the instance.
    pub points: u32,
    /// Every contributing organ with its voxel count, ascending organ id.
    pub organs: Vec<[u32; 2]>,
}

/// A segmentation of the observed organ voxels.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmented {
    /// Per input voxel: its instance id, `None` where dropped.
    pub instance_of: Vec<Option<u32>>,
    /// The instances, ascending id.
    pub instances: Vec<InstanceRecord>,
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

/// A group of merged pieces before numbering.
struct Group {
    /// Mapped organ.
    organ: u32,
    /// Smallest voxel key.
    first: [i32; 3],
    /// Distinct voxels.
    points: u32,
    /// Contributing organs with voxel counts.
    organs: Vec<[u32; 2]>,
    /// Indices of its input voxels.
    members: Vec<usize>,
}

/// The 26 neighbours and the voxel itself.
fn neighbourhood(k: [i32; 3]) -> impl Iterator<Item = [i32; 3]> {
    (-1..=1).flat_map(move |dx| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dz| [k[0] + dx, k[1] + dy, k[2] + dz])))
}

/// Segments `voxels` (sorted, unique (organ, key) pairs); `classes[organ]` gives each organ's
/// class; `scene_seed` seeds the noisy merges.
pub fn segment(voxels: &[OrganVoxel], classes: &[OrganClass], seg: &Segmentation, scene_seed: u64) -> Segmented {
    let class_of = |o: u32| classes.get(o as usize).copied().unwrap_or(OrganClass::Stem);
    let rates = match seg {
        Segmentation::Gt => {
            let mut instances: Vec<InstanceRecord> = Vec::new();
            for &(o, _) in voxels {
                match instances.last_mut() {
                    Some(r) if r.organ == o => r.points += 1,
                    _ => instances.push(InstanceRecord {
                        instance: o,
                        organ: o,
                        class: class_of(o).id(),
                        points: 1,
                        organs: vec![],
                    }),
                }
            }
            for r in &mut instances {
                r.organs = vec![[r.organ, r.points]];
            }
            return Segmented { instance_of: voxels.iter().map(|v| Some(v.0)).collect(), instances };
        }
        Segmentation::Noisy(r) => r,
    };
    // 1. Pieces: one per organ, or per connected component of a leaf.
    let mut piece_of = vec![0u32; voxels.len()];
    let mut piece_organ: Vec<u32> = Vec::new();
    let mut start = 0;
    while start < voxels.len() {
        let organ = voxels[start].0;
        let end = start + voxels[start..].iter().take_while(|v| v.0 == organ).count();
        if rates.split_leaves && class_of(organ) == OrganClass::Leaf {
            let at: HashMap<[i32; 3], usize> = (start..end).map(|i| (voxels[i].1, i)).collect();
            let mut done = vec![false; end - start];
            for seed in start..end {
                if done[seed - start] {
                    continue;
                }
                let piece = piece_organ.len() as u32;
                piece_organ.push(organ);
                done[seed - start] = true;
                let mut stack = vec![seed];
                while let Some(i) = stack.pop() {
                    piece_of[i] = piece;
                    for nb in neighbourhood(voxels[i].1) {
                        if let Some(&j) = at.get(&nb)
                            && !done[j - start]
                        {
                            done[j - start] = true;
                            stack.push(j);
                        }
                    }
                }
            }
        } else {
            let piece = piece_organ.len() as u32;
            piece_organ.push(organ);
            piece_of[start..end].fill(piece);
        }
        start = end;
    }
    // 2. Merges of touching pieces of different leaves.
    let mut leaf_at: HashMap<[i32; 3], Vec<u32>> = HashMap::default();
    for (i, v) in voxels.iter().enumerate() {
        if class_of(v.0) == OrganClass::Leaf {
            leaf_at.entry(v.1).or_default().push(piece_of[i]);
        }
    }
    let mut pairs: BTreeSet<(u32, u32)> = BTreeSet::new();
    for (i, v) in voxels.iter().enumerate() {
        if class_of(v.0) != OrganClass::Leaf {
            continue;
        }
        let p = piece_of[i];
        for nb in neighbourhood(v.1) {
            for &q in leaf_at.get(&nb).map(|x| x.as_slice()).unwrap_or(&[]) {
                if p < q && piece_organ[q as usize] != v.0 {
                    pairs.insert((p, q));
                }
            }
        }
    }
    let mut parent: Vec<u32> = (0..piece_organ.len() as u32).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(scene_seed ^ SEGMENT_SALT, 0));
    for (p, q) in pairs {
        if rng.random::<f64>() < rates.merge_probability {
            let (a, b) = (find(&mut parent, p), find(&mut parent, q));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    // 3. Groups, their voxel counts per organ, drops and numbering.
    let roots: Vec<u32> = (0..piece_organ.len() as u32).map(|p| find(&mut parent, p)).collect();
    let mut members: HashMap<u32, Vec<usize>> = HashMap::default();
    for i in 0..voxels.len() {
        members.entry(roots[piece_of[i] as usize]).or_default().push(i);
    }
    let mut groups: Vec<Group> = Vec::new();
    for (_, idx) in members {
        let mut keys: Vec<[i32; 3]> = idx.iter().map(|&i| voxels[i].1).collect();
        keys.sort_unstable();
        keys.dedup();
        if (keys.len() as u32) < rates.min_points {
            continue;
        }
        let mut organs: Vec<[u32; 2]> = Vec::new();
        for &i in &idx {
            match organs.iter_mut().find(|o| o[0] == voxels[i].0) {
                Some(o) => o[1] += 1,
                None => organs.push([voxels[i].0, 1]),
            }
        }
        organs.sort_unstable();
        let mapped = organs.iter().fold(organs[0], |best, o| if o[1] > best[1] { *o } else { best })[0];
        groups.push(Group { organ: mapped, first: keys[0], points: keys.len() as u32, organs, members: idx });
    }
    groups.sort_unstable_by_key(|g| (g.organ, g.first));
    let mut instance_of = vec![None; voxels.len()];
    let mut instances = Vec::with_capacity(groups.len());
    for (id, g) in groups.into_iter().enumerate() {
        for i in g.members {
            instance_of[i] = Some(id as u32);
        }
        let class = class_of(g.organ).id();
        instances.push(InstanceRecord {
            instance: id as u32,
            organ: g.organ,
            class,
            points: g.points,
            organs: g.organs,
        });
    }
    Segmented { instance_of, instances }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(organ: u32, x0: i32, n: i32, y: i32) -> Vec<OrganVoxel> {
        (0..n).map(|i| (organ, [x0 + i, y, 0])).collect()
    }

    #[test]
    fn split_merge_and_drop() {
        let classes = [OrganClass::Stem, OrganClass::Leaf, OrganClass::Leaf];
        // Leaf 1 in two pieces (x 0..12 and 20..32), leaf 2 touching the second piece, stem 0 tiny.
        let mut v = line(0, 0, 3, 9);
        v.extend(line(1, 0, 12, 0));
        v.extend(line(1, 20, 12, 0));
        v.extend(line(2, 20, 12, 1));
        v.sort_unstable();
        let none = NoisyRates { merge_probability: 0.0, ..NoisyRates::default() };
        let s = segment(&v, &classes, &Segmentation::Noisy(none), 1);
        // Stem dropped (3 < 10 points), leaf 1 split in two, leaf 2 alone.
        assert_eq!(
            s.instances.iter().map(|r| (r.organ, r.points)).collect::<Vec<_>>(),
            vec![(1, 12), (1, 12), (2, 12)]
        );
        assert!(s.instance_of[..3].iter().all(|i| i.is_none()));
        let all = NoisyRates { merge_probability: 1.0, ..NoisyRates::default() };
        let s = segment(&v, &classes, &Segmentation::Noisy(all), 1);
        // The touching pieces merged: one instance of 24 voxels mapped to organ 1 (tie → lower id).
        assert_eq!(s.instances.len(), 2);
        assert_eq!((s.instances[1].organ, s.instances[1].points), (1, 24));
        assert_eq!(s.instances[1].organs, vec![[1, 12], [2, 12]]);
        let gt = segment(&v, &classes, &Segmentation::Gt, 1);
        assert_eq!(
            gt.instances.iter().map(|r| (r.instance, r.points)).collect::<Vec<_>>(),
            vec![(0, 3), (1, 24), (2, 12)]
        );
    }

    #[test]
    fn settings_round_trip() {
        for s in [Segmentation::Gt, Segmentation::Noisy(NoisyRates::default())] {
            let j = serde_json::to_string(&s).unwrap();
            assert_eq!(serde_json::from_str::<Segmentation>(&j).unwrap(), s, "{j}");
        }
        assert!(Segmentation::parse("perfect", NoisyRates::default()).is_err());
    }
}
