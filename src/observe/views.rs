//! View sets: where the cameras of an observation stand.
//!
//! * `aisle`: a grid of cameras on the aisle side of the strip, all looking horizontally across
//!   the row (along +y from the −y side; along −y from the +y side with `sides = "both"`). The
//!   camera plane lies [`AisleParams::distance`] from the centre line of the row that faces the
//!   aisle (the mean base y of the stems within [`ROW_BAND`] of the outermost stem on that side).
//!   Grid positions run along x over the scene's organ bounds and over height from its lowest to
//!   its highest vertex, evenly spaced with at most `spacing_along` / `spacing_height` between
//!   neighbours, end points included (one position at the centre when the extent is shorter).
//!   Defaults: distance per camera ([`CameraPreset::aisle_distance`]: D405 0.4 m, inside its
//!   0.5 m range for the facing row's stems; D435 0.6 m, so that leaves reaching ~0.2 m toward
//!   the aisle stay beyond its 0.2 m minimum), spacing 0.3 m both ways (neighbouring D405 views
//!   overlap by more than half at the row's centre line, where one view spans 0.76 m × 0.44 m).
//! * `query`: one camera per query (fruit i, direction k with labelled union U_ik ≥
//!   `min_union`, 0.3 by default, from the scene's z-buffer labels), at the fruit centroid plus
//!   `distance` (0.4 m) along d_k, looking at the centroid: the robot's approach view.
//! * A TOML file with any of an `[aisle]` table, a `[query]` table and a `[[view]]` list (in
//!   that order in the view index). A `[[view]]` has `position` and either `look_at` (with an
//!   optional `up`, default world +z) or `rotation` (world-from-camera, row-major, columns the
//!   camera's x right, y down, z forward axes); optionally `camera` (a preset name) or `sensor`
//!   (explicit, as in `cameras.json`); by default the `--camera` preset.
//!
//! Image "up" follows world +z except for vertical views (looking straight up or down), whose
//! image up is world +y.

use super::camera::{CameraPreset, Sensor, View, ViewSource, checked_rotation, look_at};
use crate::dataset::config::toml_error_line;
use crate::occlusion::{K, SceneLabels};
use crate::plant::{OrganClass, Scene};
use anyhow::{Context, Result, bail};
use nalgebra::{IsometryMatrix3, Matrix3, Translation3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Stems whose base lies within this distance (y, metres) of the outermost stem on a side form
/// the row facing that side's aisle.
pub const ROW_BAND: f64 = 0.1;

/// Which aisle sides carry cameras.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AisleSides {
    /// The −y side only.
    One,
    /// The −y side, then the +y side.
    Both,
}

/// Aisle-scan grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AisleParams {
    /// One side or both.
    pub sides: AisleSides,
    /// Distance of the camera plane from the facing row's centre line, metres (absent: the
    /// camera's [`CameraPreset::aisle_distance`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
    /// Largest spacing of grid positions along the row, metres.
    pub spacing_along: f64,
    /// Largest spacing of grid positions over height, metres.
    pub spacing_height: f64,
}

impl Default for AisleParams {
    fn default() -> Self {
        Self { sides: AisleSides::One, distance: None, spacing_along: 0.3, spacing_height: 0.3 }
    }
}

impl AisleParams {
    /// The camera-plane distance with `camera`'s default filled in.
    pub fn distance_for(&self, camera: CameraPreset) -> f64 {
        self.distance.unwrap_or(camera.aisle_distance())
    }
}

/// Query approach views.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QueryParams {
    /// Camera distance from the fruit centroid along d_k, metres.
    pub distance: f64,
    /// Smallest labelled union U_ik of a query.
    pub min_union: f64,
}

impl Default for QueryParams {
    fn default() -> Self {
        Self { distance: 0.4, min_union: 0.3 }
    }
}

/// One explicit view of a view file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileView {
    /// Optical centre, world metres.
    pub position: [f64; 3],
    /// Point the optical axis passes through (or give `rotation`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub look_at: Option<[f64; 3]>,
    /// World direction that appears up in the image, with `look_at` (default +z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<[f64; 3]>,
    /// World-from-camera rotation, row-major (or give `look_at`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[[f64; 3]; 3]>,
    /// Camera preset of this view (default: the `--camera` preset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraPreset>,
    /// Explicit sensor (instead of a preset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<Sensor>,
}

