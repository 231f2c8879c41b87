//! Root creation and growth of the visibility tree: occluder clipping and polytopes (Section
//! 3.4.1), depth culling (Fig. 3.18), BSP(RO) with the inherited hit (Fig. 3.17), and occluder
//! location in all leaves, right ones included (Algorithm 8).

use super::events::MeshFace;
use super::{Inner, Leaf, Ref, Slot, VisibilityTree, NO_HIT};
use linespace_geom::topology::MeshTopology;
use crate::occlusion::TreeStats;
use crate::polytope::{locate_in_chain, Polytope};
use linespace_geom::plucker::PluckerLine;
use linespace_geom::plane::{hull_planes, Plane};
use linespace_geom::polygon::{Polygon, PolygonStack};
use linespace_geom::rng::SplitMix64;
use linespace_geom::tolerance::{band_plane, AREA_REL_EPS, COPLANAR_REL_EPS, PLANE_REL_EPS};
use linespace_geom::DVec3;
use smallvec::SmallVec;
use std::collections::HashMap;

/// Relative tolerance of the depth-order tests (vertex against an occluder's plane). A vertex
/// within it of the plane is on it; what it decides is a sliver of that width.
const DEPTH_REL_EPS: f64 = 10.0 * PLANE_REL_EPS;

/// How occluder Q relates to the hit H of a leaf, for the rays of the leaf.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Depth {
    /// Q comes before H wherever both are hit: keep Q.
    Before,
    /// Q never comes before H: drop it.
    After,
    /// Q crosses H's plane: keep its part in front.
    Straddle,
}

impl VisibilityTree {
    /// The tree of `source` (a convex polygon in world coordinates, the receiving triangle or a
    /// tile of it) whose points look to the side of normal `up`, for ambient occlusion within
    /// `reach` (δ, or the farthest point of the polygonal hemisphere), with the candidate
    /// occluders (scene index, triangle). Each occluder is clipped to the source's upper side
    /// (and dropped if it lies within the coplanar band of the source's plane), below the plane parallel to it at `reach` and to the
    /// box around the ball that holds every point within `reach` of the source (what is cut is
    /// farther than `reach` from every point of S, so it can neither count nor hide what
    /// counts); the source is split by each occluder's plane when that plane crosses it.
    pub fn new(
        source: &Polygon,
        up: DVec3,
        reach: f64,
        occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
        seed: u64,
    ) -> VisibilityTree {
        Self::build(source, up, reach, occluders, seed, None)
    }

    /// [`VisibilityTree::new`] knowing the occluders' mesh connectivity (`topology` over the
    /// scene's triangles, `triangle` giving scene triangle `i`'s vertices): with settled cells
    /// (no falloff, the true sphere), the edges between two faces near every point of the
    /// source that it sees the same way are then no events (see
    /// [`VisibilityTree::set_mesh_events`]). Occluders that are not scene triangles kept whole
    /// (merged polygons, clipped or split ones) have every edge as an event.
    pub fn with_mesh(
        source: &Polygon,
        up: DVec3,
        reach: f64,
        occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
        seed: u64,
        topology: &MeshTopology,
        triangle: &dyn Fn(u32) -> [DVec3; 3],
    ) -> VisibilityTree {
        Self::build(source, up, reach, occluders, seed, Some((topology, triangle)))
    }

