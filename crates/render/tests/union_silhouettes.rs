//! Points answered without a tree under finely tessellated closed surfaces go by the union of
//! the occluders' projections (their silhouettes from the point, `direct::irradiance_union`).
//! Checked against the trees and against the same points cone by cone, over a finely
//! subdivided sphere resting on the floor, a second one interpenetrating it with a band of
//! its faces wound the other way and its seam vertices duplicated, with points on the floor
//! (under, around, at the contact) and on the spheres: at their vertices, on their edges and
//! inside their faces (their own surface is never skipped: its back faces hide too).

use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::{shade, Query, ShadeOptions};

mod common;
use common::{floor_grid, on_faces, soup_under, spheres_on_floor};

#[test]
fn the_union_of_silhouettes_agrees_with_the_trees_and_the_cones() {
    // A floor, a finely subdivided sphere resting on it and a second one interpenetrating it
    // with a band of its faces wound the other way.
    let (tris, s0, s1) = spheres_on_floor();
    let scene = soup_under(&tris, &[DVec3::new(-0.8, 2.5, -0.6), DVec3::new(0.8, 2.5, -0.6), DVec3::new(0.8, 2.5, 0.6), DVec3::new(-0.8, 2.5, 0.6)]);
    let bvh = SceneBvh::build(&scene.triangles());
    let mut q = Vec::new();
    // The floor: a grid through the shadow and its penumbra, and the contact point; the
    // spheres at a vertex, on an edge and at the centroid of faces all around.
    floor_grid(14, 1.3, &mut q);
    q.push(Query { triangle: 1, position: DVec3::new(1e-9, 0.0, 0.0), normal: DVec3::Y });
    on_faces(&scene, s0..s1, 839, &mut q);
    on_faces(&scene, s1..tris.len(), 97, &mut q);
    let direct = ShadeOptions { direct_points: usize::MAX, ..Default::default() };
    let (a, sa) = shade(&scene, &bvh, &q, &direct);
    let (b, sb) = shade(&scene, &bvh, &q, &ShadeOptions { cull_closed: false, ..direct.clone() });
    let (c, sc) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: 0, ..Default::default() });
    assert!(sa.direct_points == q.len() as u64 && sa.trees == 0);
    // The points of tiles under many candidates by the union (the others go cone by cone:
    // 44 of 383 when written), none without culling (it needs the closed surfaces), none by
    // the trees.
    assert!(sa.direct_union_points >= 30, "{} of {} by the union", sa.direct_union_points, q.len());
    assert!(sb.direct_union_points == 0 && sc.direct_union_points == 0 && sc.trees > 0);
    // Those tiles prepared once (`direct::prepare_union`), with faces taken once for their
    // tile and faces taken point by point (wide tiles next to the contact: 36,394 and 45,046
    // when written).
    assert!(sa.union_tiles_prepared > 0 && sa.union_fixed_faces > 10_000 && sa.union_dynamic_faces > 10_000, "{} tiles prepared, {} faces taken once, {} point by point", sa.union_tiles_prepared, sa.union_fixed_faces, sa.union_dynamic_faces);
    let top = c.iter().copied().fold(0f32, f32::max);
    let (mut lit, mut dark, mut half) = (0, 0, 0);
    for k in 0..q.len() {
        assert!((a[k] - c[k]).abs() <= 1e-6 * top, "point {k} at {}: union {} against the tree {}", q[k].position, a[k], c[k]);
        assert!((a[k] - b[k]).abs() <= 1e-6 * top, "point {k} at {}: union {} against the cones {}", q[k].position, a[k], b[k]);
        lit += (c[k] > 0.98 * top) as usize;
        dark += (c[k] < 1e-3 * top) as usize;
        half += (c[k] > 0.05 * top && c[k] < 0.9 * top) as usize;
    }
    assert!(lit > 3 && dark > 50 && half > 100, "{lit} lit, {dark} dark, {half} in penumbra");
}
