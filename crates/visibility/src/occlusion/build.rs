//! Root creation (Algorithm 3) and the growth step: a leaf replaced by BSP(RO), the leaf's other
//! occluders located in it (Algorithm 4).

use super::{Inner, NodeRef, OcclusionTree, Pending, Slot, TreeStats};
use crate::polytope::{locate_in_chain, polytopes_for, FragmentCone, Narrowing, Polytope, Orientation, SidePlanes};
use linespace_geom::plucker::PluckerLine;
use smallvec::SmallVec;
use linespace_geom::plane::Plane;
use linespace_geom::polygon::{Polygon, PolygonStack};
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;

/// Chains of at most this many hyperplanes have their left leaves located one by one (see
/// `Pending`); longer ones (merged coplanar polygons) all at once.
const PENDING_MAX_EDGES: u32 = 16;

impl OcclusionTree {
    /// Algorithm 3 (`createRoot`). `light` is the emitting polygon in world coordinates (it emits
    /// towards `(v1 − v0) × (v2 − v0)`), `receiver` the plane of the receiving triangle with its
    /// upper side positive, `scale` the size of the configuration (light to receiver), and
    /// `occluders` the candidate triangles (with their scene indices). `seed` fixes the random
    /// choices of the tree.
    pub fn new(
        light: &Polygon,
        receiver: Plane,
        scale: f64,
        occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
        seed: u64,
    ) -> OcclusionTree {
        Self::build(light, receiver, scale, occluders, seed, None)
    }

    /// [`OcclusionTree::new`] for occluders that are faces of meshes (`topology` over the scene's
    /// triangles, by scene index): only the edges that can be visual events become hyperplanes
    /// (beyond the thesis; its Fig. 1.17). An edge between two faces is *no* event for this
    /// tree when both faces are candidates, neither is clipped (by the light's or the receiver's
    /// plane or the coplanar band), and every vertex of the (clipped) light lies strictly in
    /// front of both faces' planes or strictly behind both (normals made consistent across
    /// the edge): a line from the light crossing the edge then passes from one face into the
    /// other, and its class does not change there. Every other edge stays an event.
    ///
    /// Growth differs. A fragment reaching an undefined leaf is occluded at once when one of
    /// the leaf's occluders hides all of it. Else, if it crosses one of the leaf's events (its
    /// lines to x pass through the edge's segment), the leaf is split by that edge's
    /// hyperplane, the leaf's occluders located on both sides — or, when every edge of the
    /// event's occluder is an event, replaced by the thesis's BSP(O) chain for it. Else the
    /// fragment has one class (its lines are connected and change class only through events),
    /// that of the line through its centroid against the leaf's occluders — watertight, since
    /// the two faces of a skipped edge test it with exactly opposite signs. That class is not
    /// cached: the real lines of a cell need not be connected.
    pub fn with_topology(
        light: &Polygon,
        receiver: Plane,
        scale: f64,
        occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
        seed: u64,
        topology: &linespace_geom::topology::MeshTopology,
    ) -> OcclusionTree {
        Self::build(light, receiver, scale, occluders, seed, Some((topology, &[], false)))
    }

    /// [`OcclusionTree::with_topology`] for a tree that will be asked only about points in the
    /// convex hull of `viewpoints` (world coordinates; one point, a segment, a tile's
    /// rectangle): an edge between two whole faces is also no event when every viewpoint lies
    /// strictly in front of both faces' planes or strictly behind both. Every line of the tree
    /// that passes through the edge runs from a point x of the hull to a point y of the light
    /// through a point p of the edge between them, and the two faces see it the same way from
    /// x exactly when they do from y (x − p and y − p point opposite ways, and both planes
    /// hold p): it passes from one face into the other, as when the light's vertices decide.
    /// The from-point silhouette of a mesh is much smaller than its silhouette from a whole
    /// light, so trees of single points (or small tiles) keep far fewer events. With `narrow`
    /// (and viewpoints forming a convex polygon, a segment or a point, as for
    /// [`OcclusionTree::narrow_to_region`]) every polytope's light part is narrowed to the
    /// lines that also reach the viewpoints' hull, and the polytopes none of whose lines does
    /// are dropped, before the events are made (their event lines then have the narrowed
    /// parts: each still holds every line of the tree through its edge).
    #[allow(clippy::too_many_arguments)]
    pub fn with_topology_from(
        light: &Polygon,
        receiver: Plane,
        scale: f64,
        occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
        seed: u64,
        topology: &linespace_geom::topology::MeshTopology,
        viewpoints: &[DVec3],
        narrow: bool,
    ) -> OcclusionTree {
        Self::build(light, receiver, scale, occluders, seed, Some((topology, viewpoints, narrow)))
    }

