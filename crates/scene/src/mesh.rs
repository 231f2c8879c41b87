//! An indexed triangle mesh and the dispatch on file extensions (`.obj`, `.obj.gz`, `.ply`,
//! `.ply.gz`).

use crate::error::SceneError;
use glam::DVec3;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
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
        } else {
            return Err(SceneError::invalid(
                path,
                "unsupported mesh format (expected .obj, .obj.gz, .ply or .ply.gz)",
            ));
        };
        let file = std::fs::File::open(path).map_err(|e| SceneError::io(path, e))?;
        let reader: Box<dyn Read> = if gz { Box::new(flate2::read::GzDecoder::new(file)) } else { Box::new(file) };
        let mut reader = BufReader::with_capacity(1 << 16, reader);
        let mesh = match kind {
            "obj" => crate::obj::parse(&mut reader, path)?,
            _ => crate::ply::parse(&mut reader as &mut dyn BufRead, path)?,
        };
        if mesh.triangles.is_empty() {
            return Err(SceneError::invalid(path, "the mesh has no faces"));
        }
        Ok(mesh)
    }

    /// Append `other`, offsetting its indices.
    pub fn append(&mut self, other: Mesh) {
        let off = self.positions.len() as u32;
        self.positions.extend(other.positions);
        self.triangles.extend(other.triangles.into_iter().map(|t| [t[0] + off, t[1] + off, t[2] + off]));
    }

    /// Fan-split a polygon `(v0, vk, vk+1)`.
    pub(crate) fn push_polygon(&mut self, idx: &[u32]) {
        for k in 1..idx.len().saturating_sub(1) {
            self.triangles.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
}
