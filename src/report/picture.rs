//! Orthographic pictures of scenes, rasterised with a depth buffer and written as PNG.

use crate::error::{Setting, SettingError};
use crate::plant::{OrganClass, Scene};
use anyhow::{Context, Result};
use parry3d::math::Vec3;
use std::path::Path;

/// An RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGB bytes, top row first.
    pub rgb: Vec<u8>,
}

impl Image {
    /// A blank image of one colour.
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> Self {
        Self { width, height, rgb: background.repeat((width * height) as usize) }
    }

    /// Encodes the image as PNG bytes.
    pub fn to_png(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header()?;
            w.write_image_data(&self.rgb)?;
        }
        Ok(out)
    }

    /// Writes the image as a PNG file (atomically).
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let bytes = self.to_png().with_context(|| format!("{}: cannot encode PNG", path.display()))?;
        crate::util::write_atomic(path, &bytes)
    }
}

/// An orthographic view: image right = `right`, image up = `up`, the viewer looks along `forward`
/// (= up × right would point toward the viewer).
#[derive(Clone, Copy, Debug)]
pub struct View {
    /// World direction of image +x.
    pub right: Vec3,
    /// World direction of image +y (up on screen).
    pub up: Vec3,
    /// World direction the viewer looks along (into the scene).
    pub forward: Vec3,
}

impl View {
    /// Side view: looking along +y, x to the right, z up.
    pub fn side() -> Self {
        Self { right: Vec3::X, up: Vec3::Z, forward: Vec3::Y }
    }
    /// Top view: looking down, x to the right, y up on screen.
    pub fn top() -> Self {
        Self { right: Vec3::X, up: Vec3::Y, forward: -Vec3::Z }
    }
    /// A view looking along `-d` (the viewer sits on the +d side), with a stable choice of up.
    pub fn looking_along_minus(d: Vec3) -> Self {
        let forward = -d.normalize();
        let helper = if forward.z.abs() > 0.95 { Vec3::Y } else { Vec3::Z };
        let right = forward.cross(helper).normalize();
        let up = right.cross(forward).normalize();
        Self { right, up, forward }
    }
}

/// Display colour of an organ class.
pub fn class_colour(class: OrganClass) -> [u8; 3] {
    match class {
        OrganClass::Stem => [120, 84, 48],
        OrganClass::Leaf => [62, 150, 62],
        OrganClass::Peduncle => [170, 160, 40],
        OrganClass::Fruit => [215, 40, 35],
    }
}

/// Renders the scene's meshes in `view` at `pixel` metres per pixel over the region
/// `[lo, hi]` of view-plane coordinates, colouring organ `id` by `colour(id)` (None = skip)
/// with simple two-sided Lambert shading.
pub fn render(
    scene: &Scene,
    view: View,
    lo: [f32; 2],
    hi: [f32; 2],
    pixel: f32,
    colour: &dyn Fn(u32) -> Option<[u8; 3]>,
) -> Image {
    let width = (((hi[0] - lo[0]) / pixel).ceil() as u32).clamp(1, 8192);
    let height = (((hi[1] - lo[1]) / pixel).ceil() as u32).clamp(1, 8192);
    let mut img = Image::new(width, height, [255, 255, 255]);
    let mut depth = vec![f32::INFINITY; (width * height) as usize];
    let light = (-view.forward + view.up * 0.6 + view.right * 0.3).normalize();
    for organ in &scene.organs {
        let Some(base) = colour(organ.id) else { continue };
        let m = &organ.mesh;
        let project = |p: Vec3| -> (f32, f32, f32) {
            ((p.dot(view.right) - lo[0]) / pixel, (hi[1] - p.dot(view.up)) / pixel, p.dot(view.forward))
        };
        for f in 0..m.faces.len() {
            let [a, b, c] = m.triangle(f);
            let n = (b - a).cross(c - a).normalize_or_zero();
            let shade = 0.35 + 0.65 * n.dot(light).abs();
            let rgb = base.map(|ch| (ch as f32 * shade).min(255.0) as u8);
            let (pa, pb, pc) = (project(a), project(b), project(c));
            let min_x = pa.0.min(pb.0).min(pc.0).floor().max(0.0) as i64;
            let max_x = pa.0.max(pb.0).max(pc.0).ceil().min(width as f32 - 1.0) as i64;
            let min_y = pa.1.min(pb.1).min(pc.1).floor().max(0.0) as i64;
            let max_y = pa.1.max(pb.1).max(pc.1).ceil().min(height as f32 - 1.0) as i64;
            let area = (pb.0 - pa.0) * (pc.1 - pa.1) - (pb.1 - pa.1) * (pc.0 - pa.0);
            if area.abs() < 1e-12 {
                continue;
            }
            for y in min_y..=max_y {
                for x in min_x..=max_x {
                    let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                    let w0 = ((pb.0 - px) * (pc.1 - py) - (pb.1 - py) * (pc.0 - px)) / area;
                    let w1 = ((pc.0 - px) * (pa.1 - py) - (pc.1 - py) * (pa.0 - px)) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let z = w0 * pa.2 + w1 * pb.2 + w2 * pc.2;
                    let k = (y as u32 * width + x as u32) as usize;
                    if z < depth[k] {
                        depth[k] = z;
                        img.rgb[3 * k..3 * k + 3].copy_from_slice(&rgb);
                    }
                }
            }
        }
    }
    img
}