    fn build(
        light: &Polygon,
        receiver: Plane,
        scale: f64,
        occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
        seed: u64,
        topology: Option<(&linespace_geom::topology::MeshTopology, &[DVec3], bool)>,
    ) -> OcclusionTree {
        // Local frame centred on the light.
        let origin = light.centroid();
        let local = light.translated(-origin);
        let receiver = Plane { n: receiver.n, d: receiver.d + receiver.n.dot(origin) }.normalized();
        let scale = scale.max(local.max_abs_coord()).max(f64::MIN_POSITIVE);
        let av = local.area_vector();
        let light_plane = Plane::from_point_normal(DVec3::ZERO, av.normalize_or_zero());
        // The light first clipped to the receiver's upper hemisphere.
        let light_c = local.clip_above(&receiver, scale).unwrap_or_default();

        let mut polytopes = Vec::with_capacity(occluders.size_hint().0 + occluders.size_hint().0 / 8);
        let mut count = 0;
        // Silhouette trees: the viewpoints (local frame), and whether to narrow to their hull.
        let viewpoints: Vec<DVec3> = topology.map_or(Vec::new(), |(_, v, _)| v.iter().map(|p| *p - origin).collect());
        let narrow = topology.is_some_and(|(_, _, n)| n) && !viewpoints.is_empty();
        let (mut parts_narrowed, mut parts_unseen) = (0, 0);
        // Scene index → the polytopes of an occluder kept whole (not clipped): one, or one per
        // side of its plane when the plane crosses the light (each with its part of the light),
        // and whether it was one polytope over the whole light before narrowing.
        let mut whole: Vec<WholeFace> = Vec::new();
        if light_c.len() >= 3 {
            for (id, t) in occluders {
                count += 1;
                let o = Polygon { v: t.as_ref().iter().map(|p| *p - origin).collect() };
                let before = polytopes.len();
                polytopes_for(&light_c, &light_plane, &receiver, &o, id, scale, &mut polytopes);
                let made = &polytopes[before..];
                let kept_whole = (made.len() == 1 || made.len() == 2 && made.iter().all(|p| p.part.is_some())) && made.iter().all(|p| p.occ.len() == 3 && p.occ[..] == o.v[..]);
                let single = made.len() == 1 && made[0].part.is_none();
                if narrow {
                    let mut k = before;
                    while k < polytopes.len() {
                        match polytopes[k].narrow_to_region(&light_c, &light_plane, &viewpoints, scale) {
                            Narrowing::Unseen => {
                                polytopes.remove(k);
                                parts_unseen += 1;
                                continue;
                            }
                            Narrowing::Narrowed => parts_narrowed += 1,
                            Narrowing::Kept => {}
                        }
                        k += 1;
                    }
                }
                if topology.is_some() && kept_whole && polytopes.len() > before {
                    whole.push(WholeFace { id, first: before as u32, count: (polytopes.len() - before) as u8, single, sides: [None; 2] });
                }
            }
        }
        let mut event_edges = polytopes.iter().map(|p| p.hrep.len()).sum::<usize>();
        let edges = event_edges;
        // Event edges between two whole faces are listed once (from the face of lower index).
        let mut shared = std::collections::HashSet::new();
        let mut twins = std::collections::HashMap::new();
        if let Some((topo, _, _)) = topology {
            event_edges -= skip_non_events(&mut polytopes, &mut whole, topo, &light_c, &viewpoints, scale, &mut shared, &mut twins);
        }
        // Silhouette trees: one line polytope per event edge (an edge shared by two faces is
        // listed from each; both split the same way).
        let (mut event_lines, mut event_owner) = (Vec::new(), Vec::new());
        if topology.is_some() {
            for (i, p) in polytopes.iter().enumerate() {
                let k = p.occ.len();
                for e in 0..k {
                    if p.events & (1u8 << e) != 0 && !shared.contains(&(i as u32, e as u8)) {
                        event_owner.push([i as u32, twins.get(&(i as u32, e as u8)).copied().unwrap_or(u32::MAX)]);
                        event_lines.push(p.edge_polytope(e, k));
                    }
                }
            }
        }
        let mut leaves = Vec::new();
        let root = if polytopes.is_empty() {
            NodeRef::FREE
        } else {
            leaves.push((0..polytopes.len() as u32).collect::<Vec<u32>>());
            NodeRef::leaf(0)
        };
        let leaf_events: Vec<Vec<u32>> = if leaves.is_empty() { Vec::new() } else { vec![(0..event_lines.len() as u32).collect()] };
        let static_bytes = (polytopes.len() + event_lines.len()) * std::mem::size_of::<Polytope>();
        let leaf_bytes = leaves.iter().chain(leaf_events.iter()).map(|l: &Vec<u32>| l.capacity() * 4).sum();
        let mut tree = OcclusionTree {
            origin,
            light: light_c,
            light_plane,
            scale,
            stats: TreeStats { occluders: count, polytopes: polytopes.len(), edges, event_edges, parts_narrowed, parts_unseen, ..Default::default() },
            polytopes,
            nodes: Vec::new(),
            leaf_chain: vec![u32::MAX; leaves.len()],
            leaves,
            pending: Vec::new(),
            root,
            rng: SplitMix64::new(seed),
            leaf_bytes,
            static_bytes,
            stack: PolygonStack::default(),
            frag: Polygon::default(),
            neg: Polygon::default(),
            reuse: true,
            cover_first: true,
            validate_each_expansion: false,
            lazy_location: true,
            budget: usize::MAX,
            events: topology.is_some(),
            event_lines,
            event_owner,
            leaf_events,
            mark: Vec::new(),
        };
        tree.note_memory();
        tree
    }

