//! The work units of a run, so that its parts can run on other workers and be assembled into
//! the single-process result bit for bit (distributed rendering; `ShadeOptions::units`).
//!
//! A unit is what one worker shades from start to end with nothing shared: for exact soft
//! shadows one receiver group (a triangle's side) or receiver cluster, for one light; for
//! exact (and AOV) ambient occlusion one receiver group; for the stochastic methods a block of
//! [`STOCHASTIC_UNIT_POINTS`] consecutive queries. Units are numbered in the order the run
//! starts them. Every output entry belongs to exactly one unit ([`Plan::unit_of`]), and a
//! unit's values depend only on the whole run's queries and options, not on which other units
//! run beside it: a run given `units` computes its entries exactly as the whole run does.

use crate::ao::AoOptions;
use crate::shade::{has_plane, receiver_plane, unit_cost, Method, Query, Selector, ShadeOptions, Unit};
use linespace_geom::bvh::SceneBvh;
use linespace_geom::rng::SplitMix64;
use linespace_scene::Scene;
use rayon::prelude::*;

/// Queries per unit of the stochastic methods.
pub const STOCHASTIC_UNIT_POINTS: usize = 1024;

/// The unit counters and covered entries of a stochastic run (`entries` per query).
pub(crate) fn stochastic_parts(stats: &mut crate::stats::ShadeStats, queries: usize, entries: usize, opts: &ShadeOptions) {
    stats.units_total = queries.div_ceil(STOCHASTIC_UNIT_POINTS);
    stats.units_run = (0..stats.units_total).filter(|&k| opts.runs_unit(k)).count();
    if opts.partial() {
        stats.covered = (0..stats.units_total)
            .filter(|&k| opts.runs_unit(k))
            .flat_map(|k| (k * STOCHASTIC_UNIT_POINTS * entries)..((k + 1) * STOCHASTIC_UNIT_POINTS * entries).min(queries * entries))
            .map(|i| i as u32)
            .collect();
    }
}

/// What a plan is for.
#[derive(Clone, Copy, Debug)]
pub enum Mode<'a> {
    Shadows,
    Ao(&'a AoOptions),
}

/// One work unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanUnit {
    /// Its light (soft shadows, exact), else 0.
    pub light: u32,
    /// (point, light) entries it shades.
    pub points: u32,
    /// Cost estimate: points × (1 + candidate occluders of the receiver's whole shaft), or the
    /// points (stochastic methods).
    pub cost: f64,
    /// A key that names the same receiver in another frame (light, triangle, side; a
    /// cluster by its first triangle), for sticky partitions that keep trees warm.
    pub key: u64,
    /// Whether the unit is likely to have several pieces (tiles; see `ShadeOptions::pieces`)
    /// and no warm tree, so that it may be split over workers.
    pub splittable: bool,
}

/// The units of a run and the unit of each output entry.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    pub units: Vec<PlanUnit>,
    /// Per output entry (row-major queries × lights for soft shadows, queries for ambient
    /// occlusion): the index of its unit.
    pub unit_of: Vec<u32>,
}

