//! Ambient occlusion at point queries (thesis Section 3.6, Algorithm 10): exact (one visibility
//! tree per receiving triangle side, or per tile of it), and the two baselines of the thesis —
//! stochastic rays limited to δ, and Ambient Occlusion Volumes (per-polygon analytic occlusion
//! without visibility, McGuire 2010).
//!
//! Receivers as for soft shadows: a query's upper side is the side of its triangle's plane its
//! normal points to, the hemisphere is that of the triangle's geometric normal on that side, and
//! the point is projected onto the plane. A zero-area triangle gets, per query, a tiny square
//! source normal to the query's normal.
//!
//! Occluder selection (Section 3.4.1, Fig. 3.16): the bounding sphere of the receiver grown by
//! δ, found through the BVH; geometry entirely below the receiver's plane, or entirely beyond the
//! plane parallel to it at δ, is dropped; triangles whose back faces the whole receiver too, when
//! back-face culling is asked. Receivers with more candidates than the tiling threshold are
//! tiled as for soft shadows.

use crate::shade::{Candidates, PackedCands as AoCands, Prepared, finish_stats, groups, has_plane, plane_point, receiver_plane, record_tree, rect, tile_points, tri_normal, unit_cost, Method, Query, ShadeOptions};
use crate::stats::UnitRow;
use crate::stats::ShadeStats;
use crate::stochastic::{grid, jittered, Tracer};
use linespace_geom::ball::clip_to_ball;
use linespace_geom::bvh::SceneBvh;
use linespace_geom::meshlet::Meshlets;
use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::rng::SplitMix64;
use linespace_geom::tolerance::COPLANAR_REL_EPS;
use linespace_geom::DVec3;
use linespace_scene::{AoSettings, Scene};
use linespace_visibility::ao::hemisphere::Hemisphere;
use linespace_visibility::ao::{AoParams, DepthLimit, VisibilityTree};
pub use linespace_visibility::ao::Weighting;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// What ambient occlusion to compute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoOptions {
    pub delta: f64,
    pub falloff: bool,
    /// Elevation bands of the polygonal hemisphere (4·rings² faces).
    pub rings: u32,
    pub depth: DepthLimit,
    /// Cosine-weighted (the default) or uniform over the hemisphere.
    pub weighting: Weighting,
}

impl From<&AoSettings> for AoOptions {
    fn from(a: &AoSettings) -> Self {
        AoOptions {
            delta: a.delta,
            falloff: a.falloff,
            rings: a.hemisphere,
            depth: if a.polygon_depth { DepthLimit::Polygon } else { DepthLimit::Sphere },
            weighting: Weighting::Cosine,
        }
    }
}

/// Ambient occlusion of every query (0 open … 1 occluded), and the statistics of the run. The
/// result does not depend on the number of threads.
pub fn ambient_occlusion(scene: &Scene, bvh: &SceneBvh, queries: &[Query], ao: &AoOptions, opts: &ShadeOptions) -> (Vec<f32>, ShadeStats) {
    let start = Instant::now();
    let p = prepare_ao(scene, bvh, queries, ao);
    let (out, mut stats) = ambient_occlusion_prepared(scene, bvh, &p, ao, opts);
    stats.wall_seconds = start.elapsed().as_secs_f64();
    (out, stats)
}

/// Prepare an ambient-occlusion run (see [`Prepared`]): the queries on their triangle's
/// boundary or touched by an occluder moved inside.
pub fn prepare_ao(scene: &Scene, bvh: &SceneBvh, queries: &[Query], ao: &AoOptions) -> Prepared {
    let (moved, which) = crate::limit::interior_limit(scene, bvh, queries, |_| ao.delta);
    Prepared { queries: moved.into_owned(), exact: None, made_for: (false, false), ao_delta: Some(ao.delta.to_bits()), moved: which }
}

