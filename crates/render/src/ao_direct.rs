//! Ambient occlusion at points answered without a tree, by the union of what lies within δ
//! (beyond the thesis).
//!
//! Without falloff and with the true sphere as depth limit, a ray from x is occluded exactly
//! when it meets some occluder's part within the δ ball, whatever it meets first: a point's
//! occlusion is the measure of the union of the cones from x through those parts, with no
//! depth order. The upper hemisphere is cut into the five faces of the half cube over x's
//! tangent plane (the top and four sides of height 1 at distance 1); per face, each part is
//! clipped to the pyramid from x over the face and projected onto its plane, and the union of
//! the projections is the occluded part seen through that face. As for soft shadows
//! ([`crate::direct::irradiance_union`]), the projections' boundaries are summed as directed
//! edges first: an edge shared by two faces of a mesh seen from the same side appears once
//! each way and cancels (the same vertices, the same arithmetic), so the 2D union
//! ([`crate::boolean`], non-zero winding) sees the silhouettes within δ, the mesh's boundaries, the
//! arcs where the ball cuts the faces and the clipping's edges. Lambert's formula (or the solid
//! angle for uniform weighting) then integrates the union's contours on each face.
//!
//! Occluders are clipped as the trees clip them: to the upper side of the tangent plane with
//! its coplanar band, occluders in a plane through x skipped, and to the ball by
//! [`clip_to_ball`] (the same area-preserving chords). Same values as the tile's tree to
//! rounding and the chords' placement (the tests of this module).

use crate::direct::{add_edge, chain_loops, clip_to_window, orient_positively, outgoing, window_point, window_side, Tagged, UnionScratch};
use linespace_geom::ball::clip_to_ball;
use linespace_geom::lambert::edge_term;
use linespace_geom::meshlet::{Meshlets, WholeTest};
use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::tolerance::{band_plane, AREA_REL_EPS, COPLANAR_REL_EPS, PLANE_REL_EPS};
use linespace_geom::topology::MeshTopology;
use linespace_geom::DVec3;
use linespace_visibility::ao::Weighting;
use linespace_visibility::polytope::ON_LINE_REL_EPS;
use smallvec::SmallVec;
use std::f64::consts::PI;

/// One face of the half cube, in the tangent frame (t, b, n) of the point (x at the origin):
/// its axis `a` (from x to its centre, at distance 1) and in-plane axes `u`, `w` with
/// `u × w = a`, each as a signed axis of that frame; its rectangle in (u, w).
struct CubeFace {
    /// Per homogeneous coordinate (X along u, Y along w, W along a): the frame's axis and sign.
    axes: [(usize, f64); 3],
    lo: [f64; 2],
    hi: [f64; 2],
}

impl CubeFace {
    /// Homogeneous coordinates of the projection from x onto the face's plane of a point in
    /// the tangent frame: its coordinates permuted and signed (no arithmetic, so that a
    /// vertex shared by two parts projects the same way in both).
    #[inline]
    fn hom(&self, p: &[f64; 3]) -> [f64; 3] {
        self.axes.map(|(i, s)| s * p[i])
    }

    /// The direction (tangent frame, not unit) of the face's point (X, Y).
    #[inline]
    fn dir(&self, p: [f64; 2]) -> DVec3 {
        let mut d = [0.0; 3];
        for (k, c) in [p[0], p[1], 1.0].into_iter().enumerate() {
            let (i, s) = self.axes[k];
            d[i] = s * c;
        }
        DVec3::from_array(d)
    }
}

/// The five faces of the half cube over the tangent plane, in the tangent frame (t, b, n) =
/// axes 0, 1, 2: the top (u = t, w = b, a = n) and the four sides (w = n, height 0 to 1).
const HALF_CUBE: [CubeFace; 5] = {
    const fn side(u: (usize, f64), a: (usize, f64)) -> CubeFace {
        CubeFace { axes: [u, (2, 1.0), a], lo: [-1.0, 0.0], hi: [1.0, 1.0] }
    }
    [
        CubeFace { axes: [(0, 1.0), (1, 1.0), (2, 1.0)], lo: [-1.0, -1.0], hi: [1.0, 1.0] },
        // a = t: u = b (b × n = t).
        side((1, 1.0), (0, 1.0)),
        // a = −t: u = −b.
        side((1, -1.0), (0, -1.0)),
        // a = b: u = −t (−t × n = b).
        side((0, -1.0), (1, 1.0)),
        // a = −b: u = t.
        side((0, 1.0), (1, -1.0)),
    ]
};

