//! Binary little-endian PLY files: the labelled point cloud (`cloud.ply`) and the organ meshes
//! with per-face instance ids (`meshes.ply`). Parsing and writing go through `ply-rs-bw`.
//!
//! `cloud.ply` vertex properties: `x y z` float32, `instance` uint32, `class` uint8, `shoot` uint8.
//! `meshes.ply`: vertex `x y z` float32; face `vertex_indices` (list uint8 uint32), `instance`
//! uint32, `part` uint8 (leaf: 0 petiole, 1 inner blade, 2 outer blade).
//!
//! The readers accept any PLY encoding and numeric type for these properties (a robot's own
//! instance-segmented cloud may store doubles or signed ids); `class` and `shoot` are optional.

use super::sample::PointCloud;
use anyhow::{Context, Result, bail};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult, PropertyDef, PropertyType,
    ScalarType,
};
use ply_rs_bw::writer::Writer;
use std::io::{BufRead, BufReader, Cursor};
use std::path::Path;

/// Largest coordinate magnitude a reader accepts, metres: far beyond any canopy, small enough
/// that squared distances and products of coordinates stay finite and exact enough in `f32`.
pub const MAX_COORDINATE: f32 = 1000.0;

/// A `ply-rs` error on one line: its message and the causes it appends on further lines,
/// joined by "; " (found by the fuzz run of tests/fuzz.rs).
fn one_line(e: &dyn std::fmt::Display) -> String {
    e.to_string().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; ")
}

/// Refuses bytes after the last element the header declares (a header count smaller than its
/// payload would otherwise be read short without a word). ASCII files may end in whitespace.
fn check_no_trailing_payload<R: BufRead>(reader: &mut Reader<R>, header: &Header, name: &str) -> Result<()> {
    let rest = reader.get_mut().fill_buf().map_err(|e| anyhow::anyhow!("{name}: cannot read: {e}"))?;
    let extra = match header.encoding {
        Encoding::Ascii => rest.iter().any(|b| !b.is_ascii_whitespace()),
        _ => !rest.is_empty(),
    };
    if extra {
        let counts: Vec<String> = header.elements.iter().map(|(n, d)| format!("{} {n}", d.count)).collect();
        bail!(
            "{name}: data after the {} the header declares (header count smaller than the payload?)",
            counts.join(" and ")
        );
    }
    Ok(())
}

/// Refuses a coordinate that is not finite or lies beyond [`MAX_COORDINATE`].
fn check_coordinates(xyz: &[f32; 3], what: &str, name: &str) -> Result<()> {
    if let Some(c) = xyz.iter().find(|c| !c.is_finite()) {
        bail!("{name}: {what}: coordinate {c} is not finite");
    }
    if let Some(c) = xyz.iter().find(|c| c.abs() > MAX_COORDINATE) {
        bail!("{name}: {what}: coordinate {c} is beyond the allowed ±{MAX_COORDINATE} m");
    }
    Ok(())
}

fn scalar(name: &str, t: ScalarType) -> PropertyDef {
    PropertyDef::new(name.to_string(), PropertyType::Scalar(t))
}