/// The plan of `shade` (soft shadows) or `ambient_occlusion` with these queries and options.
pub fn plan(scene: &Scene, bvh: &SceneBvh, queries: &[Query], mode: Mode<'_>, opts: &ShadeOptions) -> Plan {
    let nl = scene.lights.len();
    if let Method::Stochastic { .. } = opts.method {
        let entries = if matches!(mode, Mode::Shadows) { nl } else { 1 };
        let n = queries.len().div_ceil(STOCHASTIC_UNIT_POINTS);
        let units = (0..n)
            .map(|k| {
                let pts = (queries.len() - k * STOCHASTIC_UNIT_POINTS).min(STOCHASTIC_UNIT_POINTS);
                PlanUnit { light: 0, points: (pts * entries) as u32, cost: (pts * entries) as f64, key: k as u64, splittable: false }
            })
            .collect();
        let unit_of = (0..queries.len() * entries).map(|i| (i / entries / STOCHASTIC_UNIT_POINTS) as u32).collect();
        return Plan { units, unit_of };
    }
    // The receiver a group's key names: its triangle and side (a zero-area triangle's groups
    // are single points, named by the point).
    let side = |queries: &[Query], g: &[u32]| {
        let q = &queries[g[0] as usize];
        let tri = scene.triangle(q.triangle as usize);
        let (p, degenerate) = receiver_plane(&tri, q);
        let ng = crate::shade::tri_normal(&tri);
        (q.triangle, if degenerate { 2 + g[0] as u64 } else { (p.n.dot(ng) < 0.0) as u64 })
    };
    match mode {
        Mode::Shadows => {
            // The run's own preparation (boundary points moved inside, its work units).
            let prep = crate::shade::prepare(scene, bvh, queries, opts);
            let queries = &prep.queries[..];
            let eu = prep.exact.as_ref().expect("an exact method's preparation has its units");
            let mut unit_of = vec![0u32; queries.len() * nl];
            for (k, (l, _, u)) in eu.units.iter().enumerate() {
                for q in eu.points(u) {
                    unit_of[q as usize * nl + l] = k as u32;
                }
            }
            let units = eu
                .units
                .par_iter()
                .map(|(l, n, u)| {
                    let (max_occ, min_pts) = crate::shade::tile_limits();
                    let (cands, key) = match u {
                        Unit::Group(g) => {
                            let grp = &eu.groups[*g];
                            let q0 = &queries[grp[0] as usize];
                            let tri = scene.triangle(q0.triangle as usize);
                            let (plane, degenerate) = receiver_plane(&tri, q0);
                            let sel = Selector::new(scene, bvh, *l, plane, Some(q0.triangle), opts);
                            let recv = if degenerate || !has_plane(&tri) { vec![q0.position] } else { tri.to_vec() };
                            let (t, s) = side(queries, grp);
                            (sel.select(&scene.lights[*l].polygon, &recv).0.len(), SplitMix64::from_parts(&[*l as u64, t as u64, s]).next_u64())
                        }
                        Unit::Cluster(c) => {
                            let cl = &eu.clusters[*c].1;
                            let (t, _) = side(queries, &eu.groups[cl.groups[0] as usize]);
                            let cands = crate::shade::tile_cluster_candidates(scene, bvh, queries, *l, cl, &eu.groups, opts);
                            (cands, SplitMix64::from_parts(&[*l as u64, t as u64, 0xc1]).next_u64())
                        }
                    };
                    let tiled = matches!(u, Unit::Group(_)) && cands > max_occ && (*n >= min_pts || cands > crate::shade::TILE_HUGE_FACTOR * max_occ);
                    PlanUnit { light: *l as u32, points: *n as u32, cost: unit_cost(*n, cands), key, splittable: tiled }
                })
                .collect();
            Plan { units, unit_of }
        }
        Mode::Ao(a) => {
            let prep = crate::ao::prepare_ao(scene, bvh, queries, a);
            let queries = &prep.queries[..];
            let groups = crate::shade::groups(scene, queries);
            let mut unit_of = vec![0u32; queries.len()];
            for (k, g) in groups.iter().enumerate() {
                for &q in g {
                    unit_of[q as usize] = k as u32;
                }
            }
            let units = groups
                .par_iter()
                .map(|g| {
                    let cands = crate::ao::group_candidates(scene, bvh, queries, g, a, opts);
                    let (t, s) = side(queries, g);
                    PlanUnit { light: 0, points: g.len() as u32, cost: unit_cost(g.len(), cands), key: SplitMix64::from_parts(&[t as u64, s]).next_u64(), splittable: g.len() > 1 }
                })
                .collect();
            Plan { units, unit_of }
        }
    }
}
