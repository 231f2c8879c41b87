//! The visibility tree against closed forms and brute-force Monte Carlo ambient occlusion on
//! random triangle soups (interpenetrating, crossing the source's plane and the δ sphere), with
//! `validate()` after every expansion, the ray check, and reuse against no reuse.

use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;
use linespace_visibility::ao::hemisphere::Hemisphere;
use linespace_visibility::ao::{AoParams, DepthLimit, VisibilityTree};
use std::f64::consts::{PI, TAU};

mod common;
use common::monte_carlo;

fn floor() -> Polygon {
    Polygon::from_slice(&[DVec3::new(-1.0, 0.0, -1.0), DVec3::new(1.0, 0.0, 1.0), DVec3::new(1.0, 0.0, -1.0)])
}

fn soup(rng: &mut SplitMix64, n: usize, size: f64) -> Vec<[DVec3; 3]> {
    (0..n)
        .map(|_| {
            let c = DVec3::new(rng.next_f64() * 2.4 - 1.2, rng.next_f64() * 1.2 - 0.2, rng.next_f64() * 2.4 - 1.2);
            let mut v = || c + DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5) * size;
            [v(), v(), v()]
        })
        .collect()
}

fn tree(tris: &[[DVec3; 3]], reach: f64, seed: u64) -> VisibilityTree {
    VisibilityTree::new(&floor(), DVec3::Y, reach, tris.iter().enumerate().map(|(i, t)| (i as u32, *t)), seed)
}

fn params(delta: f64) -> AoParams {
    AoParams { delta, falloff: false, depth: DepthLimit::Sphere, weighting: Default::default() }
}

#[test]
fn empty_scene_is_open() {
    let mut t = tree(&[], 1.0, 1);
    assert_eq!(t.occlusion(DVec3::new(0.3, 0.0, -0.2), &params(1.0), &Hemisphere::new(2)), 0.0);
}

#[test]
fn ceiling_closed_form() {
    // A plane at height h over the point: within δ it covers a cap, AO = 1 − h²/δ².
    let s = 50.0;
    for &(h, delta) in &[(0.3, 1.0), (0.9, 1.0), (0.5, 0.6), (0.2, 5.0)] {
        let tris = [
            [DVec3::new(-s, h, -s), DVec3::new(s, h, -s), DVec3::new(s, h, s)],
            [DVec3::new(-s, h, -s), DVec3::new(s, h, s), DVec3::new(-s, h, s)],
        ];
        for rings in [1, 2, 4] {
            let mut t = tree(&tris, delta, 3);
            let ao = t.occlusion(DVec3::new(0.1, 0.0, 0.2), &params(delta), &Hemisphere::new(rings));
            let want = (1.0 - h * h / (delta * delta)).max(0.0);
            assert!((ao - want).abs() < 1e-6, "h {h} δ {delta} rings {rings}: {ao} vs {want}");
        }
    }
}

#[test]
fn polygon_limit_underestimates_and_converges() {
    let (h, delta, s) = (0.7, 1.0, 50.0);
    let tris = [
        [DVec3::new(-s, h, -s), DVec3::new(s, h, -s), DVec3::new(s, h, s)],
        [DVec3::new(-s, h, -s), DVec3::new(s, h, s), DVec3::new(-s, h, s)],
    ];
    let want = 1.0 - h * h;
    let mut last = 0.0;
    for rings in [2, 4, 8, 16] {
        let mut t = tree(&tris, delta, 3);
        let p = AoParams { delta, falloff: false, depth: DepthLimit::Polygon, weighting: Default::default() };
        let ao = t.occlusion(DVec3::ZERO, &p, &Hemisphere::new(rings));
        assert!(ao <= want + 1e-9 && ao >= last - 1e-9, "rings {rings}: {ao} (exact {want})");
        last = ao;
    }
    assert!(want - last < 0.01, "{last} vs {want}");
}

