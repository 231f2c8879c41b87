//! `linespace render` end to end on the shipped Cornell scene: the EXR's channels against the
//! raw irradiance, the per-light layers, the albedo option, and `--quiet`.

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read_npy_f32(p: &std::path::Path) -> Vec<f32> {
    let b = std::fs::read(p).unwrap();
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    b[10 + hl..].chunks(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

fn channel(img: &exr::image::FlatImage, name: &str) -> Vec<f32> {
    let ch = img.layer_data[0]
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == name)
        .unwrap_or_else(|| panic!("no channel {name}"));
    ch.sample_data.values_as_f32().collect()
}

#[test]
fn exr_channels_match_raw_irradiance_with_layers_and_albedo() {
    let dir = std::env::temp_dir().join(format!("linespace-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = repo().join("scenes/cornell/cornell.toml");
    let (exr_path, raw) = (dir.join("i.exr"), dir.join("r.npy"));
    let out = Command::new(env!("CARGO_BIN_EXE_linespace"))
        .args(["render", scene.to_str().unwrap(), "--width", "24", "--height", "20", "--layers", "--albedo", "--quiet"])
        .args(["--out", exr_path.to_str().unwrap(), "--raw", raw.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.stderr.is_empty(), "--quiet printed: {}", String::from_utf8_lossy(&out.stderr));
    let e = read_npy_f32(&raw);
    assert_eq!(e.len(), 24 * 20);
    let img = exr::prelude::read_all_flat_layers_from_file(&exr_path).unwrap();
    let (r, g, b) = (channel(&img, "R"), channel(&img, "G"), channel(&img, "B"));
    let l0 = channel(&img, "light0.R");
    let inv_pi = std::f32::consts::FRAC_1_PI;
    let mut coloured = 0;
    for k in 0..e.len() {
        // One light: its layer is the whole image; every channel is at most E/π (Kd ≤ 1).
        assert!((l0[k] - r[k]).abs() <= 1e-6 * (1.0 + r[k]));
        for c in [r[k], g[k], b[k]] {
            assert!(c >= 0.0 && c <= e[k] * inv_pi * (1.0 + 1e-6) + 1e-12);
        }
        coloured += ((r[k] - g[k]).abs() > 1e-3 * (r[k] + g[k])) as usize;
    }
    // The red and green walls of the Cornell box are in view.
    assert!(coloured > 20, "{coloured} coloured pixels");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ambient_occlusion_render_writes_one_minus_ao() {
    let dir = std::env::temp_dir().join(format!("linespace-render-ao-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = repo().join("scenes/cornell/cornell.toml");
    let (exr_path, raw, png) = (dir.join("a.exr"), dir.join("a.npy"), dir.join("a.png"));
    let out = Command::new(env!("CARGO_BIN_EXE_linespace"))
        .args(["render", scene.to_str().unwrap(), "--mode", "ao", "--width", "24", "--height", "20", "--quiet"])
        .args(["--out", exr_path.to_str().unwrap(), "--raw", raw.to_str().unwrap(), "--png", png.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let ao = read_npy_f32(&raw);
    assert_eq!(ao.len(), 24 * 20);
    let img = exr::prelude::read_all_flat_layers_from_file(&exr_path).unwrap();
    let r = channel(&img, "R");
    let (mut corners, mut open) = (0, 0);
    for k in 0..ao.len() {
        assert!((0.0..=1.0).contains(&ao[k]), "AO {} at {k}", ao[k]);
        // Hit pixels hold 1 − AO; the background (none in this view) would hold 0.
        if r[k] > 0.0 {
            assert!((r[k] - (1.0 - ao[k])).abs() < 1e-6);
        }
        corners += (ao[k] > 0.2) as usize;
        open += (ao[k] < 0.05) as usize;
    }
    // The box's corners are occluded, the middle of its walls open (δ = 0.5 in a 2-unit box).
    assert!(corners > 5 && open > 50, "{corners} occluded, {open} open pixels");
    assert!(png.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
