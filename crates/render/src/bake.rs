//! Baking: exact values on a mesh's vertices or faces (`linespace bake`, `Scene.bake`).
//!
//! - **Per face**: the value at the triangle's centroid, on the side of its geometric normal
//!   (the winding's side, `(v1 − v0) × (v2 − v0)`).
//! - **Per vertex**: for each face around the vertex, the limit of the value at the vertex
//!   from that face's interior (the boundary rule of `limit`: the query is answered just
//!   inside the face, towards its centroid, on the side of its geometric normal), averaged
//!   with the face's interior angle at the vertex as weight (the angle-weighted average of
//!   Thürmer and Wüthrich, which does not depend on how the faces around the vertex are
//!   tessellated). Vertices at the same position are one vertex (meshes duplicate them per
//!   normal, UV or material), so a seam gets one value on both sides.
//!
//! Zero-area triangles have no side and get no value of their own: a face of zero area takes
//! 0, and a vertex in no triangle of non-zero area (only such triangles, or none) takes 0 (both
//! counted in `BakeQueries::missing`).

use crate::shade::{has_plane, tri_normal, Query};
use linespace_geom::DVec3;
use linespace_scene::Scene;
use std::collections::HashMap;

/// Where values are baked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Per {
    Vertex,
    Face,
}

/// The queries of a bake and how they combine into the targets (vertices or faces).
pub struct BakeQueries {
    pub queries: Vec<Query>,
    /// Per query: the target group it feeds and its weight.
    pub feeds: Vec<(u32, f64)>,
    /// Per target (vertex index or face index): its group.
    pub group_of: Vec<u32>,
    pub groups: usize,
    /// Targets without any query (zero-area faces, vertices only such faces touch): 0.
    pub missing: usize,
}

/// The queries that bake `per` vertex or face of the scene's mesh.
pub fn bake_queries(scene: &Scene, per: Per) -> BakeQueries {
    let mesh = &scene.mesh;
    let nt = mesh.triangles.len();
    let mut queries = Vec::new();
    let mut feeds = Vec::new();
    match per {
        Per::Face => {
            for t in 0..nt {
                let tri = scene.triangle(t);
                if !has_plane(&tri) {
                    continue;
                }
                let c = (tri[0] + tri[1] + tri[2]) / 3.0;
                queries.push(Query { triangle: t as u32, position: c, normal: tri_normal(&tri) });
                feeds.push((t as u32, 1.0));
            }
            let missing = nt - queries.len();
            BakeQueries { queries, feeds, group_of: (0..nt as u32).collect(), groups: nt, missing }
        }
        Per::Vertex => {
            // Vertices welded by position (exact bits; -0.0 and 0.0 are one).
            let mut by_pos: HashMap<[u64; 3], u32> = HashMap::new();
            let group_of: Vec<u32> = mesh
                .positions
                .iter()
                .map(|p| {
                    let key = (*p + DVec3::ZERO).to_array().map(f64::to_bits);
                    let n = by_pos.len() as u32;
                    *by_pos.entry(key).or_insert(n)
                })
                .collect();
            let groups = by_pos.len();
            let mut fed = vec![false; groups];
            for (t, idx) in mesh.triangles.iter().enumerate() {
                let tri = scene.triangle(t);
                if !has_plane(&tri) {
                    continue;
                }
                let n = tri_normal(&tri);
                for i in 0..3 {
                    let (a, b) = (tri[(i + 1) % 3] - tri[i], tri[(i + 2) % 3] - tri[i]);
                    let angle = a.angle_between(b);
                    if !(angle > 0.0) {
                        continue;
                    }
                    let g = group_of[idx[i] as usize];
                    queries.push(Query { triangle: t as u32, position: tri[i], normal: n });
                    feeds.push((g, angle));
                    fed[g as usize] = true;
                }
            }
            let missing_groups: Vec<bool> = fed.iter().map(|f| !f).collect();
            let missing = group_of.iter().filter(|&&g| missing_groups[g as usize]).count();
            BakeQueries { queries, feeds, group_of, groups, missing }
        }
    }
}

impl BakeQueries {
    /// The baked value of every target from the value of every query (weighted means).
    pub fn gather(&self, values: &[f64]) -> Vec<f32> {
        let mut sum = vec![0f64; self.groups];
        let mut weight = vec![0f64; self.groups];
        for (&(g, w), v) in self.feeds.iter().zip(values) {
            sum[g as usize] += w * v;
            weight[g as usize] += w;
        }
        self.group_of.iter().map(|&g| if weight[g as usize] > 0.0 { (sum[g as usize] / weight[g as usize]) as f32 } else { 0.0 }).collect()
    }
}

/// Per query, from a run's output (`entries` per query: the lights, or 1 for ambient
/// occlusion): Σ over the entries, or 1 − that with `complement` (accessibility).
pub fn per_query_values(values: &[f32], entries: usize, complement: bool) -> Vec<f64> {
    values
        .chunks(entries.max(1))
        .map(|r| {
            let v = r.iter().map(|&x| x as f64).sum::<f64>();
            if complement { 1.0 - v } else { v }
        })
        .collect()
}

/// Bake here: ambient occlusion with `ao` (its complement when asked), else soft shadows (Σ
/// radiance × irradiance over the lights). Returns the values per target, the run's
/// statistics and the bake's queries.
pub fn bake(
    scene: &Scene,
    bvh: &linespace_geom::bvh::SceneBvh,
    per: Per,
    ao: Option<&crate::ao::AoOptions>,
    complement: bool,
    opts: &crate::shade::ShadeOptions,
) -> (Vec<f32>, crate::stats::ShadeStats, BakeQueries) {
    let bq = bake_queries(scene, per);
    let (values, stats) = match ao {
        Some(a) => crate::ao::ambient_occlusion(scene, bvh, &bq.queries, a, opts),
        None => crate::shade::shade(scene, bvh, &bq.queries, opts),
    };
    let entries = if ao.is_some() { 1 } else { scene.lights.len() };
    let baked = bq.gather(&per_query_values(&values, entries, complement));
    (baked, stats, bq)
}
