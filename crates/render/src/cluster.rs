//! Receiver clusters (beyond the thesis, which grows one tree per receiving triangle): on a
//! dense mesh (a scanned dragon of 871k triangles) nearly every triangle holds one or two
//! query points, so per-triangle trees share no work between neighbouring points and every
//! point pays for a whole tree. Neighbouring small receivers with similar normals are grouped
//! into a cluster that shares one tree.
//!
//! A cluster's tree cannot use a receiver plane that holds every point, since the points do
//! not lie in one plane. It uses a *separating plane* P instead: normal the points' mean
//! normal, placed just above every vertex of the cluster's triangles, with the whole light
//! strictly above it. Every segment from the light to a point of the cluster crosses P once,
//! so the occluders' parts above P (the tree's occluders, clipped to P's upper side as for a
//! triangle receiver) meet a segment exactly where they meet its line. The parts below P (the
//! *slab*: the cluster's own surface and its immediate neighbours, a few dozen triangles) are
//! handled for each point in closed form: each visible fragment of the tree is clipped to the
//! point's own upper half-space, and from it is subtracted the cone from the point through
//! each slab piece (clipped to the point's upper side and the light's emitting side, with the
//! same coplanar band as a tree's receiver). Both parts are exact, so the result is the one of
//! the per-triangle trees up to rounding.

use crate::shade::{has_plane, receiver_plane, Query};
use linespace_geom::plane::Plane;
use linespace_geom::polygon::{Polygon, Side};
use linespace_geom::tolerance::{COPLANAR_REL_EPS, SIDE_REL_EPS};
use linespace_geom::DVec3;
use linespace_scene::Scene;
use linespace_visibility::polytope::clip_occluder;

/// Points per cluster at most.
pub const CLUSTER_MAX_POINTS: usize = 64;
/// Only receivers (triangle sides) with at most this many points join clusters; larger ones
/// already share their tree.
pub const CLUSTER_GROUP_MAX_POINTS: usize = 8;
/// A receiver joins a cluster when its normal is within this cosine of the cluster's first.
pub const CLUSTER_MIN_COS: f64 = 0.8;
/// ... and the cluster's extent stays below this fraction of its distance to the light (the
/// slab's thickness grows with the extent on a curved surface).
pub const CLUSTER_REL_EXTENT: f64 = 0.02;

/// The cluster limits, `LINESPACE_CLUSTER_POINTS` (0: no clusters) and
/// `LINESPACE_CLUSTER_GROUP_POINTS` in the environment overriding the defaults (tuning knobs).
pub(crate) fn cluster_limits() -> (usize, usize) {
    let get = |k: &str, d: usize| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    (get("LINESPACE_CLUSTER_POINTS", CLUSTER_MAX_POINTS), get("LINESPACE_CLUSTER_GROUP_POINTS", CLUSTER_GROUP_MAX_POINTS))
}

/// A cluster of receivers for one light: its groups (indices into the groups of
/// [`crate::shade::groups`]) and its separating plane (unit normal, light above).
pub(crate) struct Cluster {
    pub groups: Vec<u32>,
    pub plane: Plane,
}

/// The 30-bit Morton codes of points in their bounding box.
pub(crate) fn morton_codes(points: &[DVec3]) -> Vec<u32> {
    let (lo, hi) = points.iter().fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let inv = DVec3::splat(1023.0) / (hi - lo).max(DVec3::splat(f64::MIN_POSITIVE));
    points.iter().map(|p| morton(*p, lo, inv)).collect()
}

/// The 30-bit Morton code of a point in a box (10 bits per axis).
fn morton(p: DVec3, lo: DVec3, inv: DVec3) -> u32 {
    let q = ((p - lo) * inv).clamp(DVec3::ZERO, DVec3::splat(1023.0));
    let spread = |v: u32| {
        let mut x = v & 0x3ff;
        x = (x | (x << 16)) & 0x030000ff;
        x = (x | (x << 8)) & 0x0300f00f;
        x = (x | (x << 4)) & 0x030c30c3;
        (x | (x << 2)) & 0x09249249
    };
    spread(q.x as u32) | (spread(q.y as u32) << 1) | (spread(q.z as u32) << 2)
}