    fn build(
        source: &Polygon,
        up: DVec3,
        reach: f64,
        occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
        seed: u64,
        mesh: Option<(&MeshTopology, &dyn Fn(u32) -> [DVec3; 3])>,
    ) -> VisibilityTree {
        let origin = source.centroid();
        let src = source.translated(-origin);
        let n = up.normalize_or_zero();
        let radius = src.v.iter().map(|v| v.length()).fold(0.0, f64::max);
        let big = radius + reach;
        let scale = big.max(f64::MIN_POSITIVE);
        let up_plane = Plane::from_point_normal(DVec3::ZERO, n);
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        let clips = [
            up_plane,
            Plane { n: -n, d: reach * (1.0 + 1e-9) },
            Plane { n: t, d: big },
            Plane { n: -t, d: big },
            Plane { n: b, d: big },
            Plane { n: -b, d: big },
        ];
        let mut polytopes = Vec::new();
        let mut planes = Vec::new();
        let mut faces: Vec<Option<MeshFace>> = Vec::new();
        let mut count = 0;
        for (id, occ) in occluders {
            count += 1;
            let occ = occ.as_ref();
            let mut o = Polygon { v: occ.iter().map(|p| *p - origin).collect() };
            if o.v.len() < 3 {
                continue;
            }
            // A scene triangle given as it is (not a merged polygon): its mesh neighbours.
            let face = mesh.filter(|_| occ.len() == 3).and_then(|(topo, tri)| MeshFace::of(id, occ, &tri(id), topo));
            let mut kept = true;
            // The occluder's normal: for a triangle its edges' cross product, for a (convex,
            // planar) merged polygon its area vector.
            let normal = if occ.len() == 3 { (occ[1] - occ[0]).cross(occ[2] - occ[0]) } else { o.area_vector() };
            let band = band_plane(&up_plane, normal, COPLANAR_REL_EPS * scale);
            for c in std::iter::once(&band).chain(&clips[1..]) {
                match o.clip_above(c, scale) {
                    Some(p) => o = p,
                    None => {
                        kept = false;
                        break;
                    }
                }
            }
            // What lies within the coplanar band of the source's plane is part of it: nearly
            // parallel occluders are clipped by the band's top (a z-fighting twin of the
            // receiver vanishes), steeper ones by the plane itself (no slit under a wall
            // standing on the source), and anything left entirely within the band is dropped.
            if !kept || o.v.iter().all(|v| n.dot(*v) <= COPLANAR_REL_EPS * scale) {
                continue;
            }
            let av = o.area_vector();
            let area = av.length();
            if !(area > AREA_REL_EPS * scale * scale) {
                continue;
            }
            let o_plane = Plane::from_point_normal(o.centroid(), av / area);
            // Kept whole by the clips (the same vertices, as translated) and the source not split
            // by its plane.
            let intact = face.is_some() && o.v.len() == 3 && o.v.iter().zip(occ).all(|(a, b)| *a == *b - origin);
            match src.split_plane(&o_plane, scale) {
                (Some(a), Some(c)) => {
                    polytopes.push(Polytope::new(&src.v, &a, false, &o, id));
                    planes.push(o_plane);
                    polytopes.push(Polytope::new(&src.v, &c, false, &o, id));
                    planes.push(o_plane.flipped());
                    faces.extend([None, None]);
                }
                (Some(p), None) => {
                    polytopes.push(Polytope::new(&src.v, &p, true, &o, id));
                    planes.push(o_plane);
                    faces.push(if intact { face } else { None });
                }
                (None, Some(p)) => {
                    polytopes.push(Polytope::new(&src.v, &p, true, &o, id));
                    planes.push(o_plane.flipped());
                    faces.push(if intact { face } else { None });
                }
                (None, None) => {}
            }
        }
        assert!(polytopes.len() < Ref::MAX_POLYTOPES as usize, "too many occluders for one tree");
        let mut tree = VisibilityTree {
            origin,
            source: src,
            up: up_plane,
            scale,
            reach,
            stats: TreeStats { occluders: count, polytopes: polytopes.len(), ..Default::default() },
            polytopes,
            planes,
            nodes: Vec::new(),
            leaves: Vec::new(),
            root: Ref::FREE,
            near_root: Ref::FREE,
            pieces: HashMap::new(),
            shafts: Vec::new(),
            shaft_bytes: 0,
            rng: SplitMix64::new(seed),
            leaf_bytes: 0,
            stack: PolygonStack::default(),
            frag: Polygon::default(),
            neg: Polygon::default(),
            hits: PolygonStack::default(),
            reuse: true,
            cover_first: true,
            miss_cutoff: true,
            settle_near: true,
            settled_for: None,
            has_mesh: mesh.is_some(),
            mesh_events: true,
            faces,
            near: Vec::new(),
            lone: Vec::new(),
            events: Vec::new(),
            mark: Vec::new(),
            validate_each_expansion: false,
            budget: usize::MAX,
        };
        tree.reset();
        tree
    }

