//! The lazy occlusion BSP tree in Plücker space (thesis 2.2–2.3, Algorithms 2–5).
//!
//! One tree serves one light S and one receiving plane (a triangle T, upper side chosen by the
//! query normal). Its leaves are occlusion classes of the lines from S towards T:
//! *unoccluded* ([`NodeRef::FREE`]), *occluded* ([`NodeRef::OCCLUDED`]) or *undefined* (a leaf
//! holding the occluders that may still block its lines). Queries grow the tree: a fragment of
//! S reaching an undefined leaf replaces it by BSP(RO) for an occluder RO of the leaf (one
//! hiding the fragment, else the nearest on the line through its centre, else random), the
//! leaf's other occluders are located in BSP(RO) from their V-rep, and the fragment goes on.
//!
//! Phases, one file each: [`build`] (root creation, Algorithm 3, and leaf expansion with
//! occluder location, Algorithm 4), [`query`] (Algorithm 5 with an explicit stack), and
//! [`validate`] (structural and semantic self-checks used by the tests).
//!
//! All geometry is held in a local frame centred on the light (better-conditioned Plücker
//! moments for scenes far from the origin); the public methods take world coordinates.

mod build;
mod query;
mod validate;

use crate::polytope::Polytope;
use linespace_geom::plane::Plane;
use linespace_geom::plucker::PluckerLine;
use linespace_geom::polygon::{Polygon, PolygonStack};
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;

pub use validate::ValidationError;

/// A reference to a node: an inner node index, an undefined leaf (high bit set), or one of the
/// two terminal classes shared by the whole tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NodeRef(pub u32);

impl NodeRef {
    pub const OCCLUDED: NodeRef = NodeRef(u32::MAX);
    pub const FREE: NodeRef = NodeRef(u32::MAX - 1);
    const LEAF_BIT: u32 = 1 << 31;

    #[inline]
    fn leaf(i: usize) -> NodeRef {
        NodeRef(i as u32 | Self::LEAF_BIT)
    }
    #[inline]
    fn is_terminal(self) -> bool {
        self == Self::OCCLUDED || self == Self::FREE
    }
    #[inline]
    fn leaf_index(self) -> Option<usize> {
        (!self.is_terminal() && self.0 & Self::LEAF_BIT != 0).then_some((self.0 & !Self::LEAF_BIT) as usize)
    }
    #[inline]
    fn inner_index(self) -> Option<usize> {
        (self.0 & Self::LEAF_BIT == 0).then_some(self.0 as usize)
    }
}

/// An inner node: a Plücker hyperplane (an occluder's edge line) and its two subtrees,
/// `child[0]` the negative side (left), `child[1]` the positive side (right).
#[derive(Clone, Copy, Debug)]
pub struct Inner {
    pub line: PluckerLine,
    pub child: [NodeRef; 2],
}

/// Counters of what a tree did (thesis Table 2.1, Fig. 2.22; STYLE habit 10).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TreeStats {
    pub occluders: usize,
    pub polytopes: usize,
    pub queries: u64,
    pub expansions: u64,
    pub plane_tests: u64,
    pub splits: u64,
    pub fragments: u64,
    pub locate_tests: u64,
    pub cover_tests: u64,
    /// Visibility trees: depth-order tests, and occluder pieces made by depth culling.
    pub depth_tests: u64,
    pub depth_pieces: u64,
    /// Visibility trees: fragments settled by distance culling without growing the tree.
    pub far_cutoffs: u64,
    /// Visibility trees: cells settled as wholly occluded within δ by an occluder near every
    /// point of the source (`VisibilityTree::set_settle_near`).
    pub settled_near: u64,
    /// Restarts inside a query: the tree passed its budget while a query was growing it, was
    /// reset, and the query went on from the root for the fragments it had not settled.
    pub query_restarts: u64,
    pub peak_bytes: usize,
    /// Silhouette trees: edges of the polytopes, and those that can be visual events.
    pub edges: usize,
    pub event_edges: usize,
    /// Silhouette trees: fragments that no event of their leaf crosses, classified by one line.
    pub probes: u64,
    /// Silhouette trees: crossing tests of a fragment against an event edge.
    pub event_tests: u64,
    /// Fragments found to miss every occluder of their undefined leaf, answered free without
    /// growing it (`choose`).
    pub missed_all: u64,
    /// Polytopes whose light part was narrowed to the lines that reach the tree's region, and
    /// those dropped because none of their lines does (see `OcclusionTree::narrow_to_region`).
    pub parts_narrowed: usize,
    pub parts_unseen: usize,
}