/// [`ambient_occlusion`] of a prepared run (prepared with the same δ; else it is prepared again).
pub fn ambient_occlusion_prepared(scene: &Scene, bvh: &SceneBvh, p: &Prepared, ao: &AoOptions, opts: &ShadeOptions) -> (Vec<f32>, ShadeStats) {
    let start = Instant::now();
    if p.ao_delta != Some(ao.delta.to_bits()) {
        return ambient_occlusion_prepared(scene, bvh, &prepare_ao(scene, bvh, &p.queries, ao), ao, opts);
    }
    let queries = &p.queries[..];
    if let Some(p) = &opts.progress {
        p.total.store(queries.len() as u64, std::sync::atomic::Ordering::Relaxed);
    }
    let mut out = vec![0f32; queries.len()];
    let mut stats = match opts.method {
        Method::Exact | Method::Aov => analytic(scene, bvh, queries, &p.moved, ao, opts, &mut out),
        Method::Stochastic { samples } => stochastic(scene, bvh, queries, ao, samples, opts, &mut out),
    };
    if let Method::Stochastic { .. } = opts.method {
        crate::plan::stochastic_parts(&mut stats, queries.len(), 1, opts);
    }
    stats.queries = queries.len();
    stats.threads = rayon::current_num_threads();
    stats.reuse = opts.reuse;
    stats.wall_seconds = start.elapsed().as_secs_f64();
    (out, stats)
}

/// One tree's points: the receiver region (source polygon) and its candidates.
struct AoTile {
    triangle: u32,
    index: u32,
    side: u64,
    points: Vec<u32>,
    cands: AoCands,
    region: Vec<DVec3>,
    plane: Plane,
    degenerate: bool,
    select_seconds: f64,
}

/// The candidate occluders of a receiver region (Fig. 3.16): every triangle that comes within
/// `reach` of the region's bounding sphere, not entirely below the region's plane nor beyond
/// the plane parallel to it at `reach`; minus the receiver itself and triangles without a
/// plane; minus back faces when asked. With `meshlets`, those whole at every point of the
/// region (for the union of what lies within δ: [`crate::ao_direct::occlusion_union`]'s
/// thresholds, doubled) are given as meshlets, their faces neither tested nor listed.
fn select(bvh: &SceneBvh, region: &[DVec3], plane: &Plane, reach: f64, own: u32, backface: bool, meshlets: Option<&Meshlets>) -> (AoCands, f64) {
    let c = region.iter().fold(DVec3::ZERO, |a, v| a + *v) / region.len() as f64;
    let rr = region.iter().map(|v| (*v - c).length()).fold(0.0, f64::max);
    let r = rr + reach;
    let scale = r;
    let tol = COPLANAR_REL_EPS * scale;
    let mut planes = vec![
        Plane { n: plane.n, d: plane.d },
        Plane { n: -plane.n, d: -plane.d + reach * (1.0 + 1e-9) },
    ];
    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
        planes.push(Plane::from_point_normal(c - axis * r, axis));
        planes.push(Plane::from_point_normal(c + axis * r, -axis));
    }
    let mut cands = Vec::new();
    let planar = bvh.planar(has_plane);
    // (A triangle whose vertices are all within the sphere lies within it: the exact distance
    // is needed only for the others.)
    let r2 = r * r * (1.0 + 1e-9);
    let keep = |i: u32, t: &[DVec3; 3]| {
        i != own
            && planar[i as usize]
            && (t.iter().all(|v| (*v - c).length_squared() <= r2) || triangle_distance2(t, c) <= r2)
            && !(backface && region.iter().all(|y| tri_normal(t).dot(*y - t[0]) <= 0.0))
    };
    let mut whole = Vec::new();
    let mut whole_faces = 0;
    match meshlets.filter(|_| !backface) {
        Some(m) => {
            let test = crate::ao_direct::whole_test(c, rr, *plane, reach, scale);
            bvh.query_convex_meshlets(&planes, tol, Some((c, r * (1.0 + 1e-9))), &mut cands, keep, Some(m), |k, _, _| match m.whole(k, &test) {
                Some(side) => {
                    whole.push((k, side));
                    whole_faces += m.faces(k).len();
                    true
                }
                None => false,
            });
        }
        None => bvh.query_convex_filtered(&planes, tol, Some((c, r * (1.0 + 1e-9))), &mut cands, keep),
    }
    cands.sort_unstable();
    (AoCands { tris: cands, whole, whole_faces, at: Vec::new() }, scale)
}

