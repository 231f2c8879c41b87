//! Criterion micro-benchmarks of the engine's inner steps on a fixed random configuration:
//! tree construction with its first query, a warm query (the tree grown), and Lambert's formula.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;
use linespace_visibility::occlusion::OcclusionTree;

fn setup(n: usize) -> (Polygon, Vec<[DVec3; 3]>) {
    let light = Polygon::from_slice(&[
        DVec3::new(-0.6, 2.0, -0.4),
        DVec3::new(0.6, 2.0, -0.4),
        DVec3::new(0.6, 2.0, 0.4),
        DVec3::new(-0.6, 2.0, 0.4),
    ]);
    let mut rng = SplitMix64::new(99);
    let tris = (0..n)
        .map(|_| {
            let c = DVec3::new(rng.next_f64() * 3.0 - 1.5, rng.next_f64() * 1.6 + 0.2, rng.next_f64() * 3.0 - 1.5);
            let mut v = || c + DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5) * 0.3;
            [v(), v(), v()]
        })
        .collect();
    (light, tris)
}

fn bench(c: &mut Criterion) {
    let floor = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    for n in [100usize, 400] {
        let (light, tris) = setup(n);
        let occ = || tris.iter().enumerate().map(|(i, t)| (i as u32, *t));
        c.bench_function(&format!("tree_new_and_first_query_{n}"), |b| {
            b.iter(|| {
                let mut t = OcclusionTree::new(&light, floor, 3.0, occ(), 1);
                black_box(t.irradiance_factor(DVec3::new(0.1, 0.0, 0.2), DVec3::Y))
            })
        });
        let mut tree = OcclusionTree::new(&light, floor, 3.0, occ(), 1);
        let pts: Vec<DVec3> = (0..256).map(|k| DVec3::new(-0.5 + (k % 16) as f64 / 16.0, 0.0, -0.5 + (k / 16) as f64 / 16.0)).collect();
        for p in &pts {
            tree.irradiance_factor(*p, DVec3::Y);
        }
        let mut k = 0;
        c.bench_function(&format!("warm_query_{n}"), |b| {
            b.iter(|| {
                k = (k + 1) % pts.len();
                black_box(tree.irradiance_factor(pts[k], DVec3::Y))
            })
        });
    }
    c.bench_function("lambert_quad", |b| {
        let (light, _) = setup(0);
        b.iter(|| black_box(linespace_geom::lambert::irradiance_factor(&light, black_box(DVec3::new(0.1, 0.0, 0.2)), DVec3::Y)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
