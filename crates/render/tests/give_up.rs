//! A tile whose tree costs far more per point than the points would without one (a floor
//! under a canopy of small leaves, no two points seeing the same shadow structure) hands the
//! rest of its points to the answer without a tree (`shade::TREE_GIVE_UP_FACTOR`). Every
//! point is answered once, with the value of the tree and of the direct answer.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::lambert::irradiance_factor;
use linespace_geom::DVec3;
use linespace_render::{shade, Query, ShadeOptions};
use linespace_scene::Scene;

mod common;

/// A floor (triangle 0), a 1 × 1 light at y = 1 over the origin, and `n` leaves: small
/// triangles at random heights and tilts between them (a fixed linear congruential sequence).
fn canopy(n: usize) -> Scene {
    let mut state = 12345u64;
    let mut f = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 0.0)]];
    for _ in 0..n {
        let c = DVec3::new(f() * 1.2 - 0.6, 0.15 + 0.5 * f(), f() * 1.2 - 0.6);
        let mut r = || DVec3::new(f() - 0.5, 0.4 * (f() - 0.5), f() - 0.5) * 0.12;
        tris.push([c + r(), c + r(), c + r()]);
    }
    common::under_unit_light(&tris)
}

#[test]
fn a_tree_without_coherence_hands_its_points_over_with_the_same_values() {
    let scene = canopy(600);
    let bvh = SceneBvh::build(&scene.triangles());
    // 12 × 12 floor points, 0.02 apart: one receiver, each point under a different overlap
    // of the leaves' shadows.
    let q: Vec<Query> = (0..144).map(|i| Query { triangle: 0, position: DVec3::new(0.02 * (i % 12) as f64 - 0.11, 0.0, 0.02 * (i / 12) as f64 - 0.11), normal: DVec3::Y }).collect();
    let (given, gs) = shade(&scene, &bvh, &q, &ShadeOptions::default());
    // Trees only (direct_points 0 never gives up), and every point without a tree.
    let (tree, ts) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: 0, ..Default::default() });
    let (direct, _) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: usize::MAX, ..Default::default() });
    assert!(gs.trees_given_up >= 1 && gs.given_up_points >= 1, "{} trees given up ({} trees, {} direct points)", gs.trees_given_up, gs.trees, gs.direct_points);
    assert!(gs.given_up_points <= gs.direct_points && gs.direct_points < q.len() as u64, "{} handed over, {} direct", gs.given_up_points, gs.direct_points);
    eprintln!("{} of {} trees gave up, {} points handed over, {} direct", gs.trees_given_up, gs.trees, gs.given_up_points, gs.direct_points);
    assert!(ts.trees_given_up == 0 && ts.direct_points == 0);
    let e0 = irradiance_factor(&scene.lights[0].polygon, DVec3::ZERO, DVec3::Y);
    let mut partial = 0;
    for k in 0..q.len() {
        let (g, t, d) = (given[k] as f64, tree[k] as f64, direct[k] as f64);
        assert!(g.is_finite() && g > 0.0, "point {k}: {g}");
        assert!((g - t).abs() <= 2e-6 * e0 && (g - d).abs() <= 2e-6 * e0, "point {k}: given up {g}, tree {t}, direct {d}");
        partial += (t > 0.05 * e0 && t < 0.95 * e0) as usize;
    }
    assert!(partial >= q.len() / 2, "only {partial} points in penumbra");
}