/// Split the groups into clusters (two receivers or more sharing a tree) and single groups,
/// for light polygon `light`. Deterministic: it depends on the queries only.
pub(crate) fn clusters(scene: &Scene, queries: &[Query], groups: &[Vec<u32>], light: &Polygon, on: bool) -> (Vec<Cluster>, Vec<u32>) {
    let (max_points, group_points) = cluster_limits();
    let max_points = if on { max_points } else { 0 };
    let mut singles = Vec::new();
    let mut eligible: Vec<(u32, DVec3, DVec3, [DVec3; 3])> = Vec::new();
    for (g, grp) in groups.iter().enumerate() {
        let q0 = &queries[grp[0] as usize];
        let tri = scene.triangle(q0.triangle as usize);
        if max_points < 2 || grp.len() > group_points || grp.len() >= max_points || !has_plane(&tri) {
            singles.push(g as u32);
            continue;
        }
        let (p, _) = receiver_plane(&tri, q0);
        eligible.push((g as u32, q0.position, p.n, tri));
    }
    if eligible.is_empty() {
        return (Vec::new(), singles);
    }
    let codes = morton_codes(&eligible.iter().map(|e| e.1).collect::<Vec<_>>());
    let mut order: Vec<(u32, usize)> = codes.into_iter().enumerate().map(|(k, m)| (m, k)).collect();
    order.sort_unstable();
    let lc = light.centroid();
    let light_size = light.v.iter().map(|v| (*v - lc).length()).fold(0.0, f64::max);
    let mut out = Vec::new();
    let mut cur: Vec<usize> = Vec::new();
    let mut npts = 0;
    let mut bbox = (DVec3::ZERO, DVec3::ZERO);
    let close = |cur: &mut Vec<usize>, out: &mut Vec<Cluster>, singles: &mut Vec<u32>| {
        if cur.len() >= 2 {
            if let Some(plane) = separating_plane(cur.iter().map(|&k| (&eligible[k].2, &eligible[k].3)), light) {
                out.push(Cluster { groups: cur.iter().map(|&k| eligible[k].0).collect(), plane });
                cur.clear();
                return;
            }
        }
        singles.extend(cur.iter().map(|&k| eligible[k].0));
        cur.clear();
    };
    for &(_, k) in &order {
        let (g, _, n, tri) = &eligible[k];
        let len = groups[*g as usize].len();
        let tlo = tri[0].min(tri[1]).min(tri[2]);
        let thi = tri[0].max(tri[1]).max(tri[2]);
        if !cur.is_empty() {
            let first = &eligible[cur[0]];
            let (blo, bhi) = (bbox.0.min(tlo), bbox.1.max(thi));
            let dist = (first.1 - lc).length().max(light_size);
            let fits = npts + len <= max_points && n.dot(first.2) >= CLUSTER_MIN_COS && (bhi - blo).length() <= CLUSTER_REL_EXTENT * dist;
            if !fits {
                close(&mut cur, &mut out, &mut singles);
                npts = 0;
            }
        }
        if cur.is_empty() {
            bbox = (tlo, thi);
        } else {
            bbox = (bbox.0.min(tlo), bbox.1.max(thi));
        }
        cur.push(k);
        npts += len;
    }
    close(&mut cur, &mut out, &mut singles);
    singles.sort_unstable();
    (out, singles)
}

/// The separating plane of receivers given by (upper unit normal, triangle): normal the mean
/// normal, lifted by the coplanar band above every vertex, if the light is strictly above it;
/// else (a light crossing the receivers' tangent plane, as on the flank of a curved surface
/// under an overhead light) the same with the normal tilted halfway, then all the way, to the
/// direction from the receivers to the light's centre. `None` if none has the whole light
/// strictly above it (a light crossing it could be seen from below it).
fn separating_plane<'a>(recv: impl Iterator<Item = (&'a DVec3, &'a [DVec3; 3])> + Clone, light: &Polygon) -> Option<Plane> {
    let mean = recv.clone().fold(DVec3::ZERO, |s, (n, _)| s + *n).normalize_or_zero();
    if mean == DVec3::ZERO {
        return None;
    }
    let lc = light.centroid();
    let (sum, count) = recv.clone().flat_map(|(_, t)| t.iter()).fold((DVec3::ZERO, 0.0), |(s, c), v| (s + *v, c + 1.0));
    let to_light = (lc - sum / count).normalize_or_zero();
    let scale = recv.clone().flat_map(|(_, t)| t.iter().map(move |v| (*v - lc).length())).chain(light.v.iter().map(|v| (*v - lc).length())).fold(0.0, f64::max);
    let band = COPLANAR_REL_EPS * scale;
    [mean, (mean + to_light).normalize_or_zero(), to_light].into_iter().filter(|n| *n != DVec3::ZERO).find_map(|n| {
        let top = recv.clone().flat_map(|(_, t)| t.iter().map(move |v| n.dot(*v))).fold(f64::MIN, f64::max);
        let plane = Plane { n, d: -(top + band) };
        light.v.iter().all(|v| plane.eval(*v) > 4.0 * band).then_some(plane)
    })
}

