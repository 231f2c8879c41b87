//! Mesh events in the visibility tree (`VisibilityTree::with_mesh`) on meshes that stress the
//! connectivity: watertight bumpy blobs that interpenetrate and cross the source's plane, a
//! folded open sheet, a sheet with duplicated seam vertices and one with a crack, T-junctions,
//! flipped windings and a fin (an edge with three faces). Against the same tree without mesh
//! events (to rounding), brute-force Monte Carlo (fixed seeds), `validate()` after every
//! expansion and the ray check; δ both smaller and larger than the features, with and
//! without falloff, at the source's corners and edges, inside it, and where a blob meets it.

use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::topology::MeshTopology;
use linespace_geom::DVec3;
use linespace_visibility::ao::hemisphere::Hemisphere;
use linespace_visibility::ao::{AoParams, DepthLimit, VisibilityTree};

mod common;
use common::first_hit;

/// Stratified cosine-weighted Monte Carlo AO (see `common`) with its own seed.
fn monte_carlo(tris: &[[DVec3; 3]], x: DVec3, delta: f64, falloff: bool, n: usize, seed: u64) -> f64 {
    common::monte_carlo(tris, x, delta, falloff, n, &mut SplitMix64::new(seed))
}

/// A bumpy closed blob: an icosahedron subdivided `k` times, each vertex pushed out by a
/// function of its position (shared vertices stay bit-identical, so the mesh stays welded).
fn blob(centre: DVec3, r: f64, k: u32, bump: f64) -> Vec<[DVec3; 3]> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let v = [
        (-1.0, t, 0.0), (1.0, t, 0.0), (-1.0, -t, 0.0), (1.0, -t, 0.0),
        (0.0, -1.0, t), (0.0, 1.0, t), (0.0, -1.0, -t), (0.0, 1.0, -t),
        (t, 0.0, -1.0), (t, 0.0, 1.0), (-t, 0.0, -1.0), (-t, 0.0, 1.0),
    ]
    .map(|(x, y, z)| DVec3::new(x, y, z).normalize());
    let f = [
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    let mut tris: Vec<[DVec3; 3]> = f.iter().map(|t| t.map(|i| v[i])).collect();
    for _ in 0..k {
        let mid = |a: DVec3, b: DVec3| ((a + b) * 0.5).normalize();
        tris = tris
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
                [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
            })
            .collect();
    }
    let push = |p: DVec3| centre + p * r * (1.0 + bump * (5.0 * p.x).sin() * (4.0 * p.y + 1.0).cos() * (3.0 * p.z).sin());
    tris.iter().map(|t| t.map(push)).collect()
}

/// A grid sheet over `[x0, x0 + w] × [z0, z0 + d]` at height `h(x, z)`, both diagonals.
fn sheet(x0: f64, z0: f64, w: f64, d: f64, n: usize, h: impl Fn(f64, f64) -> f64) -> Vec<[DVec3; 3]> {
    let p = |i: usize, j: usize| {
        let (x, z) = (x0 + w * i as f64 / n as f64, z0 + d * j as f64 / n as f64);
        DVec3::new(x, h(x, z), z)
    };
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, e) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            if (i + j) % 2 == 0 {
                out.push([a, b, c]);
                out.push([a, c, e]);
            } else {
                out.push([a, b, e]);
                out.push([b, c, e]);
            }
        }
    }
    out
}

fn flip_some(tris: &mut [[DVec3; 3]], every: usize) {
    for (i, t) in tris.iter_mut().enumerate() {
        if i % every == 0 {
            t.swap(1, 2);
        }
    }
}

