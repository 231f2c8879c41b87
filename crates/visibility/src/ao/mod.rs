//! The lazy from-polygon *visibility* BSP (thesis Chapter 3, Algorithms 7–9) and exact ambient
//! occlusion over it.
//!
//! One tree serves one source polygon S (a receiving triangle, or a tile of one) and the side of
//! its plane its points look to. Its leaves are visibility classes of the rays leaving S:
//! *free* ([`Ref::FREE`], the rays miss every occluder), *hit* (a terminal naming the first
//! occluder of all its rays) or *undefined* (a leaf holding the occluders that may still come
//! first, and the hit occluder inherited from above — the farthest possible hit of its rays).
//!
//! Orientation: every line goes from the source outwards, `x → p`; V-rep lines from S's
//! vertices to the occluder's, query lines from the point x to a point p of a hemisphere face.
//! The side of `x → p` with hyperplane h is `p · (m_h + d_h × x) − m_h · x` (the negative of the
//! occlusion tree's `light → x` convention). Right children (index 1) hold the positive side.
//!
//! Depth (beyond the thesis, which assumes occluders never interpenetrate): in a leaf whose rays
//! all hit H, an occluder Q is kept only where it can come before H. Q entirely behind H's plane
//! (seen from H's part of S), or H entirely in front of Q's plane, drops Q; Q entirely in front
//! of H's plane, or H entirely behind Q's plane, keeps Q whole; otherwise Q straddles H's plane
//! and is replaced by its part in front of that plane (a new polytope of the tree, cached per
//! pair). This is exact for any two convex polygons, crossing or not, so interpenetrating
//! triangles need no preprocessing.
//!
//! Phases, one file each: [`build`] (root, leaf expansion with depth culling and inheritance),
//! [`query`] (Algorithm 9 with an explicit stack), [`fragment`] (what a hit fragment
//! contributes: the three cases of visibleFragment, Lambert, falloff), [`hemisphere`] (the
//! polygonal hemisphere) and [`validate`].

mod build;
mod events;
pub mod fragment;
pub mod hemisphere;
mod query;
mod validate;

use crate::occlusion::TreeStats;
use crate::polytope::Polytope;
use hemisphere::Hemisphere;
use linespace_geom::plane::Plane;
use linespace_geom::plucker::PluckerLine;
use linespace_geom::polygon::{Polygon, PolygonStack};
use linespace_geom::rng::SplitMix64;
use linespace_geom::DVec3;
use std::collections::HashMap;

pub use validate::AoValidationError;

/// How the occlusion distance δ bounds what counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthLimit {
    /// The true ball of radius δ: a visible fragment is clipped by the disc in which the ball
    /// cuts its occluder's plane (arcs as chords of 0.02 rad, area-preserving). Independent of
    /// the tessellation.
    Sphere,
    /// The thesis's limit: the polygonal hemisphere's faces (vertices on the sphere).
    Polygon,
}

/// How directions are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Weighting {
    /// Lambert's cosine: AO = (1/π) ∫ vis cos θ dω (the thesis; Blender, Mitsuba).
    #[default]
    Cosine,
    /// Uniform over the hemisphere: AO = (1/2π) ∫ vis dω, the fraction of directions
    /// (libigl's `ambient_occlusion`, MeshLab's GPU filter).
    Uniform,
}

/// What is computed per point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoParams {
    pub delta: f64,
    /// Weight each visible fragment by `1 − √(d / δ)`, `d` the distance to its barycentre.
    pub falloff: bool,
    pub depth: DepthLimit,
    pub weighting: Weighting,
}

impl AoParams {
    /// Whether a ray counts fully as soon as anything lies on it within δ (no falloff, the
    /// true sphere): the parameters for which trees settle cells and use mesh events.
    pub fn settles(&self) -> bool {
        self.depth == DepthLimit::Sphere && !self.falloff && self.delta > 0.0
    }
}

/// A node reference: an inner node, an undefined leaf, a hit terminal (the polytope index) or
/// the shared free terminal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Ref(pub u32);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Free,
    Inner(usize),
    Leaf(usize),
    Hit(u32),
}