/// Renders a whole scene coloured by class, fitted into an image `max_px` pixels on its long side.
pub fn render_scene(scene: &Scene, view: View, max_px: u32) -> Image {
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for o in &scene.organs {
        for v in &o.mesh.vertices {
            let (x, y) = (v.dot(view.right), v.dot(view.up));
            lo = [lo[0].min(x), lo[1].min(y)];
            hi = [hi[0].max(x), hi[1].max(y)];
        }
    }
    if !lo[0].is_finite() {
        return Image::new(1, 1, [255, 255, 255]);
    }
    let margin = 0.02;
    lo = [lo[0] - margin, lo[1] - margin];
    hi = [hi[0] + margin, hi[1] + margin];
    let pixel = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / max_px.max(16) as f32).max(1e-5);
    render(scene, view, lo, hi, pixel, &|id| scene.organs.get(id as usize).map(|o| class_colour(o.class)))
}

/// Colours of ground-truth occluder ranks 1, 2, 3 and the rest (yellow, purple, blue, grey-green),
/// as in the paper's Fig. 5b.
pub const RANK_COLOURS: [[u8; 3]; 4] = [[240, 200, 20], [150, 60, 190], [40, 110, 230], [120, 150, 120]];

/// The view of fruit `fruit` along direction `k` (viewer on the +d_k side, orthographic), the
/// fruit red, its occluding candidate leaves coloured by ground-truth rank (mass, descending;
/// ties by leaf id), other organs pale; `half_width` metres around the fruit centre. Below the
/// view a key names the fruit, the direction and the label variant and says what each colour
/// means. The view is `px` pixels square; the key adds its height (a few lines) below.
pub fn render_occlusion_view(
    scene: &Scene,
    labels: &crate::occlusion::SceneLabels,
    fruit: u32,
    k: usize,
    half_width: f32,
    px: u32,
) -> anyhow::Result<Image> {
    let f = labels
        .fruit(fruit)
        .ok_or_else(|| SettingError::new(Setting::Fruit, format!("{fruit} is not a labelled fruit of this scene")))?;
    if k >= crate::occlusion::K {
        return Err(SettingError::new(
            Setting::Direction,
            format!("{k} is not a direction 0–{}", crate::occlusion::K - 1),
        )
        .into());
    }
    let view = View::looking_along_minus(f.frame.direction(k));
    let c = Vec3::from_array(f.frame.origin);
    let (cx, cy) = (c.dot(view.right), c.dot(view.up));
    let mut ranked: Vec<(f32, u32)> =
        f.candidates.iter().filter(|l| l.mass[k] > 0.0).map(|l| (l.mass[k], l.leaf)).collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let rank_of = |id: u32| ranked.iter().position(|(_, l)| *l == id);
    let colour = |id: u32| -> Option<[u8; 3]> {
        let o = scene.organs.get(id as usize)?;
        Some(if id == fruit {
            class_colour(OrganClass::Fruit)
        } else if let Some(r) = rank_of(id) {
            RANK_COLOURS[r.min(3)]
        } else {
            match o.class {
                OrganClass::Fruit => [235, 170, 165],
                _ => [215, 225, 215],
            }
        })
    };
    let px = px.max(64);
    let font = (px / 55).clamp(11, 20);
    let caption = [
        format!("fruit {fruit} seen from direction {k} ({}),", crate::occlusion::frame::DIRECTION_NAMES[k]),
        format!("{} labels", labels.variant),
    ];
    let entries = [
        (class_colour(OrganClass::Fruit), format!("fruit {fruit}")),
        (RANK_COLOURS[0], "occluder 1".to_string()),
        (RANK_COLOURS[1], "occluder 2".to_string()),
        (RANK_COLOURS[2], "occluder 3".to_string()),
        (RANK_COLOURS[3], "occluders 4+".to_string()),
        ([215, 225, 215], "other organs".to_string()),
        ([235, 170, 165], "other fruits".to_string()),
    ];
    let key = Key::new(font, &caption, &entries);
    let pixel = 2.0 * half_width / px as f32;
    let img =
        render(scene, view, [cx - half_width, cy - half_width], [cx + half_width, cy + half_width], pixel, &colour);
    key.draw_below(img)
}

