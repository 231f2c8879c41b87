//! An indexed triangle mesh and the dispatch on file extensions (`.obj`, `.obj.gz`, `.ply`,
//! `.ply.gz`, `.gltf`, `.glb`).

use crate::error::SceneError;
use glam::DVec3;
use std::io::{BufRead, BufReader, Read};
use std::collections::HashMap;
use std::path::Path;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Per triangle: index into `material_names` (`u32::MAX`: none), from OBJ `usemtl`.
    pub material: Vec<u32>,
    pub material_names: Vec<String>,
    /// Material libraries named by OBJ `mtllib` lines, relative to the OBJ's folder.
    pub mtllibs: Vec<std::path::PathBuf>,
    /// Diffuse colours the mesh file itself gives, by material name (glTF base colour).
    pub material_kd: HashMap<String, [f64; 3]>,
    /// Emitted radiance (RGB) by material name (glTF emissive factor × strength).
    pub material_emission: HashMap<String, [f64; 3]>,
    /// Content of the file that was skipped (named), for the user to see.
    pub warnings: Vec<String>,
    /// Texture coordinates per triangle corner (OBJ `vt`, glTF `TEXCOORD_0`, PLY `u v` / `s t`
    /// / `texture_u texture_v`), with the image's origin at its **top-left** corner (glTF's
    /// convention: OBJ and PLY `v` are flipped to `1 − v` on load). Empty when no triangle has
    /// any; otherwise one per triangle, NaN for the triangles that have none.
    pub uv: Vec<[[f32; 2]; 3]>,
}

/// The corner UVs of a triangle without texture coordinates.
pub const NO_UV: [[f32; 2]; 3] = [[f32::NAN; 2]; 3];

/// The largest coordinate magnitude a mesh vertex may have: the rays (the camera's, and the
/// stochastic baselines') are traced in single precision, whose cross products of edges
/// overflow past about 1e12 (and whose boxes are infinite past 3.4e38).
pub const MAX_COORDINATE: f64 = 1e12;

/// A message naming `what` when `p` has a coordinate beyond ±[`MAX_COORDINATE`] (or one that
/// is not finite), else `None`. Mesh vertices, light vertices and cameras are held to it.
pub fn coordinate_out_of_range(p: DVec3, what: &str) -> Option<String> {
    beyond_range(&p).then(|| format!("{what} at ({:e}, {:e}, {:e}) lies beyond ±{MAX_COORDINATE:e} (single-precision ray tracing cannot hold it; rescale the scene)", p.x, p.y, p.z))
}

/// Whether `p` has a coordinate beyond ±[`MAX_COORDINATE`] or one that is not finite.
fn beyond_range(p: &DVec3) -> bool {
    !(p.abs().max_element() <= MAX_COORDINATE)
}

impl Mesh {
    /// The first vertex a triangle uses with a coordinate beyond ±[`MAX_COORDINATE`], and a
    /// message naming it as `vertex` names it (its 0-based index given), or `None`.
    pub fn out_of_range(&self, vertex: impl Fn(usize) -> String) -> Option<String> {
        let k = self.triangles.iter().flatten().map(|&k| k as usize).filter(|&k| self.positions.get(k).is_some_and(beyond_range)).min()?;
        coordinate_out_of_range(self.positions[k], &vertex(k))
    }

    /// Load a mesh, choosing the parser from the file name.
    pub fn load(path: &Path) -> Result<Mesh, SceneError> {
        let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
        let (base, gz) = match name.strip_suffix(".gz") {
            Some(b) => (b.to_string(), true),
            None => (name.clone(), false),
        };
        let kind = if base.ends_with(".obj") {
            "obj"
        } else if base.ends_with(".ply") {
            "ply"
        } else if !gz && (base.ends_with(".gltf") || base.ends_with(".glb")) {
            return crate::gltf::load_mesh(path).map(|(m, _)| m);
        } else {
            return Err(SceneError::invalid(
                path,
                "unsupported mesh format (expected .obj, .obj.gz, .ply, .ply.gz, .gltf or .glb)",
            ));
        };
        let file = std::fs::File::open(path).map_err(|e| SceneError::io(path, e))?;
        let reader: Box<dyn Read> = if gz { Box::new(flate2::read::GzDecoder::new(file)) } else { Box::new(file) };
        let mut reader = BufReader::with_capacity(1 << 16, reader);
        let mut mesh = match kind {
            "obj" => crate::obj::parse(&mut reader, path)?,
            _ => crate::ply::parse(&mut reader as &mut dyn BufRead, path)?,
        };
        if mesh.triangles.is_empty() {
            return Err(SceneError::invalid(path, "the mesh has no faces"));
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        mesh.mtllibs = mesh.mtllibs.iter().map(|m| dir.join(m)).collect();
        Ok(mesh)
    }

    /// Whether the triangle has texture coordinates.
    pub fn has_uv(&self, t: usize) -> bool {
        self.uv.get(t).is_some_and(|c| c.iter().flatten().all(|x| x.is_finite()))
    }

    /// Drop the UV table when no triangle has UVs; pad it with NaN to one per triangle.
    pub(crate) fn finish_uv(&mut self) {
        if !(0..self.uv.len()).any(|t| self.has_uv(t)) {
            self.uv.clear();
        } else {
            self.uv.resize(self.triangles.len(), NO_UV);
        }
    }

    /// Append `other`, offsetting its indices.
    pub fn append(&mut self, other: Mesh) {
        if !self.uv.is_empty() || !other.uv.is_empty() {
            self.uv.resize(self.triangles.len(), NO_UV);
            let mut uv = other.uv;
            uv.resize(other.triangles.len(), NO_UV);
            self.uv.extend(uv);
        }
        let off = self.positions.len() as u32;
        self.positions.extend(other.positions);
        self.triangles.extend(other.triangles.iter().map(|t| [t[0] + off, t[1] + off, t[2] + off]));
        // Materials by name, shared across meshes.
        let remap: Vec<u32> = other
            .material_names
            .iter()
            .map(|n| match self.material_names.iter().position(|m| m == n) {
                Some(i) => i as u32,
                None => {
                    self.material_names.push(n.clone());
                    (self.material_names.len() - 1) as u32
                }
            })
            .collect();
        let mats = if other.material.len() == other.triangles.len() { other.material } else { vec![u32::MAX; other.triangles.len()] };
        self.material.extend(mats.into_iter().map(|m| if m == u32::MAX { m } else { remap[m as usize] }));
        self.mtllibs.extend(other.mtllibs);
        for (k, v) in other.material_kd {
            self.material_kd.entry(k).or_insert(v);
        }
        for (k, v) in other.material_emission {
            self.material_emission.entry(k).or_insert(v);
        }
        self.warnings.extend(other.warnings);
    }

    /// Fan-split a polygon `(v0, vk, vk+1)`.
    pub(crate) fn push_polygon(&mut self, idx: &[u32], material: u32) {
        for k in 1..idx.len().saturating_sub(1) {
            self.triangles.push([idx[0], idx[k], idx[k + 1]]);
            self.material.push(material);
        }
    }

    /// Fan-split a polygon with its corners' UVs (`uv` as long as `idx`, or empty for none).
    pub(crate) fn push_polygon_uv(&mut self, idx: &[u32], uv: &[[f32; 2]], material: u32) {
        let first = self.triangles.len();
        self.push_polygon(idx, material);
        if uv.len() == idx.len() {
            self.uv.resize(first, NO_UV);
            for k in 1..idx.len().saturating_sub(1) {
                self.uv.push([uv[0], uv[k], uv[k + 1]]);
            }
        }
    }
}
