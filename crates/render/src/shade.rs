//! Point queries (the black-box interface of thesis Section 2.4): for each query point, the
//! irradiance from each light, exactly (the occlusion tree) or by shadow rays.
//!
//! Receivers: a query's upper side is the side of its triangle's support plane that its normal
//! points to; the irradiance is for the triangle's geometric normal on that side, and the point
//! is projected onto the plane (it lies on it up to rounding). A triangle of zero area has no
//! plane: each of its queries gets its own tree, with the plane through the point normal to the
//! query's normal.

use crate::cluster::Cluster;
use crate::shaft::select_occluders;
use crate::stats::{ShadeStats, TreeRow, TreeTrace, UnitRow};
use crate::stochastic;
use linespace_geom::bvh::SceneBvh;
use linespace_geom::meshlet::Meshlets;
use linespace_geom::plane::Plane;
use linespace_geom::polygon::{Polygon, Vertices};
use linespace_geom::rng::SplitMix64;
use linespace_geom::topology::MeshTopology;
use linespace_geom::DVec3;
use linespace_scene::Scene;
use linespace_visibility::occlusion::{OcclusionTree, TreeStats};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::sync::Mutex;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Query {
    pub triangle: u32,
    pub position: DVec3,
    pub normal: DVec3,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Exact,
    /// Stratified, jittered samples on the light; about `samples` shadow rays per point.
    Stochastic { samples: u32 },
    /// Ambient Occlusion Volumes (ambient occlusion only; soft shadows treat it as `Exact`).
    Aov,
}

#[derive(Clone, Debug)]
pub struct ShadeOptions {
    pub method: Method,
    /// Keep each tree between the queries of its triangle (false: reset before every query).
    pub reuse: bool,
    /// Ignore occluders that turn their back to the whole light.
    pub backface_culling: bool,
    pub seed: u64,
    /// Memory budget of one tree in bytes: past it, the tree is restarted from its root before
    /// the next query (exact; it regrows for the points that follow). `usize::MAX`: no budget.
    pub tree_budget_bytes: usize,
    /// Counters of the work done, for progress bars.
    pub progress: Option<Arc<Progress>>,
    /// Record the time and memory after each query of the largest tree, by points × candidate
    /// occluders ([`ShadeStats::tree_trace`], thesis Fig. 2.22). Soft shadows, exact method.
    pub trace_largest_tree: bool,
    /// Let small neighbouring receivers share trees (soft shadows, exact; see the `cluster`
    /// module). Off, every receiver group is alone, as in the thesis; the values agree to
    /// rounding. `LINESPACE_CLUSTER_POINTS=0` in the environment also turns them off.
    pub clusters: bool,
    /// The occluder model of exact soft shadows (the values agree to rounding).
    pub occluders: Occluders,
    /// Shade only these work units of the run's plan (sorted indices; see [`crate::plan`]):
    /// the other entries of the output stay 0. The units' values are those of the whole run,
    /// bit for bit, so parts run on different workers assemble into the single-process result.
    pub units: Option<Arc<Vec<u32>>>,
    /// Parts of work units (sorted by unit): `(unit, j, m)` shades the pieces `p` of `unit` with
    /// `p % m == j`, a piece being one tile of its points with all its light parts (exact
    /// methods; a cluster is one piece). Entries belong to one piece, so the parts of a large
    /// unit can run on different workers and still assemble bit for bit. With `units`, both
    /// are run; without either, everything.
    pub pieces: Option<Arc<Vec<(u32, u32, u32)>>>,
    /// Keep the trees of whole receivers in a cache across runs (soft shadows, exact; see
    /// [`crate::warm`]).
    pub warm: Option<crate::warm::Warm>,
    /// Exact methods: trees take coplanar neighbouring triangles merged into convex polygons
    /// as one occluder each (`linespace_geom::merge`; soft shadows with the triangle model,
    /// and ambient occlusion). Off, every triangle is an occluder, as in the thesis; the
    /// values agree to rounding.
    pub merge_coplanar: bool,
    /// Exact ambient occlusion without falloff: cells whose rays all meet, within δ, an
    /// occluder near every point of the tile are settled without sorting what lies in front
    /// of it (`VisibilityTree::set_settle_near`). Off: every hit is a first hit, as in the
    /// thesis; the values agree to rounding.
    pub settle_near: bool,
    /// Exact ambient occlusion with settled cells: the edges between two faces near every
    /// point of the tile that it sees the same way are no events (`VisibilityTree::with_mesh`,
    /// `set_mesh_events`). Off: every edge of a near occluder is a hyperplane; the values agree
    /// to rounding.
    pub mesh_events: bool,
    /// Exact ambient occlusion by the union of what lies within δ: meshlets whole at every
    /// point of a tile are selected and summed as one piece (their boundaries;
    /// [`linespace_geom::meshlet`]) instead of face by face. Exact soft shadows: meshlets
    /// inside a tile's shaft are selected as one piece, and the union's preparation of a
    /// tile answered without a tree takes them whole where each of their faces would be taken
    /// once (`direct::meshlet_taken`). Off: face by face; the values agree to rounding.
    pub meshlets: bool,
    /// Exact soft shadows: occluders are clipped to the shaft from the tree's light part to
    /// the region of its points ([`clip_to_shaft`]). Off (the default): clipped only by the
    /// light's and the receiver's planes, as in the thesis; the values agree to rounding. It
    /// paid before fragments that miss every occluder of their leaf stopped growing trees and
    /// no longer does (neutral at 640×360, ×0.89 on Conference at 320×180): kept to measure.
    pub clip_to_shaft: bool,
    /// Exact soft shadows: the occluders of a new BSP(RO) chain's left leaves are located when
    /// a fragment first reaches each (`OcclusionTree::set_lazy_location`). Off: all at once,
    /// as in the thesis; the same trees and values bit for bit.
    pub lazy_location: bool,
    /// Exact soft shadows: each polytope's light part narrowed to the light an occluder can
    /// hide from the tile's region (`OcclusionTree::narrow_to_region`; beyond the thesis,
    /// whose poly(S→O) holds every line through S and O, most of which never reach the
    /// tile). Off: the thesis's polytopes; the values agree to rounding.
    pub narrow_parts: bool,
    /// Exact soft shadows: tiles of at most this many points are answered without a tree (the
    /// light minus the cone through each candidate; see the `direct` module), and so are the
    /// rest of a tile's points once its tree costs far more per point ([`TREE_GIVE_UP_FACTOR`]).
    /// 0: every tile grows a tree and keeps it, as in the thesis; the values agree to rounding.
    /// Ambient occlusion: 0 also turns off the union within δ of tiles under tessellated meshes
    /// (`ao_direct`).
    pub direct_points: usize,
    /// Exact soft shadows, tiles answered without a tree: a point skips the triangles it sees
    /// from behind on closed, consistently wound surfaces when it and the light lie outside
    /// (or on) their box and it is not on them (see `direct::irradiance`). Off: every
    /// candidate is subtracted; the values agree to rounding.
    pub cull_closed: bool,
}

pub use crate::direct::DIRECT_MAX_POINTS;

/// How the occlusion trees treat occluders.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Occluders {
    /// Every edge of every occluder triangle is a hyperplane (the thesis).
    Triangles,
    /// Occluders as meshes: only the edges that can be visual events for a tree's light
    /// or its points become hyperplanes (`OcclusionTree::with_topology_from`).
    Silhouettes,
    /// Per tree: a silhouette tree when at most [`AUTO_EVENT_FRACTION`] of its candidates'
    /// edges can be events (estimated from the candidate triangles before the tree is built),
    /// else a triangle tree (with coplanar neighbours merged). Dense meshes (a scan) take the
    /// former, architecture modelled as separate pieces the latter.
    Auto,
}

/// The fraction of a tile's candidate edges that may be events up to which
/// [`Occluders::Auto`] builds a silhouette tree. Measured per tree (same points, 160×90 and
/// the dragon 48×27): silhouette trees were faster below 0.1 (the dragon's single points),
/// even to 0.2, slower above (Sponza's and Sibenik's trees of 0.2–0.5: chains of whole pieces
/// beat single-edge splits there).
pub const AUTO_EVENT_FRACTION: f64 = 0.15;

impl Default for ShadeOptions {
    fn default() -> Self {
        ShadeOptions {
            method: Method::Exact,
            reuse: true,
            backface_culling: false,
            seed: 0,
            tree_budget_bytes: default_tree_budget(),
            progress: None,
            trace_largest_tree: false,
            clusters: true,
            occluders: Occluders::Auto,
            units: None,
            pieces: None,
            warm: None,
            merge_coplanar: true,
            settle_near: true,
            mesh_events: true,
            meshlets: true,
            clip_to_shaft: false,
            lazy_location: true,
            narrow_parts: true,
            direct_points: DIRECT_MAX_POINTS,
            cull_closed: true,
        }
    }
}

/// Work done so far, updated as trees finish.
#[derive(Debug, Default)]
pub struct Progress {
    /// (point, light) pairs shaded (a point whose light was split into parts counts once,
    /// when its first part is done).
    pub points: AtomicU64,
    /// Trees built and freed.
    pub trees: AtomicU64,
    /// The (point, light) pairs of the run, set when it starts (0 until then).
    pub total: AtomicU64,
    /// Set from outside (Ctrl-C in the Python bindings) to stop a run early: the remaining
    /// trees are skipped and the partial result must be discarded by the caller.
    pub cancel: std::sync::atomic::AtomicBool,
}

impl ShadeOptions {
    /// Whether the run was asked to stop (see [`Progress::cancel`]).
    pub fn cancelled(&self) -> bool {
        self.progress.as_ref().is_some_and(|p| p.cancel.load(Ordering::Relaxed))
    }

    /// Whether work unit `k` of the run's plan is to be shaded (see [`ShadeOptions::units`]).
    pub(crate) fn runs_unit(&self, k: usize) -> bool {
        if self.units.is_none() && self.pieces.is_none() {
            return true;
        }
        self.units.as_ref().is_some_and(|u| u.binary_search(&(k as u32)).is_ok()) || self.piece_of(k).is_some()
    }

    /// The part `(j, m)` of unit `k` to shade when only a part of it is asked (see `pieces`).
    pub(crate) fn piece_of(&self, k: usize) -> Option<(u32, u32)> {
        if self.units.as_ref().is_some_and(|u| u.binary_search(&(k as u32)).is_ok()) {
            return None;
        }
        let p = self.pieces.as_ref()?;
        let i = p.partition_point(|e| e.0 < k as u32);
        p.get(i).filter(|e| e.0 == k as u32).map(|e| (e.1, e.2.max(1)))
    }

    /// Whether the run records the entries it shades (a part of the run was asked).
    pub(crate) fn partial(&self) -> bool {
        self.units.is_some() || self.pieces.is_some()
    }

    /// Whether exact soft-shadow triangle trees take merged coplanar polygons (silhouette
    /// trees keep triangles: their connectivity is theirs).
    pub(crate) fn merges_coplanar(&self) -> bool {
        self.merge_coplanar && self.occluders != Occluders::Silhouettes
    }

    /// A fingerprint of the options that shape a tree (a warm cache is emptied when it changes).
    pub(crate) fn tree_fingerprint(&self, scene: &Scene) -> u64 {
        SplitMix64::from_parts(&[
            self.seed,
            self.backface_culling as u64,
            self.reuse as u64,
            self.clusters as u64,
            self.occluders as u64,
            self.merges_coplanar() as u64,
            self.clip_to_shaft as u64,
            self.tree_budget_bytes as u64,
            scene.triangle_count() as u64,
            scene.lights.len() as u64,
        ])
        .next_u64()
    }
}