    /// Narrow every polytope's light part to the lines that also reach `region` (world
    /// coordinates, a convex polygon holding every point the tree will be asked about; see
    /// [`Polytope::narrow_to_region`]), and drop the polytopes none of whose lines reaches it.
    /// Call before the first query. Returns how many shrank and how many were dropped.
    pub fn narrow_to_region(&mut self, region: &[DVec3]) -> (usize, usize) {
        assert!(self.nodes.is_empty(), "narrow_to_region before the first query");
        let local: Vec<DVec3> = region.iter().map(|r| *r - self.origin).collect();
        let (mut narrowed, mut unseen) = (0, 0);
        // Silhouette trees' event lines refer to their polytopes by index: kept there.
        let droppable = !self.events;
        let (light, light_plane, scale) = (&self.light, &self.light_plane, self.scale);
        self.polytopes.retain_mut(|p| match p.narrow_to_region(light, light_plane, &local, scale) {
            Narrowing::Kept => true,
            Narrowing::Narrowed => {
                narrowed += 1;
                true
            }
            Narrowing::Unseen => {
                unseen += droppable as usize;
                !droppable
            }
        });
        self.stats.parts_narrowed += narrowed;
        self.stats.parts_unseen += unseen;
        if unseen > 0 {
            self.stats.polytopes = self.polytopes.len();
            self.static_bytes -= unseen * std::mem::size_of::<Polytope>();
            self.reset();
        }
        (narrowed, unseen)
    }

