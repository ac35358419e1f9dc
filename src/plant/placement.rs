//! Collision checks for organ placement: a broad phase over accepted organs' AABBs (parry's BVH),
//! then a narrow phase with parry's exact intersection tests.
//!
//! Rules: organs of different plants must not intersect; a fruit must not intersect anything
//! except its own peduncle. Organs of one plant may touch (leaves overlap in real canopies).
//! Fruits are tested as their convex hull, a solid that contains the fruit, so a leaf cannot hide
//! inside a fruit unnoticed and the check is conservative.

use super::mesh::OrganMesh;
use super::organ::OrganClass;
use parry3d::bounding_volume::Aabb;
use parry3d::math::Pose;
use parry3d::math::Vec3;
use parry3d::partitioning::Bvh;
use parry3d::shape::{ConvexPolyhedron, Shape, TriMesh};
use std::cell::OnceCell;

/// An organ's collision proxy.
pub enum Proxy {
    /// Surface mesh (stems, leaves, peduncles).
    Mesh(LazyTriMesh),
    /// Solid convex hull (fruits).
    Hull(ConvexPolyhedron),
}

/// A surface mesh whose parry [`TriMesh`] (and the triangle BVH parry builds with it, the most
/// expensive part of placement) is built on its first narrow-phase test: most organs (leaves of
/// one plant, which may touch) never have one. Built or not, it is the same mesh.
pub struct LazyTriMesh {
    vertices: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    mesh: OnceCell<Box<TriMesh>>,
}

impl LazyTriMesh {
    /// The mesh of `mesh`, or `None` where parry's [`TriMesh::new`] would refuse it (no faces:
    /// the only refusal without topology flags).
    fn new(mesh: &OrganMesh) -> Option<Self> {
        if mesh.faces.is_empty() {
            return None;
        }
        Some(Self { vertices: mesh.vertices.clone(), faces: mesh.faces.clone(), mesh: OnceCell::new() })
    }

    /// The parry mesh, built on first use.
    fn get(&self) -> Option<&TriMesh> {
        if self.mesh.get().is_none() {
            let m = TriMesh::new(self.vertices.clone(), self.faces.clone()).ok()?;
            let _ = self.mesh.set(Box::new(m));
        }
        self.mesh.get().map(|m| &**m)
    }
}

impl Proxy {
    /// Builds the proxy for an organ of `class`; `None` for a degenerate mesh.
    pub fn new(class: OrganClass, mesh: &OrganMesh) -> Option<Self> {
        match class {
            OrganClass::Fruit => ConvexPolyhedron::from_convex_hull(&mesh.vertices).map(Proxy::Hull),
            _ => LazyTriMesh::new(mesh).map(Proxy::Mesh),
        }
    }

    /// The shape to test; `None` only for a mesh parry refuses, which [`Proxy::new`] rules out.
    fn shape(&self) -> Option<&dyn Shape> {
        match self {
            Proxy::Mesh(m) => m.get().map(|m| m as &dyn Shape),
            Proxy::Hull(h) => Some(h),
        }
    }
}

/// What [`Placement::admit`] found.
pub enum Admission {
    /// Collision-free; the organ's proxy.
    Free(Box<Proxy>),
    /// It intersects an organ it must keep apart from.
    Collides,
    /// Its mesh makes no proxy.
    Degenerate,
}

/// An organ proposed for placement.
pub struct Candidate<'a> {
    /// Plant index.
    pub plant: u32,
    /// Class.
    pub class: OrganClass,
    /// Id the organ will get, if accepted.
    pub id: u32,
    /// Parent id.
    pub parent: Option<u32>,
    /// Its mesh.
    pub mesh: &'a OrganMesh,
}

struct Placed {
    plant: u32,
    class: OrganClass,
    id: u32,
    parent: Option<u32>,
    proxy: Proxy,
}

/// The accepted organs of a scene under construction.
#[derive(Default)]
pub struct Placement {
    bvh: Bvh,
    placed: Vec<Placed>,
}

fn aabb_of(mesh: &OrganMesh) -> Aabb {
    let (lo, hi) = mesh.bounds();
    Aabb::new(lo, hi)
}

/// What the separation rules look at of one organ.
#[derive(Clone, Copy)]
struct Kin {
    plant: u32,
    class: OrganClass,
    id: u32,
    parent: Option<u32>,
}

/// Whether two organs must be kept apart.
fn must_separate(a: Kin, b: Kin) -> bool {
    if a.parent == Some(b.id) || b.parent == Some(a.id) {
        return false;
    }
    a.plant != b.plant || a.class == OrganClass::Fruit || b.class == OrganClass::Fruit
}

impl Placement {
    /// Whether the candidates (placed together, e.g. a peduncle and its fruit) collide with any
    /// accepted organ under the rules above. Candidates are not tested against each other.
    pub fn collides(&self, candidates: &[(Candidate<'_>, &Proxy)]) -> bool {
        candidates.iter().any(|(c, proxy)| self.collides_one(c, proxy))
    }

    /// Whether one candidate collides with any accepted organ under the rules above.
    pub fn collides_one(&self, c: &Candidate<'_>, proxy: &Proxy) -> bool {
        let aabb = aabb_of(c.mesh);
        for leaf in self.bvh.intersect_aabb(&aabb) {
            let p = &self.placed[leaf as usize];
            let a = Kin { plant: c.plant, class: c.class, id: c.id, parent: c.parent };
            let b = Kin { plant: p.plant, class: p.class, id: p.id, parent: p.parent };
            if !must_separate(a, b) {
                continue;
            }
            if shapes_intersect(proxy, &p.proxy) {
                return true;
            }
        }
        false
    }

    /// Whether a candidate can be placed, with its proxy if so.
    pub fn admit(&self, c: &Candidate<'_>) -> Admission {
        match Proxy::new(c.class, c.mesh) {
            None => Admission::Degenerate,
            Some(p) if self.collides_one(c, &p) => Admission::Collides,
            Some(p) => Admission::Free(Box::new(p)),
        }
    }

    /// Records an accepted organ.
    pub fn insert(&mut self, c: &Candidate<'_>, proxy: Proxy) {
        let index = self.placed.len() as u32;
        self.bvh.insert(aabb_of(c.mesh), index);
        self.placed.push(Placed { plant: c.plant, class: c.class, id: c.id, parent: c.parent, proxy });
    }
}

/// Whether two organ meshes intersect (surface against surface, or against a fruit's hull).
/// Used by tests and diagnostics to check a finished scene independently of the generator's order.
pub fn organs_intersect(a_class: OrganClass, a: &OrganMesh, b_class: OrganClass, b: &OrganMesh) -> bool {
    let (Some(pa), Some(pb)) = (Proxy::new(a_class, a), Proxy::new(b_class, b)) else {
        return true;
    };
    shapes_intersect(&pa, &pb)
}

/// parry's intersection test, asked both ways round: between two triangle meshes it is not
/// symmetric (two crossing leaf blades of a dense greenhouse scene tested intersecting one way
/// and free the other), so a pair counts as intersecting when either order says so. An
/// unsupported pair counts as intersecting: the check must stay conservative.
fn shapes_intersect(a: &Proxy, b: &Proxy) -> bool {
    let (Some(a), Some(b)) = (a.shape(), b.shape()) else {
        return true;
    };
    let test = |x: &dyn Shape, y: &dyn Shape| {
        parry3d::query::intersection_test(&Pose::IDENTITY, x, &Pose::IDENTITY, y)
            .map(|h| h.intersecting)
            .unwrap_or(true)
    };
    test(a, b) || test(b, a)
}
