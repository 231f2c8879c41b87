//! A Mitsuba 3 XML subset (parsed with `roxmltree`), so that a scene already rendered with
//! Mitsuba can be given to linespace as it is:
//!
//! - `<default name value>` and `$name` substitution in attribute values;
//! - shapes `obj`, `ply` (`filename`, relative to the XML file), `rectangle` (the square
//!   [−1, 1]² of z = 0, normal +z) and `cube` ([−1, 1]³), each with its `to_world` transform
//!   (`translate`, `scale`, `rotate`, `matrix`, `lookat`, applied in order) and `flip_normals`;
//! - `area` emitters inside a shape: the shape becomes a light (a rectangle, or a mesh whose
//!   triangles tile a planar convex polygon), emitting on its normal's side, with radiance a
//!   `float`, `spectrum` (one value) or `rgb` (its luminance). The emitter's shape stays in the
//!   mesh as geometry, as in Mitsuba, where it occludes from behind;
//! - `diffuse` BSDFs (also inside `twosided`, or referenced by `<ref id>`) give the diffuse
//!   colour `reflectance` (`rgb` or `float`) used by `render --albedo`;
//! - a `perspective` sensor: `fov` with `fov_axis` (`x`, `y`, `diagonal`, `smaller`, `larger`),
//!   `to_world` (a look-at or any rigid transform: eye, view direction +z, up +y), and the
//!   film's `width` and `height` (defaults 768 × 576, as Mitsuba's).
//!
//! Everything else (integrators, samplers, filters, other shapes, emitters and BSDFs) is
//! skipped with a warning that names the element and its line.
//!
//! Triangle indexing: shapes in file order; a rectangle is the two triangles (0, 1, 2), (0, 2, 3)
//! of its corners (−1, −1), (1, −1), (1, 1), (−1, 1); a cube twelve triangles.

use crate::error::SceneError;
use crate::mesh::Mesh;
use crate::scene::{camera_from, light_from_triangles, luminance, make_light_polygon, make_radiance, Files, Light, Scene};
use glam::{DMat3, DMat4, DVec3};
use std::collections::HashMap;
use std::path::Path;

/// Load a Mitsuba 3 XML scene.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
    parse(&text, path)
}

struct Ctx<'a> {
    path: &'a Path,
    doc: &'a roxmltree::Document<'a>,
    defaults: HashMap<String, String>,
    bsdfs: HashMap<String, [f64; 3]>,
    warnings: Vec<String>,
}

impl<'a> Ctx<'a> {
    fn line(&self, n: roxmltree::Node) -> usize {
        self.doc.text_pos_at(n.range().start).row as usize
    }
    fn err(&self, n: roxmltree::Node, msg: impl Into<String>) -> SceneError {
        SceneError::parse(self.path, self.line(n), msg)
    }
    fn warn(&mut self, n: roxmltree::Node, what: &str) {
        let line = self.line(n);
        self.warnings.push(format!("{}:{line}: {what}", self.path.display()));
    }
    /// An attribute with `$name` defaults substituted.
    fn attr(&self, n: roxmltree::Node, key: &str) -> Option<String> {
        let v = n.attribute(key)?;
        if !v.contains('$') {
            return Some(v.to_string());
        }
        let mut out = v.to_string();
        // Longest names first, so that `$spp2` is not read as `$spp` followed by `2`.
        let mut names: Vec<&String> = self.defaults.keys().collect();
        names.sort_by_key(|k| std::cmp::Reverse(k.len()));
        for k in names {
            out = out.replace(&format!("${k}"), &self.defaults[k]);
        }
        Some(out)
    }
    fn need(&self, n: roxmltree::Node, key: &str) -> Result<String, SceneError> {
        self.attr(n, key).ok_or_else(|| self.err(n, format!("<{}> needs a '{key}' attribute", n.tag_name().name())))
    }
    fn number(&self, n: roxmltree::Node, key: &str) -> Result<Option<f64>, SceneError> {
        match self.attr(n, key) {
            None => Ok(None),
            Some(s) => match s.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(self.err(n, format!("'{key}' = \"{s}\" is not a finite number"))),
            },
        }
    }
    /// A list of numbers separated by commas and/or spaces.
    fn numbers(&self, n: roxmltree::Node, s: &str) -> Result<Vec<f64>, SceneError> {
        s.split(|c: char| c == ',' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .map(|t| match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(self.err(n, format!("\"{t}\" is not a finite number"))),
            })
            .collect()
    }
    fn vec3(&self, n: roxmltree::Node, key: &str) -> Result<DVec3, SceneError> {
        let s = self.need(n, key)?;
        let v = self.numbers(n, &s)?;
        match v.as_slice() {
            [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
            [x] => Ok(DVec3::splat(*x)),
            _ => Err(self.err(n, format!("'{key}' must hold 3 numbers, got \"{s}\""))),
        }
    }
    /// x/y/z attributes or a `value` triple; `default` for missing components.
    fn xyz(&self, n: roxmltree::Node, default: f64) -> Result<DVec3, SceneError> {
        if n.attribute("value").is_some() {
            return self.vec3(n, "value");
        }
        Ok(DVec3::new(
            self.number(n, "x")?.unwrap_or(default),
            self.number(n, "y")?.unwrap_or(default),
            self.number(n, "z")?.unwrap_or(default),
        ))
    }
    /// A colour property (`rgb`, `float`, `spectrum` with one value) as RGB.
    fn color(&self, n: roxmltree::Node) -> Result<[f64; 3], SceneError> {
        let s = self.need(n, "value")?;
        let v = self.numbers(n, &s)?;
        match (n.tag_name().name(), v.as_slice()) {
            ("rgb", [r, g, b]) => Ok([*r, *g, *b]),
            ("float" | "spectrum" | "rgb", [x]) => Ok([*x; 3]),
            _ => Err(self.err(n, format!("<{}> value \"{s}\" is not a colour linespace reads (rgb triple or one number)", n.tag_name().name()))),
        }
    }
}

