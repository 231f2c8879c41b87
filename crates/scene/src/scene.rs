//! The TOML scene file (paths inside it are relative to the file):
//!
//! ```toml
//! mesh = "meshes/room.obj.gz"        # .obj(.gz), .ply(.gz) ascii/binary, .gltf, .glb; one or a list
//! mtl = "meshes/room.mtl"             # optional: diffuse colours (Kd), besides OBJ mtllib lines
//! [[light]]                           # any number (soft shadows need one)
//! vertices = [[0, 1, 0], [1, 1, 0], [1, 1, 1]]  # convex planar polygon, 3 or more vertices
//! radiance = 1.0                      # uniform Lambertian emitter, one-sided
//! [[light]]                           # or: the triangles of a material of the meshes
//! material = "Lamp"                   # (a planar convex region, e.g. a glTF emissive primitive)
//! # radiance defaults to the luminance of the material's emission (glTF emissiveFactor)
//! [camera]
//! eye = [0, 1, 3]
//! target = [0, 1, 0]
//! up = [0, 1, 0]
//! fov_y = 60.0                        # vertical, degrees
//! width = 1280
//! height = 720
//! [[camera_path]]                     # optional: the frames of `linespace path`, in order
//! eye = [0, 1, 3]                     # up, fov_y default to [camera]'s (or [0, 1, 0], 60);
//! target = [0, 1, 0]                  # the image size is [camera]'s
//! [ao]                                # ambient occlusion (render/shade --mode ao)
//! delta = 2.0                         # occlusion distance δ, scene units
//! falloff = false                     # weight fragments by 1 − √(d/δ)
//! hemisphere = 2                      # elevation bands of the polygonal hemisphere (1–64)
//! depth_limit = "sphere"              # "sphere" (exact δ ball) or "polygon" (the faces)
//! ```

use crate::error::SceneError;
use crate::mesh::Mesh;
use glam::DVec3;
use linespace_geom::polygon::Polygon;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Relative tolerance of the planarity check of a light polygon (distance over diameter).
pub const LIGHT_PLANARITY_REL_TOL: f64 = 1e-6;

#[derive(Deserialize)]
#[serde(untagged)]
enum MeshSpec {
    One(String),
    Many(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightSpec {
    vertices: Option<Vec<[f64; 3]>>,
    material: Option<String>,
    radiance: Option<f64>,
}

#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    eye: [f64; 3],
    target: [f64; 3],
    up: [f64; 3],
    fov_y: f64,
    width: u32,
    height: u32,
}

#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
struct AoSpec {
    delta: f64,
    #[serde(default)]
    falloff: bool,
    /// Elevation bands of the polygonal hemisphere.
    hemisphere: Option<i64>,
    /// "sphere" (default) or "polygon".
    depth_limit: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneSpec {
    mesh: MeshSpec,
    /// Material libraries for diffuse colours, besides the OBJ's own `mtllib` lines.
    mtl: Option<MeshSpec>,
    #[serde(default)]
    light: Vec<LightSpec>,
    camera: Option<CameraSpec>,
    #[serde(default)]
    camera_path: Vec<PathCameraSpec>,
    ao: Option<AoSpec>,
}

/// A frame of a camera path: eye and target, the rest from the scene's camera.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
struct PathCameraSpec {
    eye: [f64; 3],
    target: [f64; 3],
    up: Option<[f64; 3]>,
    fov_y: Option<f64>,
}

/// A camera path file: `[[camera_path]]` tables, as in a scene file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PathFileSpec {
    camera_path: Vec<PathCameraSpec>,
}

/// The cameras of `[[camera_path]]` tables over a base camera (up, fov_y, image size).
fn path_cameras(specs: &[PathCameraSpec], base: Option<&Camera>) -> Result<Vec<Camera>, String> {
    specs
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let c = CameraSpec {
                eye: f.eye,
                target: f.target,
                up: f.up.or(base.map(|b| b.up.to_array())).unwrap_or([0.0, 1.0, 0.0]),
                fov_y: f.fov_y.or(base.map(|b| b.fov_y)).unwrap_or(60.0),
                width: base.map_or(640, |b| b.width),
                height: base.map_or(480, |b| b.height),
            };
            make_camera(&c).map_err(|m| m.replace("[camera]", &format!("[[camera_path]] frame {k}")))
        })
        .collect()
}

