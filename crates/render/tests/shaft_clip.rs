//! Occluders clipped to each tree's shaft (`ShadeOptions::clip_to_shaft`) give the values of
//! occluders clipped only by the light's and the receiver's planes, at the points users query:
//! receiver vertices, edge midpoints, the feet of walls standing on the floor, points under
//! large occluders that reach far out of every shaft, and random points.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;
use linespace_render::{shade, Query, ShadeOptions};
use linespace_scene::mesh::Mesh;
use linespace_scene::{Light, Scene};

/// A floor of `n` × `n` squares (two triangles each) on [−1, 1]² at y = 0, facing up.
fn floor(n: usize, tris: &mut Vec<[DVec3; 3]>) {
    let at = |i: usize, j: usize| {
        DVec3::new(
            -1.0 + 2.0 * i as f64 / n as f64,
            0.0,
            -1.0 + 2.0 * j as f64 / n as f64,
        )
    };
    for i in 0..n {
        for j in 0..n {
            tris.push([at(i, j), at(i, j + 1), at(i + 1, j + 1)]);
            tris.push([at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
}

fn scene(seed: u64) -> (Scene, SceneBvh, usize) {
    let mut tris = Vec::new();
    floor(6, &mut tris);
    let floor_tris = tris.len();
    // A long slab across the whole room and beyond, tilted; a wall standing on the floor whose
    // top edge runs far out of the room; a triangle whose edge lies in the light's plane.
    tris.push([
        DVec3::new(-9.0, 0.9, -0.1),
        DVec3::new(9.0, 1.3, -0.3),
        DVec3::new(0.0, 1.1, 9.0),
    ]);
    tris.push([
        DVec3::new(-0.2, 0.0, -5.0),
        DVec3::new(-0.2, 0.0, 5.0),
        DVec3::new(-0.2, 0.7, 0.0),
    ]);
    tris.push([
        DVec3::new(0.3, 2.0, -3.0),
        DVec3::new(0.3, 2.0, 3.0),
        DVec3::new(0.6, 1.4, 0.0),
    ]);
    // A soup of triangles of every size between the floor and the light.
    let mut rng = SplitMix64::new(seed);
    for k in 0..60 {
        let c = DVec3::new(
            rng.next_f64() * 2.4 - 1.2,
            0.2 + rng.next_f64() * 1.6,
            rng.next_f64() * 2.4 - 1.2,
        );
        let r = if k % 4 == 0 { 1.5 } else { 0.15 };
        let mut v = || {
            c + DVec3::new(
                rng.next_f64() - 0.5,
                (rng.next_f64() - 0.5) * 0.3,
                rng.next_f64() - 0.5,
            ) * (2.0 * r)
        };
        tris.push([v(), v(), v()]);
    }
    let positions: Vec<DVec3> = tris.iter().flatten().copied().collect();
    let triangles: Vec<[u32; 3]> = (0..tris.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    let mesh = Mesh {
        material: vec![u32::MAX; tris.len()],
        positions,
        triangles,
        ..Default::default()
    };
    // Emits downwards: (v1 − v0) × (v2 − v0) = −y.
    let light = Light {
        polygon: Polygon::from_slice(&[
            DVec3::new(-0.4, 2.0, -0.3),
            DVec3::new(0.4, 2.0, -0.3),
            DVec3::new(0.4, 2.0, 0.3),
            DVec3::new(-0.4, 2.0, 0.3),
        ]),
        radiance: 1.0,
    };
    let s = Scene::from_parts(mesh, vec![light], None);
    let bvh = SceneBvh::build(&s.triangles());
    (s, bvh, floor_tris)
}

/// Vertices, edge midpoints, centroids and random points of every floor triangle, and points
/// of the wall's foot (x = −0.2, where it touches the floor) given with every floor triangle
/// whose x range holds it — some of them off their triangle, as the Python API allows (the
/// first version clipped those trees all the same: 1.7e-5 of light where the plain tree and
/// Monte Carlo give none).
fn queries(s: &Scene, floor_tris: usize, rng: &mut SplitMix64) -> Vec<Query> {
    let mut q = Vec::new();
    for t in 0..floor_tris {
        let v = s.triangle(t);
        let mut at = |p: DVec3| {
            q.push(Query {
                triangle: t as u32,
                position: p,
                normal: DVec3::Y,
            })
        };
        for k in 0..3 {
            at(v[k]);
            at((v[k] + v[(k + 1) % 3]) * 0.5);
        }
        at((v[0] + v[1] + v[2]) / 3.0);
        for _ in 0..6 {
            let (a, b) = (rng.next_f64(), rng.next_f64());
            let (a, b) = if a + b > 1.0 {
                (1.0 - a, 1.0 - b)
            } else {
                (a, b)
            };
            at(v[0] + (v[1] - v[0]) * a + (v[2] - v[0]) * b);
        }
    }
    for t in 0..floor_tris {
        let v = s.triangle(t);
        let (lo, hi) = (
            v.iter().map(|p| p.x).fold(f64::MAX, f64::min),
            v.iter().map(|p| p.x).fold(f64::MIN, f64::max),
        );
        if lo < -0.2 && hi > -0.2 {
            for k in 0..5 {
                let z = v.iter().map(|p| p.z).fold(f64::MAX, f64::min) + 0.05 * k as f64;
                q.push(Query {
                    triangle: t as u32,
                    position: DVec3::new(-0.2, 0.0, z),
                    normal: DVec3::Y,
                });
            }
        }
    }
    q
}

#[test]
fn shaft_clipped_occluders_give_the_same_values() {
    for seed in 0..4 {
        let (s, bvh, n) = scene(seed);
        let mut rng = SplitMix64::new(100 + seed);
        let q = queries(&s, n, &mut rng);
        let (clip, sc) = shade(&s, &bvh, &q, &ShadeOptions { clip_to_shaft: true, ..Default::default() });
        let (plain, sp) = shade(&s, &bvh, &q, &ShadeOptions::default());
        let scale = plain.iter().fold(0f32, |m, v| m.max(*v));
        assert!(scale > 0.0);
        for (i, (a, b)) in clip.iter().zip(&plain).enumerate() {
            assert!(a.is_finite() && (a - b).abs() <= 1e-6 * scale, "seed {seed}, query {i} at {:?}: clipped {a}, plain {b}", q[i].position);
        }
        // The clip is in effect (the long occluders reach out of every shaft), and only then.
        assert!(sc.shaft_clipped > 0 && sp.shaft_clipped == 0, "seed {seed}: {} and {} occluders clipped", sc.shaft_clipped, sp.shaft_clipped);
    }
}

#[test]
fn narrowed_light_parts_give_the_thesis_values() {
    let mut dropped = 0;
    for seed in 0..4 {
        let (s, bvh, n) = scene(seed);
        let mut rng = SplitMix64::new(200 + seed);
        let mut q = queries(&s, n, &mut rng);
        // Points far off the triangle they are given with (the centroid of the floor triangle
        // across the room), for every other triangle: their trees must keep the thesis's parts.
        for t in (0..n).step_by(2) {
            let v = s.triangle((t + n / 2) % n);
            q.push(Query { triangle: t as u32, position: (v[0] + v[1] + v[2]) / 3.0, normal: DVec3::Y });
        }
        let (narrow, sn) = shade(&s, &bvh, &q, &ShadeOptions::default());
        let (wide, sw) = shade(&s, &bvh, &q, &ShadeOptions { narrow_parts: false, ..Default::default() });
        let scale = wide.iter().fold(0f32, |m, v| m.max(*v));
        assert!(scale > 0.0);
        for (i, (a, b)) in narrow.iter().zip(&wide).enumerate() {
            assert!(a.is_finite() && (a - b).abs() <= 1e-6 * scale, "seed {seed}, query {i} at {:?}: narrowed {a}, wide {b}", q[i].position);
        }
        // Narrowing is in effect (occluders far above small tiles see little of the light), and only then.
        assert!(sn.parts_narrowed > 0 && sw.parts_narrowed == 0, "seed {seed}: {} and {} parts narrowed", sn.parts_narrowed, sw.parts_narrowed);
        assert_eq!(sw.parts_unseen, 0);
        dropped += sn.parts_unseen;
    }
    // Some polytopes hide nothing from their tile and are dropped.
    assert!(dropped > 0, "no polytope dropped");
}