    /// Back to the root (all occluders in one undefined leaf), keeping the polytopes, and
    /// releasing the memory of the grown tree. Queries stay exact: the tree regrows lazily.
    pub fn reset(&mut self) {
        self.nodes = Vec::new();
        self.leaves = Vec::new();
        self.leaf_chain = Vec::new();
        self.pending = Vec::new();
        self.leaf_events = Vec::new();
        self.leaf_bytes = 0;
        if self.polytopes.is_empty() {
            self.root = NodeRef::FREE;
        } else {
            let all: Vec<u32> = (0..self.polytopes.len() as u32).collect();
            self.leaf_bytes = all.capacity() * 4;
            self.leaves.push(all);
            self.leaf_chain.push(u32::MAX);
            if self.events {
                let ev: Vec<u32> = (0..self.event_lines.len() as u32).collect();
                self.leaf_bytes += ev.capacity() * 4;
                self.leaf_events.push(ev);
            }
            self.root = NodeRef::leaf(0);
        }
    }

    /// BSP(O) for occluder `pick`: a chain over its edge hyperplanes, every left child
    /// unoccluded until an occluder is located there, the last right child occluded. Returns
    /// the first node's index and the chain's lines.
    fn push_chain(&mut self, pick: u32) -> (usize, SmallVec<[PluckerLine; 4]>) {
        let first = self.nodes.len();
        let chain = self.polytopes[pick as usize].hrep.clone();
        let k = chain.len();
        for (i, &line) in chain.iter().enumerate() {
            let next = if i + 1 == k { NodeRef::OCCLUDED } else { NodeRef((first + i + 1) as u32) };
            self.nodes.push(Inner { line, child: [NodeRef::FREE, next] });
        }
        (first, chain)
    }

    /// Hang a grown subtree `r` at `slot`, count the expansion, note the memory, and check
    /// the whole tree when asked.
    fn finish_expansion(&mut self, slot: Slot, r: NodeRef) {
        self.set_slot(slot, r);
        self.stats.expansions += 1;
        self.note_memory();
        if self.validate_each_expansion {
            if let Err(e) = self.validate() {
                panic!("after expansion {}: {e}", self.stats.expansions);
            }
        }
    }

    pub(super) fn get_slot(&self, slot: Slot) -> NodeRef {
        match slot {
            Slot::Root => self.root,
            Slot::Child { node, side } => self.nodes[node as usize].child[side as usize],
        }
    }

    pub(super) fn set_slot(&mut self, slot: Slot, r: NodeRef) {
        match slot {
            Slot::Root => self.root = r,
            Slot::Child { node, side } => self.nodes[node as usize].child[side as usize] = r,
        }
    }

    /// The occluder that replaces a leaf: the first (from a random start) whose shadow covers the
    /// whole fragment being queried, so that the fragment is settled at once; otherwise the one
    /// nearest to `x` on the line from `x` through the fragment's centre, so that at least that
    /// much of the fragment is settled by the new subtree (and, behind a tessellated surface,
    /// the fragment is tiled by the layer nearest to x, whose shadows are the largest, rather
    /// than cut by the edges of every layer); a random one when that line meets none (thesis
    /// 2.3.3). Every choice is exact.
    ///
    /// `None` (with the cover-first choice): every line from the fragment to x misses every
    /// occluder of the leaf by a margin ([`Polytope::cover_probe_miss`]), so the fragment is
    /// free as it stands and the leaf need not grow for it (it stays undefined; a point in full
    /// light no longer grows a path of expansions through the occluders around its shaft).
    fn choose(&mut self, list: &[u32], x: DVec3, frag: &Polygon, reach: f64) -> Option<u32> {
        let start = self.rng.below(list.len());
        if self.cover_first {
            let centre = frag.centroid();
            let dir = centre - x;
            let cone = FragmentCone::new(x, frag, dir);
            let mut best = (f64::INFINITY, u32::MAX);
            let mut all_miss = true;
            for k in 0..list.len() {
                let o = list[(start + k) % list.len()];
                self.stats.cover_tests += 1;
                let p = &self.polytopes[o as usize];
                if cone.as_ref().is_some_and(|c| c.misses(p)) {
                    continue;
                }
                let (whole, probe, misses) = p.cover_probe_miss(x, frag, centre, reach);
                if whole {
                    return Some(o);
                }
                all_miss &= misses;
                if probe {
                    let n = (p.occ[1] - p.occ[0]).cross(p.occ[2] - p.occ[0]);
                    let den = n.dot(dir);
                    if den != 0.0 {
                        let t = n.dot(p.occ[0] - x) / den;
                        if t < best.0 {
                            best = (t, o);
                        }
                    }
                }
            }
            if best.1 != u32::MAX {
                return Some(best.1);
            }
            if all_miss {
                return None;
            }
        }
        Some(list[start])
    }