/// The default tree budget: an eighth of the machine's memory shared by its cores (one live
/// tree per worker thread), at least 64 MiB; 1 GiB when the memory size is unknown. It depends
/// on the machine, not on the thread count asked for, so that a render is bit-identical
/// across thread counts (where a tree restarts changes how its fragments are cut, and so the
/// last bits of the result).
pub fn default_tree_budget() -> usize {
    let total = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| m.lines().find(|l| l.starts_with("MemTotal:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<usize>().ok()))
        .map(|kb| kb * 1024);
    match total {
        Some(b) => (b / 8 / std::thread::available_parallelism().map_or(1, |n| n.get())).max(64 << 20),
        None => 1 << 30,
    }
}

/// Relative area under which a triangle has no usable support plane.
const DEGENERATE_TRIANGLE_REL_AREA: f64 = 1e-14;

/// A receiving plane: unit normal on the upper side.
pub(crate) fn receiver_plane(tri: &[DVec3; 3], q: &Query) -> (Plane, bool) {
    if !has_plane(tri) {
        let n = q.normal.normalize_or_zero();
        return (Plane::from_point_normal(q.position, n), true);
    }
    let n = tri_normal(tri).normalize();
    let n = if q.normal.dot(n) < 0.0 { -n } else { n };
    (Plane::from_point_normal(tri[0], n), false)
}

/// Queries grouped by (triangle, side), each group in the order given. Degenerate triangles
/// give one group per query.
pub(crate) fn groups(scene: &Scene, queries: &[Query]) -> Vec<Vec<u32>> {
    let mut keyed: Vec<(u32, u64, u32)> = queries
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let tri = scene.triangle(q.triangle as usize);
            let (p, degenerate) = receiver_plane(&tri, q);
            let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
            let key = if degenerate { 2 + i as u64 } else { (p.n.dot(ng) < 0.0) as u64 };
            (q.triangle, key, i as u32)
        })
        .collect();
    keyed.sort_by_key(|&(t, k, i)| (t, k, i));
    let mut out: Vec<Vec<u32>> = Vec::new();
    let mut last = None;
    for (t, k, i) in keyed {
        if last != Some((t, k)) {
            out.push(Vec::new());
            last = Some((t, k));
        }
        out.last_mut().expect("group").push(i);
    }
    out
}

/// Shade `queries` with every light: returns `radiance × irradiance` as a row-major
/// (queries × lights) array, and the statistics of the run. The result does not depend on the
/// number of threads (each tree's random choices are seeded by its light and triangle).
pub fn shade(scene: &Scene, bvh: &SceneBvh, queries: &[Query], opts: &ShadeOptions) -> (Vec<f32>, ShadeStats) {
    let start = Instant::now();
    let p = prepare(scene, bvh, queries, opts);
    let (out, mut stats) = shade_prepared(scene, bvh, &p, opts);
    stats.wall_seconds = start.elapsed().as_secs_f64();
    (out, stats)
}

/// A soft-shadow run's preparation: its queries as shaded (points on their triangle's boundary
/// or touched by an occluder moved inside: the limit from the interior) and, for the exact
/// method, its work units. Made once, it serves several calls of the same run with different
/// [`ShadeOptions::units`] (the parts of a frame one worker shades).
pub struct Prepared {
    pub queries: Vec<Query>,
    pub(crate) exact: Option<ExactUnits>,
    /// The options it was made with (method kind, clusters).
    pub(crate) made_for: (bool, bool),
    /// The scale of its boundary rule: `None` for soft shadows, δ's bits for ambient occlusion.
    pub(crate) ao_delta: Option<u64>,
    /// The queries the boundary rule moved (indices, increasing; ambient occlusion gives each
    /// a tile of its own).
    pub(crate) moved: Vec<u32>,
}

/// Prepare a soft-shadow run (see [`Prepared`]).
pub fn prepare(scene: &Scene, bvh: &SceneBvh, queries: &[Query], opts: &ShadeOptions) -> Prepared {
    let (moved, which) = crate::limit::interior_limit(scene, bvh, queries, |q| crate::limit::shadow_scale(scene, q.position));
    let moved = moved.into_owned();
    let exact_method = !matches!(opts.method, Method::Stochastic { .. });
    let exact = exact_method.then(|| exact_units(scene, &moved, opts));
    Prepared { queries: moved, exact, made_for: (exact_method, opts.clusters), ao_delta: None, moved: which }
}

/// [`shade`] of a prepared run (made with the same options; else it is prepared again).
pub fn shade_prepared(scene: &Scene, bvh: &SceneBvh, p: &Prepared, opts: &ShadeOptions) -> (Vec<f32>, ShadeStats) {
    assert!(p.ao_delta.is_none(), "an ambient-occlusion preparation given to shade_prepared");
    let start = Instant::now();
    let queries = &p.queries[..];
    let nl = scene.lights.len();
    if let Some(pr) = &opts.progress {
        pr.total.store((queries.len() * nl) as u64, Ordering::Relaxed);
    }
    let mut out = vec![0f32; queries.len() * nl];
    let fits = p.made_for == (!matches!(opts.method, Method::Stochastic { .. }), opts.clusters);
    let mut stats = match opts.method {
        Method::Exact | Method::Aov => {
            let owned;
            let eu = match (&p.exact, fits) {
                (Some(e), true) => e,
                _ => {
                    owned = exact_units(scene, queries, opts);
                    &owned
                }
            };
            shade_exact(scene, bvh, queries, eu, opts, &mut out)
        }
        Method::Stochastic { samples } => stochastic::shade(scene, bvh, queries, samples, opts, &mut out),
    };
    if let Method::Stochastic { .. } = opts.method {
        crate::plan::stochastic_parts(&mut stats, queries.len(), nl, opts);
    }
    stats.queries = queries.len();
    stats.lights = nl;
    stats.threads = rayon::current_num_threads();
    stats.reuse = opts.reuse;
    stats.wall_seconds = start.elapsed().as_secs_f64();
    (out, stats)
}

/// Whether a triangle has a support plane (is not of zero area, relative to its size). Only
/// such triangles can occlude; the others are receivers without a plane.
pub fn has_plane(t: &[DVec3; 3]) -> bool {
    let e2 = (t[1] - t[0]).length_squared().max((t[2] - t[0]).length_squared());
    tri_normal(t).length() > DEGENERATE_TRIANGLE_REL_AREA * e2
}

/// Receiver tiling (beyond the thesis, which builds one tree per triangle): a triangle whose
/// shaft holds more than this many candidate occluders has its points split in two (at the
/// median of the longer side of their bounding rectangle), each half with the narrower shaft
/// from the light to its rectangle, until the count falls below it or the points run out.
/// Large receivers under complex occlusion (a conference-room floor under 145k chair triangles)
/// otherwise grow trees of millions of nodes. Exactness is unaffected: each tree still gets
/// every occluder that can meet a segment from the light to its points.
pub const TILE_MAX_OCCLUDERS: usize = 1024;
/// A tile of fewer points is not split further ...
pub const TILE_MIN_POINTS: usize = 64;
/// ... unless its shaft holds more than this many times the tiling threshold: then it is split down to single
/// points, whose shafts (light to point) are the narrowest there are. Dense scanned meshes
/// (the dragon's 871k triangles over its ground) otherwise give trees of 10⁵ occluders whose
/// every expansion locates them all.
pub const TILE_HUGE_FACTOR: usize = 16;

/// A split of a tile past the threshold is kept only when the halves' points times candidates
/// add up to at most this fraction of the tile's (beyond the thesis). Under a large light
/// whose shafts all hold the same occluders (Sponza's upper gallery over its floor: halves
/// keep 0.98 of their tile's candidates at the median) splitting only multiplies the trees;
/// under small occluders near the receiver (Conference's chairs: 0.57) it narrows the shafts.
pub const TILE_NARROWING: f64 = 0.9;
/// ... for tiles of at most this many times [`TILE_MIN_POINTS`] points (larger ones split on).
pub const TILE_KEEP_MAX_FACTOR: usize = 16;

/// [`TILE_NARROWING`], `LINESPACE_TILE_NARROWING` in the environment overriding it (`inf`:
/// every split is made, as before the rule; tests that force light splitting set it).
pub(crate) fn tile_narrowing() -> f64 {
    std::env::var("LINESPACE_TILE_NARROWING").ok().and_then(|v| v.parse().ok()).unwrap_or(TILE_NARROWING)
}

/// The tiling thresholds, `LINESPACE_TILE_MAX_OCCLUDERS` / `LINESPACE_TILE_MIN_POINTS` in the
/// environment overriding the defaults (a tuning knob for experiments).
pub(crate) fn tile_limits() -> (usize, usize) {
    let get = |k: &str, d: usize| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    (get("LINESPACE_TILE_MAX_OCCLUDERS", TILE_MAX_OCCLUDERS), get("LINESPACE_TILE_MIN_POINTS", TILE_MIN_POINTS).max(2))
}

/// The points of one tree and its candidate occluders.
struct Tile {
    light: usize,
    /// The part of the light this tile's tree sees (the whole light, or a piece of it when the
    /// light was split; see [`LIGHT_SPLIT_FACTOR`]).
    light_part: Polygon,
    triangle: u32,
    /// Index of the tile among its triangle's (for the seed).
    index: u32,
    /// Whether this is the first of its points' light parts (the one the progress counts).
    first_part: bool,
    points: Vec<u32>,
    /// Its candidates: for a tile answered without a tree, triangles and meshlets inside its
    /// shaft ([`Selector::select_packed`]); for a tree's, triangles only.
    cands: PackedCands,
    plane: Plane,
    degenerate: bool,
    scale: f64,
    select_seconds: f64,
    /// A cluster's tile (see [`crate::cluster`]): `plane` is its separating plane, and these
    /// are its slab pieces (world coordinates), subtracted for each point by its trees (none
    /// for a cluster answered without a tree, which takes every candidate at each point).
    slab: Option<Vec<Polygon>>,
    /// The key of the tree in a warm cache: only the one tile of a whole receiver that sees the
    /// whole light (its tree does not depend on the points; see [`crate::warm`]).
    warm_key: Option<crate::warm::WarmKey>,
    /// A convex polygon (or a cluster's box) holding every point of the tile (its rectangle,
    /// or the triangle), when there is one: occluders are clipped to the shaft from the light
    /// part to it (see [`clip_to_shaft`]).
    region: Option<Vec<DVec3>>,
    /// Answered without a tree ([`answers_directly`]; the whole light).
    direct: bool,
}

impl Tile {
    /// The receiver plane a point of the tile is answered on: its own for a cluster's point
    /// (the tile's plane is the separating one) or on a degenerate triangle, else the tile's.
    fn point_plane(&self, scene: &Scene, q: &Query) -> Plane {
        if self.slab.is_some() {
            receiver_plane(&scene.triangle(q.triangle as usize), q).0
        } else if self.degenerate {
            receiver_plane(&scene.triangle(self.triangle as usize), q).0
        } else {
            self.plane
        }
    }
}

/// Split a group of queries (one light, one triangle side) into tiles with their occluders.
/// Occluder selection for one light and one receiver plane: the shaft of (a part of) the
/// light and a receiver region, without the receiver's own triangle, degenerate triangles and
/// (if asked) back faces.
pub(crate) struct Selector<'a> {
    bvh: &'a SceneBvh,
    light: &'a Polygon,
    light_plane: Plane,
    plane: Plane,
    exclude: Option<u32>,
    backface_culling: bool,
}

impl<'a> Selector<'a> {
    pub(crate) fn new(scene: &'a Scene, bvh: &'a SceneBvh, l: usize, plane: Plane, exclude: Option<u32>, opts: &ShadeOptions) -> Self {
        let light = &scene.lights[l].polygon;
        let light_plane = Plane::from_point_normal(light.v[0], light.area_vector().normalize_or_zero());
        Selector { bvh, light, light_plane, plane, exclude, backface_culling: opts.backface_culling }
    }

    /// Candidates between `part` of the light and the receiver region `recv`, and the scale.
    pub(crate) fn select(&self, part: &Polygon, recv: &[DVec3]) -> (Vec<u32>, f64) {
        let (c, scale) = self.select_packed(part, recv, None);
        (c.tris, scale)
    }

    /// [`Selector::select`], where each meshlet (of `meshlets`) whose box lies inside the
    /// shaft, none of whose faces is excluded, that may be taken whole at all and whose faces
    /// are all of one closed surface (the only ones the union may take whole), is given as one
    /// (its faces neither tested nor listed: the shaft's test would keep every one). Never
    /// with back faces culled.
    pub(crate) fn select_packed(&self, part: &Polygon, recv: &[DVec3], meshlets: Option<&Meshlets>) -> (PackedCands, f64) {
        let c = self.light.centroid();
        let scale = self.light.v.iter().chain(recv.iter()).map(|p| (*p - c).length()).fold(0.0, f64::max);
        let mut out = PackedCands::default();
        let planar = self.bvh.planar(has_plane);
        let meshlets = meshlets.filter(|_| !self.backface_culling);
        let own = self.exclude.zip(meshlets).map(|(e, m)| m.of(e));
        let (mut whole, mut at, mut faces) = (Vec::new(), Vec::new(), 0);
        let keep = |i: u32, t: &[DVec3; 3]| Some(i) != self.exclude && planar[i as usize] && !(self.backface_culling && backfacing(t, &part.v));
        select_occluders(self.bvh, &part.v, &self.light_plane, recv, &self.plane, scale, &mut out.tris, keep, meshlets, |k, inside, n| {
            let m = meshlets.expect("offered only with meshlets");
            if !inside || Some(k) == own || !m.usable(k) || m.component(k).is_none() {
                return false;
            }
            whole.push((k, 0));
            at.push(n as u32);
            faces += m.faces(k).len();
            true
        });
        (out.whole, out.at, out.whole_faces) = (whole, at, faces);
        (out, scale)
    }