fn as_f64(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

/// Converts an integer-valued property; `None` for floats, negatives or lists.
fn as_u32(p: &Property) -> Option<u32> {
    match *p {
        Property::Char(v) => u32::try_from(v).ok(),
        Property::UChar(v) => Some(v as u32),
        Property::Short(v) => u32::try_from(v).ok(),
        Property::UShort(v) => Some(v as u32),
        Property::Int(v) => u32::try_from(v).ok(),
        Property::UInt(v) => Some(v),
        _ => None,
    }
}

#[derive(Default)]
struct CloudVertex {
    xyz: [f32; 3],
    instance: Option<u32>,
    class: Option<u8>,
    shoot: u8,
    bad: Option<&'static str>,
}

impl PropertyAccess for CloudVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, key: &str, p: Property) -> PropertyAccessResult {
        match key {
            "x" | "y" | "z" => {
                let i = (key.as_bytes()[0] - b'x') as usize;
                match as_f64(&p) {
                    Some(v) => self.xyz[i] = v as f32,
                    None => self.bad = Some("coordinate is not a number"),
                }
            }
            "instance" => match as_u32(&p) {
                Some(v) => self.instance = Some(v),
                None => self.bad = Some("`instance` is not a non-negative integer"),
            },
            "class" => match as_u32(&p).and_then(|v| u8::try_from(v).ok()) {
                Some(v) => self.class = Some(v),
                None => self.bad = Some("`class` is not an integer 0–255"),
            },
            "shoot" => self.shoot = as_u32(&p).map(|v| (v != 0) as u8).unwrap_or(0),
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
    fn get_float(&self, key: &str) -> Option<f32> {
        match key {
            "x" => Some(self.xyz[0]),
            "y" => Some(self.xyz[1]),
            "z" => Some(self.xyz[2]),
            _ => None,
        }
    }
    fn get_uint(&self, key: &str) -> Option<u32> {
        (key == "instance").then_some(self.instance.unwrap_or(0))
    }
    fn get_uchar(&self, key: &str) -> Option<u8> {
        match key {
            "class" => self.class,
            "shoot" => Some(self.shoot),
            _ => None,
        }
    }
}

/// A cloud read from disk whose `class` property may be missing (a robot's segmented cloud).
pub struct LoadedCloud {
    /// The points; `class` is all zeros when `has_class` is false.
    pub cloud: PointCloud,
    /// Whether the file carried a `class` property.
    pub has_class: bool,
}

/// Encodes a point cloud as binary little-endian PLY.
pub fn cloud_to_ply_bytes(cloud: &PointCloud) -> Result<Vec<u8>> {
    let mut header = Header::new();
    header.encoding = Encoding::BinaryLittleEndian;
    header.comments.push(format!("sgdor {} labelled organ point cloud", env!("CARGO_PKG_VERSION")));
    let mut v = ElementDef::new("vertex".to_string());
    for (name, t) in [
        ("x", ScalarType::Float),
        ("y", ScalarType::Float),
        ("z", ScalarType::Float),
        ("instance", ScalarType::UInt),
        ("class", ScalarType::UChar),
        ("shoot", ScalarType::UChar),
    ] {
        v.properties.add(scalar(name, t));
    }
    v.count = cloud.len();
    header.elements.add(v.clone());
    let rows: Vec<CloudVertex> = (0..cloud.len())
        .map(|i| CloudVertex {
            xyz: cloud.points[i],
            instance: Some(cloud.instance[i]),
            class: Some(cloud.class[i]),
            shoot: cloud.shoot[i],
            bad: None,
        })
        .collect();
    let w = Writer::<CloudVertex>::new();
    let mut out = Vec::with_capacity(64 + cloud.len() * 18);
    w.write_header(&mut out, &header)?;
    w.write_payload_of_element(&mut out, &rows, &v, &header)?;
    Ok(out)
}

/// Decodes a point cloud PLY. `name` is used in error messages (usually the file path).
pub fn cloud_from_ply_bytes(bytes: &[u8], name: &str) -> Result<LoadedCloud> {
    let parser = Parser::<CloudVertex>::new();
    let mut reader = Reader::new(BufReader::new(Cursor::new(bytes)));
    let header = parser
        .read_header(&mut reader)
        .map_err(|e| anyhow::anyhow!("{name}: malformed PLY header: {}", one_line(&e)))?;
    let Some(def) = header.elements.get("vertex") else {
        bail!("{name}: PLY has no `vertex` element");
    };
    for needed in ["x", "y", "z", "instance"] {
        if !def.properties.contains_key(needed) {
            bail!("{name}: PLY vertex element lacks the `{needed}` property");
        }
    }
    let has_class = def.properties.contains_key("class");
    let rows = parser
        .read_payload_for_element(&mut reader, def, &header)
        .map_err(|e| anyhow::anyhow!("{name}: truncated or malformed PLY payload: {}", one_line(&e)))?;
    if header.elements.len() == 1 {
        check_no_trailing_payload(&mut reader, &header, name)?;
    }
    let mut cloud = PointCloud::default();
    for (i, r) in rows.into_iter().enumerate() {
        if let Some(why) = r.bad {
            bail!("{name}: vertex {i}: {why}");
        }
        check_coordinates(&r.xyz, &format!("vertex {i}"), name)?;
        cloud.points.push(r.xyz);
        cloud.instance.push(r.instance.unwrap_or(0));
        cloud.class.push(r.class.unwrap_or(0));
        cloud.shoot.push(r.shoot);
    }
    Ok(LoadedCloud { cloud, has_class })
}

/// Reads a point cloud PLY file.
pub fn read_cloud(path: &Path) -> Result<LoadedCloud> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    cloud_from_ply_bytes(&bytes, &path.display().to_string())
}

