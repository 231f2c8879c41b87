//! Silhouette trees (`OcclusionTree::with_topology`: only the edges that can be visual events
//! become hyperplanes) against the thesis's triangle trees on meshes that stress connectivity:
//! watertight subdivided blobs that interpenetrate, an open folded sheet with an unwelded seam,
//! flipped windings and a T-junction, a fin (an edge of three faces), a mesh crossing the
//! receiver's and the light's planes; random lights and points, the same values to 1e-9 of the
//! unoccluded value, trees validated and probe lines classified conservatively. Trees for one
//! point or one tile (`OcclusionTree::with_topology_from`: edges the points see the same way
//! are no events either; narrowed to the points or not) against the same triangle trees.

use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::topology::MeshTopology;
use linespace_geom::DVec3;
use linespace_visibility::occlusion::OcclusionTree;

fn icosphere(level: usize, c: DVec3, r: f64) -> Vec<[DVec3; 3]> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<DVec3> = [
        (-1.0, t, 0.0), (1.0, t, 0.0), (-1.0, -t, 0.0), (1.0, -t, 0.0), (0.0, -1.0, t), (0.0, 1.0, t),
        (0.0, -1.0, -t), (0.0, 1.0, -t), (t, 0.0, -1.0), (t, 0.0, 1.0), (-t, 0.0, -1.0), (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut nf = Vec::new();
        for [a, b, cc] in f {
            let mut m = |i: usize, j: usize| {
                *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                    v.push((v[i] + v[j]).normalize());
                    v.len() - 1
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, cc), m(cc, a));
            nf.extend([[a, ab, ca], [b, bc, ab], [cc, ca, bc], [ab, bc, ca]]);
        }
        f = nf;
    }
    f.iter().map(|t| t.map(|i| c + v[i] * r)).collect()
}

/// A zigzag sheet (open), one column of vertices duplicated (unwelded), one strip flipped, a
/// T-junction, and a fin on one edge.
fn sheet(rng: &mut SplitMix64, y0: f64) -> Vec<[DVec3; 3]> {
    let n = 10;
    let p = |i: usize, j: usize, rng: &mut SplitMix64| DVec3::new(-1.2 + 2.4 * i as f64 / n as f64, y0 + if i % 2 == 1 { 0.3 } else { 0.0 } + 0.02 * rng.next_f64(), -0.8 + 0.4 * j as f64);
    let mut grid = vec![vec![DVec3::ZERO; 5]; n + 1];
    for (i, col) in grid.iter_mut().enumerate() {
        for (j, v) in col.iter_mut().enumerate() {
            *v = p(i, j, rng);
        }
    }
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..4 {
            let (a, b, c, d) = (grid[i][j], grid[i + 1][j], grid[i + 1][j + 1], grid[i][j + 1]);
            match (i, j) {
                (3, _) => out.extend([[a, c, b], [a, d, c]]),
                (7, 0) => {
                    let m = (b + c) * 0.5;
                    out.extend([[a, b, m], [a, m, c], [a, c, d]]);
                }
                _ => out.extend([[a, b, c], [a, c, d]]),
            }
        }
    }
    // A fin standing on the edge between two faces of the sheet.
    let (a, b) = (grid[5][1], grid[5][2]);
    out.push([a, b, (a + b) * 0.5 + DVec3::new(0.0, 0.4, 0.0)]);
    out
}

/// A quad light, large or small (a small one sees most faces of a blob strictly from one
/// side, so that its silhouette edges lie between two whole faces).
fn light(rng: &mut SplitMix64, small: bool) -> Polygon {
    let (cx, cz) = (rng.next_f64() - 0.5, rng.next_f64() - 0.5);
    let s = if small { 0.03 } else { 1.0 };
    let (w, d) = (s * (0.1 + rng.next_f64()), s * (0.1 + 0.6 * rng.next_f64()));
    let h = 2.2 + rng.next_f64();
    let tilt = rng.next_f64() * 0.6 - 0.3;
    Polygon::from_slice(&[
        DVec3::new(cx - w, h - tilt * w, cz - d),
        DVec3::new(cx + w, h + tilt * w, cz - d),
        DVec3::new(cx + w, h + tilt * w, cz + d),
        DVec3::new(cx - w, h - tilt * w, cz + d),
    ])
}

