//! glTF 2.0 (`.gltf` with its buffers, or `.glb`), through the `gltf` crate (parsing and
//! validation of the JSON, accessor reading). Every mesh primitive of the default scene (the
//! first scene when none is marked default) is loaded with its node's world transform; triangle
//! strips and fans are converted to triangles; points and lines are skipped with a warning.
//!
//! Materials: the primitive's material name (or `material<i>`) is its triangles' material; the
//! base colour factor gives its diffuse colour and the emissive factor (times
//! `KHR_materials_emissive_strength`) its emission, so that a TOML `[[light]]` can name an
//! emissive material. The first camera of the scene, if perspective, is returned too.
//!
//! Triangle indexing: primitives in node depth-first order (scene roots in order, then each
//! node's children), primitives in mesh order, triangles in index order.

use crate::error::SceneError;
use crate::mesh::Mesh;
use glam::{DMat4, DVec3, DVec4};
use std::path::Path;

/// A perspective camera found in the file (world space, radians).
#[derive(Clone, Debug)]
pub struct GltfCamera {
    pub eye: DVec3,
    pub dir: DVec3,
    pub up: DVec3,
    pub yfov: f64,
    pub aspect: Option<f64>,
}

/// What a glTF file gives: the mesh, a camera if any, and warnings on skipped content.
pub struct GltfScene {
    pub mesh: Mesh,
    pub camera: Option<GltfCamera>,
    pub warnings: Vec<String>,
}

/// Load a `.gltf` or `.glb` file.
pub fn load(path: &Path) -> Result<GltfScene, SceneError> {
    let bytes = std::fs::read(path).map_err(|e| SceneError::io(path, e))?;
    parse(&bytes, path)
}

/// Load a `.gltf` or `.glb` file as a mesh (its warnings inside) and its camera; a file
/// without triangles is an error.
pub fn load_mesh(path: &Path) -> Result<(Mesh, Option<GltfCamera>), SceneError> {
    let g = load(path)?;
    if g.mesh.triangles.is_empty() {
        return Err(SceneError::invalid(path, "the default scene has no triangle primitives"));
    }
    let mut mesh = g.mesh;
    mesh.warnings.extend(g.warnings);
    Ok((mesh, g.camera))
}

/// Parse glTF bytes (JSON or binary); external buffers are read relative to `path`'s folder.
pub fn parse(bytes: &[u8], path: &Path) -> Result<GltfScene, SceneError> {
    parse_with(bytes, path, &|f: &Path| std::fs::read(f))
}