    /// Replace undefined leaf `leaf` (stored at `slot`) by BSP(RO) for an occluder RO of
    /// the leaf, and locate the leaf's other occluders in it. Returns the new subtree's root.
    ///
    /// BSP(RO) is a chain over RO's edge hyperplanes h_1..h_k: the negative child of each is a
    /// leaf of lines missing RO, the positive child of h_k the occluded class.
    pub(super) fn expand(&mut self, leaf: usize, slot: Slot, x: DVec3, frag: &Polygon, reach: f64) -> NodeRef {
        if let Some(&c) = self.leaf_chain.get(leaf).filter(|&&c| c != u32::MAX) {
            self.locate_pending(c as usize, leaf);
            if self.get_slot(slot) == NodeRef::FREE {
                return NodeRef::FREE;
            }
        }
        let list = std::mem::take(&mut self.leaves[leaf]);
        let Some(pick) = self.choose(&list, x, frag, reach) else {
            self.leaves[leaf] = list;
            self.stats.missed_all += 1;
            return NodeRef::FREE;
        };
        let (first, chain) = self.push_chain(pick);
        let r = NodeRef(first as u32);
        if list.len() == 1 {
            // RO alone: every left leaf is free.
            self.leaf_bytes -= list.capacity() * 4;
        } else {
            // The others are located when a fragment first reaches a left leaf
            // ([`OcclusionTree::locate_pending`]); the list stays counted until then.
            let (c, k) = (self.pending.len() as u32, chain.len() as u32);
            let leaf0 = self.leaves.len() as u32;
            for i in 0..chain.len() {
                self.nodes[first + i].child[0] = NodeRef::leaf(self.leaves.len());
                self.leaves.push(Vec::new());
                self.leaf_chain.push(c);
            }
            let state = if k <= PENDING_MAX_EDGES { vec![0u32; list.len()] } else { Vec::new() };
            self.leaf_bytes += state.capacity() * 4;
            self.pending.push(Pending { list, state, pick, first: first as u32, leaf0, k, unresolved: k });
            if !self.lazy_location {
                for leaf in leaf0..leaf0 + k {
                    if self.leaf_chain[leaf as usize] != u32::MAX {
                        self.locate_pending(c as usize, leaf as usize);
                    }
                }
            }
        }
        self.finish_expansion(slot, r);
        r
    }

