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
        // dragon's 2.6 M corners in a fraction of the time), ids in sorted order.
        let mut corners: Vec<([u64; 3], u32)> = tris.iter().flatten().enumerate().map(|(c, p)| (key(*p), c as u32)).collect();
        corners.sort_unstable();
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
        uses.sort_unstable();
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
        MeshTopology { neighbours, interior_edges: interior, boundary_edges: boundary }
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
    }
}