/// Squared distance from `p` to triangle `t` (Ericson, Real-Time Collision Detection 5.1.5).
pub(crate) fn triangle_distance2(t: &[DVec3; 3], p: DVec3) -> f64 {
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length_squared();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length_squared();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).length_squared();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length_squared();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).length_squared();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length_squared();
    }
    let denom = va + vb + vc;
    if !(denom.abs() > 0.0) {
        // Degenerate triangle: the nearest vertex.
        return ap.length_squared().min(bp.length_squared()).min(cp.length_squared());
    }
    let (v, w) = (vb / denom, vc / denom);
    (p - (a + ab * v + ac * w)).length_squared()
}

/// Receiver tiling for ambient occlusion: a receiver wider than this many δ has its points
/// split into tiles no wider, and one with more candidates than the soft-shadow threshold is
/// split down to single points if need be (a from-segment tree through a dense balustrade
/// grew to 2 GB for 4 points; from each point alone it is small). Beyond
/// the thesis: a tree only needs the geometry within δ of its own points, and a large wall
/// otherwise drags every occluder within δ of any of its points into every query. A quarter
/// of δ since settled cells and mesh events (more of the geometry lies within δ of a whole
/// smaller tile): against half of δ, 640×360, same run, Sibenik δ 2 28.4 → 25.8 s (peak tree
/// 41 → 8 MB), Sponza δ 1 18.6 → 17.1 s (19 → 6 MB); the dragon and Cornell unchanged.
pub const AO_TILE_EXTENT: f64 = 0.25;

/// [`AO_TILE_EXTENT`], overridden by `LINESPACE_AO_TILE_EXTENT` (a tuning knob).
fn ao_tile_extent() -> f64 {
    std::env::var("LINESPACE_AO_TILE_EXTENT").ok().and_then(|v| v.parse().ok()).filter(|v: &f64| *v > 0.0).unwrap_or(AO_TILE_EXTENT)
}

/// A square of half-size `h` around `x` normal to `n`: the source of a receiver without plane.
fn tiny_square(x: DVec3, n: DVec3, h: f64) -> Vec<DVec3> {
    let t = n.any_orthonormal_vector();
    let b = n.cross(t);
    vec![x + (t + b) * h, x + (b - t) * h, x - (t + b) * h, x + (t - b) * h]
}

fn tiles(scene: &Scene, bvh: &SceneBvh, queries: &[Query], moved: &[u32], group: &[u32], ao: &AoOptions, opts: &ShadeOptions) -> Vec<AoTile> {
    tiles_of(scene, bvh, queries, moved, group, ao, opts, false)
}

