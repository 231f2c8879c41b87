//! Queries on the boundary of their triangle, or touched by an occluder: the value there is the
//! *limit from the interior of the query's triangle* (beyond the thesis, which never asks).
//!
//! At a point x exactly on a vertex or an edge of its triangle, or where an occluder touches x
//! (the foot of a wall standing on the floor, a neighbouring face of a mesh sharing x), the
//! literal visibility at x is not what the surface shows next to it: a wall through x is seen
//! edge on from x (it hides nothing), while from every point of the floor beside it it hides
//! a quarter of the directions — the floor's back corner of the Cornell box read AO 0 instead
//! of 0.75. So such a query is answered for the point `x' = x + η u`, `u` the unit direction
//! from x to its triangle's centroid (in the triangle's plane), `η = 1e-7` of the
//! configuration's size `s` (δ for ambient occlusion; for soft shadows the distance to the
//! farthest point of the lights), at most 1e-3 of the way to the centroid. The value is that
//! of the limit `t → 0⁺` along `x + t u` up to the change over η, which is of order
//! `η / (distance to the nearest event)` — 1e-7 of the value where no other event is near.
//! Where several limits exist (an occluder crossing the triangle's interior at x), this picks
//! the one from the centroid's side.
//!
//! A query counts as on the boundary when x is within `τ = 1e-8 s` of the edge lines of its
//! triangle (inside or out), and as touched when a triangle with a plane, not parallel to the
//! query's, comes within τ of it. Other queries are untouched (bit for bit). Queries on
//! triangles without a plane have no interior: they are answered literally.

use crate::ao::triangle_distance2;
use crate::shade::{has_plane, tri_normal, Query};
use linespace_geom::bvh::SceneBvh;
use linespace_geom::plane::Plane;
use linespace_geom::DVec3;
use linespace_scene::Scene;
use std::borrow::Cow;

/// Distance (relative to the configuration's size) within which a query is on its triangle's
/// boundary or touched by an occluder.
pub const ON_BOUNDARY_REL: f64 = 1e-8;
/// How far (relative to the configuration's size) such a query is moved into its triangle.
pub const INTO_TRIANGLE_REL: f64 = 1e-7;
/// At most this fraction of the way to the centroid.
const INTO_TRIANGLE_MAX_FRACTION: f64 = 1e-3;

/// The configuration size of a soft-shadow query at `x`: the distance to the farthest vertex of
/// any light.
pub fn shadow_scale(scene: &Scene, x: DVec3) -> f64 {
    scene.lights.iter().flat_map(|l| l.polygon.v.iter()).map(|v| (*v - x).length()).fold(0.0, f64::max)
}

/// The queries with those on their triangle's boundary, or touched by an occluder, moved into
/// the triangle (see the module), and the indices of those moved (increasing). Borrowed
/// unchanged when none is.
pub(crate) fn interior_limit<'a>(scene: &Scene, bvh: &SceneBvh, queries: &'a [Query], scale: impl Fn(&Query) -> f64 + Sync) -> (Cow<'a, [Query]>, Vec<u32>) {
    use rayon::prelude::*;
    let moves: Vec<(usize, DVec3)> = queries
        .par_iter()
        .enumerate()
        .filter_map(|(i, q)| moved(scene, bvh, q, scale(q)).map(|p| (i, p)))
        .collect();
    if moves.is_empty() {
        return (Cow::Borrowed(queries), Vec::new());
    }
    let mut out = queries.to_vec();
    for &(i, p) in &moves {
        out[i].position = p;
    }
    (Cow::Owned(out), moves.iter().map(|&(i, _)| i as u32).collect())
}

