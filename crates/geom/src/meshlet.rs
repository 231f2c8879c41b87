//! Meshlets: the scene's triangles in small clusters (the BVH2's subtrees of at most
//! [`MESHLET_MAX`] triangles), each with what lets a query take it as one piece of surface.
//!
//! Ambient occlusion by the union of what lies within δ ([`SceneBvh::query_convex_meshlets`],
//! the renderer's `ao_direct`) counts a face *whole* when it lies within δ of the point, well
//! above its tangent plane and not seen edge on: its projection is then its boundary seen from
//! the point, ± its edges in the scene's winding, and the edges between two whole faces cancel.
//! A meshlet whose every face is whole at every point of a tile, all seen from the same side,
//! adds ± the edges of its boundary: no face of it needs to be selected, tested or summed. The
//! tests are conservative (its bounding sphere first, then its vertices and its faces' planes
//! against the tile's ball) with margins far above rounding, so a meshlet taken whole holds
//! exactly the faces the face-by-face tests would have taken whole.
//!
//! A meshlet is never taken whole when one of its faces has no plane, or when two of its faces
//! meet across an edge with disagreeing windings.

use crate::plane::Plane;
use crate::polygon::Polygon;
use crate::topology::{MeshTopology, NONE};
use crate::DVec3;

/// The most triangles in a meshlet (but a BVH2 leaf holding more is one). On the dragon's AO
/// (160×90, one thread, three alternating runs) 16, 32 and 64 were within noise of each other,
/// the union's thread time 4.0–4.3 s against 5.0–5.2 s face by face.
pub const MESHLET_MAX: usize = 32;

/// One edge of a meshlet's boundary: the directed edge `a → b` of one of its faces (that
/// face's winding; indices into [`Meshlets::vertices`]) and the face across it (`NONE`:
/// none), with whether it runs the edge the same way ([`MeshTopology::neighbour`]).
#[derive(Clone, Copy, Debug)]
pub struct BoundaryEdge {
    pub a: u16,
    pub b: u16,
    /// The face it is an edge of (an index into [`Meshlets::faces`]).
    pub face: u16,
    pub same: bool,
    pub across: u32,
}

/// One edge between two faces of a meshlet, once: the directed edge `a → b` of face `f` (its
/// winding; indices into [`Meshlets::vertices`]) and the face `g` across it, which runs it the
/// other way (the meshlet is usable); faces as indices into [`Meshlets::faces`].
#[derive(Clone, Copy, Debug)]
pub struct InnerEdge {
    pub a: u16,
    pub b: u16,
    pub f: u16,
    pub g: u16,
}

/// One meshlet's bounds.
#[derive(Clone, Copy, Debug)]
struct Bounds {
    /// Its bounding sphere (rounded outwards).
    centre: DVec3,
    radius: f64,
    /// The smallest area (`Polygon::area_vector`'s length) of its faces.
    min_area: f64,
    /// False when the meshlet is never whole (a face without a plane, a flipped neighbour).
    usable: bool,
}

/// The scene's meshlets (see the module's doc), by id.
#[derive(Clone, Debug, Default)]
pub struct Meshlets {
    /// The meshlet of each triangle (by the caller's id).
    of: Vec<u32>,
    /// The meshlet rooted at each BVH2 node (`NONE`: none), and a bit per node set at the
    /// roots (small enough to stay in the caches: a query tests it at every node it visits).
    pub(crate) at_node: Vec<u32>,
    pub(crate) roots: Vec<u64>,
    bounds: Vec<Bounds>,
    /// Per meshlet, its faces (`faces[face_start[m]..face_start[m + 1]]`, increasing ids) and
    /// its boundary edges (likewise).
    faces: Vec<u32>,
    face_start: Vec<u32>,
    /// Per meshlet, its faces in the order a query of the BVH2 meets them (likewise).
    order: Vec<u32>,
    edges: Vec<BoundaryEdge>,
    edge_start: Vec<u32>,
    /// Per meshlet, the edges between its faces (likewise; empty when it is not usable).
    inner: Vec<InnerEdge>,
    inner_start: Vec<u32>,
    /// Per meshlet, its distinct vertices (likewise) and its faces' planes (unit normal of the
    /// winding, offset; in `faces` order).
    verts: Vec<DVec3>,
    vert_start: Vec<u32>,
    planes: Vec<Plane>,
    /// Per meshlet, the closed component ([`MeshTopology::closed_component`]) all its faces
    /// belong to (`NONE`: none, or not all the same one).
    component: Vec<u32>,
}