/// A colour key drawn below a picture: caption words, then one swatch and name per entry, laid
/// out left to right and wrapped to the picture's width.
struct Key {
    font: u32,
    /// Caption pieces (each kept on one line) and their widths in pixels.
    caption: Vec<(String, u32)>,
    /// Swatch colour, name and the name's width.
    entries: Vec<([u8; 3], String, u32)>,
}

impl Key {
    fn new(font: u32, caption: &[String], entries: &[([u8; 3], String)]) -> Self {
        use plotters::prelude::*;
        super::plots::ensure_font();
        // Measuring text needs a backend; a 1-pixel one does.
        let mut scratch = [0u8; 3];
        let area = BitMapBackend::with_buffer(&mut scratch, (1, 1)).into_drawing_area();
        let style = TextStyle::from(("sans-serif", font).into_font());
        let w = |t: &str| area.estimate_text_size(t, &style).map(|(w, _)| w).unwrap_or(t.len() as u32 * font / 2);
        Self {
            font,
            caption: caption.iter().map(|c| (c.clone(), w(c))).collect(),
            entries: entries.iter().map(|(c, n)| (*c, n.clone(), w(n))).collect(),
        }
    }

    /// Line height and margin in pixels.
    fn metrics(&self) -> (i32, i32) {
        (self.font as i32 * 8 / 5, self.font as i32 / 2)
    }

    /// Top-left corners of the caption pieces and of the entries for a key `width` pixels wide,
    /// and the key's height. The entries start on the line after the caption.
    fn layout(&self, width: u32) -> (Vec<(i32, i32)>, u32) {
        let (line, pad) = self.metrics();
        let (mut x, mut y) = (pad, pad);
        let mut at = Vec::new();
        let mut place = |need: i32, x: &mut i32, y: &mut i32| {
            if *x > pad && *x + need > width as i32 - pad {
                *x = pad;
                *y += line;
            }
            at.push((*x, *y));
            *x += need;
        };
        let space = self.font as i32 / 3;
        for (_, w) in &self.caption {
            place(*w as i32 + space, &mut x, &mut y);
        }
        (x, y) = (pad, y + line);
        for (_, _, w) in &self.entries {
            place(self.font as i32 + 6 + *w as i32 + self.font as i32, &mut x, &mut y);
        }
        (at, (y + line + pad) as u32)
    }

    /// `img` with the key below it.
    fn draw_below(&self, img: Image) -> Result<Image> {
        use plotters::prelude::*;
        use plotters::style::text_anchor::{HPos, Pos, VPos};
        let (at, band) = self.layout(img.width);
        let (width, height) = (img.width, img.height + band);
        let mut rgb = img.rgb;
        rgb.resize((width * height * 3) as usize, 255);
        {
            let err = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing the colour key: {e}");
            let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
            let key = root.margin(img.height, 0, 0, 0);
            key.draw(&PathElement::new(vec![(0, 0), (width as i32, 0)], RGBColor(200, 200, 200))).map_err(err)?;
            let style = TextStyle::from(("sans-serif", self.font).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
            let (line, _) = self.metrics();
            let s = self.font as i32;
            let (caption_at, entries_at) = at.split_at(self.caption.len());
            for ((text, _), &(x, y)) in self.caption.iter().zip(caption_at) {
                key.draw(&Text::new(text.clone(), (x, y + line / 2), style.clone())).map_err(err)?;
            }
            for ((c, name, _), &(x, y)) in self.entries.iter().zip(entries_at) {
                let (top, bottom) = (y + line / 2 - s / 2, y + line / 2 + s / 2);
                key.draw(&Rectangle::new([(x, top), (x + s, bottom)], RGBColor(c[0], c[1], c[2]).filled()))
                    .map_err(err)?;
                key.draw(&Rectangle::new([(x, top), (x + s, bottom)], RGBColor(90, 90, 90))).map_err(err)?;
                key.draw(&Text::new(name.clone(), (x + s + 6, y + line / 2), style.clone())).map_err(err)?;
            }
            root.present().map_err(err)?;
        }
        Ok(Image { width, height, rgb })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{PlantConfig, generate_scene};

    #[test]
    fn side_view_shows_every_class_colour() {
        let scene = generate_scene(&PlantConfig::default(), 11);
        let img = render_scene(&scene, View::side(), 400);
        assert!(img.width <= 400 && img.height <= 400);
        // Each class appears (shaded) somewhere: look for pixels whose hue matches.
        let px: Vec<[u8; 3]> = img.rgb.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        assert!(px.iter().any(|p| p[0] > 70 && (p[1] as u32) * 3 < p[0] as u32), "no fruit pixels");
        assert!(px.iter().any(|p| p[1] > p[0] + 30 && p[1] > p[2] + 30), "no leaf pixels");
        let png = img.to_png().unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
