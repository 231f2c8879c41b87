//! Runs split into work units (`ShadeOptions::units`) assemble into the whole run bit for bit,
//! and warm trees (`ShadeOptions::warm`) are reused across frames with the same values to
//! rounding.

use linespace_geom::bvh::SceneBvh;
use linespace_render::ao::{ambient_occlusion, AoOptions};
use linespace_render::camera::{primary_hits, CameraFrame};
use linespace_render::plan::{plan, Mode};
use linespace_render::warm::{TreeCache, Warm};
use linespace_render::{shade, Method, Query, ShadeOptions};
use linespace_scene::Scene;
use std::sync::Arc;

fn cornell() -> (Scene, SceneBvh) {
    let s = Scene::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/cornell/cornell.toml"))).expect("scene");
    let bvh = SceneBvh::build(&s.triangles());
    (s, bvh)
}

fn camera_queries(s: &Scene, bvh: &SceneBvh, w: u32, h: u32, eye_shift: f64) -> Vec<Query> {
    let mut cam = s.camera.clone().expect("camera");
    cam.eye.x += eye_shift;
    let frame = CameraFrame::new(&cam, w, h);
    primary_hits(s, bvh, &frame).into_iter().flatten().map(|h| Query { triangle: h.triangle, position: h.position, normal: h.normal }).collect()
}

/// Split the plan's units over `parts` workers (round robin), run each part, assemble by unit.
fn assembled(run: impl Fn(&ShadeOptions) -> Vec<f32>, unit_of: &[u32], n_units: usize, parts: usize, base: &ShadeOptions) -> Vec<f32> {
    let mut out = vec![f32::NAN; unit_of.len()];
    for p in 0..parts {
        let mine: Vec<u32> = (0..n_units as u32).filter(|u| *u as usize % parts == p).collect();
        let opts = ShadeOptions { units: Some(Arc::new(mine.clone())), ..base.clone() };
        let v = run(&opts);
        for (i, u) in unit_of.iter().enumerate() {
            if *u as usize % parts == p {
                out[i] = v[i];
            }
        }
    }
    out
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn soft_shadow_parts_assemble_bit_for_bit() {
    let (s, bvh) = cornell();
    let q = camera_queries(&s, &bvh, 48, 48, 0.0);
    for method in [Method::Exact, Method::Stochastic { samples: 16 }] {
        let base = ShadeOptions { method, ..Default::default() };
        let (whole, _) = shade(&s, &bvh, &q, &base);
        let p = plan(&s, &bvh, &q, Mode::Shadows, &base);
        assert_eq!(p.unit_of.len(), whole.len());
        assert!(p.units.len() >= 2, "{} units", p.units.len());
        let total: u64 = p.units.iter().map(|u| u.points as u64).sum();
        assert_eq!(total as usize, whole.len(), "every entry in one unit");
        for parts in [2, 3] {
            let got = assembled(|o| shade(&s, &bvh, &q, o).0, &p.unit_of, p.units.len(), parts, &base);
            assert_eq!(bits(&got), bits(&whole), "{method:?}, {parts} parts");
        }
    }
}

#[test]
fn ambient_occlusion_parts_assemble_bit_for_bit() {
    let (s, bvh) = cornell();
    let q = camera_queries(&s, &bvh, 40, 40, 0.0);
    let a = AoOptions::from(s.ao.as_ref().expect("ao"));
    for method in [Method::Exact, Method::Aov, Method::Stochastic { samples: 16 }] {
        let base = ShadeOptions { method, ..Default::default() };
        let (whole, _) = ambient_occlusion(&s, &bvh, &q, &a, &base);
        let p = plan(&s, &bvh, &q, Mode::Ao(&a), &base);
        assert_eq!(p.unit_of.len(), whole.len());
        let got = assembled(|o| ambient_occlusion(&s, &bvh, &q, &a, o).0, &p.unit_of, p.units.len(), 3, &base);
        assert_eq!(bits(&got), bits(&whole), "{method:?}");
    }
}

#[test]
fn warm_trees_are_reused_and_agree_with_cold() {
    let (s, bvh) = cornell();
    let cache = Arc::new(TreeCache::new(2, usize::MAX));
    let f1 = camera_queries(&s, &bvh, 40, 40, 0.0);
    let f2 = camera_queries(&s, &bvh, 40, 40, 0.05);
    let warm = |frame| ShadeOptions { warm: Some(Warm { cache: cache.clone(), frame }), ..Default::default() };
    let (_, s1) = shade(&s, &bvh, &f1, &warm(1));
    assert_eq!(s1.trees_warm, 0);
    let built = cache.stats().built;
    assert!(built > 0 && cache.stats().trees as u64 == built);
    let (v2, s2) = shade(&s, &bvh, &f2, &warm(2));
    assert!(s2.trees_warm > 0, "frame 2 reused no tree");
    assert_eq!(cache.stats().reused, s2.trees_warm as u64);
    let (cold, _) = shade(&s, &bvh, &f2, &ShadeOptions::default());
    let scale = cold.iter().fold(0f32, |m, v| m.max(*v));
    for (w, c) in v2.iter().zip(&cold) {
        assert!((w - c).abs() <= 1e-5 * scale, "warm {w} cold {c}");
    }
    // Deterministic: the same frame sequence on a fresh cache gives the same bits.
    let again = Arc::new(TreeCache::new(2, usize::MAX));
    let w2 = |frame| ShadeOptions { warm: Some(Warm { cache: again.clone(), frame }), ..Default::default() };
    shade(&s, &bvh, &f1, &w2(1));
    assert_eq!(bits(&shade(&s, &bvh, &f2, &w2(2)).0), bits(&v2));
    // Trees unused for more than keep_frames frames are dropped.
    shade(&s, &bvh, &f1[..1], &warm(6));
    assert!(cache.stats().evicted_age > 0);
    // Other options empty the cache.
    let seed = ShadeOptions { seed: 7, ..warm(7) };
    shade(&s, &bvh, &f1, &seed);
    assert_eq!(cache.stats().cleared, 1);
}

#[test]
fn warm_cache_keeps_to_its_budget() {
    let (s, bvh) = cornell();
    let q = camera_queries(&s, &bvh, 40, 40, 0.0);
    let run = |budget| {
        let cache = Arc::new(TreeCache::new(2, budget));
        shade(&s, &bvh, &q, &ShadeOptions { warm: Some(Warm { cache: cache.clone(), frame: 1 }), ..Default::default() });
        cache.stats()
    };
    // The frame's trees without a budget, then with half their bytes.
    let all = run(usize::MAX);
    assert!(all.evicted_budget == 0 && all.trees > 2, "{all:?}");
    let half = all.bytes / 2;
    let st = run(half);
    assert!(st.bytes <= half && st.evicted_budget > 0, "{st:?} (budget {half})");
}