/// Part of a triangle below the separating plane (up to twice the coplanar band above it, so
/// that the tree's clip and this one overlap): the cluster's slab piece of that occluder.
pub(crate) fn slab_piece(plane: &Plane, tri: &[DVec3; 3], scale: f64) -> Option<Polygon> {
    let margin = 2.0 * COPLANAR_REL_EPS * scale;
    if tri.iter().all(|v| plane.eval(*v) > margin) {
        return None;
    }
    let below = Plane { n: -plane.n, d: -plane.d + margin };
    Polygon::from_slice(tri).clip_above(&below, scale)
}

/// The cones from a point `x` of a cluster (local frame, on its receiver with upper plane
/// `xplane`) through the slab pieces that can hide part of the light from it: each piece
/// clipped to x's upper side and the light's emitting side (`light_plane`, local) with the
/// coplanar band of a receiver; pieces whose plane holds x skipped (a segment from x meets
/// them at x at most). One plane per edge, inside positive (`g(y) = c − y · w`), with its
/// tolerance. Computed once per point, applied to each of its fragments.
pub(crate) fn slab_cones(x: DVec3, xplane: &Plane, light_plane: &Plane, slab: &[Polygon], scale: f64, cones: &mut Vec<Vec<(DVec3, f64, f64)>>) {
    cones.clear();
    let reach = scale + x.abs().max_element();
    for s in slab {
        let Some(o) = clip_occluder(light_plane, xplane, s, scale) else { continue };
        // Within the trees' tolerance of a point on a line, as `direct` (a looser one skipped
        // a steep face just off a point moved from its contact: see `direct::irradiance`).
        if o.area_vector().normalize_or_zero().dot(x - o.v[0]).abs() <= linespace_visibility::polytope::ON_LINE_REL_EPS * reach {
            continue;
        }
        let g = o.centroid();
        let k = o.v.len();
        cones.push(
            (0..k)
                .map(|i| {
                    let (a, b) = (o.v[i], o.v[(i + 1) % k]);
                    let w0 = (a - x).cross(b - x);
                    let w = if w0.dot(g - x) > 0.0 { -w0 } else { w0 };
                    let c = w.dot(x);
                    (w, c, SIDE_REL_EPS * (c.abs() + w.length() * reach))
                })
                .collect(),
        );
    }
}

/// Per point of a cluster: the Lambert integral (normal `xplane.n`) of the part of a visible
/// fragment `frag` of the tree (local frame) that `x` sees past the slab: the fragment clipped
/// to x's upper side, minus each of x's [`slab_cones`].
pub(crate) fn irradiance_past_slab(frag: &Polygon, x: DVec3, xplane: &Plane, cones: &[Vec<(DVec3, f64, f64)>], scale: f64, work: &mut Vec<Polygon>) -> f64 {
    let Some(f) = frag.clip_above(xplane, scale) else { return 0.0 };
    work.clear();
    work.push(f);
    let mut next = Vec::new();
    for cone in cones {
        if work.is_empty() {
            break;
        }
        next.clear();
        for piece in work.drain(..) {
            subtract_cone(piece, cone, &mut next);
        }
        std::mem::swap(work, &mut next);
    }
    work.iter().map(|p| linespace_geom::lambert::irradiance_factor(p, x, xplane.n)).sum()
}

/// The parts of convex `p` outside the convex cone given by its planes (inside positive), as
/// convex pieces pushed to `out`.
fn subtract_cone(p: Polygon, cone: &[(DVec3, f64, f64)], out: &mut Vec<Polygon>) {
    // Wholly outside one of the planes (the test `split_affine` makes): outside the cone,
    // whole. Looked for first, so that planes it straddles before that one do not cut it into
    // pieces that all end up outside (most fragments miss most cones).
    if cone.iter().any(|&(w, c, tol)| p.outside_affine(w, c, tol)) {
        out.push(p);
        return;
    }
    let mut rest = p;
    for &(w, c, tol) in cone {
        match rest.split_affine(w, c, tol) {
            (Side::Positive, _) => {}
            (Side::Negative, _) => {
                out.push(rest);
                return;
            }
            (Side::Straddling, parts) => {
                let (pos, neg) = parts.expect("split parts");
                if neg.len() >= 3 {
                    out.push(neg);
                }
                if pos.len() < 3 {
                    return;
                }
                rest = pos;
            }
        }
    }
    // Inside every plane: hidden by the piece.
}

