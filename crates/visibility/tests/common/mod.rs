//! Brute-force references shared by the visibility tests (independent of the trees: ray
//! casting against the triangles).

use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;
use std::f64::consts::TAU;

/// Nearest hit of the ray `x + t d`, t > 0.
pub fn first_hit(tris: &[[DVec3; 3]], x: DVec3, d: DVec3) -> f64 {
    let mut best = f64::INFINITY;
    for t in tris {
        let e1 = t[1] - t[0];
        let e2 = t[2] - t[0];
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-14 {
            continue;
        }
        let s = x - t[0];
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let tt = e2.dot(q) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && tt > 1e-9 && tt < best {
            best = tt;
        }
    }
    best
}

/// Stratified cosine-weighted Monte Carlo AO at `x` (normal +y) within `delta`.
pub fn monte_carlo(tris: &[[DVec3; 3]], x: DVec3, delta: f64, falloff: bool, n: usize, rng: &mut SplitMix64) -> f64 {
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            let u = (i as f64 + rng.next_f64()) / n as f64;
            let v = (j as f64 + rng.next_f64()) / n as f64;
            let r = u.sqrt();
            let phi = TAU * v;
            let d = DVec3::new(r * phi.cos(), (1.0 - u).max(0.0).sqrt(), r * phi.sin());
            let t = first_hit(tris, x, d);
            if t <= delta {
                sum += if falloff { 1.0 - (t / delta).sqrt() } else { 1.0 };
            }
        }
    }
    sum / (n * n) as f64
}
