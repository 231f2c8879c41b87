//! Statistics of a shading run (what `--stats` writes).

use serde::Serialize;

#[derive(Clone, Debug, Default, Serialize)]
pub struct ShadeStats {
    pub method: String,
    pub queries: usize,
    pub lights: usize,
    pub threads: usize,
    /// Wall-clock seconds of the whole shading call.
    pub wall_seconds: f64,
    /// Seconds summed over threads, per phase.
    pub time_select_seconds: f64,
    pub time_init_seconds: f64,
    pub time_query_seconds: f64,
    pub trees: usize,
    /// Receiver clusters (soft shadows, exact: small neighbouring receivers sharing a tree,
    /// see the render crate's `cluster` module), and the (point, light) pairs shaded in them.
    pub clusters: usize,
    pub cluster_points: usize,
    /// Tree restarts because a tree outgrew the memory budget: between queries, or within one
    /// (the query then goes on from the new root).
    pub tree_resets: u64,
    pub occluders_max: usize,
    pub occluders_mean: f64,
    pub polytopes_total: u64,
    pub nodes_total: u64,
    pub nodes_max: usize,
    pub expansions: u64,
    pub plane_tests: u64,
    pub splits: u64,
    pub fragments: u64,
    pub locate_tests: u64,
    /// Ambient occlusion: depth-order tests and occluder pieces made by depth culling.
    pub depth_tests: u64,
    pub depth_pieces: u64,
    /// Ambient occlusion: fragments answered by distance culling without growing the tree.
    pub far_cutoffs: u64,
    /// Ambient occlusion: cells settled as wholly occluded within δ without sorting what lies
    /// in front of their occluder (`VisibilityTree::set_settle_near`).
    pub settled_near: u64,
    /// Soft shadows: which occluder model ran ("triangles": every edge of every occluder a
    /// hyperplane, the thesis; "silhouettes": only the edges that can be visual events).
    pub occluders: String,
    /// Edges of the trees' occluders (summed over trees), and those that stayed events.
    pub edges_total: u64,
    pub event_edges_total: u64,
    /// Silhouette trees: fragments classified by one line (no event crossed them), and the
    /// crossing tests of fragments against event edges.
    pub probes: u64,
    pub event_tests: u64,
    /// Exact soft shadows: occluders cut or dropped by the clip to their tree's shaft
    /// (`ShadeOptions::clip_to_shaft`), summed over trees.
    pub shaft_clipped: u64,
    /// Exact soft shadows: polytopes whose light part was narrowed to the tile's region
    /// (`ShadeOptions::narrow_parts`), summed over trees.
    pub parts_narrowed: u64,
    /// Exact soft shadows: polytopes dropped by that narrowing (no line from the tile's region
    /// through the occluder meets their light part), summed over trees.
    pub parts_unseen: u64,
    /// Exact soft shadows: trees built as silhouette trees (all of them with
    /// `--occluders silhouettes`, those with few event edges with `auto`).
    pub trees_silhouettes: usize,
    /// Points answered without a tree, and their tiles (soft shadows: tiles of at most
    /// `ShadeOptions::direct_points` points, see the `direct` module; ambient occlusion:
    /// tiles answered by the union, see `ao_direct`).
    pub direct_points: u64,
    pub direct_tiles: u64,
    /// Exact soft shadows: trees that handed the rest of their tile's points to the answer
    /// without a tree, their work per point past a point's cost without one
    /// (`shade::TREE_GIVE_UP_FACTOR`), and the points they handed over (counted in
    /// `direct_points` too).
    pub trees_given_up: u64,
    pub given_up_points: u64,
    /// Of their candidates, the triangles skipped as seen from behind on closed surfaces
    /// (summed over points; `ShadeOptions::cull_closed`).
    pub direct_culled: u64,
    /// Of those points, the ones answered by the union of the occluders' projections (their
    /// silhouettes; `direct::irradiance_union`; for ambient occlusion, of their parts within
    /// δ, `ao_direct::occlusion_union`), the others cone by cone.
    pub direct_union_points: u64,
    /// Of their tiles, those prepared once for the union (`direct::prepare_union`); their
    /// faces taken once for the tile and point by point, and the edges each point projects
    /// for the faces taken once (summed over those tiles).
    pub union_tiles_prepared: u64,
    pub union_fixed_faces: u64,
    pub union_dynamic_faces: u64,
    pub union_fixed_edges: u64,
    /// The meshlets taken whole by the union and their faces (`ShadeOptions::meshlets`): for
    /// ambient occlusion at every point of their tile (summed over points); for soft shadows
    /// by a tile's preparation (summed over prepared tiles).
    pub union_meshlets: u64,
    pub union_meshlet_faces: u64,
    /// Of [`ShadeStats::union_meshlets`], for soft shadows: those taken by receiver clusters'
    /// tiles.
    pub union_cluster_meshlets: u64,
    /// The unions' 2D booleans ([`crate::boolean`]) answered by Clipper2 and by `i_overlay`
    /// (more than [`crate::boolean::CLIPPER2_MAX_LOOPS`] loops, a fallback, or
    /// `LINESPACE_UNION_BOOLEAN=i_overlay`), and of the latter the fallbacks after Clipper2
    /// reported a failure.
    pub union_booleans_clipper2: u64,
    pub union_booleans_i_overlay: u64,
    pub union_boolean_fallbacks: u64,
    /// The vertical strips Clipper2 swept in the booleans it cut into strips (those of at least
    /// twice [`crate::boolean::STRIP_VERTICES`] vertices).
    pub union_boolean_strips: u64,
    /// Exact soft shadows: fragments found to miss every occluder of their undefined leaf,
    /// answered free without growing the tree.
    pub missed_all: u64,
    /// Largest tree memory seen on each worker thread (bytes): with one live tree per thread,
    /// the engine's peak memory is about their sum.
    pub peak_tree_bytes_per_thread: Vec<usize>,
    pub peak_tree_bytes: usize,
    /// Stochastic baseline: rays cast, and the ray tracer that cast them.
    pub rays: u64,
    pub tracer: String,
    pub reuse: bool,
    /// Warm trees (`ShadeOptions::warm`): trees of this run taken from the cache, and the
    /// cache's counters after the run.
    pub trees_warm: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warm: Option<crate::warm::WarmStats>,
    /// Parts of a run (`ShadeOptions::units`): the work units of the whole run, and those this
    /// run shaded.
    pub units_total: usize,
    pub units_run: usize,
    /// Parts of a run: the output entries it shaded (sorted; not written to `--stats`).
    #[serde(skip)]
    pub covered: Vec<u32>,
    /// One row per work unit (exact methods): what scheduling over workers sees.
    pub per_unit: Vec<UnitRow>,
    /// Ambient occlusion: faces of the polygonal hemisphere.
    pub hemisphere_faces: usize,
    /// One row per tree (for plots of memory per tree, Fig. 3.23).
    pub per_tree: Vec<TreeRow>,
    /// With [`crate::ShadeOptions::trace_largest_tree`]: the largest tree, query by query.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tree_trace: Option<TreeTrace>,
}

