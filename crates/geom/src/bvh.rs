//! The scene BVH: `obvhs` builds a PLOC BVH2 (kept for shaft culling, traversed here against
//! planes, and for closest hits: the camera's primary rays) and, on first use by a shadow ray
//! (the stochastic baseline without Embree), a compressed wide BVH8. Rays are single precision
//! (`obvhs` works in `f32`); the exact engine only uses the BVH for conservative selection,
//! with its own `f64` geometry.

use crate::plane::Plane;
use glam::{DVec3, Vec3A};
use obvhs::bvh2::leaf_collapser::collapse;
use obvhs::bvh2::reinsertion::ReinsertionOptimizer;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh;
use obvhs::cwbvh::CwBvh;
use obvhs::ploc::PlocBuilder;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;

/// A triangle soup with both BVHs. Triangle ids are the caller's indices.
pub struct SceneBvh {
    bvh2: Bvh2,
    /// The wide BVH for shadow rays, made on first use ([`SceneBvh::prepare_rays`]).
    wide: std::sync::OnceLock<Wide>,
    /// The caller's triangles in double precision, in `bvh2.primitive_indices` order (for exact
    /// tests on BVH2 leaves, read in sequence), and the position of each id among them.
    tris: Vec<[DVec3; 3]>,
    tri_pos: Vec<u32>,
    /// Which triangles have a plane (a predicate given once; see [`SceneBvh::planar`]).
    planar: std::sync::OnceLock<Vec<bool>>,
    /// Coplanar neighbours merged into convex polygons, made on first use.
    coplanar: std::sync::OnceLock<crate::merge::CoplanarMerge>,
    /// The triangles' mesh connectivity, made on first use.
    topology: std::sync::OnceLock<crate::topology::MeshTopology>,
    /// The BVH2's meshlets, made on first use.
    meshlets: std::sync::OnceLock<crate::meshlet::Meshlets>,
}

/// The compressed wide BVH8 and its triangles.
struct Wide {
    cw: CwBvh,
    /// Triangles in `cw.primitive_indices` order, single precision, for ray tests.
    tris: Vec<Triangle>,
    /// The caller's id of each `tris` entry.
    ids: Vec<u32>,
}

/// A triangle in single precision (`obvhs`'s).
#[inline]
fn f32_tri(t: &[DVec3; 3]) -> Triangle {
    Triangle { v0: t[0].as_vec3a(), v1: t[1].as_vec3a(), v2: t[2].as_vec3a() }
}

/// The PLOC BVH2 of `tris` (one primitive per leaf) with its first reinsertion pass, as
/// `obvhs`'s `build_bvh2_from_tris` and `build_cwbvh_from_tris` both start.
fn ploc(tris: &[Triangle], params: &BvhBuildParams) -> Bvh2 {
    let mut bvh2 = PlocBuilder::with_capacity(tris.len()).build(params.ploc_search_distance, tris, (0..tris.len() as u32).collect::<Vec<_>>(), params.sort_precision, params.search_depth_threshold);
    bvh2.uses_spatial_splits = false;
    ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
    bvh2
}

/// The depth of the deepest leaf of a non-empty BVH2 (the root at 1).
fn depth(bvh2: &Bvh2) -> usize {
    let mut deepest = 0;
    let mut stack = vec![(0usize, 1usize)];
    while let Some((i, d)) = stack.pop() {
        let n = &bvh2.nodes[i];
        if n.is_leaf() {
            deepest = deepest.max(d);
        } else {
            stack.push((n.first_index as usize, d + 1));
            stack.push((n.first_index as usize + 1, d + 1));
        }
    }
    deepest
}

/// A closest hit: the caller's triangle id and the distance along the (unit or not) direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub triangle: u32,
    pub t: f32,
}