fn compare(tris: &[[DVec3; 3]], seed: u64) -> (usize, usize) {
    let mut rng = SplitMix64::new(seed);
    let topo = MeshTopology::build(tris, |t| (t[1] - t[0]).cross(t[2] - t[0]).length() > 1e-14);
    assert!(topo.interior_edges > 0);
    let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
    let (mut edges, mut events) = (0, 0);
    let (mut point_events, mut light_events) = (0, 0);
    for round in 0..4 {
        let l = light(&mut rng, round % 2 == 1);
        let l = if l.area_vector().y > 0.0 { Polygon { v: l.v.iter().rev().copied().collect() } } else { l };
        let mut plain = OcclusionTree::new(&l, receiver, 4.0, occ(), 1);
        let mut sil = OcclusionTree::with_topology(&l, receiver, 4.0, occ(), 2, &topo);
        let mut fresh = OcclusionTree::with_topology(&l, receiver, 4.0, occ(), 3, &topo);
        fresh.set_reuse(false);
        fresh.set_budget(0);
        let mut free = OcclusionTree::new(&l, receiver, 4.0, std::iter::empty::<(u32, [DVec3; 3])>(), 0);
        for k in 0..40 {
            let x = DVec3::new(rng.next_f64() * 3.0 - 1.5, 0.0, rng.next_f64() * 3.0 - 1.5);
            let e0 = free.irradiance_factor(x, DVec3::Y);
            let a = plain.irradiance_factor(x, DVec3::Y);
            let b = sil.irradiance_factor(x, DVec3::Y);
            let c = fresh.irradiance_factor(x, DVec3::Y);
            assert!((a - b).abs() <= 1e-9 * e0 + 1e-15, "seed {seed} point {k} {x}: triangles {a}, silhouettes {b} (unoccluded {e0})");
            assert!((a - c).abs() <= 1e-9 * e0 + 1e-15, "seed {seed} point {k} {x}: triangles {a}, silhouettes without reuse {c}");
            let lit = sil.clipped_light();
            for y in lit.v.iter().map(|v| lit.centroid() * 0.3 + *v * 0.7) {
                sil.check_line(y, x).unwrap();
            }
            // A tree for this point alone: the edges x sees the same way are no events either
            // (with and without narrowing to the point).
            let mut one = OcclusionTree::with_topology_from(&l, receiver, 4.0, occ(), 4 + k, &topo, &[x], k % 2 == 0);
            let d = one.irradiance_factor(x, DVec3::Y);
            assert!((a - d).abs() <= 1e-9 * e0 + 1e-15, "seed {seed} point {k} {x}: triangles {a}, the point's own silhouette tree {d}");
            one.validate().unwrap();
            point_events += one.stats().event_edges;
            light_events += OcclusionTree::with_topology(&l, receiver, 4.0, occ(), 1, &topo).stats().event_edges;
        }
        sil.validate().unwrap();
        edges += sil.stats().edges;
        events += sil.stats().event_edges;
        // A tile: a rectangle of the receiver (corners as viewpoints) and points inside it and
        // on its corners and sides, narrowed to it or not.
        let (c, w) = (DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.0, rng.next_f64() * 2.0 - 1.0), 0.05 + 0.4 * rng.next_f64());
        let corners: Vec<DVec3> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].iter().map(|&(u, v)| c + DVec3::new(u * w, 0.0, v * w * 0.6)).collect();
        for narrow in [true, false] {
            let mut tile = OcclusionTree::with_topology_from(&l, receiver, 4.0, occ(), 9, &topo, &corners, narrow);
            for k in 0..24 {
                let (u, v) = match k {
                    0..4 => ((k & 1) as f64, (k >> 1) as f64),
                    4..8 => (0.5, (k - 4) as f64 / 3.0),
                    _ => (rng.next_f64(), rng.next_f64()),
                };
                let x = corners[0] + (corners[1] - corners[0]) * u + (corners[3] - corners[0]) * v;
                let (e0, a) = (free.irradiance_factor(x, DVec3::Y), plain.irradiance_factor(x, DVec3::Y));
                let b = tile.irradiance_factor(x, DVec3::Y);
                assert!((a - b).abs() <= 1e-9 * e0 + 1e-15, "seed {seed} tile point {k} {x} (narrowed {narrow}): triangles {a}, the tile's silhouette tree {b}");
            }
            tile.validate().unwrap();
        }
    }
    // The points see far fewer edges as events than the light does.
    assert!(point_events < light_events, "seed {seed}: {point_events} events for points, {light_events} for the light");
    (edges, events)
}

#[test]
fn interpenetrating_blobs() {
    let mut tris = icosphere(2, DVec3::new(0.0, 0.9, 0.0), 0.6);
    tris.extend(icosphere(2, DVec3::new(0.5, 1.1, 0.2), 0.45));
    // Flipped windings: every fifth face.
    for t in tris.iter_mut().step_by(5) {
        t.swap(1, 2);
    }
    let (edges, events) = compare(&tris, 1);
    // Most edges of a blob under a small light are no event.
    assert!(events * 2 < edges, "{events} of {edges} edges are events");
}

#[test]
fn folded_open_sheet_with_seams_flips_t_junction_and_fin() {
    let mut rng = SplitMix64::new(9);
    let tris = sheet(&mut rng, 0.8);
    let (edges, events) = compare(&tris, 2);
    assert!(events < edges, "{events} of {edges}");
}

#[test]
fn blob_crossing_the_receiver_and_the_light_plane() {
    // A tall blob from below the floor through the lights' heights: clipping makes new edges.
    let tris = icosphere(2, DVec3::new(0.9, 1.2, 0.3), 1.6);
    compare(&tris, 3);
}
