//! Query files: `.npz` archives (read through `npyz`) of `triangle` (N), `position` (N, 3) and
//! `normal` (N, 3), any integer or float dtype, C or Fortran order; errors name the file, the
//! array and the row.

use glam::DVec3;
use std::io::{Read, Seek};
use std::path::Path;

/// An array read from an npz member, converted to f64, with its shape.
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// The largest `.npy` header accepted, in bytes (numpy's own `np.load` refuses headers past
/// 10,000 by default): npyz allocates the declared length before reading it, and a version 2/3
/// header declares it in 4 bytes (a 24-byte file could ask for 4 GB).
const MAX_NPY_HEADER: usize = 1 << 16;

/// Check a member's declared header length before npyz reads (and allocates) it.
fn check_header<R: Read + Seek>(ar: &mut npyz::npz::NpzArchive<R>, path: &Path, name: &str) -> Result<(), String> {
    let Ok(mut f) = ar.zip_archive().by_name(&format!("{name}.npy")) else { return Ok(()) };
    let size = f.size();
    let mut pre = [0u8; 12];
    let mut got = 0;
    while got < pre.len() {
        match f.read(&mut pre[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) => return Err(format!("{}: cannot read array '{name}': {e}", path.display())),
        }
    }
    if got < 10 || &pre[..6] != b"\x93NUMPY" {
        return Ok(()); // npyz reports what is wrong
    }
    let len = match pre[6] {
        1 => u16::from_le_bytes([pre[8], pre[9]]) as usize,
        _ if got == 12 => u32::from_le_bytes([pre[8], pre[9], pre[10], pre[11]]) as usize,
        _ => return Ok(()),
    };
    if len > MAX_NPY_HEADER || len as u64 > size {
        return Err(format!("{}: array '{name}': its header declares {len} bytes (the member holds {size}; at most {MAX_NPY_HEADER} accepted)", path.display()));
    }
    Ok(())
}

fn read_member<R: Read + Seek>(ar: &mut npyz::npz::NpzArchive<R>, path: &Path, name: &str) -> Result<Array, String> {
    let file = path.display();
    check_header(ar, path, name)?;
    let npy = ar
        .by_name(name)
        .map_err(|e| format!("{file}: cannot read array '{name}': {e}"))?
        .ok_or_else(|| format!("{file}: no array named '{name}' (expected 'triangle', 'position' and 'normal')"))?;
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
    let fortran = npy.order() == npyz::Order::Fortran;
    let descr = npy.dtype().descr().replace('\'', "");
    let bad = |e: std::io::Error| format!("{file}: array '{name}': {e}");
    let data: Vec<f64> = match descr.trim_start_matches(['<', '|', '=']) {
        "f8" => npy.into_vec::<f64>().map_err(bad)?,
        "f4" => npy.into_vec::<f32>().map_err(bad)?.into_iter().map(f64::from).collect(),
        "i8" => npy.into_vec::<i64>().map_err(bad)?.into_iter().map(|v| v as f64).collect(),
        "i4" => npy.into_vec::<i32>().map_err(bad)?.into_iter().map(f64::from).collect(),
        "i2" => npy.into_vec::<i16>().map_err(bad)?.into_iter().map(f64::from).collect(),
        "i1" => npy.into_vec::<i8>().map_err(bad)?.into_iter().map(f64::from).collect(),
        "u8" => npy.into_vec::<u64>().map_err(bad)?.into_iter().map(|v| v as f64).collect(),
        "u4" => npy.into_vec::<u32>().map_err(bad)?.into_iter().map(f64::from).collect(),
        "u2" => npy.into_vec::<u16>().map_err(bad)?.into_iter().map(f64::from).collect(),
        "u1" => npy.into_vec::<u8>().map_err(bad)?.into_iter().map(f64::from).collect(),
        other => return Err(format!("{file}: array '{name}' has unsupported dtype '{other}' (expected integers or floats, little-endian)")),
    };
    let data = if fortran && shape.len() == 2 {
        let (r, c) = (shape[0], shape[1]);
        (0..r * c).map(|k| data[(k % c) * r + k / c]).collect()
    } else {
        data
    };
    Ok(Array { shape, data })
}