/// A resolved view set (what `settings.json` records).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewSet {
    /// Aisle-scan grid, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aisle: Option<AisleParams>,
    /// Query approach views, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub query: Option<QueryParams>,
    /// Explicit views.
    #[serde(default, rename = "view", skip_serializing_if = "Vec::is_empty")]
    pub views: Vec<FileView>,
}

impl ViewSet {
    /// The named set (`aisle`, `aisle-both`, `query`) or the view file at `arg`.
    pub fn from_arg(arg: &str) -> Result<Self> {
        match arg {
            "aisle" => Ok(Self { aisle: Some(AisleParams::default()), ..Self::default() }),
            "aisle-both" => Ok(Self {
                aisle: Some(AisleParams { sides: AisleSides::Both, ..AisleParams::default() }),
                ..Self::default()
            }),
            "query" => Ok(Self { query: Some(QueryParams::default()), ..Self::default() }),
            path => {
                let p = Path::new(path);
                if !p.is_file() {
                    return Err(crate::error::SettingError::new(
                        crate::error::Setting::Views,
                        format!("`{path}` is not aisle, aisle-both, query or a view file"),
                    )
                    .into());
                }
                let text = std::fs::read_to_string(p).with_context(|| format!("{path}: cannot read"))?;
                Self::parse(&text, path)
            }
        }
    }

    /// Parses and validates a view file's text; `name` appears in errors.
    pub fn parse(text: &str, name: &str) -> Result<Self> {
        let set: Self = toml::from_str(text).map_err(|e| anyhow::anyhow!(toml_error_line(name, text, &e)))?;
        set.validate(name)?;
        Ok(set)
    }

    /// Checks every field, and that the set has at least one source of views.
    pub fn validate(&self, name: &str) -> Result<()> {
        if self.aisle.is_none() && self.query.is_none() && self.views.is_empty() {
            bail!("{name}: empty view set (give an [aisle] table, a [query] table or [[view]] entries)");
        }
        if let Some(a) = &self.aisle {
            for (field, v, lo) in [
                ("distance", a.distance.unwrap_or(1.0), 0.01),
                ("spacing_along", a.spacing_along, 0.01),
                ("spacing_height", a.spacing_height, 0.01),
            ] {
                if !(v.is_finite() && v >= lo && v <= 10.0) {
                    bail!("{name}: field `aisle.{field}`: {v} is outside [{lo}, 10] m");
                }
            }
        }
        if let Some(q) = &self.query {
            if !(q.distance.is_finite() && q.distance >= 0.01 && q.distance <= 10.0) {
                bail!("{name}: field `query.distance`: {} is outside [0.01, 10] m", q.distance);
            }
            if !(q.min_union.is_finite() && (0.0..=1.0).contains(&q.min_union)) {
                bail!("{name}: field `query.min_union`: {} is outside [0, 1]", q.min_union);
            }
        }
        for i in 0..self.views.len() {
            self.file_view(i, CameraPreset::D405, name)?;
        }
        Ok(())
    }

    /// The set with every camera-dependent default filled in (what `settings.json` records).
    pub fn resolved(mut self, camera: CameraPreset) -> Self {
        if let Some(a) = &mut self.aisle {
            a.distance = Some(a.distance_for(camera));
        }
        self
    }

    /// Whether the set needs the scene's occlusion labels (query views).
    pub fn needs_labels(&self) -> bool {
        self.query.is_some()
    }

