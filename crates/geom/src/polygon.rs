//! Small convex polygons in 3D, stored inline (no allocation up to 8 vertices), and their
//! clipping by planes and by the affine functions that the BSP query produces.
//!
//! Vertices are in order; a polygon produced by clipping keeps the order (and so the normal
//! orientation) of its parent. Clipping treats a vertex within a tolerance of the plane as
//! lying on it, so that coplanar and touching configurations give clean results instead of
//! slivers of rounding noise.

use crate::plane::Plane;
use crate::tolerance::PLANE_REL_EPS;
use glam::DVec3;
use smallvec::SmallVec;

pub type Vertices = SmallVec<[DVec3; 8]>;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polygon {
    pub v: Vertices,
}

/// Where a polygon lies with respect to a plane or an affine function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Positive,
    Negative,
    Straddling,
}

impl Polygon {
    pub fn from_slice(v: &[DVec3]) -> Self {
        Polygon { v: SmallVec::from_slice(v) }
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.v.len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.v.is_empty()
    }

    /// `(v1 − v0) × (v2 − v0)`-style area vector (twice the area, Newell-free fan sum).
    pub fn area_vector(&self) -> DVec3 {
        let mut s = DVec3::ZERO;
        if self.v.len() < 3 {
            return s;
        }
        let o = self.v[0];
        for i in 1..self.v.len() - 1 {
            s += (self.v[i] - o).cross(self.v[i + 1] - o);
        }
        s * 0.5
    }

    pub fn area(&self) -> f64 {
        self.area_vector().length()
    }

    pub fn centroid(&self) -> DVec3 {
        let n = self.v.len().max(1) as f64;
        self.v.iter().copied().sum::<DVec3>() / n
    }

    /// Largest absolute coordinate of any vertex (the scale for relative tolerances).
    pub fn max_abs_coord(&self) -> f64 {
        self.v.iter().map(|p| p.abs().max_element()).fold(0.0, f64::max)
    }

    pub fn translated(&self, t: DVec3) -> Polygon {
        Polygon { v: self.v.iter().map(|p| *p + t).collect() }
    }

    /// The part of the polygon on the positive side of `plane` (`n · x + d ≥ 0`). Returns
    /// `None` when no vertex is strictly above the plane (the part has no extent above it).
    /// `scale` sets the tolerance (`PLANE_REL_EPS × scale × |n|`).
    pub fn clip_above(&self, plane: &Plane, scale: f64) -> Option<Polygon> {
        self.clip_above_within(plane, PLANE_REL_EPS * scale * plane.n.length())
    }

    /// [`Polygon::clip_above`] with an absolute tolerance on `n · x + d`: vertices within it of
    /// the plane are on it.
    pub fn clip_above_within(&self, plane: &Plane, tol: f64) -> Option<Polygon> {
        let f: SmallVec<[f64; 8]> = self.v.iter().map(|p| snap(plane.eval(*p), tol)).collect();
        if f.iter().all(|&x| x <= 0.0) {
            return None;
        }
        if f.iter().all(|&x| x >= 0.0) {
            return Some(self.clone());
        }
        let (pos, _) = split_by_values(&self.v, &f, true, false);
        (pos.len() >= 3).then_some(Polygon { v: pos })
    }

    /// Classify the polygon by the affine function `g(y) = c − y · w` without splitting it (the
    /// sides [`Polygon::split_affine`] gives, values within `tol` of zero on the function's
    /// zero set): `None` when every vertex is on it.
    #[inline]
    pub fn side_affine(&self, w: DVec3, c: f64, tol: f64) -> Option<Side> {
        let (mut any_pos, mut any_neg) = (false, false);
        for p in &self.v {
            let g = c - p.dot(w);
            any_pos |= g > tol;
            any_neg |= g < -tol;
        }
        match (any_pos, any_neg) {
            (false, false) => None,
            (true, false) => Some(Side::Positive),
            (false, true) => Some(Side::Negative),
            (true, true) => Some(Side::Straddling),
        }
    }

    /// Whether [`Polygon::side_affine`] is `Negative` (every vertex at or below `tol`, one
    /// below `−tol`), stopping at the first vertex above `tol`: cones test most pieces against
    /// every plane before they split any, and most pieces are inside most planes.
    #[inline]
    pub fn outside_affine(&self, w: DVec3, c: f64, tol: f64) -> bool {
        let mut any_neg = false;
        for p in &self.v {
            let g = c - p.dot(w);
            if g > tol {
                return false;
            }
            any_neg |= g < -tol;
        }
        any_neg
    }

    /// Classify and, if needed, split the polygon by the affine function `g(y) = c − y · w`.
    /// Returns the side, and for `Straddling` the positive and negative parts.
    pub fn split_affine(&self, w: DVec3, c: f64, tol: f64) -> (Side, Option<(Polygon, Polygon)>) {
        let (mut pos, mut neg) = (Polygon::default(), Polygon::default());
        let side = self.split_affine_into(w, c, tol, &mut pos, &mut neg);
        (side, (side == Side::Straddling).then_some((pos, neg)))
    }

