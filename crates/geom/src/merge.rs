//! Coplanar neighbours merged into convex polygons (beyond the thesis).
//!
//! Architectural models tessellate every planar wall, floor and column face into triangles: a
//! quad's diagonal, a fan's spokes. None of these inner edges can be a visual event — lines
//! crossing one pass from one triangle into the other of the same plane — yet each becomes a
//! hyperplane of every tree that sees the face. Here triangles that share an edge, lie in one
//! plane (to rounding) and wind the same way are grown, greedily and deterministically, into
//! convex polygons; a tree then takes the polygon as one occluder. The polygon is exactly the
//! union of its triangles (each is added across an edge of the polygon, on its outer side, and
//! only while the result stays convex), so every exact rule of the trees holds as before.
//!
//! Sibenik: 40 % of the interior edges join exactly coplanar, consistently wound triangles;
//! Dabrovic Sponza 22 %; scanned meshes none.

use crate::topology::MeshTopology;
use crate::DVec3;

/// The scene's triangles grouped into convex coplanar polygons.
#[derive(Clone, Debug, Default)]
pub struct CoplanarMerge {
    /// The group of each triangle.
    of: Vec<u32>,
    /// Each group's first triangle's scene index (the group's name in the trees) and where its
    /// polygon (counter-clockwise about that triangle's normal) starts in `points`.
    polygons: Vec<(u32, u32)>,
    /// The polygons' vertices, one after the other (each polygon's run ends where the next
    /// one's starts): flat, since most polygons are single triangles (the dragon's 871 k: 73 MB
    /// instead of 180 MB inline).
    points: Vec<DVec3>,
    /// Groups of more than one triangle, and the triangles in them.
    pub merged_groups: usize,
    pub merged_triangles: usize,
}

/// Vertices a merged polygon may reach (each is a V-rep line per vertex of the tree's source:
/// past a few, a polygon costs more to locate than its triangles saved).
pub const MAX_MERGED_VERTICES: usize = 8;

/// Twice the signed area of (a, b, c) about `n`: positive for a left turn.
#[inline]
fn turn(n: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    n.dot((b - a).cross(c - b))
}

impl CoplanarMerge {
    /// Group `tris` (their connectivity `topo`; `has_plane` says which can be merged at all).
    /// Two triangles are coplanar when the far vertex of the one lies within `tol` (absolute)
    /// of the other's plane; `tol` is meant to be rounding (the shading code passes 1e-12 of
    /// the scene's largest coordinate), so the polygons are the triangles' union to rounding.
    pub fn build(tris: &[[DVec3; 3]], topo: &MeshTopology, has_plane: impl Fn(&[DVec3; 3]) -> bool, tol: f64, max_vertices: usize) -> CoplanarMerge {
        let n = tris.len();
        let mut of = vec![u32::MAX; n];
        let mut polygons = Vec::with_capacity(n);
        let mut points: Vec<DVec3> = Vec::with_capacity(3 * n);
        let (mut merged_groups, mut merged_triangles) = (0, 0);
        // Boundary of the growing polygon: vertex i and the mesh edge (triangle, k) from it to
        // vertex i + 1.
        let mut ring: Vec<(DVec3, (u32, u8))> = Vec::new();
        for seed in 0..n {
            if of[seed] != u32::MAX {
                continue;
            }
            let g = polygons.len() as u32;
            of[seed] = g;
            let t = &tris[seed];
            if !has_plane(t) {
                polygons.push((seed as u32, points.len() as u32));
                points.extend_from_slice(t);
                continue;
            }
            let normal = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
            ring.clear();
            ring.extend((0..3).map(|k| (t[k], (seed as u32, k as u8))));
            let mut members = 1;
            let mut i = 0;
            let mut since = 0;
            // Walk the ring until a whole turn adds nothing.
            while since < ring.len() && ring.len() < max_vertices {
                let (a, (ta, ka)) = ring[i];
                let b = ring[(i + 1) % ring.len()].0;
                let grown = topo.neighbour(ta, ka as usize).and_then(|(t2, same)| {
                    // `same`: the neighbour runs the edge the same way (windings disagree).
                    if same || of[t2 as usize] != u32::MAX || !has_plane(&tris[t2 as usize]) {
                        return None;
                    }
                    let q = &tris[t2 as usize];
                    // The neighbour runs b → a at its edge k2; a → c and c → b follow.
                    let k2 = (0..3).find(|&k| q[k] == b && q[(k + 1) % 3] == a)?;
                    let c = q[(k2 + 2) % 3];
                    // a and b are ring vertices, on the plane already.
                    if normal.dot(c - t[0]).abs() > tol {
                        return None;
                    }
                    let m = ring.len();
                    let prev = ring[(i + m - 1) % m].0;
                    let next = ring[(i + 2) % m].0;
                    // c outside the edge, and convex at a, c and b.
                    if !(turn(normal, a, c, b) > 0.0 && turn(normal, prev, a, c) > 0.0 && turn(normal, c, b, next) > 0.0) {
                        return None;
                    }
                    Some((t2, k2, c))
                });
                match grown {
                    Some((t2, k2, c)) => {
                        of[t2 as usize] = g;
                        members += 1;
                        ring[i].1 = (t2, ((k2 + 1) % 3) as u8);
                        ring.insert(i + 1, (c, (t2, ((k2 + 2) % 3) as u8)));
                        since = 0;
                    }
                    None => {
                        since += 1;
                        i = (i + 1) % ring.len();
                    }
                }
            }
            if members > 1 {
                merged_groups += 1;
                merged_triangles += members;
            }
            polygons.push((seed as u32, points.len() as u32));
            points.extend(ring.iter().map(|(p, _)| *p));
        }
        polygons.shrink_to_fit();
        points.shrink_to_fit();
        CoplanarMerge { of, polygons, points, merged_groups, merged_triangles }
    }

