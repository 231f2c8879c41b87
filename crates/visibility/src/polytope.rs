//! poly(S→O) (thesis 1.4.14, Theorem 2; Algorithm 1).
//!
//! For convex polygons S and O that each lie on one side of the other's support plane, the
//! lines stabbing S and then O form a polytope of Plücker space whose V-rep is the set of lines
//! joining a vertex of S to a vertex of O, and whose H-rep contains the hyperplanes of O's edge
//! lines. Theorem 2: the orientation of all these lines with respect to any hyperplane is that
//! of the V-rep lines when they agree, which is what conservative location relies on.

use linespace_geom::plane::Plane;
use linespace_geom::plucker::PluckerLine;
use linespace_geom::polygon::{Polygon, Side};
use linespace_geom::tolerance::{band_plane, SIDE_REL_EPS};
use linespace_geom::DVec3;
use smallvec::SmallVec;

/// A point closer than this (relative to the configuration's reach) to a line is on it: the
/// plane through the point and the line is then undefined (an occluder touching the point).
pub const ON_LINE_REL_EPS: f64 = 1e-12;

/// Orientation of a polytope's lines with respect to a hyperplane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    Positive,
    Negative,
    Both,
}

/// What [`Polytope::narrow_to_region`] did to a light part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Narrowing {
    /// Left as it was.
    Kept,
    /// Clipped to the lines that can reach the region.
    Narrowed,
    /// No line from the region through O meets the part: the polytope hides nothing there.
    Unseen,
}

/// poly(S→O) for one light part and one (clipped) occluder.
///
/// The V-rep (every line from a vertex of the light part to a vertex of O) is kept implicitly,
/// as the two vertex lists: against a hyperplane `h`, the side of the V-rep line `s → o` is
/// `o · (m_h + d_h × s) − m_h · s`, so a node's per-light-vertex planes are computed once and
/// each V-rep line costs one dot product (see [`SidePlanes`]).
#[derive(Clone, Debug)]
#[repr(C)]
pub struct Polytope {
    /// A bounding sphere of O's vertices, to settle most side tests with one dot product
    /// (first: the fields location reads most share a cache line).
    center: DVec3,
    radius: f64,
    /// The part's vertices on the tree's source polygon (kept in the polytope, beside the
    /// sphere: most location tests of a part read only these). See [`PartOnSource`].
    part_on_source: PartOnSource,
    /// The light part when S was split by O's plane (Fig. 2.13); `None`: the whole light.
    pub part: Option<Box<[DVec3]>>,
    /// O's vertices after clipping.
    pub occ: SmallVec<[DVec3; 4]>,
    /// O's edge lines, oriented so that lines through S then O are positive on each.
    pub hrep: SmallVec<[PluckerLine; 4]>,
    /// Index of the scene triangle O comes from.
    pub source: u32,
    /// Which edges of O (bit k: `hrep[k]`) can be visual events for the tree's light: all of
    /// them unless the tree knows O's mesh neighbours (see `OcclusionTree::with_topology`).
    pub events: u8,
}

/// A light part's vertices on the tree's source polygon: vertex `k` is
/// `(1 − u − v)·s_a + u·s_b + v·s_c` for `(a, b, c) = abc[k]`, `(u, v) = uv[k]` (a vertex, a
/// point of the edge `a → b` with `v = 0`, or a point inside the fan triangle `s_0 s_b s_c` for
/// parts narrowed to a receiver region). `n == 0` when the part is not expressed so (then side
/// planes are computed for its own vertices). See [`Polytope::orientation`].
#[derive(Clone, Copy, Debug, Default)]
pub struct PartOnSource {
    uv: [(f64, f64); PART_ON_SOURCE_MAX],
    abc: [(u8, u8, u8); PART_ON_SOURCE_MAX],
    n: u8,
}

/// A light part is narrowed to a receiver region only when the bound leaves out more than
/// this fraction of the part's bounding box (smaller gains do not pay for the clip).
const NARROW_MIN_GAIN: f64 = 0.75;

/// Parts of at most this many vertices are located from the source's side planes (a convex
/// light of n vertices cut by a plane gives parts of at most n + 1; narrowed to a rectangle,
/// at most n + 4).
const PART_ON_SOURCE_MAX: usize = 8;

impl PartOnSource {
    fn is_empty(&self) -> bool {
        self.n == 0
    }

    fn iter(&self) -> impl Iterator<Item = ((u8, u8, u8), (f64, f64))> + '_ {
        (0..self.n as usize).map(|k| (self.abc[k], self.uv[k]))
    }
}

/// The planes `(m_h + d_h × s, m_h · s)` of a hyperplane `h` for each vertex `s` of a light
/// polygon, with the tolerance of side tests against it.
pub struct SidePlanes {
    /// `(w, c, |w|)` per light vertex.
    pub planes: SmallVec<[(DVec3, f64, f64); 8]>,
    pub tol: f64,
}

impl SidePlanes {
    pub fn new(h: &PluckerLine, light: &[DVec3], scale: f64) -> SidePlanes {
        let planes: SmallVec<[(DVec3, f64, f64); 8]> = light
            .iter()
            .map(|s| {
                let w = h.m + h.d.cross(*s);
                (w, h.m.dot(*s), w.length())
            })
            .collect();
        let mag = planes.iter().map(|(_, c, wl)| wl * scale + c.abs()).fold(0.0, f64::max);
        SidePlanes { planes, tol: SIDE_REL_EPS * mag }
    }
}