/// The mesh connectivity [`occlusion_union`] may use: the scene's topology and its triangles.
#[derive(Clone, Copy)]
pub struct Mesh<'a> {
    pub topology: &'a MeshTopology,
    /// The scene's triangle by id, to tell an occluder given as its scene triangle from one
    /// given otherwise (clipped, merged); `None` when every occluder with three vertices is its
    /// scene triangle as it is (the renderer's AO tiles), which saves each point a lookup per
    /// occluder in the scene's arrays (random accesses on a large mesh).
    pub triangle: Option<&'a dyn Fn(u32) -> [DVec3; 3]>,
    /// The scene's meshlets and those whole at the point with their multiple
    /// ([`linespace_geom::meshlet`]; none of their faces among the occluders).
    pub meshlets: Option<(&'a Meshlets, &'a [(u32, i8)])>,
}

/// The test of meshlets whole at every point within `radius` of `centre` on `plane` (the
/// points' tangent plane, unit normal) for [`occlusion_union`] with δ `delta` and tolerance
/// scale `scale`: its thresholds for whole faces (margin above the tangent plane, distance
/// seen edge on, smallest area), doubled, so that a meshlet it takes holds only faces the
/// union would take whole one by one, and a slack far above rounding.
pub fn whole_test(centre: DVec3, radius: f64, plane: Plane, delta: f64, scale: f64) -> WholeTest {
    WholeTest {
        centre,
        radius,
        plane,
        delta,
        margin: 2.0 * whole_margin(scale).1,
        on_line: 2.0 * ON_LINE_REL_EPS * scale,
        min_area: 2.0 * AREA_REL_EPS * scale * scale,
        slack: 1e-9 * scale + 1e-12 * centre.abs().max_element(),
    }
}

/// The tangent plane's coplanar band at tolerance scale `scale`, and the margin above it a
/// whole face's vertices keep.
fn whole_margin(scale: f64) -> (f64, f64) {
    let band = COPLANAR_REL_EPS * scale;
    (band, 2.0 * (band + PLANE_REL_EPS * scale))
}

/// An edge's multiple from a whole face (or meshlet) of multiple `c` and the one across it of
/// multiple `cg`, which runs the edge the same way when `same`.
#[inline]
fn across(c: i32, cg: i8, same: bool) -> i32 {
    c + if same { cg as i32 } else { -(cg as i32) }
}

