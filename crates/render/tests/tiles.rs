//! Receiver tiling keeps AO tiles no wider than their limit, even when points are duplicated at
//! the split's median (they used to stop the split: a tile 9 δ wide, whose tree then answered
//! 0.1533 at a wall's foot where the point alone gives 0.1565).

use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::ao::{ambient_occlusion, AoOptions};
use linespace_render::{Query, ShadeOptions};
use linespace_scene::mesh::Mesh;
use linespace_scene::Scene;
use linespace_visibility::ao::DepthLimit;

#[test]
fn duplicated_points_at_the_median_still_split_a_wide_tile() {
    let s = 0.009976008818817524;
    let tris = [
        [DVec3::new(-s, 0.0, -s), DVec3::new(-s, 0.0, s), DVec3::new(s, 0.0, s)],
        [DVec3::new(-0.00175, 0.0005625000000000001, -0.00084375), DVec3::new(-0.0019375, 0.00534375, 0.00165625), DVec3::new(0.001375, 0.00071875, 0.00015625)],
        [DVec3::new(-0.0009515997924763171, 0.0, -0.002298203272395634), DVec3::new(-0.0009515997924763171, 0.0005625, 0.0), DVec3::new(-0.0009515997924763171, 0.0, 0.0)],
    ];
    let positions: Vec<DVec3> = tris.iter().flatten().copied().collect();
    let triangles: Vec<[u32; 3]> = (0..3).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = Mesh { material: vec![u32::MAX; 3], positions, triangles, ..Default::default() };
    let scene = Scene::from_parts(mesh, Vec::new(), None);
    let bvh = SceneBvh::build(&scene.triangles());
    let q = |x: f64, z: f64| Query { triangle: 0, position: DVec3::new(x, 0.0, z), normal: DVec3::Y };
    // A floor corner, and twice the wall's foot vertex (where the wall touches the floor).
    let together = [q(-s, s), q(-0.0009515997924763171, 0.0), q(-0.0009515997924763171, 0.0)];
    let ao = AoOptions { delta: 0.0010546874999999999, falloff: false, rings: 1, depth: DepthLimit::Sphere, weighting: Default::default() };
    let opts = ShadeOptions::default();
    let (all, _) = ambient_occlusion(&scene, &bvh, &together, &ao, &opts);
    let (alone, _) = ambient_occlusion(&scene, &bvh, &together[1..2], &ao, &opts);
    assert!((all[1] - alone[0]).abs() < 1e-6 && (all[2] - alone[0]).abs() < 1e-6, "{all:?} against {alone:?}");
}
