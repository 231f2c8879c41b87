//! The TOML scene file (paths inside it are relative to the file):
//!
//! ```toml
//! mesh = "meshes/room.obj.gz"        # .obj, .obj.gz, .ply (ascii and binary); one or a list
//! mtl = "meshes/room.mtl"             # optional: diffuse colours (Kd), besides OBJ mtllib lines
//! [[light]]                           # one or more
//! vertices = [[0, 1, 0], [1, 1, 0], [1, 1, 1]]  # convex planar polygon, 3 or more vertices
//! radiance = 1.0                      # uniform Lambertian emitter, one-sided
//! [camera]
//! eye = [0, 1, 3]
//! target = [0, 1, 0]
//! up = [0, 1, 0]
//! fov_y = 60.0                        # vertical, degrees
//! width = 1280
//! height = 720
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
    vertices: Vec<[f64; 3]>,
    radiance: f64,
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
    ao: Option<AoSpec>,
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
    pub ao: Option<AoSettings>,
    /// Diffuse colour (`Kd`) by material index of `mesh.material_names`; white when unknown.
    pub albedo: Vec<[f64; 3]>,
}

impl Scene {
    /// Load a scene file and its meshes.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        let spec: SceneSpec = toml::from_str(&text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1).unwrap_or(0);
            SceneError::parse(path, line, e.message().to_string())
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let files = match spec.mesh {
            MeshSpec::One(f) => vec![f],
            MeshSpec::Many(v) => v,
        };
        if files.is_empty() {
            return Err(SceneError::invalid(path, "'mesh' lists no file"));
        }
        let mut mesh = Mesh::default();
        for f in &files {
            mesh.append(Mesh::load(&dir.join(f))?);
        }
        if spec.light.is_empty() {
            return Err(SceneError::invalid(path, "the scene has no [[light]]"));
        }
        let lights = spec
            .light
            .iter()
            .enumerate()
            .map(|(i, l)| make_light(l, i).map_err(|m| SceneError::invalid(path, m)))
            .collect::<Result<Vec<_>, _>>()?;
        let camera = spec.camera.map(|c| make_camera(&c).map_err(|m| SceneError::invalid(path, m))).transpose()?;
        let ao = match spec.ao {
            Some(a) if !(a.delta > 0.0 && a.delta.is_finite()) => {
                return Err(SceneError::invalid(path, format!("[ao] delta must be positive and finite, got {}", a.delta)))
            }
            Some(a) => {
                let rings = a.hemisphere.unwrap_or(DEFAULT_HEMISPHERE_RINGS as i64);
                if !(1..=64).contains(&rings) {
                    return Err(SceneError::invalid(path, format!("[ao] hemisphere must be between 1 and 64 (elevation bands), got {rings}")));
                }
                let polygon_depth = match a.depth_limit.as_deref() {
                    None | Some("sphere") => false,
                    Some("polygon") => true,
                    Some(o) => return Err(SceneError::invalid(path, format!("[ao] depth_limit must be \"sphere\" or \"polygon\", got \"{o}\""))),
                };
                Some(AoSettings { delta: a.delta, falloff: a.falloff, hemisphere: rings as u32, polygon_depth })
            }
            None => None,
        };
        // Diffuse colours: the TOML's `mtl` files, then the OBJ's `mtllib` files (first wins).
        let mut libs: Vec<PathBuf> = match spec.mtl {
            Some(MeshSpec::One(f)) => vec![dir.join(f)],
            Some(MeshSpec::Many(v)) => v.iter().map(|f| dir.join(f)).collect(),
            None => Vec::new(),
        };
        libs.extend(mesh.mtllibs.iter().filter(|p| p.exists()).cloned());
        let mut kd = std::collections::HashMap::new();
        for lib in &libs {
            for (k, v) in crate::mtl::load(lib)? {
                kd.entry(k).or_insert(v);
            }
        }
        let albedo = mesh.material_names.iter().map(|n| kd.get(n).copied().unwrap_or([1.0; 3])).collect();
        Ok(Scene { path: path.to_path_buf(), mesh, lights, camera, ao, albedo })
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
        Scene { path: PathBuf::from("<memory>"), mesh, lights, camera, ao: None, albedo: Vec::new() }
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

/// Check a light polygon: finite, 3+ vertices, non-zero area, planar, convex.
pub fn make_light_polygon(v: &[DVec3], what: &str) -> Result<Polygon, String> {
    if v.len() < 3 {
        return Err(format!("{what} has {} vertices, expected 3 or more", v.len()));
    }
    if let Some(k) = v.iter().position(|p| !p.is_finite()) {
        return Err(format!("{what} vertex {k} is not finite"));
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

fn make_light(l: &LightSpec, i: usize) -> Result<Light, String> {
    let what = format!("light {i}");
    let v: Vec<DVec3> = l.vertices.iter().map(|a| DVec3::from_array(*a)).collect();
    let polygon = make_light_polygon(&v, &what)?;
    if !(l.radiance >= 0.0 && l.radiance.is_finite()) {
        return Err(format!("{what}: radiance must be finite and non-negative, got {}", l.radiance));
    }
    Ok(Light { polygon, radiance: l.radiance })
}

fn make_camera(c: &CameraSpec) -> Result<Camera, String> {
    let eye = DVec3::from_array(c.eye);
    let target = DVec3::from_array(c.target);
    let up = DVec3::from_array(c.up);
    if !(eye.is_finite() && target.is_finite() && up.is_finite() && c.fov_y.is_finite()) {
        return Err("[camera] has a non-finite value".into());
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
