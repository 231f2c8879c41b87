//! What a fragment contributes (thesis 3.3.3, Fig. 3.15, *visibleFragment*): a fragment of a
//! hemisphere face whose rays all hit occluder H first is projected from x onto H's plane (a
//! projectively equivalent polygon, the exact visible part of H in that cone), restricted to the
//! depth limit, and integrated with Lambert's formula (Eq. 3.12).
//!
//! - [`DepthLimit::Polygon`] (the thesis): H in front of the face keeps the whole fragment, H
//!   behind it drops it, H crossing it keeps the part of H in front of the face's plane.
//! - [`DepthLimit::Sphere`]: the part of H's polygon within δ of x (a disc clip), the same three
//!   cases with the true sphere in place of the face.
//!
//! Falloff (Eqs. 3.14–3.15, Section 3.5): the obscurance weight of the thesis is `ρ(d) = √(d/δ)`
//! of the light that comes through; as an *occlusion* a fragment at distance d therefore counts
//! `1 − ρ(d) = 1 − √(d/δ)` (near geometry occludes fully, geometry at δ not at all). The thesis
//! weights a whole visible polygon by `d` at its barycentre and subdivides large ones; here the
//! per-ray integral itself is taken (see [`falloff_occlusion`]), which is what the stochastic
//! estimate converges to and does not depend on how the tree cut the fragments.

use super::{AoParams, DepthLimit, Weighting};
use linespace_geom::ball::clip_to_ball;
use linespace_geom::lambert::{irradiance_factor, solid_angle};
use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::tolerance::PLANE_REL_EPS;
use linespace_geom::DVec3;
use std::f64::consts::PI;

/// Nodes of the falloff quadrature (see [`falloff_occlusion`]).
pub const FALLOFF_NODES: usize = 24;
/// Rays whose hit on H lies farther than this many δ are cut from a fragment before projecting
/// (they cannot count, and projecting them would lose precision).
const FAR_CUT: f64 = 1e3;

/// A fragment of a hemisphere face, and the face's plane (positive on the point's side).
#[derive(Clone, Copy, Debug)]
pub struct Face<'a> {
    pub frag: &'a Polygon,
    pub plane: Plane,
}

/// The plane of a face, oriented with `x` on its positive side.
pub fn face_plane(face: &Polygon, x: DVec3) -> Plane {
    let p = Plane::from_point_normal(face.v[0], face.area_vector().normalize_or_zero());
    if p.eval(x) < 0.0 {
        p.flipped()
    } else {
        p
    }
}

/// The part of H (plane `hit`, unit normal) seen through `face.frag` from `x` that lies within
/// the depth limit, as a polygon on H's plane. `None` when nothing counts.
pub fn visible_part(x: DVec3, face: &Face, hit: Plane, params: &AoParams, scale: f64) -> Option<Polygon> {
    let hx = hit.eval(x);
    if !(hx.abs() > PLANE_REL_EPS * scale) {
        // x in H's plane: H is seen edge on.
        return None;
    }
    // Rays towards H: s · n_H · (p − x) > 0 with s = −sign(hx). Cut those whose hit is beyond
    // FAR_CUT·δ (|hx| / (s n_H · (p − x)) · |p − x| with |p − x| ≈ δ): s n_H · (p − x) ≥ |hx| / FAR_CUT.
    let s = -hx.signum();
    let towards = Plane { n: hit.n * s, d: -(hit.n * s).dot(x) - hx.abs() / FAR_CUT };
    // Exact clip (no snapping tolerance: a vertex kept "on" this plane could project to
    // infinity when x is very near H's plane).
    let clipped;
    let frag = if face.frag.v.iter().all(|p| towards.eval(*p) > 0.0) {
        face.frag
    } else {
        clipped = face.frag.clip_above_within(&towards, 0.0)?;
        &clipped
    };
    let q = Polygon {
        v: frag
            .v
            .iter()
            .map(|p| {
                let d = *p - x;
                x + d * (-hx / hit.n.dot(d))
            })
            .collect(),
    };
    if !q.v.iter().all(|p| p.is_finite()) {
        return None;
    }
    match params.depth {
        DepthLimit::Sphere => clip_to_ball(&q, x, params.delta),
        DepthLimit::Polygon => {
            if q.v.iter().all(|p| face.plane.eval(*p) >= 0.0) {
                Some(q)
            } else {
                q.clip_above(&face.plane, scale)
            }
        }
    }
}

