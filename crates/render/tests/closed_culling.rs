//! Points answered without a tree skip the triangles they see from behind on closed,
//! consistently wound surfaces (the winding number at both ends of a segment being 0, a
//! segment that crosses such a surface crosses it both ways, once through a face whose front
//! faces the point). Checked against the same points with every candidate subtracted and
//! against the trees, over closed surfaces wound outwards and inwards, two that interpenetrate,
//! a subdivided sphere resting on the floor, an open box (not closed: nothing skipped), and a
//! box sunk into the floor with points inside it (not outside its box: nothing skipped).

use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::{shade, Query, ShadeOptions};
use linespace_scene::mesh::Mesh;
use linespace_scene::Scene;

mod common;
use common::{soup_under, sphere};

/// The 12 triangles of an axis-aligned box, wound outwards (or inwards), without the top
/// face's two when `open`.
fn cube(lo: DVec3, hi: DVec3, inward: bool, open: bool) -> Vec<[DVec3; 3]> {
    let c = |i: usize| DVec3::new(if i & 1 == 0 { lo.x } else { hi.x }, if i & 2 == 0 { lo.y } else { hi.y }, if i & 4 == 0 { lo.z } else { hi.z });
    // Faces as quads (outward, counter-clockwise seen from outside): -x, +x, -y, +y, -z, +z.
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    let mut out = Vec::new();
    for (f, q) in quads.iter().enumerate() {
        if open && f == 3 {
            continue;
        }
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            let mut t = t.map(c);
            if inward {
                t.swap(1, 2);
            }
            out.push(t);
        }
    }
    out
}

#[test]
fn skipping_back_faces_of_closed_surfaces_changes_nothing() {
    // The floor (two triangles, the receivers), then the occluders.
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 3.0)], [DVec3::new(-3.0, 0.0, -3.0), DVec3::new(3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, -3.0)]];
    tris.extend(cube(DVec3::new(-0.9, 0.3, -0.4), DVec3::new(-0.5, 0.7, 0.0), false, false));
    tris.extend(cube(DVec3::new(0.4, 0.2, -0.5), DVec3::new(0.8, 0.5, -0.2), true, false));
    // Two boxes that interpenetrate (separate closed components).
    tris.extend(cube(DVec3::new(-0.3, 0.4, 0.3), DVec3::new(0.1, 0.8, 0.7), false, false));
    tris.extend(cube(DVec3::new(-0.1, 0.5, 0.4), DVec3::new(0.3, 0.9, 0.9), false, false));
    // A sphere resting on the floor (its lowest vertex on it) and an open box.
    tris.extend(sphere(DVec3::new(0.9, 0.25, 0.6), 0.25, 2));
    tris.extend(cube(DVec3::new(-0.6, 0.2, 0.9), DVec3::new(-0.2, 0.6, 1.3), false, true));
    // A box sunk into the floor: floor points inside it are inside a closed surface (its
    // winding number 1 there), which no culling may assume away.
    tris.extend(cube(DVec3::new(0.2, -0.2, -1.3), DVec3::new(0.9, 0.3, -0.8), false, false));
    // A light over them, emitting down.
    let scene = soup_under(&tris, &[DVec3::new(-1.0, 2.0, -1.0), DVec3::new(1.0, 2.0, -1.0), DVec3::new(1.0, 2.0, 1.0), DVec3::new(-1.0, 2.0, 1.0)]);
    let bvh = SceneBvh::build(&scene.triangles());
    // Points on the floor, a grid under and around everything, and points on the tops of the
    // outward box and of the sphere (on a closed surface: its own surface is never skipped).
    let mut q = Vec::new();
    for i in 0..24 {
        for j in 0..24 {
            let p = DVec3::new(-1.5 + 3.0 * (i as f64 + 0.37) / 24.0, 0.0, -1.5 + 3.0 * (j as f64 + 0.61) / 24.0);
            q.push(Query { triangle: if p.z > p.x { 0 } else { 1 }, position: p, normal: DVec3::Y });
        }
    }
    for i in 0..6 {
        for j in 0..4 {
            q.push(Query { triangle: 1, position: DVec3::new(0.25 + 0.11 * i as f64, 0.0, -1.25 + 0.13 * j as f64), normal: DVec3::Y });
        }
    }
    let top = 2 + 2 * 3; // the outward box's +y face (quad 3), first triangle
    q.push(Query { triangle: top as u32, position: DVec3::new(-0.7, 0.7, -0.25), normal: DVec3::Y });
    let s0 = 2 + 12 * 4;
    for k in [0usize, 5, 17, 40] {
        let t = scene.triangle(s0 + k);
        let n = (t[1] - t[0]).cross(t[2] - t[0]);
        q.push(Query { triangle: (s0 + k) as u32, position: (t[0] + t[1] + t[2]) / 3.0, normal: n });
    }
    let direct = ShadeOptions { direct_points: usize::MAX, ..Default::default() };
    let (a, sa) = shade(&scene, &bvh, &q, &direct);
    let (b, sb) = shade(&scene, &bvh, &q, &ShadeOptions { cull_closed: false, ..direct.clone() });
    let (c, _) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: 0, ..Default::default() });
    assert!(sa.direct_points == q.len() as u64 && sa.trees == 0);
    assert!(sa.direct_culled > 1000 && sb.direct_culled == 0, "{} culled", sa.direct_culled);
    let top = c.iter().copied().fold(0f32, f32::max);
    // The same points with the floor alone, for what is lit and what is shadowed.
    let floor: Vec<[DVec3; 3]> = tris[..2].to_vec();
    let mesh = Mesh { material: vec![u32::MAX; 2], positions: floor.iter().flatten().copied().collect(), triangles: vec![[0, 1, 2], [3, 4, 5]], ..Default::default() };
    let bare = Scene::from_parts(mesh, scene.lights.clone(), None);
    let floor_q: Vec<Query> = q.iter().filter(|p| p.triangle < 2).cloned().collect();
    let (free, _) = shade(&bare, &SceneBvh::build(&bare.triangles()), &floor_q, &ShadeOptions::default());
    let (mut lit, mut shadowed) = (0, 0);
    for (k, f) in free.iter().enumerate() {
        lit += (a[k] > 0.999 * f) as usize;
        shadowed += (a[k] < 0.9 * f) as usize;
    }
    for k in 0..q.len() {
        assert!((a[k] - b[k]).abs() <= 1e-6 * top, "point {k} at {}: culled {} against all {}", q[k].position, a[k], b[k]);
        assert!((a[k] - c[k]).abs() <= 1e-6 * top, "point {k} at {}: direct {} against the tree {}", q[k].position, a[k], c[k]);
    }
    assert!(lit > 20 && shadowed > 100, "{lit} lit, {shadowed} shadowed");
}

