//! Image outputs: OpenEXR (linear radiance, through `exr`), a tone-mapped sRGB PNG preview
//! (through `png`), both written to a temporary file and renamed into place.

use crate::npy::write_atomic;
use std::path::Path;

/// Write a linear EXR of `w × h` with the named float channels (row-major, top row first),
/// e.g. `R`, `G`, `B` and per-light layers `light0.R`, … .
pub fn write_exr(path: &Path, w: u32, h: u32, channels: Vec<(String, Vec<f32>)>) -> Result<(), String> {
    use exr::prelude::*;
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| format!("{}: not a file path", path.display()))?;
    let tmp = dir.join(format!(".{}.tmp{}.exr", name.to_string_lossy(), std::process::id()));
    let list: smallvec::SmallVec<[AnyChannel<FlatSamples>; 4]> =
        channels.into_iter().map(|(n, v)| AnyChannel::new(n.as_str(), FlatSamples::F32(v))).collect();
    let layer = Layer::new((w as usize, h as usize), LayerAttributes::named("linespace"), Encoding::FAST_LOSSLESS, AnyChannels::sort(list));
    let res = std::fs::create_dir_all(dir)
        .map_err(|e| e.to_string())
        .and_then(|_| Image::from_layer(layer).write().to_file(&tmp).map_err(|e| e.to_string()))
        .and_then(|_| std::fs::rename(&tmp, path).map_err(|e| e.to_string()));
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: cannot write EXR: {e}", path.display())
    })
}

/// sRGB transfer function.
fn srgb(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// A preview: exposure maps the 99th percentile of the non-zero values to white, then sRGB.
pub fn write_png(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), String> {
    let mut lum: Vec<f32> = rgb.iter().map(|p| p[0].max(p[1]).max(p[2])).filter(|v| *v > 0.0).collect();
    let white = if lum.is_empty() {
        1.0
    } else {
        let k = ((lum.len() - 1) as f64 * 0.99) as usize;
        let (_, v, _) = lum.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
        v.max(f32::MIN_POSITIVE)
    };
    write_png_exposed(path, w, h, rgb, white)
}

/// A preview with `white` mapped to white, then sRGB.
pub fn write_png_exposed(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]], white: f32) -> Result<(), String> {
    let data: Vec<u8> = rgb.iter().flat_map(|p| p.map(|c| srgb(c / white))).collect();
    write_png_bytes(path, w, h, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}

/// Encode `data` (rows top first) as a PNG and write it atomically.
fn write_png_bytes(path: &Path, w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> Result<(), String> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(data).map_err(|e| e.to_string())?;
    }
    write_atomic(path, &bytes)
}

/// A linear 16-bit grey PNG (data maps, such as a lightmap: no transfer function), values
/// clamped to [0, 1], row-major, top row first.
pub fn write_png_grey16(path: &Path, w: u32, h: u32, values: &[f32]) -> Result<(), String> {
    let data: Vec<u8> = values.iter().flat_map(|v| ((v.clamp(0.0, 1.0) * 65535.0 + 0.5) as u16).to_be_bytes()).collect();
    write_png_bytes(path, w, h, png::ColorType::Grayscale, png::BitDepth::Sixteen, &data)
}