    /// Explicit view `i` as a camera (`camera`: the default preset).
    fn file_view(&self, i: usize, camera: CameraPreset, name: &str) -> Result<View> {
        let v = &self.views[i];
        let field = |f: &str| format!("{name}: field `view[{i}].{f}`");
        let pos = Vector3::from(v.position);
        if pos.iter().any(|c| !c.is_finite()) {
            bail!("{}: not finite", field("position"));
        }
        let pose = match (v.look_at, v.rotation) {
            (Some(t), None) => {
                if v.up.is_some_and(|u| u.iter().any(|c| !c.is_finite())) {
                    bail!("{}: not finite", field("up"));
                }
                let up = Vector3::from(v.up.unwrap_or([0.0, 0.0, 1.0]));
                let t = Vector3::from(t);
                if t.iter().any(|c| !c.is_finite()) {
                    bail!("{}: not finite", field("look_at"));
                }
                match look_at(pos, t, up) {
                    Some(p) => p,
                    None => bail!("{}: equals `position` or lies along `up` from it", field("look_at")),
                }
            }
            (None, Some(r)) => {
                if v.up.is_some() {
                    bail!("{}: only with `look_at`", field("up"));
                }
                let m = Matrix3::from_fn(|r_, c| r[r_][c]);
                let rot = checked_rotation(&m, &field("rotation"))?;
                IsometryMatrix3::from_parts(Translation3::from(pos), rot)
            }
            (Some(_), Some(_)) => bail!("{}: give `look_at` or `rotation`, not both", field("rotation")),
            (None, None) => bail!("{}: missing (give `look_at` or `rotation`)", field("look_at")),
        };
        let (preset, sensor) = match (v.camera, v.sensor) {
            (Some(_), Some(_)) => bail!("{}: give `camera` or `sensor`, not both", field("sensor")),
            (None, Some(s)) => {
                s.validate(&field("sensor"))?;
                (None, s)
            }
            (c, None) => {
                let p = c.unwrap_or(camera);
                (Some(p), p.sensor())
            }
        };
        Ok(View { preset, sensor, pose, source: ViewSource::File { entry: i as u32 } })
    }

    /// The views of this set for `scene` with default camera `camera`, in index order: aisle
    /// grid (per side, by row of height then column), query views (fruit id, then k), then the
    /// explicit list. `labels`: the z-buffer labels, needed by query views.
    pub fn views_for(&self, scene: &Scene, labels: Option<&SceneLabels>, camera: CameraPreset) -> Result<Vec<View>> {
        let mut out = Vec::new();
        if let Some(a) = &self.aisle {
            out.extend(aisle_views(a, scene, camera));
        }
        if let Some(q) = &self.query {
            let Some(labels) = labels else { bail!("query views need the scene's z-buffer labels") };
            out.extend(query_views(q, labels, camera));
        }
        for i in 0..self.views.len() {
            out.push(self.file_view(i, camera, "view file")?);
        }
        Ok(out)
    }
}

/// `n` evenly spaced positions from `lo` to `hi` at most `spacing` apart (the centre if the
/// extent is shorter than a spacing, or if `lo > hi`).
fn grid_positions(lo: f64, hi: f64, spacing: f64) -> Vec<f64> {
    let extent = hi - lo;
    if extent.is_nan() || extent <= 0.0 {
        return vec![(lo + hi) / 2.0];
    }
    let n = ((extent / spacing - 1e-9).ceil() as usize).max(1) + 1;
    (0..n).map(|i| lo + extent * i as f64 / (n - 1) as f64).collect()
}

/// Image-up hint for a view along `dir`: world +z, or +y for (nearly) vertical views.
fn up_hint(dir: Vector3<f64>) -> Vector3<f64> {
    if dir.normalize().z.abs() > 0.999 { Vector3::y() } else { Vector3::z() }
}