impl Ref {
    pub const FREE: Ref = Ref(u32::MAX);
    const LEAF: u32 = 1 << 31;
    const HIT: u32 = 1 << 30;
    /// Polytope indices must stay below this (the free terminal's bit pattern).
    const MAX_POLYTOPES: u32 = Self::HIT - 1;

    #[inline]
    fn leaf(i: usize) -> Ref {
        Ref(i as u32 | Self::LEAF)
    }
    #[inline]
    fn hit(p: u32) -> Ref {
        Ref(p | Self::LEAF | Self::HIT)
    }
    /// The terminal for rays whose first hit is `hit` (`NO_HIT`: free).
    #[inline]
    fn terminal(hit: u32) -> Ref {
        if hit == NO_HIT {
            Ref::FREE
        } else {
            Ref::hit(hit)
        }
    }
    #[inline]
    fn kind(self) -> Kind {
        if self == Ref::FREE {
            Kind::Free
        } else if self.0 & Self::LEAF == 0 {
            Kind::Inner(self.0 as usize)
        } else if self.0 & Self::HIT == 0 {
            Kind::Leaf((self.0 & !Self::LEAF) as usize)
        } else {
            Kind::Hit(self.0 & !(Self::LEAF | Self::HIT))
        }
    }
}

/// No hit occluder.
const NO_HIT: u32 = u32::MAX;

#[derive(Clone, Copy, Debug)]
struct Inner {
    line: PluckerLine,
    child: [Ref; 2],
}

/// An undefined leaf: the occluders that may come first, and the inherited hit (the farthest
/// possible first hit of its rays), `NO_HIT` when its rays may miss everything.
#[derive(Clone, Debug, Default)]
struct Leaf {
    hit: u32,
    /// Whether `list` was already depth-culled against `hit`.
    culled: bool,
    list: Vec<u32>,
    /// With mesh events: the events (indices into `VisibilityTree::events`) that may cross
    /// the leaf's cell.
    events: Vec<u32>,
}

#[derive(Clone, Copy, Debug)]
enum Slot {
    Root,
    /// The root of the near occluders' tree (mesh events).
    NearRoot,
    Child { node: u32, side: u8 },
}

/// The lazy visibility BSP of one source polygon.
pub struct VisibilityTree {
    origin: DVec3,
    /// The source polygon, local frame.
    source: Polygon,
    /// The source's plane, unit normal towards the side its points look to (local frame).
    up: Plane,
    /// Radius of the ball (local frame, centred on the origin) that holds every point within
    /// the reach of the source: the configuration's scale.
    scale: f64,
    /// The depth limit's reach (δ): geometry farther from a point cannot count for it.
    reach: f64,
    polytopes: Vec<Polytope>,
    /// Support plane of each polytope's occluder, positive on its part of the source.
    planes: Vec<Plane>,
    nodes: Vec<Inner>,
    leaves: Vec<Leaf>,
    root: Ref,
    /// With mesh events: the root of the tree over the near occluders (see `events`); its
    /// free terminal means "meets none of them" (the query goes on in the tree at `root`,
    /// which holds the other occluders), its hit terminals "meets one" (wholly occluded).
    near_root: Ref,
    /// Front pieces made by depth culling: (occluder, hit) → piece (`NO_HIT`: nothing in front).
    pieces: HashMap<(u32, u32), u32>,
    /// Face planes of each polytope's shaft (hull of its source part and occluder), on demand.
    shafts: Vec<Option<Vec<Plane>>>,
    /// Bytes of the shafts' planes (kept up to date: `bytes` is called at every expansion).
    shaft_bytes: usize,
    rng: SplitMix64,
    leaf_bytes: usize,
    stats: TreeStats,
    /// Fragments still to push: where, the fragment, and whether in the near tree.
    stack: PolygonStack<(Slot, bool)>,
    /// The fragment being pushed, and the negative part of its last split (reused buffers).
    frag: Polygon,
    neg: Polygon,
    /// Reused list of (fragment, hit occluder's plane, its scene index) of one face query.
    hits: PolygonStack<(Plane, u32)>,
    reuse: bool,
    cover_first: bool,
    /// Whether a fragment whose rays miss every occluder of its undefined leaf is answered by
    /// the leaf's inherited hit without growing it (see [`VisibilityTree::set_miss_cutoff`]).
    miss_cutoff: bool,
    /// Whether cells wholly occluded within δ may be settled by any occluder that covers
    /// them (see [`VisibilityTree::set_settle_near`]).
    settle_near: bool,
    /// The δ the tree's settled cells were grown for (`None`: every hit terminal is a true
    /// first hit).
    settled_for: Option<f64>,
    validate_each_expansion: bool,
    /// Bytes past which a query restarts the tree (see [`VisibilityTree::set_budget`]).
    budget: usize,
    /// Whether the tree was made with the occluders' mesh connectivity.
    has_mesh: bool,
    /// Whether mesh events are used when cells are settled (see `set_mesh_events`).
    mesh_events: bool,
    /// Per base polytope: its mesh neighbours when it is a scene triangle kept whole.
    faces: Vec<Option<events::MeshFace>>,
    /// Per base polytope: whether it lies within δ of every point of the source (the
    /// settled δ; empty when cells are not settled).
    near: Vec<bool>,
    /// Per base polytope: near, and every edge of it an event.
    lone: Vec<bool>,
    /// The event edges of the near polytopes (empty outside event mode).
    events: Vec<events::Event>,
    /// Scratch marks per polytope (`events_of`).
    mark: Vec<bool>,
}