#[cfg(test)]
mod tests {
    use super::*;
    use linespace_geom::lambert::irradiance_factor;

    fn square(y: f64, lo: f64, hi: f64) -> Polygon {
        Polygon::from_slice(&[DVec3::new(lo, y, lo), DVec3::new(hi, y, lo), DVec3::new(hi, y, hi), DVec3::new(lo, y, hi)])
    }

    #[test]
    fn slab_piece_hides_its_central_projection() {
        // x at the origin, normal +y; the light fragment a square at y = 1 (emitting down), a
        // slab square at y = 0.5 half as wide hides exactly its projection [-0.2, 0.2]² at y = 1.
        let x = DVec3::ZERO;
        let xplane = Plane::from_point_normal(x, DVec3::Y);
        let light_plane = Plane::from_point_normal(DVec3::new(0.0, 1.0, 0.0), -DVec3::Y);
        let frag = square(1.0, -0.5, 0.5);
        let slab = [square(0.5, -0.1, 0.1)];
        let (mut work, mut cones) = (Vec::new(), Vec::new());
        slab_cones(x, &xplane, &light_plane, &slab, 2.0, &mut cones);
        assert_eq!(cones.len(), 1);
        let got = irradiance_past_slab(&frag, x, &xplane, &cones, 2.0, &mut work);
        let want = irradiance_factor(&frag, x, DVec3::Y) - irradiance_factor(&square(1.0, -0.2, 0.2), x, DVec3::Y);
        assert!((got - want).abs() < 1e-14, "{got} vs {want}");
        // Pieces behind x's plane, beyond the light, or in a plane through x hide nothing.
        let none = [square(-0.5, -0.1, 0.1), square(1.5, -0.1, 0.1), Polygon::from_slice(&[DVec3::new(-0.1, 0.0, 0.3), DVec3::new(0.1, 0.0, 0.3), DVec3::new(0.0, 0.0, 0.4)])];
        slab_cones(x, &xplane, &light_plane, &none, 2.0, &mut cones);
        assert!(cones.is_empty());
        let full = irradiance_past_slab(&frag, x, &xplane, &cones, 2.0, &mut work);
        assert!((full - irradiance_factor(&frag, x, DVec3::Y)).abs() < 1e-15);
    }

    #[test]
    fn separating_plane_needs_the_light_strictly_above() {
        let tri = [DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.1, 0.0), DVec3::new(0.0, 0.0, 1.0)];
        let n = DVec3::Y;
        let above = square(2.0, -1.0, 1.0);
        let p = separating_plane([(&n, &tri)].into_iter(), &above).expect("light above");
        assert!(tri.iter().all(|v| p.eval(*v) < 0.0) && above.v.iter().all(|v| p.eval(*v) > 0.0));
        // A light crossing the receiver's tangent plane (a wall's flank under a light in front
        // of it): the plane tilts toward the light, still above every vertex.
        let crossing = Polygon::from_slice(&[DVec3::new(2.0, -1.0, 0.0), DVec3::new(2.0, 1.0, 0.0), DVec3::new(2.0, 1.0, 1.0)]);
        let p = separating_plane([(&n, &tri)].into_iter(), &crossing).expect("tilted plane");
        assert!(p.n.dot(n) < 0.99 && p.n.x > 0.0);
        assert!(tri.iter().all(|v| p.eval(*v) < 0.0) && crossing.v.iter().all(|v| p.eval(*v) > 0.0));
        // A light surrounding the receivers (its centre among them): no plane has it above.
        let around = Polygon::from_slice(&[DVec3::new(-5.0, 0.05, -5.0), DVec3::new(5.0, 0.05, -5.0), DVec3::new(5.0, 0.05, 5.0), DVec3::new(-5.0, 0.05, 5.0)]);
        assert!(separating_plane([(&n, &tri)].into_iter(), &around).is_none());
    }
}
