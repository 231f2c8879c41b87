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

/// Write the mesh as a binary glTF (GLB) with the values as a float vertex attribute `attr`
/// (glTF application-specific attributes start with `_`) and their grey levels as `COLOR_0`
/// (linear RGB). Per-face values (`per_vertex` false) get their faces' own vertices (glTF has
/// no face attributes).
pub fn write_glb(path: &Path, scene: &Scene, values: &[f32], grey: &[f32], per_vertex: bool, attr: &str, comment: &str) -> Result<(), String> {
    let m = &scene.mesh;
    let (pos, val, gry, idx): (Vec<[f32; 3]>, Vec<f32>, Vec<f32>, Vec<u32>) = if per_vertex {
        (m.positions.iter().map(|p| p.as_vec3().to_array()).collect(), values.to_vec(), grey.to_vec(), m.triangles.iter().flatten().copied().collect())
    } else {
        let mut out = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (f, t) in m.triangles.iter().enumerate() {
            for &i in t {
                out.3.push(out.0.len() as u32);
                out.0.push(m.positions[i as usize].as_vec3().to_array());
                out.1.push(values[f]);
                out.2.push(grey[f]);
            }
        }
        out
    };
    let n = pos.len();
    let (lo, hi) = pos.iter().fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
        (std::array::from_fn(|k| lo[k].min(p[k])), std::array::from_fn(|k| hi[k].max(p[k])))
    });
    let (lo, hi) = if n == 0 { ([0.0; 3], [0.0; 3]) } else { (lo, hi) };
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut push = |bytes: Vec<u8>, target: Option<u32>| {
        let offset = bin.len();
        bin.extend(&bytes);
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut v = serde_json::json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = t.into();
        }
        views.push(v);
        views.len() - 1
    };
    let f32s = |v: &mut dyn Iterator<Item = f32>| v.flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let vp = push(f32s(&mut pos.iter().flatten().copied()), Some(34962));
    let vv = push(f32s(&mut val.iter().copied()), Some(34962));
    let vc = push(f32s(&mut gry.iter().flat_map(|g| [*g, *g, *g])), Some(34962));
    let vi = push(idx.iter().flat_map(|i| i.to_le_bytes()).collect(), Some(34963));
    let json = serde_json::json!({
        "asset": {"version": "2.0", "generator": "linespace bake", "extras": {"comment": comment}},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, attr: 1, "COLOR_0": 2}, "indices": 3, "mode": 4}]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": views,
        "accessors": [
            {"bufferView": vp, "componentType": 5126, "count": n, "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": vv, "componentType": 5126, "count": n, "type": "SCALAR"},
            {"bufferView": vc, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": vi, "componentType": 5125, "count": idx.len(), "type": "SCALAR"},
        ],
    });
    let mut js = serde_json::to_vec(&json).map_err(|e| e.to_string())?;
    while js.len() % 4 != 0 {
        js.push(b' ');
    }
    let total = 12 + 8 + js.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((js.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(js);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    npy::write_atomic(path, &out)
}

/// Write the scene's mesh as OBJ with the lightmap's per-corner `uv` (origin top-left, so
/// `vt u 1−v`), faces in triangle order; triangles without UVs get none.
pub fn write_obj_uv(path: &Path, scene: &Scene, uv: &[[[f32; 2]; 3]], comment: &str) -> Result<(), String> {
    use std::collections::HashMap;
    use std::fmt::Write;
    let m = &scene.mesh;
    let mut s = String::with_capacity(64 * (m.positions.len() + 2 * m.triangles.len()));
    let _ = writeln!(s, "# {}", comment.replace('\n', " "));
    for p in &m.positions {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    let mut index: HashMap<[u32; 2], usize> = HashMap::new();
    let mut faces = String::with_capacity(32 * m.triangles.len());
    for (t, tri) in m.triangles.iter().enumerate() {
        match uv.get(t).filter(|c| c.iter().flatten().all(|x| x.is_finite())) {
            Some(c) => {
                let mut k = [0usize; 3];
                for i in 0..3 {
                    let key = [c[i][0].to_bits(), c[i][1].to_bits()];
                    let n = index.len() + 1;
                    k[i] = *index.entry(key).or_insert_with(|| {
                        let _ = writeln!(s, "vt {} {}", c[i][0], 1.0 - c[i][1]);
                        n
                    });
                }
                let _ = writeln!(faces, "f {}/{} {}/{} {}/{}", tri[0] + 1, k[0], tri[1] + 1, k[1], tri[2] + 1, k[2]);
            }
            None => {
                let _ = writeln!(faces, "f {} {} {}", tri[0] + 1, tri[1] + 1, tri[2] + 1);
            }
        }
    }
    s.push_str(&faces);
    npy::write_atomic(path, s.as_bytes())
}
