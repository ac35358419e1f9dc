//! Organs, their classes and the parameters each was generated with.

use super::mesh::OrganMesh;
use parry3d::math::Vec3;
use serde::{Deserialize, Serialize};

/// Organ class, numbered as in docs/design.md#coordinates-units-classes-and-attachments (0 stem,
/// 1 leaf, 2 peduncle, 3 fruit).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrganClass {
    /// Main stem of a plant.
    Stem = 0,
    /// Leaf: petiole and blade.
    Leaf = 1,
    /// Fruit stalk joining a fruit to its stem.
    Peduncle = 2,
    /// Pepper fruit.
    Fruit = 3,
}

impl OrganClass {
    /// All classes in id order.
    pub const ALL: [OrganClass; 4] = [Self::Stem, Self::Leaf, Self::Peduncle, Self::Fruit];

    /// The numeric class id stored in point clouds.
    pub fn id(self) -> u8 {
        self as u8
    }

    /// The class for a numeric id.
    pub fn from_id(id: u8) -> Option<Self> {
        Self::ALL.get(id as usize).copied()
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Stem => "stem",
            Self::Leaf => "leaf",
            Self::Peduncle => "peduncle",
            Self::Fruit => "fruit",
        }
    }
}

/// Blade outline of a leaf.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BladeShape {
    /// Widest below the middle, rounded base.
    Ovate,
    /// Narrow, widest near the base, long taper.
    Lanceolate,
}

/// Fruit shape variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FruitShape {
    /// Blocky bell pepper with 3–4 lobes.
    Blocky,
    /// Elongated (lamuyo-like) pepper.
    Elongated,
}

/// The sampled parameters an organ was built from (angles in degrees, lengths in metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum OrganParams {
    /// A stem.
    Stem {
        /// Tip height above ground.
        height: f64,
        /// Radius at the base.
        base_radius: f64,
        /// Radius at the tip.
        tip_radius: f64,
        /// Largest lateral deviation of the axis, as a fraction of the height.
        curvature: f64,
        /// Node heights along the stem.
        node_heights: Vec<f64>,
    },
    /// A leaf.
    Leaf {
        /// Blade outline.
        shape: BladeShape,
        /// Blade length along the midrib.
        blade_length: f64,
        /// Largest blade width.
        blade_width: f64,
        /// Petiole length.
        petiole_length: f64,
        /// Petiole radius.
        petiole_radius: f64,
        /// Azimuth of the leaf about its stem, degrees from world x.
        azimuth_deg: f64,
        /// Petiole elevation above the horizontal.
        elevation_deg: f64,
        /// Midrib bend from base to tip.
        midrib_curvature_deg: f64,
        /// Downward rotation of the blade at its base.
        droop_deg: f64,
        /// Twist about the midrib, base to tip.
        twist_deg: f64,
        /// Margin curl as a fraction of the half-width.
        cupping: f64,
    },
    /// A peduncle.
    Peduncle {
        /// Length along its curve.
        length: f64,
        /// Tube radius.
        radius: f64,
        /// Azimuth about its stem, degrees from world x.
        azimuth_deg: f64,
    },
    /// A fruit.
    Fruit {
        /// Blocky or elongated.
        shape: FruitShape,
        /// Height along the fruit axis.
        height: f64,
        /// Largest diameter across the axis.
        width: f64,
        /// Number of lobes.
        lobes: u32,
        /// Relative lobe depth.
        lobe_depth: f64,
        /// Tilt of the axis from vertical.
        tilt_deg: f64,
    },
}

/// One plant organ: an instance of the scene with its place in the attachment graph.
#[derive(Clone, Debug, PartialEq)]
pub struct Organ {
    /// Instance id (index into the scene's organ list).
    pub id: u32,
    /// Organ class.
    pub class: OrganClass,
    /// Index of the plant (stem) this organ belongs to.
    pub plant: u32,
    /// Parent organ in the attachment graph (stems have none).
    pub parent: Option<u32>,
    /// Point where the organ attaches to its parent (for stems: the base on the ground).
    pub socket: Vec3,
    /// The organ's axis as a polyline: stem axis bottom→top, leaf petiole + midrib base→tip,
    /// peduncle base→fruit, fruit axis top→bottom.
    pub skeleton: Vec<Vec3>,
    /// Parameters it was generated with.
    pub params: OrganParams,
    /// Complete surface mesh, world frame.
    pub mesh: OrganMesh,
}

impl Organ {
    /// An organ that is no part of a plant but must sit in a scene's organ list: the robot's
    /// finger in the push renders, an occluding mesh in a posed observation. Class stem (it
    /// occludes, it is never a candidate), no plant, parent, socket or skeleton.
    pub fn foreign(id: u32, mesh: OrganMesh) -> Self {
        Organ {
            id,
            class: OrganClass::Stem,
            plant: u32::MAX,
            parent: None,
            socket: Vec3::ZERO,
            skeleton: Vec::new(),
            params: OrganParams::Stem {
                height: 0.0,
                base_radius: 0.0,
                tip_radius: 0.0,
                curvature: 0.0,
                node_heights: Vec::new(),
            },
            mesh,
        }
    }

    /// Area-weighted centroid of the complete mesh.
    pub fn centroid(&self) -> Vec3 {
        self.mesh.centroid()
    }

    /// Axis-aligned extent (max − min) of the complete mesh.
    pub fn extent(&self) -> Vec3 {
        let (lo, hi) = self.mesh.bounds();
        hi - lo
    }
}