/// The tiles of a group; with `first_only`, the untiled group with its first selection.
/// Queries the boundary rule moved (`moved`, increasing indices) get a tile of their own: next
/// to a touching occluder, whose plane would cut a wider tile's source into a sliver holding
/// the point, a tile's tree can misclass rays that a one-point tree gets right (see
/// ARCHITECTURE, Not done).
#[allow(clippy::too_many_arguments)]
fn tiles_of(scene: &Scene, bvh: &SceneBvh, queries: &[Query], moved: &[u32], group: &[u32], ao: &AoOptions, opts: &ShadeOptions, first_only: bool) -> Vec<AoTile> {
    let t0 = Instant::now();
    let q0 = &queries[group[0] as usize];
    let tri = scene.triangle(q0.triangle as usize);
    let (plane, degenerate) = receiver_plane(&tri, q0);
    let side = (plane.n.dot(tri_normal(&tri)) < 0.0) as u64;
    // (Not for a receiver without plane, whose points' planes differ.)
    let meshlets = union_meshlets(bvh, ao, opts).filter(|_| !degenerate);
    let sel = |r: &[DVec3]| select(bvh, r, &plane, ao.delta, q0.triangle, opts.backface_culling, meshlets);
    // The source of each tree is the rectangle of its own points (not the whole triangle): the
    // narrower the source, the fewer lines its polytopes hold and the better occluders are
    // located. It is grown by a hair so that it has an area even for one point.
    let e1 = (tri[1] - tri[0]).normalize_or_zero();
    let e1 = if degenerate || e1 == DVec3::ZERO { plane.n.any_orthonormal_vector() } else { e1 };
    let e2 = plane.n.cross(e1);
    let rect_of = |points: &[u32]| {
        let o = plane_point(&plane, queries[points[0] as usize].position);
        let uv: Vec<(f64, f64)> = points
            .iter()
            .map(|&q| {
                let d = plane_point(&plane, queries[q as usize].position) - o;
                (d.dot(e1), d.dot(e2))
            })
            .collect();
        let (lo, hi) = rect(&uv);
        let m = 1e-7 * ao.delta;
        let c = |u: f64, v: f64| o + e1 * u + e2 * v;
        vec![c(lo.0 - m, lo.1 - m), c(hi.0 + m, lo.1 - m), c(hi.0 + m, hi.1 + m), c(lo.0 - m, hi.1 + m)]
    };
    let region = if degenerate { tiny_square(plane_point(&plane, q0.position), plane.n, 1e-7 * ao.delta) } else { rect_of(group) };
    if first_only {
        let (cands, _) = sel(&region);
        return vec![AoTile { triangle: q0.triangle, index: 0, side, points: group.to_vec(), cands, region, plane, degenerate, select_seconds: 0.0 }];
    }
    let mut pieces = tile_points(queries, &tri, &plane, degenerate, group, region, ao_tile_extent() * ao.delta, Some(2), None, sel);
    if !degenerate && !moved.is_empty() {
        let mut alone = Vec::new();
        for t in &mut pieces {
            if t.points.len() > 1 && t.points.iter().any(|q| moved.binary_search(q).is_ok()) {
                let (m, rest): (Vec<u32>, Vec<u32>) = t.points.iter().partition(|q| moved.binary_search(q).is_ok());
                alone.extend(m);
                t.points = rest;
            }
        }
        pieces.retain(|t| !t.points.is_empty());
        for q in alone {
            let region = rect_of(&[q]);
            let (cands, scale) = sel(&region);
            pieces.push(crate::shade::PointTile { points: vec![q], cands, scale, region });
        }
    }
    let mut out: Vec<AoTile> = pieces
        .into_iter()
        .enumerate()
        .map(|(k, t)| AoTile {
            triangle: q0.triangle,
            index: k as u32,
            side,
            region: if degenerate { t.region } else { rect_of(&t.points) },
            points: t.points,
            cands: t.cands,
            plane,
            degenerate,
            select_seconds: 0.0,
        })
        .collect();
    let dt = t0.elapsed().as_secs_f64() / out.len().max(1) as f64;
    for t in &mut out {
        t.select_seconds = dt;
    }
    out
}

/// The scene's meshlets when the run's union may take them whole (exact AO without falloff,
/// the true sphere as depth limit, `ShadeOptions::meshlets`).
fn union_meshlets<'a>(bvh: &'a SceneBvh, ao: &AoOptions, opts: &ShadeOptions) -> Option<&'a Meshlets> {
    let params = AoParams { delta: ao.delta, falloff: ao.falloff, depth: ao.depth, weighting: ao.weighting };
    (opts.meshlets && opts.method == Method::Exact && params.settles()).then(|| bvh.meshlets(has_plane))
}

/// The candidates of a receiver group's first shaft (its points' rectangle grown by δ), for
/// the plan's cost estimate.
pub(crate) fn group_candidates(scene: &Scene, bvh: &SceneBvh, queries: &[Query], group: &[u32], ao: &AoOptions, opts: &ShadeOptions) -> usize {
    tiles_of(scene, bvh, queries, &[], group, ao, opts, true).first().map_or(0, |t| t.cands.count())
}