impl TreeStats {
    /// The work counted since `before` (a snapshot of the same tree): the counters' differences;
    /// sizes (occluders, polytopes, edges, narrowed parts) and the peak memory as now.
    pub fn since(&self, before: &TreeStats) -> TreeStats {
        TreeStats {
            queries: self.queries - before.queries,
            expansions: self.expansions - before.expansions,
            plane_tests: self.plane_tests - before.plane_tests,
            splits: self.splits - before.splits,
            fragments: self.fragments - before.fragments,
            locate_tests: self.locate_tests - before.locate_tests,
            cover_tests: self.cover_tests - before.cover_tests,
            depth_tests: self.depth_tests - before.depth_tests,
            depth_pieces: self.depth_pieces - before.depth_pieces,
            far_cutoffs: self.far_cutoffs - before.far_cutoffs,
            settled_near: self.settled_near - before.settled_near,
            query_restarts: self.query_restarts - before.query_restarts,
            probes: self.probes - before.probes,
            event_tests: self.event_tests - before.event_tests,
            missed_all: self.missed_all - before.missed_all,
            ..*self
        }
    }
}

/// The lazy occlusion BSP of one light and one receiving plane.
pub struct OcclusionTree {
    /// World position of the local frame's origin.
    origin: DVec3,
    /// The light clipped to the receiver's upper side, local frame (empty: nothing reaches T).
    light: Polygon,
    light_plane: Plane,
    /// Scale of the configuration (for relative tolerances), local frame.
    scale: f64,
    polytopes: Vec<Polytope>,
    nodes: Vec<Inner>,
    leaves: Vec<Vec<u32>>,
    /// Per leaf (same index as `leaves`): the pending chain whose location it waits for, or
    /// `u32::MAX` when its list is final (see [`Pending`]).
    leaf_chain: Vec<u32>,
    /// Chains whose occluders are not located yet.
    pending: Vec<Pending>,
    root: NodeRef,
    rng: SplitMix64,
    leaf_bytes: usize,
    static_bytes: usize,
    stats: TreeStats,
    /// Reused query stack.
    stack: PolygonStack<Slot>,
    /// The fragment being pushed, and the negative part of its last split (reused buffers).
    frag: Polygon,
    neg: Polygon,
    reuse: bool,
    /// Prefer an occluder that hides the whole queried fragment when growing the tree.
    cover_first: bool,
    /// Check the whole tree after every expansion (tests; quadratic cost).
    validate_each_expansion: bool,
    /// Locate a new chain's occluders in its left leaves when a fragment first reaches each
    /// (default), or at once as the thesis does (see [`Pending`]).
    lazy_location: bool,
    /// Bytes past which a query restarts the tree (see [`OcclusionTree::set_budget`]).
    budget: usize,
    /// Silhouette events (see [`OcclusionTree::with_topology`]): leaves are split by one event
    /// edge at a time, and a fragment that no event of its leaf crosses is classified by one
    /// line. `false`: the thesis's BSP(O) chains over every edge of every occluder.
    events: bool,
    /// Silhouette trees: the event edges, each as the polytope of the lines from the light (or
    /// its part) through the edge's segment (`occ` = the two ends, `hrep` = the edge's line).
    event_lines: Vec<Polytope>,
    /// Silhouette trees: the polytope each event edge belongs to, and the polytope of the
    /// face on its other side when that one does not list it (`u32::MAX`: none).
    event_owner: Vec<[u32; 2]>,
    /// Scratch marks over the polytopes (event filtering).
    mark: Vec<bool>,
    /// Silhouette trees: per undefined leaf (same index as `leaves`), the event edges that may
    /// cross its cell, located from their V-rep like the occluders.
    leaf_events: Vec<Vec<u32>>,
}

/// A BSP(RO) chain hung in the tree whose left leaves' occluders are located only when a
/// fragment first reaches the leaf (beyond the thesis, which locates them all at once: most
/// left leaves are never reached, and a chain whose replaced leaf's fragment RO covers may
/// have none reached at all). `list` is the replaced leaf's occluders, `pick` RO; the chain's
/// nodes are `first .. first + k`, their left leaves `leaf0 .. leaf0 + k`. `state` keeps, per
/// entry of `list`, what location has found so far: the orientations on the hyperplanes tested
/// (bit j set: positive on `h_j`), how many were tested (bits 16..24) and whether the last was
/// negative (bit 24: location stops there). Same lists, so the same tree, as locating at once;
/// no hyperplane is tested twice for an entry.
#[derive(Default)]
struct Pending {
    list: Vec<u32>,
    state: Vec<u32>,
    pick: u32,
    first: u32,
    leaf0: u32,
    k: u32,
    /// Left leaves not located yet (the lists are dropped at zero).
    unresolved: u32,
}