fn elements<'a, 'i>(n: roxmltree::Node<'a, 'i>) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> {
    n.children().filter(|c| c.is_element())
}

fn named<'a, 'i>(n: roxmltree::Node<'a, 'i>, name: &str) -> Option<roxmltree::Node<'a, 'i>> {
    elements(n).find(|c| c.attribute("name") == Some(name))
}

/// Parse Mitsuba XML text (`path` names it in errors and locates relative files).
pub fn parse(text: &str, path: &Path) -> Result<Scene, SceneError> {
    parse_with(text, path, &Files::DISK)
}

/// [`parse`] with the shapes' files read by `files` (the fuzz target loads none).
pub fn parse_with(text: &str, path: &Path, files: &Files) -> Result<Scene, SceneError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let p = e.pos();
        SceneError::parse(path, p.row as usize, format!("not well-formed XML: {e}"))
    })?;
    let root = doc.root_element();
    if root.tag_name().name() != "scene" {
        return Err(SceneError::parse(path, 1, format!("the root element is <{}>, expected <scene>", root.tag_name().name())));
    }
    let mut cx = Ctx { path, doc: &doc, defaults: HashMap::new(), bsdfs: HashMap::new(), warnings: Vec::new() };
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut mesh = Mesh::default();
    let mut lights = Vec::new();
    let mut camera = None;
    let mut kd: HashMap<String, [f64; 3]> = HashMap::new();
    for n in elements(root) {
        match n.tag_name().name() {
            "default" => {
                let k = cx.need(n, "name")?;
                let v = cx.need(n, "value")?;
                cx.defaults.entry(k).or_insert(v);
            }
            "bsdf" => {
                let color = bsdf_color(&mut cx, n)?;
                if let Some(id) = n.attribute("id") {
                    cx.bsdfs.insert(id.to_string(), color);
                }
            }
            "shape" => {
                let k = mesh.material_names.len();
                let (part, light) = shape(&mut cx, n, dir, k, files)?;
                if let Some(l) = light {
                    lights.push(l);
                }
                for (name, c) in &part.material_kd {
                    kd.insert(name.clone(), *c);
                }
                mesh.append(part);
            }
            "sensor" => {
                if camera.is_some() {
                    cx.warn(n, "a second <sensor> is ignored (linespace uses the first)");
                    continue;
                }
                camera = sensor(&mut cx, n)?;
            }
            "integrator" | "sampler" | "film" | "rfilter" => {
                let t = n.attribute("type").unwrap_or("?").to_string();
                cx.warn(n, &format!("<{} type=\"{t}\"> is ignored (linespace computes exact direct light or AO)", n.tag_name().name()));
            }
            other => {
                let t = n.attribute("type").map(|t| format!(" type=\"{t}\"")).unwrap_or_default();
                cx.warn(n, &format!("<{other}{t}> is not supported and is ignored"));
            }
        }
    }
    if mesh.triangles.is_empty() {
        return Err(SceneError::invalid(path, "the scene has no shape linespace can load (obj, ply, rectangle, cube)"));
    }
    let albedo = mesh.material_names.iter().map(|n| kd.get(n).copied().unwrap_or([1.0; 3])).collect();
    let mut scene = Scene::from_parts(mesh, lights, camera);
    scene.path = path.to_path_buf();
    scene.albedo = albedo;
    scene.warnings = std::mem::take(&mut cx.warnings);
    scene.warnings.extend(std::mem::take(&mut scene.mesh.warnings));
    Ok(scene)
}