    /// The group of triangle `t`.
    #[inline]
    pub fn group(&self, t: u32) -> u32 {
        self.of[t as usize]
    }

    /// Group `g`'s name (the scene index of its first triangle) and polygon.
    #[inline]
    pub fn polygon(&self, g: u32) -> (u32, &[DVec3]) {
        let (id, start) = self.polygons[g as usize];
        let end = self.polygons.get(g as usize + 1).map_or(self.points.len(), |p| p.1 as usize);
        (id, &self.points[start as usize..end])
    }

    pub fn group_count(&self) -> usize {
        self.polygons.len()
    }

    /// The groups of the triangles `tris` (candidates of one tree), each once, in increasing
    /// order.
    pub fn groups_of(&self, tris: &[u32]) -> Vec<u32> {
        let mut g: Vec<u32> = tris.iter().map(|&t| self.of[t as usize]).collect();
        g.sort_unstable();
        g.dedup();
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(_: &[DVec3; 3]) -> bool {
        true
    }

    fn area(v: &[DVec3], n: DVec3) -> f64 {
        (1..v.len() - 1).map(|k| turn(n, v[0], v[k], v[k + 1])).sum::<f64>() / 2.0
    }

    #[test]
    fn a_grid_of_quads_becomes_convex_polygons_of_the_same_area() {
        // A 3×2 grid of unit quads in z = 0, each split along a diagonal, plus a tilted flap.
        let p = |x: f64, y: f64| DVec3::new(x, y, 0.0);
        let mut tris = Vec::new();
        for i in 0..3 {
            for j in 0..2 {
                let (x, y) = (i as f64, j as f64);
                tris.push([p(x, y), p(x + 1.0, y), p(x + 1.0, y + 1.0)]);
                tris.push([p(x, y), p(x + 1.0, y + 1.0), p(x, y + 1.0)]);
            }
        }
        tris.push([p(3.0, 0.0), DVec3::new(4.0, 0.0, 1.0), p(3.0, 1.0)]);
        let topo = MeshTopology::build(&tris, all);
        let m = CoplanarMerge::build(&tris, &topo, all, 1e-12, MAX_MERGED_VERTICES);
        let flap = m.group(12);
        assert!((0..12).all(|t| m.group(t) != flap), "the tilted flap is its own group");
        let mut total = 0.0;
        for g in 0..m.group_count() as u32 {
            let (_, v) = m.polygon(g);
            if g == flap {
                continue;
            }
            // Convex, counter-clockwise about +z.
            for k in 0..v.len() {
                assert!(turn(DVec3::Z, v[k], v[(k + 1) % v.len()], v[(k + 2) % v.len()]) >= 0.0);
            }
            total += area(v, DVec3::Z);
        }
        assert!((total - 6.0).abs() < 1e-12, "the polygons tile the grid: area {total}");
        assert!(m.group_count() <= 9, "{} groups", m.group_count());
        assert_eq!(m.groups_of(&[0, 1, 12, 1]).len(), if m.group(0) == m.group(1) { 2 } else { 3 });
    }

    #[test]
    fn flipped_folded_and_off_plane_neighbours_stay_apart() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        // Across (b, c): a flipped twin, a triangle folded back onto the first, one just off
        // the plane.
        let cases = [
            // Runs b → c as the first does: the windings disagree.
            [b, c, DVec3::new(1.0, 1.0, 0.0)],
            // Folded back over the first.
            [c, b, DVec3::new(0.2, 0.2, 0.0)],
            // Just off the plane.
            [c, b, DVec3::new(1.0, 1.0, 1e-6)],
        ];
        for q in cases {
            let tris = [[a, b, c], q];
            let topo = MeshTopology::build(&tris, all);
            let m = CoplanarMerge::build(&tris, &topo, all, 1e-12, MAX_MERGED_VERTICES);
            assert_ne!(m.group(0), m.group(1), "{q:?}");
        }
        // The proper neighbour merges into the unit square.
        let tris = [[a, b, c], [c, b, DVec3::new(1.0, 1.0, 0.0)]];
        let topo = MeshTopology::build(&tris, all);
        let m = CoplanarMerge::build(&tris, &topo, all, 1e-12, MAX_MERGED_VERTICES);
        assert_eq!(m.group(0), m.group(1));
        let (id, v) = m.polygon(m.group(0));
        assert_eq!((id, v.len()), (0, 4));
        assert!((area(v, DVec3::Z) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_fan_stops_where_it_would_turn_concave() {
        // An L of three quads: their union is not convex, so it takes two polygons at least.
        let p = |x: f64, y: f64| DVec3::new(x, y, 0.0);
        let quad = |x: f64, y: f64| [[p(x, y), p(x + 1.0, y), p(x + 1.0, y + 1.0)], [p(x, y), p(x + 1.0, y + 1.0), p(x, y + 1.0)]];
        let mut tris = Vec::new();
        for (x, y) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)] {
            tris.extend(quad(x, y));
        }
        let topo = MeshTopology::build(&tris, all);
        let m = CoplanarMerge::build(&tris, &topo, all, 1e-12, MAX_MERGED_VERTICES);
        assert!(m.group_count() >= 2);
        let total: f64 = (0..m.group_count() as u32).map(|g| area(m.polygon(g).1, DVec3::Z)).sum();
        assert!((total - 3.0).abs() < 1e-12);
    }
}