impl SceneBvh {
    /// The triangles' coplanar groups ([`crate::merge`]): triangles for which `has_plane` is
    /// false stay alone; coplanar means within 1e-12 of the largest coordinate (rounding).
    /// Made once, by the first caller (every caller must pass the same `has_plane`).
    pub fn coplanar(&self, has_plane: impl Fn(&[DVec3; 3]) -> bool + Copy) -> &crate::merge::CoplanarMerge {
        self.coplanar.get_or_init(|| {
            let big = self.tris.iter().flatten().map(|p| p.abs().max_element()).fold(0.0, f64::max);
            let topo = self.topology(has_plane);
            crate::merge::CoplanarMerge::build(&self.by_id(), topo, has_plane, 1e-12 * big, crate::merge::MAX_MERGED_VERTICES)
        })
    }

    /// The triangles' mesh connectivity ([`crate::topology`]; triangles for which `has_plane`
    /// is false link nothing). Made once, by the first caller (every caller must pass the same
    /// `has_plane`).
    pub fn topology(&self, has_plane: impl Fn(&[DVec3; 3]) -> bool) -> &crate::topology::MeshTopology {
        self.topology.get_or_init(|| crate::topology::MeshTopology::build(&self.by_id(), has_plane))
    }

    /// The BVH2's meshlets ([`crate::meshlet`]) of at most [`crate::meshlet::MESHLET_MAX`]
    /// triangles (`LINESPACE_MESHLET_MAX` overrides it: a tuning knob), with the topology and
    /// planar flags of `has_plane`. Made once, by the first caller (every caller must pass the
    /// same `has_plane`).
    pub fn meshlets(&self, has_plane: impl Fn(&[DVec3; 3]) -> bool + Copy) -> &crate::meshlet::Meshlets {
        self.meshlets.get_or_init(|| {
            let max = std::env::var("LINESPACE_MESHLET_MAX").ok().and_then(|v| v.parse().ok()).filter(|&m: &usize| m > 0).unwrap_or(crate::meshlet::MESHLET_MAX);
            self.meshlets_of(has_plane, max)
        })
    }

    /// Meshlets of at most `max` triangles (a leaf holding more is one), made anew (not the
    /// ones [`SceneBvh::meshlets`] keeps, which a query of this BVH needs).
    pub fn meshlets_of(&self, has_plane: impl Fn(&[DVec3; 3]) -> bool + Copy, max: usize) -> crate::meshlet::Meshlets {
        let nodes: Vec<(u32, u32, bool)> = self.bvh2.nodes.iter().map(|n| (n.first_index, n.prim_count, n.is_leaf())).collect();
        crate::meshlet::Meshlets::build(&nodes, &self.bvh2.primitive_indices, |id| self.tris[self.tri_pos[id as usize] as usize], self.topology(has_plane), self.planar(has_plane), max)
    }

    /// Whether each triangle (by id) satisfies `has_plane`, evaluated once, by the first caller
    /// (every caller must pass the same `has_plane`): candidate filters then read a flag
    /// instead of the triangle.
    pub fn planar(&self, has_plane: impl Fn(&[DVec3; 3]) -> bool) -> &[bool] {
        self.planar.get_or_init(|| self.tri_pos.iter().map(|&k| has_plane(&self.tris[k as usize])).collect())
    }

    /// The triangles in id order (a copy, for the one-off builds that index them so).
    fn by_id(&self) -> Vec<[DVec3; 3]> {
        self.tri_pos.iter().map(|&k| self.tris[k as usize]).collect()
    }

    /// [`SceneBvh::build`] with the triangles' connectivity ([`SceneBvh::topology`] for
    /// `has_plane`) made beside it on the thread pool: it needs only the triangles, and the
    /// build leaves a thread idle much of the time (the dragon on two threads: the build alone
    /// took as long as both now do, and the connectivity's 0.3 s came after it).
    pub fn build_with_topology(tris: &[[DVec3; 3]], has_plane: impl Fn(&[DVec3; 3]) -> bool + Sync) -> SceneBvh {
        let (bvh, topology) = rayon::join(|| SceneBvh::build(tris), || crate::topology::MeshTopology::build(tris, &has_plane));
        // The triangles in id order are `tris`, as [`SceneBvh::topology`] would pass them.
        let _ = bvh.topology.set(topology);
        bvh
    }

