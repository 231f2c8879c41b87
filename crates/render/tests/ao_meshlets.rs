//! Meshlets taken whole by ambient occlusion's union within δ, against the same union face by
//! face and against the trees, under a dense sheet that stresses mesh connectivity. Alone in
//! its file: it forces the union everywhere through `LINESPACE_AO_UNION`, which the process
//! shares with any test running beside it.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::ao::{ambient_occlusion, AoOptions, Weighting};
use linespace_render::{DepthLimit, ShadeOptions};

mod common;
use common::{floor_grid, on_faces};

/// Meshlets taken whole by the union (`ShadeOptions::meshlets`) against the same union face
/// by face, and against the trees, under a dense sheet that stresses connectivity: a bumpy
/// height field over the floor (its faces wound downwards, towards the floor, but for a
/// flipped patch), dipping through the floor's plane at one corner, with an unwelded seam (a
/// row of vertices nudged by a hair on one side), a T-junction (a strip of cells split into
/// four triangles on one side of a row, two on the other) and a fin (a third face on one
/// interior edge: non-manifold). Points on the floor under it and on the sheet's faces (at
/// vertices, on edges, inside), looking down; δ smaller and larger than the bumps.
#[test]
fn meshlets_agree_with_faces_one_by_one_and_with_the_trees() {
    let n = 48;
    let h = |i: f64, j: f64| {
        let (x, z) = (-1.2 + 2.4 * i / n as f64, -1.2 + 2.4 * j / n as f64);
        // Down through the floor's plane near the corner (x, z) = (1.2, 1.2).
        let y = 0.22 + 0.05 * (7.0 * x).sin() * (5.0 * z).cos() - 0.35 * ((x + z - 1.6).max(0.0) / 0.8).powi(2);
        DVec3::new(x, y, z)
    };
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 3.0)], [DVec3::new(-3.0, 0.0, -3.0), DVec3::new(3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, -3.0)]];
    let s0 = tris.len();
    for i in 0..n {
        for j in 0..n {
            let (fi, fj) = (i as f64, j as f64);
            // The seam: vertices of row i = 20 nudged, for the cells on its upper side only.
            let seam = |p: DVec3, k: f64| if i >= 20 && k == 20.0 { p + DVec3::splat(1e-12) } else { p };
            let v = |a: f64, b: f64| seam(h(a, b), a);
            let (a, b, c, d) = (v(fi, fj), v(fi + 1.0, fj), v(fi + 1.0, fj + 1.0), v(fi, fj + 1.0));
            // Wound downwards (the floor sees their fronts).
            let mut cell = if j == 30 && i % 2 == 0 {
                // T-junction: the cell's edge to row j = 31 split at its midpoint.
                let m = h(fi + 0.5, fj + 1.0);
                vec![[a, c, b], [a, m, c], [a, d, m]]
            } else {
                vec![[a, c, b], [a, d, c]]
            };
            if (10..14).contains(&i) && (10..14).contains(&j) {
                for t in &mut cell {
                    t.swap(1, 2);
                }
            }
            tris.extend(cell);
        }
    }
    // The fin: a third face on the edge (a, c) of cell (30, 10).
    let (a, c) = (h(30.0, 10.0), h(31.0, 11.0));
    tris.push([a, c, 0.5 * (a + c) + DVec3::new(0.0, 0.08, 0.0)]);
    let scene = common::soup_under(&tris, &[DVec3::new(-0.5, 2.0, -0.5), DVec3::new(0.5, 2.0, -0.5), DVec3::new(0.5, 2.0, 0.5), DVec3::new(-0.5, 2.0, 0.5)]);
    let bvh = SceneBvh::build(&scene.triangles());
    let mut q = Vec::new();
    floor_grid(14, 1.3, &mut q);
    let mut on_sheet = Vec::new();
    on_faces(&scene, s0..tris.len(), 173, &mut on_sheet);
    // Looking down at the floor (the faces are wound downwards already).
    q.extend(on_sheet);
    let mut taken = 0;
    for delta in [0.3, 0.8] {
        for weighting in [Weighting::Cosine, Weighting::Uniform] {
            let ao = AoOptions { delta, falloff: false, rings: 1, depth: DepthLimit::Sphere, weighting };
            let force = |on: bool| ShadeOptions { meshlets: on, ..Default::default() };
            // The union everywhere, so that every point is compared (this file's only test:
            // the variable is the process's), and the trees everywhere.
            std::env::set_var("LINESPACE_AO_UNION", "1");
            let (a, sa) = ambient_occlusion(&scene, &bvh, &q, &ao, &force(true));
            let (b, sb) = ambient_occlusion(&scene, &bvh, &q, &ao, &force(false));
            std::env::remove_var("LINESPACE_AO_UNION");
            let (t, st) = ambient_occlusion(&scene, &bvh, &q, &ao, &ShadeOptions { direct_points: 0, ..Default::default() });
            assert_eq!(sa.direct_union_points as usize, q.len());
            assert_eq!((sb.union_meshlets, st.direct_union_points), (0, 0));
            taken += sa.union_meshlets;
            let mut occluded = 0;
            for k in 0..q.len() {
                assert!(a[k].is_finite() && (a[k] - b[k]).abs() <= 1e-6, "δ {delta} {weighting:?}: point {k} at {}: meshlets {} against faces {}", q[k].position, a[k], b[k]);
                assert!((a[k] - t[k]).abs() <= 2e-6, "δ {delta} {weighting:?}: point {k} at {}: union {} against the tree {}", q[k].position, a[k], t[k]);
                occluded += (a[k] > 0.2) as usize;
            }
            assert!(occluded > q.len() / 8, "δ {delta}: {occluded} of {} points well occluded", q.len());
        }
    }
    eprintln!("{taken} meshlets taken whole over {} points", 4 * q.len());
    // Whole meshlets at many points (the floor under the sheet).
    assert!(taken > 1000, "{taken} meshlets taken whole");
}
