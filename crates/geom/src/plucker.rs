//! Plücker coordinates of oriented lines (thesis 1.1.3, 1.2.1).
//!
//! The line through `p` then `q` is `(d, m)` with `d = q − p` and `m = p × q`. The side operator
//! `side(a, b) = m_a · d_b + d_a · m_b` is zero iff the lines meet (or are parallel); its sign
//! tells how `b` turns around `a`. A line stabs a convex polygon iff its side with every edge line
//! (edges taken in order) has one sign. A line is also a hyperplane of Plücker space (the lines
//! whose side with it is zero); its orientation is reversed by negating both parts.

use glam::DVec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PluckerLine {
    pub d: DVec3,
    pub m: DVec3,
}

impl PluckerLine {
    /// The oriented line through `p` then `q`.
    #[inline]
    pub fn through(p: DVec3, q: DVec3) -> Self {
        PluckerLine { d: q - p, m: p.cross(q) }
    }

    /// The side operator `side(self, other)`; antisymmetric in orientation, symmetric in order.
    #[inline]
    pub fn side(&self, other: &PluckerLine) -> f64 {
        self.m.dot(other.d) + self.d.dot(other.m)
    }

    #[inline]
    pub fn reversed(&self) -> Self {
        PluckerLine { d: -self.d, m: -self.m }
    }

    /// The affine function of `y` (a point of the light) giving `side(self, line(y → x))`:
    /// `side = c − y · w` with `w = m + d × x`, `c = m · x`. Its zero set is the plane through
    /// `x` and this line (Fig. 2.11), and the lines from the light to `x` on its positive side
    /// are those with a positive orientation with respect to this hyperplane.
    #[inline]
    pub fn side_plane_through(&self, x: DVec3) -> (DVec3, f64) {
        (self.m + self.d.cross(x), self.m.dot(x))
    }

    /// A magnitude for the tolerance of side tests: `|d| |m|`-like scale of the line.
    #[inline]
    pub fn magnitude(&self) -> f64 {
        self.d.length() * (self.m.length() + self.d.length())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_operator_is_zero_for_meeting_lines() {
        let a = PluckerLine::through(DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 2.0, 3.0));
        let b = PluckerLine::through(DVec3::new(1.0, 2.0, 3.0), DVec3::new(-4.0, 0.5, 2.0));
        assert!(a.side(&b).abs() < 1e-12);
    }

    #[test]
    fn side_operator_is_antisymmetric_in_orientation() {
        let a = PluckerLine::through(DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0));
        let b = PluckerLine::through(DVec3::new(0.5, -1.0, 1.0), DVec3::new(0.5, 1.0, 1.0));
        let s = a.side(&b);
        assert!(s.abs() > 0.1);
        assert!((a.reversed().side(&b) + s).abs() < 1e-12);
        assert!((a.side(&b.reversed()) + s).abs() < 1e-12);
        assert!((b.side(&a) - s).abs() < 1e-12);
    }

    #[test]
    fn side_plane_through_matches_side_operator() {
        let h = PluckerLine::through(DVec3::new(0.3, 1.0, -0.2), DVec3::new(-0.7, 1.5, 0.9));
        let x = DVec3::new(0.1, -0.4, 0.25);
        let (w, c) = h.side_plane_through(x);
        for y in [DVec3::new(1.0, 3.0, 2.0), DVec3::new(-2.0, 2.5, 0.1)] {
            let direct = h.side(&PluckerLine::through(y, x));
            assert!((direct - (c - y.dot(w))).abs() < 1e-12);
        }
    }

    #[test]
    fn stabbing_line_has_one_sign_with_every_edge() {
        let tri = [DVec3::new(0.0, 0.0, 1.0), DVec3::new(1.0, 0.0, 1.0), DVec3::new(0.0, 1.0, 1.0)];
        let edges: Vec<_> = (0..3).map(|i| PluckerLine::through(tri[i], tri[(i + 1) % 3])).collect();
        let inside = PluckerLine::through(DVec3::new(0.2, 0.2, 0.0), DVec3::new(0.25, 0.2, 2.0));
        let outside = PluckerLine::through(DVec3::new(2.0, 2.0, 0.0), DVec3::new(2.0, 2.0, 2.0));
        let s: Vec<f64> = edges.iter().map(|e| e.side(&inside)).collect();
        assert!(s.iter().all(|v| *v > 0.0) || s.iter().all(|v| *v < 0.0));
        let s: Vec<f64> = edges.iter().map(|e| e.side(&outside)).collect();
        assert!(!(s.iter().all(|v| *v > 0.0) || s.iter().all(|v| *v < 0.0)));
    }
}
