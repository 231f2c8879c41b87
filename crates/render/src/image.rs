//! Whole images (Algorithm 6): primary rays through the pixel centres, the hit points shaded as
//! point queries (grouped by triangle, each group in scan-line order), summed over the lights.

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

pub fn render(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame, opts: &ShadeOptions) -> Rendered {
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
    let (values, stats) = shade(scene, bvh, &queries, opts);
    let nl = scene.lights.len();
    let mut irradiance = vec![0f32; hits.len()];
    let mut per_light = vec![vec![0f32; hits.len()]; nl];
    for (q, &k) in pixel_of.iter().enumerate() {
        let row = &values[q * nl..(q + 1) * nl];
        irradiance[k] = row.iter().map(|&v| v as f64).sum::<f64>() as f32;
        for (l, v) in row.iter().enumerate() {
            per_light[l][k] = *v;
        }
    }
    Rendered { width: frame.width, height: frame.height, irradiance, per_light, triangle, stats, primary_seconds }
}
