//! Whole images (Algorithm 6): primary rays through the pixel centres, the hit points shaded as
//! point queries (grouped by triangle, each group in scan-line order), summed over the lights.

use crate::ao::{ambient_occlusion, AoOptions};
use crate::camera::{primary_hits, CameraFrame};
use crate::shade::{shade, Query, ShadeOptions};
use crate::stats::ShadeStats;
use linespace_geom::bvh::SceneBvh;
use linespace_scene::Scene;
use std::time::Instant;

pub struct Rendered {
    pub width: u32,
    pub height: u32,
    /// Σ radiance · E per pixel, row-major, background 0.
    pub irradiance: Vec<f32>,
    /// Per light (row-major per light): radiance · E.
    pub per_light: Vec<Vec<f32>>,
    /// The triangle seen at each pixel (u32::MAX for the background).
    pub triangle: Vec<u32>,
    pub stats: ShadeStats,
    pub primary_seconds: f64,
}

/// The primary hits of a camera frame as queries.
pub struct CameraQueries {
    pub queries: Vec<Query>,
    /// The pixel (row-major index) of each query.
    pub pixel_of: Vec<usize>,
    /// The triangle seen at each pixel (u32::MAX for the background).
    pub triangle: Vec<u32>,
    pub primary_seconds: f64,
}

/// The primary hits as queries, in scan-line order.
pub fn camera_queries(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame) -> CameraQueries {
    let t = Instant::now();
    let hits = primary_hits(scene, bvh, frame);
    let primary_seconds = t.elapsed().as_secs_f64();
    let mut pixel_of = Vec::new();
    let mut queries = Vec::new();
    let mut triangle = vec![u32::MAX; hits.len()];
    for (k, h) in hits.iter().enumerate() {
        if let Some(h) = h {
            pixel_of.push(k);
            triangle[k] = h.triangle;
            queries.push(Query { triangle: h.triangle, position: h.position, normal: h.normal });
        }
    }
    CameraQueries { queries, pixel_of, triangle, primary_seconds }
}

/// The image of shaded camera queries: `values` as `shade` returns them for `lights` lights
/// ((N, lights), summed over the lights in f64), or as `ambient_occlusion` does (`lights` = 0:
/// (N,), the AO per pixel).
pub fn assemble(frame: &CameraFrame, cq: CameraQueries, values: &[f32], lights: usize, stats: ShadeStats) -> Rendered {
    let CameraQueries { pixel_of, triangle, primary_seconds, .. } = cq;
    let mut irradiance = vec![0f32; triangle.len()];
    if lights == 0 {
        for (q, &k) in pixel_of.iter().enumerate() {
            irradiance[k] = values[q];
        }
        return Rendered { width: frame.width, height: frame.height, irradiance, per_light: Vec::new(), triangle, stats, primary_seconds };
    }
    let nl = lights;
    let mut per_light = vec![vec![0f32; triangle.len()]; nl];
    for (q, &k) in pixel_of.iter().enumerate() {
        let row = &values[q * nl..(q + 1) * nl];
        irradiance[k] = row.iter().map(|&v| v as f64).sum::<f64>() as f32;
        for (l, v) in row.iter().enumerate() {
            per_light[l][k] = *v;
        }
    }
    Rendered { width: frame.width, height: frame.height, irradiance, per_light, triangle, stats, primary_seconds }
}

/// Ambient occlusion of the camera view: `irradiance` holds the AO per pixel (0 open, 1
/// occluded; 0 for the background), `per_light` is empty.
pub fn render_ao(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame, ao: &AoOptions, opts: &ShadeOptions) -> Rendered {
    let cq = camera_queries(scene, bvh, frame);
    let (values, stats) = ambient_occlusion(scene, bvh, &cq.queries, ao, opts);
    assemble(frame, cq, &values, 0, stats)
}

pub fn render(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame, opts: &ShadeOptions) -> Rendered {
    let cq = camera_queries(scene, bvh, frame);
    let (values, stats) = shade(scene, bvh, &cq.queries, opts);
    assemble(frame, cq, &values, scene.lights.len(), stats)
}