    /// [`Selector::light_parts`] for a tile's packed candidates (`meshlets` those of the
    /// selection): their faces in the query's order, each part's as triangles.
    fn packed_light_parts(&self, cands: &PackedCands, meshlets: Option<&Meshlets>, scale: f64, recv: &[DVec3]) -> Vec<(Polygon, PackedCands, f64)> {
        let parts = self.light_parts(cands.in_query_order(meshlets).into_owned(), scale, recv);
        parts.into_iter().map(|(p, c, s)| (p, PackedCands { tris: c, ..Default::default() }, s)).collect()
    }

    /// Light splitting (thesis Section 2.5.3) for a single point whose shaft (`cands`, `scale`
    /// for the whole light) holds more than LIGHT_SPLIT_FACTOR × the tiling threshold: the light
    /// halved across its longer extent until each part's shaft holds at most that (or the part is
    /// 1/4096 of the light), or until a split would leave both halves nearly every candidate.
    /// The parts tile the light, so their irradiances sum to the exact one. Returns (part,
    /// candidates, scale) per tree.
    fn light_parts(&self, cands: Vec<u32>, scale: f64, recv: &[DVec3]) -> Vec<(Polygon, Vec<u32>, f64)> {
        let split_above = LIGHT_SPLIT_FACTOR * tile_limits().0;
        let min_area = self.light.area() / 4096.0;
        let mut out = Vec::new();
        let mut stack = vec![(self.light.clone(), cands, scale)];
        while let Some((part, cands, scale)) = stack.pop() {
            if cands.len() <= split_above || part.area() < min_area {
                out.push((part, cands, scale));
                continue;
            }
            let (a, b) = halves(&part);
            let halves: Vec<(Polygon, Vec<u32>, f64)> = [b, a]
                .into_iter()
                .flatten()
                .map(|h| {
                    let (cands, scale) = self.select(&h, recv);
                    (h, cands, scale)
                })
                .collect();
            // A split whose halves keep nearly every candidate does not pay (occluders near
            // the point are in every part's shaft): two trees as large as one, and halving on
            // would make thousands (8 points of the Conference floor under its chairs took
            // 18,311 trees of ~10^5 candidates each, 9 minutes). As for receiver tiles.
            if halves.iter().map(|h| h.1.len()).sum::<usize>() as f64 > 2.0 * tile_narrowing() * cands.len() as f64 {
                out.push((part, cands, scale));
                continue;
            }
            stack.extend(halves);
        }
        out
    }
}

/// Tiles of up to this many points whose shaft holds more than [`DIRECT_HUGE_FACTOR`] times
/// the tiling threshold's candidates are answered without a tree too (with `direct_points`
/// above 0; `LINESPACE_DIRECT_SPLIT_POINTS` overrides it, 0 turns it off). Such a tree pays for
/// a polytope per candidate (per light part, past the huge threshold) and shares it among
/// few points. Measured at 640×360 (320×180 for the dragon), 2 threads, same points, one run
/// each against 0: the dragon 61.1 → 54.6 s (peak RSS 743 → 568 MB); Sponza, Sibenik,
/// Conference unchanged (no tile of theirs, or two, qualify). 128 points: the dragon 57.3 s;
/// a factor of 4: the dragon 57.0 s but Sponza 8.9 → 10.3 s (its gallery's tiles of 4–8 k
/// candidates are cheap trees).
pub const DIRECT_HUGE_POINTS: usize = 64;
/// See [`DIRECT_HUGE_POINTS`].
pub const DIRECT_HUGE_FACTOR: usize = 8;

/// Whether a tile of `points` points whose shaft holds `cands` candidates is answered without
/// a tree: at most `direct_points` points, or up to [`DIRECT_HUGE_POINTS`] with a huge shaft.
/// Tiles of up to [`DIRECT_CLOSED_POINTS`] whose candidates are mostly closed surfaces'
/// triangles ([`mostly_closed`]) are answered without a tree too.
fn answers_directly(points: usize, cands: usize, closed: impl FnOnce() -> bool, opts: &ShadeOptions) -> bool {
    let huge = std::env::var("LINESPACE_DIRECT_SPLIT_POINTS").ok().and_then(|v| v.parse().ok()).unwrap_or(DIRECT_HUGE_POINTS);
    let closed_max = std::env::var("LINESPACE_DIRECT_CLOSED_POINTS").ok().and_then(|v| v.parse().ok()).unwrap_or(DIRECT_CLOSED_POINTS);
    points <= opts.direct_points || (opts.direct_points > 0 && ((points <= huge && cands > DIRECT_HUGE_FACTOR * tile_limits().0) || (points <= closed_max && closed())))
}

/// Tiles of up to this many points whose candidates are mostly closed surfaces' triangles
/// ([`mostly_closed`]) are answered without a tree (`LINESPACE_DIRECT_CLOSED_POINTS`
/// overrides it). With the tile prepared for the union, the same points, one run, 2 threads:
/// the dragon 640×360 24.2 s at 64, 22.0 s at 512 (peak RSS 615 → 562 MB), 23.4 s at 4,096;
/// Conference 320×180 unchanged (no tile of its qualifies).
pub const DIRECT_CLOSED_POINTS: usize = 512;

/// Fewer candidates than this are subtracted cone by cone, however closed: the union's fixed
/// costs (its maps, the 2D overlay) outweigh what it saves (Conference's chairs: ~100
/// candidates per point, 2–4× slower by the union).
pub const DIRECT_UNION_MIN: usize = 1024;

/// Whether at least half of the candidates `cands` (and at least [`DIRECT_UNION_MIN`]) are whole triangles of closed
/// surfaces whose box `light` lies strictly outside of (with `cull_closed`): those a point
/// answered without a tree may skip when it sees them from behind, and whose front faces
/// form patches that [`crate::direct::irradiance_union`] takes by their silhouettes.
fn mostly_closed(bvh: &SceneBvh, light: &Polygon, cands: &PackedCands, meshlets: Option<&Meshlets>, opts: &ShadeOptions) -> bool {
    if !opts.cull_closed || cands.count() < DIRECT_UNION_MIN {
        return false;
    }
    let t = bvh.topology(has_plane);
    if t.closed_count() == 0 {
        return false;
    }
    let counts = |i: &u32| t.closed_component(*i).is_some_and(|c| light_outside(light, t.closed_box(c)));
    let mut n = cands.tris.iter().filter(|i| counts(i)).count();
    if let Some(m) = meshlets {
        for &(k, _) in &cands.whole {
            n += match m.component(k) {
                Some(c) => m.faces(k).len() * light_outside(light, t.closed_box(c)) as usize,
                None => m.faces(k).iter().filter(|i| counts(i)).count(),
            };
        }
    }
    closed_majority(n, cands.count())
}

/// The scene's meshlets when soft shadows' tiles answered without a tree may take them whole
/// (the exact method with closed surfaces culled, no back faces culled for the light,
/// `ShadeOptions::meshlets`).
fn shadow_meshlets<'a>(bvh: &'a SceneBvh, opts: &ShadeOptions) -> Option<&'a Meshlets> {
    let closed = || bvh.topology(has_plane).closed_count() > 0;
    (opts.meshlets && opts.cull_closed && !opts.backface_culling && opts.direct_points > 0 && closed()).then(|| bvh.meshlets(has_plane))
}

/// At least [`DIRECT_UNION_MIN`] candidates, at least half of them `closed`.
fn closed_majority(closed: usize, cands: usize) -> bool {
    cands >= DIRECT_UNION_MIN && 2 * closed >= cands
}

/// Past this many times the coplanar band, the parts of occluders within a point's band lie
/// less than 1/30000 rad above its horizon: the segments grazing through them weigh less than
/// 1e-8 in the point's Lambert integral.
const BAND_NEAR_FACTOR: f64 = 3e4;

/// The triangles of closed surfaces (`whole_v`, their vertices; `whole`, their ids and
/// components) with a part in the coplanar band of plane `p` (above it, within the band's
/// height, with margins): their components, centroids and radii. With [`banded_near`], the
/// band condition of the culling of closed surfaces (see `run_direct`; public for the fuzz
/// harness, which models the rule).
pub fn band_faces(whole_v: &[(u32, Vertices)], whole: &[(u32, u32)], p: &Plane, scale: f64) -> Vec<(u32, DVec3, f64)> {
    let top = crate::direct::band_top(p, scale);
    let mut out = Vec::new();
    for ((_, v), &(_, c)) in whole_v.iter().zip(whole) {
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for q in v.iter() {
            let h = p.eval(*q);
            lo = lo.min(h);
            hi = hi.max(h);
        }
        if lo < top && hi > 0.0 {
            let g = v.iter().copied().sum::<DVec3>() / v.len() as f64;
            out.push((c, g, v.iter().map(|q| (*q - g).length()).fold(0.0, f64::max)));
        }
    }
    out
}

/// The components of `faces` ([`band_faces`] of x's plane) with a triangle within
/// [`BAND_NEAR_FACTOR`] coplanar bands of `x`: not culled at x.
pub fn banded_near(faces: &[(u32, DVec3, f64)], x: DVec3, scale: f64) -> smallvec::SmallVec<[u32; 2]> {
    let reach = BAND_NEAR_FACTOR * linespace_geom::tolerance::COPLANAR_REL_EPS * scale;
    let mut out = smallvec::SmallVec::new();
    for &(c, g, r) in faces {
        if !out.contains(&c) && (g - x).length() - r < reach {
            out.push(c);
        }
    }
    out
}

/// Whether the polygon lies strictly outside the box (on the far side of one of its faces).
fn light_outside(light: &Polygon, b: [DVec3; 2]) -> bool {
    (0..3).any(|i| light.v.iter().all(|y| y[i] < b[0][i]) || light.v.iter().all(|y| y[i] > b[1][i]))
}

fn tile_group(scene: &Scene, bvh: &SceneBvh, queries: &[Query], l: usize, group: &[u32], opts: &ShadeOptions) -> Vec<Tile> {
    let t0 = Instant::now();
    let q0 = &queries[group[0] as usize];
    let tri = scene.triangle(q0.triangle as usize);
    let (plane, degenerate) = receiver_plane(&tri, q0);
    let sel = Selector::new(scene, bvh, l, plane, Some(q0.triangle), opts);
    let recv: Vec<DVec3> = if degenerate { vec![q0.position] } else { tri.to_vec() };
    let mut out: Vec<Tile> = Vec::new();
    let compact = Some((sel.light.centroid(), crate::cluster::CLUSTER_REL_EXTENT));
    // Meshlets inside a tile's shaft are selected as one piece, for the tiles answered
    // without a tree (the union takes those whole at the tile by their boundaries); a tree's
    // tile gets their faces back, in the order the shaft's query meets them.
    let meshlets = shadow_meshlets(bvh, opts).filter(|_| !degenerate);
    for t in tile_points(queries, &tri, &plane, degenerate, group, recv, f64::INFINITY, None, compact, |r| sel.select_packed(sel.light, r, meshlets)) {
        // Single points, and compact tiles past the huge threshold, may have the light split
        // for them (trees of fewer occluders); other tiles, and those answered without a tree
        // (whose cost splitting would not cut: every part's candidates are subtracted for
        // every point, and each part is a shaft query more), see the whole light.
        let count = t.cands.count();
        let direct = answers_directly(t.points.len(), count, || mostly_closed(bvh, sel.light, &t.cands, meshlets, opts), opts);
        let unpacked = |c: PackedCands| if direct { c } else { PackedCands { tris: c.in_query_order(meshlets).into_owned(), ..Default::default() } };
        let parts = if !direct && (t.points.len() == 1 || count > TILE_HUGE_FACTOR * tile_limits().0) {
            sel.packed_light_parts(&t.cands, meshlets, t.scale, &t.region)
        } else {
            vec![(sel.light.clone(), unpacked(t.cands), t.scale)]
        };
        for (k, (part, cands, scale)) in parts.into_iter().enumerate() {
            let index = out.len() as u32;
            let first_part = k == 0;
            let region = (!degenerate).then(|| t.region.clone());
            out.push(Tile { light: l, light_part: part, triangle: q0.triangle, index, first_part, points: t.points.clone(), cands, plane, degenerate, scale, select_seconds: 0.0, slab: None, warm_key: None, region, direct });
        }
    }
    // One tile of all the group's points with the whole light: its tree is the receiver's own.
    if out.len() == 1 && !degenerate && out[0].points.len() == group.len() && out[0].light_part.v == sel.light.v {
        let side = (plane.n.dot(tri_normal(&tri)) < 0.0) as u8;
        out[0].warm_key = Some((l as u32, q0.triangle, side));
    }
    let dt = t0.elapsed().as_secs_f64() / out.len().max(1) as f64;
    for t in &mut out {
        t.select_seconds = dt;
    }
    out
}