    /// Locate the occluders of left leaf `leaf` of pending chain `c` (Algorithm 4, for that
    /// leaf): an occluder goes to the left leaf of hyperplane `h_i` when it is not entirely
    /// positive on `h_i` and not entirely negative on any earlier one (location down the chain
    /// stops there). A leaf that gets none becomes free. A chain of more than
    /// [`PENDING_MAX_EDGES`] hyperplanes is located whole at its first reached leaf.
    fn locate_pending(&mut self, c: usize, leaf: usize) {
        let p = &mut self.pending[c];
        let (first, k) = (p.first as usize, p.k as usize);
        let lines: SmallVec<[PluckerLine; 4]> = self.nodes[first..first + k].iter().map(|n| n.line).collect();
        let mut located: SmallVec<[(usize, Vec<u32>); 4]> = SmallVec::new();
        if p.state.is_empty() {
            let (left, _, tests) = locate_in_chain(&self.polytopes, &lines, &self.light.v, self.scale, &p.list, p.pick);
            self.stats.locate_tests += tests;
            located.extend(left.into_iter().enumerate());
            p.unresolved = 0;
        } else {
            let i = leaf - p.leaf0 as usize;
            let planes: SmallVec<[SidePlanes; 4]> = lines[..=i].iter().map(|h| SidePlanes::new(h, &self.light.v, self.scale)).collect();
            let mut out = Vec::with_capacity(p.list.len());
            let mut tests = 0u64;
            for (&o, st) in p.list.iter().zip(p.state.iter_mut()) {
                if o == p.pick {
                    continue;
                }
                let (mut s, mut t) = (*st, (*st >> 16) & 0xff);
                let stopped = |s: u32| s & (1 << 24) != 0;
                while t as usize <= i && !stopped(s) {
                    tests += 1;
                    match self.polytopes[o as usize].orientation(&lines[t as usize], &planes[t as usize], self.scale) {
                        Orientation::Positive => s |= 1 << t,
                        Orientation::Negative => s |= 1 << 24,
                        Orientation::Both => {}
                    }
                    t += 1;
                }
                *st = (s & !(0xff << 16)) | (t << 16);
                // Stopped before h_i: not in this leaf; else in it unless positive on h_i.
                let before = stopped(s) && ((t - 1) as usize) < i;
                if !before && s & (1 << i) == 0 {
                    out.push(o);
                }
            }
            self.stats.locate_tests += tests;
            located.push((i, out));
            p.unresolved -= 1;
        }
        if p.unresolved == 0 {
            self.leaf_bytes -= (p.list.capacity() + p.state.capacity()) * 4;
            p.list = Vec::new();
            p.state = Vec::new();
        }
        for (i, mut l) in located {
            let leaf = self.nodes[first + i].child[0].leaf_index().expect("a pending chain's left leaf");
            self.leaf_chain[leaf] = u32::MAX;
            if l.is_empty() {
                // The emptied leaf stays in the vector, unreferenced.
                self.nodes[first + i].child[0] = NodeRef::FREE;
            } else {
                l.shrink_to_fit();
                self.leaf_bytes += l.capacity() * 4;
                self.leaves[leaf] = l;
            }
        }
        self.note_memory();
    }
}

/// An occluder kept whole (see `OcclusionTree::build`): its scene index, its polytopes
/// (`first..first + count`: one, or one per part of the light), whether it was one polytope over
/// the whole light before narrowing (the lines through its edges are then those of any other
/// such face across the edge), and which side of it the light and the viewpoints lie on.
struct WholeFace {
    id: u32,
    first: u32,
    count: u8,
    single: bool,
    sides: [Option<bool>; 2],
}

/// Clear the event bit of every edge between two whole faces that the light, or the
/// `viewpoints` (local coordinates; none: the light alone), see the same way (see
/// [`OcclusionTree::with_topology`] and [`OcclusionTree::with_topology_from`]); returns how
/// many polytope edges were cleared. A face whose plane crosses the light (two polytopes, one
/// per part of the light) can only be seen the same way as its neighbour from the viewpoints;
/// the edge is then cleared in both its polytopes (a line through the edge lands in one part
/// or the other, and passes from the face into the neighbour either way).
#[allow(clippy::too_many_arguments)]
fn skip_non_events(
    polytopes: &mut [Polytope],
    whole: &mut [WholeFace],
    topo: &linespace_geom::topology::MeshTopology,
    light: &Polygon,
    viewpoints: &[DVec3],
    scale: f64,
    shared: &mut std::collections::HashSet<(u32, u8)>,
    twins: &mut std::collections::HashMap<(u32, u8), u32>,
) -> usize {
    let mut cleared = 0;
    let side = |occ: &[DVec3], source: &[DVec3]| if source.is_empty() { None } else { crate::polytope::facing(occ, source, scale) };
    // Which side of each whole face the light and the viewpoints are on, once per face
    // (flipping a normal swaps it); the faces by scene index.
    for w in whole.iter_mut() {
        let occ = &polytopes[w.first as usize].occ;
        w.sides = [side(occ, &light.v), side(occ, viewpoints)];
    }
    whole.sort_unstable_by_key(|w| w.id);
    let find = |id: u32| whole.binary_search_by_key(&id, |w| w.id).ok();
    for a in 0..whole.len() {
        let (id, mine) = (whole[a].id, whole[a].sides);
        for k in 0..3 {
            let Some((nb, flipped)) = topo.neighbour(id, k) else { continue };
            let Some(b) = find(nb) else { continue };
            let theirs = whole[b].sides;
            if crate::polytope::same_side(mine, theirs, flipped) {
                let w = &whole[a];
                for pi in w.first..w.first + w.count as u32 {
                    polytopes[pi as usize].events &= !(1u8 << k);
                    cleared += 1;
                }
            } else if whole[a].single && whole[b].single && whole[b].first < whole[a].first {
                // An event shared by two whole faces: the same lines from either; one suffices.
                let (pi, qi) = (whole[a].first, whole[b].first);
                shared.insert((pi, k as u8));
                // The edge is listed from the other face (qi), with this one as its twin.
                if let Some(j) = (0..3).find(|&j| topo.neighbour(nb, j).is_some_and(|(t, _)| t == id)) {
                    twins.insert((qi, j as u8), pi);
                }
            }
        }
    }
    cleared
}