/// The meshes of a scene as one indexed triangle soup with per-face instance and part.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneMeshes {
    /// Vertex positions.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles.
    pub faces: Vec<[u32; 3]>,
    /// Instance (organ) id per face.
    pub instance: Vec<u32>,
    /// Part code per face.
    pub part: Vec<u8>,
}

#[derive(Default)]
struct MeshVertex([f32; 3]);

impl PropertyAccess for MeshVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, key: &str, p: Property) -> PropertyAccessResult {
        let i = match key {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        self.0[i] = as_f64(&p).unwrap_or(f64::NAN) as f32;
        PropertyAccessResult::Set
    }
    fn get_float(&self, key: &str) -> Option<f32> {
        match key {
            "x" => Some(self.0[0]),
            "y" => Some(self.0[1]),
            "z" => Some(self.0[2]),
            _ => None,
        }
    }
}

#[derive(Default)]
struct MeshFace {
    indices: Vec<u32>,
    instance: u32,
    part: u8,
}

impl PropertyAccess for MeshFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, key: &str, p: Property) -> PropertyAccessResult {
        match (key, p) {
            ("vertex_indices", Property::ListUInt(v)) => self.indices = v,
            ("vertex_indices", Property::ListInt(v)) => {
                // A negative index becomes one past any vertex, so the index check refuses it.
                self.indices = v.into_iter().map(|i| u32::try_from(i).unwrap_or(u32::MAX)).collect()
            }
            ("instance", p) => self.instance = as_u32(&p).unwrap_or(u32::MAX),
            ("part", p) => self.part = as_u32(&p).unwrap_or(0) as u8,
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
    fn get_list_uint(&self, key: &str) -> Option<&[u32]> {
        (key == "vertex_indices").then_some(&self.indices[..])
    }
    fn get_uint(&self, key: &str) -> Option<u32> {
        (key == "instance").then_some(self.instance)
    }
    fn get_uchar(&self, key: &str) -> Option<u8> {
        (key == "part").then_some(self.part)
    }
}

/// Encodes scene meshes as binary little-endian PLY.
pub fn meshes_to_ply_bytes(m: &SceneMeshes) -> Result<Vec<u8>> {
    let mut header = Header::new();
    header.encoding = Encoding::BinaryLittleEndian;
    header.comments.push(format!("sgdor {} organ meshes, per-face instance id", env!("CARGO_PKG_VERSION")));
    let mut v = ElementDef::new("vertex".to_string());
    for name in ["x", "y", "z"] {
        v.properties.add(scalar(name, ScalarType::Float));
    }
    v.count = m.vertices.len();
    let mut f = ElementDef::new("face".to_string());
    f.properties
        .add(PropertyDef::new("vertex_indices".to_string(), PropertyType::List(ScalarType::UChar, ScalarType::UInt)));
    f.properties.add(scalar("instance", ScalarType::UInt));
    f.properties.add(scalar("part", ScalarType::UChar));
    f.count = m.faces.len();
    header.elements.add(v.clone());
    header.elements.add(f.clone());
    let verts: Vec<MeshVertex> = m.vertices.iter().map(|p| MeshVertex(*p)).collect();
    let faces: Vec<MeshFace> = (0..m.faces.len())
        .map(|i| MeshFace { indices: m.faces[i].to_vec(), instance: m.instance[i], part: m.part[i] })
        .collect();
    let mut out = Vec::with_capacity(128 + m.vertices.len() * 12 + m.faces.len() * 18);
    Writer::<MeshVertex>::new().write_header(&mut out, &header)?;
    Writer::<MeshVertex>::new().write_payload_of_element(&mut out, &verts, &v, &header)?;
    Writer::<MeshFace>::new().write_payload_of_element(&mut out, &faces, &f, &header)?;
    Ok(out)
}

/// Decodes a scene-meshes PLY, checking indices and coordinates.
pub fn meshes_from_ply_bytes(bytes: &[u8], name: &str) -> Result<SceneMeshes> {
    let mut reader = Reader::new(BufReader::new(Cursor::new(bytes)));
    let vp = Parser::<MeshVertex>::new();
    let fp = Parser::<MeshFace>::new();
    let header =
        vp.read_header(&mut reader).map_err(|e| anyhow::anyhow!("{name}: malformed PLY header: {}", one_line(&e)))?;
    let mut out = SceneMeshes::default();
    let mut saw_faces = false;
    for (_, def) in &header.elements {
        match def.name.as_str() {
            "vertex" => {
                let rows = vp
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| anyhow::anyhow!("{name}: truncated or malformed PLY payload: {}", one_line(&e)))?;
                out.vertices = rows.into_iter().map(|r| r.0).collect();
            }
            "face" => {
                if !def.properties.contains_key("instance") {
                    bail!("{name}: PLY face element lacks the `instance` property");
                }
                saw_faces = true;
                let rows = fp
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| anyhow::anyhow!("{name}: truncated or malformed PLY payload: {}", one_line(&e)))?;
                for (i, r) in rows.into_iter().enumerate() {
                    let [a, b, c] = r.indices[..] else { bail!("{name}: face {i} is not a triangle") };
                    out.faces.push([a, b, c]);
                    out.instance.push(r.instance);
                    out.part.push(r.part);
                }
            }
            other => bail!("{name}: unexpected PLY element `{other}`"),
        }
    }
    if !saw_faces {
        bail!("{name}: PLY has no `face` element");
    }
    check_no_trailing_payload(&mut reader, &header, name)?;
    let n = out.vertices.len() as u32;
    for (i, v) in out.vertices.iter().enumerate() {
        check_coordinates(v, &format!("vertex {i}"), name)?;
    }
    if let Some(i) = out.faces.iter().position(|f| f.iter().any(|&k| k >= n)) {
        bail!("{name}: face {i} indexes a vertex beyond the {n} stored");
    }
    Ok(out)
}