impl VisibilityTree {
    pub fn stats(&self) -> TreeStats {
        self.stats
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Memory held by the tree: nodes, leaf lists, polytopes (with the pieces), in bytes.
    pub fn bytes(&self) -> usize {
        self.polytopes.capacity() * (std::mem::size_of::<Polytope>() + std::mem::size_of::<Plane>())
            + self.nodes.capacity() * std::mem::size_of::<Inner>()
            + self.leaves.capacity() * std::mem::size_of::<Leaf>()
            + self.pieces.capacity() * 12
            + self.shafts.capacity() * std::mem::size_of::<Option<Vec<Plane>>>()
            + self.shaft_bytes
            + self.leaf_bytes
            + self.faces.capacity() * std::mem::size_of::<Option<events::MeshFace>>()
            + self.events.capacity() * std::mem::size_of::<events::Event>()
            + self.near.capacity()
            + self.lone.capacity()
            + self.mark.capacity()
    }

    fn note_memory(&mut self) {
        let b = self.bytes();
        if b > self.stats.peak_bytes {
            self.stats.peak_bytes = b;
        }
    }

    pub fn set_reuse(&mut self, reuse: bool) {
        self.reuse = reuse;
    }

    pub fn set_cover_first(&mut self, on: bool) {
        self.cover_first = on;
    }

    /// Answer a fragment whose rays all miss every occluder of the undefined leaf it reaches
    /// (each by a margin: `Polytope::misses_outward`) with the leaf's inherited hit, without
    /// growing the tree (on by default; off grows the leaf as the thesis does, same values to
    /// rounding).
    pub fn set_miss_cutoff(&mut self, on: bool) {
        self.miss_cutoff = on;
    }

    /// Bound the tree's memory within a query, as [`crate::occlusion::OcclusionTree::set_budget`]
    /// does: past `bytes`, once a fragment has been settled since the last restart, the tree
    /// is reset (depth pieces included) and the face query goes on from the root with what is
    /// left. `usize::MAX`: no bound (default).
    pub fn set_budget(&mut self, bytes: usize) {
        self.budget = bytes;
    }

    /// Settle near cells (default on; beyond the thesis). Without falloff and with the true
    /// sphere as depth limit, a ray counts fully as soon as *anything* lies on it within δ, so
    /// which occluder it hits first does not matter there: when BSP(RO) is grown for an
    /// occluder RO whose every point lies within δ of every point of the source, the cell of
    /// the rays through RO becomes RO's hit terminal at once, and the occluders in front of RO
    /// are neither located in it nor split by. [`VisibilityTree::occlusion`] uses it only for
    /// those parameters (the tree restarts when they change); [`VisibilityTree::visible_geometry`]
    /// never does (it needs the true first hit).
    pub fn set_settle_near(&mut self, on: bool) {
        self.settle_near = on;
    }

    /// Use settled cells for `delta` (`None`: true first hits only), restarting the tree when
    /// it was grown otherwise.
    fn settle_for(&mut self, delta: Option<f64>) {
        let delta = if self.settle_near { delta } else { None };
        if delta != self.settled_for {
            let grown_settled = self.settled_for.is_some();
            self.settled_for = delta;
            self.build_events();
            if grown_settled || self.event_mode() {
                self.reset();
            }
        }
    }

    /// Mesh events (default on; beyond the thesis), for trees made [`VisibilityTree::with_mesh`]
    /// whose cells are settled (see [`VisibilityTree::set_settle_near`]): a ray that meets any
    /// occluder near every point of the source is occluded, so only where the union of those
    /// near occluders begins and ends matters, not which of them a ray meets — the edges between
    /// two near faces that the source sees the same way are no events. The near occluders get a
    /// tree of their own, split by one event at a time (an event edge that the queried
    /// fragment's rays cross); a fragment that no event of its leaf crosses is classified by
    /// the ray through its centroid: wholly occluded when that ray meets a near occluder, else
    /// on to the thesis's tree over the other occluders. Exact: such a fragment's rays all meet
    /// the near union or all miss it (see the `events` module).
    pub fn set_mesh_events(&mut self, on: bool) {
        if on != self.mesh_events {
            self.mesh_events = on;
            self.build_events();
            self.reset();
        }
    }

    pub fn set_validate_each_expansion(&mut self, on: bool) {
        self.validate_each_expansion = on;
    }

    /// Ambient occlusion at `x` (world coordinates, on the source's plane): `(1/π) ∫ vis cos θ
    /// dω` over the upper hemisphere, vis = 1 where geometry is seen within δ (weighted by the
    /// falloff when asked). 0: fully open, 1: fully occluded.
    pub fn occlusion(&mut self, x: DVec3, params: &AoParams, hemi: &Hemisphere) -> f64 {
        let mut sum = 0.0;
        let (n, scale) = (self.up.n, self.scale);
        self.settle_for(params.settles().then_some(params.delta));
        self.visit(x, params, hemi, |xl, face, hit, _| sum += fragment::occlusion(xl, face, hit, n, params, scale));
        sum.clamp(0.0, 1.0)
    }

    /// The geometry seen first from `x` within the depth limit: one convex polygon (world
    /// coordinates, on the occluder) per visible fragment, with the scene index of its triangle
    /// and its share of the ambient occlusion.
    pub fn visible_geometry(&mut self, x: DVec3, params: &AoParams, hemi: &Hemisphere) -> Vec<(Polygon, u32, f64)> {
        let mut out = Vec::new();
        let (origin, n, scale) = (self.origin, self.up.n, self.scale);
        self.settle_for(None);
        self.visit(x, params, hemi, |xl, face, hit, source| {
            if let Some(p) = fragment::visible_part(xl, face, hit, params, scale) {
                let ao = fragment::part_occlusion(&p, xl, n, params);
                out.push((p.translated(origin), source, ao));
            }
        });
        out
    }

    /// Run the query for every face of the hemisphere at `x` (world), calling `f` with the
    /// point (local frame), the fragment of a face whose rays all hit first the occluder of
    /// plane `hit`, and that occluder's scene index.
    fn visit(&mut self, x: DVec3, params: &AoParams, hemi: &Hemisphere, mut f: impl FnMut(DVec3, &fragment::Face, Plane, u32)) {
        self.stats.queries += 1;
        if !self.reuse {
            self.reset();
        }
        let xl = x - self.origin;
        // Onto the source's plane (the point lies on it up to rounding).
        let xl = xl - self.up.n * self.up.eval(xl);
        let mut hits = std::mem::take(&mut self.hits);
        for face in hemi.faces_at(xl, self.up.n, params.delta) {
            let plane = fragment::face_plane(&face, xl);
            hits.clear();
            self.query_face(xl, &face, &plane, &mut hits);
            for ((hit, source), frag) in hits.iter() {
                f(xl, &fragment::Face { frag, plane }, *hit, *source);
            }
        }
        self.hits = hits;
    }
}