/// Where a query asks whether a meshlet is whole: every point within `radius` of `centre`,
/// on the plane `plane` (the tangent plane of each; `plane.n` unit), with the union's
/// thresholds for the tile's `scale` (its radius plus δ).
#[derive(Clone, Copy, Debug)]
pub struct WholeTest {
    pub centre: DVec3,
    pub radius: f64,
    pub plane: Plane,
    pub delta: f64,
    /// The union's margin above the tangent plane, its distance for a face seen edge on, and
    /// its smallest face area, each already doubled (see [`Meshlets::whole`]).
    pub margin: f64,
    pub on_line: f64,
    pub min_area: f64,
    /// Rounding slack, added to every bound.
    pub slack: f64,
}

impl Meshlets {
    /// The meshlets of a BVH2 (`nodes[i]`: `(first_index, prim_count, is_leaf)`, children of
    /// an inner node at `first_index` and `first_index + 1`, leaves' triangles
    /// `primitive_indices[first_index..first_index + prim_count]`), of the triangles `tris` (by
    /// id: `tris(id)`) with their topology and the flags of those with a plane; at most `max`
    /// triangles each (a leaf holding more is one).
    pub(crate) fn build(nodes: &[(u32, u32, bool)], primitive_indices: &[u32], tris: impl Fn(u32) -> [DVec3; 3] + Sync, topology: &MeshTopology, planar: &[bool], max: usize) -> Meshlets {
        let mut m = Meshlets { of: vec![NONE; planar.len()], at_node: vec![NONE; nodes.len()], roots: vec![0; nodes.len().div_ceil(64)], ..Default::default() };
        if nodes.is_empty() {
            return m;
        }
        // Triangles under each node, children before parents (nodes in an order where every
        // inner node precedes its children: a depth-first order from the root).
        let mut order = Vec::with_capacity(nodes.len());
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            order.push(i);
            let (first, _, leaf) = nodes[i as usize];
            if !leaf {
                stack.push(first);
                stack.push(first + 1);
            }
        }
        let mut count = vec![0usize; nodes.len()];
        for &i in order.iter().rev() {
            let (first, n, leaf) = nodes[i as usize];
            count[i as usize] = if leaf { n as usize } else { count[first as usize] + count[first as usize + 1] };
        }
        // Roots: nodes of at most `max` triangles whose parent holds more (or the root), and
        // leaves holding more.
        let mut stack = vec![0u32];
        m.face_start.push(0);
        m.edge_start.push(0);
        m.inner_start.push(0);
        while let Some(i) = stack.pop() {
            let (first, _, leaf) = nodes[i as usize];
            if count[i as usize] > max && !leaf {
                stack.push(first + 1);
                stack.push(first);
                continue;
            }
            let id = (m.face_start.len() - 1) as u32;
            m.at_node[i as usize] = id;
            m.roots[i as usize / 64] |= 1 << (i % 64);
            let start = m.faces.len();
            let mut sub = vec![i];
            while let Some(j) = sub.pop() {
                let (first, n, leaf) = nodes[j as usize];
                if leaf {
                    m.faces.extend_from_slice(&primitive_indices[first as usize..(first + n) as usize]);
                } else {
                    sub.push(first);
                    sub.push(first + 1);
                }
            }
            m.order.extend_from_slice(&m.faces[start..]);
            m.faces[start..].sort_unstable();
            for &f in &m.faces[start..] {
                m.of[f as usize] = id;
            }
            m.face_start.push(m.faces.len() as u32);
        }
        // Bounds and boundaries (every triangle's meshlet known), meshlet by meshlet on the
        // thread pool (in order: the same arrays whatever the threads; the dragon's 0.37 s
        // was sequential), then laid end to end in arrays of the right size.
        struct Piece {
            component: u32,
            verts: Vec<DVec3>,
            planes: Vec<Plane>,
            edges: Vec<BoundaryEdge>,
            inner: Vec<InnerEdge>,
            bounds: Bounds,
        }
        let of = &m.of;
        let piece = |id: usize| -> Piece {
            let faces = &m.faces[m.face_start[id] as usize..m.face_start[id + 1] as usize];
            let mut usable = !faces.is_empty();
            let mut min_area = f64::INFINITY;
            let c0 = faces.first().and_then(|&f| topology.closed_component(f));
            let one = c0.is_some() && faces.iter().all(|&f| topology.closed_component(f) == c0);
            let component = if one { c0.unwrap_or(NONE) } else { NONE };
            // Its distinct vertices (by their bits), then its faces.
            let bits = |v: &DVec3| v.to_array().map(f64::to_bits);
            let mut vs: Vec<[u64; 3]> = faces.iter().flat_map(|&f| tris(f).map(|v| bits(&v))).collect();
            vs.sort_unstable();
            vs.dedup();
            usable &= vs.len() <= u16::MAX as usize;
            let verts: Vec<DVec3> = vs.iter().map(|b| DVec3::from_array(b.map(f64::from_bits))).collect();
            let index = |v: &DVec3| vs.binary_search(&bits(v)).map_or(0, |k| k as u16);
            let (mut planes, mut edges, mut inner) = (Vec::with_capacity(faces.len()), Vec::with_capacity(faces.len()), Vec::with_capacity(3 * faces.len() / 2));
            usable &= faces.len() <= u16::MAX as usize;
            for (fi, &f) in faces.iter().enumerate() {
                let t = &tris(f);
                usable &= planar[f as usize];
                let av = Polygon::from_slice(t).area_vector();
                min_area = min_area.min(av.length());
                let n = av.normalize_or_zero();
                planes.push(Plane { n, d: -n.dot(t[0]) });
                for k in 0..3 {
                    let (a, b) = (index(&t[k]), index(&t[(k + 1) % 3]));
                    match topology.neighbour(f, k) {
                        Some((g, same)) if of[g as usize] == id as u32 => {
                            usable &= !same;
                            if f < g {
                                let gi = faces.binary_search(&g).map_or(0, |j| j as u16);
                                inner.push(InnerEdge { a, b, f: fi as u16, g: gi });
                            }
                        }
                        across => edges.push(BoundaryEdge { a, b, face: fi as u16, across: across.map_or(NONE, |(g, _)| g), same: across.is_some_and(|(_, s)| s) }),
                    }
                }
            }
            if !usable {
                inner.clear();
            }
            let (lo, hi) = verts.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
            let centre = 0.5 * (lo + hi);
            let radius = verts.iter().map(|v| (*v - centre).length()).fold(0.0, f64::max);
            usable &= radius.is_finite() && centre.is_finite() && min_area.is_finite();
            Piece { component, verts, planes, edges, inner, bounds: Bounds { centre, radius: radius * (1.0 + 1e-9), min_area, usable } }
        };
        use rayon::prelude::*;
        let pieces: Vec<Piece> = (0..m.face_start.len() - 1).into_par_iter().map(piece).collect();
        let total = |f: fn(&Piece) -> usize| pieces.iter().map(f).sum::<usize>();
        m.planes.reserve_exact(total(|p| p.planes.len()));
        m.verts.reserve_exact(total(|p| p.verts.len()));
        m.edges.reserve_exact(total(|p| p.edges.len()));
        m.inner.reserve_exact(total(|p| p.inner.len()));
        m.vert_start.push(0);
        for p in pieces {
            m.component.push(p.component);
            m.verts.extend_from_slice(&p.verts);
            m.planes.extend_from_slice(&p.planes);
            m.edges.extend_from_slice(&p.edges);
            m.inner.extend_from_slice(&p.inner);
            m.edge_start.push(m.edges.len() as u32);
            m.inner_start.push(m.inner.len() as u32);
            m.vert_start.push(m.verts.len() as u32);
            m.bounds.push(p.bounds);
        }
        m
    }

    /// The meshlet rooted at BVH2 node `i`, if one is.
    #[inline]
    pub(crate) fn rooted_at(&self, i: u32) -> Option<u32> {
        (self.roots[i as usize / 64] & (1 << (i % 64)) != 0).then(|| self.at_node[i as usize])
    }

    /// The number of meshlets.
    pub fn len(&self) -> usize {
        self.bounds.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bounds.is_empty()
    }

    /// The meshlet of triangle `t` (by id).
    #[inline]
    pub fn of(&self, t: u32) -> u32 {
        self.of[t as usize]
    }

    /// The faces of meshlet `m` (increasing ids).
    pub fn faces(&self, m: u32) -> &[u32] {
        &self.faces[self.face_start[m as usize] as usize..self.face_start[m as usize + 1] as usize]
    }

    /// The closed component ([`MeshTopology::closed_component`]) every face of meshlet `m`
    /// belongs to, if they all belong to one.
    #[inline]
    pub fn component(&self, m: u32) -> Option<u32> {
        Some(self.component[m as usize]).filter(|&c| c != NONE)
    }

    /// Whether meshlet `m` may be taken whole at all: each of its faces has a plane, and no
    /// two of them meet with disagreeing windings.
    #[inline]
    pub fn usable(&self, m: u32) -> bool {
        self.bounds[m as usize].usable
    }

    /// The smallest area (`Polygon::area_vector`'s length) of meshlet `m`'s faces.
    #[inline]
    pub fn min_area(&self, m: u32) -> f64 {
        self.bounds[m as usize].min_area
    }

    /// The bounding sphere of meshlet `m` (centre, radius; rounded outwards).
    #[inline]
    pub fn sphere(&self, m: u32) -> (DVec3, f64) {
        let b = &self.bounds[m as usize];
        (b.centre, b.radius)
    }

    /// The planes of meshlet `m`'s faces (unit normal of the winding, offset; in
    /// [`Meshlets::faces`] order).
    pub fn planes(&self, m: u32) -> &[Plane] {
        &self.planes[self.face_start[m as usize] as usize..self.face_start[m as usize + 1] as usize]
    }

    /// The faces of meshlet `m` in the order a query of the BVH2 that tests them one by one
    /// gives them ([`crate::bvh::SceneBvh::query_convex_meshlets`]).
    pub fn faces_in_query_order(&self, m: u32) -> &[u32] {
        &self.order[self.face_start[m as usize] as usize..self.face_start[m as usize + 1] as usize]
    }

    /// The distinct vertices of meshlet `m` (the scene's positions, bit for bit).
    pub fn vertices(&self, m: u32) -> &[DVec3] {
        &self.verts[self.vert_start[m as usize] as usize..self.vert_start[m as usize + 1] as usize]
    }

    /// The edges of meshlet `m`'s boundary: every edge of its faces whose neighbour is not
    /// one of them (or that links nothing).
    pub fn boundary(&self, m: u32) -> &[BoundaryEdge] {
        &self.edges[self.edge_start[m as usize] as usize..self.edge_start[m as usize + 1] as usize]
    }

    /// The edges between meshlet `m`'s faces, each once (none when it is not usable).
    pub fn inner(&self, m: u32) -> &[InnerEdge] {
        &self.inner[self.inner_start[m as usize] as usize..self.inner_start[m as usize + 1] as usize]
    }

    /// Whether meshlet `m` is whole at every point of the test's ball (see [`WholeTest`]):
    /// `Some(+1)` when every point lies strictly behind each of its faces (on the side opposite
    /// the winding's normal), `Some(−1)` in front of each, the multiple of its boundary in the
    /// union. Each of its faces then lies within δ of each point, above the tangent plane by
    /// the margin, with at least the smallest area, and each point farther than `on_line` from
    /// each face's plane. The bounding sphere settles what it can; the rest is tested on the
    /// meshlet's vertices and faces' planes (the points lie on the tangent plane, so a vertex's
    /// height above it is the same from each; the distance and side are bounded over the ball
    /// by its radius).
    #[inline]
    pub fn whole(&self, m: u32, w: &WholeTest) -> Option<i8> {
        let b = &self.bounds[m as usize];
        if !b.usable || b.min_area <= w.min_area {
            return None;
        }
        let reach = w.delta - w.radius - w.slack;
        let l = (w.centre - b.centre).length();
        let h = w.plane.eval(b.centre);
        if l - b.radius > reach || h + b.radius <= w.margin + w.slack {
            return None;
        }
        let i = m as usize;
        let verts = &self.verts[self.vert_start[i] as usize..self.vert_start[i + 1] as usize];
        if l + b.radius > reach && (reach <= 0.0 || verts.iter().any(|v| (*v - w.centre).length_squared() > reach * reach)) {
            return None;
        }
        if h - b.radius <= w.margin + w.slack && verts.iter().any(|v| w.plane.eval(*v) <= w.margin + w.slack) {
            return None;
        }
        let planes = &self.planes[self.face_start[i] as usize..self.face_start[i + 1] as usize];
        let need = w.radius + w.on_line + w.slack;
        let first = planes[0].eval(w.centre);
        if first > need {
            planes[1..].iter().all(|p| p.eval(w.centre) > need).then_some(-1)
        } else if first < -need {
            planes[1..].iter().all(|p| p.eval(w.centre) < -need).then_some(1)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::SceneBvh;
    use crate::rng::SplitMix64;

    /// A bumpy height field z = f(x, y) over [0, n]², two triangles per cell, wound upwards.
    fn field(n: usize) -> Vec<[DVec3; 3]> {
        let h = |i: usize, j: usize| DVec3::new(i as f64, j as f64, 0.3 * ((i as f64) * 0.7).sin() * ((j as f64) * 0.5).cos());
        let mut v = Vec::new();
        for i in 0..n {
            for j in 0..n {
                v.push([h(i, j), h(i + 1, j), h(i + 1, j + 1)]);
                v.push([h(i, j), h(i + 1, j + 1), h(i, j + 1)]);
            }
        }
        v
    }

    /// The meshlets (made meshlet by meshlet on the thread pool) and the connectivity (made
    /// beside the BVH by `build_with_topology`, else on first use) are the same on one thread
    /// and on two, with flipped and degenerate faces.
    #[test]
    fn the_build_does_not_depend_on_the_threads() {
        let mut tris = field(60);
        tris[100] = [tris[100][0], tris[100][2], tris[100][1]];
        tris[300] = [tris[300][0], tris[300][0], tris[300][1]];
        let has_plane = |t: &[DVec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).length() > 0.0;
        let build = |n: usize, with: bool| {
            rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| {
                let bvh = if with { SceneBvh::build_with_topology(&tris, has_plane) } else { SceneBvh::build(&tris) };
                (format!("{:?}", bvh.topology(has_plane)), format!("{:?}", bvh.meshlets_of(has_plane, 16)))
            })
        };
        let (t1, m1) = build(1, false);
        assert!(m1.len() > 1000);
        for (n, with) in [(2, false), (1, true), (2, true)] {
            let (t, m) = build(n, with);
            assert!(t == t1 && m == m1, "{n} threads, with the topology beside the BVH: {with}");
        }
    }

    /// Every triangle is in one meshlet; a meshlet's boundary is exactly its faces' edges
    /// whose neighbour lies outside it; and `whole` says yes only when every face passes the
    /// face-by-face tests, with the side it says.
    #[test]
    fn meshlets_partition_and_whole_is_conservative() {
        let mut tris = field(24);
        // A flipped face, a degenerate one.
        tris[100] = [tris[100][0], tris[100][2], tris[100][1]];
        tris[300] = [tris[300][0], tris[300][0], tris[300][1]];
        let bvh = SceneBvh::build(&tris);
        let has_plane = |t: &[DVec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).length() > 0.0;
        let ml = bvh.meshlets(has_plane);
        let topo = bvh.topology(has_plane);
        let mut seen = vec![0; tris.len()];
        for m in 0..ml.len() as u32 {
            for &f in ml.faces(m) {
                seen[f as usize] += 1;
                assert_eq!(ml.of(f), m);
            }
            let mut want = 0;
            for &f in ml.faces(m) {
                for k in 0..3 {
                    if topo.neighbour(f, k).is_none_or(|(g, _)| ml.of(g) != m) {
                        want += 1;
                    }
                }
            }
            assert_eq!(ml.boundary(m).len(), want);
            // A usable meshlet's edges are its boundary's and its inner ones, each inner once
            // (its two faces run it both ways).
            if ml.usable(m) {
                assert_eq!(ml.boundary(m).len() + 2 * ml.inner(m).len(), 3 * ml.faces(m).len());
                let vs = ml.vertices(m);
                for e in ml.inner(m) {
                    let (a, b) = (vs[e.a as usize], vs[e.b as usize]);
                    let runs = |fi: u16, a: DVec3, b: DVec3| (0..3).any(|k| tris[ml.faces(m)[fi as usize] as usize][k] == a && tris[ml.faces(m)[fi as usize] as usize][(k + 1) % 3] == b);
                    assert!(runs(e.f, a, b) && runs(e.g, b, a));
                }
            }
            for e in ml.boundary(m) {
                let f = ml.faces(m)[e.face as usize] as usize;
                let (a, b) = (ml.vertices(m)[e.a as usize], ml.vertices(m)[e.b as usize]);
                assert!((0..3).any(|k| tris[f][k] == a && tris[f][(k + 1) % 3] == b));
            }
            // Each boundary edge is an edge of one of its faces, in that face's winding.
            let vs = ml.vertices(m);
            for e in ml.boundary(m) {
                let (a, b) = (vs[e.a as usize], vs[e.b as usize]);
                assert!(ml.faces(m).iter().any(|&f| (0..3).any(|k| tris[f as usize][k] == a && tris[f as usize][(k + 1) % 3] == b)));
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
        assert!(!ml.bounds[ml.of(100) as usize].usable && !ml.bounds[ml.of(300) as usize].usable);
        let mut rng = SplitMix64::new(3);
        let mut taken = 0;
        let mut sides = [0; 2];
        for _ in 0..400 {
            let x = DVec3::new(rng.next_f64() * 24.0, rng.next_f64() * 24.0, 1.0 + rng.next_f64() * 2.0 - if rng.next_f64() < 0.3 { 4.0 } else { 0.0 });
            // Mostly a ceiling's point over the field (or under it), some any way.
            let tilt = DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5);
            let n = if rng.next_f64() < 0.7 { (-x.z.signum() * DVec3::Z + 0.5 * tilt).normalize() } else { tilt.normalize() };
            let w = WholeTest { centre: x, radius: rng.next_f64() * 0.5, plane: Plane { n, d: -n.dot(x) }, delta: 2.0 + rng.next_f64() * 8.0, margin: 1e-3, on_line: 1e-3, min_area: 1e-6, slack: 1e-9 };
            for m in 0..ml.len() as u32 {
                let Some(side) = ml.whole(m, &w) else { continue };
                taken += 1;
                sides[(side > 0) as usize] += 1;
                // At the centre and at points of the ball on the plane.
                let t0 = n.any_orthonormal_vector();
                for y in [x, x + t0 * w.radius, x - t0 * w.radius, x + n.cross(t0) * w.radius] {
                    for &f in ml.faces(m) {
                        let t = &tris[f as usize];
                        assert!(t.iter().all(|p| (*p - y).length() <= w.delta && n.dot(*p - y) > w.margin), "meshlet {m} face {f}");
                        let av = Polygon::from_slice(t).area_vector();
                        let s = av.dot(t[0] - y);
                        assert!(av.length() > w.min_area && s.abs() / av.length() > w.on_line);
                        assert_eq!(if s > 0.0 { 1 } else { -1 }, side, "meshlet {m} face {f}");
                    }
                }
            }
        }
        assert!(taken > 500 && sides.iter().all(|&k| k > 50), "{taken} meshlets taken whole, {sides:?} by side");
    }
}