/// The aisle grid of `scene`.
pub fn aisle_views(p: &AisleParams, scene: &Scene, camera: CameraPreset) -> Vec<View> {
    let verts = scene.organs.iter().flat_map(|o| &o.mesh.vertices);
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    for v in verts {
        let v = Vector3::new(v.x as f64, v.y as f64, v.z as f64);
        lo = lo.inf(&v);
        hi = hi.sup(&v);
    }
    // No vertices: the bounds stay infinite.
    if !lo.x.is_finite() {
        return Vec::new();
    }
    let stems: Vec<f64> = scene.organs_of(OrganClass::Stem).map(|o| o.socket.y as f64).collect();
    let sides: &[i8] = match p.sides {
        AisleSides::One => &[-1],
        AisleSides::Both => &[-1, 1],
    };
    let xs = grid_positions(lo.x, hi.x, p.spacing_along);
    let zs = grid_positions(lo.z, hi.z, p.spacing_height);
    let mut out = Vec::new();
    for &side in sides {
        let s = side as f64;
        // The outermost stem on this side and the stems of its row.
        let line = match stems.iter().map(|y| y * s).fold(f64::NEG_INFINITY, f64::max) {
            edge if edge.is_finite() => {
                let row: Vec<f64> = stems.iter().copied().filter(|y| (y * s - edge).abs() <= ROW_BAND).collect();
                row.iter().sum::<f64>() / row.len() as f64
            }
            _ => (lo.y + hi.y) / 2.0,
        };
        let y = line + s * p.distance_for(camera);
        let forward = Vector3::new(0.0, -s, 0.0);
        for (row, &z) in zs.iter().enumerate() {
            for (column, &x) in xs.iter().enumerate() {
                let eye = Vector3::new(x, y, z);
                // Horizontal views with a vertical up: never degenerate.
                let Some(pose) = look_at(eye, eye + forward, Vector3::z()) else { continue };
                out.push(View {
                    preset: Some(camera),
                    sensor: camera.sensor(),
                    pose,
                    source: ViewSource::Aisle { side, column: column as u32, row: row as u32 },
                });
            }
        }
    }
    out
}

/// One approach view per query of `labels`.
pub fn query_views(p: &QueryParams, labels: &SceneLabels, camera: CameraPreset) -> Vec<View> {
    let mut out = Vec::new();
    for f in &labels.fruits {
        let c = Vector3::from(f.frame.origin.map(|v| v as f64));
        for k in 0..K {
            if (f.union[k] as f64) < p.min_union {
                continue;
            }
            let d = f.frame.direction(k);
            let d = Vector3::new(d.x as f64, d.y as f64, d.z as f64).normalize();
            let eye = c + d * p.distance;
            let Some(pose) = look_at(eye, c, up_hint(-d)) else { continue };
            out.push(View {
                preset: Some(camera),
                sensor: camera.sensor(),
                pose,
                source: ViewSource::Query { fruit: f.fruit, direction: k as u32 },
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_covers_its_extent() {
        assert_eq!(grid_positions(0.0, 0.6, 0.3), vec![0.0, 0.3, 0.6]);
        assert_eq!(grid_positions(0.0, 0.61, 0.3).len(), 4);
        assert_eq!(grid_positions(1.0, 1.0, 0.3), vec![1.0]);
    }

    #[test]
    fn view_file_errors_are_one_line_and_name_the_field() {
        let bad_rot = "[[view]]\nposition = [0, -0.5, 0.5]\nrotation = [[1, 0.3, 0], [0, 1, 0], [0, 0, 1]]\n";
        let e = ViewSet::parse(bad_rot, "v.toml").unwrap_err().to_string();
        assert!(e.starts_with("v.toml: field `view[0].rotation`: not a rotation"), "{e}");
        assert!(!e.contains('\n'));
        let e = ViewSet::parse("", "v.toml").unwrap_err().to_string();
        assert!(e.contains("empty view set"), "{e}");
        let e = ViewSet::parse("[[view]]\nposition = [0, 0, 0]\n", "v.toml").unwrap_err().to_string();
        assert!(e.contains("view[0].look_at"), "{e}");
        let e = ViewSet::parse("[[view]]\nposition = [0, 0, 0]\nlook_at = [0, 1, 0]\ncamera = \"d415\"\n", "v.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("v.toml:4:"), "{e}");
        let ok = "[aisle]\nsides = \"both\"\n[[view]]\nposition = [0, -0.5, 0.5]\nlook_at = [0, 0, 0.5]\ncamera = \"d435\"\n";
        let set = ViewSet::parse(ok, "v.toml").unwrap();
        assert_eq!(set.aisle.as_ref().unwrap().sides, AisleSides::Both);
        assert_eq!(set.views.len(), 1);
        // The settings record round-trips.
        let back: ViewSet = toml::from_str(&toml::to_string(&set).unwrap()).unwrap();
        assert_eq!(back, set);
    }
}
