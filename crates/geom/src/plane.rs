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

/// The face planes (inside positive) of the convex hull of a few points, by brute force over
/// triples (the shaft has at most a dozen points). Flat sets give their two-sided plane.
pub fn hull_planes(points: &[DVec3], scale: f64) -> Vec<Plane> {
    let tol = 1e-12 * scale;
    let n = points.len();
    let mut planes: Vec<Plane> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let nrm = (points[j] - points[i]).cross(points[k] - points[i]);
                let len = nrm.length();
                if !(len > 1e-12 * scale * scale) {
                    continue;
                }
                let p = Plane::from_point_normal(points[i], nrm / len);
                let (mut above, mut below) = (false, false);
                for q in points {
                    let e = p.eval(*q);
                    above |= e > tol;
                    below |= e < -tol;
                }
                let face = match (above, below) {
                    (true, false) => p,
                    (false, true) => p.flipped(),
                    (false, false) => {
                        // All points coplanar: the hull is flat; keep both sides.
                        planes.push(p.flipped());
                        p
                    }
                    (true, true) => continue,
                };
                if !planes.iter().any(|q| q.n.dot(face.n) > 1.0 - 1e-12 && (q.d - face.d).abs() <= tol) {
                    planes.push(face);
                }
            }
        }
    }
    planes
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn hull_of_cube_corners_has_six_faces() {
        let mut pts = Vec::new();
        for i in 0..8 {
            pts.push(DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64));
        }
        let planes = hull_planes(&pts, 1.0);
        assert_eq!(planes.len(), 6);
        assert!(planes.iter().all(|p| p.eval(DVec3::splat(0.5)) > 0.0));
    }
}