/// The tiles of a receiver cluster for light `l`: the points of its groups, the candidates
/// in the shaft from (parts of) the light to the box of the points (in the frame of the
/// separating plane), each with its slab pieces.
pub(crate) fn tile_cluster_candidates(scene: &Scene, bvh: &SceneBvh, queries: &[Query], l: usize, cl: &Cluster, groups: &[Vec<u32>], opts: &ShadeOptions) -> usize {
    tile_cluster(scene, bvh, queries, l, cl, groups, opts).iter().map(|t| t.cands.count()).max().unwrap_or(0)
}

fn tile_cluster(scene: &Scene, bvh: &SceneBvh, queries: &[Query], l: usize, cl: &Cluster, groups: &[Vec<u32>], opts: &ShadeOptions) -> Vec<Tile> {
    let t0 = Instant::now();
    let points: Vec<u32> = cl.groups.iter().flat_map(|&g| groups[g as usize].iter().copied()).collect();
    let xs: Vec<DVec3> = points
        .iter()
        .map(|&qi| {
            let q = &queries[qi as usize];
            let (p, _) = receiver_plane(&scene.triangle(q.triangle as usize), q);
            plane_point(&p, q.position)
        })
        .collect();
    // The box of the points in the plane's frame, and a plane under them (the shaft's floor).
    let n = cl.plane.n;
    let e1 = n.any_orthonormal_vector();
    let e2 = n.cross(e1);
    let coords = |p: &DVec3| DVec3::new(p.dot(e1), p.dot(e2), p.dot(n));
    let (lo, hi) = xs.iter().fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(lo, hi), p| (lo.min(coords(p)), hi.max(coords(p))));
    let corners: Vec<DVec3> = (0..8)
        .map(|i| {
            let c = DVec3::new(if i & 1 == 0 { lo.x } else { hi.x }, if i & 2 == 0 { lo.y } else { hi.y }, if i & 4 == 0 { lo.z } else { hi.z });
            e1 * c.x + e2 * c.y + n * c.z
        })
        .collect();
    let floor = Plane { n, d: -lo.z };
    let sel = Selector::new(scene, bvh, l, floor, None, opts);
    // Meshlets inside the shaft as one piece, as for a group's tiles: kept so when the
    // cluster is answered without a tree, their faces given back in the query's order for
    // its trees.
    let meshlets = shadow_meshlets(bvh, opts);
    let (packed, scale) = sel.select_packed(sel.light, &corners, meshlets);
    let first = queries[points[0] as usize].triangle;
    let mut out = Vec::new();
    // A cluster answered without a tree sees the whole light (as a group's tile does).
    let direct = answers_directly(points.len(), packed.count(), || mostly_closed(bvh, sel.light, &packed, meshlets, opts), opts);
    let parts = if direct { vec![(sel.light.clone(), packed, scale)] } else { sel.packed_light_parts(&packed, meshlets, scale, &corners) };
    for (k, (part, cands, scale)) in parts.into_iter().enumerate() {
        // (Read by the trees only: a cluster answered without a tree takes every candidate
        // at each point, on the point's own plane.)
        let slab = if direct { Vec::new() } else { cands.tris.iter().filter_map(|&i| crate::cluster::slab_piece(&cl.plane, &scene.triangle(i as usize), scale)).collect() };
        out.push(Tile {
            light: l,
            light_part: part,
            triangle: first,
            index: k as u32,
            first_part: k == 0,
            points: points.clone(),
            cands,
            plane: cl.plane,
            degenerate: false,
            scale,
            select_seconds: 0.0,
            slab: Some(slab),
            warm_key: None,
            region: Some(corners.clone()),
            direct,
        });
    }
    let dt = t0.elapsed().as_secs_f64() / out.len().max(1) as f64;
    for t in &mut out {
        t.select_seconds = dt;
    }
    out
}

/// A single point whose shaft holds more candidates than this many times the tiling threshold
/// has the light split for it.
pub const LIGHT_SPLIT_FACTOR: usize = 4;

/// The two halves of a convex polygon cut through its centroid across its longest extent.
fn halves(p: &Polygon) -> (Option<Polygon>, Option<Polygon>) {
    let c = p.centroid();
    let (mut best, mut dir) = (0.0, DVec3::X);
    for a in &p.v {
        for b in &p.v {
            let d = (*b - *a).length_squared();
            if d > best {
                best = d;
                dir = *b - *a;
            }
        }
    }
    let n = dir.normalize_or_zero();
    let cut = Plane::from_point_normal(c, n);
    let scale = best.sqrt().max(f64::MIN_POSITIVE);
    p.split_plane(&cut, scale)
}

/// A set of points of one receiver with its candidate occluders and the region they lie in.
pub(crate) struct PointTile<C = Vec<u32>> {
    pub points: Vec<u32>,
    pub cands: C,
    pub scale: f64,
    /// The receiver polygon (the triangle, or the rectangle of the tile's points).
    pub region: Vec<DVec3>,
}

/// Receiver tiling: split the points of a group (receiver `tri` with `plane`) until each
/// tile's candidates (`select(region)` → (candidates, scale)) number at most the tiling
/// threshold (or the tile holds fewer than `min_points`, by default [`TILE_MIN_POINTS`]) and
/// its points' rectangle is at most `max_extent` wide (or it holds one point). With `compact`
/// = (light centroid, r), a tile whose rectangle's diagonal is at most r times its distance to
/// the light is not split below `min_points` however many candidates it has: its points'
/// shafts are nearly its own, so the caller splits the light for it instead, and each part's
/// tree still serves all its points (a penumbra on the floor under a dense mesh).
#[allow(clippy::too_many_arguments)]
pub(crate) fn tile_points<C: Candidates>(
    queries: &[Query],
    tri: &[DVec3; 3],
    plane: &Plane,
    degenerate: bool,
    group: &[u32],
    region: Vec<DVec3>,
    max_extent: f64,
    min_points: Option<usize>,
    compact: Option<(DVec3, f64)>,
    select: impl Fn(&[DVec3]) -> (C, f64),
) -> Vec<PointTile<C>> {
    // In-plane axes for the bounding rectangles of the points.
    let e1 = (tri[1] - tri[0]).normalize_or_zero();
    let e2 = plane.n.cross(e1);
    let in_plane = |q: u32| {
        let p = queries[q as usize].position - tri[0];
        (p.dot(e1), p.dot(e2))
    };
    // The rectangle of a half's points, in the receiver's plane.
    let half_region = |half: &[u32]| {
        let (lo, hi) = rect(&half.iter().map(|&q| in_plane(q)).collect::<Vec<_>>());
        let corner = |u: f64, v: f64| plane_point(plane, tri[0] + e1 * u + e2 * v);
        vec![corner(lo.0, lo.1), corner(hi.0, lo.1), corner(hi.0, hi.1), corner(lo.0, hi.1)]
    };
    let mut out = Vec::new();
    let (max_occ, min_pts) = tile_limits();
    let min_pts = min_points.unwrap_or(min_pts);
    let narrowing = tile_narrowing();
    // A tile wider than `max_extent` is split whatever its candidates, so they are selected
    // only for tiles that are not (a floor's first levels would otherwise select everything
    // within δ of half the floor, twice per level: on the dragon's AO, 10 M of 21.5 M selected
    // candidates). The tiles and their lists are the same.
    let with_cands = |t: Pending<C>| -> PointTile<C> {
        let (cands, scale) = t.sel.unwrap_or_else(|| select(&t.region));
        PointTile { points: t.points, cands, scale, region: t.region }
    };
    let mut stack = vec![Pending { points: group.to_vec(), sel: None, region }];
    while let Some(pending) = stack.pop() {
        let points = &pending.points;
        let uv: Vec<(f64, f64)> = points.iter().map(|&q| in_plane(q)).collect();
        let (lo, hi) = rect(&uv);
        // Too wide splits down to single points (a single point is never wide); too many
        // candidates down to TILE_MIN_POINTS (single points past TILE_HUGE_FACTOR times it).
        if !degenerate && (hi.0 - lo.0).max(hi.1 - lo.1) > max_extent {
            if let Some(halves) = split_at_median(points, &uv, lo, hi) {
                stack.extend(halves.into_iter().map(|half| Pending { region: half_region(&half), points: half, sel: None }));
            } else {
                out.push(with_cands(pending));
            }
            continue;
        }
        let tile = with_cands(pending);
        let points = &tile.points;
        let small = compact.is_some_and(|(c, r)| {
            let mid = plane_point(plane, tri[0] + e1 * (0.5 * (lo.0 + hi.0)) + e2 * (0.5 * (lo.1 + hi.1)));
            (hi.0 - lo.0).hypot(hi.1 - lo.1) <= r * (mid - c).length()
        });
        let few = tile.points.len() < min_pts && (small || tile.cands.count() <= TILE_HUGE_FACTOR * max_occ);
        if degenerate || tile.cands.count() <= max_occ || few || tile.points.len() < 2 {
            out.push(tile);
            continue;
        }
        let Some(halves) = split_at_median(points, &uv, lo, hi) else {
            out.push(tile);
            continue;
        };
        let halves: Vec<PointTile<C>> = halves
            .into_iter()
            .map(|half| {
                let region = half_region(&half);
                let (cands, scale) = select(&region);
                PointTile { points: half, cands, scale, region }
            })
            .collect();
        // A split whose halves keep nearly every candidate does not pay: twice the trees over
        // the same occluders, each with half the points to share its growth. Measured by the
        // points times candidates of the halves against the tile's (a split that leaves most
        // candidates to one half but few to the other does pay).
        let work = |p: usize, c: usize| p as f64 * c as f64;
        let split_work: f64 = halves.iter().map(|h| work(h.points.len(), h.cands.count())).sum();
        let narrows = split_work <= narrowing * work(tile.points.len(), tile.cands.count());
        let kept = !narrows && tile.points.len() <= TILE_KEEP_MAX_FACTOR * min_pts && tile.cands.count() <= TILE_HUGE_FACTOR * max_occ;
        if kept {
            out.push(tile);
            continue;
        }
        stack.extend(halves.into_iter().map(|h| Pending { points: h.points, sel: Some((h.cands, h.scale)), region: h.region }));
    }
    out
}

/// A tile of [`tile_points`] whose candidates may not be selected yet.
struct Pending<C> {
    points: Vec<u32>,
    sel: Option<(C, f64)>,
    region: Vec<DVec3>,
}

/// What [`tile_points`] selects per tile: its candidate occluders, counted as triangles.
pub(crate) trait Candidates {
    fn count(&self) -> usize;
}

impl Candidates for Vec<u32> {
    fn count(&self) -> usize {
        self.len()
    }
}

/// A tile's candidates: triangles one by one, and meshlets ([`linespace_geom::meshlet`]) taken
/// as a piece, each with a multiple (for ambient occlusion, the side every point of the tile
/// sees its faces from; for soft shadows 0, decided per tile by [`run_direct`]). Counted as all
/// their triangles, so that the tiling and the choices made from the counts are those of the
/// triangles alone.
#[derive(Default)]
pub(crate) struct PackedCands {
    pub tris: Vec<u32>,
    pub whole: Vec<(u32, i8)>,
    pub whole_faces: usize,
    /// For soft shadows, where each meshlet was met: the length of `tris` then.
    pub at: Vec<u32>,
}

impl Candidates for PackedCands {
    fn count(&self) -> usize {
        self.tris.len() + self.whole_faces
    }
}