/// The ambient occlusion at `x` (normal `n`, unit) of the candidate occluders (world
/// coordinates, convex polygons) within `delta`, without falloff, with the true sphere as
/// depth limit: the measure of the union of their cones within δ (see the module's doc).
/// `scale` sets the tolerances (the tile's: its radius plus δ, as its tree's).
///
/// With `mesh`, a scene triangle given as it is, wholly within δ and well above the tangent
/// plane, is *whole*: its projection is its boundary seen from x, +1 or −1 times its edges in
/// the scene's winding (+1 when they wind positively around x: seen from behind). An edge between two
/// whole faces sums both multiples once (through the topology), and only edges whose sum is
/// not zero are kept: chained into closed loops in 3D, each loop is clipped to each face's
/// pyramid (Sutherland–Hodgman keeps the winding number inside a convex window: the loops lie
/// in the open upper hemisphere, where the projection onto the top's plane is one to one and
/// maps the pyramids' planes to lines) and projected. The other occluders' parts are clipped
/// and projected one by one; the two sums meet in the same edge map, where an edge between a
/// whole face and a clipped neighbour cancels as well (the same vertices, the same arithmetic).
#[allow(clippy::too_many_arguments)]
pub fn occlusion_union<V: AsRef<[DVec3]>>(x: DVec3, n: DVec3, occluders: &[(u32, V)], mesh: Option<Mesh>, delta: f64, weighting: Weighting, scale: f64, s: &mut UnionScratch) -> f64 {
    let up = Plane { n, d: 0.0 };
    let t = n.any_orthonormal_vector();
    let b = n.cross(t);
    let local = |p: DVec3| [t.dot(p), b.dot(p), n.dot(p)];
    let (band, margin) = whole_margin(scale);
    let r2 = delta * delta;
    // The parts within δ, x at the origin, and the whole faces.
    s.parts.clear();
    s.whole.clear();
    s.marks.next();
    for (i, (id, v)) in occluders.iter().enumerate() {
        let v = v.as_ref();
        let o3 = Polygon { v: v.iter().map(|p| *p - x).collect() };
        if o3.v.len() < 3 || o3.v.iter().all(|p| n.dot(*p) <= band) {
            continue;
        }
        if let Some(m) = mesh {
            if v.len() == 3 && o3.v.iter().all(|p| p.length_squared() <= r2 && n.dot(*p) > margin) && m.triangle.is_none_or(|t| v[..] == t(*id)[..]) {
                let av = o3.area_vector();
                if !(av.length() > AREA_REL_EPS * scale * scale) || av.normalize_or_zero().dot(-o3.v[0]).abs() <= ON_LINE_REL_EPS * scale {
                    continue;
                }
                // Its projection winds in every face's frame as its vertices do around x
                // (the sign of their determinant, 2·av·p0): positively seen from behind
                // (x on the side opposite its winding's normal).
                s.marks.set(*id, if av.dot(o3.v[0]) > 0.0 { 1 } else { -1 });
                s.whole.push(i as u32);
                continue;
            }
        }
        let av = o3.area_vector();
        let o = if o3.v.iter().all(|p| n.dot(*p) > margin) {
            o3
        } else {
            let Some(c) = o3.clip_above(&band_plane(&up, av, band), scale) else { continue };
            if c.v.iter().all(|p| n.dot(*p) <= band) {
                continue;
            }
            c
        };
        let o = if o.v.iter().all(|p| p.length_squared() <= r2) {
            o
        } else {
            match clip_to_ball(&o, DVec3::ZERO, delta) {
                Some(c) => c,
                None => continue,
            }
        };
        let av = o.area_vector();
        if !(av.length() > AREA_REL_EPS * scale * scale) || av.normalize_or_zero().dot(-o.v[0]).abs() <= ON_LINE_REL_EPS * scale {
            continue;
        }
        s.parts.push(o.v.iter().map(|p| local(*p)).collect());
    }
    let whole_meshlets = mesh.and_then(|m| m.meshlets).filter(|(_, w)| !w.is_empty());
    if s.parts.is_empty() && s.whole.is_empty() && whole_meshlets.is_none() {
        return 0.0;
    }
    // The whole faces' edges left, chained into loops (tangent frame).
    s.loops3.clear();
    if let Some(m) = mesh {
        s.edges3.clear();
        // The whole meshlets' multiples, by meshlet.
        if let Some((_, w)) = whole_meshlets {
            s.meshlet_marks.next();
            for &(k, c) in w {
                s.meshlet_marks.set(k, c);
            }
        }
        let meshlet_mark = |s: &UnionScratch, g: u32| whole_meshlets.and_then(|(ml, _)| s.meshlet_marks.get(ml.of(g)));
        for &i in &s.whole {
            let (id, v) = &occluders[i as usize];
            let v = v.as_ref();
            let c = s.marks.get(*id).expect("marked") as i32;
            for k in 0..3 {
                let e = match m.topology.neighbour(*id, k) {
                    Some((g, same)) => match s.marks.get(g) {
                        // Summed once, from the lower id.
                        Some(_) if g < *id => continue,
                        Some(cg) => across(c, cg, same),
                        // Across a whole meshlet's face: summed here.
                        None => meshlet_mark(s, g).map_or(c, |cg| across(c, cg, same)),
                    },
                    None => c,
                };
                if e != 0 {
                    add_edge3(&mut s.edges3, local(v[k] - x), local(v[(k + 1) % 3] - x), e);
                }
            }
        }
        // The whole meshlets' boundaries: their faces' edges to faces outside them, as the
        // faces would be summed one by one (an edge to a whole face is summed by the face, to
        // another whole meshlet from the lower meshlet).
        if let Some((ml, w)) = whole_meshlets {
            for &(k, c) in w {
                let c = c as i32;
                let vs = ml.vertices(k);
                for e in ml.boundary(k) {
                    let m = if e.across == linespace_geom::topology::NONE {
                        c
                    } else if s.marks.get(e.across).is_some() {
                        continue;
                    } else {
                        let g = ml.of(e.across);
                        match s.meshlet_marks.get(g) {
                            Some(_) if g < k => continue,
                            Some(cg) => across(c, cg, e.same),
                            None => c,
                        }
                    };
                    if m != 0 {
                        add_edge3(&mut s.edges3, local(vs[e.a as usize] - x), local(vs[e.b as usize] - x), m);
                    }
                }
            }
        }
        chain_loops3(s);
    }
    let mut hv: Tagged = SmallVec::new();
    let mut tmp: Tagged = SmallVec::new();
    let mut ring: Vec<[f64; 2]> = Vec::new();
    let mut sum = 0.0;
    let faces = &HALF_CUBE;
    for f in faces {
        s.edges.clear();
        for o in &s.parts {
            // Positive orientation in the face's frame.
            if !clip_project(f, o, &mut hv, &mut tmp, &mut ring) || !orient_positively(&mut ring) {
                continue;
            }
            let k = ring.len();
            for j in 0..k {
                add_edge(&mut s.edges, ring[j], ring[(j + 1) % k], 1);
            }
        }
        for l in &s.loops3 {
            // The loops keep their orientation (it carries the faces' multiples).
            if clip_project(f, l, &mut hv, &mut tmp, &mut ring) {
                let k = ring.len();
                for j in 0..k {
                    add_edge(&mut s.edges, ring[j], ring[(j + 1) % k], 1);
                }
            }
        }
        let total = outgoing(s);
        if total == 0 {
            continue;
        }
        chain_loops(s, f.lo, f.hi, &[]);
        if s.loops.is_empty() {
            continue;
        }
        let m = 0.01;
        let rect = [f.lo[0] - 4.0 * m, f.lo[1] - 4.0 * m, f.hi[0] + 4.0 * m, f.hi[1] + 4.0 * m];
        s.boolean.nonzero(rect, None, &s.loops);
        let contours = s.boolean.contours.iter();
        sum += match weighting {
            Weighting::Cosine => {
                let mut e = DVec3::ZERO;
                for c in contours {
                    let mut prev = f.dir(c[c.len() - 1]).normalize();
                    for p in c {
                        let cur = f.dir(*p).normalize();
                        e += edge_term(prev, cur);
                        prev = cur;
                    }
                }
                // n is the tangent frame's third axis.
                0.5 * e.z.abs() / PI
            }
            Weighting::Uniform => {
                // Signed solid angles of the contours' fans (Van Oosterom and Strackee).
                let mut a = 0.0;
                for c in contours {
                    let p0 = f.dir(c[0]);
                    let l0 = p0.length();
                    for j in 1..c.len() - 1 {
                        let (b, d) = (f.dir(c[j]), f.dir(c[j + 1]));
                        let (lb, ld) = (b.length(), d.length());
                        let num = p0.dot(b.cross(d));
                        let den = l0 * lb * ld + p0.dot(b) * ld + p0.dot(d) * lb + b.dot(d) * l0;
                        a += 2.0 * num.atan2(den);
                    }
                }
                a.abs() / (2.0 * PI)
            }
        };
    }
    sum.min(1.0)
}