/// The diffuse colour of a BSDF element (white, with a warning, for what is not diffuse).
fn bsdf_color(cx: &mut Ctx, n: roxmltree::Node) -> Result<[f64; 3], SceneError> {
    let t = n.attribute("type").unwrap_or("");
    match t {
        "diffuse" => match named(n, "reflectance") {
            Some(r) if matches!(r.tag_name().name(), "rgb" | "float" | "spectrum") => cx.color(r),
            Some(r) => {
                cx.warn(r, &format!("<{}> reflectance is not supported (white is used)", r.tag_name().name()));
                Ok([1.0; 3])
            }
            None => Ok([0.5; 3]),
        },
        "twosided" => match elements(n).find(|c| c.tag_name().name() == "bsdf") {
            Some(inner) => bsdf_color(cx, inner),
            None => Ok([1.0; 3]),
        },
        _ => {
            cx.warn(n, &format!("<bsdf type=\"{t}\"> is not diffuse: linespace shades it as white diffuse"));
            Ok([1.0; 3])
        }
    }
}

/// A `to_world` transform: its operations applied in order.
fn transform(cx: &Ctx, n: roxmltree::Node) -> Result<DMat4, SceneError> {
    let mut m = DMat4::IDENTITY;
    for op in elements(n) {
        let t = match op.tag_name().name() {
            "translate" => DMat4::from_translation(cx.xyz(op, 0.0)?),
            "scale" => DMat4::from_scale(cx.xyz(op, 1.0)?),
            "rotate" => {
                let axis = if op.attribute("axis").is_some() { cx.vec3(op, "axis")? } else { cx.xyz(op, 0.0)? };
                let angle = cx.number(op, "angle")?.ok_or_else(|| cx.err(op, "<rotate> needs an 'angle' (degrees)"))?;
                if axis.length() == 0.0 {
                    return Err(cx.err(op, "<rotate> has a zero axis"));
                }
                DMat4::from_axis_angle(axis.normalize(), angle.to_radians())
            }
            "matrix" => {
                let s = cx.need(op, "value")?;
                let v = cx.numbers(op, &s)?;
                match v.len() {
                    16 => DMat4::from_cols_array(&[
                        v[0], v[4], v[8], v[12], v[1], v[5], v[9], v[13], v[2], v[6], v[10], v[14], v[3], v[7], v[11], v[15],
                    ]),
                    9 => DMat4::from_mat3(DMat3::from_cols_array(&[v[0], v[3], v[6], v[1], v[4], v[7], v[2], v[5], v[8]])),
                    k => return Err(cx.err(op, format!("<matrix> has {k} numbers, expected 16 (or 9)"))),
                }
            }
            "lookat" => {
                let origin = cx.vec3(op, "origin")?;
                let target = cx.vec3(op, "target")?;
                let up = if op.attribute("up").is_some() { cx.vec3(op, "up")? } else { DVec3::Y };
                let dir = (target - origin).normalize_or_zero();
                let left = up.cross(dir).normalize_or_zero();
                if dir == DVec3::ZERO || left == DVec3::ZERO {
                    return Err(cx.err(op, "<lookat>: origin equals target, or up is parallel to the view direction"));
                }
                let new_up = dir.cross(left);
                DMat4::from_cols(left.extend(0.0), new_up.extend(0.0), dir.extend(0.0), origin.extend(1.0))
            }
            other => return Err(cx.err(op, format!("<{other}> is not a transform operation (translate, scale, rotate, matrix, lookat)"))),
        };
        m = t * m;
    }
    if !m.is_finite() || m.determinant() == 0.0 {
        return Err(cx.err(n, "the transform is singular or not finite"));
    }
    Ok(m)
}

