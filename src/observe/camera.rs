//! Pinhole cameras in the OpenCV convention (x right, y down, z forward), their sensor model
//! (stereo baseline, depth range), poses and the `cameras.json` file.
//!
//! Image coordinates: pixel column `a`, row `b` has its centre at `(a, b)`; a camera point
//! `(x, y, z)` projects to `(fx x / z + cx, fy y / z + cy)`. The presets put the principal point
//! at the image centre, `cx = (width − 1) / 2`, and take the focal lengths from the field of
//! view, `fx = (width / 2) / tan(hfov / 2)`.
//!
//! Poses are world-from-camera rigid transforms (nalgebra [`IsometryMatrix3`], the rotation kept
//! as its matrix so that `cameras.json` round-trips bit for bit): a camera point `p_c` lies at
//! `R p_c + t` in the world; the columns of `R` are the camera's x, y, z axes in world
//! coordinates and `t` is the optical centre.

use anyhow::{Result, bail};
use nalgebra::{IsometryMatrix3, Matrix3, Point3, Rotation3, Translation3, Vector3};
use parry3d::math::Vec3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Format tag of `cameras.json` files written by this version.
pub const CAMERAS_FORMAT: &str = "sgdor-cameras/1";

/// Largest deviation `‖RᵀR − I‖` (Frobenius) accepted for a rotation read from a file; the
/// nearest rotation is used in its place.
pub const ROTATION_TOLERANCE: f64 = 1e-4;

/// Pinhole intrinsics, pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x (pixel centres at integer coordinates).
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

impl Intrinsics {
    /// Intrinsics with the principal point at the image centre and focal lengths from the
    /// horizontal and vertical field of view (degrees).
    pub fn from_fov(width: u32, height: u32, hfov_deg: f64, vfov_deg: f64) -> Self {
        let f = |n: u32, fov: f64| (n as f64 / 2.0) / (fov.to_radians() / 2.0).tan();
        Self {
            width,
            height,
            fx: f(width, hfov_deg),
            fy: f(height, vfov_deg),
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
        }
    }

    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The camera-frame ray direction through pixel centre `(a, b)`, scaled to unit depth
    /// (`z = 1`), so that a point at depth `z` on it is `z` times this vector.
    pub fn ray(&self, a: u32, b: u32) -> Vector3<f64> {
        Vector3::new((a as f64 - self.cx) / self.fx, (b as f64 - self.cy) / self.fy, 1.0)
    }

    /// Projects a camera-frame point to image coordinates; `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        (p.z > 0.0).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// Checks the fields; the error names the bad one (`what` prefixes it).
    pub fn validate(&self, what: &str) -> Result<()> {
        if self.width == 0 || self.height == 0 || self.width > 8192 || self.height > 8192 {
            bail!("{what}: field `width`/`height`: {}×{} is outside 1–8192 pixels", self.width, self.height);
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{what}: field `{name}`: {v} must be a positive number of pixels");
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                bail!("{what}: field `{name}`: {v} is not finite");
            }
        }
        Ok(())
    }
}

/// A depth camera: intrinsics, stereo baseline (for the noise model) and depth range.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Stereo baseline, metres.
    pub baseline: f64,
    /// Nearest valid depth, metres.
    pub min_range: f64,
    /// Farthest valid depth, metres.
    pub max_range: f64,
}

impl Sensor {
    /// Checks the fields; the error names the bad one (`what` prefixes it).
    pub fn validate(&self, what: &str) -> Result<()> {
        self.intrinsics.validate(what)?;
        if !(self.baseline.is_finite() && self.baseline > 0.0 && self.baseline < 1.0) {
            bail!("{what}: field `baseline`: {} must lie in (0, 1) m", self.baseline);
        }
        if !(self.min_range.is_finite() && self.min_range > 0.0) {
            bail!("{what}: field `min_range`: {} must be positive", self.min_range);
        }
        if !(self.max_range.is_finite() && self.max_range > self.min_range && self.max_range <= 100.0) {
            bail!(
                "{what}: field `max_range`: {} must exceed min_range {} (at most 100 m)",
                self.max_range,
                self.min_range
            );
        }
        Ok(())
    }
}

/// The built-in cameras.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraPreset {
    /// Intel RealSense D405: 1280×720, 87°×58°, baseline 18 mm, range 0.07–0.5 m.
    D405,
    /// Intel RealSense D435: 848×480, 87°×58°, baseline 50 mm, range 0.2–3 m.
    D435,
}

impl CameraPreset {
    /// Every preset.
    pub const ALL: [CameraPreset; 2] = [Self::D405, Self::D435];

