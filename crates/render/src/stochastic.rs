//! The stochastic baseline: the same irradiance estimated with shadow rays through the same
//! BVH. Per point and light, `samples` is rounded to an `nx × ny` grid of strata over the
//! light's area (nx = round(√samples)); each stratum gets one jittered sample, mapped to the
//! light by its fan triangulation (area CDF in u, then the square-root warp), so the estimator
//! is unbiased: `E ≈ L · A / N · Σ V cos θx cos θy / r²`.

use crate::shade::{receiver_plane, Query, ShadeOptions};
use crate::stats::ShadeStats;
use linespace_geom::bvh::SceneBvh;
use linespace_geom::rng::SplitMix64;
use glam::Vec3A;
use linespace_geom::DVec3;
use linespace_scene::Scene;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Shadow rays stop short of both ends by this fraction of their length (self-intersection).
const RAY_END_EPS: f32 = 1e-5;

/// A light prepared for sampling: fan triangles and their cumulative area.
struct Sampler {
    v0: DVec3,
    fan: Vec<(DVec3, DVec3)>,
    cdf: Vec<f64>,
    area: f64,
    normal: DVec3,
}

impl Sampler {
    fn new(v: &[DVec3]) -> Sampler {
        let mut fan = Vec::new();
        let mut cdf = Vec::new();
        let mut acc = 0.0;
        let mut nsum = DVec3::ZERO;
        for k in 1..v.len() - 1 {
            let c = (v[k] - v[0]).cross(v[k + 1] - v[0]);
            nsum += c;
            acc += 0.5 * c.length();
            fan.push((v[k], v[k + 1]));
            cdf.push(acc);
        }
        Sampler { v0: v[0], fan, cdf, area: acc, normal: nsum.normalize_or_zero() }
    }

    #[inline]
    fn point(&self, u: f64, v: f64) -> DVec3 {
        let target = u * self.area;
        let k = self.cdf.iter().position(|&c| target <= c).unwrap_or(self.cdf.len() - 1);
        let lo = if k == 0 { 0.0 } else { self.cdf[k - 1] };
        let width = (self.cdf[k] - lo).max(f64::MIN_POSITIVE);
        let uu = ((target - lo) / width).clamp(0.0, 1.0);
        let su = uu.sqrt();
        let (b, c) = self.fan[k];
        self.v0 * (1.0 - su) + b * (su * (1.0 - v)) + c * (su * v)
    }
}

/// The `nx × ny` strata for about `samples` samples (nx = round(√samples)).
pub(crate) fn grid(samples: u32) -> (u32, u32) {
    let nx = ((samples.max(1) as f64).sqrt().round() as u32).max(1);
    (nx, samples.max(1).div_ceil(nx))
}

/// One jittered sample per stratum, in stratum order, as (u, v) in the unit square.
pub(crate) fn jittered(nx: u32, ny: u32, rng: &mut SplitMix64) -> impl Iterator<Item = (f64, f64)> + '_ {
    (0..nx).flat_map(move |i| (0..ny).map(move |j| (i, j))).map(move |(i, j)| {
        ((i as f64 + rng.next_f64()) / nx as f64, (j as f64 + rng.next_f64()) / ny as f64)
    })
}

/// A shadow ray: from a query point towards a sample of a light, `t ∈ (tmin, tmax)` along
/// `direction` (the full segment is `t ∈ (0, 1)`), not hitting `skip` (the point's triangle).
#[derive(Clone, Copy, Debug)]
pub struct ShadowRay {
    pub origin: [f32; 3],
    pub direction: [f32; 3],
    pub tmin: f32,
    pub tmax: f32,
    pub skip: u32,
}

/// The shadow rays the stochastic method casts for `queries` (for ray-throughput benchmarks
/// against other ray tracers on the very same rays).
pub fn shadow_rays(scene: &Scene, queries: &[Query], samples: u32, seed: u64) -> Vec<ShadowRay> {
    let samplers: Vec<Sampler> = scene.lights.iter().map(|l| Sampler::new(&l.polygon.v)).collect();
    let (nx, ny) = grid(samples);
    let mut out = Vec::new();
    for (qi, q) in queries.iter().enumerate() {
        let tri = scene.triangle(q.triangle as usize);
        let (plane, _) = receiver_plane(&tri, q);
        let x = q.position - plane.n * plane.eval(q.position);
        for (l, s) in samplers.iter().enumerate() {
            let mut rng = SplitMix64::from_parts(&[seed, l as u64, qi as u64, 0x5eed]);
            for (u, v) in jittered(nx, ny, &mut rng) {
                let d = s.point(u, v) - x;
                if plane.n.dot(d) > 0.0 && -s.normal.dot(d) > 0.0 {
                    out.push(ShadowRay {
                        origin: x.as_vec3().to_array(),
                        direction: d.as_vec3().to_array(),
                        tmin: RAY_END_EPS,
                        tmax: 1.0 - RAY_END_EPS,
                        skip: q.triangle,
                    });
                }
            }
        }
    }
    out
}