/// The point a query is answered for, when it is not its own (`s`: the configuration's size,
/// [`shadow_scale`] for soft shadows, δ for ambient occlusion).
pub fn moved(scene: &Scene, bvh: &SceneBvh, q: &Query, s: f64) -> Option<DVec3> {
    let t = q.triangle as usize;
    if t >= scene.triangle_count() || !(s > 0.0) || !s.is_finite() {
        return None;
    }
    let tri = scene.triangle(t);
    if !has_plane(&tri) {
        return None;
    }
    let n = tri_normal(&tri).normalize();
    let plane = Plane::from_point_normal(tri[0], n);
    let x = q.position - n * plane.eval(q.position);
    let tau = ON_BOUNDARY_REL * s;
    if !(on_boundary(&tri, n, x, tau) || touched(scene, bvh, t, n, x, tau)) {
        return None;
    }
    // Towards the centroid; when an occluder touching x holds that direction (x' would touch
    // it again), towards the first of the midpoints between the centroid and a vertex that
    // does not.
    let c = (tri[0] + tri[1] + tri[2]) / 3.0;
    let targets = [c, (c + tri[0]) * 0.5, (c + tri[1]) * 0.5, (c + tri[2]) * 0.5];
    let mut first = None;
    for target in targets {
        let to = target - x;
        let dist = to.length();
        if !(dist > 0.0) {
            continue;
        }
        let eta = (INTO_TRIANGLE_REL * s).min(INTO_TRIANGLE_MAX_FRACTION * dist);
        let p = x + to * (eta / dist);
        if !touched(scene, bvh, t, n, p, 1e-3 * eta) {
            return Some(p);
        }
        first.get_or_insert(p);
    }
    first
}

/// Whether `x` (on the triangle's plane, unit normal `n`) is within `tau` of one of its edge
/// lines, on either side, while not farther than `tau` outside the triangle.
fn on_boundary(tri: &[DVec3; 3], n: DVec3, x: DVec3, tau: f64) -> bool {
    let mut near = false;
    for k in 0..3 {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        let e = b - a;
        let len = e.length();
        if !(len > 0.0) {
            continue;
        }
        // Signed distance, positive inside (the normal's winding).
        let d = n.cross(e).dot(x - a) / len;
        if d < -tau {
            return false;
        }
        near |= d < tau;
    }
    near
}

/// Whether a triangle with a plane not parallel to the query's own comes within `tau` of `x`.
fn touched(scene: &Scene, bvh: &SceneBvh, own: usize, n: DVec3, x: DVec3, tau: f64) -> bool {
    let planes = [DVec3::X, DVec3::Y, DVec3::Z].map(|a| [Plane::from_point_normal(x - a * tau, a), Plane::from_point_normal(x + a * tau, -a)]);
    let planes = planes.as_flattened();
    // Exact: the query grows the BVH's single-precision boxes by their rounding itself.
    let mut cands = Vec::new();
    bvh.query_convex(planes, 0.0, &mut cands);
    cands.into_iter().any(|i| {
        let i = i as usize;
        if i == own {
            return false;
        }
        touches(&scene.triangle(i), n, x, tau)
    })
}

/// Whether triangle `t`, with a plane not parallel to the plane of normal `n` (unit), comes
/// within `tau` of `x`: the rule by which an occluder touches a query (see the module).
pub fn touches(t: &[DVec3; 3], n: DVec3, x: DVec3, tau: f64) -> bool {
    if !has_plane(t) {
        return false;
    }
    let nt = tri_normal(t).normalize();
    nt.dot(n).abs() < 1.0 - 1e-9 && triangle_distance2(t, x) <= tau * tau
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boundary_test_sees_vertices_and_edges_only() {
        let tri = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let n = DVec3::Z;
        let tau = 1e-8;
        assert!(on_boundary(&tri, n, DVec3::ZERO, tau));
        assert!(on_boundary(&tri, n, DVec3::new(0.5, 0.0, 0.0), tau));
        assert!(on_boundary(&tri, n, DVec3::new(0.5, 0.5, 0.0), tau));
        assert!(on_boundary(&tri, n, DVec3::new(0.5, -0.5e-8, 0.0), tau));
        assert!(!on_boundary(&tri, n, DVec3::new(0.25, 0.25, 0.0), tau));
        assert!(!on_boundary(&tri, n, DVec3::new(0.5, 1e-6, 0.0), tau));
        assert!(!on_boundary(&tri, n, DVec3::new(0.5, -1e-6, 0.0), tau));
    }
}