/// Whether a tile is answered without a tree, by the union of what lies within δ
/// ([`crate::ao_direct`]): when its shaft holds at least [`AO_UNION_MIN`] candidates and at
/// least [`AO_UNION_PER_POINT`] per point. `LINESPACE_AO_UNION` = 1 forces the union
/// everywhere, 0 forbids it; `LINESPACE_AO_UNION_MIN` and `LINESPACE_AO_UNION_PER_POINT`
/// override the thresholds.
fn union_tile(tile: &AoTile, opts: &ShadeOptions) -> bool {
    let knob = |k: &str, d: usize| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    match std::env::var("LINESPACE_AO_UNION").ok().as_deref() {
        Some("1") => true,
        Some("0") => false,
        _ if opts.direct_points == 0 => false,
        _ => {
            let n = tile.cands.count();
            n >= knob("LINESPACE_AO_UNION_MIN", AO_UNION_MIN) && n >= knob("LINESPACE_AO_UNION_PER_POINT", AO_UNION_PER_POINT) * tile.points.len()
        }
    }
}

/// Tiles with at least this many candidates, and [`AO_UNION_PER_POINT`] per point, go by the
/// union of what lies within δ, point by point, instead of a tree. The union's cost is its
/// candidates at every point; a tree's is shared by the tile's points, so many points favour
/// it. With the union's integer grid at [`crate::boolean::UNION_GRID_BITS`] the union wins well
/// below the thousands of candidates it needed before. Chosen from the thread time of every
/// tile answered both ways (the same binary forced each way, 640×360, 2 threads, δ of the
/// scene; tiles matched by triangle and points), as the share of the trees' time: at 128
/// candidates and 32 per point, Sibenik δ 2 0.93, Conference δ 100 0.46, Sponza δ 1 0.82 (the
/// best of the two per tile would give 0.83, 0.40, 0.71); at 128 and any number of points
/// 1.17, 0.45, 0.90; at 128 and 8 per point 1.01, 0.45, 0.81; at 64 and 32 per point the same
/// as 128 within 0.5%. The rule before (2,048 candidates, or a trial on the first point from
/// 1,024 when 85% of them were interior mesh faces) sent Conference's tiles of 128–2,048
/// candidates, 2.1× faster by the union, to trees. Measured run by run in ARCHITECTURE.md.
pub const AO_UNION_MIN: usize = 128;
/// See [`AO_UNION_MIN`].
pub const AO_UNION_PER_POINT: usize = 32;

