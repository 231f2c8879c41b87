//! Lightmap UVs for meshes without them: xatlas, through the Python package's
//! `python3 -m linespace.atlas` (the interpreter named by `LINESPACE_PYTHON`, as for `--ray`).
//! Positions and faces go out as an `.npz`, per-corner UVs come back as one.

use crate::npy::write_npz;
use linespace_scene::Scene;
use std::process::Command;

/// Per-corner UVs (origin top-left) of a new atlas for a `side`² lightmap.
pub fn generate_uv(scene: &Scene, side: u32, padding: u32) -> Result<Vec<[[f32; 2]; 3]>, String> {
    let dir = std::env::temp_dir().join(format!("linespace-atlas-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let result = (|| {
        let (input, output) = (dir.join("mesh.npz"), dir.join("uv.npz"));
        let mesh = &scene.mesh;
        let v: Vec<u8> = mesh.positions.iter().flat_map(|p| p.to_array().map(|c| (c as f32).to_le_bytes())).flatten().collect();
        let f: Vec<u8> = mesh.triangles.iter().flat_map(|t| t.map(u32::to_le_bytes)).flatten().collect();
        write_npz(&input, &[("vertices", "<f4", vec![mesh.positions.len(), 3], v), ("faces", "<u4", vec![mesh.triangles.len(), 3], f)])?;
        let py = crate::ray::python();
        let status = Command::new(&py)
            .args(["-m", "linespace.atlas", "--resolution", &side.to_string(), "--padding", &padding.to_string(), "--input"])
            .arg(&input)
            .arg("--output")
            .arg(&output)
            .status()
            .map_err(|e| format!("--uv generate needs Python 3 with the linespace package and xatlas (pip install . xatlas); could not start {py}: {e}"))?;
        if !status.success() {
            return Err(format!("--uv generate: `{py} -m linespace.atlas` failed ({status}); it needs the linespace package and xatlas (pip install xatlas)"));
        }
        let arrays = linespace_scene::npz::read_npz(&output, &["uv"])?;
        let uv = &arrays[0].data;
        if uv.len() != mesh.triangles.len() * 6 {
            return Err(format!("linespace.atlas returned {} UV values for {} triangles", uv.len(), mesh.triangles.len()));
        }
        Ok(uv.chunks_exact(6).map(|c| [[c[0] as f32, c[1] as f32], [c[2] as f32, c[3] as f32], [c[4] as f32, c[5] as f32]]).collect())
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}
