//! Episode pictures: per episode one strip of panels, the fruit seen along d_k (orthographic,
//! the labels' viewpoint) before and after each push, drawn with the report's rasteriser
//! ([`crate::report::picture::render`]) on the posed meshes.
//!
//! Panels left to right: before push 1, after push 1, before push 2 (= after push 1 but with
//! the next leaf marked), after push 2, … Colours: the fruit red; the leaf pushed at that step
//! yellow; leaves pushed (and clipped) at earlier steps blue; other leaves green; the finger
//! dark grey (after panels, where it holds the leaf); every other organ pale. Under each panel
//! a gauge: its dark part is U of that state (the full width = 1), the red tick marks the
//! 0.25 a reveal needs.

use super::run::Episode;
use crate::observe::posed::posed_scene;
use crate::plant::{OrganClass, OrganMesh, Scene};
use crate::report::picture::{Image, View, class_colour, render};
use crate::sim::trials::SUCCESS_UNION;
use anyhow::Result;
use parry3d::math::{Pose, Vec3};
use std::path::Path;

/// Half width of a panel around the fruit centre, metres.
pub const HALF_WIDTH: f32 = 0.12;
/// Panel side, pixels.
pub const PANEL_PX: u32 = 200;
const GAP: u32 = 6;
const GAUGE: u32 = 10;

/// Geometry of one state of an episode, kept for its pictures.
#[derive(Clone, Debug)]
pub struct StateGeometry {
    /// Per organ: posed vertices where it moved, `None` = settled.
    pub posed: Vec<Option<Vec<Vec3>>>,
    /// Finger tip-link pose, `None` before the first push.
    pub robot_pose: Option<Pose>,
    /// U of the state.
    pub union: f64,
}

#[allow(clippy::too_many_arguments)]
fn panel(
    scene: &Scene,
    finger: &OrganMesh,
    g: &StateGeometry,
    show_finger: bool,
    fruit: u32,
    d: Vec3,
    current: Option<u32>,
    earlier: &[u32],
) -> Result<Image> {
    let occluder = g.robot_pose.filter(|_| show_finger).map(|p| OrganMesh {
        vertices: finger.vertices.iter().map(|v| p.transform_point(*v)).collect(),
        faces: finger.faces.clone(),
        parts: finger.parts.clone(),
    });
    let n = scene.organs.len() as u32;
    let posed = posed_scene(scene, &g.posed, occluder)?;
    let view = View::looking_along_minus(d);
    let f = &posed.organs[fruit as usize].mesh.vertices;
    let c = f.iter().copied().sum::<Vec3>() / f.len().max(1) as f32;
    let (cx, cy) = (c.dot(view.right), c.dot(view.up));
    let pixel = 2.0 * HALF_WIDTH / PANEL_PX as f32;
    let colour = |id: u32| -> Option<[u8; 3]> {
        if id == n {
            return Some([70, 70, 70]);
        }
        let o = posed.organs.get(id as usize)?;
        Some(if id == fruit {
            class_colour(OrganClass::Fruit)
        } else if Some(id) == current {
            [240, 200, 20]
        } else if earlier.contains(&id) {
            [40, 110, 230]
        } else {
            match o.class {
                OrganClass::Leaf => [150, 200, 150],
                OrganClass::Fruit => [235, 170, 165],
                _ => [215, 215, 205],
            }
        })
    };
    let img =
        render(&posed, view, [cx - HALF_WIDTH, cy - HALF_WIDTH], [cx + HALF_WIDTH, cy + HALF_WIDTH], pixel, &colour);
    Ok(img)
}

fn blit(dst: &mut Image, src: &Image, x0: u32, y0: u32) {
    for y in 0..src.height.min(dst.height.saturating_sub(y0)) {
        for x in 0..src.width.min(dst.width.saturating_sub(x0)) {
            let s = 3 * (y * src.width + x) as usize;
            let d = 3 * ((y0 + y) * dst.width + x0 + x) as usize;
            dst.rgb[d..d + 3].copy_from_slice(&src.rgb[s..s + 3]);
        }
    }
}

fn gauge(dst: &mut Image, x0: u32, y0: u32, w: u32, u: f64) {
    let filled = ((u.clamp(0.0, 1.0) * w as f64).round() as u32).min(w);
    let tick = (SUCCESS_UNION * w as f64).round() as u32;
    for y in y0..(y0 + GAUGE).min(dst.height) {
        for x in x0..(x0 + w).min(dst.width) {
            let rgb = if x - x0 == tick || x - x0 + 1 == tick {
                [220, 30, 30]
            } else if x - x0 < filled {
                [60, 60, 60]
            } else {
                [225, 225, 225]
            };
            let i = 3 * (y * dst.width + x) as usize;
            dst.rgb[i..i + 3].copy_from_slice(&rgb);
        }
    }
}

/// The strip of `ep` (states kept: [`Episode::states`]) in `scene` seen along `d`; `finger` is
/// the robot's surface in its tip-link frame. `None` for an episode without a push.
pub fn episode_strip(ep: &Episode, scene: &Scene, finger: &OrganMesh) -> Result<Option<Image>> {
    let d = ep.d;
    if ep.steps.is_empty() || ep.states.len() != ep.steps.len() + 1 {
        return Ok(None);
    }
    let panels = 2 * ep.steps.len() as u32;
    let width = panels * PANEL_PX + (panels + 1) * GAP;
    let height = PANEL_PX + GAUGE + 3 * GAP;
    let mut img = Image::new(width, height, [255, 255, 255]);
    let mut earlier: Vec<u32> = Vec::new();
    for (j, s) in ep.steps.iter().enumerate() {
        for (half, g) in [(0u32, &ep.states[j]), (1, &ep.states[j + 1])] {
            // The finger is drawn where it holds the leaf it just pushed (after panels only).
            let p = panel(scene, finger, g, half == 1, ep.fruit, d, Some(s.leaf), &earlier)?;
            let x0 = GAP + (2 * j as u32 + half) * (PANEL_PX + GAP);
            blit(&mut img, &p, x0, GAP);
            gauge(&mut img, x0, PANEL_PX + 2 * GAP, PANEL_PX, g.union);
        }
        earlier.push(s.leaf);
    }
    Ok(Some(img))
}

/// Writes one strip per episode with a push (states kept) into `out_dir/pictures/` as
/// `RANKER_sSCENE_fFRUIT_dK.png`, committed together; `dataset` is the dataset folder the
/// episodes ran on. Returns how many were written.
pub fn write_strips(dataset: &Path, out_dir: &Path, out: &super::EpisodeOutput) -> Result<usize> {
    let finger = crate::sim::Robot::finger()?.mesh();
    let mut staged = crate::util::staged::StagedFiles::new();
    let mut n = 0;
    let mut loaded: Option<(u32, crate::dataset::LoadedScene)> = None;
    for e in &out.episodes {
        if loaded.as_ref().is_none_or(|l| l.0 != e.scene) {
            let sdir = dataset.join("scenes").join(crate::dataset::scene_dir_name(e.scene));
            loaded = Some((e.scene, crate::dataset::load_scene(&sdir)?));
        }
        let Some((_, l)) = &loaded else { continue };
        let Some(img) = episode_strip(e, &l.scene, &finger)? else { continue };
        let name: String =
            e.ranker.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
        let path = out_dir.join("pictures").join(format!("{name}_s{:05}_f{}_d{}.png", e.scene, e.fruit, e.direction));
        staged.stage(&path, &img.to_png()?)?;
        n += 1;
    }
    staged.commit()?;
    Ok(n)
}