/// The "plane" of a fragment every ray of which is occluded within δ whatever it meets first
/// (mesh events with settled cells, no falloff): it counts whole.
pub const FULL: Plane = Plane { n: DVec3::ZERO, d: 0.0 };

/// The ambient occlusion a fragment contributes: Lambert's formula over its visible part, with
/// the falloff weight when asked. `n` is the unit normal at `x`.
pub fn occlusion(x: DVec3, face: &Face, hit: Plane, n: DVec3, params: &AoParams, scale: f64) -> f64 {
    if hit.n == DVec3::ZERO {
        debug_assert!(!params.falloff, "wholly occluded fragments are only made without falloff");
        return measure(face.frag, x, n, params.weighting);
    }
    visible_part(x, face, hit, params, scale).map_or(0.0, |p| part_occlusion(&p, x, n, params))
}

/// The ambient occlusion of a visible part (from [`visible_part`]).
pub fn part_occlusion(p: &Polygon, x: DVec3, n: DVec3, params: &AoParams) -> f64 {
    if params.falloff {
        falloff_occlusion_weighted(p, x, n, params.delta, params.weighting)
    } else {
        measure(p, x, n, params.weighting)
    }
}

/// The occlusion of a polygon (on the upper side of x's tangent plane) without depth limit:
/// `∫ cos θ dω / π` (cosine) or `∫ dω / 2π` (uniform).
pub fn measure(p: &Polygon, x: DVec3, n: DVec3, w: Weighting) -> f64 {
    match w {
        Weighting::Cosine => irradiance_factor(p, x, n) / PI,
        Weighting::Uniform => solid_angle(p, x) / (2.0 * PI),
    }
}

/// `∫ (1 − √(d/δ)) cos θ dω / π` over the directions from `x` through polygon `p` (on one
/// plane, within δ of `x`), `d` the distance to the point seen. With `A(r)` the occlusion of
/// the part of `p` within `r` of `x`, integration by parts gives `∫₀¹ A(δ s²) ds` (the weight
/// vanishes at δ and `A(0) = 0`): a one-dimensional integral of a monotone function, taken by
/// the midpoint rule on [`FALLOFF_NODES`] nodes, each `A` an exact disc clip and Lambert.
pub fn falloff_occlusion(p: &Polygon, x: DVec3, n: DVec3, delta: f64) -> f64 {
    falloff_occlusion_weighted(p, x, n, delta, Weighting::Cosine)
}

/// [`falloff_occlusion`] with either weighting of the directions.
pub fn falloff_occlusion_weighted(p: &Polygon, x: DVec3, n: DVec3, delta: f64, w: Weighting) -> f64 {
    let full = measure(p, x, n, w);
    if !(full > 0.0) {
        return 0.0;
    }
    let far = p.v.iter().map(|v| (*v - x).length()).fold(0.0, f64::max);
    let nrm = p.area_vector().normalize_or_zero();
    let near = nrm.dot(p.v[0] - x).abs();
    let mut sum = 0.0;
    for k in 0..FALLOFF_NODES {
        let s = (k as f64 + 0.5) / FALLOFF_NODES as f64;
        let r = delta * s * s;
        sum += if r >= far {
            full
        } else if r <= near {
            0.0
        } else {
            clip_to_ball(p, x, r).map_or(0.0, |c| measure(&c, x, n, w))
        };
    }
    sum / FALLOFF_NODES as f64
}

/// The barycentre of a convex polygon's area (its vertex mean when it has no area).
pub fn area_centroid(p: &Polygon) -> DVec3 {
    let v0 = p.v[0];
    let (mut acc, mut total) = (DVec3::ZERO, 0.0);
    for k in 1..p.v.len().saturating_sub(1) {
        let a = (p.v[k] - v0).cross(p.v[k + 1] - v0).length();
        acc += (v0 + p.v[k] + p.v[k + 1]) * (a / 3.0);
        total += a;
    }
    if total > 0.0 {
        acc / total
    } else {
        p.centroid()
    }
}
