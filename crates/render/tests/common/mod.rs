//! Meshes shared by the integration tests.

use linespace_geom::DVec3;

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