/// The closed polyline `pts` (tangent frame) clipped to the pyramid over face `f` (the new
/// vertices put on its sides exactly) and projected, into `ring`; `false` when nothing is left.
fn clip_project(f: &CubeFace, pts: &[[f64; 3]], hv: &mut Tagged, tmp: &mut Tagged, ring: &mut Vec<[f64; 2]>) -> bool {
    hv.clear();
    hv.extend(pts.iter().map(|p| (f.hom(p), 0u8)));
    if hv.iter().all(|h| h.0[2] <= 0.0) || (0..4).any(|k| hv.iter().all(|h| window_side(f.lo, f.hi, k, &h.0) < 0.0)) {
        return false;
    }
    if !clip_to_window(hv, tmp, f.lo, f.hi) || hv.iter().any(|h| !(h.0[2] > 0.0)) {
        return false;
    }
    ring.clear();
    ring.extend(hv.iter().map(|(h, tag)| window_point(f.lo, f.hi, [h[0] / h[2], h[1] / h[2]], *tag)));
    true
}

/// A 3D point (tangent frame) as the key of exact equality (its coordinates' bits), hashed
/// as one word (the standard `[u64; 3]` hash feeds its length and each word to the hasher
/// apart: 7% of the dragon's AO run).
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Key3([u64; 3]);