impl PackedCands {
    /// Every candidate triangle, in increasing order (the meshlets' faces included): the list
    /// selected without meshlets.
    pub(crate) fn triangles(&self, meshlets: Option<&Meshlets>) -> std::borrow::Cow<'_, [u32]> {
        match meshlets {
            Some(m) if !self.whole.is_empty() => {
                let mut all = self.tris.clone();
                for &(k, _) in &self.whole {
                    all.extend_from_slice(m.faces(k));
                }
                all.sort_unstable();
                all.into()
            }
            _ => self.tris[..].into(),
        }
    }

    /// Every candidate triangle in the order the shaft's query met them (the meshlets' faces in
    /// their place, [`Selector::select_packed`]): the list selected without meshlets.
    pub(crate) fn in_query_order(&self, meshlets: Option<&Meshlets>) -> std::borrow::Cow<'_, [u32]> {
        if meshlets.is_none() || self.whole.is_empty() {
            return self.tris[..].into();
        }
        self.split_in_query_order(meshlets, |_, _| false).0.into()
    }

    /// The meshlets for which `keep` holds, and every other candidate triangle in the order the
    /// shaft's query met them (the other meshlets' faces in their place).
    pub(crate) fn split_in_query_order(&self, meshlets: Option<&Meshlets>, mut keep: impl FnMut(u32, &Meshlets) -> bool) -> (Vec<u32>, Vec<u32>) {
        let Some(m) = meshlets else { return (self.tris.clone(), Vec::new()) };
        let (mut all, mut kept, mut from) = (Vec::with_capacity(self.count()), Vec::new(), 0);
        for (&(k, _), &at) in self.whole.iter().zip(&self.at) {
            all.extend_from_slice(&self.tris[from..at as usize]);
            if keep(k, m) {
                kept.push(k);
            } else {
                all.extend_from_slice(m.faces_in_query_order(k));
            }
            from = at as usize;
        }
        all.extend_from_slice(&self.tris[from..]);
        (all, kept)
    }
}

/// `points` (plane coordinates `uv`, rectangle `lo`–`hi`) split at the median of the
/// rectangle's longer side, keeping their order: the upper half first. Points equal to the
/// median go to the upper half, or to the lower one when the upper would hold them all
/// (duplicated points at the median: a wide tile must still split); `None` when one half
/// would be empty.
fn split_at_median(points: &[u32], uv: &[(f64, f64)], lo: (f64, f64), hi: (f64, f64)) -> Option<[Vec<u32>; 2]> {
    let along_u = hi.0 - lo.0 >= hi.1 - lo.1;
    let key = |k: usize| if along_u { uv[k].0 } else { uv[k].1 };
    let mut sorted: Vec<f64> = (0..points.len()).map(key).collect();
    let mid = points.len() / 2;
    let (_, &mut median, _) = sorted.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    let lower_has_median = !(0..points.len()).any(|k| key(k) < median);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (k, &q) in points.iter().enumerate() {
        let below = if lower_has_median { key(k) <= median } else { key(k) < median };
        if below { a.push(q) } else { b.push(q) }
    }
    (!a.is_empty() && !b.is_empty()).then_some([b, a])
}

/// The bounding rectangle (lower and upper corners) of points in a plane's coordinates.
pub(crate) fn rect(uv: &[(f64, f64)]) -> ((f64, f64), (f64, f64)) {
    uv.iter().fold(((f64::MAX, f64::MAX), (f64::MIN, f64::MIN)), |(lo, hi), &(u, v)| {
        ((lo.0.min(u), lo.1.min(v)), (hi.0.max(u), hi.1.max(v)))
    })
}

/// The projection of `p` on the plane.
pub(crate) fn plane_point(plane: &Plane, p: DVec3) -> DVec3 {
    p - plane.n * plane.eval(p)
}

/// A work unit of exact soft shadows: one receiver group or cluster, for one light.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Unit {
    Group(usize),
    Cluster(usize),
}

/// The work units of an exact soft-shadow run, in the order they are started (the largest
/// first, so that the longest do not start last), with the groups and clusters they refer to.
pub(crate) struct ExactUnits {
    pub groups: Vec<Vec<u32>>,
    pub clusters: Vec<(usize, Cluster)>,
    /// (light, points, unit).
    pub units: Vec<(usize, usize, Unit)>,
}

pub(crate) fn exact_units(scene: &Scene, queries: &[Query], opts: &ShadeOptions) -> ExactUnits {
    let groups = groups(scene, queries);
    let nl = scene.lights.len();
    // Receiver clusters, per light; the other groups alone.
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    let mut clusters: Vec<(usize, Cluster)> = Vec::new();
    for l in 0..nl {
        let (cl, singles) = crate::cluster::clusters(scene, queries, &groups, &scene.lights[l].polygon, opts.clusters);
        pairs.extend(singles.into_iter().map(|g| (l, g as usize)));
        clusters.extend(cl.into_iter().map(|c| (l, c)));
    }
    let mut units: Vec<(usize, usize, Unit)> = pairs.iter().map(|&(l, g)| (l, groups[g].len(), Unit::Group(g))).collect();
    units.extend(clusters.iter().enumerate().map(|(k, (l, c))| (*l, c.groups.iter().map(|&g| groups[g as usize].len()).sum(), Unit::Cluster(k))));
    units.sort_by_key(|(l, n, u)| (std::cmp::Reverse(*n), *l, match u { Unit::Group(g) => (0, *g), Unit::Cluster(k) => (1, *k) }));
    ExactUnits { groups, clusters, units }
}

impl ExactUnits {
    /// The query indices of a unit.
    pub(crate) fn points(&self, u: &Unit) -> Vec<u32> {
        match u {
            Unit::Group(g) => self.groups[*g].clone(),
            Unit::Cluster(k) => self.clusters[*k].1.groups.iter().flat_map(|&g| self.groups[g as usize].iter().copied()).collect(),
        }
    }
}

fn shade_exact(scene: &Scene, bvh: &SceneBvh, queries: &[Query], eu: &ExactUnits, opts: &ShadeOptions, out: &mut [f32]) -> ShadeStats {
    // Work units: one receiver group or cluster each, for one light. Each unit selects its
    // occluders and tiles its points when it starts, and frees them when done: only the units
    // in flight hold candidate lists (a 1280 x 720 render of a dense mesh has 10^5 tiles of
    // 10^3 candidates).
    let ExactUnits { groups, clusters, units } = eu;
    let units_total = units.len();
    let units: Vec<(usize, (usize, usize, Unit))> = units.iter().copied().enumerate().filter(|(k, _)| opts.runs_unit(*k)).collect();
    let cluster_points = units.iter().map(|(_, (_, n, u))| if matches!(u, Unit::Cluster(_)) { *n } else { 0 }).sum();
    let nl = scene.lights.len();
    let warm = opts.warm.as_ref().filter(|_| opts.reuse && matches!(opts.method, Method::Exact));
    if let Some(w) = warm {
        w.cache.begin_frame(w.frame, opts.tree_fingerprint(scene));
    }
    let trees_warm = AtomicUsize::new(0);
    let peaks: Vec<AtomicUsize> = (0..rayon::current_num_threads()).map(|_| AtomicUsize::new(0)).collect();
    let total = Mutex::new(ShadeStats { method: "exact".into(), occluders: occluder_model(opts).into(), ..Default::default() });
    let topology = (opts.occluders != Occluders::Triangles).then(|| bvh.topology(has_plane));
    // The connectivity is also what the culling of closed surfaces reads: made here, before
    // the tiles, its sorts have the whole pool (made by the first tile, the others would wait).
    if opts.cull_closed {
        bvh.topology(has_plane);
    }
    // The tree traced for Fig. 2.22: the most work by points × candidates (a large tile with no
    // occluder would show nothing), ties to the last by (light, triangle, index).
    let trace: Mutex<Option<((usize, usize, u32, u32), TreeTrace)>> = Mutex::new(None);
    // The meshlets and the coplanar groups side by side before the tiles (the groups' build is
    // sequential, 0.14 s on the dragon; made by the first tile that merges, the other threads
    // would wait on it).
    let (meshlets, _) = rayon::join(
        || shadow_meshlets(bvh, opts),
        || {
            if opts.merges_coplanar() {
                bvh.coplanar(has_plane);
            }
        },
    );
    let run_tile = |tile: &Tile| -> Vec<(u32, f32)> {
        let light = &scene.lights[tile.light];
        let tri = scene.triangle(tile.triangle as usize);
        // Tree initialisation (Algorithm 3), for the tile's part of the light.
        let t1 = Instant::now();
        // A tree kept in the warm cache for later frames.
        let kept_warm = warm.is_some() && tile.warm_key.is_some();
        if tile.direct && !kept_warm {
            return run_direct(scene, bvh, queries, tile, &tile.points, opts, &total, t1);
        }
        // (A tree's candidates are triangles only, but for a tile answered without a tree and
        // kept warm.)
        let cands = tile.cands.in_query_order(meshlets);
        let side = if tile.slab.is_some() { 2 } else { (tile.plane.n.dot(tri_normal(&tri)) < 0.0) as u64 };
        let seed = SplitMix64::from_parts(&[opts.seed, tile.light as u64, tile.triangle as u64, side, tile.index as u64]).next_u64();
        let cached = warm.zip(tile.warm_key).and_then(|(w, k)| w.cache.take(k));
        if cached.is_some() {
            trees_warm.fetch_add(1, Ordering::Relaxed);
        }
        let mut tree = cached.unwrap_or_else(|| {
            // The points as the queries below will ask (on the tile's or their own plane).
            let at = |qi: &u32| {
                let q = &queries[*qi as usize];
                let p = if tile.slab.is_some() { receiver_plane(&scene.triangle(q.triangle as usize), q).0 } else { tile.plane };
                plane_point(&p, q.position)
            };
            // The tile's region, when the tree is asked about no other points (not warm, where
            // another frame's points may lie elsewhere) and the region holds them all.
            let region = tile.region.as_deref().filter(|r| !kept_warm && region_holds(r, tile.points.iter().map(at), tile.scale));
            let viewpoints = region.unwrap_or(&[]);
            let topology = tree_topology(scene, topology, opts, &cands, &tile.light_part.v, viewpoints, tile.scale);
            let mut occluders = occluder_polygons(scene, bvh, &cands, opts.merges_coplanar() && topology.is_none());
            // Not for a tree kept in a warm cache, nor for a silhouette tree (it tells faces
            // kept whole, whose edges need not be events, by their vertices as given: a clipped
            // triangle would pass for whole).
            if let (Some(region), true) = (&tile.region, opts.clip_to_shaft && !kept_warm && topology.is_none()) {
                if let Some(cut) = clip_to_shaft(&mut occluders, &tile.light_part.v, region, tile.points.iter().map(at), tile.scale) {
                    total.lock().unwrap().shaft_clipped += cut as u64;
                }
            }
            // A silhouette tree skips the edges its region's points see the same way too, and
            // narrows its light parts while it is built (before its event lines are made).
            let topology = topology.map(|t| (t, viewpoints, opts.narrow_parts));
            let mut tree = make_tree(&tile.light_part, tile.plane, tile.scale, occluders.iter().map(|(i, v)| (*i, v)), seed, topology);
            // Light parts narrowed to what each occluder can hide from the tile's region.
            if let (Some(region), true) = (region, opts.narrow_parts && topology.is_none()) {
                tree.narrow_to_region(region);
            }
            let ts = tree.stats();
            let mut t = total.lock().unwrap();
            t.parts_narrowed += ts.parts_narrowed as u64;
            t.parts_unseen += ts.parts_unseen as u64;
            t.trees_silhouettes += topology.is_some() as usize;
            drop(t);
            tree
        });
        let before = tree.stats();
        tree.set_reuse(opts.reuse);
        tree.set_lazy_location(opts.lazy_location);
        tree.set_budget(opts.tree_budget_bytes);
        let origin = tree.origin();
        let slab: Option<Vec<Polygon>> = tile.slab.as_ref().map(|s| s.iter().map(|p| p.translated(-origin)).collect());
        let (mut work, mut cones) = (Vec::new(), Vec::new());
        // Queries (Algorithm 5), in the order given.
        let t2 = Instant::now();
        let mut res = Vec::with_capacity(tile.points.len());
        let mut resets = 0u64;
        let key = (tile.points.len() * cands.len().max(1), tile.light, tile.triangle, tile.index);
        let mut row = (opts.trace_largest_tree && trace.lock().unwrap().as_ref().is_none_or(|(k, _)| key > *k)).then(|| TreeTrace {
            light: tile.light as u32,
            triangle: tile.triangle,
            ..Default::default()
        });
        // A tree that costs far more per point than the points would without one hands the
        // rest of its points to `run_direct` (not a warm tree, which later frames reuse).
        let give_up = (opts.direct_points > 0 && !kept_warm).then(|| tree_give_up_work(cands.len()));
        let mut asked = tile.points.len();
        for (k, &qi) in tile.points.iter().enumerate() {
            let tq = row.as_ref().map(|_| Instant::now());
            let q = &queries[qi as usize];
            let e = if let Some(slab) = &slab {
                // A cluster's point: its own receiver plane, the tree's fragments past the slab.
                let (p, _) = receiver_plane(&scene.triangle(q.triangle as usize), q);
                let x = plane_point(&p, q.position);
                let (xl, xplane) = (x - origin, Plane { n: p.n, d: p.d + p.n.dot(origin) });
                let sc = tree.scale();
                crate::cluster::slab_cones(xl, &xplane, &tree.light_plane_local(), slab, sc, &mut cones);
                let mut e = 0.0;
                tree.visit_local(x, |f| e += crate::cluster::irradiance_past_slab(f, xl, &xplane, &cones, sc, &mut work));
                light.radiance * e
            } else {
                let p = tile.point_plane(scene, q);
                let x = plane_point(&p, q.position);
                light.radiance * tree.irradiance_factor(x, p.n)
            };
            res.push((qi * nl as u32 + tile.light as u32, e as f32));
            if let (Some(r), Some(tq)) = (row.as_mut(), tq) {
                r.seconds.push(tq.elapsed().as_secs_f64());
                r.bytes.push(tree.bytes() as u64);
                r.nodes.push(tree.node_count() as u32);
            }
            if tree.bytes() > opts.tree_budget_bytes {
                tree.reset();
                resets += 1;
            }
            if let Some(limit) = give_up {
                let done = k + 1;
                if done >= TREE_GIVE_UP_QUERIES && done < tile.points.len() && tree_work(&tree.stats().since(&before)) as f64 > limit * done as f64 {
                    asked = done;
                    break;
                }
            }
        }
        if let Some(r) = row {
            let mut t = trace.lock().unwrap();
            if t.as_ref().is_none_or(|(k, _)| key > *k) {
                *t = Some((key, r));
            }
        }
        let times = [tile.select_seconds, (t2 - t1).as_secs_f64(), t2.elapsed().as_secs_f64()];
        let who = (tile.light as u32, tile.triangle, asked as u32);
        let shaded = if tile.first_part { asked as u64 } else { 0 };
        record_tree(&total, &peaks, opts.progress.as_deref().map(|p| (p, shaded)), &tree.stats().since(&before), tree.node_count(), who, times, resets);
        if let (Some(w), Some(k)) = (warm, tile.warm_key) {
            w.cache.put(k, tree);
        } else {
            drop(tree);
        }
        if asked < tile.points.len() {
            let rest = &tile.points[asked..];
            {
                let mut t = total.lock().expect("stats lock");
                t.trees_given_up += 1;
                t.given_up_points += rest.len() as u64;
            }
            res.extend(run_direct(scene, bvh, queries, tile, rest, opts, &total, Instant::now()));
        }
        res
    };
    let results: Vec<(Vec<(u32, f32)>, UnitRow)> = units
        .par_iter()
        .with_max_len(1)
        .map(|(k, (l, n, u))| {
            let row = UnitRow { unit: *k as u32, light: *l as u32, points: *n as u32, cost: 0.0, seconds: 0.0 };
            if opts.cancelled() {
                return (Vec::new(), row);
            }
            let t0 = Instant::now();
            // Occluder selection and receiver tiling, then the unit's trees one by one.
            let mut tiles = match u {
                Unit::Group(g) => tile_group(scene, bvh, queries, *l, &groups[*g], opts),
                Unit::Cluster(k) => tile_cluster(scene, bvh, queries, *l, &clusters[*k].1, groups, opts),
            };
            if let Some((j, m)) = opts.piece_of(*k) {
                // Pieces: a tile of points with its light parts (which follow its first part).
                let mut piece = 0u32;
                let mut keep = Vec::with_capacity(tiles.len());
                for (i, t) in tiles.into_iter().enumerate() {
                    if t.first_part && i > 0 {
                        piece += 1;
                    }
                    if piece % m == j {
                        keep.push(t);
                    }
                }
                tiles = keep;
            }
            let cost = unit_cost(*n, tiles.iter().map(|t| t.cands.count()).max().unwrap_or(0));
            // The unit's trees in parallel too (a large receiver has hundreds of tiles).
            let res: Vec<Vec<(u32, f32)>> = tiles.par_iter().with_max_len(1).map(|t| if opts.cancelled() { Vec::new() } else { run_tile(t) }).collect();
            (res.concat(), UnitRow { cost, seconds: t0.elapsed().as_secs_f64(), ..row })
        })
        .collect();
    let mut per_unit = Vec::with_capacity(results.len());
    let mut covered = Vec::new();
    for (r, row) in results {
        for (i, v) in r {
            out[i as usize] += v; // a point split over light parts gets one value per part
            if opts.partial() {
                covered.push(i);
            }
        }
        per_unit.push(row);
    }
    covered.sort_unstable();
    covered.dedup();
    let mut stats = finish_stats(total, &peaks);
    stats.tree_trace = trace.into_inner().unwrap().map(|(_, r)| r);
    stats.clusters = units.iter().filter(|(_, (_, _, u))| matches!(u, Unit::Cluster(_))).count();
    stats.cluster_points = cluster_points;
    stats.per_unit = per_unit;
    (stats.units_total, stats.units_run) = (units_total, units.len());
    stats.trees_warm = trees_warm.into_inner();
    stats.covered = covered;
    stats.warm = warm.map(|w| w.cache.stats());
    stats
}