/// A camera path file (TOML with `[[camera_path]]` tables: eye, target, optional up and fov_y,
/// which default to `base`'s, as does the image size). Errors name the file and the frame.
pub fn load_camera_path(path: &Path, base: Option<&Camera>) -> Result<Vec<Camera>, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
    let spec: PathFileSpec = toml::from_str(&text).map_err(|e| {
        let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1).unwrap_or(0);
        SceneError::parse(path, line, e.message().to_string())
    })?;
    if spec.camera_path.is_empty() {
        return Err(SceneError::invalid(path, "[[camera_path]] lists no frame"));
    }
    path_cameras(&spec.camera_path, base).map_err(|m| SceneError::invalid(path, m))
}

/// A uniform, one-sided Lambertian polygonal emitter.
#[derive(Clone, Debug)]
pub struct Light {
    /// Convex, planar; emits towards `(v1 − v0) × (v2 − v0)`.
    pub polygon: Polygon,
    pub radiance: f64,
}

/// A pinhole camera (see the renderer for the ray convention).
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub fov_y: f64,
    pub width: u32,
    pub height: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AoSettings {
    pub delta: f64,
    pub falloff: bool,
    /// Elevation bands of the polygonal hemisphere (4·hemisphere² faces), 1 to 64.
    pub hemisphere: u32,
    /// Limit depth by the hemisphere's faces (the thesis) instead of the true sphere.
    pub polygon_depth: bool,
}

/// The default hemisphere tessellation (see the measurement in ARCHITECTURE.md).
pub const DEFAULT_HEMISPHERE_RINGS: u32 = 1;

/// A loaded scene: all meshes concatenated, lights, optional camera and AO settings.
#[derive(Clone, Debug)]
pub struct Scene {
    pub path: PathBuf,
    pub mesh: Mesh,
    pub lights: Vec<Light>,
    pub camera: Option<Camera>,
    /// The frames of `[[camera_path]]` (TOML scenes), in order; empty when there is none.
    pub camera_path: Vec<Camera>,
    pub ao: Option<AoSettings>,
    /// Diffuse colour (`Kd`) by material index of `mesh.material_names`; white when unknown.
    pub albedo: Vec<[f64; 3]>,
    /// What the files held that linespace does not use (each names the file and element).
    pub warnings: Vec<String>,
}

