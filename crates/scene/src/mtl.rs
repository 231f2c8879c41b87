//! Wavefront MTL: the diffuse colour `Kd` of each `newmtl`. Other statements are ignored.

use crate::error::SceneError;
use std::collections::HashMap;
use std::io::BufRead;
use std::path::Path;

/// Read `Kd` colours by material name.
pub fn load(path: &Path) -> Result<HashMap<String, [f64; 3]>, SceneError> {
    let f = std::fs::File::open(path).map_err(|e| SceneError::io(path, e))?;
    let mut out = HashMap::new();
    let mut current: Option<String> = None;
    for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| SceneError::io(path, e))?;
        let s = line.trim();
        if let Some(name) = s.strip_prefix("newmtl") {
            current = Some(name.trim().to_string());
        } else if let Some(rest) = s.strip_prefix("Kd") {
            let v: Vec<f64> = rest.split_ascii_whitespace().map(str::parse).collect::<Result<_, _>>().map_err(|_| SceneError::parse(path, i + 1, "bad Kd value"))?;
            let kd = match v.as_slice() {
                [r, g, b] => [*r, *g, *b],
                [g] => [*g; 3],
                _ => return Err(SceneError::parse(path, i + 1, "Kd needs 1 or 3 numbers")),
            };
            if !kd.iter().all(|c| c.is_finite() && *c >= 0.0) {
                return Err(SceneError::parse(path, i + 1, "Kd must be finite and non-negative"));
            }
            let name = current.clone().ok_or_else(|| SceneError::parse(path, i + 1, "Kd before any newmtl"))?;
            out.insert(name, kd);
        }
    }
    Ok(out)
}