    /// Name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::D405 => "d405",
            Self::D435 => "d435",
        }
    }

    /// Default distance of `aisle` cameras from the facing row's centre line, metres: D405
    /// 0.4 (the row's stems inside its 0.5 m range), D435 0.6 (leaves reaching ~0.2 m toward the
    /// aisle beyond its 0.2 m minimum, the far row of a double row inside its 3 m range).
    pub fn aisle_distance(self) -> f64 {
        match self {
            Self::D405 => 0.4,
            Self::D435 => 0.6,
        }
    }

    /// The preset's sensor.
    pub fn sensor(self) -> Sensor {
        match self {
            Self::D405 => Sensor {
                intrinsics: Intrinsics::from_fov(1280, 720, 87.0, 58.0),
                baseline: 0.018,
                min_range: 0.07,
                max_range: 0.5,
            },
            Self::D435 => Sensor {
                intrinsics: Intrinsics::from_fov(848, 480, 87.0, 58.0),
                baseline: 0.050,
                min_range: 0.2,
                max_range: 3.0,
            },
        }
    }
}

impl fmt::Display for CameraPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for CameraPreset {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> Result<Self> {
        match Self::ALL.iter().find(|p| p.name() == s) {
            Some(p) => Ok(*p),
            None => bail!("unknown camera preset `{s}`; presets: d405, d435"),
        }
    }
}

/// A world-from-camera pose as stored in files: the rotation matrix row by row and the
/// optical centre.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRecord {
    /// `R` row-major; its columns are the camera's x (right), y (down), z (forward) axes.
    pub rotation: [[f64; 3]; 3],
    /// Optical centre, world metres.
    pub translation: [f64; 3],
}

impl PoseRecord {
    /// The record of `pose`.
    pub fn from_pose(pose: &IsometryMatrix3<f64>) -> Self {
        let m = pose.rotation.matrix();
        Self {
            rotation: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
            translation: pose.translation.vector.into(),
        }
    }

    /// The pose, trusting that the matrix is a rotation (as written by [`Self::from_pose`]).
    pub fn to_pose(&self) -> IsometryMatrix3<f64> {
        let m = Matrix3::from_fn(|r, c| self.rotation[r][c]);
        IsometryMatrix3::from_parts(
            Translation3::from(Vector3::from(self.translation)),
            Rotation3::from_matrix_unchecked(m),
        )
    }
}

/// Checks that `m` is a rotation within [`ROTATION_TOLERANCE`] and returns the nearest one;
/// the error is one line starting with `what`.
pub fn checked_rotation(m: &Matrix3<f64>, what: &str) -> Result<Rotation3<f64>> {
    if m.iter().any(|v| !v.is_finite()) {
        bail!("{what}: not finite");
    }
    let dev = (m.transpose() * m - Matrix3::identity()).norm();
    let det = m.determinant();
    if dev > ROTATION_TOLERANCE || det <= 0.0 {
        bail!(
            "{what}: not a rotation (‖RᵀR − I‖ = {dev:.3e}, det = {det:.6}; rows must be orthonormal within {ROTATION_TOLERANCE:e} with det +1)"
        );
    }
    Ok(Rotation3::from_matrix_eps(m, 1e-12, 100, Rotation3::identity()))
}

/// The OpenCV camera pose at `eye` looking at `target`, with `up` (world) pointing up in the
/// image as far as it can: the camera's y axis (down) is −`up` made perpendicular to the view.
/// `None` when `eye == target` or `up` is parallel to the view direction (within 1e-6).
pub fn look_at(eye: Vector3<f64>, target: Vector3<f64>, up: Vector3<f64>) -> Option<IsometryMatrix3<f64>> {
    let dir = target - eye;
    // Also rejects NaN norms (every comparison with NaN is false).
    let (dn, un) = (dir.norm(), up.norm());
    if dn.is_nan() || un.is_nan() || dn <= 1e-9 || un <= 1e-9 || dir.normalize().cross(&up.normalize()).norm() < 1e-6 {
        return None;
    }
    // nalgebra's frame: z = dir, x = hint × z, y = z × x, which with hint = −up is OpenCV's.
    Some(IsometryMatrix3::face_towards(&Point3::from(eye), &Point3::from(target), &(-up)))
}

/// Where a view came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ViewSource {
    /// An aisle-scan grid position.
    Aisle {
        /// −1: camera on the −y side looking along +y; +1: the +y side.
        side: i8,
        /// Grid column (along the row, ascending x).
        column: u32,
        /// Grid row (ascending height).
        row: u32,
    },
    /// The approach view of one query.
    Query {
        /// Fruit organ id.
        fruit: u32,
        /// Direction index k.
        direction: u32,
    },
    /// Entry of a view file's `[[view]]` list.
    File {
        /// Index in the list.
        entry: u32,
    },
}

/// One camera view: sensor and pose.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Preset the sensor came from (`None`: explicit intrinsics).
    pub preset: Option<CameraPreset>,
    /// The sensor.
    pub sensor: Sensor,
    /// World-from-camera pose.
    pub pose: IsometryMatrix3<f64>,
    /// Where the view came from.
    pub source: ViewSource,
}