impl OcclusionTree {
    /// The events of `events` that may cross a cell whose occluders are `list`: those with a
    /// face of `list` on either side (lines through an edge are limits of lines through its
    /// faces, so an edge none of whose faces has lines in the cell has none in its interior),
    /// without those of occluder `skip`.
    fn events_of(&mut self, list: &[u32], events: &[u32], skip: u32) -> Vec<u32> {
        let owner = &self.event_owner;
        crate::polytope::events_in_cell(&mut self.mark, self.polytopes.len(), list, events, |e| owner[e as usize], |[a, _]| a == skip)
    }

    /// A silhouette tree's leaf replaced by BSP(O) for occluder `pick` (a chain over its edges,
    /// the occluded class at its end), the leaf's occluders and events located along it (O's
    /// own events dropped: no line inside a left leaf of the chain passes through O's edges).
    fn expand_chain_events(&mut self, leaf: usize, slot: Slot, pick: u32) -> NodeRef {
        let list = std::mem::take(&mut self.leaves[leaf]);
        let events = std::mem::take(&mut self.leaf_events[leaf]);
        self.leaf_bytes -= (list.capacity() + events.capacity()) * 4;
        let (first, chain) = self.push_chain(pick);
        let (left, _, t1) = locate_in_chain(&self.polytopes, &chain, &self.light.v, self.scale, &list, pick);
        self.stats.locate_tests += t1;
        let eleft: Vec<Vec<u32>> = left.iter().map(|l| self.events_of(l, &events, pick)).collect();
        let mut reused = false;
        for (i, (l, ev)) in left.into_iter().zip(eleft).enumerate() {
            if l.is_empty() {
                continue;
            }
            self.leaf_bytes += (l.capacity() + ev.capacity()) * 4;
            let idx = if reused {
                self.leaves.push(l);
                self.leaf_events.push(ev);
                self.leaves.len() - 1
            } else {
                reused = true;
                self.leaves[leaf] = l;
                self.leaf_events[leaf] = ev;
                leaf
            };
            self.nodes[first + i].child[0] = NodeRef::leaf(idx);
        }
        if !reused {
            // The emptied leaf stays in the vector, unreferenced (as the thesis chain leaves it).
            self.leaves[leaf] = Vec::new();
        }
        let r = NodeRef(first as u32);
        self.finish_expansion(slot, r);
        r
    }
}



impl OcclusionTree {
    /// Whether some line from the fragment `frag` (on the light) to `x` passes through the
    /// interior of the segment `a`–`b` (an edge of occluder line `h`); x on the line: no (the
    /// segments from the light to x meet it at x only, and they are open there).
    fn crosses(&self, x: DVec3, reach: f64, frag: &Polygon, h: &PluckerLine, a: DVec3, b: DVec3) -> bool {
        crate::polytope::fragment_meets_segment(x, reach, frag, &self.light_plane, h, a, b, false)
    }