/// One `<shape>`: its triangles (material `shape<k>` or its BSDF's id) and its light, if any.
fn shape(cx: &mut Ctx, n: roxmltree::Node, dir: &Path, k: usize, files: &Files) -> Result<(Mesh, Option<Light>), SceneError> {
    let t = cx.attr(n, "type").unwrap_or_default();
    let line = cx.line(n);
    let what = format!("shape at line {line}");
    let m = match named(n, "to_world") {
        Some(tw) if tw.tag_name().name() == "transform" => transform(cx, tw)?,
        _ => DMat4::IDENTITY,
    };
    let flip = match named(n, "flip_normals") {
        Some(b) => cx.attr(b, "value").as_deref() == Some("true"),
        None => false,
    };
    let mut mesh = match t.as_str() {
        "obj" | "ply" => {
            let f = named(n, "filename").ok_or_else(|| cx.err(n, format!("<shape type=\"{t}\"> needs a <string name=\"filename\">")))?;
            let file = dir.join(cx.need(f, "value")?);
            let (mut part, _) = (files.mesh)(&file)?;
            for p in &mut part.positions {
                *p = m.transform_point3(*p);
            }
            part
        }
        "rectangle" => {
            let c = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
            Mesh {
                positions: c.iter().map(|&(x, y)| m.transform_point3(DVec3::new(x, y, 0.0))).collect(),
                triangles: vec![[0, 1, 2], [0, 2, 3]],
                ..Default::default()
            }
        }
        "cube" => {
            let mut positions = Vec::new();
            let mut triangles = Vec::new();
            for axis in 0..3 {
                for s in [-1.0, 1.0] {
                    // Face of the cube normal to `axis` on side `s`, counter-clockwise seen from outside.
                    let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                    let base = positions.len() as u32;
                    for (u, v) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                        let mut p = [0.0; 3];
                        p[axis] = s;
                        p[a] = u;
                        p[b] = v * s;
                        positions.push(m.transform_point3(DVec3::from_array(p)));
                    }
                    triangles.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
                }
            }
            Mesh { positions, triangles, ..Default::default() }
        }
        other => {
            cx.warn(n, &format!("<shape type=\"{other}\"> is not supported (obj, ply, rectangle, cube) and is ignored"));
            return Ok((Mesh::default(), None));
        }
    };
    // Placed by its transform: still within range (the file's own vertices were checked).
    if let Some(msg) = mesh.out_of_range(|k| format!("vertex {}", k + 1)) {
        return Err(cx.err(n, format!("{what}: {msg}")));
    }
    // Mirroring transforms (negative determinant) and flip_normals turn the faces over.
    let mirrored = matches!(t.as_str(), "rectangle" | "cube") && m.determinant() < 0.0;
    if mirrored ^ flip {
        for tri in &mut mesh.triangles {
            tri.swap(1, 2);
        }
        for c in &mut mesh.uv {
            c.swap(1, 2);
        }
    }
    // Material: the BSDF's id (or shape<k>) for the whole shape.
    let mut color = None;
    let mut mat_name = format!("shape{k}");
    let mut emitter = None;
    for c in elements(n) {
        match c.tag_name().name() {
            "bsdf" => {
                color = Some(bsdf_color(cx, c)?);
                if let Some(id) = c.attribute("id") {
                    mat_name = id.to_string();
                }
            }
            "ref" => {
                let id = cx.need(c, "id")?;
                match cx.bsdfs.get(&id) {
                    Some(col) => {
                        color = Some(*col);
                        mat_name = id;
                    }
                    None => return Err(cx.err(c, format!("<ref id=\"{id}\"> names no <bsdf> defined before it"))),
                }
            }
            "emitter" => emitter = Some(c),
            "string" | "transform" | "boolean" => {
                let name = c.attribute("name").unwrap_or("");
                if !matches!(name, "filename" | "to_world" | "flip_normals" | "face_normals") {
                    cx.warn(c, &format!("shape property \"{name}\" is ignored"));
                }
            }
            other => {
                let name = c.attribute("name").unwrap_or("");
                cx.warn(c, &format!("shape property <{other} name=\"{name}\"> is ignored"));
            }
        }
    }
    if mesh.triangles.is_empty() {
        return Err(cx.err(n, format!("{what} has no faces")));
    }
    mesh.material_names = vec![mat_name.clone()];
    mesh.material = vec![0; mesh.triangles.len()];
    if let Some(col) = color {
        mesh.material_kd.insert(mat_name, col);
    }
    let light = match emitter {
        None => None,
        Some(e) if e.attribute("type") == Some("area") => {
            let radiance = match named(e, "radiance") {
                Some(r) => luminance(cx.color(r)?),
                None => 1.0,
            };
            let radiance = make_radiance(radiance, &format!("area emitter of the {what}")).map_err(|m| cx.err(e, m))?;
            let tris: Vec<[DVec3; 3]> = mesh.triangles.iter().map(|t| t.map(|i| mesh.positions[i as usize])).collect();
            let polygon = if t == "rectangle" {
                let v: Vec<DVec3> = if mesh.triangles[0] == [0, 1, 2] { mesh.positions.clone() } else { mesh.positions.iter().rev().copied().collect() };
                make_light_polygon(&v, &format!("the area emitter of the {what}"))
            } else {
                light_from_triangles(&tris, &format!("the area emitter of the {what}"))
            }
            .map_err(|m| cx.err(e, m))?;
            Some(Light { polygon, radiance })
        }
        Some(e) => {
            let t = e.attribute("type").unwrap_or("?");
            cx.warn(e, &format!("<emitter type=\"{t}\"> on a shape is not supported (area only) and is ignored"));
            None
        }
    };
    Ok((mesh, light))
}