impl View {
    /// Optical centre, world.
    pub fn eye(&self) -> Vector3<f64> {
        self.pose.translation.vector
    }

    /// Camera axes (x right, y down, z forward) in world coordinates, single precision for the
    /// renderer.
    pub fn axes_f32(&self) -> [Vec3; 3] {
        let m = self.pose.rotation.matrix();
        std::array::from_fn(|c| Vec3::new(m[(0, c)] as f32, m[(1, c)] as f32, m[(2, c)] as f32))
    }
}

/// One entry of `cameras.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraRecord {
    /// View index (also the index of its images).
    pub view: u32,
    /// Preset name, or null for explicit intrinsics.
    pub preset: Option<CameraPreset>,
    /// Intrinsics, stereo baseline and range.
    pub sensor: Sensor,
    /// World-from-camera pose.
    pub world_from_camera: PoseRecord,
    /// Where the view came from.
    pub source: ViewSource,
}

/// Contents of `cameras.json`: every view of one observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSet {
    /// Format tag, [`CAMERAS_FORMAT`].
    pub format: String,
    /// Always `"opencv"`: x right, y down, z forward; poses world-from-camera; pixel centres
    /// at integer image coordinates.
    pub convention: String,
    /// The views in index order.
    pub views: Vec<CameraRecord>,
}

impl CameraSet {
    /// The file record of `views`.
    pub fn new(views: &[View]) -> Self {
        Self {
            format: CAMERAS_FORMAT.to_string(),
            convention: "opencv".to_string(),
            views: views
                .iter()
                .enumerate()
                .map(|(i, v)| CameraRecord {
                    view: i as u32,
                    preset: v.preset,
                    sensor: v.sensor,
                    world_from_camera: PoseRecord::from_pose(&v.pose),
                    source: v.source.clone(),
                })
                .collect(),
        }
    }

    /// The views back (poses as stored).
    pub fn to_views(&self) -> Vec<View> {
        self.views
            .iter()
            .map(|r| View {
                preset: r.preset,
                sensor: r.sensor,
                pose: r.world_from_camera.to_pose(),
                source: r.source.clone(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_match_their_field_of_view() {
        let s = CameraPreset::D405.sensor().intrinsics;
        let hfov = 2.0 * ((s.width as f64 / 2.0) / s.fx).atan();
        let vfov = 2.0 * ((s.height as f64 / 2.0) / s.fy).atan();
        assert!((hfov.to_degrees() - 87.0).abs() < 1e-9 && (vfov.to_degrees() - 58.0).abs() < 1e-9);
        assert_eq!(s.cx, 639.5);
        assert!("d415".parse::<CameraPreset>().is_err());
        assert_eq!("d435".parse::<CameraPreset>().unwrap(), CameraPreset::D435);
    }

    #[test]
    fn look_at_is_opencv_and_projects_the_target_to_the_centre() {
        let eye = Vector3::new(0.1, -0.4, 0.6);
        let target = Vector3::new(0.1, 0.0, 0.6);
        let pose = look_at(eye, target, Vector3::z()).unwrap();
        let r = pose.rotation.matrix();
        // Looking along +y with z up: right = down × forward = (−z) × y = +x.
        assert!((r.column(0) - Vector3::x()).norm() < 1e-12, "{r}");
        assert!((r.column(1) + Vector3::z()).norm() < 1e-12);
        assert!((r.column(2) - Vector3::y()).norm() < 1e-12);
        let k = CameraPreset::D405.sensor().intrinsics;
        let pc = pose.inverse_transform_point(&Point3::from(target));
        let (u, v) = k.project(&pc).unwrap();
        assert!((u - k.cx).abs() < 1e-9 && (v - k.cy).abs() < 1e-9);
        // A point above the target appears higher in the image (smaller row).
        let above = pose.inverse_transform_point(&Point3::new(0.1, 0.0, 0.7));
        assert!(k.project(&above).unwrap().1 < k.cy);
        assert!(look_at(eye, eye, Vector3::z()).is_none());
        assert!(look_at(eye, eye + Vector3::z(), Vector3::z()).is_none());
    }

    #[test]
    fn rotation_check_rejects_non_orthonormal() {
        let ok = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        assert!(checked_rotation(&ok, "x").is_ok());
        let bad = Matrix3::new(1.0, 0.2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let e = checked_rotation(&bad, "f: field `view[0].rotation`").unwrap_err().to_string();
        assert!(e.starts_with("f: field `view[0].rotation`: not a rotation") && !e.contains('\n'), "{e}");
        let mirror = Matrix3::new(-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(checked_rotation(&mirror, "x").is_err());
    }
}
