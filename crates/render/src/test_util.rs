//! Helpers shared by the crate's unit tests.

use linespace_geom::DVec3;

/// A small deterministic generator (the tests need no crate for it).
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    pub(crate) fn f(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    pub(crate) fn v(&mut self, lo: DVec3, hi: DVec3) -> DVec3 {
        lo + (hi - lo) * DVec3::new(self.f(), self.f(), self.f())
    }
}

/// An octahedron subdivided `levels` times and pushed onto the sphere of centre `c`, radius
/// `r` (outward winding).
pub(crate) fn sphere(c: DVec3, r: f64, levels: u32) -> Vec<[DVec3; 3]> {
    let (px, nx, py, ny, pz, nz) = (DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z);
    let mut t = vec![[px, py, pz], [pz, py, nx], [nx, py, nz], [nz, py, px], [px, pz, ny], [pz, nx, ny], [nx, nz, ny], [nz, px, ny]];
    for _ in 0..levels {
        t = t
            .into_iter()
            .flat_map(|[a, b, d]| {
                let m = |p: DVec3, q: DVec3| ((p + q) * 0.5).normalize();
                let (ab, bd, da) = (m(a, b), m(b, d), m(d, a));
                [[a, ab, da], [ab, b, bd], [da, bd, d], [ab, bd, da]]
            })
            .collect();
    }
    t.into_iter().map(|v| v.map(|p| c + p * r)).collect()
}