impl Polytope {
    /// Algorithm 1 (`create5DOccluder`). `light_part` must lie on one side of O's support plane
    /// and O in front of the light's plane (the caller clips and splits); `whole` says whether
    /// the part is the whole (clipped) light of the tree, `tree_source` (that whole light, as
    /// the tree passes it to [`locate_in_chain`]) is what a part was cut from.
    pub fn new(tree_source: &[DVec3], light_part: &Polygon, whole: bool, occluder: &Polygon, source: u32) -> Polytope {
        // Partial H-representation: O's edge lines.
        let k = occluder.len();
        let mut hrep: SmallVec<[PluckerLine; 4]> =
            (0..k).map(|i| PluckerLine::through(occluder.v[i], occluder.v[(i + 1) % k])).collect();
        // Orientation check: the line between the barycentres must be positive on every edge.
        let l = PluckerLine::through(light_part.centroid(), occluder.centroid());
        let s: f64 = hrep.iter().map(|h| h.side(&l)).sum();
        if s < 0.0 {
            for h in &mut hrep {
                *h = h.reversed();
            }
        }
        let center = occluder.centroid();
        let radius = occluder.v.iter().map(|o| (*o - center).length()).fold(0.0, f64::max);
        let part_on_source = if whole { PartOnSource::default() } else { on_polygon(&light_part.v, tree_source, false) };
        Polytope {
            part: (!whole).then(|| light_part.v.to_vec().into_boxed_slice()),
            part_on_source,
            occ: SmallVec::from_slice(&occluder.v),
            hrep,
            source,
            events: u8::MAX,
            center,
            radius,
        }
    }

    /// The lines from the light part through edge `e` of O (of `k` edges): a polytope whose
    /// "occluder" is the segment (two vertices) and whose one hyperplane is the edge's line,
    /// located like any occluder (Theorem 2 holds for the segment's V-rep too).
    pub fn edge_polytope(&self, e: usize, k: usize) -> Polytope {
        let (a, b) = (self.occ[e], self.occ[(e + 1) % k]);
        let center = (a + b) * 0.5;
        Polytope {
            part: self.part.clone(),
            part_on_source: self.part_on_source,
            occ: SmallVec::from_slice(&[a, b]),
            hrep: SmallVec::from_slice(&[self.hrep[e]]),
            source: self.source,
            events: 1,
            center,
            radius: (b - a).length() * 0.5,
        }
    }

