//! Baked meshes: binary little-endian PLY with a float `quality` and a grey `red green blue`
//! per vertex or per face (MeshLab's quality and colour attributes), written atomically.

use crate::npy;
use linespace_scene::Scene;
use std::path::Path;

/// Write the scene's mesh with `values` per vertex (`per_vertex`) or per face, and their
/// grey levels `grey` (0–1).
pub fn write_ply(path: &Path, scene: &Scene, values: &[f32], grey: &[f32], per_vertex: bool, comment: &str) -> Result<(), String> {
    let m = &scene.mesh;
    let attrs = "property float quality\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n";
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment {}\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n{}element face {}\nproperty list uchar int vertex_indices\n{}end_header\n",
        comment.replace('\n', " "),
        m.positions.len(),
        if per_vertex { attrs } else { "" },
        m.triangles.len(),
        if per_vertex { "" } else { attrs },
    )
    .into_bytes();
    let byte = |g: f32| (g.clamp(0.0, 1.0) * 255.0).round() as u8;
    let attr = |out: &mut Vec<u8>, k: usize| {
        out.extend(values[k].to_le_bytes());
        let b = byte(grey[k]);
        out.extend([b, b, b]);
    };
    for (k, p) in m.positions.iter().enumerate() {
        for c in p.to_array() {
            out.extend((c as f32).to_le_bytes());
        }
        if per_vertex {
            attr(&mut out, k);
        }
    }
    for (k, t) in m.triangles.iter().enumerate() {
        out.push(3);
        for &i in t {
            out.extend((i as i32).to_le_bytes());
        }
        if !per_vertex {
            attr(&mut out, k);
        }
    }
    npy::write_atomic(path, &out)
}