    /// Back to the root: one undefined leaf with every occluder of the source (the pieces made
    /// by depth culling are dropped too). Queries stay exact: the tree regrows lazily.
    pub fn reset(&mut self) {
        let base = self.stats.polytopes;
        self.polytopes.truncate(base);
        self.planes.truncate(base);
        self.pieces = HashMap::new();
        self.shafts.truncate(base);
        self.shaft_bytes = self.shafts.iter().flatten().map(|s| s.capacity() * std::mem::size_of::<Plane>()).sum();
        self.nodes = Vec::new();
        self.leaves = Vec::new();
        self.leaf_bytes = 0;
        // With mesh events the near occluders have a tree of their own (see `events`).
        let (near, far): (Vec<u32>, Vec<u32>) = (0..base as u32).partition(|&o| self.is_near(o));
        self.root = if far.is_empty() {
            Ref::FREE
        } else {
            self.leaf_bytes += far.capacity() * 4;
            self.leaves.push(Leaf { hit: NO_HIT, culled: true, list: far, events: Vec::new() });
            Ref::leaf(self.leaves.len() - 1)
        };
        self.near_root = if near.is_empty() {
            Ref::FREE
        } else {
            let events: Vec<u32> = (0..self.events.len() as u32).collect();
            self.leaf_bytes += (near.capacity() + events.capacity()) * 4;
            self.leaves.push(Leaf { hit: NO_HIT, culled: true, list: near, events });
            Ref::leaf(self.leaves.len() - 1)
        };
        self.note_memory();
    }

    pub(super) fn get_slot(&self, slot: Slot) -> Ref {
        match slot {
            Slot::Root => self.root,
            Slot::NearRoot => self.near_root,
            Slot::Child { node, side } => self.nodes[node as usize].child[side as usize],
        }
    }

    pub(super) fn set_slot(&mut self, slot: Slot, r: Ref) {
        match slot {
            Slot::Root => self.root = r,
            Slot::NearRoot => self.near_root = r,
            Slot::Child { node, side } => self.nodes[node as usize].child[side as usize] = r,
        }
    }

    /// Where Q's polygon lies against H's plane, and H's against Q's (each oriented positive
    /// on its own part of the source, where the rays that hit it come from).
    fn depth_order(&self, q: u32, h: u32) -> Depth {
        let tol = DEPTH_REL_EPS * self.scale;
        let sides = |verts: &[DVec3], p: &Plane| {
            verts.iter().fold((false, false), |(pos, neg), v| {
                let e = p.eval(*v);
                (pos || e > tol, neg || e < -tol)
            })
        };
        let (qp, qn) = sides(&self.polytopes[q as usize].occ, &self.planes[h as usize]);
        if !qp {
            return Depth::After;
        }
        if !qn {
            return Depth::Before;
        }
        let (hp, hn) = sides(&self.polytopes[h as usize].occ, &self.planes[q as usize]);
        if !hn {
            return Depth::After;
        }
        if !hp {
            return Depth::Before;
        }
        Depth::Straddle
    }

    /// The faces of the shaft of polytope `h`: the convex hull of its part of the source and
    /// its occluder (made once per polytope). A ray of the source that reaches H passes, before
    /// it, only through this hull.
    fn shaft(&mut self, h: u32) -> &[Plane] {
        let i = h as usize;
        if self.shafts.len() <= i {
            self.shafts.resize(self.polytopes.len().max(i + 1), None);
        }
        if self.shafts[i].is_none() {
            let p = &self.polytopes[i];
            let mut pts: Vec<DVec3> = p.part.as_deref().unwrap_or(&self.source.v).to_vec();
            pts.extend_from_slice(&p.occ);
            let tol = DEPTH_REL_EPS * self.scale;
            // Pushed out by the depth tolerance: the shaft only ever grows (conservative).
            let planes: Vec<Plane> = hull_planes(&pts, self.scale).into_iter().map(|q| Plane { n: q.n, d: q.d + tol * q.n.length() }).collect();
            self.shaft_bytes += planes.capacity() * std::mem::size_of::<Plane>();
            self.shafts[i] = Some(planes);
        }
        self.shafts[i].as_deref().unwrap_or(&[])
    }

