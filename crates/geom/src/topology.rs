//! Mesh connectivity for the whole scene: which triangle lies across each edge.
//!
//! Vertices are shared by identical position (OBJ and glTF files duplicate a vertex per normal,
//! UV or material, so indices say little; the bits of the three coordinates do). An edge
//! shared by exactly two triangles with a plane links them; an edge of one triangle (an open
//! boundary, a crack, a T-junction's long side), of three or more (non-manifold), or next to a
//! triangle of zero area links nothing. Windings need not agree: each tree orients its lines
//! by geometry, and the silhouette test compares the two faces' planes with their normals made
//! consistent across the edge ([`MeshTopology::neighbour`] says whether one must be flipped).

use crate::DVec3;

/// No triangle across this edge.
pub const NONE: u32 = u32::MAX;

/// The neighbour across each edge `k` (from vertex `k` to vertex `k + 1`) of each triangle.
#[derive(Clone, Debug, Default)]
pub struct MeshTopology {
    /// `(neighbour, same_direction)` per edge: `same_direction` when the neighbour runs the
    /// edge the same way (its winding disagrees: one of the two faces is flipped).
    neighbours: Vec<[(u32, bool); 3]>,
    /// Edges that link two triangles (counted once).
    pub interior_edges: usize,
    /// Edges that link nothing (boundary, non-manifold, next to a degenerate triangle).
    pub boundary_edges: usize,
    /// Per triangle, the closed component it belongs to (`NONE`: none): a set of triangles
    /// connected across edges in which every edge links two of them, wound the same way
    /// across it. Such a surface is a closed oriented 2-cycle (a solid's boundary, possibly
    /// self-intersecting): its winding number is defined off it, 0 outside its box.
    closed: Vec<u32>,
    /// The bounding box of each closed component.
    closed_boxes: Vec<[DVec3; 2]>,
}

fn key(p: DVec3) -> [u64; 3] {
    // +0.0 and -0.0 are the same position.
    let b = |x: f64| if x == 0.0 { 0u64 } else { x.to_bits() };
    [b(p.x), b(p.y), b(p.z)]
}

impl MeshTopology {
    /// `has_plane` says which triangles can occlude (the others link nothing).
    pub fn build(tris: &[[DVec3; 3]], has_plane: impl Fn(&[DVec3; 3]) -> bool) -> MeshTopology {
        // Vertices welded by sorting their positions' bits (faster than hashing them: the
        // dragon's 2.6 M corners in a fraction of the time), ids in sorted order. The sorts
        // run on the thread pool: their keys are unique, so the order, and the topology, is
        // the same whatever the threads (the dragon's 0.65 s → 0.47 s on 2 threads, when the
        // other thread is free: the renderer makes it before its tiles).
        use rayon::prelude::*;
        let mut corners: Vec<([u64; 3], u32)> = (0..3 * tris.len()).into_par_iter().map(|c| (key(tris[c / 3][c % 3]), c as u32)).collect();
        corners.par_sort_unstable();
        let mut vid = vec![[0u32; 3]; tris.len()];
        let mut id = 0u32;
        for (j, (k, c)) in corners.iter().enumerate() {
            if j > 0 && corners[j - 1].0 != *k {
                id += 1;
            }
            vid[*c as usize / 3][*c as usize % 3] = id;
        }
        drop(corners);
        // Undirected edges (lower vertex id, higher) with the (triangle, edge, forward) that
        // use them, sorted so that the uses of each edge are adjacent.
        let mut uses: Vec<(u64, u32, u8, bool)> = Vec::with_capacity(tris.len() * 3);
        for (i, v) in vid.iter().enumerate() {
            if !has_plane(&tris[i]) {
                continue;
            }
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                if a == b {
                    continue;
                }
                uses.push((((a.min(b) as u64) << 32) | a.max(b) as u64, i as u32, k as u8, a < b));
            }
        }
        uses.par_sort_unstable();
        let mut neighbours = vec![[(NONE, false); 3]; tris.len()];
        let (mut interior, mut boundary) = (0, 0);
        for run in uses.chunk_by(|x, y| x.0 == y.0) {
            if let [(_, t0, k0, f0), (_, t1, k1, f1)] = run[..] {
                if t0 != t1 {
                    neighbours[t0 as usize][k0 as usize] = (t1, f0 == f1);
                    neighbours[t1 as usize][k1 as usize] = (t0, f0 == f1);
                    interior += 1;
                    continue;
                }
            }
            boundary += run.len();
        }
        let (closed, closed_boxes) = closed_components(tris, &neighbours);
        MeshTopology { neighbours, interior_edges: interior, boundary_edges: boundary, closed, closed_boxes }
    }

    /// The closed component of triangle `t` (see [`MeshTopology`]), if it is in one.
    #[inline]
    pub fn closed_component(&self, t: u32) -> Option<u32> {
        self.closed.get(t as usize).copied().filter(|&c| c != NONE)
    }

    /// The bounding box `[lo, hi]` of closed component `c`.
    pub fn closed_box(&self, c: u32) -> [DVec3; 2] {
        self.closed_boxes[c as usize]
    }

    /// How many closed components there are.
    pub fn closed_count(&self) -> usize {
        self.closed_boxes.len()
    }

    /// The triangle across edge `k` of triangle `t` (vertex `k` to `k + 1`), and whether it
    /// runs that edge in the same direction (windings disagree). `None`: the edge links nothing.
    #[inline]
    pub fn neighbour(&self, t: u32, k: usize) -> Option<(u32, bool)> {
        let (n, same) = *self.neighbours.get(t as usize)?.get(k)?;
        (n != NONE).then_some((n, same))
    }

    pub fn triangle_count(&self) -> usize {
        self.neighbours.len()
    }
}