impl Scene {
    /// Load a scene: a TOML scene file, a Mitsuba 3 XML scene (`.xml`), or a bare mesh
    /// (`.obj`, `.ply`, `.gltf`, `.glb`, optionally `.gz` for OBJ/PLY: no lights; a glTF's first
    /// perspective camera is kept).
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
        let base = name.strip_suffix(".gz").unwrap_or(&name);
        if name.ends_with(".xml") {
            return crate::mitsuba::load(path);
        }
        if [".obj", ".ply", ".gltf", ".glb"].iter().any(|e| base.ends_with(e)) {
            return Scene::load_mesh(path);
        }
        Scene::load_toml(path)
    }

    /// A bare mesh file as a scene without lights.
    fn load_mesh(path: &Path) -> Result<Scene, SceneError> {
        let (mesh, camera) = load_mesh_file(path)?;
        let camera = camera.map(|c| camera_from_gltf(&c)).transpose().map_err(|m| SceneError::invalid(path, m))?;
        let mut scene = Scene::from_parts(mesh, Vec::new(), camera);
        scene.path = path.to_path_buf();
        scene.albedo = albedo(&scene.mesh, &[], &Files::DISK)?;
        scene.warnings = std::mem::take(&mut scene.mesh.warnings);
        Ok(scene)
    }

    /// Load a TOML scene file and its meshes.
    fn load_toml(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        Scene::parse_toml(&text, path, &Files::DISK)
    }

    /// A TOML scene from its text (`path` names it and locates its files, read by `files`).
    pub fn parse_toml(text: &str, path: &Path, files: &Files) -> Result<Scene, SceneError> {
        let spec: SceneSpec = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1).unwrap_or(0);
            SceneError::parse(path, line, e.message().to_string())
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mesh_files = match spec.mesh {
            MeshSpec::One(f) => vec![f],
            MeshSpec::Many(v) => v,
        };
        if mesh_files.is_empty() {
            return Err(SceneError::invalid(path, "'mesh' lists no file"));
        }
        let mut mesh = Mesh::default();
        let mut file_camera = None;
        for f in &mesh_files {
            let (m, c) = (files.mesh)(&dir.join(f))?;
            mesh.append(m);
            file_camera = file_camera.or(c);
        }
        let lights = spec
            .light
            .iter()
            .enumerate()
            .map(|(i, l)| make_light(l, i, &mesh).map_err(|m| SceneError::invalid(path, m)))
            .collect::<Result<Vec<_>, _>>()?;
        // The TOML's [camera], else the first glTF camera of its meshes.
        let camera = match spec.camera {
            Some(c) => Some(make_camera(&c).map_err(|m| SceneError::invalid(path, m))?),
            None => file_camera.map(|c| camera_from_gltf(&c)).transpose().map_err(|m| SceneError::invalid(path, m))?,
        };
        let camera_path = path_cameras(&spec.camera_path, camera.as_ref()).map_err(|m| SceneError::invalid(path, m))?;
        let ao = match spec.ao {
            Some(a) => Some(make_ao(a.delta, a.falloff, a.hemisphere, a.depth_limit.as_deref()).map_err(|m| SceneError::invalid(path, m))?),
            None => None,
        };
        let libs: Vec<PathBuf> = match spec.mtl {
            Some(MeshSpec::One(f)) => vec![dir.join(f)],
            Some(MeshSpec::Many(v)) => v.iter().map(|f| dir.join(f)).collect(),
            None => Vec::new(),
        };
        let albedo = albedo(&mesh, &libs, files)?;
        let warnings = std::mem::take(&mut mesh.warnings);
        Ok(Scene { path: path.to_path_buf(), mesh, lights, camera, camera_path, ao, albedo, warnings })
    }

    /// The occlusion distance that stands for "unlimited" (δ = ∞: what libigl, MeshLab and a
    /// ray tracer without a distance count): twice the diagonal of the mesh's bounding box, so
    /// that from any point in the box every triangle is within it.
    pub fn unlimited_delta(&self) -> f64 {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &self.mesh.positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let d = (hi - lo).length();
        if d.is_finite() && d > 0.0 { 2.0 * d } else { 1.0 }
    }

    /// An occlusion distance as asked (`inf`: [`Scene::unlimited_delta`]); falloff needs a
    /// finite one (its weight is 1 − √(d/δ)).
    pub fn ao_delta(&self, delta: f64, falloff: bool) -> Result<f64, String> {
        if delta != f64::INFINITY {
            return Ok(delta);
        }
        if falloff {
            return Err("falloff needs a finite delta (its weight is 1 - sqrt(d / delta))".into());
        }
        Ok(self.unlimited_delta())
    }

    /// The triangles of the meshes' material `name` (empty when there is none).
    pub fn material_triangles(mesh: &Mesh, name: &str) -> Vec<[DVec3; 3]> {
        let Some(m) = mesh.material_names.iter().position(|n| n == name) else { return Vec::new() };
        mesh.triangles
            .iter()
            .zip(&mesh.material)
            .filter(|(_, &k)| k as usize == m)
            .map(|(t, _)| t.map(|i| mesh.positions[i as usize]))
            .collect()
    }

    /// The diffuse colour of triangle `i` (white without a material).
    pub fn triangle_albedo(&self, i: usize) -> [f64; 3] {
        match self.mesh.material.get(i) {
            Some(&m) if (m as usize) < self.albedo.len() => self.albedo[m as usize],
            _ => [1.0; 3],
        }
    }

    /// Build a scene from parts (tests, bindings).
    pub fn from_parts(mesh: Mesh, lights: Vec<Light>, camera: Option<Camera>) -> Scene {
        Scene { path: PathBuf::from("<memory>"), mesh, lights, camera, camera_path: Vec::new(), ao: None, albedo: Vec::new(), warnings: Vec::new() }
    }

    /// The three vertices of triangle `i`.
    #[inline]
    pub fn triangle(&self, i: usize) -> [DVec3; 3] {
        let t = self.mesh.triangles[i];
        [self.mesh.positions[t[0] as usize], self.mesh.positions[t[1] as usize], self.mesh.positions[t[2] as usize]]
    }

    pub fn triangle_count(&self) -> usize {
        self.mesh.triangles.len()
    }

    /// All triangles' vertices, in index order.
    pub fn triangles(&self) -> Vec<[DVec3; 3]> {
        (0..self.triangle_count()).map(|i| self.triangle(i)).collect()
    }
}

