//! Wavefront OBJ: `v` positions, `vt` texture coordinates and `f` faces (`i`, `i/t`, `i//n`, `i/t/n`, negative indices
//! relative to the end), `usemtl` and `mtllib` for diffuse colours. Other statements are ignored. Written here rather than taken from a
//! crate so that every error names its line.

use crate::error::SceneError;
use crate::mesh::Mesh;
use glam::DVec3;
use std::io::BufRead;
use std::path::Path;

pub fn parse(reader: &mut impl BufRead, path: &Path) -> Result<Mesh, SceneError> {
    let mut mesh = Mesh::default();
    let mut line = String::new();
    let mut lineno = 0usize;
    let mut idx: Vec<u32> = Vec::with_capacity(8);
    let mut tex: Vec<[f32; 2]> = Vec::new();
    let mut corner_uv: Vec<[f32; 2]> = Vec::with_capacity(8);
    // Faces whose texture indices name no `vt` before them, and the first such.
    let mut bad_uv: (usize, Option<(usize, i64, i64)>) = (0, None);
    // Faces are checked against the vertex count at the end (OBJ allows forward references).
    let mut face_lines: Vec<(usize, usize)> = Vec::new();
    let mut current = u32::MAX;
    loop {
        line.clear();
        let n = reader.read_line(&mut line).map_err(|e| SceneError::io(path, e))?;
        if n == 0 {
            break;
        }
        lineno += 1;
        let s = line.trim();
        let mut it = s.split_ascii_whitespace();
        match it.next() {
            Some("v") => {
                let mut c = [0.0f64; 3];
                for (k, ci) in c.iter_mut().enumerate() {
                    let tok = it.next().ok_or_else(|| {
                        SceneError::parse(path, lineno, format!("vertex has {k} coordinates, expected 3"))
                    })?;
                    *ci = tok.parse::<f64>().map_err(|_| {
                        SceneError::parse(path, lineno, format!("bad vertex coordinate '{tok}'"))
                    })?;
                    if !ci.is_finite() {
                        return Err(SceneError::parse(path, lineno, format!("non-finite vertex coordinate '{tok}'")));
                    }
                }
                mesh.positions.push(DVec3::from_array(c));
            }
            Some("vt") => {
                // `vt u [v [w]]`; v defaults to 0. Stored with the origin at the top-left.
                let mut c = [0.0f32; 2];
                for (k, ci) in c.iter_mut().enumerate() {
                    let Some(tok) = it.next() else {
                        if k == 0 {
                            return Err(SceneError::parse(path, lineno, "texture coordinate has no u"));
                        }
                        break;
                    };
                    *ci = tok.parse::<f32>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                        SceneError::parse(path, lineno, format!("bad texture coordinate '{tok}'"))
                    })?;
                }
                tex.push([c[0], 1.0 - c[1]]);
            }
            Some("usemtl") => {
                let name = s[6..].trim().to_string();
                current = match mesh.material_names.iter().position(|m| *m == name) {
                    Some(i) => i as u32,
                    None => {
                        mesh.material_names.push(name);
                        (mesh.material_names.len() - 1) as u32
                    }
                };
            }
            Some("mtllib") => mesh.mtllibs.push(s[6..].trim().into()),
            Some("f") => {
                idx.clear();
                corner_uv.clear();
                let mut all_uv = true;
                let nv = mesh.positions.len() as i64;
                for tok in it {
                    let mut fields = tok.split('/');
                    let first = fields.next().unwrap_or("");
                    // The texture index, when present and valid (`vt` lines come before their faces).
                    match fields.next().filter(|t| !t.is_empty()).and_then(|t| t.parse::<i64>().ok()) {
                        Some(ti) if all_uv => {
                            let nt = tex.len() as i64;
                            let k = if ti > 0 { ti - 1 } else { nt + ti };
                            if (0..nt).contains(&k) && ti != 0 {
                                corner_uv.push(tex[k as usize]);
                            } else {
                                // UVs are optional: the face keeps its place, without them.
                                all_uv = false;
                                bad_uv.0 += 1;
                                bad_uv.1.get_or_insert((lineno, ti, nt));
                            }
                        }
                        _ => all_uv = false,
                    }
                    let i: i64 = first
                        .parse()
                        .map_err(|_| SceneError::parse(path, lineno, format!("bad face index '{tok}'")))?;
                    let abs = if i > 0 {
                        i - 1
                    } else if i < 0 {
                        nv + i
                    } else {
                        return Err(SceneError::parse(path, lineno, "face index 0 (OBJ indices start at 1)"));
                    };
                    if abs < 0 || abs > u32::MAX as i64 / 2 {
                        return Err(SceneError::parse(path, lineno, format!("face index {i} out of range")));
                    }
                    idx.push(abs as u32);
                }
                if idx.len() < 3 {
                    return Err(SceneError::parse(path, lineno, format!("face has {} vertices, expected 3 or more", idx.len())));
                }
                let before = mesh.triangles.len();
                if !all_uv {
                    corner_uv.clear();
                }
                mesh.push_polygon_uv(&idx, &corner_uv, current);
                face_lines.push((mesh.triangles.len() - before, lineno));
            }
            _ => {}
        }
    }
    // Check indices, naming the line of the first bad face.
    let nv = mesh.positions.len() as u32;
    let mut t = 0;
    for (count, lineno) in face_lines {
        for tri in &mesh.triangles[t..t + count] {
            if let Some(bad) = tri.iter().find(|&&i| i >= nv) {
                return Err(SceneError::parse(
                    path,
                    lineno,
                    format!("face refers to vertex {} but the file has {nv} vertices", bad + 1),
                ));
            }
        }
        t += count;
    }
    mesh.finish_uv();
    if let (n, Some((line, ti, nt))) = bad_uv {
        mesh.warnings.push(format!(
            "{}:{line}: face refers to texture coordinate {ti} but {nt} come before it ({n} such corners): those faces have no UVs",
            path.display()
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(s: &str) -> Result<Mesh, SceneError> {
        parse(&mut s.as_bytes(), Path::new("t.obj"))
    }

    #[test]
    fn fan_splits_polygons_and_reads_slashes() {
        let m = parse_str("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1/1 2/2/2 3//3 -1\n").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn texture_coordinates_per_corner() {
        let m = parse_str("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\nf 1 2 3\n").unwrap();
        assert_eq!(m.uv.len(), 3);
        assert_eq!(m.uv[0], [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]);
        assert_eq!(m.uv[1], [[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]]);
        assert!(m.has_uv(0) && !m.has_uv(2));
        let m = parse_str("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/1 2/2 3/1\n").unwrap();
        assert!(m.uv.is_empty() && m.warnings[0].contains("t.obj:5") && m.warnings[0].contains("texture coordinate 2"), "{:?}", m.warnings);
        assert!(parse_str("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n").unwrap().uv.is_empty());
    }

    #[test]
    fn errors_name_the_line() {
        let e = parse_str("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 7\n").unwrap_err().to_string();
        assert!(e.contains("t.obj:4"), "{e}");
        let e = parse_str("v 0 0\n").unwrap_err().to_string();
        assert!(e.contains("t.obj:1"), "{e}");
        let e = parse_str("v 0 nan 0\n").unwrap_err().to_string();
        assert!(e.contains("non-finite"), "{e}");
    }
}