/// Reads a scene-meshes PLY file.
pub fn read_meshes(path: &Path) -> Result<SceneMeshes> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    meshes_from_ply_bytes(&bytes, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_cloud() -> PointCloud {
        PointCloud {
            points: vec![[0.1, -0.2, 0.3], [1.5e-3, 7.0, -0.0], [f32::MIN_POSITIVE, 2.0, 3.0]],
            instance: vec![0, 0, 7],
            class: vec![0, 1, 3],
            shoot: vec![0, 1, 0],
        }
    }

    #[test]
    fn cloud_round_trips_exactly() {
        let c = sample_cloud();
        let bytes = cloud_to_ply_bytes(&c).unwrap();
        let back = cloud_from_ply_bytes(&bytes, "t").unwrap();
        assert!(back.has_class);
        assert_eq!(back.cloud, c);
        assert_eq!(cloud_to_ply_bytes(&back.cloud).unwrap(), bytes);
    }

    #[test]
    fn truncated_cloud_is_an_error() {
        let bytes = cloud_to_ply_bytes(&sample_cloud()).unwrap();
        let err = cloud_from_ply_bytes(&bytes[..bytes.len() - 5], "cloud.ply").err().unwrap().to_string();
        assert!(err.contains("cloud.ply") && err.contains("truncated"), "{err}");
        let err =
            cloud_from_ply_bytes(b"ply\nformat binary_little_endian 1.0\nelem", "x.ply").err().unwrap().to_string();
        assert!(err.contains("x.ply"), "{err}");
    }

    #[test]
    fn meshes_round_trip_exactly() {
        let m = SceneMeshes {
            vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.25], [0.5, 0.5, 0.5]],
            faces: vec![[0, 1, 2], [1, 3, 2]],
            instance: vec![4, 9],
            part: vec![0, 2],
        };
        let bytes = meshes_to_ply_bytes(&m).unwrap();
        assert_eq!(meshes_from_ply_bytes(&bytes, "m").unwrap(), m);
        assert!(meshes_from_ply_bytes(&bytes[..bytes.len() - 3], "m.ply").is_err());
    }

    #[test]
    fn cloud_without_class_is_accepted() {
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nproperty int instance\nend_header\n0 0 0 3\n1 2 3 4\n";
        let c = cloud_from_ply_bytes(ascii, "robot.ply").unwrap();
        assert!(!c.has_class);
        assert_eq!(c.cloud.instance, vec![3, 4]);
        assert_eq!(c.cloud.points[1], [1.0, 2.0, 3.0]);
        let bad = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty int instance\nend_header\n0 0 0 -1\n";
        assert!(cloud_from_ply_bytes(bad, "r.ply").err().unwrap().to_string().contains("instance"));
    }
}
