//! Planes `n · x + d = 0`. A point is above (positive side) when `n · x + d > 0`.

use glam::DVec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub n: DVec3,
    pub d: f64,
}

impl Plane {
    /// The plane through `p` with normal `n` (not necessarily unit).
    #[inline]
    pub fn from_point_normal(p: DVec3, n: DVec3) -> Self {
        Plane { n, d: -n.dot(p) }
    }

    /// The support plane of a triangle, normal `(b − a) × (c − a)`, normalised when possible.
    pub fn from_triangle(a: DVec3, b: DVec3, c: DVec3) -> Self {
        let n = (b - a).cross(c - a);
        let len = n.length();
        let n = if len > 0.0 { n / len } else { n };
        Self::from_point_normal(a, n)
    }

    #[inline]
    pub fn eval(&self, p: DVec3) -> f64 {
        self.n.dot(p) + self.d
    }

    #[inline]
    pub fn flipped(&self) -> Self {
        Plane { n: -self.n, d: -self.d }
    }

    /// The same plane with a unit normal (unchanged if the normal is zero).
    pub fn normalized(&self) -> Self {
        let len = self.n.length();
        if len > 0.0 {
            Plane { n: self.n / len, d: self.d / len }
        } else {
            *self
        }
    }
}