/// A mesh file and its first perspective camera (glTF).
pub type MeshAndCamera = (Mesh, Option<crate::gltf::GltfCamera>);

/// Where the files a scene names come from: the file system ([`Files::DISK`]), or a stand-in
/// (the fuzz targets load no file).
pub struct Files<'a> {
    pub mesh: &'a dyn Fn(&Path) -> Result<MeshAndCamera, SceneError>,
    pub mtl: &'a dyn Fn(&Path) -> Result<std::collections::HashMap<String, [f64; 3]>, SceneError>,
}

impl Files<'static> {
    pub const DISK: Files<'static> = Files { mesh: &load_mesh_file, mtl: &crate::mtl::load };
}

/// A mesh file, with the first perspective camera when it is glTF.
pub fn load_mesh_file(path: &Path) -> Result<(Mesh, Option<crate::gltf::GltfCamera>), SceneError> {
    let lower = path.to_string_lossy().to_lowercase();
    let (mesh, camera) = if lower.ends_with(".gltf") || lower.ends_with(".glb") { crate::gltf::load_mesh(path)? } else { (Mesh::load(path)?, None) };
    if let Some(m) = mesh.out_of_range(|k| format!("vertex {}", k + 1)) {
        return Err(SceneError::invalid(path, m));
    }
    Ok((mesh, camera))
}

/// Diffuse colours by material: the given `mtl` files, then the OBJ's `mtllib` files (first
/// wins), then the colours the mesh files carry (glTF base colour); white otherwise.
pub(crate) fn albedo(mesh: &Mesh, libs: &[PathBuf], files: &Files) -> Result<Vec<[f64; 3]>, SceneError> {
    let mut all: Vec<PathBuf> = libs.to_vec();
    all.extend(mesh.mtllibs.iter().filter(|p| p.exists()).cloned());
    let mut kd = std::collections::HashMap::new();
    for lib in &all {
        for (k, v) in (files.mtl)(lib)? {
            kd.entry(k).or_insert(v);
        }
    }
    for (k, v) in &mesh.material_kd {
        kd.entry(k.clone()).or_insert(*v);
    }
    Ok(mesh.material_names.iter().map(|n| kd.get(n).copied().unwrap_or([1.0; 3])).collect())
}