    /// What of Q can come before H for the rays that all hit H: Q clipped to H's shaft (and
    /// so to the front of H's plane), as a polytope of the tree made once per pair: `Some(q)`
    /// when all of Q can, `None` when none of it can.
    fn front_piece(&mut self, q: u32, h: u32, straddle: bool) -> Option<u32> {
        if let Some(&p) = self.pieces.get(&(q, h)) {
            return (p != NO_HIT).then_some(p);
        }
        let occ = Polygon::from_slice(&self.polytopes[q as usize].occ);
        let (scale, hp) = (self.scale, self.planes[h as usize]);
        let shaft = self.shaft(h).to_vec();
        let mut piece = Some(occ);
        let mut cut = false;
        for pl in shaft.iter().chain(straddle.then_some(&hp)) {
            let Some(p) = piece.take() else { break };
            if p.v.iter().all(|v| pl.eval(*v) >= 0.0) {
                piece = Some(p);
                continue;
            }
            cut = true;
            piece = p.clip_above(pl, scale);
        }
        let piece = piece.filter(|p| p.area() > AREA_REL_EPS * scale * scale);
        let id = match piece {
            Some(_) if !cut => q,
            Some(p) => {
                let qp = &self.polytopes[q as usize];
                let part = qp.part.as_ref().map(|v| Polygon::from_slice(v));
                let poly = Polytope::new(&self.source.v, part.as_ref().unwrap_or(&self.source), part.is_none(), &p, qp.source);
                let plane = self.planes[q as usize];
                self.polytopes.push(poly);
                self.planes.push(plane);
                self.stats.depth_pieces += 1;
                (self.polytopes.len() - 1) as u32
            }
            None => NO_HIT,
        };
        self.pieces.insert((q, h), id);
        (id != NO_HIT).then_some(id)
    }

    /// Depth culling (Fig. 3.18, beyond the thesis in two ways): the occluders of a leaf whose
    /// rays all hit `hit` that can come before it, each restricted to what lies in front of
    /// H's plane (crossing occluders are cut, not assumed away) and inside H's shaft (dense
    /// neighbours whose planes all cross H's are dropped unless they reach into the shaft).
    pub(super) fn cull(&mut self, list: Vec<u32>, hit: u32) -> Vec<u32> {
        let mut out = Vec::with_capacity(list.len());
        for q in list {
            self.stats.depth_tests += 1;
            match self.depth_order(q, hit) {
                Depth::After => {}
                d => {
                    if let Some(p) = self.front_piece(q, hit, d == Depth::Straddle) {
                        out.push(p);
                    }
                }
            }
        }
        out
    }

    /// Whether the rays through polytope `o` may be settled as occluded (settled cells are on,
    /// see `set_settle_near`): every vertex of its occluder lies within δ of every vertex of
    /// the source (distance is convex, so every point of the one is within δ of every point
    /// of the other), with a relative margin far above rounding so that the depth limit's
    /// disc clip of any fragment projected onto it keeps the whole.
    pub(super) fn settles(&self, o: u32) -> bool {
        let Some(delta) = self.settled_for else { return false };
        let r2 = (delta * (1.0 - 1e-9)).powi(2);
        let occ = &self.polytopes[o as usize].occ;
        self.source.v.iter().all(|s| occ.iter().all(|v| (*v - *s).length_squared() <= r2))
    }

    /// Whether occluder `o` may come within the reach of `x` (its bounding sphere does).
    #[inline]
    pub(super) fn near(&self, o: u32, x: DVec3) -> bool {
        let (c, r) = self.polytopes[o as usize].bounding_sphere();
        (c - x).length() - r <= self.reach
    }

    /// Whether undefined leaf `leaf` answers for the fragment `frag` from `x` as it stands, by
    /// its inherited hit, in one pass over its occluders: when every one is out of reach of x
    /// (`Some(true)`: a listed occluder that comes first is out of reach, and the part of the
    /// inherited hit within reach cannot be hidden by one, what hides a point being nearer than
    /// it), or, with the miss cut-off, when every ray of the fragment misses by a margin each
    /// one within reach ([`Polytope::misses_outward`]; `Some(false)`; those out of reach do not
    /// matter, as before). `None`: the leaf must grow.
    pub(super) fn settled_as_is(&mut self, leaf: usize, x: DVec3, frag: &Polygon, reach: f64) -> Option<bool> {
        let mut far = true;
        let mut tests = 0;
        for &o in &self.leaves[leaf].list {
            if self.near(o, x) {
                far = false;
                tests += 1;
                if !(self.miss_cutoff && self.polytopes[o as usize].misses_outward(x, frag, reach)) {
                    self.stats.cover_tests += tests;
                    return None;
                }
            }
        }
        self.stats.cover_tests += tests;
        Some(far)
    }