/// The stress scenes: (name, triangles, δ values, source half-size).
fn scenes() -> Vec<(&'static str, Vec<[DVec3; 3]>)> {
    let mut out = Vec::new();
    // Two interpenetrating blobs standing in the source's plane (crossing it).
    let mut a = blob(DVec3::new(0.25, 0.15, 0.0), 0.3, 2, 0.15);
    a.extend(blob(DVec3::new(-0.1, 0.25, 0.2), 0.25, 2, 0.2));
    out.push(("interpenetrating blobs", a));
    // A blob with some faces flipped (its silhouettes seen from the source must stay events).
    let mut b = blob(DVec3::new(0.1, 0.3, -0.1), 0.22, 2, 0.1);
    flip_some(&mut b, 4);
    out.push(("blob with flipped faces", b));
    // A folded open sheet (a V over the source), its fold line above the source, some faces
    // flipped.
    let mut f = sheet(-0.6, -0.6, 1.2, 1.2, 8, |x, _| 0.12 + 0.6 * x.abs());
    flip_some(&mut f, 3);
    out.push(("folded sheet, flipped faces", f));
    // A low wavy ceiling in two halves: along the seam the vertices are duplicated (same
    // positions, separate triangles); a second copy with a crack (the right half lifted 1e-9).
    let wave = |x: f64, z: f64| 0.2 + 0.05 * (6.0 * x).sin() * (5.0 * z).cos();
    let mut s = sheet(-0.7, -0.7, 0.7, 1.4, 6, wave);
    s.extend(sheet(0.0, -0.7, 0.7, 1.4, 6, wave));
    out.push(("duplicated seam", s));
    let mut c = sheet(-0.7, -0.7, 0.7, 1.4, 6, wave);
    c.extend(sheet(0.0, -0.7, 0.7, 1.4, 6, |x, z| wave(x, z) + 1e-9));
    out.push(("cracked seam", c));
    // T-junctions: a coarse strip beside a fine one whose extra vertices lie on the coarse
    // strip's edge; and a fin (an edge with three faces) under a tent.
    let mut t = sheet(-0.5, -0.5, 0.5, 1.0, 2, |x, _| 0.3 + 0.2 * x);
    t.extend(sheet(0.0, -0.5, 0.5, 1.0, 4, |x, _| 0.3 + 0.2 * x));
    let (p, q) = (DVec3::new(-0.3, 0.25, 0.0), DVec3::new(0.3, 0.25, 0.0));
    t.push([p, q, DVec3::new(0.0, 0.45, -0.4)]);
    t.push([q, p, DVec3::new(0.0, 0.45, 0.4)]);
    t.push([p, q, DVec3::new(0.0, 0.02, 0.05)]);
    out.push(("T-junctions and a fin", t));
    out
}

fn has_area(t: &[DVec3; 3]) -> bool {
    (t[1] - t[0]).cross(t[2] - t[0]).length() > 0.0
}

/// The source: a square of half-size `h` on y = 0 centred at `c`.
fn source(c: DVec3, h: f64) -> Polygon {
    Polygon::from_slice(&[c + DVec3::new(-h, 0.0, -h), c + DVec3::new(h, 0.0, -h), c + DVec3::new(h, 0.0, h), c + DVec3::new(-h, 0.0, h)])
}

/// Query points of a source: its corners, its edges' midpoints, its centre and random
/// interior points (on y = 0).
fn points(src: &Polygon, rng: &mut SplitMix64, extra: usize) -> Vec<DVec3> {
    let mut out: Vec<DVec3> = src.v.to_vec();
    let k = src.v.len();
    out.extend((0..k).map(|i| (src.v[i] + src.v[(i + 1) % k]) * 0.5));
    out.push(src.centroid());
    let (lo, hi) = (src.v[0], src.v[2]);
    out.extend((0..extra).map(|_| DVec3::new(lo.x + (hi.x - lo.x) * rng.next_f64(), 0.0, lo.z + (hi.z - lo.z) * rng.next_f64())));
    out
}