/// Check a light polygon: finite, 3+ vertices, non-zero area, planar, convex.
pub fn make_light_polygon(v: &[DVec3], what: &str) -> Result<Polygon, String> {
    if v.len() < 3 {
        return Err(format!("{what} has {} vertices, expected 3 or more", v.len()));
    }
    if let Some(k) = v.iter().position(|p| !p.is_finite()) {
        return Err(format!("{what} vertex {k} is not finite"));
    }
    if let Some(e) = v.iter().enumerate().find_map(|(k, p)| crate::mesh::coordinate_out_of_range(*p, &format!("{what} vertex {k}"))) {
        return Err(e);
    }
    let poly = Polygon::from_slice(v);
    let c = poly.centroid();
    // Newell normal, robust for any planar polygon.
    let mut n = DVec3::ZERO;
    for i in 0..v.len() {
        let (a, b) = (v[i] - c, v[(i + 1) % v.len()] - c);
        n += a.cross(b);
    }
    let diameter = v.iter().flat_map(|a| v.iter().map(move |b| (*a - *b).length())).fold(0.0, f64::max);
    let area = n.length() * 0.5;
    if !(area > 1e-12 * diameter * diameter) || diameter == 0.0 {
        return Err(format!("{what} has zero area"));
    }
    let nu = n / n.length();
    let far = v.iter().map(|p| (*p - c).dot(nu).abs()).fold(0.0, f64::max);
    if far > LIGHT_PLANARITY_REL_TOL * diameter {
        return Err(format!(
            "{what} is not planar: a vertex is {far:.3e} from its best plane (diameter {diameter:.3e}, tolerance {:.1e} of it)",
            LIGHT_PLANARITY_REL_TOL
        ));
    }
    for i in 0..v.len() {
        let (a, b, d) = (v[i], v[(i + 1) % v.len()], v[(i + 2) % v.len()]);
        if (b - a).cross(d - b).dot(nu) < -1e-9 * diameter * diameter {
            return Err(format!("{what} is not convex (at vertex {})", (i + 1) % v.len()));
        }
    }
    if (v[1] - v[0]).cross(v[2] - v[0]).dot(nu) <= 0.0 {
        return Err(format!(
            "{what}: its first three vertices are collinear, so (v1 - v0) x (v2 - v0) does not give the emitting side"
        ));
    }
    Ok(poly)
}

fn make_light(l: &LightSpec, i: usize, mesh: &Mesh) -> Result<Light, String> {
    let what = format!("light {i}");
    let (polygon, emission) = match (&l.vertices, &l.material) {
        (Some(vs), None) => {
            let v: Vec<DVec3> = vs.iter().map(|a| DVec3::from_array(*a)).collect();
            (make_light_polygon(&v, &what)?, None)
        }
        (None, Some(name)) => {
            let tris = Scene::material_triangles(mesh, name);
            if tris.is_empty() {
                return Err(format!("{what}: no triangle of the meshes has material \"{name}\""));
            }
            (light_from_triangles(&tris, &format!("{what} (material \"{name}\")"))?, mesh.material_emission.get(name).map(|e| luminance(*e)))
        }
        (Some(_), Some(_)) => return Err(format!("{what}: give either 'vertices' or 'material', not both")),
        (None, None) => return Err(format!("{what}: needs 'vertices' (a polygon) or 'material' (the name of an emissive material)")),
    };
    let radiance = l.radiance.or(emission).ok_or_else(|| format!("{what}: needs 'radiance' (its material has no emission)"))?;
    make_radiance(radiance, &what).map(|radiance| Light { polygon, radiance })
}

/// Check a radiance value.
pub fn make_radiance(radiance: f64, what: &str) -> Result<f64, String> {
    if !(radiance >= 0.0 && radiance.is_finite()) {
        return Err(format!("{what}: radiance must be finite and non-negative, got {radiance}"));
    }
    Ok(radiance)
}

