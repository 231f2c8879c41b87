//! NumPy files: query arrays read from `.npz` (through `npyz`), float32 arrays written as
//! `.npy` (format 1.0, written here: a 10-line header), always through a temporary file that is
//! renamed into place, so a failed run never leaves a partial output.

use std::io::{Read, Seek, Write};
use std::path::Path;

/// An array read from an npz member, converted to f64, with its shape.
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

fn read_member<R: Read + Seek>(ar: &mut npyz::npz::NpzArchive<R>, path: &Path, name: &str) -> Result<Array, String> {
    let file = path.display();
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
    let mut ar = npyz::npz::NpzArchive::new(std::io::BufReader::new(file))
        .map_err(|e| format!("{}: not a valid .npz archive: {e}", path.display()))?;
    names.iter().map(|n| read_member(&mut ar, path, n)).collect()
}

/// Write bytes to `path` through a temporary file in the same folder, renamed into place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| format!("{}: not a file path", path.display()))?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let res = (|| {
        std::fs::create_dir_all(dir)?;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: cannot write: {e}", path.display())
    })
}

/// The bytes of a little-endian float32 `.npy` of the given shape (C order).
pub fn npy_f32_bytes(shape: &[usize], data: &[f32]) -> Vec<u8> {
    let raw: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    npy_bytes("<f4", shape, &raw)
}

/// An `.npz` (zip of `.npy` members, deflated) of named arrays given as (name, descr, shape,
/// little-endian bytes), written atomically.
pub fn write_npz(path: &Path, arrays: &[(&str, &str, Vec<usize>, Vec<u8>)]) -> Result<(), String> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut z = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, descr, shape, raw) in arrays {
            z.start_file(format!("{name}.npy"), opts).map_err(|e| e.to_string())?;
            z.write_all(&npy_bytes(descr, shape, raw)).map_err(|e| e.to_string())?;
        }
        z.finish().map_err(|e| e.to_string())?;
    }
    write_atomic(path, &buf.into_inner())
}

/// The bytes of an `.npy` (format 1.0) with the given dtype descr, shape and raw data.
pub fn npy_bytes(descr: &str, shape: &[usize], raw: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_str = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_str}, }}");
    // Pad so that magic (6) + version (2) + length (2) + header is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + raw.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(raw);
    out
}