/// The first `perspective` sensor as a camera.
fn sensor(cx: &mut Ctx, n: roxmltree::Node) -> Result<Option<crate::scene::Camera>, SceneError> {
    let t = cx.attr(n, "type").unwrap_or_default();
    if t != "perspective" && t != "thinlens" {
        cx.warn(n, &format!("<sensor type=\"{t}\"> is not supported (perspective) and is ignored"));
        return Ok(None);
    }
    if t == "thinlens" {
        cx.warn(n, "<sensor type=\"thinlens\"> is used as a pinhole (no depth of field)");
    }
    let m = match named(n, "to_world") {
        Some(tw) => transform(cx, tw)?,
        None => DMat4::IDENTITY,
    };
    let (mut width, mut height) = (768u32, 576u32);
    if let Some(film) = elements(n).find(|c| c.tag_name().name() == "film") {
        for c in elements(film) {
            let name = c.attribute("name").unwrap_or("");
            match (c.tag_name().name(), name) {
                ("integer", "width" | "height") => {
                    let v = cx.number(c, "value")?.unwrap_or(0.0);
                    if !(v >= 1.0 && v.fract() == 0.0 && v <= 65536.0) {
                        return Err(cx.err(c, format!("film {name} must be a positive integer, got {v}")));
                    }
                    if name == "width" {
                        width = v as u32
                    } else {
                        height = v as u32
                    }
                }
                _ => {
                    let tag = c.tag_name().name().to_string();
                    cx.warn(c, &format!("film property <{tag} name=\"{name}\"> is ignored"));
                }
            }
        }
    }
    let fov = match named(n, "fov") {
        Some(f) => cx.number(f, "value")?.ok_or_else(|| cx.err(f, "<float name=\"fov\"> needs a value"))?,
        None => return Err(cx.err(n, "the sensor needs a <float name=\"fov\"> (degrees)")),
    };
    if !(fov > 0.0 && fov < 180.0) {
        return Err(cx.err(n, format!("fov must be in (0, 180) degrees, got {fov}")));
    }
    let axis = named(n, "fov_axis").and_then(|a| cx.attr(a, "value")).unwrap_or_else(|| "x".into());
    let (w, h) = (width as f64, height as f64);
    let half = (fov.to_radians() * 0.5).tan();
    let tan_y = match axis.as_str() {
        "x" => half * h / w,
        "y" => half,
        "diagonal" => half * h / (w * w + h * h).sqrt(),
        "smaller" => if w < h { half * h / w } else { half },
        "larger" => if w > h { half * h / w } else { half },
        o => return Err(cx.err(n, format!("fov_axis \"{o}\" is not one of x, y, diagonal, smaller, larger"))),
    };
    for c in elements(n) {
        let name = c.attribute("name").unwrap_or("");
        let known = matches!(name, "fov" | "fov_axis" | "to_world") || matches!(c.tag_name().name(), "film");
        if !known {
            let tag = c.tag_name().name().to_string();
            cx.warn(c, &format!("sensor property <{tag} name=\"{name}\"> is ignored"));
        }
    }
    let eye = m.transform_point3(DVec3::ZERO);
    let dir = m.transform_vector3(DVec3::Z);
    let up = m.transform_vector3(DVec3::Y);
    // Mitsuba's image x runs along −(camera x); a transform whose camera x is not −(dir × up)
    // mirrors the image, which a pinhole camera cannot.
    let right = -m.transform_vector3(DVec3::X);
    if right.dot(dir.cross(up)) < 0.0 {
        cx.warn(n, "the sensor's to_world mirrors the image; linespace renders it unmirrored");
    }
    let fov_y = 2.0 * tan_y.atan().to_degrees();
    camera_from(eye, eye + dir, up, fov_y, width, height).map(Some).map_err(|e| cx.err(n, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CORNELL: &str = r#"<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="200"/>
    <integrator type="direct"><integer name="emitter_samples" value="$spp"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <string name="fov_axis" value="y"/>
        <transform name="to_world"><lookat origin="0, 1, 4" target="0, 1, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="100"/></film>
    </sensor>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.25" y="0.25"/><rotate x="1" angle="90"/><translate x="0" y="1.9" z="0"/></transform>
        <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter>
    </shape>
    <shape type="sphere"/>
</scene>"#;

    #[test]
    fn cornell_like_scene() {
        let s = parse(CORNELL, Path::new("c.xml")).unwrap();
        assert_eq!(s.triangle_count(), 4);
        assert_eq!(s.lights.len(), 1);
        let l = &s.lights[0];
        assert!((l.radiance - 10.0).abs() < 1e-9);
        // rotate +90° about x maps +z to −y: the light faces down.
        let n = l.polygon.area_vector().normalize();
        assert!((n - DVec3::new(0.0, -1.0, 0.0)).length() < 1e-9, "{n}");
        assert!((l.polygon.area_vector().length() - 0.25).abs() < 1e-9);
        assert!(l.polygon.v.iter().all(|p| (p.y - 1.9).abs() < 1e-12));
        // The floor: rotate −90° about x maps +z to +y, scaled by 2.
        let f = s.triangle(0);
        assert!(((f[1] - f[0]).cross(f[2] - f[0])).normalize().dot(DVec3::Y) > 0.999);
        let c = s.camera.clone().unwrap();
        assert_eq!((c.width, c.height), (200, 100));
        assert!((c.fov_y - 40.0).abs() < 1e-9);
        assert!((c.eye - DVec3::new(0.0, 1.0, 4.0)).length() < 1e-12);
        assert_eq!(s.albedo[0], [0.8; 3]);
        let w = s.warnings.join("\n");
        assert!(w.contains("c.xml:4") && w.contains("integrator"), "{w}");
        assert!(w.contains("sphere"), "{w}");
    }

    #[test]
    fn fov_axis_x_converts_to_vertical() {
        let xml = CORNELL.replace(r#"<string name="fov_axis" value="y"/>"#, "");
        let s = parse(&xml, Path::new("c.xml")).unwrap();
        let c = s.camera.unwrap();
        let expect = 2.0 * ((20f64.to_radians()).tan() * 100.0 / 200.0).atan().to_degrees();
        assert!((c.fov_y - expect).abs() < 1e-9);
    }

    #[test]
    fn errors_name_the_line() {
        let bad = CORNELL.replace(r#"angle="-90""#, r#"angle="abc""#);
        let e = parse(&bad, Path::new("c.xml")).err().unwrap().to_string();
        assert!(e.starts_with("c.xml:13:") && e.contains("abc"), "{e}");
        let e = parse("<scene><shape type=\"obj\"></scene>", Path::new("x.xml")).err().unwrap().to_string();
        assert!(e.contains("x.xml:1") && e.contains("XML"), "{e}");
        let e = parse("<scene><shape type=\"obj\"/></scene>", Path::new("x.xml")).err().unwrap().to_string();
        assert!(e.contains("filename"), "{e}");
        let e = parse("<scene><shape type=\"rectangle\"><ref id=\"nope\"/></shape></scene>", Path::new("x.xml")).err().unwrap().to_string();
        assert!(e.contains("nope"), "{e}");
        // A transform that puts a shape out of single precision's range.
        let far = CORNELL.replace(r#"<rotate x="1" angle="-90"/><scale value="2"/>"#, r#"<rotate x="1" angle="-90"/><scale value="1e20"/>"#);
        let e = parse(&far, Path::new("c.xml")).err().unwrap().to_string();
        assert!(e.starts_with("c.xml:12:") && e.contains("shape at line 12") && e.contains("lies beyond"), "{e}");
    }
}