    pub fn build(tris: &[[DVec3; 3]]) -> SceneBvh {
        let empty = || SceneBvh {
            coplanar: Default::default(),
            topology: Default::default(),
            bvh2: Bvh2::default(),
            wide: Default::default(),
            tris: Vec::new(),
            tri_pos: Vec::new(),
            planar: Default::default(),
            meshlets: Default::default(),
        };
        if tris.is_empty() {
            return empty();
        }
        // The PLOC build and its reinsertion pass, then the leaves collapsed and reinserted
        // again, as `build_bvh2_from_tris` does. The wide BVH is converted from the BVH2 before
        // its collapse, so it is made again from the triangles when a shadow ray first needs it
        // (`SceneBvh::prepare_rays`): converting it took the dragon's build from 0.42 s to
        // 0.9 s, for rays the exact engine never casts.
        let params = BvhBuildParams::medium_build();
        let mut bvh2 = ploc(&tris.iter().map(f32_tri).collect::<Vec<_>>(), &params);
        collapse(&mut bvh2, params.max_prims_per_leaf.clamp(1, 255), params.collapse_traversal_cost);
        ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio * params.post_collapse_reinsertion_batch_ratio_multiplier, None);
        // The traversal's stack size: reinsertion does not keep it.
        bvh2.max_depth = bvh2.max_depth.max(depth(&bvh2) + 1);
        // Every id is a primitive of the BVH2 (once: no pre-splits). Should the builder leave
        // one out, it goes after the leaves' range (no leaf reads it, as no query finds it),
        // so that the id-ordered views stay whole.
        let mut tri_pos = vec![u32::MAX; tris.len()];
        for (k, &id) in bvh2.primitive_indices.iter().enumerate() {
            tri_pos[id as usize] = k as u32;
        }
        let mut leaf_tris: Vec<[DVec3; 3]> = bvh2.primitive_indices.iter().map(|&i| tris[i as usize]).collect();
        for (id, k) in tri_pos.iter_mut().enumerate() {
            if *k == u32::MAX {
                *k = leaf_tris.len() as u32;
                leaf_tris.push(tris[id]);
            }
        }
        SceneBvh { bvh2, tris: leaf_tris, tri_pos, ..empty() }
    }

    /// Make the wide BVH for shadow rays now, if not made yet (a caller about to cast them
    /// from a thread pool's workers makes it first: it is built on the pool).
    pub fn prepare_rays(&self) {
        self.wide();
    }

    fn wide(&self) -> &Wide {
        self.wide.get_or_init(|| {
            // In id order, as the BVH2 was built from them.
            let tris: Vec<Triangle> = self.tri_pos.iter().map(|&k| f32_tri(&self.tris[k as usize])).collect();
            let params = BvhBuildParams::medium_build();
            let cw = bvh2_to_cwbvh(&ploc(&tris, &params), params.max_prims_per_leaf.clamp(1, 3), true, false);
            let ids = cw.primitive_indices.clone();
            Wide { tris: ids.iter().map(|&i| tris[i as usize]).collect(), ids, cw }
        })
    }

    pub fn len(&self) -> usize {
        self.tri_pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tri_pos.is_empty()
    }

    /// Every triangle not entirely strictly below one of `planes` (a convex region given by
    /// half-spaces `n · x + d ≥ 0`), found through the BVH2: a node is skipped when its box is
    /// below a plane by more than `tol`, and a plane its box lies wholly above is not tested
    /// again below it (a node above every plane gives its triangles without tests). The boxes
    /// are of the f32 triangles: each is grown by the f32 rounding of its coordinates first.
    /// Conservative: it may return triangles that miss the region, never drops one that meets
    /// it.
    pub fn query_convex(&self, planes: &[Plane], tol: f64, out: &mut Vec<u32>) {
        self.query_convex_filtered(planes, tol, None, out, |_, _| true)
    }

    /// [`SceneBvh::query_convex`], keeping only the triangles for which `keep(id, triangle)`
    /// holds (the triangle as given to [`SceneBvh::build`], read where the leaf test reads it),
    /// and with `ball = (c, r)` skipping the nodes whose (grown) box lies farther than `r`
    /// from `c` (`keep` then tests the triangles' own distance).
    pub fn query_convex_filtered(&self, planes: &[Plane], tol: f64, ball: Option<(DVec3, f64)>, out: &mut Vec<u32>, keep: impl FnMut(u32, &[DVec3; 3]) -> bool) {
        self.query_convex_meshlets(planes, tol, ball, out, keep, None, |_, _, _| false)
    }

    /// [`SceneBvh::query_convex_filtered`], where the root of each meshlet (`meshlets`, made
    /// by [`SceneBvh::meshlets`]) that the query reaches is first offered to `take`: when it
    /// takes it, none of the meshlet's triangles is tested or given. `take` is also told
    /// whether the root's box lies inside every plane (within `tol`; the ball aside): every
    /// triangle of the meshlet would then pass the planes' test; and how many triangles `out`
    /// holds then.
    #[allow(clippy::too_many_arguments)]
    pub fn query_convex_meshlets(
        &self,
        planes: &[Plane],
        tol: f64,
        ball: Option<(DVec3, f64)>,
        out: &mut Vec<u32>,
        mut keep: impl FnMut(u32, &[DVec3; 3]) -> bool,
        meshlets: Option<&crate::meshlet::Meshlets>,
        mut take: impl FnMut(u32, bool, usize) -> bool,
    ) {
        if self.tris.is_empty() {
            return;
        }
        // Planes past the 64th are always tested.
        let tested = |active: u64, k: usize| k >= 64 || active & (1u64 << k) != 0;
        let all: u64 = if planes.len() >= 64 { u64::MAX } else { (1u64 << planes.len()) - 1 };
        let mut stack: Vec<(u32, u64)> = Vec::with_capacity(64);
        stack.push((0, all));
        while let Some((i, mut active)) = stack.pop() {
            let node = &self.bvh2.nodes[i as usize];
            let a = node.aabb();
            let (min, max) = (a.min.as_dvec3(), a.max.as_dvec3());
            let grow = DVec3::splat(2.5e-7 * min.abs().max(max.abs()).max_element());
            let (min, max) = (min - grow, max + grow);
            if let Some((c, r)) = ball {
                if (c.clamp(min, max) - c).length_squared() > r * r {
                    continue;
                }
            }
            let mut outside = false;
            for (k, p) in planes.iter().enumerate() {
                if !tested(active, k) {
                    continue;
                }
                let pick = |far: bool| {
                    DVec3::new(
                        if (p.n.x > 0.0) == far { max.x } else { min.x },
                        if (p.n.y > 0.0) == far { max.y } else { min.y },
                        if (p.n.z > 0.0) == far { max.z } else { min.z },
                    )
                };
                if p.eval(pick(true)) < -tol {
                    outside = true;
                    break;
                }
                if k < 64 && p.eval(pick(false)) >= -tol {
                    active &= !(1u64 << k);
                }
            }
            if outside {
                continue;
            }
            if let Some(id) = meshlets.and_then(|m| m.rooted_at(i)) {
                if take(id, active == 0 && planes.len() <= 64, out.len()) {
                    continue;
                }
            }
            if node.is_leaf() {
                for k in node.first_index..node.first_index + node.prim_count {
                    let id = self.bvh2.primitive_indices[k as usize];
                    let t = &self.tris[k as usize];
                    let culled = planes.iter().enumerate().any(|(k, p)| tested(active, k) && t.iter().all(|v| p.eval(*v) < -tol));
                    if !culled && keep(id, t) {
                        out.push(id);
                    }
                }
            } else {
                stack.push((node.first_index, active));
                stack.push((node.first_index + 1, active));
            }
        }
    }

    /// Whether any triangle other than `skip` meets the open segment `origin + t·dir`,
    /// `t ∈ (tmin, tmax)` (through the wide BVH, made on first use).
    #[inline]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, tmin: f32, tmax: f32, skip: u32) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        let w = self.wide();
        let ray = Ray::new(origin, dir, tmin, tmax);
        !w.cw.ray_traverse_miss(ray, |r, k| if w.ids[k] == skip { f32::INFINITY } else { w.tris[k].intersect(r) })
    }

    /// The closest triangle hit by the ray in `(tmin, tmax)`, through the BVH2 (its
    /// triangles rounded to single precision as they are tested).
    #[inline]
    pub fn closest_hit(&self, origin: Vec3A, dir: Vec3A, tmin: f32, tmax: f32) -> Option<Hit> {
        if self.bvh2.nodes.is_empty() {
            return None;
        }
        let ray = Ray::new(origin, dir, tmin, tmax);
        let mut hit = RayHit::none();
        if self.bvh2.ray_traverse(ray, &mut hit, |r, k| f32_tri(&self.tris[k]).intersect(r)) {
            Some(Hit { triangle: self.bvh2.primitive_indices[hit.primitive_id as usize], t: hit.t })
        } else {
            None
        }
    }

    /// [`SceneBvh::closest_hit`] through the wide BVH (made on first use): the same distance,
    /// faster for many rays.
    #[inline]
    pub fn closest_hit_wide(&self, origin: Vec3A, dir: Vec3A, tmin: f32, tmax: f32) -> Option<Hit> {
        if self.tris.is_empty() {
            return None;
        }
        let w = self.wide();
        let ray = Ray::new(origin, dir, tmin, tmax);
        let mut hit = RayHit::none();
        if w.cw.ray_traverse(ray, &mut hit, |r, k| w.tris[k].intersect(r)) {
            Some(Hit { triangle: w.ids[hit.primitive_id as usize], t: hit.t })
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Vec<[DVec3; 3]> {
        let mut v = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (x, z) = (i as f64, j as f64);
                v.push([DVec3::new(x, 0.0, z), DVec3::new(x + 1.0, 0.0, z), DVec3::new(x, 0.0, z + 1.0)]);
            }
        }
        v
    }

    /// `obvhs`'s parallel build (its `parallel` feature: the sort, the AABBs and PLOC's
    /// search in chunks per thread) gives the same BVHs whatever the number of threads, so that
    /// candidate lists, and with them results, do not depend on it. Large enough for every
    /// parallel path (over 100k nodes for the sort, 4k for the search), with duplicated
    /// triangles (equal Morton codes, which the unstable sort may order either way).
    #[test]
    fn the_build_does_not_depend_on_the_number_of_threads() {
        let mut tris = grid(330);
        tris.extend_from_within(..3000);
        let build = |n: usize| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| SceneBvh::build(&tris));
        let (a, b) = (build(1), build(2));
        assert_eq!(a.bvh2.primitive_indices, b.bvh2.primitive_indices);
        assert_eq!(a.bvh2.nodes.len(), b.bvh2.nodes.len());
        assert!(a.bvh2.nodes.iter().zip(&b.bvh2.nodes).all(|(p, q)| p.aabb().min == q.aabb().min && p.aabb().max == q.aabb().max && p.first_index == q.first_index && p.prim_count == q.prim_count));
        let wide = |n: usize, b: &SceneBvh| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| b.prepare_rays());
        wide(1, &a);
        wide(2, &b);
        assert_eq!(a.wide().ids, b.wide().ids);
        assert_eq!(a.wide().cw.nodes.len(), b.wide().cw.nodes.len());
        assert_eq!(a.tri_pos, b.tri_pos);
    }

    /// The closest hit through the BVH2 (the camera's) and through the wide BVH (made on
    /// first use) give the brute force's distance bit for bit, on a triangle hit at that
    /// distance (ties on shared edges may pick either), and shadow rays agree with it; a soup
    /// of many sizes, rays from inside and outside, some aimed at vertices.
    #[test]
    fn rays_through_both_bvhs_match_brute_force() {
        let mut rng = crate::rng::SplitMix64::new(11);
        let mut tris = grid(40);
        tris.extend((0..3000).map(|_| {
            let c = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 40.0;
            let s = if rng.next_f64() < 0.1 { 8.0 } else { 0.5 };
            let mut v = || c + DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5) * s;
            [v(), v(), v()]
        }));
        let bvh = SceneBvh::build(&tris);
        let f32t: Vec<Triangle> = tris.iter().map(f32_tri).collect();
        let (mut hits, mut n) = (0, 0);
        for i in 0..4000 {
            let o = DVec3::new(rng.next_f64() * 60.0 - 10.0, rng.next_f64() * 30.0 - 5.0, rng.next_f64() * 60.0 - 10.0);
            let target = if i % 4 == 0 { tris[(rng.next_f64() * tris.len() as f64) as usize][0] } else { DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 40.0 };
            let (of, df) = (o.as_vec3a(), (target - o).as_vec3a() * 1.5);
            let ray = Ray::new(of, df, 1e-4, f32::INFINITY);
            let best = f32t.iter().map(|t| t.intersect(&ray)).fold(f32::INFINITY, f32::min);
            for (w, h) in [bvh.closest_hit(of, df, 1e-4, f32::INFINITY), bvh.closest_hit_wide(of, df, 1e-4, f32::INFINITY)].into_iter().enumerate() {
                match h {
                    // A ray through a triangle's vertex grazes its box's corner, which the f32
                    // slab test (or the wide BVH's quantized box) may round out of: it may
                    // find a farther hit, or none.
                    Some(h) => {
                        assert_eq!(f32t[h.triangle as usize].intersect(&ray).to_bits(), h.t.to_bits(), "ray {i} ({w}): the triangle given is hit there");
                        assert!(h.t.to_bits() == best.to_bits() || (i % 4 == 0 && h.t > best), "ray {i} ({w}): {} against {best}", h.t);
                    }
                    None => assert!(best.is_infinite() || i % 4 == 0, "ray {i}: a hit at {best} missed ({w})"),
                }
            }
            let blocked = best < 1.0;
            if i % 4 != 0 {
                assert_eq!(bvh.occluded(of, df, 1e-4, 1.0, u32::MAX), blocked, "ray {i}");
            }
            hits += best.is_finite() as usize;
            n += 1;
        }
        assert!(hits > n / 4 && hits < n, "{hits} of {n} rays hit: both cases are tested");
    }

    #[test]
    fn convex_query_matches_brute_force() {
        let tris = grid(20);
        let bvh = SceneBvh::build(&tris);
        let planes = [
            Plane::from_point_normal(DVec3::new(3.0, 0.0, 0.0), DVec3::X),
            Plane::from_point_normal(DVec3::new(7.5, 0.0, 0.0), -DVec3::X),
            Plane::from_point_normal(DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.3, 0.0, 1.0)),
        ];
        let mut got = Vec::new();
        bvh.query_convex(&planes, 0.0, &mut got);
        got.sort();
        let want: Vec<u32> = (0..tris.len() as u32)
            .filter(|&i| !planes.iter().any(|p| tris[i as usize].iter().all(|v| p.eval(*v) < 0.0)))
            .collect();
        assert_eq!(got, want);
    }

    /// Random soups far from the origin (f64 vertices f32 cannot hold, so the boxes are of
    /// rounded coordinates) and random convex regions, some holding whole subtrees: the query
    /// gives exactly the triangles the brute-force test keeps.
    #[test]
    fn convex_query_matches_brute_force_on_random_soups() {
        let mut rng = crate::rng::SplitMix64::new(7);
        for round in 0..40 {
            let base = DVec3::splat(1000.0 * (round % 4) as f64 + 0.123456789);
            let tris: Vec<[DVec3; 3]> = (0..2000)
                .map(|_| {
                    let c = base + DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 10.0;
                    let mut v = || c + DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 0.3;
                    [v(), v(), v()]
                })
                .collect();
            let bvh = SceneBvh::build(&tris);
            // The half-space up to the soup's extreme vertex along each axis holds that
            // vertex's triangle, though f32 may round the box of its leaf past the plane.
            for axis in 0..3 {
                let n = -DVec3::AXES[axis];
                let v = tris.iter().flatten().copied().max_by(|a, b| n.dot(*a).total_cmp(&n.dot(*b))).unwrap();
                let planes = [Plane { n, d: -n.dot(v) }];
                let mut got = Vec::new();
                bvh.query_convex(&planes, 0.0, &mut got);
                assert!(got.iter().any(|&i| tris[i as usize].contains(&v)), "round {round}, axis {axis}: the extreme triangle missed");
            }
            for _ in 0..10 {
                let k = 1 + (rng.next_f64() * 7.0) as usize;
                let planes: Vec<Plane> = (0..k)
                    .map(|_| {
                        let n = DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5).normalize();
                        let at = base + DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 10.0;
                        // Mostly regions that hold most of the soup, some cutting it finely.
                        Plane::from_point_normal(at - n * (rng.next_f64() * 8.0), n)
                    })
                    .collect();
                let tol = if round % 2 == 0 { 0.0 } else { 1e-9 };
                let mut got = Vec::new();
                bvh.query_convex(&planes, tol, &mut got);
                got.sort();
                let want: Vec<u32> = (0..tris.len() as u32)
                    .filter(|&i| !planes.iter().any(|p| tris[i as usize].iter().all(|v| p.eval(*v) < -tol)))
                    .collect();
                assert_eq!(got, want, "round {round}: {} planes", planes.len());
                // With a ball (nodes farther are skipped) and a filter given each triangle as
                // built: exactly the brute force's triangles with a vertex in the ball, the
                // ball's radius that of the soup's nearest vertex to its centre for some (the
                // f32 boxes must not lose it).
                let c = base + DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 10.0;
                let nearest = tris.iter().flatten().map(|v| (*v - c).length()).fold(f64::MAX, f64::min);
                let r = if rng.next_f64() < 0.3 { nearest } else { rng.next_f64() * 4.0 };
                let near = |t: &[DVec3; 3]| t.iter().any(|v| (*v - c).length() <= r);
                let mut seen = 0;
                let mut got = Vec::new();
                bvh.query_convex_filtered(&planes, tol, Some((c, r)), &mut got, |i, t| {
                    assert_eq!(*t, tris[i as usize], "the filter gets the triangle as built");
                    seen += 1;
                    near(t)
                });
                got.sort();
                let want: Vec<u32> = want.into_iter().filter(|&i| near(&tris[i as usize])).collect();
                assert_eq!(got, want, "round {round}: {} planes, ball {r} ({seen} triangles filtered)", planes.len());
            }
        }
    }

    #[test]
    fn planar_flags_follow_ids() {
        let mut tris = grid(6);
        // Degenerate triangles at scattered ids.
        for k in [0, 7, 20, 35] {
            tris[k] = [tris[k][0], tris[k][0], tris[k][1]];
        }
        let bvh = SceneBvh::build(&tris);
        let flat = |t: &[DVec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).length() > 0.0;
        let flags = bvh.planar(flat);
        assert_eq!(flags.len(), tris.len());
        for (i, t) in tris.iter().enumerate() {
            assert_eq!(flags[i], flat(t), "triangle {i}");
        }
    }

    #[test]
    fn rays_hit_and_skip() {
        let tris = grid(4);
        let bvh = SceneBvh::build(&tris);
        let o = Vec3A::new(0.2, 1.0, 0.2);
        let d = Vec3A::new(0.0, -1.0, 0.0);
        let h = bvh.closest_hit(o, d, 0.0, 10.0).unwrap();
        assert_eq!(h.triangle, 0);
        assert!((h.t - 1.0).abs() < 1e-6);
        assert!(bvh.occluded(o, d, 0.0, 10.0, u32::MAX));
        assert!(!bvh.occluded(o, d, 0.0, 10.0, 0));
        assert!(!bvh.occluded(o, d, 0.0, 0.5, u32::MAX));
    }
}
