//! Light splitting for a single point whose shaft is huge stops where the halves' shafts keep
//! nearly every candidate: occluders right above the point lie in the shaft of every part of
//! the light, and halving on made thousands of trees as large as the first (8 points of the
//! Conference floor under its chairs took 18,311 trees and 9 minutes). The value stays exact.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::lambert::irradiance_factor;
use linespace_geom::polygon::Polygon;
use linespace_geom::DVec3;
use linespace_render::{shade, Occluders, Query, ShadeOptions};
use linespace_scene::mesh::Mesh;
use linespace_scene::scene::Light;
use linespace_scene::Scene;

#[test]
fn occluders_above_the_point_do_not_split_the_light_into_thousands() {
    // A floor, and 2,100 thin slats (two triangles each) stacked right above the origin, each
    // spanning far past the light's extent as seen from there: every part of the light has
    // them all in its shaft. Seen from the origin they project to nested stripes |z| ≤ w/2h on
    // the light's plane (y = 1), the widest that of the lowest slat.
    let (w, h0) = (1e-4, 0.01);
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 0.0)]];
    for k in 0..2100 {
        let h = h0 + k as f64 * 2e-6;
        let (a, b, c, d) = (DVec3::new(-1.0, h, -w / 2.0), DVec3::new(1.0, h, -w / 2.0), DVec3::new(1.0, h, w / 2.0), DVec3::new(-1.0, h, w / 2.0));
        tris.push([a, b, c]);
        tris.push([a, c, d]);
    }
    let positions: Vec<DVec3> = tris.iter().flatten().copied().collect();
    let triangles: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = Mesh { material: vec![u32::MAX; tris.len()], positions, triangles, ..Default::default() };
    let light = Polygon::from_slice(&[DVec3::new(-0.5, 1.0, -0.5), DVec3::new(0.5, 1.0, -0.5), DVec3::new(0.5, 1.0, 0.5), DVec3::new(-0.5, 1.0, 0.5)]);
    let scene = Scene::from_parts(mesh, vec![Light { polygon: light, radiance: 1.0 }], None);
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
