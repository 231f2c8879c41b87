//! Lambert's closed form for the irradiance from a uniform polygonal emitter (Lambert 1760,
//! Nishita & Nakamae 1985; thesis Eq. 3.12): for a polygon seen from `x` with vertices `p_i`,
//! `∫ cos θ dω = ½ |Σ_i Θ_i n · Γ_i|`, where `Θ_i` is the angle between `p_i − x` and
//! `p_{i+1} − x` and `Γ_i` the unit normal of the plane through `x`, `p_i`, `p_{i+1}`.
//!
//! The polygon must lie entirely on the upper side of the plane through `x` with normal `n`
//! (callers clip it first). Each term is written as `(u_i × u_{i+1}) · Θ_i / |u_i × u_{i+1}|`
//! with unit vectors `u_i`, `Θ_i = atan2(|u_i × u_{i+1}|, u_i · u_{i+1})`, and the ratio taken
//! by its series when the edge subtends a tiny angle, so short edges and distant lights lose
//! no precision and never divide by zero.

use crate::polygon::Polygon;
use glam::DVec3;

/// `∫_polygon cos θ dω` seen from `x` with unit normal `n` (π for a polygon covering the whole
/// upper hemisphere). Multiply by the radiance to get irradiance.
pub fn irradiance_factor(poly: &Polygon, x: DVec3, n: DVec3) -> f64 {
    let k = poly.v.len();
    if k < 3 {
        return 0.0;
    }
    let mut sum = DVec3::ZERO;
    let mut prev = unit(poly.v[k - 1] - x);
    for i in 0..k {
        let cur = unit(poly.v[i] - x);
        sum += edge_term(prev, cur);
        prev = cur;
    }
    0.5 * n.dot(sum).abs()
}

/// The solid angle of a convex polygon seen from `x` (not in its plane): its fan's triangles
/// by the formula of Van Oosterom and Strackee (1983),
/// `tan(Ω/2) = a·(b×c) / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|)`, summed with their signs.
/// `2π` for a polygon covering a whole hemisphere of directions.
pub fn solid_angle(poly: &Polygon, x: DVec3) -> f64 {
    let k = poly.v.len();
    if k < 3 {
        return 0.0;
    }
    let a = poly.v[0] - x;
    let la = a.length();
    let mut sum = 0.0;
    for i in 1..k - 1 {
        let (b, c) = (poly.v[i] - x, poly.v[i + 1] - x);
        let (lb, lc) = (b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
        sum += 2.0 * num.atan2(den);
    }
    sum.abs()
}

/// The vector `Θ Γ` for the edge from unit direction `a` to unit direction `b`.
#[inline]
pub fn edge_term(a: DVec3, b: DVec3) -> DVec3 {
    let c = a.cross(b);
    let s = c.length();
    let d = a.dot(b);
    // Θ / |a × b| = atan(t) / s with t = s / d: its series (1 − t²/3) / d once the angle is
    // below 1e-4 rad (the next term, t⁴/5, below 1e-17; the series also holds for directions
    // not quite unit).
    let ratio = if s < 1e-4 && d > 0.0 {
        let t = s / d;
        (1.0 - t * t / 3.0) / d
    } else {
        s.atan2(d) / s.max(f64::MIN_POSITIVE)
    };
    c * ratio
}

#[inline]
fn unit(v: DVec3) -> DVec3 {
    let l = v.length();
    if l > 0.0 {
        v / l
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn edge_term_of_small_angles_matches_the_arc_tangent() {
        // Below 1e-4 rad the series answers; atan2 is accurate there too (no cancellation),
        // so the two must agree to rounding. (The series had been (1 + s²/6) / d, off by s²/2
        // relative: 5e-9 at 1e-4 rad.)
        let a = DVec3::new(0.3, -0.4, 0.5).normalize();
        let p = a.any_orthonormal_vector();
        for theta in [9.9e-5f64, 5e-5, 1e-5, 1e-7, 1e-10] {
            let b = (a * theta.cos() + p * theta.sin()).normalize();
            let c = a.cross(b);
            let want = c * (c.length().atan2(a.dot(b)) / c.length());
            let got = edge_term(a, b);
            assert!((got - want).length() <= 1e-15 * want.length(), "θ {theta}: {got} vs {want}");
        }
    }

    #[test]
    fn solid_angle_of_a_square_and_a_hemisphere() {
        // The unit square seen from (0.5, 0.5, h): 4 atan(1 / (2h √(2 + 4h²)))·... checked at h →
        // 0 (a whole hemisphere, 2π) and against a cube face from its centre (4π / 6).
        let sq = |z: f64, s: f64| Polygon::from_slice(&[DVec3::new(-s, -s, z), DVec3::new(s, -s, z), DVec3::new(s, s, z), DVec3::new(-s, s, z)]);
        assert!((solid_angle(&sq(1.0, 1.0), DVec3::ZERO) - 4.0 * std::f64::consts::PI / 6.0).abs() < 1e-12);
        assert!((solid_angle(&sq(1e-9, 1.0), DVec3::ZERO) - 2.0 * std::f64::consts::PI).abs() < 1e-6);
        assert!((solid_angle(&sq(-1.0, 1.0), DVec3::ZERO) - 4.0 * std::f64::consts::PI / 6.0).abs() < 1e-12);
    }

    #[test]
    fn huge_polygon_covers_hemisphere() {
        let r = 1e6;
        let p = Polygon::from_slice(&[
            DVec3::new(-r, 1.0, -r),
            DVec3::new(-r, 1.0, r),
            DVec3::new(r, 1.0, r),
            DVec3::new(r, 1.0, -r),
        ]);
        let e = irradiance_factor(&p, DVec3::ZERO, DVec3::Y);
        assert!((e - PI).abs() < 1e-5);
    }

    #[test]
    fn tiny_polygon_is_point_source_limit() {
        // A polygon of area A at distance h straight above: factor ≈ A / h².
        let (a, h) = (1e-4, 2.0);
        let p = Polygon::from_slice(&[
            DVec3::new(0.0, h, 0.0),
            DVec3::new(a, h, 0.0),
            DVec3::new(a, h, a),
            DVec3::new(0.0, h, a),
        ]);
        let e = irradiance_factor(&p, DVec3::ZERO, DVec3::Y);
        assert!((e - a * a / (h * h)).abs() < 1e-6 * a * a / (h * h));
    }

    #[test]
    fn split_polygon_adds_up() {
        let p = Polygon::from_slice(&[
            DVec3::new(-1.0, 1.0, -0.5),
            DVec3::new(-0.2, 1.5, 0.7),
            DVec3::new(1.3, 1.2, 0.4),
            DVec3::new(0.9, 0.8, -0.9),
        ]);
        let x = DVec3::new(0.1, 0.0, 0.2);
        let (_, parts) = p.split_affine(DVec3::new(1.0, 0.3, 0.2), 0.2, 1e-14);
        let (a, b) = parts.unwrap();
        let whole = irradiance_factor(&p, x, DVec3::Y);
        let sum = irradiance_factor(&a, x, DVec3::Y) + irradiance_factor(&b, x, DVec3::Y);
        assert!((whole - sum).abs() < 1e-12);
    }
}