/// The closed components of the triangles (see [`MeshTopology`]) by a walk across linked
/// edges: a component is closed when every edge of every triangle in it links a neighbour
/// wound the same way.
fn closed_components(tris: &[[DVec3; 3]], neighbours: &[[(u32, bool); 3]]) -> (Vec<u32>, Vec<[DVec3; 2]>) {
    let n = neighbours.len();
    let mut comp = vec![NONE; n];
    let mut boxes = Vec::new();
    let mut members = Vec::new();
    let mut stack = Vec::new();
    let mut seen = vec![false; n];
    for s in 0..n {
        if seen[s] {
            continue;
        }
        seen[s] = true;
        members.clear();
        stack.push(s as u32);
        let mut closed = true;
        while let Some(t) = stack.pop() {
            members.push(t);
            for &(m, same) in &neighbours[t as usize] {
                if m == NONE || same {
                    closed = false;
                    continue;
                }
                if !seen[m as usize] {
                    seen[m as usize] = true;
                    stack.push(m);
                }
            }
        }
        if closed {
            let id = boxes.len() as u32;
            let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
            for &t in &members {
                comp[t as usize] = id;
                for v in &tris[t as usize] {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                }
            }
            boxes.push([lo, hi]);
        }
    }
    (comp, boxes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welds_by_position_and_finds_neighbours() {
        let (a, b, c, d) = (DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0));
        // Two triangles sharing (b, c) with duplicated vertices, a third flipped one sharing
        // (c, d) the same way as the second, and a fourth making (b, d) non-manifold... not here:
        // a fin on (b, c) makes it three faces.
        let tris = [[a, b, c], [c, b, d], [c, d, DVec3::new(0.0, 2.0, 0.0)]];
        let t = MeshTopology::build(&tris, |_| true);
        assert_eq!(t.neighbour(0, 1), Some((1, false)));
        assert_eq!(t.neighbour(1, 0), Some((0, false)));
        // (c, d): triangle 1 runs d → c (edge 2), triangle 2 runs c → d (edge 0): agree.
        assert_eq!(t.neighbour(1, 2), Some((2, false)));
        assert_eq!(t.neighbour(0, 0), None);
        let fin = [[a, b, c], [c, b, d], [b, c, DVec3::new(0.5, 0.5, 1.0)]];
        let t = MeshTopology::build(&fin, |_| true);
        assert_eq!(t.neighbour(0, 1), None, "three faces on one edge link nothing");
        let flipped = [[a, b, c], [b, c, d]];
        let t = MeshTopology::build(&flipped, |_| true);
        assert_eq!(t.neighbour(0, 1), Some((1, true)), "same direction: one face is flipped");
        assert_eq!(t.closed_count(), 0);
    }

    #[test]
    fn closed_components_are_whole_consistently_wound_surfaces() {
        // A tetrahedron wound consistently (outward), a second one shifted, with one face
        // flipped, and an open one (a face missing).
        let tet = |o: DVec3| {
            let (p0, p1, p2, p3) = (o, o + DVec3::X, o + DVec3::Y, o + DVec3::Z);
            vec![[p0, p2, p1], [p0, p1, p3], [p0, p3, p2], [p1, p2, p3]]
        };
        let mut tris = tet(DVec3::ZERO);
        let mut bad = tet(DVec3::splat(5.0));
        bad[2] = [bad[2][0], bad[2][2], bad[2][1]];
        tris.extend(bad);
        let mut open = tet(DVec3::splat(-5.0));
        open.pop();
        tris.extend(open);
        let t = MeshTopology::build(&tris, |_| true);
        assert_eq!(t.closed_count(), 1);
        assert!((0..4).all(|i| t.closed_component(i) == Some(0)));
        assert!((4..11).all(|i| t.closed_component(i).is_none()));
        assert_eq!(t.closed_box(0), [DVec3::ZERO, DVec3::ONE]);
    }
}
