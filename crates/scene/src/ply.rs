//! PLY (ascii, binary little and big endian): the `vertex` element's `x y z` (and texture
//! coordinates `u v`, `s t`, `texture_u texture_v` or `texture_s texture_t`) and the `face`
//! element's index list (`vertex_indices` or `vertex_index`); other elements and properties are
//! read past. Errors name the header line or the element index.

use crate::error::SceneError;
use crate::mesh::Mesh;
use glam::DVec3;
use std::io::BufRead;
use std::path::Path;

/// Vertex properties read as texture coordinates (the names PLY writers use).
const UV_NAMES: [(&str, &str); 4] = [("u", "v"), ("s", "t"), ("texture_u", "texture_v"), ("texture_s", "texture_t")];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar { name: String, ty: Scalar },
    List { name: String, count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Format {
    Ascii,
    Le,
    Be,
}

/// Reads values one at a time from the body, in the file's format.
struct Body<'a> {
    r: &'a mut dyn BufRead,
    format: Format,
    tokens: std::vec::IntoIter<String>,
    line: String,
}

impl Body<'_> {
    fn next(&mut self, ty: Scalar) -> Result<f64, String> {
        match self.format {
            Format::Ascii => {
                let tok = loop {
                    if let Some(t) = self.tokens.next() {
                        break t;
                    }
                    self.line.clear();
                    let n = self.r.read_line(&mut self.line).map_err(|e| e.to_string())?;
                    if n == 0 {
                        return Err("unexpected end of file".into());
                    }
                    self.tokens = self.line.split_ascii_whitespace().map(str::to_string).collect::<Vec<_>>().into_iter();
                };
                tok.parse::<f64>().map_err(|_| format!("bad number '{tok}'"))
            }
            _ => {
                let mut b = [0u8; 8];
                let n = ty.size();
                self.r.read_exact(&mut b[..n]).map_err(|_| "unexpected end of file".to_string())?;
                if self.format == Format::Be {
                    b[..n].reverse();
                }
                Ok(match ty {
                    Scalar::I8 => b[0] as i8 as f64,
                    Scalar::U8 => b[0] as f64,
                    Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F64 => f64::from_le_bytes(b),
                })
            }
        }
    }
}

fn parse_header(r: &mut dyn BufRead, path: &Path) -> Result<(Format, Vec<Element>), SceneError> {
    let mut line = String::new();
    let mut lineno = 0;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        line.clear();
        if r.read_line(&mut line).map_err(|e| SceneError::io(path, e))? == 0 {
            return Err(SceneError::parse(path, lineno, "PLY header has no end_header"));
        }
        lineno += 1;
        let toks: Vec<&str> = line.split_ascii_whitespace().collect();
        if lineno == 1 {
            if toks != ["ply"] {
                return Err(SceneError::parse(path, 1, "not a PLY file (first line is not 'ply')"));
            }
            continue;
        }
        let bad = |m: &str| SceneError::parse(path, lineno, m.to_string());
        match toks.first().copied() {
            Some("format") => {
                format = Some(match toks.get(1).copied() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::Le,
                    Some("binary_big_endian") => Format::Be,
                    _ => return Err(bad("unknown PLY format")),
                })
            }
            Some("element") => {
                let (Some(name), Some(count)) = (toks.get(1), toks.get(2).and_then(|c| c.parse().ok())) else {
                    return Err(bad("malformed element line"));
                };
                elements.push(Element { name: name.to_string(), count, props: Vec::new() });
            }
            Some("property") => {
                let el = elements.last_mut().ok_or_else(|| bad("property before any element"))?;
                if toks.get(1) == Some(&"list") {
                    let (Some(c), Some(i), Some(name)) =
                        (toks.get(2).and_then(|s| Scalar::parse(s)), toks.get(3).and_then(|s| Scalar::parse(s)), toks.get(4))
                    else {
                        return Err(bad("malformed list property"));
                    };
                    el.props.push(Property::List { name: name.to_string(), count: c, item: i });
                } else {
                    let (Some(ty), Some(name)) = (toks.get(1).and_then(|s| Scalar::parse(s)), toks.get(2)) else {
                        return Err(bad("malformed property"));
                    };
                    el.props.push(Property::Scalar { name: name.to_string(), ty });
                }
            }
            Some("end_header") => break,
            Some("comment") | Some("obj_info") | None => {}
            Some(other) => return Err(bad(&format!("unknown header keyword '{other}'"))),
        }
    }
    let format = format.ok_or_else(|| SceneError::parse(path, lineno, "PLY header has no format line"))?;
    Ok((format, elements))
}