    /// Narrow the light part to the lines that also reach the receiver `region` (beyond the
    /// thesis): a segment from a point r of the region through a point o of O meets the
    /// light's plane inside the convex hull of the projections of O's vertices from the
    /// region's vertices (central projection is affine along each factor), so only the light
    /// inside that hull — here its bounding rectangle on the light's plane, grown by 1e-8 of
    /// `scale` — can be seen through O from the region. Nothing changes when some vertex of O
    /// is not at most 99.9% of the way from the light's plane to every vertex of the region
    /// (the projection would be unbounded or too sensitive), or when the rectangle leaves too
    /// little of the part. Returns whether the part shrank, or that no line from the region
    /// through O meets it (the grown rectangle leaves nothing of the part).
    pub fn narrow_to_region(&mut self, light: &Polygon, light_plane: &Plane, region: &[DVec3], scale: f64) -> Narrowing {
        if region.is_empty() {
            return Narrowing::Kept;
        }
        let sign = if region.iter().map(|r| light_plane.eval(*r)).sum::<f64>() >= 0.0 { 1.0 } else { -1.0 };
        let h = |p: DVec3| sign * light_plane.eval(p);
        let n = light_plane.n * sign;
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for r in region {
            let hr = h(*r);
            for o in &self.occ {
                let ho = h(*o).max(0.0);
                // At most 99.9% of the way from the light's plane to the region: the projection
                // magnifies the region's tolerance (see `region_holds`) at most a thousandfold.
                if !(ho <= hr * (1.0 - 1e-3)) {
                    return Narrowing::Kept;
                }
                let p = *r + (*o - *r) * (hr / (hr - ho));
                let (u, v) = (p.dot(t), p.dot(b));
                lo = [lo[0].min(u), lo[1].min(v)];
                hi = [hi[0].max(u), hi[1].max(v)];
            }
        }
        let eps = 1e-8 * scale;
        let (lo, hi) = ([lo[0] - eps, lo[1] - eps], [hi[0] + eps, hi[1] + eps]);
        let part_v: &[DVec3] = self.part.as_deref().unwrap_or(&light.v);
        // Worth it only when the rectangle leaves out much of the part's bounding box.
        let (mut plo, mut phi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in part_v {
            let (u, v) = (p.dot(t), p.dot(b));
            plo = [plo[0].min(u), plo[1].min(v)];
            phi = [phi[0].max(u), phi[1].max(v)];
        }
        let overlap = |k: usize| (phi[k].min(hi[k]) - plo[k].max(lo[k])).max(0.0);
        let area = (phi[0] - plo[0]) * (phi[1] - plo[1]);
        if !(overlap(0) * overlap(1) < NARROW_MIN_GAIN * area) {
            return Narrowing::Kept;
        }
        let mut q = Polygon { v: part_v.iter().copied().collect() };
        let mut changed = false;
        for (dir, bound) in [(t, lo[0]), (-t, -hi[0]), (b, lo[1]), (-b, -hi[1])] {
            let pl = Plane { n: dir, d: -bound };
            if q.v.iter().all(|v| pl.eval(*v) >= 0.0) {
                continue;
            }
            match q.clip_above_within(&pl, 0.0) {
                Some(c) if c.len() >= 3 => q = c,
                // The rectangle holds every line from the region through O with a margin:
                // none of them meets the part.
                _ => return Narrowing::Unseen,
            }
            changed = true;
        }
        if !changed {
            return Narrowing::Kept;
        }
        self.part_on_source = on_polygon(&q.v, &light.v, true);
        self.part = Some(q.v.into_boxed_slice());
        Narrowing::Narrowed
    }

    /// A sphere holding O's (clipped) vertices: (centre, radius).
    #[inline]
    pub fn bounding_sphere(&self) -> (DVec3, f64) {
        (self.center, self.radius)
    }

    /// The V-representation: the lines from each vertex of the light part to each vertex of O.
    pub fn vrep(&self, light: &[DVec3]) -> Vec<PluckerLine> {
        let part: &[DVec3] = self.part.as_deref().unwrap_or(light);
        part.iter().flat_map(|s| self.occ.iter().map(move |o| PluckerLine::through(*s, *o))).collect()
    }

    /// Where the polytope's lines lie with respect to hyperplane `h`, from the V-rep (Theorem 2).
    /// `planes` are `h`'s side planes for the tree's whole light. Sides within tolerance of zero
    /// do not decide; uncertain cases answer `Both`, which is always safe.
    #[inline]
    pub fn orientation(&self, h: &PluckerLine, planes: &SidePlanes, scale: f64) -> Orientation {
        // Bits of the sides met so far: 1 positive, 2 negative.
        let mut sides = 0u8;
        match &self.part {
            None => {
                for &(w, c, wl) in &planes.planes {
                    sides |= self.sides_from(w, c, wl, planes.tol);
                    if sides == 3 {
                        return Orientation::Both;
                    }
                }
            }
            // A part cut from the source: its vertices' side planes interpolate the source's
            // (w and c are affine in the light vertex; |w| is convex, so the interpolated
            // length bounds it), and the source's tolerance bounds the part's.
            Some(_) if !self.part_on_source.is_empty() => {
                let p = &planes.planes;
                for ((a, b, c), (u, v)) in self.part_on_source.iter() {
                    let ((wa, ca, la), (wb, cb, lb), (wc, cc, lc)) = (p[a as usize], p[b as usize], p[c as usize]);
                    let s = 1.0 - u - v;
                    sides |= self.sides_from(wa * s + wb * u + wc * v, ca * s + cb * u + cc * v, la * s + lb * u + lc * v, planes.tol);
                    if sides == 3 {
                        return Orientation::Both;
                    }
                }
            }
            Some(part) => {
                let own = SidePlanes::new(h, part, scale);
                for &(w, c, wl) in &own.planes {
                    sides |= self.sides_from(w, c, wl, own.tol);
                    if sides == 3 {
                        return Orientation::Both;
                    }
                }
            }
        }
        match sides {
            1 => Orientation::Positive,
            2 => Orientation::Negative,
            _ => Orientation::Both,
        }
    }

    /// The sides (bit 1 positive, bit 2 negative; none within `tol`) of the V-rep lines from
    /// one light vertex, whose side plane is `(w, c)` with `|w| ≤ wl`: first bounded over O's
    /// sphere (one dot product), then vertex by vertex only when the bound straddles zero.
    #[inline(always)]
    fn sides_from(&self, w: DVec3, c: f64, wl: f64, tol: f64) -> u8 {
        let mid = self.center.dot(w) - c;
        let spread = self.radius * wl * (1.0 + 1e-12);
        if mid - spread > tol {
            1
        } else if mid + spread < -tol {
            2
        } else {
            let mut m = 0u8;
            for o in &self.occ {
                let side = o.dot(w) - c;
                m |= (side > tol) as u8 | (((side < -tol) as u8) << 1);
            }
            m
        }
    }

    /// Whether every ray from `x` (on the source) through the convex polygon `frag` passes
    /// through O: lines `x → p` oriented away from the source, as the visibility tree uses.
    #[inline]
    pub fn covers_outward(&self, x: DVec3, frag: &Polygon) -> bool {
        self.hrep.iter().all(|h| {
            let (w, c) = h.side_plane_through(x);
            frag.v.iter().all(|y| c - y.dot(w) < 0.0)
        })
    }

    /// Whether every ray from `x` (on the source) through the convex polygon `frag` misses O by
    /// a margin (rays oriented as for [`Polytope::covers_outward`]): for one of O's edge
    /// hyperplanes every vertex of `frag` lies on the outer side beyond the query's tolerance.
    /// Not when x lies on an edge's line.
    #[inline]
    pub fn misses_outward(&self, x: DVec3, frag: &Polygon, reach: f64) -> bool {
        let mut misses = false;
        for h in &self.hrep {
            let (w, c) = h.side_plane_through(x);
            let wl = w.length();
            if wl <= ON_LINE_REL_EPS * h.d.length() * reach {
                return false;
            }
            let tol = SIDE_REL_EPS * (c.abs() + wl * reach);
            misses |= frag.v.iter().all(|y| c - y.dot(w) > tol);
        }
        misses
    }

    /// Whether every line from the convex fragment `frag` (of the light) to `x` passes through
    /// O (every fragment vertex strictly on the positive side of every edge hyperplane), and
    /// whether the line from the single point `probe` does, in one pass over the edge
    /// hyperplanes (each side plane through `x` computed once): `(whole, probe)`. When x lies
    /// on one of O's edge lines ([`ON_LINE_REL_EPS`] of `reach`), neither: the segments from the light to
    /// x meet O at x only, and they are open there (the query's rule for touching occluders).
    #[inline]
    pub fn covers_and_probe(&self, x: DVec3, frag: &Polygon, probe: DVec3, reach: f64) -> (bool, bool) {
        let (whole, point, _) = self.cover_probe_miss_with::<false>(x, frag, probe, reach);
        (whole, point)
    }

    /// [`Polytope::covers_and_probe`], and whether every line from `frag` to `x` misses O by a
    /// margin: `(whole, probe, misses)`, `misses` when for one of O's edge hyperplanes every
    /// vertex of `frag` is negative beyond the query's tolerance (the side is affine over the
    /// fragment, so then every line from it passes O on the outer side of that edge). Not when
    /// x lies on an edge's line (neither of the others then either).
    #[inline]
    pub fn cover_probe_miss(&self, x: DVec3, frag: &Polygon, probe: DVec3, reach: f64) -> (bool, bool, bool) {
        self.cover_probe_miss_with::<true>(x, frag, probe, reach)
    }

    /// One pass over O's edge planes through x for both: `misses` only when `MISS`.
    #[inline(always)]
    fn cover_probe_miss_with<const MISS: bool>(&self, x: DVec3, frag: &Polygon, probe: DVec3, reach: f64) -> (bool, bool, bool) {
        let (mut whole, mut point, mut misses) = (true, true, false);
        for h in &self.hrep {
            let (w, c) = h.side_plane_through(x);
            let wl = w.length();
            if wl <= ON_LINE_REL_EPS * h.d.length() * reach {
                return (false, false, false);
            }
            point &= c - probe.dot(w) > 0.0;
            let miss_wanted = MISS && !misses;
            if whole || miss_wanted {
                let tol = SIDE_REL_EPS * (c.abs() + wl * reach);
                let (mut all_pos, mut all_neg) = (true, true);
                for y in &frag.v {
                    let s = c - y.dot(w);
                    all_pos &= s > 0.0;
                    all_neg &= s < -tol;
                }
                whole &= all_pos;
                misses |= miss_wanted && all_neg;
            }
            if !whole && !point && (!MISS || misses) {
                break;
            }
        }
        (whole, point, misses)
    }
}

/// A circular cone from `x` around the lines from x through a convex fragment (of the light,
/// or of the hemisphere polygon), `dir` its axis: apex, unit axis, cosine and sine of its
/// half-angle. It passes over the occluders whose bounding spheres lie wholly outside it
/// (every line from x through the fragment, on the fragment's side of x, misses them) with one
/// dot product and two square roots, before their edge planes through x are built (beyond the
/// thesis; the trees' miss cut-offs).
pub struct FragmentCone {
    x: DVec3,
    axis: DVec3,
    cos: f64,
    sin: f64,
}

impl FragmentCone {
    /// `None` when the fragment is seen wider than 60° from the axis (the test would decide
    /// little) or the axis is undefined.
    pub fn new(x: DVec3, frag: &Polygon, dir: DVec3) -> Option<FragmentCone> {
        let axis = dir.try_normalize()?;
        let mut cos = 1.0f64;
        for y in &frag.v {
            let v = *y - x;
            let l = v.length();
            if !(l > 0.0) {
                return None;
            }
            cos = cos.min(axis.dot(v) / l);
        }
        (cos > 0.5).then(|| FragmentCone { x, axis, cos, sin: (1.0 - cos * cos).max(0.0).sqrt() })
    }

