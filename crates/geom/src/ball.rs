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
    for i in 0..k {
        let a = p2[i];
        let b = p2[(i + 1) % k];
        let inside_a = a.length_squared() <= rd2;
        if inside_a {
            out.push(a);
        }
        let e = b - a;
        let qa = e.length_squared();
        if qa == 0.0 {
            continue;
        }
        let qb = a.dot(e);
        let qc = a.length_squared() - rd2;
        let disc = qb * qb - qa * qc;
        if disc <= 0.0 {
            continue;
        }
        let sq = disc.sqrt();
        let t1 = (-qb - sq) / qa;
        let t2 = (-qb + sq) / qa;
        // Entry at t1 (from outside), exit at t2, each when inside the edge.
        if !inside_a && t1 > 0.0 && t1 < 1.0 {
            let p = a + e * t1;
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
        if t2 > 0.0 && t2 < 1.0 && (inside_a || t1 > 0.0) {
            let p = a + e * t2;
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
