//! `linespace`: exact soft shadows by visibility in Plücker space.

mod image_out;
mod npy;
mod progress;

use clap::{Parser, Subcommand, ValueEnum};
use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::{Method, Query, ShadeOptions};
use linespace_scene::Scene;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "linespace", version, about = "Exact, analytic visibility in Plücker space: noise-free soft shadows")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum MethodArg {
    Exact,
    Stochastic,
}

#[derive(Subcommand)]
enum Command {
    /// Irradiance at query points, for every light of the scene.
    Shade {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Queries: an .npz with `triangle` (N), `position` (N,3) and `normal` (N,3).
        #[arg(long)]
        queries: PathBuf,
        /// Output: float32 .npy of shape (N, lights), radiance × irradiance.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Write statistics as JSON.
        #[arg(long)]
        stats: Option<PathBuf>,
        /// Reset each tree to its root between queries (to measure what coherence buys).
        #[arg(long)]
        no_reuse: bool,
        #[arg(long, value_enum, default_value = "exact")]
        method: MethodArg,
        /// Shadow rays per point and light, for --method stochastic.
        #[arg(long, default_value_t = 256)]
        samples: u32,
        /// Ignore occluders whose back faces the whole light.
        #[arg(long)]
        backface_culling: bool,
        /// Seed of the random choices (tree growth, samples).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Memory budget per tree in MiB (default: 1/8 of the memory over the threads).
        #[arg(long)]
        tree_budget_mb: Option<usize>,
    },
    /// Render the scene's camera view with exact (or sampled) soft shadows.
    Render {
        scene: PathBuf,
        /// OpenEXR output: linear radiance leaving a white Lambertian surface, (1/π) Σ L·E.
        #[arg(long)]
        out: PathBuf,
        /// Tone-mapped sRGB preview.
        #[arg(long)]
        png: Option<PathBuf>,
        /// float32 .npy of shape (height, width) with Σ radiance·E.
        #[arg(long)]
        raw: Option<PathBuf>,
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        stats: Option<PathBuf>,
        #[arg(long)]
        no_reuse: bool,
        #[arg(long, value_enum, default_value = "exact")]
        method: MethodArg,
        #[arg(long, default_value_t = 256)]
        samples: u32,
        #[arg(long)]
        backface_culling: bool,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Memory budget per tree in MiB (default: 1/8 of the memory over the threads).
        #[arg(long)]
        tree_budget_mb: Option<usize>,
        /// Override the camera's image width.
        #[arg(long)]
        width: Option<u32>,
        /// Override the camera's image height.
        #[arg(long)]
        height: Option<u32>,
        /// No progress bar, no summary.
        #[arg(long)]
        quiet: bool,
    },
    /// Primary hits of the scene's camera, as a query file for `shade` (scan-line order).
    Queries {
        scene: PathBuf,
        /// Output .npz with `triangle`, `position`, `normal` and `pixel` (i, j).
        #[arg(long)]
        out: PathBuf,
        /// Override the camera's image width.
        #[arg(long)]
        width: Option<u32>,
        /// Override the camera's image height.
        #[arg(long)]
        height: Option<u32>,
        /// Keep every k-th hit only (in scan-line order).
        #[arg(long, default_value_t = 1)]
        stride: usize,
        #[arg(long)]
        threads: Option<usize>,
    },
}

fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        eprintln!("linespace: internal error: {info}. This is a bug; please report it with the input.");
    }));
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("linespace: error: {msg}");
            ExitCode::FAILURE
        }
    }
}