/// [`parse`] with external buffer files read by `read` (tests and fuzzing give a stand-in).
pub fn parse_with(bytes: &[u8], path: &Path, read: &dyn Fn(&Path) -> std::io::Result<Vec<u8>>) -> Result<GltfScene, SceneError> {
    let bad = |e: gltf::Error| SceneError::invalid(path, format!("not a valid glTF 2.0 file: {e}"));
    // The GLB container is split here (the gltf crate's splitter overflows on short headers):
    // its JSON chunk goes to the crate, its BIN chunk is the blob.
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        let (j, b) = split_glb(bytes).map_err(|m| SceneError::invalid(path, format!("not a valid GLB file: {m}")))?;
        (j, b.map(<[u8]>::to_vec))
    } else {
        (bytes, None)
    };
    let mut raw = gltf::Gltf::from_slice_without_validation(json_bytes).map_err(bad)?;
    raw.blob = bin;
    // The gltf crate's validation indexes a primitive's POSITION accessor before checking it
    // (it panics on an index out of range; found by fuzzing): check those first.
    // Its accessor reader assumes the index and POSITION accessor types valid (unreachable!()
    // otherwise; also found by fuzzing): check them too.
    use gltf::json::accessor::{ComponentType, GenericComponentType, Type};
    use gltf::json::validation::Checked;
    let json = raw.document.as_json();
    let n_acc = json.accessors.len();
    // Its accessor reader computes the last element's offset as `count − 1` strides, which
    // overflows for a count of 0 (found by fuzzing) and can run past the view for a large one:
    // every accessor's elements must lie inside its buffer view (checked arithmetic).
    for (i, a) in json.accessors.iter().enumerate() {
        let count = a.count.0;
        if count == 0 {
            return Err(SceneError::invalid(path, format!("accessor {i}: count 0 (glTF requires at least 1)")));
        }
        let (Checked::Valid(GenericComponentType(ct)), Checked::Valid(ty)) = (&a.component_type, &a.type_) else { continue };
        let Some(view) = a.buffer_view.and_then(|v| json.buffer_views.get(v.value())) else { continue };
        let comp = match ct {
            ComponentType::I8 | ComponentType::U8 => 1u64,
            ComponentType::I16 | ComponentType::U16 => 2,
            ComponentType::U32 | ComponentType::F32 => 4,
        };
        let n = match ty {
            Type::Scalar => 1u64,
            Type::Vec2 => 2,
            Type::Vec3 => 3,
            Type::Vec4 | Type::Mat2 => 4,
            Type::Mat3 => 9,
            Type::Mat4 => 16,
        };
        let elem = comp * n;
        let stride = view.byte_stride.map_or(elem, |s| s.0 as u64);
        let offset = a.byte_offset.map_or(0, |o| o.0);
        let end = (count - 1).checked_mul(stride).and_then(|x| x.checked_add(offset)).and_then(|x| x.checked_add(elem));
        if end.is_none_or(|e| e > view.byte_length.0) {
            return Err(SceneError::invalid(
                path,
                format!("accessor {i}: {count} elements of {elem} bytes (stride {stride}, offset {offset}) do not fit in its buffer view of {} bytes", view.byte_length.0),
            ));
        }
    }
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (k, prim) in mesh.primitives.iter().enumerate() {
            let what = format!("mesh {m} primitive {k}");
            for (sem, acc) in &prim.attributes {
                if acc.value() >= n_acc {
                    return Err(SceneError::invalid(path, format!("{what}: attribute {sem:?} names accessor {}, but there are {n_acc}", acc.value())));
                }
                if matches!(sem, Checked::Valid(gltf::json::mesh::Semantic::Positions)) {
                    let a = &json.accessors[acc.value()];
                    if !matches!((&a.component_type, &a.type_), (Checked::Valid(GenericComponentType(ComponentType::F32)), Checked::Valid(Type::Vec3))) {
                        return Err(SceneError::invalid(path, format!("{what}: POSITION must be a float VEC3 accessor")));
                    }
                }
            }
            if let Some(acc) = &prim.indices {
                let ok = json.accessors.get(acc.value()).is_some_and(|a| {
                    matches!(&a.type_, Checked::Valid(Type::Scalar))
                        && matches!(&a.component_type, Checked::Valid(GenericComponentType(ComponentType::U8 | ComponentType::U16 | ComponentType::U32)))
                });
                if !ok {
                    return Err(SceneError::invalid(path, format!("{what}: its indices must name an unsigned integer SCALAR accessor")));
                }
            }
        }
    }
    let g = gltf::Gltf { document: gltf::Document::from_json(raw.document.into_json()).map_err(bad)?, blob: raw.blob };
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for b in g.document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => g
                .blob
                .clone()
                .ok_or_else(|| SceneError::invalid(path, format!("buffer {} refers to the GLB binary chunk, which is missing", b.index())))?,
            gltf::buffer::Source::Uri(uri) => read_uri(uri, dir, path, b.index(), read)?,
        };
        if data.len() < b.length() {
            return Err(SceneError::invalid(
                path,
                format!("buffer {} holds {} bytes, but its byteLength is {} (truncated file?)", b.index(), data.len(), b.length()),
            ));
        }
        buffers.push(data);
    }
    let scene = g
        .document
        .default_scene()
        .or_else(|| g.document.scenes().next())
        .ok_or_else(|| SceneError::invalid(path, "the file has no scene"))?;
    let mut out = GltfScene { mesh: Mesh::default(), camera: None, warnings: Vec::new() };
    let mut stack: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    stack.reverse();
    let mut depth_guard = 0usize;
    while let Some((node, parent)) = stack.pop() {
        depth_guard += 1;
        if depth_guard > 10_000_000 {
            return Err(SceneError::invalid(path, "the node hierarchy is too large (a cycle?)"));
        }
        let m = parent * mat(node.transform().matrix());
        if !m.is_finite() {
            return Err(SceneError::invalid(path, format!("node {} has a non-finite transform", node.index())));
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                add_primitive(&mut out, &prim, &m, &buffers, path, mesh.index(), node.index())?;
            }
        }
        if let (Some(cam), None) = (node.camera(), &out.camera) {
            match cam.projection() {
                gltf::camera::Projection::Perspective(p) => {
                    let eye = m.transform_point3(DVec3::ZERO);
                    let dir = m.transform_vector3(-DVec3::Z);
                    let up = m.transform_vector3(DVec3::Y);
                    out.camera = Some(GltfCamera { eye, dir, up, yfov: p.yfov() as f64, aspect: p.aspect_ratio().map(|a| a as f64) });
                }
                gltf::camera::Projection::Orthographic(_) => {
                    out.warnings.push(format!("{}: camera {} is orthographic, ignored", path.display(), cam.index()))
                }
            }
        }
        let first = stack.len();
        stack.extend(node.children().map(|c| (c, m)));
        stack[first..].reverse();
    }
    if g.document.scenes().count() > 1 {
        out.warnings.push(format!("{}: only scene {} of {} is loaded", path.display(), scene.index(), g.document.scenes().count()));
    }
    Ok(out)
}

