//! The occlusion tree against brute-force Monte Carlo on random triangle soups (interpenetrating,
//! crossing the light's plane and the receiver's plane), with `validate()` and the line check
//! after every query, and reuse against no reuse.

use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;
use linespace_visibility::occlusion::OcclusionTree;

fn soup(rng: &mut SplitMix64, n: usize) -> Vec<[DVec3; 3]> {
    (0..n)
        .map(|_| {
            let c = DVec3::new(rng.next_f64() * 3.0 - 1.5, rng.next_f64() * 2.4 - 0.2, rng.next_f64() * 3.0 - 1.5);
            let mut v = || c + DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5) * 0.8;
            [v(), v(), v()]
        })
        .collect()
}

fn light() -> Polygon {
    // Emits downwards: (v1 − v0) × (v2 − v0) = −y.
    Polygon::from_slice(&[
        DVec3::new(-0.6, 2.0, -0.4),
        DVec3::new(0.6, 2.0, -0.4),
        DVec3::new(0.6, 2.0, 0.4),
        DVec3::new(-0.6, 2.0, 0.4),
    ])
}

fn segment_hits(tris: &[[DVec3; 3]], a: DVec3, b: DVec3) -> bool {
    let d = b - a;
    tris.iter().any(|t| {
        let e1 = t[1] - t[0];
        let e2 = t[2] - t[0];
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-14 {
            return false;
        }
        let s = a - t[0];
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let t = e2.dot(q) / det;
        u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 1e-9 && t < 1.0 - 1e-9
    })
}

/// Stratified Monte Carlo estimate of ∫ V cos θ dω over the light from `x` (normal +y).
fn monte_carlo(tris: &[[DVec3; 3]], x: DVec3, n: usize, rng: &mut SplitMix64) -> f64 {
    let (x0, x1, z0, z1) = (-0.6, 0.6, -0.4, 0.4);
    let area = (x1 - x0) * (z1 - z0);
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            let u = (i as f64 + rng.next_f64()) / n as f64;
            let v = (j as f64 + rng.next_f64()) / n as f64;
            let y = DVec3::new(x0 + u * (x1 - x0), 2.0, z0 + v * (z1 - z0));
            let d = y - x;
            let r2 = d.length_squared();
            let cos_x = d.y / r2.sqrt();
            let cos_y = d.y / r2.sqrt();
            if cos_x > 0.0 && !segment_hits(tris, x, y) {
                sum += cos_x * cos_y / r2;
            }
        }
    }
    sum * area / (n * n) as f64
}

#[test]
fn tree_matches_monte_carlo_and_validates_after_every_query() {
    let mut rng = SplitMix64::new(12345);
    for scene in 0..4 {
        let tris = soup(&mut rng, 25);
        let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
        let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
        let mut tree = OcclusionTree::new(&light(), receiver, 3.0, occ(), scene);
        tree.set_validate_each_expansion(true);
        let mut fresh = OcclusionTree::new(&light(), receiver, 3.0, occ(), scene + 100);
        fresh.set_reuse(false);
        let mut worst: f64 = 0.0;
        for q in 0..24 {
            let x = DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.0, rng.next_f64() * 2.0 - 1.0);
            let e = tree.irradiance_factor(x, DVec3::Y);
            tree.validate().unwrap();
            for _ in 0..20 {
                let y = DVec3::new(rng.next_f64() * 1.2 - 0.6, 2.0, rng.next_f64() * 0.8 - 0.4);
                tree.check_line(y, x).unwrap();
            }
            let e2 = fresh.irradiance_factor(x, DVec3::Y);
            assert!((e - e2).abs() < 1e-9, "reuse {e} vs no reuse {e2}");
            if q % 4 == 0 {
                let mc = monte_carlo(&tris, x, 160, &mut rng);
                worst = worst.max((e - mc).abs());
                assert!((e - mc).abs() < 2e-3, "scene {scene} point {x:?}: exact {e} vs MC {mc}");
            }
        }
        assert!(tree.stats().expansions > 0);
        eprintln!("scene {scene}: worst |exact - MC| = {worst:.2e}, stats {:?}", tree.stats());
    }
}

#[test]
fn random_and_cover_first_choices_agree() {
    let mut rng = SplitMix64::new(777);
    let tris = soup(&mut rng, 40);
    let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
    let mut a = OcclusionTree::new(&light(), receiver, 3.0, occ(), 1);
    let mut b = OcclusionTree::new(&light(), receiver, 3.0, occ(), 2);
    b.set_cover_first(false);
    b.set_validate_each_expansion(true);
    for _ in 0..40 {
        let x = DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.0, rng.next_f64() * 2.0 - 1.0);
        let (ea, eb) = (a.irradiance_factor(x, DVec3::Y), b.irradiance_factor(x, DVec3::Y));
        assert!((ea - eb).abs() < 1e-9, "{ea} vs {eb}");
        for f in a.visible_fragments(x) {
            assert!(f.len() >= 3);
        }
    }
    // The cover-first tree answers fragments that miss every occluder of their leaf without
    // growing it; the random one grows the tree for them (the same values above).
    assert!(a.stats().missed_all > 0 && b.stats().missed_all == 0, "{:?} / {:?}", a.stats(), b.stats());
}