/// The luminance of a linear-RGB colour (Rec. 709 weights, as Mitsuba's `luminance`).
pub fn luminance(rgb: [f64; 3]) -> f64 {
    0.212671 * rgb[0] + 0.715160 * rgb[1] + 0.072169 * rgb[2]
}

/// A light polygon from triangles that tile a planar convex region (a glTF emissive primitive,
/// a Mitsuba area emitter on a mesh): their convex hull, emitting on the side of their summed
/// normal; an error says how far from planar, convex or consistently oriented they are.
pub fn light_from_triangles(tris: &[[DVec3; 3]], what: &str) -> Result<Polygon, String> {
    let area_vec: DVec3 = tris.iter().map(|t| (t[1] - t[0]).cross(t[2] - t[0]) * 0.5).sum();
    let area_abs: f64 = tris.iter().map(|t| (t[1] - t[0]).cross(t[2] - t[0]).length() * 0.5).sum();
    let pts: Vec<DVec3> = tris.iter().flatten().copied().collect();
    if let Some(k) = pts.iter().position(|p| !p.is_finite()) {
        return Err(format!("{what}: vertex {k} is not finite"));
    }
    if let Some(e) = pts.iter().enumerate().find_map(|(k, p)| crate::mesh::coordinate_out_of_range(*p, &format!("{what}: vertex {k}"))) {
        return Err(e);
    }
    let diameter = pts.iter().map(|p| (*p - pts[0]).length()).fold(0.0, f64::max) * 2.0;
    if !(area_vec.length() > 1e-12 * diameter * diameter) {
        return Err(format!("{what} has zero area"));
    }
    let n = area_vec.normalize();
    let c = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
    let far = pts.iter().map(|p| (*p - c).dot(n).abs()).fold(0.0, f64::max);
    if far > LIGHT_PLANARITY_REL_TOL * diameter {
        return Err(format!("{what} is not planar: a vertex is {far:.3e} from its mean plane (size {diameter:.3e}, tolerance {LIGHT_PLANARITY_REL_TOL:.0e} of it)"));
    }
    if area_abs > area_vec.length() * (1.0 + 1e-6) {
        return Err(format!(
            "{what}: its triangles do not all face the same way (area {area_abs:.6e}, net {:.6e})",
            area_vec.length()
        ));
    }
    // Convex hull in the plane (Andrew's monotone chain, counter-clockwise about n).
    let u = n.any_orthonormal_vector();
    let v = n.cross(u);
    let mut order: Vec<usize> = (0..pts.len()).collect();
    let uv = |k: usize| ((pts[k] - c).dot(u), (pts[k] - c).dot(v));
    order.sort_by(|&a, &b| uv(a).partial_cmp(&uv(b)).unwrap_or(std::cmp::Ordering::Equal));
    let cross = |o: usize, a: usize, b: usize| {
        let (o, a, b) = (uv(o), uv(a), uv(b));
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let eps = 1e-12 * diameter * diameter;
    let mut hull: Vec<usize> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &usize>> = if pass == 0 { Box::new(order.iter()) } else { Box::new(order.iter().rev()) };
        for &k in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], k) <= eps {
                hull.pop();
            }
            hull.push(k);
        }
        hull.pop();
    }
    let hv: Vec<DVec3> = hull.iter().map(|&k| pts[k]).collect();
    let hull_area = Polygon::from_slice(&hv).area_vector().length();
    if hull_area > area_abs * (1.0 + 1e-6) {
        return Err(format!(
            "{what} is not convex: its triangles cover {area_abs:.6e} of their convex hull's {hull_area:.6e} (split it into convex lights)"
        ));
    }
    if area_abs > hull_area * (1.0 + 1e-6) {
        return Err(format!("{what}: its triangles overlap (area {area_abs:.6e} over a hull of {hull_area:.6e})"));
    }
    make_light_polygon(&hv, what)
}