    /// Whether the polytope's bounding sphere lies outside the cone by a margin (1e-7 in the
    /// cosine of the angles, far above their rounding): then no line from the fragment to x
    /// meets the occluder. Never for a sphere holding x.
    #[inline]
    pub fn misses(&self, p: &Polytope) -> bool {
        let (c, r) = p.bounding_sphere();
        let v = c - self.x;
        let d2 = v.length_squared();
        let r = r * (1.0 + 1e-9);
        if !(d2 > 4.0 * r * r) {
            return false;
        }
        let d = d2.sqrt();
        let (sin_r, cos_v) = (r / d, self.axis.dot(v) / d);
        let cos_r = (1.0 - sin_r * sin_r).sqrt();
        // The angle from the axis to the sphere's centre beyond the cone's and the sphere's.
        cos_v < self.cos * cos_r - self.sin * sin_r - 1e-7
    }
}

/// The vertices of `part` as points of the convex polygon `source` it was cut from: on its
/// boundary (`(1 − t)·source[a] + t·source[b]`, `b` following `a`), else inside a triangle of
/// its fan ([`in_fan`]; tried first with `fan_first`, for parts narrowed inside the source), or
/// nothing when one of them is farther than 1e-12 of the source's size from both (or the
/// source has more vertices than the index holds, or the part more than [`PART_ON_SOURCE_MAX`]).
fn on_polygon(part: &[DVec3], source: &[DVec3], fan_first: bool) -> PartOnSource {
    let n = source.len();
    if n < 3 || n > u8::MAX as usize || part.len() > PART_ON_SOURCE_MAX {
        return PartOnSource::default();
    }
    let size = source.iter().map(|s| (*s - source[0]).length_squared()).fold(0.0, f64::max).sqrt();
    let tol2 = (1e-12 * size).powi(2);
    let mut out = PartOnSource::default();
    for v in part {
        // A narrowed part's vertices mostly lie inside the source: its fan first.
        if let Some((b, c, u, w)) = fan_first.then(|| in_fan(*v, source, tol2)).flatten() {
            out.uv[out.n as usize] = (u, w);
            out.abc[out.n as usize] = (0, b, c);
            out.n += 1;
            continue;
        }
        let mut best = (f64::INFINITY, 0u8, 0u8, 0.0);
        for a in 0..n {
            let b = if a + 1 == n { 0 } else { a + 1 };
            let (sa, sb) = (source[a], source[b]);
            let e = sb - sa;
            let el = e.length_squared();
            let t = if el > 0.0 { ((*v - sa).dot(e) / el).clamp(0.0, 1.0) } else { 0.0 };
            let (t, p) = if *v == sa {
                (0.0, sa)
            } else if *v == sb {
                (1.0, sb)
            } else {
                (t, sa + e * t)
            };
            let d = (p - *v).length_squared();
            if d < best.0 {
                best = (d, a as u8, b as u8, t);
            }
            if d == 0.0 {
                break;
            }
        }
        let k = out.n as usize;
        if best.0 <= tol2 {
            out.uv[k] = (best.3, 0.0);
            out.abc[k] = (best.1, best.2, best.1);
        } else if let Some((b, c, u, w)) = in_fan(*v, source, tol2) {
            out.uv[k] = (u, w);
            out.abc[k] = (0, b, c);
        } else {
            return PartOnSource::default();
        }
        out.n += 1;
    }
    out
}

/// A point of the convex polygon `source` as `(1 − u − v)·s_0 + u·s_b + v·s_c` in a triangle
/// `s_0 s_b s_c` of its fan (weights clamped to the triangle), when that reproduces it within
/// `sqrt(tol2)`.
fn in_fan(p: DVec3, source: &[DVec3], tol2: f64) -> Option<(u8, u8, f64, f64)> {
    let s0 = source[0];
    for b in 1..source.len() - 1 {
        let (e0, e1, e2) = (source[b] - s0, source[b + 1] - s0, p - s0);
        let (d00, d01, d11, d20, d21) = (e0.dot(e0), e0.dot(e1), e1.dot(e1), e2.dot(e0), e2.dot(e1));
        let den = d00 * d11 - d01 * d01;
        if !(den > 0.0) {
            continue;
        }
        let u = (d11 * d20 - d01 * d21) / den;
        let v = (d00 * d21 - d01 * d20) / den;
        if u < -1e-9 || v < -1e-9 || u + v > 1.0 + 1e-9 {
            continue;
        }
        let (u, v) = (u.max(0.0), v.max(0.0));
        let (u, v) = if u + v > 1.0 { (u / (u + v), v / (u + v)) } else { (u, v) };
        if (s0 + e0 * u + e1 * v - p).length_squared() <= tol2 {
            return Some((b as u8, b as u8 + 1, u, v));
        }
    }
    None
}

/// Algorithms 4 and 8 for one new BSP(RO): locate each polytope of `list` (except `pick`) along
/// the chain of hyperplanes `chain` (RO's edges, in order), conservatively from its V-rep. A
/// polytope goes to the left leaf of every hyperplane it is not entirely positive on, and stops
/// at the first it is entirely negative on; one that passes the whole chain goes to the right
/// leaf (the lines stabbing RO). `source` is the tree's whole source polygon (the light, or the
/// receiver for visibility). Returns the left lists (one per hyperplane), the right list and the
/// number of orientation tests.
pub fn locate_in_chain(
    polytopes: &[Polytope],
    chain: &[PluckerLine],
    source: &[DVec3],
    scale: f64,
    list: &[u32],
    pick: u32,
) -> (Vec<Vec<u32>>, Vec<u32>, u64) {
    let planes: SmallVec<[SidePlanes; 6]> = chain.iter().map(|h| SidePlanes::new(h, source, scale)).collect();
    let mut left: Vec<Vec<u32>> = vec![Vec::new(); chain.len()];
    let mut right = Vec::new();
    let mut tests = 0u64;
    for &o in list {
        if o == pick {
            continue;
        }
        let poly = &polytopes[o as usize];
        let mut through = true;
        for (i, l) in left.iter_mut().enumerate() {
            tests += 1;
            let orient = poly.orientation(&chain[i], &planes[i], scale);
            if orient != Orientation::Positive {
                l.push(o);
            }
            if orient == Orientation::Negative {
                through = false;
                break;
            }
        }
        if through {
            right.push(o);
        }
    }
    (left, right, tests)
}

/// The part of an occluder that can block a segment from the light to a receiver: O clipped
/// to the emitting side of the light's plane and to the upper side of the receiver's plane,
/// nearly parallel geometry within `COPLANAR_REL_EPS` of either plane counting as in it
/// (steeper geometry is clipped by the plane itself). `None` when nothing of area is left.
pub fn clip_occluder(light_plane: &Plane, receiver_plane: &Plane, occluder: &Polygon, scale: f64) -> Option<Polygon> {
    // The coplanar band of both planes (see `COPLANAR_REL_EPS`, `COPLANAR_ANGLE`): nearly
    // parallel occluders are clipped by the band's top, steeper ones by the plane itself.
    let band = linespace_geom::tolerance::COPLANAR_REL_EPS * scale;
    let on = occluder.area_vector();
    // Most occluders lie well above both planes (beyond twice the band and the clipping
    // tolerance, whichever band plane applies): kept as they are, which is what the clips
    // below would give, without building them.
    let clear = |p: &Plane| {
        let nl = p.n.length();
        let margin = 2.0 * (band + linespace_geom::tolerance::PLANE_REL_EPS * scale) * nl;
        occluder.v.iter().all(|v| p.eval(*v) > margin)
    };
    if clear(light_plane) && clear(receiver_plane) {
        let area = on.length();
        return (area > linespace_geom::tolerance::AREA_REL_EPS * scale * scale).then(|| occluder.clone());
    }
    let o = occluder.clip_above(&band_plane(light_plane, on, band), scale)?;
    let o = o.clip_above(&band_plane(receiver_plane, on, band), scale)?;
    // What is left entirely within the band of either plane is part of that plane.
    let within = |p: &Plane| o.v.iter().all(|v| p.eval(*v) <= band * p.n.length());
    if within(light_plane) || within(receiver_plane) {
        return None;
    }
    let area = o.area_vector().length();
    (area > linespace_geom::tolerance::AREA_REL_EPS * scale * scale).then_some(o)
}

/// The polytopes of one occluder against the light, with the degenerate cases handled:
/// O is clipped to the emitting side of the light's plane and to the upper side of the
/// receiver's plane (Fig. 2.14), nearly parallel geometry within `COPLANAR_REL_EPS` of either
/// plane counting as in it (steeper geometry is clipped by the plane itself), and the light is split by O's support plane when that plane
/// crosses it (Fig. 2.13). Returns nothing when no part of O can block a line from the light
/// to the receiver.
pub fn polytopes_for(
    light: &Polygon,
    light_plane: &Plane,
    receiver_plane: &Plane,
    occluder: &Polygon,
    source: u32,
    scale: f64,
    out: &mut Vec<Polytope>,
) {
    let Some(o) = clip_occluder(light_plane, receiver_plane, occluder, scale) else { return };
    let av = o.area_vector();
    let o_plane = Plane::from_point_normal(o.centroid(), av / av.length());
    // The light on one side of O's plane (the common case): the whole light, without a copy.
    let tol = linespace_geom::tolerance::PLANE_REL_EPS * scale * o_plane.n.length();
    // `side_affine` classifies by c − p · w, here d + n · p (what `split_plane` tests).
    if matches!(light.side_affine(-o_plane.n, o_plane.d, tol), Some(Side::Positive | Side::Negative)) {
        out.push(Polytope::new(&light.v, light, true, &o, source));
        return;
    }
    match light.split_plane(&o_plane, scale) {
        (Some(a), Some(b)) => {
            out.push(Polytope::new(&light.v, &a, false, &o, source));
            out.push(Polytope::new(&light.v, &b, false, &o, source));
        }
        (Some(p), None) | (None, Some(p)) => out.push(Polytope::new(&light.v, &p, true, &o, source)),
        (None, None) => {}
    }
}

/// Which side of a face's plane (normal `(occ[1] − occ[0]) × (occ[2] − occ[0])`) every vertex
/// of the polygon `source` lies on: `Some(true)` all strictly positive, `Some(false)` all
/// strictly negative, `None` when the polygon touches or crosses the plane (within
/// `PLANE_REL_EPS` of `scale`). Two faces across an edge that a source sees the same way
/// (their normals made consistent across it) bound no visual event for lines from the source.
pub fn facing(occ: &[DVec3], source: &[DVec3], scale: f64) -> Option<bool> {
    let n = (occ[1] - occ[0]).cross(occ[2] - occ[0]);
    let tol = linespace_geom::tolerance::PLANE_REL_EPS * scale * n.length();
    let (mut pos, mut neg) = (true, true);
    for y in source {
        let v = n.dot(*y - occ[0]);
        pos &= v > tol;
        neg &= v < -tol;
    }
    if pos {
        Some(true)
    } else if neg {
        Some(false)
    } else {
        None
    }
}

/// Whether two faces across an edge bound no visual event: `mine` and `theirs` are their
/// [`facing`] sides from the light and from the viewpoints, `flipped` whether their windings
/// disagree across the edge. Either source seeing both faces from the same side suffices.
pub fn same_side(mine: [Option<bool>; 2], theirs: [Option<bool>; 2], flipped: bool) -> bool {
    (0..2).any(|s| matches!((mine[s], theirs[s].map(|f| f != flipped)), (Some(a), Some(b)) if a == b))
}

/// Whether some line from `x` through the convex fragment `frag` passes through the interior of
/// the segment `a`–`b` (on line `h`), for the event tests of both trees. `frag` lies on
/// `plane`, with `x` strictly on its positive side; `reach` is the query's scale for the
/// tolerance. The fragment must straddle the plane through `x` and `h` by the queries' own
/// split test (so that a split by `h` always divides it, and an edge never splits a fragment
/// twice), and the fragment's chord on that plane must overlap the segment's projection from
/// `x` (its part on the fragment's side of `x`). When `x` lies on `h` (the plane through them
/// is undefined) the answer is `on_line`.
pub fn fragment_meets_segment(x: DVec3, reach: f64, frag: &Polygon, plane: &Plane, h: &PluckerLine, a: DVec3, b: DVec3, on_line: bool) -> bool {
    let (w, c) = h.side_plane_through(x);
    let wl = w.length();
    if wl <= ON_LINE_REL_EPS * h.d.length() * reach {
        return on_line;
    }
    let tol = SIDE_REL_EPS * (c.abs() + wl * reach);
    // The chord: where the fragment's boundary crosses the plane (values c − y · w).
    let f: SmallVec<[f64; 8]> = frag.v.iter().map(|y| c - y.dot(w)).map(|v| if v.abs() <= tol { 0.0 } else { v }).collect();
    if !(f.iter().any(|&v| v > 0.0) && f.iter().any(|&v| v < 0.0)) {
        return false;
    }
    let mut chord: SmallVec<[DVec3; 2]> = SmallVec::new();
    let k = frag.v.len();
    for i in 0..k {
        let (fa, fb) = (f[i], f[(i + 1) % k]);
        if fa == 0.0 {
            chord.push(frag.v[i]);
        } else if (fa > 0.0 && fb < 0.0) || (fa < 0.0 && fb > 0.0) {
            chord.push(frag.v[i] + (frag.v[(i + 1) % k] - frag.v[i]) * (fa / (fa - fb)));
        }
    }
    if chord.len() < 2 {
        return false;
    }
    let (c1, c2) = (chord[0], chord[chord.len() - 1]);
    // The segment's part on the fragment's side of x, projected from x onto the plane.
    let dx = plane.eval(x);
    let (da, db) = (plane.eval(a), plane.eval(b));
    let limit = dx * (1.0 - 1e-12);
    let (mut a, mut b, mut da, mut db) = (a, b, da, db);
    if da >= limit && db >= limit {
        return false;
    }
    if da >= limit {
        let t = (da - limit) / (da - db);
        a += (b - a) * t;
        da = limit;
    } else if db >= limit {
        let t = (db - limit) / (db - da);
        b += (a - b) * t;
        db = limit;
    }
    let project = |p: DVec3, dp: f64| x + (p - x) * (dx / (dx - dp));
    let (pa, pb) = (project(a, da), project(b, db));
    let axis = c2 - c1;
    let len2 = axis.length_squared();
    if !(len2 > 0.0) {
        return false;
    }
    let (ta, tb) = ((pa - c1).dot(axis) / len2, (pb - c1).dot(axis) / len2);
    let (lo, hi) = (ta.min(tb), ta.max(tb));
    let eps = 1e-9;
    lo.max(0.0) < hi.min(1.0) - eps
}

/// The events of `events` (indices; `owners` gives the polytopes on either side of each, the
/// second `u32::MAX` when none) that may cross a cell whose polytopes are `list`: those with a
/// polytope of `list` on either side (a line through an edge's interior is a limit of lines
/// through its faces, so an edge none of whose faces has lines in the cell has none in its
/// interior), without those `drop` rejects. `mark` is scratch of at least `polytopes` entries,
/// left all false.
pub fn events_in_cell(
    mark: &mut Vec<bool>,
    polytopes: usize,
    list: &[u32],
    events: &[u32],
    owners: impl Fn(u32) -> [u32; 2],
    drop: impl Fn([u32; 2]) -> bool,
) -> Vec<u32> {
    if events.is_empty() {
        return Vec::new();
    }
    mark.resize(polytopes, false);
    for &o in list {
        mark[o as usize] = true;
    }
    let out = events
        .iter()
        .copied()
        .filter(|&e| {
            let [a, b] = owners(e);
            !drop([a, b]) && (mark[a as usize] || (b != u32::MAX && mark[b as usize]))
        })
        .collect();
    for &o in list {
        mark[o as usize] = false;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use linespace_geom::rng::SplitMix64;

    fn point(rng: &mut SplitMix64, c: DVec3, r: f64) -> DVec3 {
        c + DVec3::new(
            rng.next_f64() - 0.5,
            rng.next_f64() - 0.5,
            rng.next_f64() - 0.5,
        ) * (2.0 * r)
    }

    /// The fragment cone passes over an occluder only when no ray from x through the fragment
    /// comes near its bounding sphere, and it does pass over many (a test that never decided
    /// would be safe and useless).
    #[test]
    fn fragment_cone_misses_only_spheres_no_ray_meets() {
        let mut rng = SplitMix64::new(11);
        let (mut missed, mut tried) = (0, 0);
        for _ in 0..3000 {
            let x = point(&mut rng, DVec3::ZERO, 0.5);
            let c = DVec3::new(rng.next_f64() - 0.5, 2.0, rng.next_f64() - 0.5);
            let frag = Polygon::from_slice(&[
                c + DVec3::new(-0.1 - 0.3 * rng.next_f64(), 0.0, -0.1),
                c + DVec3::new(0.2, 0.0, -0.1 - 0.3 * rng.next_f64()),
                c + DVec3::new(0.1 + 0.3 * rng.next_f64(), 0.0, 0.2),
                c + DVec3::new(-0.2, 0.0, 0.1 + 0.3 * rng.next_f64()),
            ]);
            let Some(cone) = FragmentCone::new(x, &frag, frag.centroid() - x) else { continue };
            let oc = DVec3::new(3.0 * rng.next_f64() - 1.5, 0.5 + rng.next_f64(), 3.0 * rng.next_f64() - 1.5);
            let size = 0.4 * rng.next_f64();
            let o = Polygon::from_slice(&[point(&mut rng, oc, size), point(&mut rng, oc, size), point(&mut rng, oc, size)]);
            let p = Polytope::new(&frag.v, &frag, true, &o, 0);
            let (centre, r) = p.bounding_sphere();
            tried += 1;
            if !cone.misses(&p) {
                continue;
            }
            missed += 1;
            for _ in 0..200 {
                // A point of the fragment (a convex combination of its vertices), and the ray
                // from x through it: its nearest point to the sphere's centre.
                let w: Vec<f64> = (0..4).map(|_| rng.next_f64()).collect();
                let sum: f64 = w.iter().sum();
                let y = frag.v.iter().zip(&w).fold(DVec3::ZERO, |a, (v, wi)| a + *v * (*wi / sum));
                let d = (y - x).normalize();
                let t = (centre - x).dot(d).max(0.0);
                let gap = (x + d * t - centre).length();
                assert!(gap > r, "a ray from x through the fragment passes {gap} from the centre of a sphere of radius {r}");
            }
        }
        assert!(missed > tried / 10 && missed < tried, "{missed} of {tried} passed over");
    }

    /// A light part's side planes interpolated from the whole light's: whatever it decides,
    /// the part's own V-rep lines agree with (a line decided the other way beyond rounding
    /// would be a located occluder missing from a leaf), and it decides as often as the part's
    /// own side planes do (an interpolation that always answered `Both` would be safe and
    /// useless).
    #[test]
    fn parts_located_from_the_whole_lights_side_planes() {
        let mut rng = SplitMix64::new(7);
        let (mut decided, mut decided_own, mut parts) = (0, 0, 0);
        for _ in 0..4000 {
            // A convex light in the plane y = 2 (a regular polygon of 3 to 8 vertices, skewed).
            let n = 3 + rng.below(6);
            let (sx, sz) = (0.3 + rng.next_f64(), 0.3 + rng.next_f64());
            let light = Polygon {
                v: (0..n)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / n as f64;
                        DVec3::new(sx * a.cos(), 2.0, sz * a.sin())
                    })
                    .collect(),
            };
            // An occluder below the light whose plane crosses it (steep), so the light splits.
            let c = DVec3::new(
                rng.next_f64() - 0.5,
                0.5 + rng.next_f64(),
                rng.next_f64() - 0.5,
            );
            let o = Polygon::from_slice(&[
                point(&mut rng, c, 0.4),
                point(&mut rng, c, 0.4),
                point(&mut rng, c, 0.4),
            ]);
            let av = o.area_vector();
            if av.length() < 1e-3 {
                continue;
            }
            let plane = Plane::from_point_normal(o.centroid(), av.normalize());
            let (Some(a), Some(b)) = light.split_plane(&plane, 4.0) else {
                continue;
            };
            for part in [a, b] {
                parts += 1;
                let p = Polytope::new(&light.v, &part, false, &o, 0);
                // Parts of more vertices than the inline record holds use their own planes.
                assert!(
                    !p.part_on_source.is_empty() || part.len() > PART_ON_SOURCE_MAX,
                    "a part of the light not found on its boundary"
                );
                let slow = Polytope {
                    part_on_source: PartOnSource::default(),
                    ..p.clone()
                };
                let lines = p.vrep(&light.v);
                for _ in 0..4 {
                    // The hyperplane of a random line near the occluder (often straddling).
                    let h = PluckerLine::through(point(&mut rng, c, 0.6), point(&mut rng, c, 0.6));
                    let planes = SidePlanes::new(&h, &light.v, 4.0);
                    let fast = p.orientation(&h, &planes, 4.0);
                    let own = slow.orientation(&h, &planes, 4.0);
                    let worst = lines
                        .iter()
                        .map(|l| h.side(l))
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
                            (lo.min(s), hi.max(s))
                        });
                    let eps = 1e-12 * (h.d.length() + h.m.length()) * 16.0;
                    match fast {
                        Orientation::Positive => {
                            assert!(worst.0 > -eps, "positive, but a V-rep line at {}", worst.0)
                        }
                        Orientation::Negative => {
                            assert!(worst.1 < eps, "negative, but a V-rep line at {}", worst.1)
                        }
                        Orientation::Both => {}
                    }
                    if fast != Orientation::Both {
                        assert_eq!(
                            fast, own,
                            "the interpolated and the part's own side planes disagree"
                        );
                        decided += 1;
                    }
                    decided_own += (own != Orientation::Both) as usize;
                }
            }
        }
        assert!(parts > 1000, "only {parts} split lights");
        assert!(
            decided as f64 >= 0.98 * decided_own as f64 && decided > 1000,
            "interpolated decided {decided}, own {decided_own}"
        );
    }

    /// A light part narrowed to a receiver region keeps every line from the region through the
    /// occluder to the light (sampled; a polytope found unseen has none), is located from the
    /// light's side planes through its fan weights, and never claims a side a V-rep line of
    /// the narrowed part is not on.
    #[test]
    fn narrowed_parts_keep_every_line_that_reaches_the_region() {
        let mut rng = SplitMix64::new(11);
        let (mut narrowed, mut decided, mut unseen) = (0, 0, 0);
        let inside = |p: DVec3, poly: &[DVec3], tol: f64| {
            let n = Polygon { v: poly.iter().copied().collect() }.area_vector().normalize();
            (0..poly.len()).all(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                n.cross(b - a).normalize().dot(p - a) >= -tol
            })
        };
        for _ in 0..2000 {
            let (sx, sz) = (0.5 + rng.next_f64() * 3.0, 0.5 + rng.next_f64());
            let light = Polygon::from_slice(&[
                DVec3::new(-sx, 2.0, -sz),
                DVec3::new(-sx, 2.0, sz),
                DVec3::new(sx, 2.0, sz),
                DVec3::new(sx, 2.0, -sz),
            ]);
            let plane = Plane::from_point_normal(DVec3::new(0.0, 2.0, 0.0), light.area_vector().normalize());
            let rc = DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.0, rng.next_f64() * 2.0 - 1.0);
            let rs = 0.05 + 0.3 * rng.next_f64();
            let region = [rc + DVec3::new(-rs, 0.0, -rs), rc + DVec3::new(rs, 0.0, -rs), rc + DVec3::new(rs, 0.0, rs), rc + DVec3::new(-rs, 0.0, rs)];
            let c = DVec3::new(rng.next_f64() * 2.0 - 1.0, 0.3 + 1.4 * rng.next_f64(), rng.next_f64() * 2.0 - 1.0);
            let o = Polygon::from_slice(&[point(&mut rng, c, 0.25), point(&mut rng, c, 0.25), point(&mut rng, c, 0.25)]);
            if o.area_vector().length() < 1e-4 || o.v.iter().any(|v| v.y <= 0.01 || v.y >= 1.99) {
                continue;
            }
            let mut p = Polytope::new(&light.v, &light, true, &o, 0);
            let sample = |rng: &mut SplitMix64| {
                // A segment from a random point of the region through a random point of O, to
                // the light's plane.
                let (u, v) = (rng.next_f64(), rng.next_f64());
                let r = region[0] + (region[1] - region[0]) * u + (region[3] - region[0]) * v;
                let (a, b) = (rng.next_f64(), rng.next_f64());
                let (a, b) = if a + b > 1.0 { (1.0 - a, 1.0 - b) } else { (a, b) };
                let q = o.v[0] + (o.v[1] - o.v[0]) * a + (o.v[2] - o.v[0]) * b;
                r + (q - r) * ((2.0 - r.y) / (q.y - r.y))
            };
            match p.narrow_to_region(&light, &plane, &region, 4.0) {
                Narrowing::Kept => continue,
                Narrowing::Unseen => {
                    unseen += 1;
                    for _ in 0..200 {
                        let hit = sample(&mut rng);
                        assert!(!inside(hit, &light.v, -1e-9), "dropped, but a line from the region through O meets the light");
                    }
                    continue;
                }
                Narrowing::Narrowed => {}
            }
            narrowed += 1;
            let part: Vec<DVec3> = p.part.as_deref().unwrap().to_vec();
            assert!(!p.part_on_source.is_empty(), "a narrowed part without fan weights");
            for _ in 0..200 {
                let hit = sample(&mut rng);
                if inside(hit, &light.v, 0.0) {
                    assert!(inside(hit, &part, 1e-9), "a line from the region through O meets the light outside the narrowed part");
                }
            }
            let lines = p.vrep(&light.v);
            for _ in 0..4 {
                let h = PluckerLine::through(point(&mut rng, c, 0.6), point(&mut rng, c, 0.6));
                let planes = SidePlanes::new(&h, &light.v, 4.0);
                let (lo, hi) = lines.iter().map(|l| h.side(l)).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s), hi.max(s)));
                let eps = 1e-12 * (h.d.length() + h.m.length()) * 16.0;
                match p.orientation(&h, &planes, 4.0) {
                    Orientation::Positive => assert!(lo > -eps, "positive, but a V-rep line at {lo}"),
                    Orientation::Negative => assert!(hi < eps, "negative, but a V-rep line at {hi}"),
                    Orientation::Both => continue,
                }
                decided += 1;
            }
        }
        assert!(narrowed > 300 && decided > 300 && unseen > 20, "narrowed {narrowed}, decided {decided}, unseen {unseen}");
    }
}
