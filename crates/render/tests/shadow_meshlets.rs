//! Soft shadows' tiles answered without a tree, with the meshlets inside their shafts selected
//! as one piece and taken whole by the union (`ShadeOptions::meshlets`), against the same
//! points with every face one by one and against the trees, over closed bumpy blobs that
//! interpenetrate and stress connectivity.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::{shade, ShadeOptions};

mod common;
use common::{floor_grid, on_faces, soup_under, sphere};

/// A subdivided sphere pushed out and in by bumps (a function of the vertex, so that shared
/// vertices stay shared: still closed, wound outwards).
fn blob(centre: DVec3, r: f64, levels: usize, bumps: f64) -> Vec<[DVec3; 3]> {
    sphere(DVec3::ZERO, 1.0, levels)
        .into_iter()
        .map(|t| t.map(|p| centre + p * r * (1.0 + bumps * (9.0 * p.x).sin() * (7.0 * p.y).cos() * (5.0 * p.z + 1.0).sin())))
        .collect()
}

/// Three closed blobs over the floor (two interpenetrating, one touching the floor's plane at
/// its lowest bump), a fourth with a patch of flipped faces (its winding inconsistent), and a
/// fifth whose faces are unwelded along a seam (neither is closed: their faces go one by one
/// whatever the meshlets). Points on the floor under them and on the blobs' faces (at a vertex,
/// on an edge, inside). The meshlets must change nothing but rounding, and agree with the
/// trees to 2e-6 of the unoccluded value.
#[test]
fn meshlets_agree_with_faces_one_by_one_and_with_the_trees() {
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 3.0)], [DVec3::new(-3.0, 0.0, -3.0), DVec3::new(3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, -3.0)]];
    let s0 = tris.len();
    tris.extend(blob(DVec3::new(-0.35, 0.75, -0.2), 0.4, 4, 0.01));
    tris.extend(blob(DVec3::new(0.15, 0.85, 0.05), 0.35, 4, 0.02));
    let low = blob(DVec3::new(0.7, 0.0, 0.6), 0.3, 4, 0.05);
    let lowest = low.iter().flatten().map(|p| p.y).fold(f64::INFINITY, f64::min);
    tris.extend(low.into_iter().map(|t| t.map(|p| p - DVec3::Y * lowest)));
    let mut flipped = blob(DVec3::new(-0.8, 0.6, 0.7), 0.3, 3, 0.1);
    for t in flipped.iter_mut().skip(40).take(30) {
        t.swap(1, 2);
    }
    tris.extend(flipped);
    let seam = blob(DVec3::new(0.6, 0.7, -0.8), 0.3, 3, 0.1);
    tris.extend(seam.into_iter().enumerate().map(|(k, t)| if k % 7 == 0 { t.map(|p| p + DVec3::splat(1e-12)) } else { t }));
    let scene = soup_under(&tris, &[DVec3::new(-1.0, 2.0, -1.0), DVec3::new(1.0, 2.0, -1.0), DVec3::new(1.0, 2.0, 1.0), DVec3::new(-1.0, 2.0, 1.0)]);
    let bvh = SceneBvh::build(&scene.triangles());
    let mut q = Vec::new();
    floor_grid(14, 1.2, &mut q);
    on_faces(&scene, s0..tris.len(), 97, &mut q);
    let with = ShadeOptions { meshlets: true, ..Default::default() };
    let (a, sa) = shade(&scene, &bvh, &q, &with);
    let (b, sb) = shade(&scene, &bvh, &q, &ShadeOptions { meshlets: false, ..Default::default() });
    let (t, _) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: 0, ..Default::default() });
    // The union ran, with meshlets taken whole, and the same faces were taken once for the
    // tiles either way.
    assert!(sa.direct_union_points > 100 && sa.direct_union_points == sb.direct_union_points, "{} / {} points by the union", sa.direct_union_points, sb.direct_union_points);
    eprintln!("{} meshlets taken whole ({} faces), {} points by the union", sa.union_meshlets, sa.union_meshlet_faces, sa.direct_union_points);
    assert!(sa.union_meshlets > 20 && sb.union_meshlets == 0, "{} meshlets taken whole", sa.union_meshlets);
    assert_eq!((sa.union_fixed_faces, sa.direct_culled), (sb.union_fixed_faces, sb.direct_culled));
    agree(&q, &a, &b, &t);
}