#[test]
fn random_soups_match_monte_carlo() {
    let mut rng = SplitMix64::new(42);
    let hemi = Hemisphere::new(2);
    let mut worst: f64 = 0.0;
    let mut cut = 0;
    for case in 0..6 {
        let tris = soup(&mut rng, 14, 0.9);
        let delta = [0.5, 0.8, 1.5][case % 3];
        let falloff = case % 2 == 1;
        let mut t = tree(&tris, delta, case as u64);
        t.set_validate_each_expansion(true);
        let mut plain = tree(&tris, delta, 99);
        plain.set_reuse(false);
        plain.set_miss_cutoff(false);
        let p = AoParams { delta, falloff, depth: DepthLimit::Sphere, weighting: Default::default() };
        for k in 0..6 {
            let x = DVec3::new(rng.next_f64() * 1.6 - 0.8, 0.0, rng.next_f64() * 1.6 - 0.8);
            // Keep x inside the floor triangle (x − z ≥ 0 half of the square).
            let x = if x.x < x.z { DVec3::new(x.z, 0.0, x.x) } else { x };
            let ao = t.occlusion(x, &p, &hemi);
            let again = plain.occlusion(x, &p, &hemi);
            assert_eq!(plain.stats().missed_all, 0);
            // With falloff, the weights depend on how the visible polygons are cut (one
            // barycentre per piece), and the chords of the δ-disc arcs by where fragments end:
            // the two trees cut them differently.
            let same = 1e-6;
            assert!((ao - again).abs() < same, "case {case} point {k}: reuse {ao} vs no reuse without miss cut-offs {again}");
            let mc = monte_carlo(&tris, x, delta, falloff, 160, &mut rng);
            let tol = if falloff { 0.01 } else { 0.006 };
            assert!((ao - mc).abs() < tol, "case {case} point {k}: exact {ao} vs MC {mc}");
            worst = worst.max((ao - mc).abs());
            t.validate().unwrap();
            cut += t.stats().missed_all;
            for _ in 0..200 {
                let u = rng.next_f64();
                let phi = TAU * rng.next_f64();
                let d = DVec3::new(u.sqrt() * phi.cos(), (1.0 - u).sqrt(), u.sqrt() * phi.sin());
                t.check_ray(x, d, 1e-7).unwrap();
            }
        }
    }
    eprintln!("worst |exact − MC| = {worst:.2e}");
    assert!(cut > 0, "no fragment missed every occluder of its leaf");
}

#[test]
fn interpenetrating_pair() {
    // Two large triangles crossing each other above the point: the first hit switches along
    // their intersection line; no preprocessing, the depth culling splits them.
    let a = [DVec3::new(-2.0, 0.2, -2.0), DVec3::new(2.0, 0.2, -2.0), DVec3::new(0.0, 0.9, 2.0)];
    let b = [DVec3::new(-2.0, 0.8, -2.0), DVec3::new(2.0, 0.8, -2.0), DVec3::new(0.0, 0.15, 2.0)];
    let tris = [a, b];
    let mut rng = SplitMix64::new(5);
    for seed in 0..4 {
        let mut t = tree(&tris, 1.0, seed);
        t.set_validate_each_expansion(true);
        let x = DVec3::new(0.4, 0.0, 0.1);
        let ao = t.occlusion(x, &AoParams { delta: 1.0, falloff: true, depth: DepthLimit::Sphere, weighting: Default::default() }, &Hemisphere::new(3));
        let mc = monte_carlo(&tris, x, 1.0, true, 200, &mut rng);
        assert!((ao - mc).abs() < 0.005, "seed {seed}: {ao} vs {mc}");
        assert!(t.stats().depth_pieces > 0 || seed > 0);
    }
    let _ = PI;
}


/// A budget below what one query grows: the same AO as the unbounded tree, restarts inside
/// queries (depth pieces dropped with the tree), a lower peak.
#[test]
fn budget_within_a_query_restarts_and_stays_exact() {
    let mut rng = SplitMix64::new(4243);
    let hemi = Hemisphere::new(2);
    let tris = soup(&mut rng, 24, 0.9);
    let p = AoParams { delta: 1.0, falloff: false, depth: DepthLimit::Sphere, weighting: Default::default() };
    let mut free = tree(&tris, 1.0, 1);
    free.set_reuse(false);
    let mut tight = tree(&tris, 1.0, 1);
    tight.set_reuse(false);
    tight.set_budget(tight.bytes() + 4096);
    for k in 0..12 {
        let x = DVec3::new(rng.next_f64() * 1.6 - 0.8, 0.0, rng.next_f64() * 1.6 - 0.8);
        let x = if x.x < x.z { DVec3::new(x.z, 0.0, x.x) } else { x };
        let (a, b) = (free.occlusion(x, &p, &hemi), tight.occlusion(x, &p, &hemi));
        // Fragments cut differently end the δ-disc's arc chords elsewhere (as for reuse).
        assert!((a - b).abs() < 1e-6, "point {k}: {a} unbounded vs {b} within budget");
        tight.validate().unwrap();
    }
    let (fs, ts) = (free.stats(), tight.stats());
    assert!(ts.query_restarts > 0, "no restart within a query: {ts:?}");
    assert!(ts.peak_bytes < fs.peak_bytes, "peak {} within budget vs {} unbounded", ts.peak_bytes, fs.peak_bytes);
    eprintln!("restarts {}, peak {} B vs {} B unbounded", ts.query_restarts, ts.peak_bytes, fs.peak_bytes);
}