/// A tile answered without a tree (see the `direct` module): its points' values, as
/// `run_tile` returns them.
#[allow(clippy::too_many_arguments)]
fn run_direct(scene: &Scene, bvh: &SceneBvh, queries: &[Query], tile: &Tile, points: &[u32], opts: &ShadeOptions, total: &Mutex<ShadeStats>, t1: Instant) -> Vec<(u32, f32)> {
    thread_local! {
        static SCRATCH: std::cell::RefCell<crate::direct::Scratch> = Default::default();
        static USCRATCH: std::cell::RefCell<crate::direct::UnionScratch> = Default::default();
    }
    let light = &scene.lights[tile.light];
    let nl = scene.lights.len() as u32;
    // Candidates on closed surfaces whose box the light part lies strictly outside of (the
    // winding number is 0 on it) stay whole triangles, in the scene's winding, so that each
    // point can skip those it sees from behind; the others as the trees take them.
    let topo = opts.cull_closed.then(|| bvh.topology(has_plane)).filter(|t| t.closed_count() > 0);
    let outside = |b: [DVec3; 2], p: DVec3| (0..3).any(|i| p[i] <= b[0][i] || p[i] >= b[1][i]);
    let light_out = |c: u32, t: &MeshTopology| light_outside(&tile.light_part, t.closed_box(c));
    let closed_of = |i: u32| topo.and_then(|t| t.closed_component(i).filter(|&c| light_out(c, t)));
    // A cluster's point (its candidates are all that lies between the light and the
    // cluster's box, its slab's triangles included) on its own plane.
    let at: Vec<(Plane, DVec3)> = points.iter().map(|&qi| {
        let q = &queries[qi as usize];
        let p = tile.point_plane(scene, q);
        (p, plane_point(&p, q.position))
    }).collect();
    // Meshlets selected as one piece stay so when all their faces are of one such closed
    // surface and lie well above the band of every point's plane (the tile's, or a cluster's
    // points' own; then no face of theirs is in a point's band below); the others' faces go
    // one by one, in the order the shaft's query met them.
    let meshlets = shadow_meshlets(bvh, opts).filter(|_| !tile.cands.whole.is_empty() && !tile.degenerate);
    let tops: Vec<(Plane, f64)> = crate::direct::distinct_planes(&at).into_iter().map(|p| (p, crate::direct::band_top(&p, tile.scale))).collect();
    let stays = |k: u32, m: &Meshlets| topo.is_some_and(|t| m.component(k).is_some_and(|c| light_out(c, t))) && m.vertices(k).iter().all(|v| tops.iter().all(|(p, top)| p.eval(*v) > *top));
    let (mut order, mut packed) = tile.cands.split_in_query_order(meshlets, |k, m| stays(k, m));
    let packed_faces: usize = packed.iter().map(|&k| meshlets.map_or(0, |m| m.faces(k).len())).sum();
    // Mostly closed surfaces' triangles: by the silhouettes of their patches (the union of
    // their projections), else cone by cone (see the `direct` module; measured there).
    // `LINESPACE_DIRECT_UNION` = 1 or 0 forces one way (for comparisons).
    let forced = std::env::var("LINESPACE_DIRECT_UNION").ok();
    let union = match forced.as_deref() {
        Some("1") => true,
        Some("0") => false,
        _ => closed_majority(order.iter().filter(|&&i| closed_of(i).is_some()).count() + packed_faces, tile.cands.count()),
    };
    // Once the union is chosen, faces treated alike at every point are taken once for the
    // tile (see `direct::prepare_union`); `LINESPACE_UNION_TILE=0` takes every face at each.
    // (Even a tile of one point gains: the tile's cancellation, by face, is cheaper than the
    // point's, by projected edge.)
    let prepares = std::env::var("LINESPACE_UNION_TILE").map_or(true, |v| v != "0");
    let unions = union && prepares;
    if !packed.is_empty() && !unions {
        order = tile.cands.in_query_order(meshlets).into_owned();
        packed.clear();
    }
    let (mut whole, mut rest) = (Vec::new(), Vec::new());
    for &i in &order {
        match closed_of(i) {
            Some(c) => whole.push((i, c)),
            None => rest.push(i),
        }
    }
    drop(order);
    let mut occluders = occluder_polygons(scene, bvh, &rest, opts.merges_coplanar());
    let rest_len = occluders.len();
    let mut closed: Vec<Option<u32>> = vec![None; occluders.len()];
    occluders.extend(whole.iter().map(|&(i, _)| (i, Vertices::from_slice(&scene.triangle(i as usize)))));
    closed.extend(whole.iter().map(|&(_, c)| Some(c)));
    let light_plane = Plane::from_point_normal(light.polygon.v[0], light.polygon.area_vector().normalize_or_zero());
    let mut culled = 0;
    let mut union_points = 0u64;
    // Not the point's own surface (a point on it is not off it), and only where the point is
    // on or outside the surface's box (winding number 0 just off it).
    let own: Vec<Option<u32>> = points.iter().map(|&qi| topo.and_then(|t| t.closed_component(queries[qi as usize].triangle))).collect();
    // Nor where a triangle of the surface has a part in the point's coplanar band near it:
    // the point skips or clips such parts (as the trees do), and a segment grazing in
    // through one is then hidden only by a triangle the point sees from behind (a wall
    // behind a box pressed against it, 1e-9 off: lit 0.18 instead of 0; `closed_culling`).
    // (Looked for only where a surface would be culled; the points of a triangle's tile share
    // one plane, and the triangles in its band are found once for it.)
    // Per point, the components culled there (decided once: `culls` runs per occluder).
    let mut comps: Vec<u32> = whole.iter().map(|&(_, c)| c).chain(packed.iter().filter_map(|&k| meshlets.and_then(|m| m.component(k)))).collect();
    comps.sort_unstable();
    comps.dedup();
    let whole_v = &occluders[rest_len..];
    let mut in_band: Vec<(Plane, Vec<(u32, DVec3, f64)>)> = Vec::new();
    let culls_at: Vec<smallvec::SmallVec<[u32; 2]>> = (0..at.len()).map(|k| {
        let (p, x) = at[k];
        let mut c: smallvec::SmallVec<[u32; 2]> = comps.iter().copied().filter(|&c| Some(c) != own[k] && topo.is_some_and(|t| outside(t.closed_box(c), x))).collect();
        if c.is_empty() {
            return c;
        }
        let j = match in_band.iter().position(|(q, _)| q.n == p.n && q.d == p.d) {
            Some(j) => j,
            None => {
                in_band.push((p, band_faces(whole_v, &whole, &p, tile.scale)));
                in_band.len() - 1
            }
        };
        let near = banded_near(&in_band[j].1, x, tile.scale);
        c.retain(|c| !near.contains(c));
        c
    }).collect();
    let culls = |c: u32, k: usize| culls_at[k].contains(&c);
    let mut prep: Option<crate::direct::UnionTile> = None;
    let (mut fixed, mut dynamic, mut fixed_edges, mut whole_meshlets, mut whole_faces) = (0u64, 0u64, 0u64, 0u64, 0u64);
    // The meshlets taken whole by the tile's union (their faces are not among the occluders).
    let mut taken: Vec<(u32, crate::direct::Multiple)> = Vec::new();
    let mut res: Vec<(u32, f32)> = Vec::with_capacity(points.len());
    SCRATCH.with_borrow_mut(|s| {
        s.culled = 0;
        for (k, &qi) in points.iter().enumerate() {
            let (p, x) = at[k];
            let cull = |c: u32| culls(c, k);
            if let Some(t) = topo.filter(|_| union && prepares && prep.is_none()) {
                // Each closed component's culling when the same at every point, once.
                let alike: Vec<Option<bool>> = comps.iter().map(|&c| {
                    let v = culls(c, 0);
                    (1..at.len()).all(|j| culls(c, j) == v).then_some(v)
                }).collect();
                let same = |c: u32| comps.binary_search(&c).ok().and_then(|j| alike[j]);
                // The meshlets taken whole; the others' faces join the occluders.
                let mut meshlet_culled = 0u64;
                let tt = crate::direct::TileTests::new(&light_plane, &at, tile.scale);
                for (&j, m) in packed.iter().filter_map(|j| Some((j, meshlets?))) {
                    let c = m.component(j).expect("one closed component");
                    match tt.as_ref().and_then(|tt| crate::direct::meshlet_taken(tt, &at, &light_plane, m, j, same(c))) {
                        Some((side, culled)) => {
                            taken.push((j, side));
                            meshlet_culled += culled;
                        }
                        None => {
                            occluders.extend(m.faces_in_query_order(j).iter().map(|&i| (i, Vertices::from_slice(&scene.triangle(i as usize)))));
                            closed.extend(std::iter::repeat_n(Some(c), m.faces(j).len()));
                        }
                    }
                }
                let u = USCRATCH.with_borrow_mut(|us| {
                    let us = &mut *us;
                    let whole = meshlets.map(|m| crate::direct::WholeMeshlets { meshlets: m, taken: &taken, culled: meshlet_culled, marks: &mut us.meshlet_marks });
                    crate::direct::prepare_union(&light_plane, &at, &occluders, &closed, same, |i, e| t.neighbour(i, e), tile.scale, &mut us.marks, whole)
                });
                fixed += u.fixed();
                dynamic += u.dynamic() as u64;
                fixed_edges += u.edges() as u64;
                whole_meshlets += u.meshlets() as u64;
                whole_faces += taken.iter().filter(|w| w.1 != crate::direct::Multiple::Whole(0)).map(|w| meshlets.map_or(0, |m| m.faces(w.0).len()) as u64).sum::<u64>();
                prep = Some(u);
            }
            let e = if union {
                union_points += 1;
                USCRATCH.with_borrow_mut(|us| {
                    let e = crate::direct::irradiance_union(&tile.light_part, &light_plane, &p, x, &occluders, &closed, cull, tile.scale, prep.as_ref(), us);
                    s.culled += std::mem::take(&mut us.culled);
                    e
                })
            } else {
                crate::direct::irradiance(&tile.light_part, &light_plane, &p, x, &occluders, &closed, cull, tile.scale, s)
            };
            res.push((qi * nl + tile.light as u32, (light.radiance * e) as f32));
        }
        culled = s.culled;
    });
    if let Some(p) = opts.progress.as_deref() {
        p.points.fetch_add(if tile.first_part { points.len() as u64 } else { 0 }, Ordering::Relaxed);
    }
    let seconds = t1.elapsed().as_secs_f64();
    let mut t = total.lock().expect("stats lock");
    t.time_select_seconds += tile.select_seconds;
    t.time_query_seconds += seconds;
    t.direct_points += points.len() as u64;
    t.direct_tiles += 1;
    t.direct_culled += culled;
    t.direct_union_points += union_points;
    t.union_tiles_prepared += prep.is_some() as u64;
    t.union_fixed_faces += fixed;
    t.union_dynamic_faces += dynamic;
    t.union_fixed_edges += fixed_edges;
    t.union_meshlets += whole_meshlets;
    t.union_meshlet_faces += whole_faces;
    if tile.slab.is_some() {
        t.union_cluster_meshlets += whole_meshlets;
    }
    if union_points > 0 {
        USCRATCH.with_borrow_mut(|us| us.boolean.take_counts(&mut t));
    }
    t.per_tree.push(TreeRow {
        light: tile.light as u32,
        triangle: tile.triangle,
        points: points.len() as u32,
        occluders: occluders.len() as u32,
        seconds: tile.select_seconds + seconds,
        seconds_split: [tile.select_seconds, 0.0, seconds],
        direct: true,
        ..Default::default()
    });
    res
}

