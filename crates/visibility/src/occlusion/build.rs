//! Root creation (Algorithm 3) and the growth step: a leaf replaced by BSP(RO), the leaf's other
//! occluders located in it (Algorithm 4).

use super::{Inner, NodeRef, OcclusionTree, Slot, TreeStats};
use crate::polytope::{locate_in_chain, polytopes_for, Polytope};
use linespace_geom::plucker::PluckerLine;
use smallvec::SmallVec;
use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;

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
        occluders: impl Iterator<Item = (u32, [DVec3; 3])>,
        seed: u64,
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

        let mut polytopes = Vec::new();
        let mut count = 0;
        if light_c.len() >= 3 {
            for (id, t) in occluders {
                count += 1;
                let o = Polygon::from_slice(&[t[0] - origin, t[1] - origin, t[2] - origin]);
                polytopes_for(&light_c, &light_plane, &receiver, &o, id, scale, &mut polytopes);
            }
        }
        let mut leaves = Vec::new();
        let root = if polytopes.is_empty() {
            NodeRef::FREE
        } else {
            leaves.push((0..polytopes.len() as u32).collect::<Vec<u32>>());
            NodeRef::leaf(0)
        };
        let static_bytes = polytopes.len() * std::mem::size_of::<Polytope>();
        let leaf_bytes = leaves.iter().map(|l: &Vec<u32>| l.capacity() * 4).sum();
        let mut tree = OcclusionTree {
            origin,
            light: light_c,
            light_plane,
            scale,
            stats: TreeStats { occluders: count, polytopes: polytopes.len(), ..Default::default() },
            polytopes,
            nodes: Vec::new(),
            leaves,
            root,
            rng: SplitMix64::new(seed),
            leaf_bytes,
            static_bytes,
            stack: Vec::new(),
            reuse: true,
            cover_first: true,
            validate_each_expansion: false,
            budget: usize::MAX,
        };
        tree.note_memory();
        tree
    }

    /// Back to the root (all occluders in one undefined leaf), keeping the polytopes, and
    /// releasing the memory of the grown tree. Queries stay exact: the tree regrows lazily.
    pub fn reset(&mut self) {
        self.nodes = Vec::new();
        self.leaves = Vec::new();
        self.leaf_bytes = 0;
        if self.polytopes.is_empty() {
            self.root = NodeRef::FREE;
        } else {
            let all: Vec<u32> = (0..self.polytopes.len() as u32).collect();
            self.leaf_bytes = all.capacity() * 4;
            self.leaves.push(all);
            self.root = NodeRef::leaf(0);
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
    fn choose(&mut self, list: &[u32], x: DVec3, frag: &Polygon) -> u32 {
        let start = self.rng.below(list.len());
        if self.cover_first {
            let centre = frag.centroid();
            let dir = centre - x;
            let mut best = (f64::INFINITY, u32::MAX);
            for k in 0..list.len() {
                let o = list[(start + k) % list.len()];
                self.stats.cover_tests += 1;
                let p = &self.polytopes[o as usize];
                let (whole, probe) = p.covers_and_probe(x, frag, centre);
                if whole {
                    return o;
                }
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
                return best.1;
            }
        }
        list[start]
    }

    /// Replace undefined leaf `leaf` (stored at `slot`) by BSP(RO) for an occluder RO of
    /// the leaf, and locate the leaf's other occluders in it. Returns the new subtree's root.
    ///
    /// BSP(RO) is a chain over RO's edge hyperplanes h_1..h_k: the negative child of each is a
    /// leaf of lines missing RO, the positive child of h_k the occluded class.
    pub(super) fn expand(&mut self, leaf: usize, slot: Slot, x: DVec3, frag: &Polygon) -> NodeRef {
        let list = std::mem::take(&mut self.leaves[leaf]);
        self.leaf_bytes -= list.capacity() * 4;
        let pick = self.choose(&list, x, frag);
        let first = self.nodes.len();
        let k = self.polytopes[pick as usize].hrep.len();
        // The chain, all left children unoccluded until an occluder is located there.
        for i in 0..k {
            let line = self.polytopes[pick as usize].hrep[i];
            let next = if i + 1 == k { NodeRef::OCCLUDED } else { NodeRef((first + i + 1) as u32) };
            self.nodes.push(Inner { line, child: [NodeRef::FREE, next] });
        }
        // Locate the others (Algorithm 4): along the chain, to the left leaf on a negative or
        // mixed orientation, on down the chain on a positive or mixed one (the occluded end
        // needs no list).
        let chain: SmallVec<[PluckerLine; 6]> = (0..k).map(|i| self.nodes[first + i].line).collect();
        let (left_lists, _, tests) = locate_in_chain(&self.polytopes, &chain, &self.light.v, self.scale, &list, pick);
        self.stats.locate_tests += tests;
        for (i, l) in left_lists.into_iter().enumerate() {
            if !l.is_empty() {
                self.leaf_bytes += l.capacity() * 4;
                self.nodes[first + i].child[0] = NodeRef::leaf(self.leaves.len());
                self.leaves.push(l);
            }
        }
        let r = NodeRef(first as u32);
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