    /// The occluder that replaces a leaf (beyond the thesis's random choice, which Section
    /// 3.4.3 notes has no optimal rule here): the first one hit by the ray from `x` through the
    /// centre of the queried fragment, so that depth culling behind it clears the most; when
    /// that ray hits none, one within reach of `x` that every ray of the fragment hits, else a
    /// random one within reach (any one when none is). Every choice is exact.
    fn choose(&mut self, list: &[u32], x: DVec3, frag: &Polygon) -> u32 {
        let centre = frag.centroid();
        let dir = centre - x;
        let probe = Polygon::from_slice(&[centre]);
        let mut best = (f64::INFINITY, u32::MAX);
        for &o in list {
            self.stats.cover_tests += 1;
            if self.polytopes[o as usize].covers_outward(x, &probe) {
                let pl = &self.planes[o as usize];
                let den = pl.n.dot(dir);
                if den != 0.0 {
                    let t = -pl.eval(x) / den;
                    if t > 0.0 && t < best.0 {
                        best = (t, o);
                    }
                }
            }
        }
        if best.1 != u32::MAX {
            return best.1;
        }
        let near: Vec<u32> = list.iter().copied().filter(|&o| self.near(o, x)).collect();
        let pool: &[u32] = if near.is_empty() { list } else { &near };
        let start = self.rng.below(pool.len());
        if self.cover_first {
            for k in 0..pool.len() {
                let o = pool[(start + k) % pool.len()];
                self.stats.cover_tests += 1;
                if self.polytopes[o as usize].covers_outward(x, frag) {
                    return o;
                }
            }
        }
        pool[start]
    }

    /// Grow undefined leaf `leaf` (at `slot`) for the fragment `frag` seen from `x`: depth-cull
    /// its occluders against its hit; if none is left it becomes a terminal; otherwise it is
    /// replaced by BSP(RO): left leaves keep the inherited hit, the right leaf hits RO, and the
    /// other occluders are located in all of them. Returns what now stands at `slot`.
    pub(super) fn expand(&mut self, leaf: usize, slot: Slot, x: DVec3, frag: &Polygon) -> Ref {
        let Leaf { hit, culled, list, .. } = std::mem::take(&mut self.leaves[leaf]);
        self.leaf_bytes -= list.capacity() * 4;
        let list = if hit != NO_HIT && !culled { self.cull(list, hit) } else { list };
        if list.is_empty() {
            let r = Ref::terminal(hit);
            self.set_slot(slot, r);
            return r;
        }
        let pick = self.choose(&list, x, frag);
        let first = self.nodes.len();
        let k = self.polytopes[pick as usize].hrep.len();
        let inherit = Ref::terminal(hit);
        for i in 0..k {
            let line = self.polytopes[pick as usize].hrep[i];
            let next = if i + 1 == k { Ref::hit(pick) } else { Ref((first + i + 1) as u32) };
            self.nodes.push(Inner { line, child: [inherit, next] });
        }
        let chain: SmallVec<[PluckerLine; 4]> = (0..k).map(|i| self.nodes[first + i].line).collect();
        let (left, right, tests) = locate_in_chain(&self.polytopes, &chain, &self.source.v, self.scale, &list, pick);
        self.stats.locate_tests += tests;
        for (i, l) in left.into_iter().enumerate() {
            if !l.is_empty() {
                self.leaf_bytes += l.capacity() * 4;
                self.nodes[first + i].child[0] = Ref::leaf(self.leaves.len());
                self.leaves.push(Leaf { hit, culled: true, list: l, events: Vec::new() });
            }
        }
        if self.settles(pick) {
            // Every ray of the right cell meets RO within δ: whatever comes before it, the
            // cell is wholly occluded (see `set_settle_near`).
            self.stats.settled_near += 1;
        } else if !right.is_empty() {
            self.leaf_bytes += right.capacity() * 4;
            self.nodes[first + k - 1].child[1] = Ref::leaf(self.leaves.len());
            self.leaves.push(Leaf { hit: pick, culled: false, list: right, events: Vec::new() });
        }
        let r = Ref(first as u32);
        self.set_slot(slot, r);
        self.stats.expansions += 1;
        self.note_memory();
        if self.validate_each_expansion {
            if let Err(e) = self.validate() {
                panic!("after expansion {}: {e}", self.stats.expansions);
            }
        }
        r
    }
}