pub fn parse(r: &mut dyn BufRead, path: &Path) -> Result<Mesh, SceneError> {
    let (format, elements) = parse_header(r, path)?;
    let mut body = Body { r, format, tokens: Vec::new().into_iter(), line: String::new() };
    let mut mesh = Mesh::default();
    let mut idx: Vec<u32> = Vec::new();
    let mut vertex_uv: Vec<[f32; 2]> = Vec::new();
    for el in &elements {
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        let xyz: Vec<Option<usize>> = el
            .props
            .iter()
            .map(|p| match p {
                Property::Scalar { name, .. } if is_vertex => ["x", "y", "z"].iter().position(|a| a == name).or_else(|| {
                    UV_NAMES.iter().find_map(|(u, v)| if name == u { Some(3) } else if name == v { Some(4) } else { None })
                }),
                _ => None,
            })
            .collect();
        let has_uv = is_vertex && xyz.contains(&Some(3)) && xyz.contains(&Some(4));
        if is_vertex && (0..3).any(|k| !xyz.contains(&Some(k))) {
            return Err(SceneError::invalid(path, "PLY vertex element lacks x, y or z"));
        }
        let face_list = el.props.iter().position(|p| {
            matches!(p, Property::List { name, .. } if name == "vertex_indices" || name == "vertex_index")
        });
        // An element without properties occupies no bytes, however many it declares (a fuzzed
        // header with billions of them used to loop for minutes).
        if el.props.is_empty() {
            continue;
        }
        for i in 0..el.count {
            let err = |m: String| SceneError::invalid(path, format!("{} {i}: {m}", el.name));
            let mut p = [0.0f64; 5];
            idx.clear();
            for (k, prop) in el.props.iter().enumerate() {
                match prop {
                    Property::Scalar { ty, .. } => {
                        let v = body.next(*ty).map_err(err)?;
                        if let Some(Some(a)) = xyz.get(k) {
                            p[*a] = v;
                        }
                    }
                    Property::List { count, item, .. } => {
                        let n = body.next(*count).map_err(err)?;
                        if !(0.0..=1e6).contains(&n) {
                            return Err(err(format!("bad list length {n}")));
                        }
                        for _ in 0..n as usize {
                            let v = body.next(*item).map_err(err)?;
                            if is_face && face_list == Some(k) {
                                if !(v >= 0.0 && v.fract() == 0.0 && v < u32::MAX as f64) {
                                    return Err(err(format!("bad vertex index {v}")));
                                }
                                idx.push(v as u32);
                            }
                        }
                    }
                }
            }
            if is_vertex {
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(err("non-finite coordinate".into()));
                }
                mesh.positions.push(DVec3::new(p[0], p[1], p[2]));
                if has_uv {
                    vertex_uv.push([p[3] as f32, 1.0 - p[4] as f32]);
                }
            }
            if is_face {
                if idx.len() < 3 {
                    return Err(err(format!("face has {} vertices, expected 3 or more", idx.len())));
                }
                mesh.push_polygon(&idx, u32::MAX);
            }
        }
    }
    let nv = mesh.positions.len() as u32;
    if let Some((t, _)) = mesh.triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&i| i >= nv)) {
        return Err(SceneError::invalid(path, format!("face of triangle {t} refers to a vertex beyond the {nv} vertices")));
    }
    if !vertex_uv.is_empty() {
        mesh.uv = mesh.triangles.iter().map(|t| t.map(|i| vertex_uv[i as usize])).collect();
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASCII: &str = "ply\nformat ascii 1.0\ncomment hi\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n4 0 1 2 3\n";

    #[test]
    fn ascii_and_binary_agree() {
        let a = parse(&mut ASCII.as_bytes(), Path::new("a.ply")).unwrap();
        assert_eq!(a.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        for (fmt, be) in [("binary_little_endian", false), ("binary_big_endian", true)] {
            let mut b: Vec<u8> = format!("ply\nformat {fmt} 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n").into_bytes();
            for p in &a.positions {
                for c in p.to_array() {
                    b.extend(if be { c.to_be_bytes() } else { c.to_le_bytes() });
                }
            }
            b.push(4);
            for i in 0u32..4 {
                b.extend(if be { i.to_be_bytes() } else { i.to_le_bytes() });
            }
            let m = parse(&mut b.as_slice(), Path::new("b.ply")).unwrap();
            assert_eq!(m, a);
        }
    }

    #[test]
    fn truncated_file_names_the_element() {
        let s = &ASCII[..ASCII.len() - 6];
        let e = parse(&mut s.as_bytes(), Path::new("a.ply")).unwrap_err().to_string();
        assert!(e.contains("a.ply") && e.contains("face 0"), "{e}");
    }
}