fn analytic(scene: &Scene, bvh: &SceneBvh, queries: &[Query], moved: &[u32], ao: &AoOptions, opts: &ShadeOptions, out: &mut [f32]) -> ShadeStats {
    // Work units: the receiver groups (in `groups` order; see `ShadeOptions::units`).
    let groups = groups(scene, queries);
    let units_total = groups.len();
    let run: Vec<(usize, &Vec<u32>)> = groups.iter().enumerate().filter(|(k, _)| opts.runs_unit(*k)).collect();
    // The mesh connectivity (the union's whole faces, the trees' mesh events), made before the
    // tiles so that its sorts have the whole pool: made by the first tile that asks, the other
    // threads would wait on it (the dragon: 0.65 s → 0.47 s on 2 threads).
    if opts.method != Method::Aov {
        bvh.topology(has_plane);
    }
    // The meshlets likewise, when the union may take them.
    let meshlets = union_meshlets(bvh, ao, opts);
    let hemi = Hemisphere::new(ao.rings);
    let params = AoParams { delta: ao.delta, falloff: ao.falloff, depth: ao.depth, weighting: ao.weighting };
    let peaks: Vec<AtomicUsize> = (0..rayon::current_num_threads()).map(|_| AtomicUsize::new(0)).collect();
    let method = if opts.method == Method::Aov { "aov" } else { "exact" };
    let total = Mutex::new(ShadeStats { method: method.into(), lights: 0, ..Default::default() });
    let tile_values = |tile: &AoTile, t1: Instant| -> Vec<(u32, f32)> {
        let mut res = Vec::with_capacity(tile.points.len());
        let point = |qi: u32| {
            let q = &queries[qi as usize];
            let tri = scene.triangle(tile.triangle as usize);
            let (p, _) = if tile.degenerate { receiver_plane(&tri, q) } else { (tile.plane, false) };
            (plane_point(&p, q.position), p.n)
        };
        if opts.method == Method::Aov {
            let cands = tile.cands.triangles(meshlets);
            for &qi in &tile.points {
                let (x, n) = point(qi);
                res.push((qi, aov(scene, &cands, x, n, ao) as f32));
            }
            if let Some(p) = &opts.progress {
                p.points.fetch_add(tile.points.len() as u64, Ordering::Relaxed);
            }
            return res;
        }
        if params.settles() && union_tile(tile, opts) {
            // Without a tree: the union of what lies within δ, point by point.
            thread_local! {
                static SCRATCH: std::cell::RefCell<crate::direct::UnionScratch> = Default::default();
            }
            let c = tile.region.iter().fold(DVec3::ZERO, |a, v| a + *v) / tile.region.len() as f64;
            let scale = tile.region.iter().map(|v| (*v - c).length()).fold(0.0, f64::max) + ao.delta;
            let t2 = Instant::now();
            let mesh = (!std::env::var("LINESPACE_AO_UNION_WHOLE").is_ok_and(|v| v == "0")).then(|| crate::ao_direct::Mesh { topology: bvh.topology(has_plane), triangle: None, meshlets: meshlets.map(|m| (m, &tile.cands.whole[..])) });
            // The candidates as they are (no coplanar merge: the union's whole faces are
            // scene triangles); without whole faces, the whole meshlets' faces one by one.
            let ids = if mesh.is_some() { tile.cands.tris[..].into() } else { tile.cands.triangles(meshlets) };
            let occluders: Vec<(u32, [DVec3; 3])> = ids.iter().map(|&i| (i, scene.triangle(i as usize))).collect();
            SCRATCH.with(|s| {
                let s = &mut *s.borrow_mut();
                for &qi in &tile.points {
                    let (x, n) = point(qi);
                    let v = crate::ao_direct::occlusion_union(x, n, &occluders, mesh, ao.delta, ao.weighting, scale, s);
                    res.push((qi, v as f32));
                }
            });
            if let Some(p) = &opts.progress {
                p.points.fetch_add(tile.points.len() as u64, Ordering::Relaxed);
            }
            let mut t = total.lock().expect("stats lock");
            t.time_select_seconds += tile.select_seconds;
            t.time_init_seconds += (t2 - t1).as_secs_f64();
            t.time_query_seconds += t2.elapsed().as_secs_f64();
            t.direct_points += tile.points.len() as u64;
            t.direct_union_points += tile.points.len() as u64;
            t.direct_tiles += 1;
            SCRATCH.with(|s| s.borrow_mut().boolean.take_counts(&mut t));
            if mesh.is_some() {
                t.union_meshlets += (tile.points.len() * tile.cands.whole.len()) as u64;
                t.union_meshlet_faces += (tile.points.len() * tile.cands.whole_faces) as u64;
            }
            t.per_tree.push(crate::stats::TreeRow {
                triangle: tile.triangle,
                points: tile.points.len() as u32,
                occluders: tile.cands.count() as u32,
                seconds: tile.select_seconds + t1.elapsed().as_secs_f64(),
                seconds_split: [tile.select_seconds, (t2 - t1).as_secs_f64(), t2.elapsed().as_secs_f64()],
                direct: true,
                ..Default::default()
            });
            return res;
        }
        let occluders = crate::shade::occluder_polygons(scene, bvh, &tile.cands.triangles(meshlets), opts.merge_coplanar);
        let seed = SplitMix64::from_parts(&[opts.seed, 0xa0, tile.triangle as u64, tile.side, tile.index as u64]).next_u64();
        let region = Polygon::from_slice(&tile.region);
        let occ = occluders.iter().map(|(i, v)| (*i, v));
        let mut tree = if opts.settle_near && opts.mesh_events && params.settles() {
            VisibilityTree::with_mesh(&region, tile.plane.n, ao.delta, occ, seed, bvh.topology(has_plane), &|i| scene.triangle(i as usize))
        } else {
            VisibilityTree::new(&region, tile.plane.n, ao.delta, occ, seed)
        };
        tree.set_reuse(opts.reuse);
        tree.set_budget(opts.tree_budget_bytes);
        tree.set_settle_near(opts.settle_near);
        let t2 = Instant::now();
        let mut resets = 0u64;
        for &qi in &tile.points {
            let (x, _) = point(qi);
            res.push((qi, tree.occlusion(x, &params, &hemi) as f32));
            if tree.bytes() > opts.tree_budget_bytes {
                tree.reset();
                resets += 1;
            }
        }
        let times = [tile.select_seconds, (t2 - t1).as_secs_f64(), t2.elapsed().as_secs_f64()];
        let who = (0, tile.triangle, tile.points.len() as u32);
        record_tree(&total, &peaks, opts.progress.as_deref().map(|p| (p, tile.points.len() as u64)), &tree.stats(), tree.node_count(), who, times, resets);
        res
    };
    // Unit by unit, the most points first; each unit's tiles are made, shaded (in parallel too,
    // the most points first) and dropped before the thread takes another unit, so that the
    // candidate lists in memory are those of the units in flight, not of the whole run (the
    // dragon's AO at 640×360 held 23,681 tiles of ~10 k candidates each before any was shaded).
    // Units of equal size go in the Morton order of their first point: neighbouring points'
    // selections read the same BVH nodes and triangles, which then stay in the caches.
    let codes = crate::cluster::morton_codes(&run.iter().map(|(_, g)| queries[g[0] as usize].position).collect::<Vec<_>>());
    let mut order: Vec<(&(usize, &Vec<u32>), u32)> = run.iter().zip(codes).collect();
    order.sort_by_key(|&(&(k, g), m)| (std::cmp::Reverse(g.len()), m, k));
    let order: Vec<&(usize, &Vec<u32>)> = order.into_iter().map(|(u, _)| u).collect();
    let results: Vec<(Vec<(u32, f32)>, Option<UnitRow>)> = order
        .par_iter()
        .with_max_len(1)
        .map(|&&(k, g)| {
            if opts.cancelled() {
                return (Vec::new(), None);
            }
            // A part of a unit (see `ShadeOptions::pieces`): its tiles with index % m == j.
            let part = opts.piece_of(k);
            let mut unit: Vec<AoTile> = tiles(scene, bvh, queries, moved, g, ao, opts).into_iter().filter(|t| part.is_none_or(|(j, m)| t.index % m == j)).collect();
            if unit.is_empty() {
                return (Vec::new(), None);
            }
            unit.sort_by_key(|t| (std::cmp::Reverse(t.points.len()), t.side, t.index));
            let res: Vec<(Vec<(u32, f32)>, f64)> = unit
                .par_iter()
                .with_max_len(1)
                .map(|tile| {
                    if opts.cancelled() {
                        return (Vec::new(), 0.0);
                    }
                    let t1 = Instant::now();
                    (tile_values(tile, t1), tile.select_seconds + t1.elapsed().as_secs_f64())
                })
                .collect();
            let row = UnitRow {
                unit: k as u32,
                points: unit.iter().map(|t| t.points.len() as u32).sum(),
                cost: unit_cost(unit.iter().map(|t| t.points.len()).sum(), unit.iter().map(|t| t.cands.count()).max().unwrap_or(0)),
                seconds: res.iter().map(|(_, s)| s).sum(),
                ..Default::default()
            };
            (res.into_iter().flat_map(|(r, _)| r).collect(), Some(row))
        })
        .collect();
    let mut rows = Vec::new();
    let mut covered = Vec::new();
    for (r, row) in results {
        for (i, v) in r {
            out[i as usize] = v;
            if opts.partial() {
                covered.push(i);
            }
        }
        rows.extend(row);
    }
    rows.sort_by_key(|r| r.unit);
    let mut s = finish_stats(total, &peaks);
    s.hemisphere_faces = hemi.len();
    s.per_unit = rows;
    (s.units_total, s.units_run) = (units_total, run.len());
    covered.sort_unstable();
    s.covered = covered;
    s
}


