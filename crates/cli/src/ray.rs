//! `--ray`: shading on a Ray cluster through the Python package's driver
//! (`python -m linespace.distributed serve`), which this process starts once per command and
//! feeds one query file per frame (a JSON request per line on its stdin, a JSON answer per line
//! on its stdout). The driver splits each frame into the engine's work units, runs them on Ray
//! actors and returns the values, bit for bit those of a local run; this process turns them into
//! images exactly as without `--ray`.

use crate::npy;
use linespace_render::Query;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

pub struct RayDriver {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    dir: PathBuf,
    /// Workers (Ray actors) and the nodes they run on.
    pub workers: usize,
    pub nodes: usize,
}

/// What the driver needs besides the engine options.
pub struct RaySetup<'a> {
    pub address: &'a str,
    pub workers: Option<usize>,
    pub threads: usize,
    pub mode: &'a str,
    pub warm: bool,
    pub warm_budget_mb: Option<f64>,
    pub quiet: bool,
}

pub(crate) fn python() -> String {
    std::env::var("LINESPACE_PYTHON").unwrap_or_else(|_| "python3".into())
}

impl RayDriver {
    /// Start the driver for `scene` with the engine `options` (the keyword arguments of
    /// `Scene.irradiance` / `Scene.ambient_occlusion`, as JSON).
    pub fn start(scene: &Path, setup: &RaySetup<'_>, options: &serde_json::Value) -> Result<RayDriver, String> {
        let scene = std::fs::canonicalize(scene).map_err(|e| format!("{}: {e}", scene.display()))?;
        let mut cmd = Command::new(python());
        cmd.args(["-m", "linespace.distributed", "serve", "--scene"])
            .arg(&scene)
            .args(["--address", setup.address, "--threads", &setup.threads.to_string(), "--mode", setup.mode, "--options"])
            .arg(options.to_string());
        if let Some(w) = setup.workers {
            cmd.args(["--workers", &w.to_string()]);
        }
        if setup.warm {
            cmd.arg("--warm");
        }
        if let Some(b) = setup.warm_budget_mb {
            cmd.args(["--warm-budget-mb", &b.to_string()]);
        }
        if setup.quiet {
            cmd.arg("--quiet");
        }
        let mut child = cmd.stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().map_err(|e| {
            format!("--ray needs Python 3 with the linespace package and Ray (pip install . ray); could not start {}: {e}", python())
        })?;
        let stdin = child.stdin.take();
        let stdout = BufReader::new(child.stdout.take().ok_or("no driver stdout")?);
        let dir = std::env::temp_dir().join(format!("linespace-ray-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut d = RayDriver { child, stdin, stdout, dir, workers: 0, nodes: 0 };
        let hello = d.answer().map_err(|e| format!("--ray: {e} (is Ray installed for {}? pip install ray)", python()))?;
        d.workers = hello["workers"].as_u64().unwrap_or(0) as usize;
        d.nodes = hello["nodes"].as_u64().unwrap_or(0) as usize;
        Ok(d)
    }

    /// The driver's next answer; an error when it says so or has ended.
    fn answer(&mut self) -> Result<serde_json::Value, String> {
        let mut line = String::new();
        loop {
            line.clear();
            let n = self.stdout.read_line(&mut line).map_err(|e| format!("the Ray driver: {e}"))?;
            if n == 0 {
                let status = self.child.wait().map(|s| s.to_string()).unwrap_or_default();
                return Err(format!("the Ray driver ended ({status})"));
            }
            // Ray or the user's code may print to stdout: the answers are the JSON lines.
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(line.trim()) {
                if v.get("ok").is_some() {
                    if v["ok"].as_bool() == Some(true) {
                        return Ok(v);
                    }
                    return Err(v["error"].as_str().unwrap_or("unknown error").to_string());
                }
            }
        }
    }

    /// Shade `queries` as frame `frame` on the cluster: the values ((N, L) row-major for soft
    /// shadows, (N,) for AO) and the driver's statistics.
    pub fn shade(&mut self, queries: &[Query], frame: u64, entries: usize) -> Result<(Vec<f32>, serde_json::Value), String> {
        let q = self.dir.join(format!("frame{frame}.npz"));
        let out = self.dir.join(format!("frame{frame}.f32"));
        write_queries(&q, queries, None)?;
        let req = serde_json::json!({"queries": q, "out": out, "frame": frame});
        let stdin = self.stdin.as_mut().ok_or("the Ray driver's input is closed")?;
        writeln!(stdin, "{req}").and_then(|_| stdin.flush()).map_err(|e| format!("the Ray driver: {e}"))?;
        let ans = self.answer()?;
        let bytes = std::fs::read(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let _ = std::fs::remove_file(&q);
        let _ = std::fs::remove_file(&out);
        if bytes.len() != entries * 4 {
            return Err(format!("the Ray driver returned {} values, expected {entries}", bytes.len() / 4));
        }
        let values = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        Ok((values, ans["stats"].clone()))
    }
}

impl Drop for RayDriver {
    fn drop(&mut self) {
        drop(self.stdin.take()); // end of requests: the driver stops its workers and exits
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Queries as an `.npz` of `triangle`, `position`, `normal` (and `pixel` when given).
pub fn write_queries(path: &Path, queries: &[Query], pixels: Option<&[(i64, i64)]>) -> Result<(), String> {
    let le = |v: &mut Vec<u8>, p: [f64; 3]| v.extend(p.iter().flat_map(|c| c.to_le_bytes()));
    let (mut tri, mut pos, mut nrm) = (Vec::new(), Vec::new(), Vec::new());
    for q in queries {
        tri.extend((q.triangle as i64).to_le_bytes());
        le(&mut pos, q.position.to_array());
        le(&mut nrm, q.normal.to_array());
    }
    let n = queries.len();
    let mut arrays = vec![("triangle", "<i8", vec![n], tri), ("position", "<f8", vec![n, 3], pos), ("normal", "<f8", vec![n, 3], nrm)];
    if let Some(px) = pixels {
        let raw = px.iter().flat_map(|(i, j)| i.to_le_bytes().into_iter().chain(j.to_le_bytes())).collect();
        arrays.push(("pixel", "<i8", vec![n, 2], raw));
    }
    npy::write_npz(path, &arrays)
}
