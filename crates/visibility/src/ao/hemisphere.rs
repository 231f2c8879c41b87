//! The polygonal representation of hemisphere(x, δ) (thesis 3.3.3, Algorithm 10 line 8).
//!
//! `rings` bands of equal elevation from the horizon to the pole, each cut into `4 · rings`
//! sectors of equal azimuth: `4 · rings²` planar faces (isosceles trapezoids, triangles at the
//! pole) with their vertices on the sphere of radius δ. The cones from x through the faces tile
//! the upper hemisphere of directions exactly (the lowest band's bottom edges lie in the
//! tangent plane), so the tessellation changes directions nowhere; it only approximates the
//! *depth* limit when that limit is the faces themselves ([`super::DepthLimit::Polygon`]).

use linespace_geom::polygon::Polygon;
use linespace_geom::DVec3;
use std::f64::consts::{FRAC_PI_2, TAU};

/// Face directions in the frame (tangent, bitangent, normal), unit length.
#[derive(Clone, Debug)]
pub struct Hemisphere {
    rings: u32,
    faces: Vec<Vec<DVec3>>,
}

impl Hemisphere {
    /// `rings ≥ 1` elevation bands.
    pub fn new(rings: u32) -> Hemisphere {
        let rings = rings.max(1);
        let segs = 4 * rings;
        let dir = |i: u32, j: u32| {
            let el = FRAC_PI_2 * i as f64 / rings as f64;
            let az = TAU * (j % segs) as f64 / segs as f64;
            if i == rings {
                DVec3::Z
            } else {
                DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
            }
        };
        let mut faces = Vec::with_capacity((rings * segs) as usize);
        for i in 0..rings {
            for j in 0..segs {
                let mut f = vec![dir(i, j), dir(i, j + 1), dir(i + 1, j + 1)];
                if i + 1 < rings {
                    f.push(dir(i + 1, j));
                }
                faces.push(f);
            }
        }
        Hemisphere { rings, faces }
    }

    pub fn rings(&self) -> u32 {
        self.rings
    }

    pub fn len(&self) -> usize {
        self.faces.len()
    }

    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }

    /// The faces around `x` with unit normal `n`, radius `radius`, in a frame fixed by `n`.
    pub fn faces_at(&self, x: DVec3, n: DVec3, radius: f64) -> impl Iterator<Item = Polygon> + '_ {
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        self.faces.iter().map(move |f| Polygon { v: f.iter().map(|d| x + (t * d.x + b * d.y + n * d.z) * radius).collect() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use linespace_geom::lambert::irradiance_factor;
    use std::f64::consts::PI;

    #[test]
    fn faces_tile_the_hemisphere() {
        for rings in 1..6 {
            let h = Hemisphere::new(rings);
            assert_eq!(h.len() as u32, 4 * rings * rings);
            let n = DVec3::new(0.3, -0.2, 0.9).normalize();
            let x = DVec3::new(1.0, 2.0, 3.0);
            let total: f64 = h.faces_at(x, n, 2.0).map(|f| irradiance_factor(&f, x, n)).sum();
            assert!((total - PI).abs() < 1e-12, "{rings}: {total}");
            for f in h.faces_at(x, n, 2.0) {
                // Planar faces.
                let p = linespace_geom::plane::Plane::from_triangle(f.v[0], f.v[1], f.v[2]);
                assert!(f.v.iter().all(|v| p.eval(*v).abs() < 1e-12));
            }
        }
    }
}