/// Receiver clusters answered without a tree (points on a blob's small faces, a few per
/// face, under a second blob's penumbra) select meshlets as one piece and their union takes
/// them whole, on each point's own plane: the same values as with every face one by one, and
/// as the trees.
#[test]
fn clusters_take_meshlets_as_their_faces() {
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 3.0)], [DVec3::new(-3.0, 0.0, -3.0), DVec3::new(3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, -3.0)]];
    let s0 = tris.len();
    tris.extend(blob(DVec3::new(0.0, 0.45, 0.0), 0.35, 5, 0.02));
    let s1 = tris.len();
    tris.extend(blob(DVec3::new(0.12, 1.2, 0.05), 0.3, 5, 0.03));
    let scene = soup_under(&tris, &[DVec3::new(-1.0, 2.0, -1.0), DVec3::new(1.0, 2.0, -1.0), DVec3::new(1.0, 2.0, 1.0), DVec3::new(-1.0, 2.0, 1.0)]);
    let bvh = SceneBvh::build(&scene.triangles());
    // Points at a vertex, on an edge and inside each face of the lower blob's cap.
    let top = DVec3::new(0.0, 0.8, 0.0);
    let cap: Vec<usize> = (s0..s1).filter(|&t| (scene.triangle(t).iter().sum::<DVec3>() / 3.0 - top).length() < 0.14).collect();
    let mut q = Vec::new();
    for &t in &cap {
        on_faces(&scene, t..t + 1, 1, &mut q);
    }
    let with = ShadeOptions { meshlets: true, ..Default::default() };
    let (a, sa) = shade(&scene, &bvh, &q, &with);
    let (b, sb) = shade(&scene, &bvh, &q, &ShadeOptions { meshlets: false, ..Default::default() });
    let (t, _) = shade(&scene, &bvh, &q, &ShadeOptions { direct_points: 0, ..Default::default() });
    eprintln!("{} points, {} in {} clusters; {} meshlets taken whole, {} by clusters; {} points by the union", q.len(), sa.cluster_points, sa.clusters, sa.union_meshlets, sa.union_cluster_meshlets, sa.direct_union_points);
    assert!(sa.cluster_points > q.len() / 4, "{} of {} points in clusters", sa.cluster_points, q.len());
    assert!(sa.union_cluster_meshlets > 20 && sb.union_meshlets == 0, "{} meshlets taken whole by clusters", sa.union_cluster_meshlets);
    assert_eq!((sa.union_fixed_faces, sa.direct_culled, sa.direct_union_points), (sb.union_fixed_faces, sb.direct_culled, sb.direct_union_points));
    agree(&q, &a, &b, &t);
}

/// The values with meshlets `a` against faces one by one `b` (1e-6) and the trees `t` (2e-6),
/// the largest value (a blob's top, nearly unoccluded) as the scale of the errors; and a
/// quarter of the points at least in shadow.
fn agree(q: &[linespace_render::Query], a: &[f32], b: &[f32], t: &[f32]) {
    let unoccluded = t.iter().fold(1e-3f32, |m, v| m.max(*v)) as f64;
    let mut shadowed = 0;
    for k in 0..q.len() {
        let (a, b, t) = (a[k] as f64, b[k] as f64, t[k] as f64);
        assert!(a.is_finite() && (a - b).abs() <= 1e-6 * unoccluded, "point {k} at {}: meshlets {a} against faces {b}", q[k].position);
        assert!((a - t).abs() <= 2e-6 * unoccluded, "point {k} at {}: {a} against the tree {t}", q[k].position);
        shadowed += (a < 0.9 * unoccluded) as usize;
    }
    assert!(shadowed > q.len() / 4, "{shadowed} of {} points in shadow", q.len());
}