/// Ambient Occlusion Volumes (McGuire 2010), on the CPU: every candidate polygon's analytic
/// occlusion at `x` — clipped to the upper side of the tangent plane and to the δ ball,
/// Lambert's formula (with the falloff integral when asked) — summed without visibility and
/// clamped to 1. Occluders hidden behind others still count: the over-occlusion the thesis shows
/// (Fig. 3.26).
fn aov(scene: &Scene, cands: &[u32], x: DVec3, n: DVec3, ao: &AoOptions) -> f64 {
    let lift = COPLANAR_REL_EPS * ao.delta;
    let up = Plane { n, d: -n.dot(x) - lift };
    let mut sum = 0.0;
    for &i in cands {
        let t = scene.triangle(i as usize);
        let Some(p) = Polygon::from_slice(&t).clip_above(&up, ao.delta) else { continue };
        let Some(p) = clip_to_ball(&p, x, ao.delta) else { continue };
        sum += if ao.falloff {
            linespace_visibility::ao::fragment::falloff_occlusion_weighted(&p, x, n, ao.delta, ao.weighting)
        } else {
            linespace_visibility::ao::fragment::measure(&p, x, n, ao.weighting)
        };
    }
    sum.min(1.0)
}

/// The stochastic baseline: per point, `samples` cosine-weighted directions (an `nx × ny`
/// jittered grid mapped by `r = √u, φ = 2πv`), each a ray of length δ through the same
/// ray tracer as the soft-shadow baseline; AO = the fraction that hits (weighted by the falloff
/// at the hit distance when asked, which needs the nearest hit: Embree's `rtcIntersect1` or the
/// BVH's closest-hit query).
fn stochastic(scene: &Scene, bvh: &SceneBvh, queries: &[Query], ao: &AoOptions, samples: u32, opts: &ShadeOptions, out: &mut [f32]) -> ShadeStats {
    let (nx, ny) = grid(samples);
    let tracer = Tracer::new(scene, bvh);
    let rays = AtomicU64::new(0);
    out.par_iter_mut().enumerate().for_each(|(qi, o)| {
        if opts.cancelled() || !opts.runs_unit(qi / crate::plan::STOCHASTIC_UNIT_POINTS) {
            return;
        }
        let q = &queries[qi];
        let tri = scene.triangle(q.triangle as usize);
        let (plane, _) = receiver_plane(&tri, q);
        let x = plane_point(&plane, q.position);
        let n = plane.n;
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        let xf = x.as_vec3a();
        let mut rng = SplitMix64::from_parts(&[opts.seed, qi as u64, 0xa05eed]);
        let mut sum = 0.0;
        for (u, v) in jittered(nx, ny, &mut rng) {
            // Cosine-weighted: r = √u, z = √(1 − u); uniform: z = u, r = √(1 − u²).
            let (r, z) = match ao.weighting {
                Weighting::Cosine => (u.sqrt(), (1.0 - u).max(0.0).sqrt()),
                Weighting::Uniform => ((1.0 - u * u).max(0.0).sqrt(), u),
            };
            let phi = std::f64::consts::TAU * v;
            let d = (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z) * ao.delta;
            if ao.falloff {
                if let Some(t) = tracer.closest(xf, d.as_vec3a()) {
                    sum += 1.0 - (t as f64).min(1.0).sqrt();
                }
            } else if tracer.occluded(xf, d.as_vec3a(), q.triangle) {
                sum += 1.0;
            }
        }
        rays.fetch_add((nx * ny) as u64, Ordering::Relaxed);
        *o = (sum / (nx * ny) as f64) as f32;
        if let Some(p) = &opts.progress {
            p.points.fetch_add(1, Ordering::Relaxed);
        }
    });
    ShadeStats { method: format!("stochastic-{}", nx * ny), rays: rays.into_inner(), tracer: tracer.name().into(), ..Default::default() }
}