/// The cost estimate of a work unit: its points times (1 + the candidate occluders of its
/// largest shaft), in point·occluder units.
pub(crate) fn unit_cost(points: usize, candidates: usize) -> f64 {
    points as f64 * (1 + candidates) as f64
}

/// A tree's work in tests: its location, plane and event tests (each ~0.1 µs here).
fn tree_work(ts: &linespace_visibility::occlusion::TreeStats) -> u64 {
    ts.locate_tests + ts.plane_tests + ts.event_tests
}

/// A tree gives up once it has answered at least this many points ([`tree_give_up_work`]).
pub const TREE_GIVE_UP_QUERIES: usize = 8;
/// ... and its work per point answered passes this many times a point's estimated cost
/// without a tree (`LINESPACE_TREE_GIVE_UP_FACTOR` overrides it; 0 or less never gives up).
pub const TREE_GIVE_UP_FACTOR: f64 = 3.0;

/// The work per point, in tree tests, past which a tile's tree hands its remaining points to
/// [`run_direct`]: [`TREE_GIVE_UP_FACTOR`] times a point's cost without a tree, estimated
/// from `cands` candidates as 240 + 16 per candidate, in tests. Fitted per tile at 640×360
/// (2 threads): a tree test costs ~0.125 µs; a point without a tree ~30 µs plus 0.45 µs per
/// candidate on Conference but 1.5–1.7 µs on Sponza (its large occluders cut the light into
/// more pieces), so the estimate takes 2 µs (at 0.45 µs, 89 of Sponza's trees gave up and it
/// slowed 12.9 → 18.2 s). Conference's floor under the chairs grew trees of 700–1,000
/// candidates for 53–212 points at 30k–90k tests (4–11 ms) per point, where a point without
/// a tree takes ~0.4 ms: the coherence that pays for a tree is not there (~450 fragments per
/// point). Decided on counters, not clocks, so that a run's values are the same bit for bit
/// from one run to the next.
fn tree_give_up_work(cands: usize) -> f64 {
    let factor = std::env::var("LINESPACE_TREE_GIVE_UP_FACTOR").ok().and_then(|v| v.parse().ok()).unwrap_or(TREE_GIVE_UP_FACTOR);
    if factor > 0.0 {
        factor * (240.0 + 16.0 * cands as f64)
    } else {
        f64::INFINITY
    }
}

/// The exact visible part of light `l` seen from the point `x` with normal `n` (which picks
/// the upper side): convex polygons in world coordinates, in the light's plane, clipped to the
/// point's upper half-space. With `triangle`, the point is a query on that scene triangle (the
/// tree is the one [`shade`] grows, and the fragments' Lambert integral times the radiance is
/// the irradiance `shade` returns); without, it is a free point whose receiver plane is the one
/// through `x` normal to `n`, and every scene triangle may occlude.
pub fn visible_light(
    scene: &Scene,
    bvh: &SceneBvh,
    x: DVec3,
    n: DVec3,
    triangle: Option<u32>,
    l: usize,
    opts: &ShadeOptions,
) -> Vec<Polygon> {
    let mut out = Vec::new();
    if let Some(t) = triangle {
        let mut q = Query { triangle: t, position: x, normal: n };
        if let Some(p) = crate::limit::moved(scene, bvh, &q, crate::limit::shadow_scale(scene, x)) {
            q.position = p;
        }
        let x = q.position;
        let queries = std::slice::from_ref(&q);
        let topology = (opts.occluders != Occluders::Triangles).then(|| bvh.topology(has_plane));
        let meshlets = shadow_meshlets(bvh, opts);
        for tile in tile_group(scene, bvh, queries, l, &[0], opts) {
            let tri = scene.triangle(tile.triangle as usize);
            let (p, _) = if tile.degenerate { receiver_plane(&tri, &q) } else { (tile.plane, false) };
            let at = [plane_point(&p, x)];
            let cands = tile.cands.in_query_order(meshlets);
            let topology = tree_topology(scene, topology, opts, &cands, &tile.light_part.v, &at, tile.scale);
            let occluders = occluder_polygons(scene, bvh, &cands, opts.merges_coplanar() && topology.is_none());
            let mut tree = make_tree(&tile.light_part, tile.plane, tile.scale, occluders.iter().map(|(i, v)| (*i, v)), opts.seed, topology.map(|t| (t, &at[..], opts.narrow_parts)));
            out.extend(tree.visible_fragments(at[0]));
        }
        return out;
    }
    // A free point: its own receiver plane, every triangle a candidate, the light split as for
    // a query when its shaft is huge.
    let sel = Selector::new(scene, bvh, l, Plane::from_point_normal(x, n.normalize_or_zero()), None, opts);
    let (cands, scale) = sel.select(sel.light, &[x]);
    let topology = (opts.occluders != Occluders::Triangles).then(|| bvh.topology(has_plane));
    let at = [x];
    for (part, cands, scale) in sel.light_parts(cands, scale, &at) {
        let topology = tree_topology(scene, topology, opts, &cands, &part.v, &at, scale);
        let occluders = occluder_polygons(scene, bvh, &cands, opts.merges_coplanar() && topology.is_none());
        out.extend(make_tree(&part, sel.plane, scale, occluders.iter().map(|(i, v)| (*i, v)), opts.seed, topology.map(|t| (t, &at[..], opts.narrow_parts))).visible_fragments(x));
    }
    out
}

/// The name of the occluder model a run uses (`--stats`).
pub(crate) fn occluder_model(opts: &ShadeOptions) -> &'static str {
    opts.occluders.name()
}

impl Occluders {
    /// The model's name, as the command line and the Python API spell it.
    pub fn name(self) -> &'static str {
        match self {
            Occluders::Triangles => "triangles",
            Occluders::Silhouettes => "silhouettes",
            Occluders::Auto => "auto",
        }
    }
}

/// A tree's occluders from its candidate triangles: the triangles themselves, or with `merge`
/// their coplanar groups (each once; see [`ShadeOptions::merge_coplanar`]).
pub(crate) fn occluder_polygons(scene: &Scene, bvh: &SceneBvh, cands: &[u32], merge: bool) -> Vec<(u32, Vertices)> {
    if merge {
        let m = bvh.coplanar(has_plane);
        m.groups_of(cands)
            .into_iter()
            .map(|g| {
                let (id, v) = m.polygon(g);
                (id, Vertices::from_slice(v))
            })
            .collect()
    } else {
        cands.iter().map(|&i| (i, Vertices::from_slice(&scene.triangle(i as usize)))).collect()
    }
}

/// Clip occluders to the shaft of a tree (beyond the thesis, which clips only by the light's
/// and the receiver's planes): every segment from the light part `light` to a point of the
/// convex receiver `region` lies in the convex hull of both, so the parts of an occluder
/// outside it block nothing the tree is asked about. Each face plane of the hull is moved
/// outwards by 1e-9 of `scale` (the kept part is a superset of what lies inside); occluders
/// entirely outside are dropped, and one inside every plane keeps its vertices as given.
/// Smaller occluders have smaller polytopes, which straddle fewer hyperplanes and are hidden
/// behind others more often. Nothing is clipped (returns `None`) unless every point the tree
/// will be asked about (`points`) lies in the moved hull: a query off its triangle (the
/// Python API takes any position) keeps the thesis's occluders. Returns how many occluders
/// were cut or dropped.
pub(crate) fn clip_to_shaft(occluders: &mut Vec<(u32, Vertices)>, light: &[DVec3], region: &[DVec3], mut points: impl Iterator<Item = DVec3>, scale: f64) -> Option<usize> {
    let pts: Vec<DVec3> = light.iter().chain(region).copied().collect();
    let eps = 1e-9 * scale;
    let planes: Vec<Plane> = linespace_geom::plane::hull_planes(&pts, scale).into_iter().map(|p| Plane { n: p.n, d: p.d + eps }).collect();
    if planes.len() < 4 || !points.all(|x| planes.iter().all(|p| p.eval(x) >= 0.0)) {
        return None;
    }
    let mut cut = 0;
    occluders.retain_mut(|(_, v)| {
        let mut changed = false;
        for p in &planes {
            if v.iter().all(|q| p.eval(*q) >= 0.0) {
                continue;
            }
            changed = true;
            match (Polygon { v: v.clone() }).clip_above_within(p, 0.0) {
                Some(c) => *v = c.v,
                None => {
                    cut += 1;
                    return false;
                }
            }
        }
        cut += changed as usize;
        true
    });
    Some(cut)
}