/// A GLB file's JSON chunk and optional BIN chunk (glTF 2.0 spec, "Binary glTF Layout").
fn split_glb(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), String> {
    let u32_at = |k: usize| -> Option<usize> { bytes.get(k..k + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize) };
    let version = u32_at(4).ok_or("truncated header")?;
    if version != 2 {
        return Err(format!("version {version}, expected 2"));
    }
    let length = u32_at(8).ok_or("truncated header")?;
    if length > bytes.len() {
        return Err(format!("the header gives {length} bytes, the file has {}", bytes.len()));
    }
    let mut at = 12;
    let mut chunks = Vec::new();
    while at + 8 <= length {
        let len = u32_at(at).ok_or("truncated chunk header")?;
        let kind = u32_at(at + 4).ok_or("truncated chunk header")?;
        let start = at + 8;
        let end = start.checked_add(len).filter(|&e| e <= length).ok_or_else(|| format!("chunk at byte {at} runs past the end"))?;
        chunks.push((kind, &bytes[start..end]));
        at = end.checked_add(3).ok_or("chunk too long")? & !3;
    }
    match chunks.as_slice() {
        [(0x4E4F534A, json), rest @ ..] => Ok((json, rest.iter().find(|(k, _)| *k == 0x004E4942).map(|(_, b)| *b))),
        _ => Err("the first chunk is not JSON".into()),
    }
}

fn mat(c: [[f32; 4]; 4]) -> DMat4 {
    let col = |i: usize| DVec4::new(c[i][0] as f64, c[i][1] as f64, c[i][2] as f64, c[i][3] as f64);
    DMat4::from_cols(col(0), col(1), col(2), col(3))
}

