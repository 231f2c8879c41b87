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
//! `1 − ρ(d) = 1 − √(d/δ)` (near geometry occludes fully, geometry at δ not at all), `d` the
//! distance to the barycentre of the visible polygon. Polygons wider than
//! [`FALLOFF_PIECE`]·δ or [`FALLOFF_NEAR`]·d are halved until they are not (the subdivision Section 3.5 suggests), so
//! the result follows the per-ray integral closely.

use super::{AoParams, DepthLimit};
use linespace_geom::ball::clip_to_ball;
use linespace_geom::lambert::irradiance_factor;
use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::tolerance::PLANE_REL_EPS;
use linespace_geom::DVec3;
use std::f64::consts::PI;

/// Largest extent (relative to δ) of a polygon weighted by one falloff value.
pub const FALLOFF_PIECE: f64 = 0.1;
/// Largest extent of a weighted piece relative to its distance to the point.
pub const FALLOFF_NEAR: f64 = 0.5;
/// Subdivision depth limit of the falloff (2^12 pieces at most per fragment).
const FALLOFF_MAX_DEPTH: u32 = 12;
/// Rays whose hit on H lies farther than this many δ are cut from a fragment before projecting
/// (they cannot count, and projecting them would lose precision).
const FAR_CUT: f64 = 1e3;

/// A fragment of a hemisphere face, and the face's plane (positive on the point's side).
#[derive(Clone, Debug)]
pub struct Face {
    pub frag: Polygon,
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
    let frag = if face.frag.v.iter().all(|p| towards.eval(*p) > 0.0) {
        face.frag.clone()
    } else {
        face.frag.clip_above(&towards, scale)?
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

/// The ambient occlusion a fragment contributes: Lambert's formula over its visible part, with
/// the falloff weight when asked. `n` is the unit normal at `x`.
pub fn occlusion(x: DVec3, face: &Face, hit: Plane, n: DVec3, params: &AoParams, scale: f64) -> f64 {
    let Some(p) = visible_part(x, face, hit, params, scale) else { return 0.0 };
    if params.falloff {
        falloff_weighted(&p, x, n, params.delta, scale, 0)
    } else {
        irradiance_factor(&p, x, n) / PI
    }
}

fn falloff_weighted(p: &Polygon, x: DVec3, n: DVec3, delta: f64, scale: f64, depth: u32) -> f64 {
    let (lo, hi) = p.v.iter().fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    let ext = hi - lo;
    let widest = ext.max_element();
    let c = area_centroid(p);
    let d = (c - x).length();
    // √ is steep near 0: pieces near the point are also kept small relative to their distance.
    if (widest <= FALLOFF_PIECE * delta && widest <= FALLOFF_NEAR * d) || depth >= FALLOFF_MAX_DEPTH {
        let w = 1.0 - (d / delta).min(1.0).sqrt();
        return w * irradiance_factor(p, x, n) / PI;
    }
    let axis = if ext.x == widest {
        DVec3::X
    } else if ext.y == widest {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let cut = Plane::from_point_normal((lo + hi) * 0.5, axis);
    let (a, b) = p.split_plane(&cut, scale);
    [a, b].iter().flatten().map(|h| falloff_weighted(h, x, n, delta, scale, depth + 1)).sum()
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
