//! Criterion micro-benchmarks of the unions' 2D booleans (`render::boolean`): the light part
//! minus the non-zero region of jagged overlapping loops, by Clipper2 in strips (the
//! default), Clipper2 in one sweep and `i_overlay`, at 8 to 512 loops of 24 vertices (the
//! numbers that chose the engines were replayed overlays and whole runs, ARCHITECTURE.md "Two
//! 2D booleans").

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use linespace_geom::rng::SplitMix64;
use linespace_render::boolean::{Boolean, Engine};

/// `n` star-shaped loops of 24 vertices (radial noise, counter-clockwise) spread over the unit
/// window, sized so that neighbours overlap (as a tessellated silhouette's folds do).
fn loops(n: usize, seed: u64) -> Vec<Vec<[f64; 2]>> {
    let mut rng = SplitMix64::new(seed);
    let r = 0.25 / (n as f64 / 8.0).sqrt();
    (0..n)
        .map(|_| {
            let c = [rng.next_f64() * 2.0 - 1.0, rng.next_f64() * 2.0 - 1.0];
            (0..24)
                .map(|k| {
                    let a = k as f64 / 24.0 * std::f64::consts::TAU;
                    let rr = r * (0.6 + 0.8 * rng.next_f64());
                    [c[0] + rr * a.cos(), c[1] + rr * a.sin()]
                })
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let light = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
    let rect = [-1.5, -1.5, 1.5, 1.5];
    let mut b = Boolean::default();
    for n in [8usize, 32, 128, 512] {
        let l = loops(n, 7 + n as u64);
        for (name, engine) in [("clipper2", Engine::Clipper2), ("clipper2_one_sweep", Engine::Clipper2OneSweep), ("i_overlay", Engine::IOverlay)] {
            c.bench_function(&format!("light_minus_{n}_loops_{name}"), |bch| {
                bch.iter(|| {
                    assert!(b.nonzero_by(engine, rect, Some(&light), black_box(&l)));
                    black_box(b.contours.len())
                })
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