/// Read named arrays from an npz file.
pub fn read_npz(path: &Path, names: &[&str]) -> Result<Vec<Array>, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    read_npz_from(std::io::BufReader::new(file), path, names)
}

/// Read named arrays from npz bytes (`path` names them in errors).
pub fn read_npz_from<R: Read + Seek>(reader: R, path: &Path, names: &[&str]) -> Result<Vec<Array>, String> {
    let mut ar = npyz::npz::NpzArchive::new(reader).map_err(|e| format!("{}: not a valid .npz archive: {e}", path.display()))?;
    names.iter().map(|n| read_member(&mut ar, path, n)).collect()
}

/// One query row: triangle index, position, normal (all checked).
pub type QueryRow = (u32, DVec3, DVec3);

/// Check query arrays `triangle` (N), `position` (N, 3), `normal` (N, 3) against a scene of
/// `nt` triangles; errors name the file and the row.
pub fn query_rows(path: &Path, arrays: &[Array], nt: usize) -> Result<Vec<QueryRow>, String> {
    let (tri, pos, nrm) = (&arrays[0], &arrays[1], &arrays[2]);
    let file = path.display();
    let n = tri.data.len();
    if tri.shape.len() != 1 {
        return Err(format!("{file}: 'triangle' must have shape (N,), got {:?}", tri.shape));
    }
    for (a, name) in [(pos, "position"), (nrm, "normal")] {
        if a.shape != [n, 3] || a.data.len() != 3 * n {
            return Err(format!("{file}: '{name}' must have shape ({n}, 3), got {:?}", a.shape));
        }
    }
    (0..n)
        .map(|i| {
            let t = tri.data[i];
            if !(t >= 0.0 && t.fract() == 0.0 && (t as usize) < nt) {
                return Err(format!("{file}: row {i}: triangle {t} is out of range (the scene has {nt} triangles)"));
            }
            let p = DVec3::new(pos.data[3 * i], pos.data[3 * i + 1], pos.data[3 * i + 2]);
            let m = DVec3::new(nrm.data[3 * i], nrm.data[3 * i + 1], nrm.data[3 * i + 2]);
            if !p.is_finite() {
                return Err(format!("{file}: row {i}: position is not finite"));
            }
            if let Some(e) = crate::mesh::coordinate_out_of_range(p, &format!("{file}: row {i}: position")) {
                return Err(e);
            }
            if !m.is_finite() {
                return Err(format!("{file}: row {i}: normal is not finite"));
            }
            if m.length_squared() == 0.0 {
                return Err(format!("{file}: row {i}: normal is zero"));
            }
            Ok((t as u32, p, m))
        })
        .collect()
}

/// Read and check a query file (`triangle`, `position`, `normal`) for a scene of `nt` triangles.
pub fn load_queries(path: &Path, nt: usize) -> Result<Vec<QueryRow>, String> {
    let arrays = read_npz(path, &["triangle", "position", "normal"])?;
    query_rows(path, &arrays, nt)
}


#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_huge_declared_header_is_refused_before_it_is_allocated() {
        // Found by the npz fuzzer: a version 3 header declaring 2.4 GB in a 400-byte file
        // (npyz allocates the declared length first).
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions/npz/header-length-of-2-gb.bin");
        let bytes = std::fs::read(root).unwrap();
        let err = read_npz_from(std::io::Cursor::new(bytes), Path::new("q.npz"), &["triangle", "position", "normal"]).err().expect("refused");
        assert!(err.contains("q.npz: array 'triangle': its header declares 2440757366 bytes"), "{err}");
    }
}
