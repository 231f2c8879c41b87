//! Shadow-ray throughput of the BVH the stochastic baseline uses, on the very rays that
//! baseline casts, and a dump of those rays and of the mesh for other ray tracers (Embree: see
//! `bench/embree/`).
//!
//! `ray_throughput SCENE.toml [--stride K] [--samples N] [--dump DIR]`
//!
//! Rays: the primary hits of the scene's camera, every K-th in scan-line order, each with the
//! N stratified samples per light of `--method stochastic`. Timed single-threaded, best of 3.
//! The self-triangle is not skipped (every tracer gets the same `tmin` offset instead).

use glam::Vec3A;
use linespace_geom::bvh::SceneBvh;
use linespace_render::camera::{primary_hits, CameraFrame};
use linespace_render::stochastic::shadow_rays;
use linespace_render::Query;
use linespace_scene::Scene;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 2 {
        eprintln!("usage: ray_throughput SCENE.toml [--stride K] [--samples N] [--dump DIR]");
        std::process::exit(2);
    }
    let get = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let stride: usize = get("--stride").and_then(|s| s.parse().ok()).unwrap_or(16);
    let samples: u32 = get("--samples").and_then(|s| s.parse().ok()).unwrap_or(64);
    let scene = match Scene::load(std::path::Path::new(&args[1])) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let tris = scene.triangles();
    let t = Instant::now();
    let bvh = SceneBvh::build(&tris);
    bvh.prepare_rays();
    let build = t.elapsed().as_secs_f64();
    let cam = scene.camera.clone().expect("scene has a camera");
    let frame = CameraFrame::new(&cam, cam.width, cam.height);
    let queries: Vec<Query> = primary_hits(&scene, &bvh, &frame)
        .into_iter()
        .flatten()
        .step_by(stride)
        .map(|h| Query { triangle: h.triangle, position: h.position, normal: h.normal })
        .collect();
    let rays = shadow_rays(&scene, &queries, samples, 0);
    let mut best = f64::MAX;
    let mut occluded = 0usize;
    for _ in 0..3 {
        let t = Instant::now();
        occluded = rays
            .iter()
            .filter(|r| bvh.occluded(Vec3A::from_array(r.origin), Vec3A::from_array(r.direction), r.tmin, r.tmax, u32::MAX))
            .count();
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!(
        "{{\"tracer\": \"obvhs-cwbvh\", \"rays\": {}, \"occluded\": {}, \"seconds\": {:.6}, \"mrays_per_s\": {:.3}, \"build_seconds\": {:.3}}}",
        rays.len(),
        occluded,
        best,
        rays.len() as f64 / best / 1e6,
        build
    );
    if let Some(dir) = get("--dump").map(PathBuf::from) {
        std::fs::create_dir_all(&dir).expect("dump dir");
        let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("rays.bin")).expect("rays.bin"));
        for r in &rays {
            for v in r.origin.iter().chain(&r.direction).chain([&r.tmin, &r.tmax]) {
                f.write_all(&v.to_le_bytes()).unwrap();
            }
        }
        let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("mesh.bin")).expect("mesh.bin"));
        f.write_all(&(tris.len() as u64).to_le_bytes()).unwrap();
        for t in &tris {
            for v in t {
                for c in v.as_vec3().to_array() {
                    f.write_all(&c.to_le_bytes()).unwrap();
                }
            }
        }
    }
}
