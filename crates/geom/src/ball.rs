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

    let mut out: SmallVec<[DVec2; 16]> = SmallVec::new();
    // Angle where the boundary last left the disc (an arc starts there), and where it first
    // entered it (the closing arc ends there).
    let mut exit: Option<f64> = None;
    let mut first_entry: Option<(usize, f64)> = None;
    let arc = |out: &mut SmallVec<[DVec2; 16]>, from: f64, to: f64| {
        let span = (to - from).rem_euclid(TAU);
        let steps = (span / ARC_STEP).ceil() as usize;
        if steps < 2 {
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
            out.push(DVec2::new(a.cos(), a.sin()) * rho);
        }
    };
    let mut crossings = 0;
    // Each vertex is inside or outside by one test, and every change along an edge makes one
    // crossing (its root clamped to the edge): a vertex on the circle, which rounding may put
    // on either side, can then neither lose nor duplicate a crossing (found by fuzzing: such a
    // vertex used to drop the entry and with it part of the polygon).
    let inside: SmallVec<[bool; 8]> = p2.iter().map(|a| a.length_squared() <= rd2).collect();
    for i in 0..k {
        let (a, b) = (p2[i], p2[(i + 1) % k]);
        let (ia, ib) = (inside[i], inside[(i + 1) % k]);
        if ia {
            out.push(a);
        }
        if ia && ib {
            continue;
        }
        let e = b - a;
        let qa = e.length_squared();
        if qa == 0.0 {
            continue;
        }
        let qb = a.dot(e);
        let qc = a.length_squared() - rd2;
        let disc = qb * qb - qa * qc;
        if !ia && !ib && !(disc > 0.0) {
            continue;
        }
        let sq = disc.max(0.0).sqrt();
        let (r1, r2) = ((-qb - sq) / qa, (-qb + sq) / qa);
        // Both ends outside: the edge passes through the disc only when both roots lie on it.
        if !ia && !ib && !(r1 > 0.0 && r2 < 1.0) {
            continue;
        }
        if !ia {
            let p = a + e * r1.clamp(0.0, 1.0);
            let ang = p.y.atan2(p.x);
            match exit.take() {
                Some(from) => arc(&mut out, from, ang),
                None => {
                    if first_entry.is_none() {
                        first_entry = Some((out.len(), ang));
                    }
                }
            }
            out.push(p);
            crossings += 1;
        }
        if !ib {
            let p = a + e * r2.clamp(0.0, 1.0);
            out.push(p);
            exit = Some(p.y.atan2(p.x));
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
        let mut tail: SmallVec<[DVec2; 16]> = SmallVec::new();
        arc(&mut tail, from, to);
        out.insert_many(at, tail);
    }
    if out.len() < 3 {
        return None;
    }
    Some(Polygon { v: out.into_iter().map(to3).collect() })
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