fn set_threads(threads: Option<usize>) -> Result<(), String> {
    if let Some(n) = threads {
        if n == 0 {
            return Err("--threads must be at least 1".into());
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Render { scene, out, png, raw, threads, stats, no_reuse, method, samples, backface_culling, seed, tree_budget_mb, width, height, quiet } => {
            set_threads(threads)?;
            let scene = Scene::load(&scene).map_err(|e| e.to_string())?;
            let cam = scene.camera.clone().ok_or_else(|| format!("{}: the scene has no [camera]", scene.path.display()))?;
            let (w, h) = (width.unwrap_or(cam.width), height.unwrap_or(cam.height));
            if w == 0 || h == 0 {
                return Err("--width and --height must be positive".into());
            }
            if method == MethodArg::Stochastic && samples == 0 {
                return Err("--samples must be at least 1".into());
            }
            let t = std::time::Instant::now();
            let bvh = SceneBvh::build(&scene.triangles());
            let bvh_seconds = t.elapsed().as_secs_f64();
            let counter = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
            let opts = ShadeOptions {
                method: match method {
                    MethodArg::Exact => Method::Exact,
                    MethodArg::Stochastic => Method::Stochastic { samples },
                },
                reuse: !no_reuse,
                backface_culling,
                seed,
                tree_budget_bytes: tree_budget_mb.map(|m| m << 20).unwrap_or_else(linespace_render::shade::default_tree_budget),
                progress: Some(counter.clone()),
            };
            let frame = linespace_render::camera::CameraFrame::new(&cam, w, h);
            let bar = progress::Bar::start(quiet, counter, w as u64 * h as u64 * scene.lights.len() as u64);
            let img = linespace_render::image::render(&scene, &bvh, &frame, &opts);
            bar.finish();
            if img.irradiance.iter().any(|v| !v.is_finite()) {
                return Err("internal error: non-finite pixel (please report)".into());
            }
            let inv_pi = std::f32::consts::FRAC_1_PI;
            let radiance: Vec<[f32; 3]> = img.irradiance.iter().map(|&e| [e * inv_pi; 3]).collect();
            image_out::write_exr(&out, w, h, |x, y| {
                let p = radiance[y * w as usize + x];
                (p[0], p[1], p[2])
            })?;
            if let Some(p) = png {
                image_out::write_png(&p, w, h, &radiance)?;
            }
            if let Some(p) = raw {
                npy::write_atomic(&p, &npy::npy_f32_bytes(&[h as usize, w as usize], &img.irradiance))?;
            }
            if let Some(p) = stats {
                let mut v = serde_json::to_value(&img.stats).map_err(|e| e.to_string())?;
                v["bvh_build_seconds"] = serde_json::json!(bvh_seconds);
                v["primary_rays_seconds"] = serde_json::json!(img.primary_seconds);
                v["scene_triangles"] = serde_json::json!(scene.triangle_count());
                v["width"] = serde_json::json!(w);
                v["height"] = serde_json::json!(h);
                let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
                npy::write_atomic(&p, text.as_bytes())?;
            }
            if !quiet {
                eprintln!(
                    "linespace: rendered {w}x{h}, {} lights, in {:.2} s ({}; {} trees, primary rays {:.2} s) -> {}",
                    scene.lights.len(),
                    t.elapsed().as_secs_f64(),
                    img.stats.method,
                    img.stats.trees,
                    img.primary_seconds,
                    out.display()
                );
            }
            Ok(())
        }
        Command::Queries { scene, out, width, height, stride, threads } => {
            set_threads(threads)?;
            let scene = Scene::load(&scene).map_err(|e| e.to_string())?;
            let cam = scene.camera.clone().ok_or_else(|| format!("{}: the scene has no [camera]", scene.path.display()))?;
            let (w, h) = (width.unwrap_or(cam.width), height.unwrap_or(cam.height));
            if w == 0 || h == 0 || stride == 0 {
                return Err("--width, --height and --stride must be positive".into());
            }
            let bvh = SceneBvh::build(&scene.triangles());
            let frame = linespace_render::camera::CameraFrame::new(&cam, w, h);
            let hits = linespace_render::camera::primary_hits(&scene, &bvh, &frame);
            let (mut tri, mut pos, mut nrm, mut pix) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for (k, hit) in hits.iter().enumerate().filter_map(|(k, h)| h.map(|h| (k, h))).step_by(stride) {
                tri.extend((hit.triangle as i64).to_le_bytes());
                for c in hit.position.to_array().into_iter().chain(hit.normal.to_array()) {
                    if pos.len() < (tri.len() / 8) * 24 { pos.extend(c.to_le_bytes()) } else { nrm.extend(c.to_le_bytes()) }
                }
                pix.extend(((k % w as usize) as i64).to_le_bytes());
                pix.extend(((k / w as usize) as i64).to_le_bytes());
            }
            let n = tri.len() / 8;
            npy::write_npz(&out, &[
                ("triangle", "<i8", vec![n], tri),
                ("position", "<f8", vec![n, 3], pos),
                ("normal", "<f8", vec![n, 3], nrm),
                ("pixel", "<i8", vec![n, 2], pix),
            ])?;
            eprintln!("linespace: {n} queries ({w}x{h}, stride {stride}) written to {}", out.display());
            Ok(())
        }
        Command::Shade { scene, queries, out, threads, stats, no_reuse, method, samples, backface_culling, seed, tree_budget_mb } => {
            set_threads(threads)?;
            let scene = Scene::load(&scene).map_err(|e| e.to_string())?;
            let qs = load_queries(&queries, &scene)?;
            if method == MethodArg::Stochastic && samples == 0 {
                return Err("--samples must be at least 1".into());
            }
            let t = std::time::Instant::now();
            let bvh = SceneBvh::build(&scene.triangles());
            let bvh_seconds = t.elapsed().as_secs_f64();
            let opts = ShadeOptions {
                method: match method {
                    MethodArg::Exact => Method::Exact,
                    MethodArg::Stochastic => Method::Stochastic { samples },
                },
                reuse: !no_reuse,
                backface_culling,
                seed,
                tree_budget_bytes: tree_budget_mb.map(|m| m << 20).unwrap_or_else(linespace_render::shade::default_tree_budget),
                progress: None,
            };
            let (values, st) = linespace_render::shade(&scene, &bvh, &qs, &opts);
            if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
                return Err(format!("internal error: non-finite result at query {} (please report)", bad / scene.lights.len()));
            }
            npy::write_atomic(&out, &npy::npy_f32_bytes(&[qs.len(), scene.lights.len()], &values))?;
            if let Some(p) = stats {
                let mut v = serde_json::to_value(&st).map_err(|e| e.to_string())?;
                v["bvh_build_seconds"] = serde_json::json!(bvh_seconds);
                v["scene_triangles"] = serde_json::json!(scene.triangle_count());
                let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
                npy::write_atomic(&p, text.as_bytes())?;
            }
            eprintln!(
                "linespace: shaded {} points × {} lights in {:.3} s ({}, {} trees)",
                qs.len(),
                scene.lights.len(),
                st.wall_seconds,
                st.method,
                st.trees
            );
            Ok(())
        }
    }
}

/// Read and check the query arrays; errors name the row.
fn load_queries(path: &std::path::Path, scene: &Scene) -> Result<Vec<Query>, String> {
    let arrays = npy::read_npz(path, &["triangle", "position", "normal"])?;
    let (tri, pos, nrm) = (&arrays[0], &arrays[1], &arrays[2]);
    let file = path.display();
    let n = tri.data.len();
    if tri.shape.len() != 1 {
        return Err(format!("{file}: 'triangle' must have shape (N,), got {:?}", tri.shape));
    }
    for (a, name) in [(pos, "position"), (nrm, "normal")] {
        if a.shape != [n, 3] {
            return Err(format!("{file}: '{name}' must have shape ({n}, 3), got {:?}", a.shape));
        }
    }
    let nt = scene.triangle_count();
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
            if !m.is_finite() {
                return Err(format!("{file}: row {i}: normal is not finite"));
            }
            if m.length_squared() == 0.0 {
                return Err(format!("{file}: row {i}: normal is zero"));
            }
            Ok(Query { triangle: t as u32, position: p, normal: m })
        })
        .collect()
}
