//! A convex planar polygon restricted to a ball (the part of a visible occluder fragment within
//! the ambient-occlusion distance δ of the shaded point).
//!
//! The ball cuts the polygon's plane in a disc; the result is bounded by pieces of the polygon's
//! edges and arcs of the disc's circle. Arcs are replaced by chords of at most [`ARC_STEP`]
//! radians (as seen from the disc's centre), their inner vertices pushed out so that each arc's
//! fan keeps the exact area of its sector (the radial error is below `ARC_STEP² / 12` of the
//! radius, 3e-5): Lambert's formula then integrates the result exactly.

use crate::polygon::Polygon;
use glam::{DVec2, DVec3};
use smallvec::SmallVec;
use std::f64::consts::TAU;

/// Largest angle, seen from the disc's centre, between consecutive vertices on an arc.
pub const ARC_STEP: f64 = 0.02;
/// Chords shorter than this fraction of the disc's radius, and arcs within it of a full turn,
/// are rounding artefacts at a vertex on the circle (see the edge loop).
const PASS_REL: f64 = 1e-6;

/// The part of `poly` (convex, planar) within distance `radius` of `center`. `None` when it is
/// empty or degenerate.
pub fn clip_to_ball(poly: &Polygon, center: DVec3, radius: f64) -> Option<Polygon> {
    let k = poly.v.len();
    if k < 3 || !(radius > 0.0) {
        return None;
    }
    let r2 = radius * radius;
    if poly.v.iter().all(|p| (*p - center).length_squared() <= r2) {
        return Some(poly.clone());
    }
    let n = poly.area_vector().normalize_or_zero();
    if n == DVec3::ZERO {
        return None;
    }
    let h = n.dot(center - poly.v[0]);
    let rd2 = r2 - h * h;
    if !(rd2 > 0.0) {
        return None;
    }
    let rd = rd2.sqrt();
    let c0 = center - n * h;
    // A right-handed frame (u, w, n): the polygon winds counter-clockwise in (u, w).
    let u = n.any_orthonormal_vector();
    let w = n.cross(u);
    let to2 = |p: DVec3| DVec2::new((p - c0).dot(u), (p - c0).dot(w));
    let to3 = |q: DVec2| c0 + u * q.x + w * q.y;
    let p2: SmallVec<[DVec2; 8]> = poly.v.iter().map(|p| to2(*p)).collect();

    // Vertices kept are the polygon's own, and a crossing is computed in 3D from the edge's
    // ends in a canonical order: a polygon sharing an edge with another (a mesh's neighbours)
    // gets the same vertices on it bit for bit, so that unions of such parts can cancel the
    // shared pieces exactly (`render::ao_direct`).
    let mut out: SmallVec<[DVec3; 16]> = SmallVec::new();
    // Angle where the boundary last left the disc (an arc starts there), and where it first
    // entered it (the closing arc ends there).
    let mut exit: Option<f64> = None;
    let mut first_entry: Option<(usize, f64)> = None;
    let arc = |out: &mut SmallVec<[DVec3; 16]>, from: f64, to: f64| {
        let span = (to - from).rem_euclid(TAU);
        let steps = (span / ARC_STEP).ceil() as usize;
        // An entry at the point of the last exit (a vertex on the circle) makes no arc, even
        // when rounding puts its angle just before the exit's (a span just under a full turn:
        // a polygon that touches the circle from inside crosses it nowhere and is handled as
        // a disc inside it).
        if steps < 2 || span > TAU - PASS_REL {
            return;
        }
        // Intermediate vertices on the circle of radius ρ ≥ rd chosen so that the fan from the
        // disc's centre has the sector's area: ½ sin Δ (2 rd ρ + (N − 2) ρ²) = ½ rd² N Δ.
        let (n, d) = (steps as f64, span / steps as f64);
        let sd = d.sin();
        let rho = if steps == 2 {
            rd * d / sd
        } else {
            rd * (-sd + (sd * sd + (n - 2.0) * sd * n * d).sqrt()) / ((n - 2.0) * sd)
        };
        for s in 1..steps {
            let a = from + d * s as f64;
            out.push(to3(DVec2::new(a.cos(), a.sin()) * rho));
        }
    };
    let angle = |p: DVec3| {
        let q = to2(p);
        q.y.atan2(q.x)
    };
    let mut crossings = 0;
    // Each vertex is inside or outside by one test, and every change along an edge makes one
    // crossing (its root clamped to the edge): a vertex on the circle, which rounding may put
    // on either side, can then neither lose nor duplicate a crossing (found by fuzzing: such a
    // vertex used to drop the entry and with it part of the polygon).
    let inside: SmallVec<[bool; 8]> = poly.v.iter().map(|p| (*p - center).length_squared() <= r2).collect();
    for i in 0..k {
        let (a, b) = (poly.v[i], poly.v[(i + 1) % k]);
        let (ia, ib) = (inside[i], inside[(i + 1) % k]);
        if ia {
            out.push(a);
        }
        if ia && ib {
            continue;
        }
        // The edge from its canonical start (the smaller of its ends, coordinates compared in
        // order) to its other end.
        let flip = (b.x, b.y, b.z) < (a.x, a.y, a.z);
        let (s0, s1) = if flip { (b, a) } else { (a, b) };
        let e = s1 - s0;
        let qa = e.length_squared();
        if qa == 0.0 {
            continue;
        }
        let qb = (s0 - center).dot(e);
        let qc = (s0 - center).length_squared() - r2;
        let disc = qb * qb - qa * qc;
        if !ia && !ib && !(disc > 0.0) {
            continue;
        }
        let sq = disc.max(0.0).sqrt();
        let (c1, c2) = ((-qb - sq) / qa, (-qb + sq) / qa);
        // Both ends outside: the edge passes through the disc where its chord [r1, r2] overlaps
        // the edge by more than a sliver. Not "both roots on the edge": an end on the circle
        // (classed outside by rounding) puts a root at 0 or 1 on either side, and an edge
        // entering the disc and leaving it exactly at such an end would lose its chord (found
        // by fuzzing). The sliver bound (PASS_REL of the radius) is above the √ε chord that
        // rounding makes where an edge touches the circle at an end, and the circular segment
        // it can drop is of area ~ PASS_REL³ r².
        if !ia && !ib && !((c2.min(1.0) - c1.max(0.0)) * qa.sqrt() > PASS_REL * rd) {
            continue;
        }
        let at = |t: f64| s0 + e * t.clamp(0.0, 1.0);
        // Entry and exit along a → b: the canonical edge's first and second root, swapped when
        // it runs the other way.
        let (entry, leave) = if flip { (at(c2), at(c1)) } else { (at(c1), at(c2)) };
        if !ia {
            let ang = angle(entry);
            match exit.take() {
                Some(from) => arc(&mut out, from, ang),
                None => {
                    if first_entry.is_none() {
                        first_entry = Some((out.len(), ang));
                    }
                }
            }
            out.push(entry);
            crossings += 1;
        }
        if !ib {
            out.push(leave);
            exit = Some(angle(leave));
            crossings += 1;
        }
    }
    if crossings == 0 {
        if !out.is_empty() {
            // Every vertex inside (handled above up to rounding): keep the polygon.
            return Some(poly.clone());
        }
        // No boundary crossing and no vertex inside: the disc is inside the polygon or apart.
        let inside = (0..k).all(|i| {
            let a = p2[i];
            let b = p2[(i + 1) % k];
            (b - a).perp_dot(-a) >= 0.0
        });
        if !inside {
            return None;
        }
        let steps = (TAU / ARC_STEP).ceil() as usize;
        let d = TAU / steps as f64;
        // Area-preserving radius of the regular polygon: ½ N sin Δ ρ² = π rd².
        let rho = rd * (d / d.sin()).sqrt();
        let v = (0..steps).map(|s| {
            let a = d * s as f64;
            to3(DVec2::new(a.cos(), a.sin()) * rho)
        });
        return Some(Polygon { v: v.collect() });
    }
    if let (Some(from), Some((at, to))) = (exit, first_entry) {
        // The arc from the last exit to the first entry closes the boundary before `at`.
        let mut tail: SmallVec<[DVec3; 16]> = SmallVec::new();
        arc(&mut tail, from, to);
        out.insert_many(at, tail);
    }
    if out.len() < 3 {
        return None;
    }
    Some(Polygon { v: out.into_iter().collect() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn square(h: f64, s: f64) -> Polygon {
        Polygon::from_slice(&[
            DVec3::new(-s, -s, h),
            DVec3::new(s, -s, h),
            DVec3::new(s, s, h),
            DVec3::new(-s, s, h),
        ])
    }

    /// A vertex on the circle (rounding puts it on either side): the area is continuous with
    /// the same polygon nudged in and out (regression of a fuzzing find).
    #[test]
    fn vertex_on_the_circle() {
        let mut worst: f64 = 0.0;
        for k in 0..2000 {
            let a = k as f64 * 0.0123;
            let (c, s) = (a.cos(), a.sin());
            let on = DVec3::new(c, s, 0.0);
            let tri = |v0: DVec3| {
                let t = DVec3::new(-s, c, 0.0);
                Polygon::from_slice(&[v0, v0 * 0.3 + t * 0.4, v0 * 0.2 - t * 0.5])
            };
            let area = |p: Polygon| clip_to_ball(&p, DVec3::ZERO, 1.0).map_or(0.0, |q| q.area());
            let (a0, a_in, a_out) = (area(tri(on)), area(tri(on * (1.0 - 1e-12))), area(tri(on * (1.0 + 1e-12))));
            worst = worst.max((a0 - a_in).abs()).max((a0 - a_out).abs());
        }
        assert!(worst < 1e-9, "area jumps by {worst} at a vertex on the circle");
    }

    /// The case fuzzing found: a fragment of rays around the pole of the hemisphere, projected
    /// onto an occluder whose vertex lies exactly at distance δ along the pole.
    #[test]
    fn projected_fragment_with_a_vertex_on_the_sphere() {
        let n = DVec3::new(-0.19717428374801918, -0.3297012613491469, 0.9232656064715273);
        let d = 3.297012613491469;
        let frag = [
            DVec3::new(0.0, 10.0, 0.0),
            DVec3::new(0.0, 7.9475055485863155, -2.0524944514136845),
            DVec3::new(-0.24393607108005938, 7.515656551188384, -2.2404073777315574),
            DVec3::new(-1.7108305224727753, 7.9238013993644065, -0.36536807816281813),
        ];
        let q = Polygon { v: frag.iter().map(|p| *p * (-d / n.dot(*p))).collect() };
        let got = clip_to_ball(&q, DVec3::ZERO, 10.0).map_or(0.0, |c| c.area());
        let shrunk = Polygon { v: q.v.iter().map(|p| *p * (1.0 - 1e-9)).collect() };
        let want = clip_to_ball(&shrunk, DVec3::ZERO, 10.0).map_or(0.0, |c| c.area());
        assert!((got - want).abs() <= 1e-6 * want, "{got} vs {want}");
    }

    /// Area of `poly ∩ ball(0, r)` (`poly` convex, planar) by a midpoint grid over the disc
    /// in the polygon's plane, independent of the clipper: `m × m` cells.
    fn grid_area(poly: &Polygon, r: f64, m: usize) -> f64 {
        let n = poly.area_vector().normalize();
        let h = n.dot(poly.v[0]);
        let rd = (r * r - h * h).sqrt();
        let c0 = n * h;
        let u = n.any_orthonormal_vector();
        let w = n.cross(u);
        let k = poly.v.len();
        let cell = 2.0 * rd / m as f64;
        let mut count = 0usize;
        for i in 0..m {
            for j in 0..m {
                let (a, b) = (-rd + (i as f64 + 0.5) * cell, -rd + (j as f64 + 0.5) * cell);
                if a * a + b * b > rd * rd {
                    continue;
                }
                let p = c0 + u * a + w * b;
                count += (0..k).all(|e| (poly.v[(e + 1) % k] - poly.v[e]).cross(p - poly.v[e]).dot(n) >= 0.0) as usize;
            }
        }
        count as f64 * cell * cell
    }

    /// An edge that enters the disc and leaves it exactly at its end, a vertex on the circle
    /// classed outside by rounding (fuzzing: two visibility trees disagreed on the AO below an
    /// occluder vertex at distance δ straight above the point). The old clipper dropped the
    /// edge's chord and followed the arc to that vertex instead (area 82.4 for 64.5).
    #[test]
    fn edge_leaving_the_disc_at_a_vertex_on_the_circle() {
        let tri = |bx: f64| Polygon::from_slice(&[DVec3::new(-5.896447551450219e-16, 0.0, 4.814814814814815), DVec3::new(bx, 0.0, 4.814814814814815), DVec3::new(0.0, 10.0, 0.0)]);
        for bx in [12.759259259259256, 12.759259259259261] {
            let want = grid_area(&tri(bx), 10.0, 1500);
            let got = clip_to_ball(&tri(bx), DVec3::ZERO, 10.0).map_or(0.0, |c| c.area());
            assert!((got - want).abs() < 2e-3 * want, "{bx}: {got} vs grid {want}");
        }
        // The same with the edge tangent to the circle at that vertex (the second occluder of
        // the case: its edge along y = 10 touches the sphere only there).
        let quad = Polygon::from_slice(&[
            DVec3::new(-24.180424528301874, 0.0, 18.685141509433958),
            DVec3::new(-12.321428571428571, 0.0, 15.892857142857144),
            DVec3::new(0.0, 10.000000000000002, 0.0),
            DVec3::new(-27.670990566037734, 10.000000000000002, 6.515330188679243),
        ]);
        let want = grid_area(&quad, 10.0, 1500);
        let got = clip_to_ball(&quad, DVec3::ZERO, 10.0).map_or(0.0, |c| c.area());
        assert!(want > 1.0 && (got - want).abs() < 2e-3 * want, "{got} vs grid {want}");
    }

    /// Triangles with one vertex on the circle (up to rounding), the others inside, outside or
    /// on it, at random: the area is the same with that vertex nudged in or out by 1e-12 of
    /// the radius, and agrees with the grid.
    #[test]
    fn random_triangles_with_a_vertex_on_the_circle() {
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut worst: f64 = 0.0;
        for case in 0..400 {
            let a = rng.next_f64() * TAU;
            let on = DVec3::new(a.cos(), a.sin(), 0.0) * 3.0;
            let mut pick = || {
                let (r, t) = (3.0 * (0.2 + 1.6 * rng.next_f64()), rng.next_f64() * TAU);
                DVec3::new(r * t.cos(), r * t.sin(), 0.0)
            };
            let (b, c) = (pick(), pick());
            let tri = |v: DVec3| Polygon::from_slice(&[v, b, c]);
            let area = |p: Polygon| clip_to_ball(&p, DVec3::ZERO, 3.0).map_or(0.0, |q| q.area());
            let a0 = area(tri(on));
            let (a_in, a_out) = (area(tri(on * (1.0 - 1e-12))), area(tri(on * (1.0 + 1e-12))));
            worst = worst.max((a0 - a_in).abs()).max((a0 - a_out).abs());
            if case % 20 == 0 {
                let g = grid_area(&tri(on), 3.0, 600);
                assert!((a0 - g).abs() < 0.02 + 2e-3 * g, "case {case}: {a0} vs grid {g}");
            }
        }
        assert!(worst < 1e-9, "area jumps by {worst} at a vertex on the circle");
    }

    #[test]
    fn disc_inside_square() {
        let c = clip_to_ball(&square(0.6, 10.0), DVec3::ZERO, 1.0).unwrap();
        let want = PI * (1.0 - 0.36);
        assert!((c.area() - want).abs() < 1e-7 * want, "{} vs {want}", c.area());
    }

    #[test]
    fn half_disc_and_corner() {
        // The half plane x > 0 of the plane z = 0 against the unit ball: half the disc.
        let p = Polygon::from_slice(&[
            DVec3::new(0.0, -5.0, 0.0),
            DVec3::new(5.0, -5.0, 0.0),
            DVec3::new(5.0, 5.0, 0.0),
            DVec3::new(0.0, 5.0, 0.0),
        ]);
        let c = clip_to_ball(&p, DVec3::ZERO, 1.0).unwrap();
        assert!((c.area() - PI / 2.0).abs() < 1e-7, "{}", c.area());
        // A quarter: the quadrant x, y > 0, wound clockwise this time.
        let q = Polygon::from_slice(&[
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.0, 3.0, 0.0),
            DVec3::new(3.0, 3.0, 0.0),
            DVec3::new(3.0, 0.0, 0.0),
        ]);
        let c = clip_to_ball(&q, DVec3::ZERO, 1.0).unwrap();
        assert!((c.area() - PI / 4.0).abs() < 1e-7, "{}", c.area());
    }

    #[test]
    fn polygon_inside_and_outside() {
        let s = square(0.0, 0.3);
        assert_eq!(clip_to_ball(&s, DVec3::ZERO, 1.0).unwrap(), s);
        assert!(clip_to_ball(&square(2.0, 10.0), DVec3::ZERO, 1.0).is_none());
        let far = Polygon::from_slice(&[DVec3::new(3.0, 0.0, 0.0), DVec3::new(4.0, 0.0, 0.0), DVec3::new(3.0, 1.0, 0.0)]);
        assert!(clip_to_ball(&far, DVec3::ZERO, 1.0).is_none());
    }

    #[test]
    fn strip_through_disc() {
        // |y| < 0.5 across the unit disc: two boundary arcs, area 2·(asin(.5) + .5·cos(asin .5)).
        let p = Polygon::from_slice(&[
            DVec3::new(-3.0, -0.5, 0.0),
            DVec3::new(3.0, -0.5, 0.0),
            DVec3::new(3.0, 0.5, 0.0),
            DVec3::new(-3.0, 0.5, 0.0),
        ]);
        let c = clip_to_ball(&p, DVec3::ZERO, 1.0).unwrap();
        let a = 0.5f64.asin();
        let want = 2.0 * (a + 0.5 * a.cos());
        assert!((c.area() - want).abs() < 1e-7 * want, "{} vs {want}", c.area());
    }
}