impl std::hash::Hash for Key3 {
    #[inline]
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        let [a, b, c] = self.0;
        h.write_u64((a.wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29) ^ b).wrapping_mul(0xc2b2_ae3d_27d4_eb4f).rotate_left(31) ^ c);
    }
}

#[inline]
pub(crate) fn key3(p: [f64; 3]) -> Key3 {
    Key3(p.map(|c| (c + 0.0).to_bits()))
}

/// Add the directed edge a → b with multiplicity `m` (stored from the smaller key).
fn add_edge3(edges: &mut Edges3, a: [f64; 3], b: [f64; 3], m: i32) {
    let (ka, kb) = (key3(a), key3(b));
    if ka == kb {
        return;
    }
    let (k, m) = if ka < kb { ((ka, kb), m) } else { ((kb, ka), -m) };
    let e = edges.entry(k).or_insert(0);
    *e += m;
    if *e == 0 {
        edges.remove(&k);
    }
}

/// Directed 3D edges by their keys (smaller first) with their multiplicity.
pub(crate) type Edges3 = std::collections::HashMap<(Key3, Key3), i32, std::hash::BuildHasherDefault<crate::direct::KeyHasher>>;

/// The edges of `s.edges3` chained into closed loops in `s.loops3` (each edge as many times
/// as its multiplicity, in its direction).
fn chain_loops3(s: &mut UnionScratch) {
    let of = |k: Key3| k.0.map(f64::from_bits);
    let mut out: std::collections::HashMap<Key3, SmallVec<[(Key3, u32); 2]>, std::hash::BuildHasherDefault<crate::direct::KeyHasher>> = Default::default();
    for (&(ka, kb), &m) in &s.edges3 {
        if m > 0 {
            out.entry(ka).or_default().push((kb, m as u32));
        } else if m < 0 {
            out.entry(kb).or_default().push((ka, m.unsigned_abs()));
        }
    }
    let pop = crate::direct::pop_edge::<Key3, Key3, _>;
    // In sorted order (starts and ends), so that the loops do not depend on the history of
    // the thread's edge map (see `direct::chain_loops`).
    let mut starts: Vec<Key3> = out.keys().copied().collect();
    starts.sort_unstable();
    for ends in out.values_mut() {
        // Popped from the back: the smallest end first.
        ends.sort_unstable_by(|a, b| b.cmp(a));
    }
    for st in starts {
        while let Some(first) = pop(&mut out, st) {
            let mut l = vec![of(st)];
            let mut cur = first;
            while cur != st {
                l.push(of(cur));
                match pop(&mut out, cur) {
                    Some(next) => cur = next,
                    None => break,
                }
            }
            if l.len() >= 3 {
                s.loops3.push(l);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{sphere, Lcg};
    use linespace_geom::polygon::Vertices;
    use linespace_visibility::ao::hemisphere::Hemisphere;
    use linespace_visibility::ao::{AoParams, DepthLimit, VisibilityTree};

    /// The union at x against the tree of a one-point source at x (the renderer's tile of one
    /// point), both weightings.
    fn check(tris: &[[DVec3; 3]], x: DVec3, n: DVec3, delta: f64, tol: f64) -> f64 {
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        let h = 1e-7 * delta;
        let src = Polygon::from_slice(&[x + (t + b) * h, x + (b - t) * h, x - (t + b) * h, x + (t - b) * h]);
        let occ: Vec<(u32, Vertices)> = tris.iter().enumerate().map(|(i, v)| (i as u32, Vertices::from_slice(v))).collect();
        let scale = h * 2f64.sqrt() + delta;
        let topo = MeshTopology::build(tris, crate::shade::has_plane);
        let mut s = UnionScratch::default();
        let mut worst: f64 = 0.0;
        for weighting in [Weighting::Cosine, Weighting::Uniform] {
            let params = AoParams { delta, falloff: false, depth: DepthLimit::Sphere, weighting };
            let mut tree = VisibilityTree::new(&src, n, delta, occ.iter().map(|(i, v)| (*i, v.clone())), 7);
            let a = tree.occlusion(x, &params, &Hemisphere::new(1));
            let u = occlusion_union(x, n, &occ, None, delta, weighting, scale, &mut s);
            assert!(u.is_finite() && (0.0..=1.0).contains(&u), "union {u} at {x}");
            assert!((a - u).abs() <= tol, "at {x} ({weighting:?}, δ {delta}): tree {a}, union {u}");
            // With the mesh: whole faces by their edges left.
            let w = occlusion_union(x, n, &occ, Some(Mesh { topology: &topo, triangle: Some(&|i| tris[i as usize]), meshlets: None }), delta, weighting, scale, &mut s);
            assert!((a - w).abs() <= tol, "at {x} ({weighting:?}, δ {delta}): tree {a}, union with whole faces {w}");
            worst = worst.max((a - u).abs()).max((a - w).abs());
        }
        worst
    }

    #[test]
    fn agrees_with_the_tree_over_meshes_and_random_triangles() {
        let mut r = Lcg(17);
        // Two interpenetrating subdivided spheres resting on the floor, an open folded sheet
        // with a flipped face, random triangles.
        let mut tris = sphere(DVec3::new(0.0, 0.5, 0.0), 0.5, 3);
        // The second sphere with every seventh face flipped (windings that disagree).
        tris.extend(sphere(DVec3::new(0.45, 0.6, 0.2), 0.35, 2).into_iter().enumerate().map(|(i, [a, b, c])| if i % 7 == 3 { [a, c, b] } else { [a, b, c] }));
        let fold = [DVec3::new(-1.2, 0.0, -0.6), DVec3::new(-0.8, 0.6, -0.6), DVec3::new(-0.8, 0.6, 0.6), DVec3::new(-1.2, 0.0, 0.6), DVec3::new(-0.4, 0.1, 0.6), DVec3::new(-0.4, 0.1, -0.6)];
        tris.extend([[fold[0], fold[1], fold[2]], [fold[0], fold[3], fold[2]], [fold[1], fold[5], fold[4]], [fold[1], fold[2], fold[4]]]);
        for _ in 0..12 {
            let c = r.v(DVec3::new(-1.5, -0.2, -1.5), DVec3::new(1.5, 1.2, 1.5));
            tris.push([c, c + r.v(DVec3::splat(-0.4), DVec3::splat(0.4)), c + r.v(DVec3::splat(-0.4), DVec3::splat(0.4))]);
        }
        let mut worst: f64 = 0.0;
        for delta in [0.1, 0.4, 1.5, 6.0] {
            for k in 0..40 {
                // Floor points: under the spheres, at the contact, in the open.
                let x = if k == 0 { DVec3::new(0.003, 0.0, 0.001) } else { DVec3::new(r.f() * 3.0 - 1.5, 0.0, r.f() * 3.0 - 1.5) };
                worst = worst.max(check(&tris, x, DVec3::Y, delta, 2e-6));
            }
            // Points on the first sphere's surface (the face's centroid, its normal; the face
            // itself is not an occluder of its own points).
            for k in (0..512).step_by(37) {
                let f = tris[k];
                let x = (f[0] + f[1] + f[2]) / 3.0;
                let n = (f[1] - f[0]).cross(f[2] - f[0]).normalize();
                let others: Vec<[DVec3; 3]> = tris.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, t)| *t).collect();
                worst = worst.max(check(&others, x, n, delta, 2e-6));
            }
        }
        eprintln!("worst difference {worst:e}");
    }
}
