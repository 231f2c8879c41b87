//! Ambient occlusion by the union of what lies within δ (`ao_direct::occlusion_union`) for
//! tiles under tessellated meshes, checked against the trees on the same points: a finely
//! subdivided sphere resting on the floor, a second one interpenetrating it with a band of
//! its faces wound the other way, an unwelded copy of a cap (its seam vertices duplicated),
//! with points on the floor (under, around, next to the contact) and on the spheres at their
//! vertices, on their edges and inside their faces; both weightings.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::ao::{ambient_occlusion, AoOptions, Weighting};
use linespace_render::{DepthLimit, Query, ShadeOptions};
use linespace_scene::mesh::Mesh;
use linespace_scene::Scene;

mod common;
use common::sphere;

#[test]
fn the_union_within_delta_agrees_with_the_trees() {
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 3.0)], [DVec3::new(-3.0, 0.0, -3.0), DVec3::new(3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, -3.0)]];
    let s0 = tris.len();
    // 32,768 triangles resting on the floor (its lowest vertex on it).
    tris.extend(sphere(DVec3::new(0.0, 0.5, 0.0), 0.5, 6));
    let s1 = tris.len();
    // 2,048 more, interpenetrating the first, a band of faces wound the other way.
    for (k, mut t) in sphere(DVec3::new(0.45, 0.8, 0.3), 0.3, 4).into_iter().enumerate() {
        if k % 7 == 3 {
            t.swap(1, 2);
        }
        tris.push(t);
    }
    // Each triangle its own vertices (welded by position by the topology), but the second
    // sphere's upper cap with its positions nudged by a hair: a seam of duplicated vertices
    // that do not weld, so its edges there bound the surface.
    let positions: Vec<DVec3> = tris.iter().enumerate().flat_map(|(i, t)| t.map(|p| if i >= s1 && p.y > 0.95 { p + DVec3::splat(1e-12) } else { p })).collect();
    let triangles: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = Mesh { material: vec![u32::MAX; tris.len()], positions, triangles, ..Default::default() };
    let scene = Scene::from_parts(mesh, vec![], None);
    let bvh = SceneBvh::build(&scene.triangles());
    let mut q = Vec::new();
    // The floor: a grid around the contact, and a point next to it.
    for i in 0..10 {
        for j in 0..10 {
            let p = DVec3::new(-0.6 + 1.2 * (i as f64 + 0.41) / 10.0, 0.0, -0.6 + 1.2 * (j as f64 + 0.57) / 10.0);
            q.push(Query { triangle: if p.z > p.x { 0 } else { 1 }, position: p, normal: DVec3::Y });
        }
    }
    q.push(Query { triangle: 1, position: DVec3::new(1e-3, 0.0, 0.0), normal: DVec3::Y });
    // The spheres: at a vertex, on an edge and at the centroid of faces all around.
    let mut on = |t: usize| {
        let v = scene.triangle(t);
        let n = (v[1] - v[0]).cross(v[2] - v[0]);
        for p in [v[0], 0.5 * (v[0] + v[1]), (v[0] + v[1] + v[2]) / 3.0] {
            q.push(Query { triangle: t as u32, position: p, normal: n });
        }
    };
    for k in (0..s1 - s0).step_by(839) {
        on(s0 + k);
    }
    for k in (0..tris.len() - s1).step_by(97) {
        on(s1 + k);
    }
    for weighting in [Weighting::Cosine, Weighting::Uniform] {
        // δ a quarter of the sphere: tiles next to it hold past 1,024 candidates.
        let ao = AoOptions { delta: 0.25, falloff: false, rings: 1, depth: DepthLimit::Sphere, weighting };
        let (a, sa) = ambient_occlusion(&scene, &bvh, &q, &ao, &ShadeOptions::default());
        let (b, sb) = ambient_occlusion(&scene, &bvh, &q, &ao, &ShadeOptions { direct_points: 0, ..Default::default() });
        // The points of tiles next to the spheres by the union (51 of 287 when written: the
        // floor's tiles are wider and see fewer of the faces), none with the union off.
        assert!(sa.direct_union_points >= 40, "{} of {} by the union", sa.direct_union_points, q.len());
        assert!(sb.direct_union_points == 0 && sb.trees > 0);
        let (mut open, mut shut) = (0, 0);
        for k in 0..q.len() {
            assert!(a[k].is_finite() && (a[k] - b[k]).abs() <= 2e-6, "{weighting:?}: point {k} at {}: union {} against the tree {}", q[k].position, a[k], b[k]);
            open += (a[k] < 0.1) as usize;
            shut += (a[k] > 0.3) as usize;
        }
        // The points see a range of occlusion.
        assert!(open > 10 && shut > 10, "{open} nearly open, {shut} well occluded");
        // With falloff the trees answer (the union counts a ray fully).
        let (_, sf) = ambient_occlusion(&scene, &bvh, &q, &AoOptions { falloff: true, ..ao }, &ShadeOptions::default());
        assert_eq!(sf.direct_union_points, 0);
    }
}