/// The largest tree of a run (most points × candidate occluders), query by query (thesis
/// Fig. 2.22): the seconds each query took
/// and the tree's memory and node count after it, in the order the queries were made.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TreeTrace {
    pub light: u32,
    pub triangle: u32,
    pub seconds: Vec<f64>,
    pub bytes: Vec<u64>,
    pub nodes: Vec<u32>,
}

/// What one work unit cost.
#[derive(Clone, Debug, Default, Serialize)]
pub struct UnitRow {
    /// The unit's index in the run's plan (`render::plan`).
    pub unit: u32,
    /// Its light (soft shadows; 0 for ambient occlusion).
    pub light: u32,
    pub points: u32,
    /// The plan's cost estimate (points × (1 + candidate occluders of the receiver's shaft)).
    pub cost: f64,
    /// Seconds on one thread (selection, tiling, its trees).
    pub seconds: f64,
}

/// What one tree did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TreeRow {
    pub light: u32,
    pub triangle: u32,
    pub points: u32,
    pub occluders: u32,
    pub polytopes: u32,
    pub nodes: u32,
    pub expansions: u64,
    pub plane_tests: u64,
    pub locate_tests: u64,
    pub fragments: u64,
    pub peak_bytes: u64,
    pub seconds: f64,
    /// Of `seconds`: occluder selection (the tile's share of its unit's), initialisation, queries.
    pub seconds_split: [f64; 3],
    /// Answered without a tree (see `ShadeOptions::direct_points`): no nodes, no polytopes.
    pub direct: bool,
    /// Edges of the occluders, and those that are events (equal with `triangles`).
    pub edges: u32,
    pub event_edges: u32,
}