fn add_primitive(
    out: &mut GltfScene,
    prim: &gltf::Primitive,
    m: &DMat4,
    buffers: &[Vec<u8>],
    path: &Path,
    mesh: usize,
    node: usize,
) -> Result<(), SceneError> {
    use gltf::mesh::Mode;
    let what = format!("mesh {mesh} primitive {} (node {node})", prim.index());
    let mode = prim.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        out.warnings.push(format!("{}: {what} is made of {mode:?}, not triangles: skipped", path.display()));
        return Ok(());
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|v| v.as_slice()));
    let positions: Vec<DVec3> = reader
        .read_positions()
        .ok_or_else(|| SceneError::invalid(path, format!("{what}: POSITION is missing or lies outside its buffer")))?
        .map(|p| m.transform_point3(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)))
        .collect();
    if let Some(k) = positions.iter().position(|p| !p.is_finite()) {
        return Err(SceneError::invalid(path, format!("{what}: vertex {k} is not finite")));
    }
    let nv = positions.len();
    let uv: Option<Vec<[f32; 2]>> = match reader.read_tex_coords(0) {
        Some(t) => {
            let t: Vec<[f32; 2]> = t.into_f32().collect();
            if t.len() != nv {
                return Err(SceneError::invalid(path, format!("{what}: TEXCOORD_0 has {} entries for {nv} vertices", t.len())));
            }
            if let Some(k) = t.iter().position(|c| !c[0].is_finite() || !c[1].is_finite()) {
                return Err(SceneError::invalid(path, format!("{what}: TEXCOORD_0 of vertex {k} is not finite")));
            }
            Some(t)
        }
        None => None,
    };
    let idx: Vec<u32> = match prim.indices() {
        Some(_) => reader
            .read_indices()
            .ok_or_else(|| SceneError::invalid(path, format!("{what}: its indices lie outside their buffer")))?
            .into_u32()
            .collect(),
        None => (0..nv as u32).collect(),
    };
    if let Some(k) = idx.iter().position(|&i| i as usize >= nv) {
        return Err(SceneError::invalid(path, format!("{what}: index {k} is {}, but there are {nv} vertices", idx[k])));
    }
    let tris: Vec<[u32; 3]> = match mode {
        Mode::Triangles => {
            if !idx.len().is_multiple_of(3) {
                out.warnings.push(format!("{}: {what}: {} indices is not a multiple of 3; the last are ignored", path.display(), idx.len()));
            }
            idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        }
        Mode::TriangleStrip => (2..idx.len()).map(|k| if k % 2 == 0 { [idx[k - 2], idx[k - 1], idx[k]] } else { [idx[k - 1], idx[k - 2], idx[k]] }).collect(),
        _ => (2..idx.len()).map(|k| [idx[0], idx[k - 1], idx[k]]).collect(),
    };
    // A negative-determinant transform mirrors the primitive: keep its faces' orientation.
    let flip = m.determinant() < 0.0;
    let material = prim.material();
    let name = material.name().map(str::to_string).unwrap_or_else(|| match material.index() {
        Some(i) => format!("material{i}"),
        None => "default".to_string(),
    });
    let mat_id = match out.mesh.material_names.iter().position(|n| *n == name) {
        Some(i) => i as u32,
        None => {
            out.mesh.material_names.push(name.clone());
            (out.mesh.material_names.len() - 1) as u32
        }
    };
    let base = material.pbr_metallic_roughness().base_color_factor();
    out.mesh.material_kd.entry(name.clone()).or_insert([base[0] as f64, base[1] as f64, base[2] as f64]);
    let e = material.emissive_factor();
    let s = material.emissive_strength().unwrap_or(1.0) as f64;
    if e.iter().any(|&c| c > 0.0) {
        out.mesh.material_emission.entry(name).or_insert([e[0] as f64 * s, e[1] as f64 * s, e[2] as f64 * s]);
    }
    let off = out.mesh.positions.len() as u32;
    out.mesh.positions.extend(positions);
    // The UV table, once any primitive has UVs, holds one entry per triangle (NaN without).
    let keep_uv = uv.is_some() || !out.mesh.uv.is_empty();
    if keep_uv {
        out.mesh.uv.resize(out.mesh.triangles.len(), crate::mesh::NO_UV);
    }
    for t in tris {
        let t = if flip { [t[0], t[2], t[1]] } else { t };
        out.mesh.triangles.push([t[0] + off, t[1] + off, t[2] + off]);
        out.mesh.material.push(mat_id);
        if keep_uv {
            out.mesh.uv.push(uv.as_ref().map_or(crate::mesh::NO_UV, |uv| t.map(|i| uv[i as usize])));
        }
    }
    Ok(())
}

/// An external buffer: a `data:` URI (base64) or a file relative to the glTF's folder.
fn read_uri(uri: &str, dir: &Path, path: &Path, index: usize, read: &dyn Fn(&Path) -> std::io::Result<Vec<u8>>) -> Result<Vec<u8>, SceneError> {
    use base64::Engine;
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or_else(|| SceneError::invalid(path, format!("buffer {index}: only base64 data URIs are supported")))?;
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| SceneError::invalid(path, format!("buffer {index}: bad base64 data: {e}")));
    }
    let file = dir.join(percent_decode(uri));
    read(&file).map_err(|e| SceneError::invalid(path, format!("buffer {index} ({}): {e}", file.display())))
}

