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
use common::{floor_grid, on_faces, spheres_on_floor};

#[test]
fn the_union_within_delta_agrees_with_the_trees() {
    // A floor, a finely subdivided sphere resting on it and a second one interpenetrating it
    // with a band of its faces wound the other way.
    let (tris, s0, s1) = spheres_on_floor();
    // Each triangle its own vertices (welded by position by the topology), but the second
    // sphere's upper cap with its positions nudged by a hair: a seam of duplicated vertices
    // that do not weld, so its edges there bound the surface.
    let positions: Vec<DVec3> = tris.iter().enumerate().flat_map(|(i, t)| t.map(|p| if i >= s1 && p.y > 0.95 { p + DVec3::splat(1e-12) } else { p })).collect();
    let triangles: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = Mesh { material: vec![u32::MAX; tris.len()], positions, triangles, ..Default::default() };
    let scene = Scene::from_parts(mesh, vec![], None);
    let bvh = SceneBvh::build(&scene.triangles());
    let mut q = Vec::new();
    // The floor: a grid around the contact, and a point next to it; the spheres at a vertex,
    // on an edge and at the centroid of faces all around.
    floor_grid(10, 0.6, &mut q);
    q.push(Query { triangle: 1, position: DVec3::new(1e-3, 0.0, 0.0), normal: DVec3::Y });
    on_faces(&scene, s0..s1, 839, &mut q);
    on_faces(&scene, s1..tris.len(), 97, &mut q);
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