#[test]
fn lazy_location_gives_the_same_tree_for_fewer_tests() {
    let mut rng = SplitMix64::new(99);
    let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    let (mut lazy_tests, mut eager_tests) = (0, 0);
    for scene in 0..3 {
        let tris = soup(&mut rng, 60);
        let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
        let mut lazy = OcclusionTree::new(&light(), receiver, 3.0, occ(), scene);
        lazy.set_validate_each_expansion(true);
        let mut eager = OcclusionTree::new(&light(), receiver, 3.0, occ(), scene);
        eager.set_lazy_location(false);
        for _ in 0..30 {
            let x = DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.0, rng.next_f64() * 2.0 - 1.0);
            let (a, b) = (lazy.visible_fragments(x), eager.visible_fragments(x));
            assert_eq!(a.len(), b.len());
            for (p, q) in a.iter().zip(&b) {
                assert_eq!(p.v[..], q.v[..], "a fragment differs at {x:?}");
            }
            for _ in 0..10 {
                let y = DVec3::new(rng.next_f64() * 1.2 - 0.6, 2.0, rng.next_f64() * 0.8 - 0.4);
                lazy.check_line(y, x).unwrap();
            }
        }
        assert_eq!(lazy.node_count(), eager.node_count());
        assert_eq!(lazy.stats().expansions, eager.stats().expansions);
        lazy_tests += lazy.stats().locate_tests;
        eager_tests += eager.stats().locate_tests;
    }
    assert!(lazy_tests < eager_tests, "lazy {lazy_tests} against eager {eager_tests} location tests");
    eprintln!("location tests: lazy {lazy_tests}, eager {eager_tests}");
}

#[test]
fn visible_fragments_lie_in_the_light_and_add_up() {
    let mut rng = SplitMix64::new(4242);
    let tris = soup(&mut rng, 30);
    let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    let mut tree = OcclusionTree::new(&light(), receiver, 3.0, tris.iter().enumerate().map(|(i, t)| (i as u32, *t)), 3);
    for _ in 0..20 {
        let x = DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.0, rng.next_f64() * 2.0 - 1.0);
        let frags = tree.visible_fragments(x);
        let area: f64 = frags.iter().map(|f| f.area()).sum();
        assert!(area <= light().area() + 1e-12);
        for f in &frags {
            assert!(f.v.iter().all(|p| (p.y - 2.0).abs() < 1e-12 && p.x.abs() <= 0.6 + 1e-12 && p.z.abs() <= 0.4 + 1e-12));
        }
        let e: f64 = frags.iter().map(|f| linespace_geom::lambert::irradiance_factor(f, x, DVec3::Y)).sum();
        assert!((e - tree.irradiance_factor(x, DVec3::Y)).abs() < 1e-12);
    }
}

#[test]
fn unoccluded_light_equals_lambert() {
    let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    let mut tree = OcclusionTree::new(&light(), receiver, 3.0, std::iter::empty::<(u32, [DVec3; 3])>(), 1);
    let x = DVec3::new(0.3, 0.0, -0.2);
    let e = tree.irradiance_factor(x, DVec3::Y);
    let direct = linespace_geom::lambert::irradiance_factor(&light(), x, DVec3::Y);
    assert!((e - direct).abs() < 1e-15);
}

#[test]
fn point_behind_light_gets_nothing() {
    let receiver = Plane::from_point_normal(DVec3::new(0.0, 3.0, 0.0), DVec3::Y);
    let mut tree = OcclusionTree::new(&light(), receiver, 3.0, std::iter::empty::<(u32, [DVec3; 3])>(), 1);
    assert_eq!(tree.irradiance_factor(DVec3::new(0.0, 3.0, 0.0), DVec3::Y), 0.0);
}

/// A budget below what one query grows (here a few KiB, a tree restart every few expansions
/// within each query) gives the same irradiance as the unbounded tree, restarts the tree
/// inside queries, and keeps its peak far below the unbounded one's.
#[test]
fn budget_within_a_query_restarts_and_stays_exact() {
    let mut rng = SplitMix64::new(4242);
    let tris = soup(&mut rng, 60);
    let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
    let mut free = OcclusionTree::new(&light(), receiver, 3.0, occ(), 1);
    free.set_reuse(false);
    let mut tight = OcclusionTree::new(&light(), receiver, 3.0, occ(), 1);
    tight.set_reuse(false);
    let floor = tight.bytes();
    tight.set_budget(floor + 4096);
    for k in 0..30 {
        let x = DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.0, rng.next_f64() * 2.0 - 1.0);
        let (a, b) = (free.irradiance_factor(x, DVec3::Y), tight.irradiance_factor(x, DVec3::Y));
        assert!((a - b).abs() < 1e-9, "point {k}: {a} unbounded vs {b} within budget");
        tight.validate().unwrap();
    }
    let (fs, ts) = (free.stats(), tight.stats());
    assert!(ts.query_restarts > 0, "no restart within a query: {ts:?}");
    assert!(ts.peak_bytes < fs.peak_bytes, "peak {} within budget vs {} unbounded", ts.peak_bytes, fs.peak_bytes);
    eprintln!("restarts {}, peak {} B vs {} B unbounded", ts.query_restarts, ts.peak_bytes, fs.peak_bytes);
}