/// `%20`-style escapes of a relative URI.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let Ok(v) = u8::from_str_radix(&s[i + 1..i + 3], 16) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A glTF with one node (translated by +10 in x) holding a quad as two triangles, its
    /// buffer as a data URI, an emissive material and a camera.
    pub(crate) fn quad_gltf() -> String {
        use base64::Engine;
        let mut bin = Vec::new();
        for p in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]] {
            for c in p {
                bin.extend(c.to_le_bytes());
            }
        }
        for i in [0u16, 1, 2, 0, 2, 3] {
            bin.extend(i.to_le_bytes());
        }
        let data = base64::engine::general_purpose::STANDARD.encode(&bin);
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
            "nodes":[{{"mesh":0,"translation":[10,0,0]}},{{"camera":0,"translation":[0,0,5]}}],
            "cameras":[{{"type":"perspective","perspective":{{"yfov":0.8,"znear":0.1,"aspectRatio":1.5}}}}],
            "materials":[{{"name":"Lamp","emissiveFactor":[1,1,1],"extensions":{{"KHR_materials_emissive_strength":{{"emissiveStrength":4}}}}}}],
            "extensionsUsed":["KHR_materials_emissive_strength"],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"material":0}}]}}],
            "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{data}"}}],
            "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":12}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                         {{"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}}]}}"#,
            bin.len()
        )
    }

    #[test]
    fn quad_with_transform_material_and_camera() {
        let s = parse(quad_gltf().as_bytes(), Path::new("q.gltf")).unwrap();
        assert_eq!(s.mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(s.mesh.positions[1], DVec3::new(11.0, 0.0, 0.0));
        assert_eq!(s.mesh.material_names, vec!["Lamp".to_string()]);
        assert_eq!(s.mesh.material_emission["Lamp"], [4.0, 4.0, 4.0]);
        let c = s.camera.unwrap();
        assert_eq!(c.eye, DVec3::new(0.0, 0.0, 5.0));
        assert_eq!(c.dir, -DVec3::Z);
        assert!((c.yfov - 0.8).abs() < 1e-6);
    }

    #[test]
    fn bad_files_are_errors() {
        let e = parse(b"{not json", Path::new("b.gltf")).err().unwrap().to_string();
        assert!(e.contains("b.gltf") && e.contains("not a valid glTF"), "{e}");
        let short = quad_gltf().replace(r#""byteLength":60,"#, r#""byteLength":600,"#);
        let e = parse(short.as_bytes(), Path::new("s.gltf")).err().unwrap().to_string();
        assert!(e.contains("truncated") || e.contains("outside"), "{e}");
        let missing = quad_gltf().replace("data:application/octet-stream;base64,", "nothere.bin#");
        let e = parse(missing.as_bytes(), Path::new("m.gltf")).err().unwrap().to_string();
        assert!(e.contains("buffer 0"), "{e}");
    }

    /// An accessor of count 0 (the gltf crate's reader subtracted 1 from it and panicked; found
    /// by fuzzing), and one whose elements run past its buffer view.
    #[test]
    fn accessors_must_fit_their_views() {
        let empty = quad_gltf().replace(r#""count":4,"type":"VEC3""#, r#""count":0,"type":"VEC3""#);
        let e = parse(empty.as_bytes(), Path::new("e.gltf")).err().unwrap().to_string();
        assert!(e.contains("e.gltf") && e.contains("accessor 0: count 0"), "{e}");
        let long = quad_gltf().replace(r#""count":6,"type":"SCALAR""#, r#""count":7,"type":"SCALAR""#);
        let e = parse(long.as_bytes(), Path::new("l.gltf")).err().unwrap().to_string();
        assert!(e.contains("accessor 1: 7 elements of 2 bytes") && e.contains("view of 12 bytes"), "{e}");
        let huge = quad_gltf().replace(r#""count":6,"type":"SCALAR""#, r#""count":18446744073709551615,"type":"SCALAR""#);
        assert!(parse(huge.as_bytes(), Path::new("h.gltf")).is_err());
    }
}
