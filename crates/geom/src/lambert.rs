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

/// The vector `Θ Γ` for the edge from unit direction `a` to unit direction `b`.
#[inline]
pub fn edge_term(a: DVec3, b: DVec3) -> DVec3 {
    let c = a.cross(b);
    let s = c.length();
    let d = a.dot(b);
    // Θ / sin Θ: its series 1 + Θ²/6 once the angle is below 1e-4 rad (error < 1e-17).
    let ratio = if s < 1e-4 && d > 0.0 { (1.0 + s * s / 6.0) / d.max(f64::MIN_POSITIVE) } else { s.atan2(d) / s.max(f64::MIN_POSITIVE) };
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