    /// A silhouette tree's step at undefined leaf `leaf` (stored at `slot`) for fragment `frag`
    /// from `x` (see [`OcclusionTree::with_topology`]): the grown subtree to go on from, or the
    /// fragment's class as a terminal when it needs no growth (the leaf stays as it is).
    pub(super) fn expand_events(&mut self, leaf: usize, slot: Slot, x: DVec3, frag: &Polygon, reach: f64) -> NodeRef {
        // First (one pass over the leaf's occluders): one that hides the whole fragment settles
        // it (events behind or beyond it do not matter there); else whether the line through
        // the fragment's centroid is hidden, its class if no event crosses the fragment.
        let centre = frag.centroid();
        let mut probe_hit = false;
        {
            let cone = FragmentCone::new(x, frag, centre - x);
            let list = &mut self.leaves[leaf];
            for j in 0..list.len() {
                self.stats.cover_tests += 1;
                let p = &self.polytopes[list[j] as usize];
                if cone.as_ref().is_some_and(|c| c.misses(p)) {
                    continue;
                }
                let (whole, probe) = p.covers_and_probe(x, frag, centre, reach);
                if whole {
                    // Coherence: the next fragment of this leaf most likely meets it too.
                    list.swap(0, j);
                    return NodeRef::OCCLUDED;
                }
                probe_hit |= probe;
            }
        }
        // An event of the leaf that the fragment's lines cross, from a random start.
        let n = self.leaf_events[leaf].len();
        let start = self.rng.below(n.max(1));
        let mut found = None;
        for j in 0..n {
            let e = self.leaf_events[leaf][(start + j) % n];
            let ev = &self.event_lines[e as usize];
            self.stats.event_tests += 1;
            if self.crosses(x, reach, frag, &ev.hrep[0], ev.occ[0], ev.occ[1]) {
                found = Some(e);
                break;
            }
        }
        let Some(split) = found else {
            // One class for the whole fragment: that of the line through its centroid.
            self.stats.probes += 1;
            return if probe_hit { NodeRef::OCCLUDED } else { NodeRef::FREE };
        };
        let owner = self.event_owner[split as usize][0];
        let p = &self.polytopes[owner as usize];
        if p.events.count_ones() as usize >= p.hrep.len() {
            // Every edge of the event's occluder is an event (a lone triangle, a clipped or
            // split face): the thesis's BSP(O), whose last right child is occluded.
            return self.expand_chain_events(leaf, slot, owner);
        }
        // Split the leaf by the event's hyperplane; locate its occluders and events on both sides.
        let line = self.event_lines[split as usize].hrep[0];
        let list = std::mem::take(&mut self.leaves[leaf]);
        let events = std::mem::take(&mut self.leaf_events[leaf]);
        self.leaf_bytes -= (list.capacity() + events.capacity()) * 4;
        let planes = crate::polytope::SidePlanes::new(&line, &self.light.v, self.scale);
        let scale = self.scale;
        let sort = |items: &[u32], pool: &[Polytope], skip: u32, tests: &mut u64| {
            let (mut neg, mut pos) = (Vec::new(), Vec::new());
            for &o in items {
                if o == skip {
                    continue;
                }
                *tests += 1;
                match pool[o as usize].orientation(&line, &planes, scale) {
                    crate::polytope::Orientation::Positive => pos.push(o),
                    crate::polytope::Orientation::Negative => neg.push(o),
                    crate::polytope::Orientation::Both => {
                        pos.push(o);
                        neg.push(o);
                    }
                }
            }
            (neg, pos)
        };
        let mut tests = 0;
        let (neg, pos) = sort(&list, &self.polytopes, u32::MAX, &mut tests);
        self.stats.locate_tests += tests;
        let keep: Vec<u32> = events.iter().copied().filter(|&e| e != split).collect();
        let (eneg, epos) = (self.events_of(&neg, &keep, u32::MAX), self.events_of(&pos, &keep, u32::MAX));
        let mut child = [NodeRef::FREE; 2];
        // The emptied leaf's slot is reused for the negative side.
        for (side, l, ev) in [(0usize, neg, eneg), (1, pos, epos)] {
            if l.is_empty() {
                continue;
            }
            self.leaf_bytes += (l.capacity() + ev.capacity()) * 4;
            if side == 0 {
                self.leaves[leaf] = l;
                self.leaf_events[leaf] = ev;
                child[0] = NodeRef::leaf(leaf);
            } else {
                child[1] = NodeRef::leaf(self.leaves.len());
                self.leaves.push(l);
                self.leaf_events.push(ev);
            }
        }
        let r = NodeRef(self.nodes.len() as u32);
        self.nodes.push(Inner { line, child });
        self.finish_expansion(slot, r);
        r
    }
}
