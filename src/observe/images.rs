//! 16-bit grayscale PNGs of a view, as BlenderProc / BOP users read them: depth in millimetres
//! (rounded; 0 = no depth; clamped at 65535) and the instance image (organ id + 1 of the first
//! hit within the far range; 0 = none).

use super::render::{NO_ORGAN, Rendered};
use anyhow::Result;

/// Encodes a 16-bit grayscale PNG.
pub fn png16(width: u32, height: u32, values: impl Iterator<Item = u16>) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header()?;
        let data: Vec<u8> = values.flat_map(|v| v.to_be_bytes()).collect();
        w.write_image_data(&data)?;
        w.finish()?;
    }
    Ok(out)
}

/// The depth PNG of measured depths (metres, 0 = none).
pub fn depth_png(width: u32, height: u32, measured: &[f32]) -> Result<Vec<u8>> {
    png16(width, height, measured.iter().map(|z| (*z as f64 * 1000.0).round().clamp(0.0, 65535.0) as u16))
}

/// The instance PNG of a rendered view (organ id + 1; ids past 65534 are clamped).
pub fn instance_png(r: &Rendered) -> Result<Vec<u8>> {
    png16(r.width, r.height, r.organ.iter().map(|&o| if o == NO_ORGAN { 0 } else { (o.min(65534) + 1) as u16 }))
}