/// Check ambient-occlusion settings (δ, falloff, hemisphere bands, depth limit).
pub fn make_ao(delta: f64, falloff: bool, hemisphere: Option<i64>, depth_limit: Option<&str>) -> Result<AoSettings, String> {
    if !(delta > 0.0 && delta.is_finite()) {
        return Err(format!("[ao] delta must be positive and finite, got {delta}"));
    }
    let rings = hemisphere.unwrap_or(DEFAULT_HEMISPHERE_RINGS as i64);
    if !(1..=64).contains(&rings) {
        return Err(format!("[ao] hemisphere must be between 1 and 64 (elevation bands), got {rings}"));
    }
    let polygon_depth = match depth_limit {
        None | Some("sphere") => false,
        Some("polygon") => true,
        Some(o) => return Err(format!("[ao] depth_limit must be \"sphere\" or \"polygon\", got \"{o}\"")),
    };
    Ok(AoSettings { delta, falloff, hemisphere: rings as u32, polygon_depth })
}

/// A camera from its parts, checked (eye ≠ target, up not parallel to the view, fov in (0, 180)).
pub fn camera_from(eye: DVec3, target: DVec3, up: DVec3, fov_y: f64, width: u32, height: u32) -> Result<Camera, String> {
    make_camera(&CameraSpec { eye: eye.to_array(), target: target.to_array(), up: up.to_array(), fov_y, width, height })
}

/// A glTF camera at 960 pixels wide (glTF gives no image size), its aspect ratio or 4:3.
fn camera_from_gltf(c: &crate::gltf::GltfCamera) -> Result<Camera, String> {
    let aspect = c.aspect.filter(|a| *a > 0.0 && a.is_finite()).unwrap_or(4.0 / 3.0);
    let width = 960u32;
    let height = ((width as f64 / aspect).round() as u32).max(1);
    camera_from(c.eye, c.eye + c.dir, c.up, c.yfov.to_degrees(), width, height)
}

fn make_camera(c: &CameraSpec) -> Result<Camera, String> {
    let eye = DVec3::from_array(c.eye);
    let target = DVec3::from_array(c.target);
    let up = DVec3::from_array(c.up);
    if !(eye.is_finite() && target.is_finite() && up.is_finite() && c.fov_y.is_finite()) {
        return Err("[camera] has a non-finite value".into());
    }
    if let Some(e) = crate::mesh::coordinate_out_of_range(eye, "[camera] eye").or_else(|| crate::mesh::coordinate_out_of_range(target, "[camera] target")) {
        return Err(e);
    }
    let f = target - eye;
    if f.length() == 0.0 {
        return Err("[camera] eye and target are the same point".into());
    }
    if f.normalize().cross(up).length() < 1e-9 * up.length().max(f64::MIN_POSITIVE) || up.length() == 0.0 {
        return Err("[camera] up is parallel to the view direction (or zero)".into());
    }
    if !(c.fov_y > 0.0 && c.fov_y < 180.0) {
        return Err(format!("[camera] fov_y must be in (0, 180) degrees, got {}", c.fov_y));
    }
    if c.width == 0 || c.height == 0 {
        return Err("[camera] width and height must be positive".into());
    }
    Ok(Camera { eye, target, up, fov_y: c.fov_y, width: c.width, height: c.height })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_checks() {
        let sq = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        assert!(make_light_polygon(&sq, "l").is_ok());
        let mut bent = sq;
        bent[2].z = 0.1;
        assert!(make_light_polygon(&bent, "l").unwrap_err().contains("not planar"));
        let dart = [DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0), DVec3::new(1.0, 0.3, 0.0), DVec3::new(1.0, 2.0, 0.0)];
        assert!(make_light_polygon(&dart, "l").unwrap_err().contains("not convex"));
        let flat = [DVec3::ZERO, DVec3::X, DVec3::new(2.0, 0.0, 0.0)];
        assert!(make_light_polygon(&flat, "l").unwrap_err().contains("zero area"));
    }
}