    /// [`Polygon::split_affine`] into `pos` and `neg` (cleared first; both left empty unless
    /// the polygon straddles), without moving polygons by value: a BSP query's fragments are
    /// split millions of times.
    pub fn split_affine_into(&self, w: DVec3, c: f64, tol: f64, pos: &mut Polygon, neg: &mut Polygon) -> Side {
        pos.v.clear();
        neg.v.clear();
        let f: SmallVec<[f64; 8]> = self.v.iter().map(|p| snap(c - p.dot(w), tol)).collect();
        let any_pos = f.iter().any(|&x| x > 0.0);
        let any_neg = f.iter().any(|&x| x < 0.0);
        match (any_pos, any_neg) {
            (_, false) => Side::Positive,
            (false, true) => Side::Negative,
            (true, true) => {
                split_by_values_into(&self.v, &f, true, true, &mut pos.v, &mut neg.v);
                Side::Straddling
            }
        }
    }

    /// Replace the vertices by `other`'s (copying only the vertices in use).
    #[inline]
    pub fn assign(&mut self, other: &Polygon) {
        self.v.clear();
        self.v.extend_from_slice(&other.v);
    }

    /// Split by a plane into (above, below) parts, either of which may be empty (fewer than 3
    /// vertices). Used to split the light by an occluder's support plane (Fig. 2.13).
    pub fn split_plane(&self, plane: &Plane, scale: f64) -> (Option<Polygon>, Option<Polygon>) {
        let tol = PLANE_REL_EPS * scale * plane.n.length();
        let f: SmallVec<[f64; 8]> = self.v.iter().map(|p| snap(plane.eval(*p), tol)).collect();
        let any_pos = f.iter().any(|&x| x > 0.0);
        let any_neg = f.iter().any(|&x| x < 0.0);
        match (any_pos, any_neg) {
            (true, false) => (Some(self.clone()), None),
            (false, true) => (None, Some(self.clone())),
            (false, false) => (None, None),
            (true, true) => {
                let (pos, neg) = split_by_values(&self.v, &f, true, true);
                let keep = |v: Vertices| (v.len() >= 3).then_some(Polygon { v });
                (keep(pos), keep(neg))
            }
        }
    }
}

#[inline]
fn snap(x: f64, tol: f64) -> f64 {
    if x.abs() <= tol {
        0.0
    } else {
        x
    }
}

/// Sutherland–Hodgman on precomputed signed values (zero = on the plane, kept on both sides).
fn split_by_values(v: &[DVec3], f: &[f64], want_pos: bool, want_neg: bool) -> (Vertices, Vertices) {
    let mut pos = Vertices::new();
    let mut neg = Vertices::new();
    split_by_values_into(v, f, want_pos, want_neg, &mut pos, &mut neg);
    (pos, neg)
}

/// [`split_by_values`] appending to `pos` and `neg` (no polygon moved by value).
fn split_by_values_into(v: &[DVec3], f: &[f64], want_pos: bool, want_neg: bool, pos: &mut Vertices, neg: &mut Vertices) {
    let n = v.len();
    for i in 0..n {
        let j = if i + 1 == n { 0 } else { i + 1 };
        let (a, fa, b, fb) = (v[i], f[i], v[j], f[j]);
        if fa >= 0.0 && want_pos {
            pos.push(a);
        }
        if fa <= 0.0 && want_neg {
            neg.push(a);
        }
        if (fa > 0.0 && fb < 0.0) || (fa < 0.0 && fb > 0.0) {
            let t = fa / (fa - fb);
            let p = a + (b - a) * t;
            if want_pos {
                pos.push(p);
            }
            if want_neg {
                neg.push(p);
            }
        }
    }
}

/// A stack of polygons, each with a tag, that keeps its entries when they are popped: a push
/// copies only the vertices in use, a pop copies them out. A `Vec` of polygons moves each
/// whole inline buffer (~200 bytes) by value at every push, pop and split.
#[derive(Debug)]
pub struct PolygonStack<T> {
    items: Vec<(T, Polygon)>,
    len: usize,
}

impl<T> Default for PolygonStack<T> {
    fn default() -> Self {
        PolygonStack { items: Vec::new(), len: 0 }
    }
}

impl<T: Copy> PolygonStack<T> {
    /// Live entries.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// A new entry with tag `tag`, its polygon empty, to be filled in place.
    #[inline]
    pub fn push_empty(&mut self, tag: T) -> &mut Polygon {
        if self.len == self.items.len() {
            self.items.push((tag, Polygon::default()));
        }
        let e = &mut self.items[self.len];
        self.len += 1;
        e.0 = tag;
        e.1.v.clear();
        &mut e.1
    }

