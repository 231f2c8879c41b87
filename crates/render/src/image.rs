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

/// The primary hits as queries: (queries, pixel of each query, triangle per pixel, seconds).
fn camera_queries(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame) -> (Vec<Query>, Vec<usize>, Vec<u32>, f64) {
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
    (queries, pixel_of, triangle, primary_seconds)
}

/// Ambient occlusion of the camera view: `irradiance` holds the AO per pixel (0 open, 1
/// occluded; 0 for the background), `per_light` is empty.
pub fn render_ao(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame, ao: &AoOptions, opts: &ShadeOptions) -> Rendered {
    let (queries, pixel_of, triangle, primary_seconds) = camera_queries(scene, bvh, frame);
    let (values, stats) = ambient_occlusion(scene, bvh, &queries, ao, opts);
    let mut image = vec![0f32; triangle.len()];
    for (q, &k) in pixel_of.iter().enumerate() {
        image[k] = values[q];
    }
    Rendered { width: frame.width, height: frame.height, irradiance: image, per_light: Vec::new(), triangle, stats, primary_seconds }
}

pub fn render(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame, opts: &ShadeOptions) -> Rendered {
    let (queries, pixel_of, triangle, primary_seconds) = camera_queries(scene, bvh, frame);
    let (values, stats) = shade(scene, bvh, &queries, opts);
    let nl = scene.lights.len();
    let mut irradiance = vec![0f32; triangle.len()];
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