/// Whether every point lies in the convex hull of `region` (a convex polygon, or a cluster's
/// box), within 1e-12 of `scale`: the condition for narrowing a tree's light parts to it
/// ([`OcclusionTree::narrow_to_region`], whose bound absorbs that tolerance).
pub(crate) fn region_holds(region: &[DVec3], mut points: impl Iterator<Item = DVec3>, scale: f64) -> bool {
    if region.len() < 3 {
        return false;
    }
    let tol = 1e-12 * scale;
    let poly = Polygon { v: region.iter().copied().collect() };
    let av = poly.area_vector();
    let an = av.length();
    let c = poly.centroid();
    let planar = an > 0.0 && region.iter().all(|r| (av.dot(*r - c) / an).abs() <= tol);
    if planar {
        let n = av / an;
        let k = region.len();
        return points.all(|x| {
            n.dot(x - c).abs() <= tol
                && (0..k).all(|i| {
                    let (a, b) = (region[i], region[(i + 1) % k]);
                    let e = n.cross(b - a);
                    let el = e.length();
                    el == 0.0 || e.dot(x - a) >= -tol * el
                })
        });
    }
    // A region of one point, or on one segment (a tile of a single point, or of points in one
    // row): every point within the tolerance of that segment.
    let (a, b) = region.iter().flat_map(|p| region.iter().map(move |q| (*p, *q))).fold((region[0], region[0]), |best, (p, q)| {
        if (q - p).length_squared() > (best.1 - best.0).length_squared() { (p, q) } else { best }
    });
    let near_segment = |x: DVec3| {
        let e = b - a;
        let el = e.length_squared();
        let t = if el > 0.0 { ((x - a).dot(e) / el).clamp(0.0, 1.0) } else { 0.0 };
        (a + e * t - x).length() <= tol
    };
    if region.iter().all(|r| near_segment(*r)) {
        return points.all(near_segment);
    }
    let planes = linespace_geom::plane::hull_planes(region, scale);
    planes.len() >= 4 && points.all(|x| planes.iter().all(|p| p.eval(x) >= -tol * p.n.length()))
}


/// The mesh connectivity a tree over `cands` (for light part `light`, asked about points in
/// the hull of `viewpoints`) is built with: none for a triangle tree. `topology` is the
/// scene's, when the occluder model needs it.
pub(crate) fn tree_topology<'t>(
    scene: &Scene,
    topology: Option<&'t MeshTopology>,
    opts: &ShadeOptions,
    cands: &[u32],
    light: &[DVec3],
    viewpoints: &[DVec3],
    scale: f64,
) -> Option<&'t MeshTopology> {
    topology.filter(|t| opts.occluders == Occluders::Silhouettes || few_events(scene, t, cands, light, viewpoints, scale, AUTO_EVENT_FRACTION))
}

/// Whether at most `fraction` of the candidates' edges may be events of a silhouette tree
/// over them: an estimate, counting the edges not between two candidates that the light, or
/// the viewpoints, see the same way (the tree's own rule without its clipping, which only
/// adds events). Stops as soon as the count passes the bound.
pub(crate) fn few_events(scene: &Scene, topo: &MeshTopology, cands: &[u32], light: &[DVec3], viewpoints: &[DVec3], scale: f64, fraction: f64) -> bool {
    use linespace_visibility::polytope::facing;
    thread_local! {
        /// A bit per scene triangle: the candidates of the tile being estimated (cleared after).
        static MARK: std::cell::RefCell<Vec<u64>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    if cands.is_empty() {
        return false;
    }
    let sides = |i: u32| {
        let t = scene.triangle(i as usize);
        [facing(&t, light, scale), if viewpoints.is_empty() { None } else { facing(&t, viewpoints, scale) }]
    };
    let limit = (fraction * (3 * cands.len()) as f64).floor() as usize;
    MARK.with_borrow_mut(|mark| {
        mark.resize(mark.len().max(topo.triangle_count().div_ceil(64)), 0);
        for &i in cands {
            mark[i as usize / 64] |= 1 << (i % 64);
        }
        let mut events = 0;
        let few = cands.iter().all(|&i| {
            let mine = sides(i);
            (0..3).all(|e| {
                let same = topo.neighbour(i, e).is_some_and(|(nb, flipped)| {
                    mark[nb as usize / 64] & (1 << (nb % 64)) != 0 && {
                        let theirs = sides(nb);
                        linespace_visibility::polytope::same_side(mine, theirs, flipped)
                    }
                });
                events += !same as usize;
                events <= limit
            })
        });
        for &i in cands {
            mark[i as usize / 64] = 0;
        }
        few
    })
}

/// A tree over the occluders: with the mesh connectivity, a silhouette tree (asked only about
/// points in the hull of the viewpoints given with it, or of none: any point; narrowed to
/// that hull if asked).
pub(crate) fn make_tree(
    light: &Polygon,
    plane: Plane,
    scale: f64,
    occluders: impl Iterator<Item = (u32, impl AsRef<[DVec3]>)>,
    seed: u64,
    topology: Option<(&MeshTopology, &[DVec3], bool)>,
) -> OcclusionTree {
    match topology {
        Some((t, viewpoints, narrow)) => OcclusionTree::with_topology_from(light, plane, scale, occluders, seed, t, viewpoints, narrow),
        None => OcclusionTree::new(light, plane, scale, occluders, seed),
    }
}

/// Add one tree's counters to the run's statistics and the progress counters (with the
/// number of (point, light) pairs it completed): `who` = (light, triangle, points),
/// `times` = (selection, initialisation, queries) seconds.
pub(crate) fn record_tree(
    total: &Mutex<ShadeStats>,
    peaks: &[AtomicUsize],
    progress: Option<(&Progress, u64)>,
    ts: &TreeStats,
    nodes: usize,
    who: (u32, u32, u32),
    times: [f64; 3],
    resets: u64,
) {
    if let Some((p, shaded)) = progress {
        p.points.fetch_add(shaded, Ordering::Relaxed);
        p.trees.fetch_add(1, Ordering::Relaxed);
    }
    if let Some(i) = rayon::current_thread_index() {
        peaks[i.min(peaks.len() - 1)].fetch_max(ts.peak_bytes, Ordering::Relaxed);
    }
    let mut s = total.lock().expect("stats lock");
    s.time_select_seconds += times[0];
    s.time_init_seconds += times[1];
    s.time_query_seconds += times[2];
    s.trees += 1;
    s.tree_resets += resets + ts.query_restarts;
    s.occluders_max = s.occluders_max.max(ts.occluders);
    s.occluders_mean += ts.occluders as f64;
    s.polytopes_total += ts.polytopes as u64;
    s.nodes_total += nodes as u64;
    s.nodes_max = s.nodes_max.max(nodes);
    s.expansions += ts.expansions;
    s.plane_tests += ts.plane_tests;
    s.splits += ts.splits;
    s.fragments += ts.fragments;
    s.locate_tests += ts.locate_tests;
    s.depth_tests += ts.depth_tests;
    s.depth_pieces += ts.depth_pieces;
    s.far_cutoffs += ts.far_cutoffs;
    s.settled_near += ts.settled_near;
    s.edges_total += ts.edges as u64;
    s.event_edges_total += ts.event_edges as u64;
    s.probes += ts.probes;
    s.missed_all += ts.missed_all;
    s.event_tests += ts.event_tests;
    s.peak_tree_bytes = s.peak_tree_bytes.max(ts.peak_bytes);
    s.per_tree.push(TreeRow {
        light: who.0,
        triangle: who.1,
        points: who.2,
        occluders: ts.occluders as u32,
        polytopes: ts.polytopes as u32,
        nodes: nodes as u32,
        expansions: ts.expansions,
        plane_tests: ts.plane_tests,
        locate_tests: ts.locate_tests,
        fragments: ts.fragments,
        peak_bytes: ts.peak_bytes as u64,
        seconds: times.iter().sum(),
        seconds_split: times,
        direct: false,
        edges: ts.edges as u32,
        event_edges: ts.event_edges as u32,
    });
}

/// Finish the run's statistics: the mean, the rows in a fixed order, the per-thread peaks.
pub(crate) fn finish_stats(total: Mutex<ShadeStats>, peaks: &[AtomicUsize]) -> ShadeStats {
    let mut s = total.into_inner().expect("stats lock");
    if s.trees > 0 {
        s.occluders_mean /= s.trees as f64;
    }
    s.per_tree.sort_by_key(|a| (a.light, a.triangle, a.points));
    s.peak_tree_bytes_per_thread = peaks.iter().map(|a| a.load(Ordering::Relaxed)).collect();
    s
}

pub(crate) fn tri_normal(t: &[DVec3; 3]) -> DVec3 {
    (t[1] - t[0]).cross(t[2] - t[0])
}

/// Whether the whole light is behind the triangle's plane (it sees the triangle's back).
fn backfacing(t: &[DVec3; 3], light: &[DVec3]) -> bool {
    let n = tri_normal(t);
    light.iter().all(|y| n.dot(*y - t[0]) <= 0.0)
}

#[cfg(test)]
mod tiling_tests {
    use super::*;

    /// A row of 512 points along x on the floor triangle, each its own query.
    fn row() -> (Vec<Query>, [DVec3; 3], Plane, Vec<u32>, Vec<DVec3>) {
        let tri = [DVec3::new(0.0, 0.0, 0.0), DVec3::new(100.0, 0.0, 0.0), DVec3::new(0.0, 0.0, 1.0)];
        let queries: Vec<Query> = (0..512).map(|i| Query { triangle: 0, position: DVec3::new(0.1 + 0.19 * i as f64, 0.0, 0.5), normal: DVec3::Y }).collect();
        let plane = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
        (queries, tri, plane, (0..512).collect(), tri.to_vec())
    }

    /// A split that leaves both halves every candidate is not made (the same occluders in every
    /// shaft: twice the trees for nothing); one whose halves get half each is, down to the
    /// minimum of points.
    #[test]
    fn tiles_split_only_where_the_shafts_narrow() {
        let (queries, tri, plane, group, region) = row();
        let x_range = |r: &[DVec3]| r.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.x), hi.max(p.x)));
        // Every region holds the same 4,000 candidates.
        let same = |_: &[DVec3]| ((0..4000).collect::<Vec<u32>>(), 1.0);
        let tiles = tile_points(&queries, &tri, &plane, false, &group, region.clone(), f64::INFINITY, Some(64), None, same);
        assert_eq!(tiles.len(), 1, "a tile split though its halves keep every candidate");
        // 4,000 candidates spread along x: a region holds those over its x range.
        let spread = |r: &[DVec3]| {
            let (lo, hi) = x_range(r);
            ((0..4000u32).filter(|&k| (k as f64 * 0.025) >= lo - 0.5 && (k as f64 * 0.025) <= hi + 0.5).collect::<Vec<u32>>(), 1.0)
        };
        let tiles = tile_points(&queries, &tri, &plane, false, &group, region, f64::INFINITY, Some(64), None, spread);
        assert!(tiles.len() >= 4, "{} tiles: the shafts narrow, the tile must split", tiles.len());
        assert!(tiles.iter().all(|t| t.points.len() >= 32 && t.cands.len() < 4000));
    }
}

#[cfg(test)]
mod region_tests {
    use super::*;

    /// The region of a single point (a tile split down to one point: four equal corners) or
    /// of one row of points (a segment) holds exactly the points within the tolerance of it.
    #[test]
    fn degenerate_regions_hold_only_their_points() {
        let p = DVec3::new(1.0, 0.0, 2.0);
        let point = vec![p; 4];
        assert!(region_holds(&point, [p].into_iter(), 10.0));
        assert!(region_holds(&point, [p + DVec3::new(5e-12, 0.0, 0.0)].into_iter(), 10.0));
        assert!(!region_holds(&point, [p + DVec3::new(1e-9, 0.0, 0.0)].into_iter(), 10.0));
        assert!(!region_holds(&point, [p + DVec3::new(0.0, 1e-9, 0.0)].into_iter(), 10.0));
        let q = p + DVec3::new(0.0, 0.0, 3.0);
        let segment = vec![p, p, q, q];
        assert!(region_holds(&segment, [p, q, (p + q) * 0.5].into_iter(), 10.0));
        assert!(!region_holds(&segment, [(p + q) * 0.5 + DVec3::new(1e-9, 0.0, 0.0)].into_iter(), 10.0));
        assert!(!region_holds(&segment, [q + DVec3::new(0.0, 0.0, 1e-9)].into_iter(), 10.0));
        // A proper rectangle still holds its inside and nothing beyond it.
        let rect = vec![p, p + DVec3::X, q + DVec3::X, q];
        assert!(region_holds(&rect, [p + DVec3::new(0.5, 0.0, 1.0)].into_iter(), 10.0));
        assert!(!region_holds(&rect, [p + DVec3::new(1.5, 0.0, 1.0)].into_iter(), 10.0));
    }
}