/// A closed box pressed against a wall (1e-9 off it), under a light over the room: the box's
/// face on the wall lies in the wall points' coplanar band (skipped there, as the trees skip
/// it). A segment into the box through that face is then hidden only by faces the point sees
/// from behind: the
/// culling must not drop those: behind the box, 1e-9 off its face, it found 0.18 of light
/// where the box hides it all.
#[test]
fn no_culling_past_faces_in_the_receiver_band() {
    // The wall x = 0 (facing +x, the receivers), a box against it, its face on the wall
    // 1e-9 off it (within the band).
    let mut tris = vec![[DVec3::new(0.0, -1.0, -2.0), DVec3::new(0.0, 3.0, -2.0), DVec3::new(0.0, 3.0, 2.0)], [DVec3::new(0.0, -1.0, -2.0), DVec3::new(0.0, 3.0, 2.0), DVec3::new(0.0, -1.0, 2.0)]];
    tris.extend(cube(DVec3::new(1e-9, 0.5, -0.3), DVec3::new(0.4, 0.9, 0.3), false, false));
    // A light over the room, from the wall outwards, emitting down.
    let scene = soup_under(&tris, &[DVec3::new(-0.5, 2.0, -0.5), DVec3::new(1.5, 2.0, -0.5), DVec3::new(1.5, 2.0, 0.5), DVec3::new(-0.5, 2.0, 0.5)]);
    let bvh = SceneBvh::build(&scene.triangles());
    // Wall points beside the box (its +z face at z = 0.3), at distances from it down to
    // 1e-5, each on the wall triangle that holds it (triangle 0 above the diagonal from
    // (y, z) = (-1, -2) to (3, 2)).
    let mut q = Vec::new();
    for d in [1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 1e-2] {
        for y in [0.55, 0.7, 0.85] {
            let (z, triangle) = (0.3 + d, if 0.3 + d + 2.0 <= y + 1.0 { 0 } else { 1 });
            q.push(Query { triangle, position: DVec3::new(0.0, y, z), normal: DVec3::X });
        }
    }
    // And behind the box (1e-9 off its face on the wall, seen from the front).
    for (y, z) in [(0.6, 0.0), (0.7, -0.2), (0.85, 0.25)] {
        q.push(Query { triangle: if z + 2.0 <= y + 1.0 { 0 } else { 1 }, position: DVec3::new(0.0, y, z), normal: DVec3::X });
    }
    let direct = ShadeOptions { direct_points: usize::MAX, ..Default::default() };
    let (a, _) = shade(&scene, &bvh, &q, &direct);
    let (b, _) = shade(&scene, &bvh, &q, &ShadeOptions { cull_closed: false, ..direct.clone() });
    let (c, _) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: 0, ..Default::default() });
    let top = b.iter().copied().fold(0f32, f32::max);
    assert!(top > 0.0);
    for k in 0..q.len() {
        assert!((b[k] - c[k]).abs() <= 1e-6 * top, "point {k} at {}: all {} against the tree {}", q[k].position, b[k], c[k]);
        assert!((a[k] - b[k]).abs() <= 1e-6 * top, "point {k} at {}: culled {} against all {}", q[k].position, a[k], b[k]);
    }
}