/// Where a node reference is stored: the root, or child `side` of inner node `node`.
#[derive(Clone, Copy, Debug)]
enum Slot {
    Root,
    Child { node: u32, side: u8 },
}

impl OcclusionTree {
    pub fn stats(&self) -> TreeStats {
        self.stats
    }

    /// Number of inner nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The light after clipping by the receiver's plane, in world coordinates.
    pub fn clipped_light(&self) -> Polygon {
        self.light.translated(self.origin)
    }

    /// Current memory held by the tree (nodes, leaf lists, polytopes), in bytes.
    pub fn bytes(&self) -> usize {
        self.static_bytes
            + self.nodes.capacity() * std::mem::size_of::<Inner>()
            + self.leaves.capacity() * std::mem::size_of::<Vec<u32>>()
            + self.leaf_chain.capacity() * 4
            + self.pending.capacity() * std::mem::size_of::<Pending>()
            + self.leaf_events.capacity() * std::mem::size_of::<Vec<u32>>()
            + self.leaf_bytes
    }

    fn note_memory(&mut self) {
        let b = self.bytes();
        if b > self.stats.peak_bytes {
            self.stats.peak_bytes = b;
        }
    }

    /// Lines from the light to the point: the exact visible fragments of the light seen from
    /// `x` (world coordinates), as convex polygons in world coordinates.
    pub fn visible_fragments(&mut self, x: DVec3) -> Vec<Polygon> {
        let mut out = Vec::new();
        let origin = self.origin;
        self.query_local(x - origin, |p| out.push(p.translated(origin)));
        out
    }

    /// The world position of the tree's local frame (the light's centroid): the fragments
    /// [`OcclusionTree::visit_local`] gives are relative to it.
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// The plane of the tree's light in its local frame (emitting side positive).
    pub fn light_plane_local(&self) -> Plane {
        self.light_plane
    }

    /// The scale of the tree's configuration (for relative tolerances).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Visit the visible fragments of the light from `x` (world coordinates) in the tree's
    /// local frame (world minus [`OcclusionTree::origin`]), without copying them.
    pub fn visit_local(&mut self, x: DVec3, visit: impl FnMut(&Polygon)) {
        let xl = x - self.origin;
        self.query_local(xl, visit);
    }

    /// `∫ cos θ dω` over the visible part of the light from `x` with unit upper normal `n`
    /// (world coordinates). Radiance times this is the irradiance.
    pub fn irradiance_factor(&mut self, x: DVec3, n: DVec3) -> f64 {
        let xl = x - self.origin;
        let mut e = 0.0;
        self.query_local(xl, |p| e += linespace_geom::lambert::irradiance_factor(p, xl, n));
        e
    }

    /// When `reuse` is false, the tree is reset to its root before every query (the "modified
    /// version" of thesis Table 2.1), to measure what coherence between queries buys.
    pub fn set_reuse(&mut self, reuse: bool) {
        self.reuse = reuse;
    }

    /// Choose occluders that cover the queried fragment, or else its centre, first (default),
    /// or purely at random as in the thesis.
    pub fn set_cover_first(&mut self, on: bool) {
        self.cover_first = on;
    }

    /// Bound the tree's memory *within* a query (between queries the caller decides): when an
    /// expansion finds the tree above `bytes` and the query has settled a fragment since the
    /// last restart, the tree is reset and the query goes on from the root with the fragments
    /// it has not settled yet. Exact either way (every fragment's class is found from the root
    /// of any tree of the same polytopes); the guard on progress makes a budget smaller than
    /// what one fragment needs cost time, never termination. `usize::MAX`: no bound (default).
    pub fn set_budget(&mut self, bytes: usize) {
        self.budget = bytes;
    }

    /// Locate the occluders of a new BSP(RO) chain's left leaves when a fragment first reaches
    /// each (default), or all at once when the chain is made, as in the thesis (to measure what
    /// the lazy location saves: the same lists, so the same tree and values).
    pub fn set_lazy_location(&mut self, on: bool) {
        self.lazy_location = on;
    }

    /// Run [`OcclusionTree::validate`] after every expansion and panic on the first failure
    /// (for tests: it costs a walk of the whole tree each time).
    pub fn set_validate_each_expansion(&mut self, on: bool) {
        self.validate_each_expansion = on;
    }
}