    /// Push a copy of `p` with tag `tag`.
    #[inline]
    pub fn push(&mut self, tag: T, p: &Polygon) {
        self.push_empty(tag).v.extend_from_slice(&p.v);
    }

    /// Drop the last entry (one just pushed and found empty, say).
    #[inline]
    pub fn pop_discard(&mut self) {
        self.len -= 1;
    }

    /// Pop the last entry into `out`, returning its tag.
    #[inline]
    pub fn pop_into(&mut self, out: &mut Polygon) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        let e = &self.items[self.len];
        out.assign(&e.1);
        Some(e.0)
    }

    /// The live entries' tags, to change in place.
    pub fn tags_mut(&mut self) -> impl Iterator<Item = &mut T> {
        self.items[..self.len].iter_mut().map(|e| &mut e.0)
    }

    /// The live entries, bottom first.
    pub fn iter(&self) -> impl Iterator<Item = &(T, Polygon)> {
        self.items[..self.len].iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Polygon {
        Polygon::from_slice(&[
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ])
    }

    #[test]
    fn outside_affine_is_side_affine_negative() {
        // Planes x = c through, beside and on the unit square's vertices and edges, within and
        // beyond the tolerance: the early exit decides as the full classification does.
        let s = square();
        for c in [-1.0, -1e-9, -1e-13, 0.0, 1e-13, 0.5, 1.0, 1.0 + 1e-13, 2.0] {
            for w in [DVec3::X, -DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Z] {
                let want = s.side_affine(w, c, 1e-12) == Some(Side::Negative);
                assert_eq!(s.outside_affine(w, c, 1e-12), want, "w {w}, c {c}");
            }
        }
        // g = c − x: outside for c ≤ 0 (touching at c = 0), not for a plane through the square.
        assert!(s.outside_affine(DVec3::X, -0.5, 1e-12) && s.outside_affine(DVec3::X, 0.0, 1e-12));
        assert!(!s.outside_affine(DVec3::X, 0.5, 1e-12) && !s.outside_affine(DVec3::X, 1.0, 1e-12));
    }

    #[test]
    fn split_preserves_area() {
        let s = square();
        // g(y) = 0.3 - y.x
        let (side, parts) = s.split_affine(DVec3::X, 0.3, 1e-12);
        assert_eq!(side, Side::Straddling);
        let (p, n) = parts.unwrap();
        assert!((p.area() - 0.3).abs() < 1e-12);
        assert!((n.area() - 0.7).abs() < 1e-12);
        assert!((p.area() + n.area() - s.area()).abs() < 1e-12);
    }

    #[test]
    fn split_into_matches_split_and_the_stack_keeps_copies() {
        let s = square();
        let (mut pos, mut neg) = (Polygon::default(), Polygon::default());
        for (w, c) in [(DVec3::X, 0.3), (DVec3::new(1.0, 1.0, 0.0), 1.0), (DVec3::X, -1.0), (DVec3::Y, 2.0)] {
            let (side, parts) = s.split_affine(w, c, 1e-12);
            assert_eq!(s.split_affine_into(w, c, 1e-12, &mut pos, &mut neg), side);
            match parts {
                Some((p, n)) => assert_eq!((&pos, &neg), (&p, &n)),
                None => assert!(pos.v.is_empty() && neg.v.is_empty()),
            }
        }
        let mut st: PolygonStack<u8> = PolygonStack::default();
        st.push(1, &s);
        st.push_empty(2).v.push(DVec3::ONE);
        st.pop_discard();
        st.push(3, &pos);
        st.tags_mut().for_each(|t| *t += 10);
        assert_eq!(st.iter().map(|e| e.0).collect::<Vec<_>>(), [11, 13]);
        let mut out = Polygon::default();
        assert_eq!(st.pop_into(&mut out), Some(13));
        assert_eq!(out, pos);
        assert_eq!(st.pop_into(&mut out), Some(11));
        assert_eq!(out, s);
        assert!(st.is_empty() && st.pop_into(&mut out).is_none());
        // Entries are reused with their old vertices gone.
        st.push(4, &Polygon::default());
        assert_eq!(st.len(), 1);
        assert!(st.iter().all(|e| e.1.v.is_empty()));
    }

    #[test]
    fn clip_above_drops_coplanar_and_keeps_touching() {
        let s = square();
        assert!(s.clip_above(&Plane::from_point_normal(DVec3::ZERO, DVec3::Z), 1.0).is_none());
        let up = Plane::from_point_normal(DVec3::new(0.0, 0.5, 0.0), DVec3::Y);
        let c = s.clip_above(&up, 1.0).unwrap();
        assert!((c.area() - 0.5).abs() < 1e-12);
        let edge = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
        assert_eq!(s.clip_above(&edge, 1.0).unwrap().area(), 1.0);
    }
}