pub(crate) fn shade(scene: &Scene, bvh: &SceneBvh, queries: &[Query], samples: u32, opts: &ShadeOptions, out: &mut [f32]) -> ShadeStats {
    let nl = scene.lights.len();
    let samplers: Vec<Sampler> = scene.lights.iter().map(|l| Sampler::new(&l.polygon.v)).collect();
    let (nx, ny) = grid(samples);
    let rays = AtomicU64::new(0);
    let tracer = Tracer::new(scene, bvh);
    out.par_chunks_mut(nl.max(1)).enumerate().for_each(|(qi, row)| {
        if opts.cancelled() || nl == 0 || !opts.runs_unit(qi / crate::plan::STOCHASTIC_UNIT_POINTS) {
            return;
        }
        let q = &queries[qi];
        let tri = scene.triangle(q.triangle as usize);
        let (plane, _) = receiver_plane(&tri, q);
        let x = q.position - plane.n * plane.eval(q.position);
        let xf = x.as_vec3a();
        let mut cast = 0u64;
        for (l, s) in samplers.iter().enumerate() {
            let mut rng = SplitMix64::from_parts(&[opts.seed, l as u64, qi as u64, 0x5eed]);
            let mut sum = 0.0;
            for (u, v) in jittered(nx, ny, &mut rng) {
                let y = s.point(u, v);
                let d = y - x;
                let r2 = d.length_squared();
                let cos_x = plane.n.dot(d);
                let cos_y = -s.normal.dot(d);
                if !(cos_x > 0.0 && cos_y > 0.0 && r2 > 0.0) {
                    continue;
                }
                cast += 1;
                if !tracer.occluded(xf, d.as_vec3a(), q.triangle) {
                    sum += cos_x * cos_y / (r2 * r2);
                }
            }
            row[l] = (scene.lights[l].radiance * sum * s.area / (nx * ny) as f64) as f32;
        }
        rays.fetch_add(cast, Ordering::Relaxed);
        if let Some(p) = &opts.progress {
            p.points.fetch_add(nl as u64, Ordering::Relaxed);
        }
    });
    ShadeStats { method: format!("stochastic-{}", nx * ny), rays: rays.into_inner(), tracer: tracer.name().into(), ..Default::default() }
}

/// The ray tracer of the baseline: Embree when it was found at build time, else the BVH.
pub(crate) enum Tracer<'a> {
    Bvh(&'a SceneBvh),
    #[cfg(linespace_embree)]
    Embree(crate::embree::EmbreeScene),
}

impl<'a> Tracer<'a> {
    pub(crate) fn new(scene: &Scene, bvh: &'a SceneBvh) -> Tracer<'a> {
        #[cfg(linespace_embree)]
        if let Some(e) = crate::embree::EmbreeScene::new(&scene.triangles()) {
            return Tracer::Embree(e);
        }
        let _ = scene;
        bvh.prepare_rays();
        Tracer::Bvh(bvh)
    }

    pub(crate) fn name(&self) -> &'static str {
        match self {
            Tracer::Bvh(_) => "obvhs-cwbvh",
            #[cfg(linespace_embree)]
            Tracer::Embree(_) => "embree3",
        }
    }

    /// The nearest hit along `x + t·d`, t in (eps, 1): its `t`.
    #[inline]
    pub(crate) fn closest(&self, x: Vec3A, d: Vec3A) -> Option<f32> {
        match self {
            Tracer::Bvh(b) => b.closest_hit_wide(x, d, RAY_END_EPS, 1.0).map(|h| h.t),
            #[cfg(linespace_embree)]
            Tracer::Embree(e) => e.closest(x.to_array(), d.to_array(), RAY_END_EPS, 1.0),
        }
    }

    /// Whether the shadow segment from `x` along `d` (t in (eps, 1 − eps)) is blocked. The
    /// BVH also skips the point's own triangle; Embree relies on the offset alone.
    #[inline]
    pub(crate) fn occluded(&self, x: Vec3A, d: Vec3A, skip: u32) -> bool {
        match self {
            Tracer::Bvh(b) => b.occluded(x, d, RAY_END_EPS, 1.0 - RAY_END_EPS, skip),
            #[cfg(linespace_embree)]
            Tracer::Embree(e) => e.occluded(x.to_array(), d.to_array(), RAY_END_EPS, 1.0 - RAY_END_EPS),
        }
    }
}
