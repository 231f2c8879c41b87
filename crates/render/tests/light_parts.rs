//! Light splitting for a single point whose shaft is huge stops where the halves' shafts keep
//! nearly every candidate: occluders right above the point lie in the shaft of every part of
//! the light, and halving on made thousands of trees as large as the first (8 points of the
//! Conference floor under its chairs took 18,311 trees and 9 minutes). The value stays exact.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::lambert::irradiance_factor;
use linespace_geom::polygon::Polygon;
use linespace_geom::DVec3;
use linespace_render::{shade, Occluders, Query, ShadeOptions};
use linespace_scene::Scene;

mod common;

/// A floor (triangle 0), a 1 × 1 light at y = 1 over the origin, and `n` slats (two triangles
/// each) of width `w` spanning x ∈ [−1, 1], slat `k` at height and centre z `at(k)`.
fn slats(n: usize, w: f64, at: impl Fn(usize) -> (f64, f64)) -> Scene {
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 0.0)]];
    for k in 0..n {
        let (h, z) = at(k);
        let (a, b, c, d) = (DVec3::new(-1.0, h, z - w / 2.0), DVec3::new(1.0, h, z - w / 2.0), DVec3::new(1.0, h, z + w / 2.0), DVec3::new(-1.0, h, z + w / 2.0));
        tris.push([a, b, c]);
        tris.push([a, c, d]);
    }
    common::under_unit_light(&tris)
}

#[test]
fn occluders_above_the_point_do_not_split_the_light_into_thousands() {
    // A floor, and 2,100 thin slats (two triangles each) stacked right above the origin, each
    // spanning far past the light's extent as seen from there: every part of the light has
    // them all in its shaft. Seen from the origin they project to nested stripes |z| ≤ w/2h on
    // the light's plane (y = 1), the widest that of the lowest slat.
    let (w, h0) = (1e-4, 0.01);
    let scene = slats(2100, w, |k| (h0 + k as f64 * 2e-6, 0.0));
    let bvh = SceneBvh::build(&scene.triangles());
    let q = [Query { triangle: 0, position: DVec3::ZERO, normal: DVec3::Y }];
    // The light minus the lowest slat's stripe, by Lambert's formula on the two rectangles.
    let s = w / 2.0 / h0;
    let rect = |z0: f64, z1: f64| Polygon::from_slice(&[DVec3::new(-0.5, 1.0, z0), DVec3::new(0.5, 1.0, z0), DVec3::new(0.5, 1.0, z1), DVec3::new(-0.5, 1.0, z1)]);
    let expected = irradiance_factor(&rect(-0.5, -s), DVec3::ZERO, DVec3::Y) + irradiance_factor(&rect(s, 0.5), DVec3::ZERO, DVec3::Y);
    for occluders in [Occluders::Triangles, Occluders::Auto] {
        // Trees (a tile of one point is otherwise answered without one).
        let opts = ShadeOptions { occluders, direct_points: 0, ..Default::default() };
        let (v, stats) = shade(&scene, &bvh, &q, &opts);
        // 4,200 candidate triangles (the slats merged in pairs by the triangle trees): more
        // than LIGHT_SPLIT_FACTOR times the tiling threshold, so the light is split once.
        assert!(stats.occluders_max >= 2100, "{} occluders", stats.occluders_max);
        assert!(stats.trees <= 4, "{occluders:?}: {} trees for one point", stats.trees);
        assert!((v[0] as f64 - expected).abs() <= 2e-6 * expected, "{occluders:?}: {} against {expected}", v[0]);
    }
    // Without a tree (the default for a single point): the same value, from as few parts.
    let (v, stats) = shade(&scene, &bvh, &q, &ShadeOptions::default());
    assert!(stats.trees == 0 && stats.direct_points >= 1 && stats.direct_tiles <= 4, "{} trees, {} direct tiles", stats.trees, stats.direct_tiles);
    assert!((v[0] as f64 - expected).abs() <= 2e-6 * expected, "direct: {} against {expected}", v[0]);
}

#[test]
fn a_few_points_under_a_huge_shaft_are_answered_without_a_tree() {
    // 4,700 thin slats (9,400 triangles, more than DIRECT_HUGE_FACTOR times the tiling
    // threshold) stacked over a patch of 20 floor points, each slat spanning the light as seen
    // from there: one tile of 20 points (halving it keeps every candidate), past 8 points but
    // within DIRECT_HUGE_POINTS, so it is answered directly; the same values as its tree.
    let scene = slats(4700, 2e-4, |k| (0.01 + k as f64 * 1e-6, 1e-3 * ((k % 7) as f64 - 3.0)));
    let bvh = SceneBvh::build(&scene.triangles());
    let q: Vec<Query> = (0..20).map(|i| Query { triangle: 0, position: DVec3::new(1e-3 * (i % 5) as f64, 0.0, 1e-3 * (i / 5) as f64), normal: DVec3::Y }).collect();
    let (direct, ds) = shade(&scene, &bvh, &q, &ShadeOptions::default());
    let (tree, ts) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: 0, ..Default::default() });
    assert!(ds.trees == 0 && ds.direct_points == 20 && ds.direct_tiles == 1, "{} trees, {} direct points in {} tiles", ds.trees, ds.direct_points, ds.direct_tiles);
    assert!(ts.trees >= 1 && ts.direct_points == 0);
    let e0 = irradiance_factor(&scene.lights[0].polygon, DVec3::ZERO, DVec3::Y);
    let mut partial = 0;
    for (k, (a, b)) in direct.iter().zip(&tree).enumerate() {
        assert!((*a as f64 - *b as f64).abs() <= 1e-6 * e0, "point {k}: direct {a}, tree {b}");
        partial += (*b as f64 > 0.05 * e0 && (*b as f64) < 0.95 * e0) as usize;
    }
    assert!(partial >= 10, "the slats must shade most points in part ({partial} of 20)");
}