#[test]
fn mesh_events_agree_with_triangles_and_monte_carlo() {
    let hemi = Hemisphere::new(2);
    let mut rng = SplitMix64::new(2026);
    let mut worst_mc: f64 = 0.0;
    let mut with_events = 0;
    for (name, tris) in scenes() {
        let topo = MeshTopology::build(&tris, has_area);
        let tri = |i: u32| tris[i as usize];
        // Sources: a small tile (so that much is within δ of all of it) and a larger one.
        for (c, h) in [(DVec3::new(0.05, 0.0, -0.05), 0.04), (DVec3::new(-0.1, 0.0, 0.1), 0.2)] {
            let src = source(c, h);
            for &delta in &[0.08, 0.35, 1.5] {
                for falloff in [false, true] {
                    let p = AoParams { delta, falloff, depth: DepthLimit::Sphere, weighting: Default::default() };
                    let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
                    let mut ev = VisibilityTree::with_mesh(&src, DVec3::Y, delta, occ(), 7, &topo, &tri);
                    let mut plain = VisibilityTree::new(&src, DVec3::Y, delta, occ(), 11);
                    plain.set_mesh_events(false);
                    let pts = points(&src, &mut rng, 3);
                    for (k, &x) in pts.iter().enumerate() {
                        let a = ev.occlusion(x, &p, &hemi);
                        let b = plain.occlusion(x, &p, &hemi);
                        assert!(a.is_finite() && (0.0..=1.0).contains(&a), "{name}: {a}");
                        // Without falloff the values agree to the depth limit's chords (how
                        // the fragments were cut moves them by ~1e-8); with falloff (no events
                        // then) as the two trees' cuts do.
                        let tol = if falloff { 2e-3 } else { 1e-6 };
                        assert!((a - b).abs() <= tol, "{name} δ {delta} falloff {falloff} point {k} {x}: events {a}, without {b}");
                        if k % 3 == 0 {
                            let mc = monte_carlo(&tris, x, delta, falloff, 48, 1 + k as u64);
                            worst_mc = worst_mc.max((a - mc).abs());
                            assert!((a - mc).abs() < 0.03, "{name} δ {delta} falloff {falloff} point {k} {x}: exact {a}, Monte Carlo {mc}");
                        }
                    }
                    ev.validate().unwrap_or_else(|e| panic!("{name} δ {delta}: {e}"));
                    // Random rays from the queried points: their classes hold.
                    for x in &pts {
                        for _ in 0..20 {
                            let d = DVec3::new(rng.next_f64() * 2.0 - 1.0, rng.next_f64() + 1e-3, rng.next_f64() * 2.0 - 1.0);
                            ev.check_ray(*x, d, 1e-7).unwrap_or_else(|e| panic!("{name} δ {delta}: {e}"));
                        }
                    }
                    let s = ev.stats();
                    if !falloff && s.event_edges > 0 {
                        with_events += 1;
                        // Some edges between near faces are no events.
                        if name != "T-junctions and a fin" && delta > 1.0 {
                            assert!(s.event_edges < s.edges, "{name} δ {delta}: {} events of {} near edges", s.event_edges, s.edges);
                        }
                    }
                }
            }
        }
    }
    assert!(with_events >= 10, "mesh events were used in {with_events} configurations only");
    eprintln!("largest difference from Monte Carlo: {worst_mc}");
}

#[test]
fn points_where_a_blob_meets_the_source() {
    // A blob crossing the source's plane: query points on and next to the curve where it
    // meets y = 0 (moved into the open side as the renderer does), against the tree without
    // events and Monte Carlo.
    let tris = blob(DVec3::new(0.0, 0.1, 0.0), 0.2, 2, 0.1);
    let topo = MeshTopology::build(&tris, has_area);
    let tri = |i: u32| tris[i as usize];
    let hemi = Hemisphere::new(2);
    let delta = 0.5;
    let p = AoParams { delta, falloff: false, depth: DepthLimit::Sphere, weighting: Default::default() };
    // Where the blob crosses y = 0 along +x: bisect on the first hit from below.
    let mut lo = 0.0f64;
    let mut hi = 0.5f64;
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if first_hit(&tris, DVec3::new(m, -1.0, 0.0), DVec3::Y) < 1.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    for &dx in &[1e-7, 1e-4, 1e-2] {
        let x = DVec3::new(hi + dx, 0.0, 0.0);
        let src = source(x, 0.01);
        let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
        let mut ev = VisibilityTree::with_mesh(&src, DVec3::Y, delta, occ(), 3, &topo, &tri);
        let mut plain = VisibilityTree::new(&src, DVec3::Y, delta, occ(), 5);
        plain.set_mesh_events(false);
        let a = ev.occlusion(x, &p, &hemi);
        let b = plain.occlusion(x, &p, &hemi);
        let mc = monte_carlo(&tris, x, delta, false, 64, 9);
        assert!((a - b).abs() < 1e-6, "dx {dx}: events {a}, without {b}");
        assert!((a - mc).abs() < 0.02, "dx {dx}: exact {a}, Monte Carlo {mc}");
        ev.validate().unwrap();
    }
}
