//! Meshes and query sets shared by the integration tests.
#![allow(dead_code)]

use linespace_geom::polygon::Polygon;
use linespace_geom::DVec3;
use linespace_render::Query;
use linespace_scene::mesh::Mesh;
use linespace_scene::scene::Light;
use linespace_scene::Scene;

/// A triangle soup (no shared vertices, no materials) under a 1 × 1 light of radiance 1 at
/// y = 1 over the origin, facing down.
pub fn under_unit_light(tris: &[[DVec3; 3]]) -> Scene {
    soup_under(tris, &[DVec3::new(-0.5, 1.0, -0.5), DVec3::new(0.5, 1.0, -0.5), DVec3::new(0.5, 1.0, 0.5), DVec3::new(-0.5, 1.0, 0.5)])
}

/// A triangle soup (no shared vertices, no materials) under one light of radiance 1 with
/// these vertices.
pub fn soup_under(tris: &[[DVec3; 3]], light: &[DVec3]) -> Scene {
    let positions: Vec<DVec3> = tris.iter().flatten().copied().collect();
    let triangles: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = Mesh { material: vec![u32::MAX; tris.len()], positions, triangles, ..Default::default() };
    Scene::from_parts(mesh, vec![Light { polygon: Polygon::from_slice(light), radiance: 1.0 }], None)
}

/// An octahedron subdivided `levels` times and pushed onto the sphere (outward winding).
pub fn sphere(centre: DVec3, r: f64, levels: usize) -> Vec<[DVec3; 3]> {
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    let mut tris: Vec<[DVec3; 3]> = vec![[x, y, z], [y, -x, z], [-x, -y, z], [-y, x, z], [y, x, -z], [-x, y, -z], [-y, -x, -z], [x, -y, -z]];
    for _ in 0..levels {
        let mut next = Vec::new();
        for [a, b, c] in tris {
            let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = next;
    }
    tris.into_iter().map(|t| t.map(|v| centre + v * r)).collect()
}

/// A floor square (two triangles, y = 0), a sphere of 32,768 triangles resting on it (its
/// lowest vertex on it), and 2,048 more interpenetrating the first, every seventh face wound
/// the other way. Returns the triangles and where each sphere starts.
pub fn spheres_on_floor() -> (Vec<[DVec3; 3]>, usize, usize) {
    let mut tris = vec![[DVec3::new(-3.0, 0.0, -3.0), DVec3::new(-3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, 3.0)], [DVec3::new(-3.0, 0.0, -3.0), DVec3::new(3.0, 0.0, 3.0), DVec3::new(3.0, 0.0, -3.0)]];
    let s0 = tris.len();
    tris.extend(sphere(DVec3::new(0.0, 0.5, 0.0), 0.5, 6));
    let s1 = tris.len();
    for (k, mut t) in sphere(DVec3::new(0.45, 0.8, 0.3), 0.3, 4).into_iter().enumerate() {
        if k % 7 == 3 {
            t.swap(1, 2);
        }
        tris.push(t);
    }
    (tris, s0, s1)
}

/// Queries on the floor of [`spheres_on_floor`]: an `n × n` grid over the square of half-size
/// `half` around the contact.
pub fn floor_grid(n: usize, half: f64, q: &mut Vec<Query>) {
    for i in 0..n {
        for j in 0..n {
            let p = DVec3::new(-half + 2.0 * half * (i as f64 + 0.41) / n as f64, 0.0, -half + 2.0 * half * (j as f64 + 0.57) / n as f64);
            q.push(Query { triangle: if p.z > p.x { 0 } else { 1 }, position: p, normal: DVec3::Y });
        }
    }
}

/// Queries on every `step`-th triangle of `range`: at its first vertex, on its first edge and
/// at its centroid, with its normal.
pub fn on_faces(scene: &Scene, range: std::ops::Range<usize>, step: usize, q: &mut Vec<Query>) {
    for t in range.step_by(step) {
        let v = scene.triangle(t);
        let n = (v[1] - v[0]).cross(v[2] - v[0]);
        for p in [v[0], 0.5 * (v[0] + v[1]), (v[0] + v[1] + v[2]) / 3.0] {
            q.push(Query { triangle: t as u32, position: p, normal: n });
        }
    }
}
