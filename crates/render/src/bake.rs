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
//! - **Per texel** (`texel_queries`): a lightmap of `width × height` texels in given per-corner
//!   UVs (origin at the image's top-left, `u` right, `v` down). A texel whose centre
//!   `((x + ½)/W, (y + ½)/H)` lies in a triangle's UV image (edges included) takes the value at
//!   the corresponding point of the triangle (barycentric interpolation of its corners; a
//!   centre on a UV edge is answered as the limit from the triangle's interior); a texel in
//!   several triangles' images (a shared edge, or overlapping charts) takes their mean. Then
//!   `pad` fills the texels just outside the charts from their filled neighbours, so that
//!   bilinear filtering and mipmaps near a chart border read no unbaked texels (seams).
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

/// The queries that bake `per` vertex or face of the scene's mesh; with `receivers` (a flag
/// per triangle), only the faces flagged and the vertices of those faces (from those faces
/// only) are baked, the rest is 0 (the whole scene still occludes).
pub fn bake_queries(scene: &Scene, per: Per, receivers: Option<&[bool]>) -> BakeQueries {
    let mesh = &scene.mesh;
    let nt = mesh.triangles.len();
    let receives = |t: usize| receivers.is_none_or(|r| r.get(t).copied().unwrap_or(false));
    let mut queries = Vec::new();
    let mut feeds = Vec::new();
    match per {
        Per::Face => {
            let mut wanted = 0;
            for t in 0..nt {
                if !receives(t) {
                    continue;
                }
                wanted += 1;
                let tri = scene.triangle(t);
                if !has_plane(&tri) {
                    continue;
                }
                let c = (tri[0] + tri[1] + tri[2]) / 3.0;
                queries.push(Query { triangle: t as u32, position: c, normal: tri_normal(&tri) });
                feeds.push((t as u32, 1.0));
            }
            let missing = wanted - queries.len();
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
            let mut wanted = vec![false; groups];
            for (t, idx) in mesh.triangles.iter().enumerate() {
                if !receives(t) {
                    continue;
                }
                for &i in idx {
                    wanted[group_of[i as usize] as usize] = true;
                }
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
            // Vertices of the baked faces (all, without `receivers`, so that vertices in no
            // face count too) that no face of non-zero area feeds.
            let missing_groups: Vec<bool> = fed.iter().zip(&wanted).map(|(f, w)| !f && (*w || receivers.is_none())).collect();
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
    receivers: Option<&[bool]>,
    ao: Option<&crate::ao::AoOptions>,
    complement: bool,
    opts: &crate::shade::ShadeOptions,
) -> (Vec<f32>, crate::stats::ShadeStats, BakeQueries) {
    let bq = bake_queries(scene, per, receivers);
    let (baked, stats) = run_queries(scene, bvh, &bq, ao, complement, opts);
    (baked, stats, bq)
}

/// The largest lightmap side accepted (texels).
pub const MAX_LIGHTMAP_SIDE: u32 = 16384;

/// What a lightmap bake covered (the `lightmap` block of `--stats` and `Scene.stats`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Lightmap {
    pub width: u32,
    pub height: u32,
    pub padding: u32,
    /// Texels whose centre lies in some triangle's UV image.
    pub texels_baked: usize,
    /// Those and the texels filled by the padding.
    pub texels_padded_or_baked: usize,
    /// Baked triangles of non-zero area without UVs (none given, or NaN).
    pub triangles_without_uv: usize,
    /// Baked triangles whose UV image has zero area or covers no texel centre (smaller than a
    /// texel): their values come from the padding of their neighbours.
    pub triangles_without_texel: usize,
    /// Total UV area of the triangles (over the unit square): above 1, the charts overlap.
    pub uv_area: f64,
}

/// The queries of a `width × height` lightmap over the triangles' corner UVs (`uv[t]`, origin
/// top-left; triangles of zero area, or without finite UVs, get no texels); with `receivers`,
/// only the flagged triangles' texels (the whole scene still occludes). The record's texel
/// counts are filled by `finish_lightmap`.
pub fn texel_queries(scene: &Scene, uv: &[[[f32; 2]; 3]], receivers: Option<&[bool]>, width: u32, height: u32) -> (BakeQueries, Lightmap) {
    let (w, h) = (width as usize, height as usize);
    let mut queries = Vec::new();
    let mut feeds = Vec::new();
    let mut lm = Lightmap { width, height, ..Default::default() };
    for t in 0..scene.triangle_count() {
        let tri = scene.triangle(t);
        if !has_plane(&tri) || receivers.is_some_and(|r| !r.get(t).copied().unwrap_or(false)) {
            continue;
        }
        let Some(c) = uv.get(t).filter(|c| c.iter().flatten().all(|x| x.is_finite())) else {
            lm.triangles_without_uv += 1;
            continue;
        };
        // Corners in texel units.
        let p = c.map(|q| [q[0] as f64 * w as f64, q[1] as f64 * h as f64]);
        let area2 = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
        lm.uv_area += area2.abs() / 2.0 / (w * h) as f64;
        if !(area2.abs() > 0.0) {
            lm.triangles_without_texel += 1;
            continue;
        }
        let lo = |k: usize| p.iter().map(|q| q[k]).fold(f64::INFINITY, f64::min);
        let hi = |k: usize| p.iter().map(|q| q[k]).fold(f64::NEG_INFINITY, f64::max);
        let x0 = (lo(0) - 0.5).ceil().max(0.0) as usize;
        let y0 = (lo(1) - 0.5).ceil().max(0.0) as usize;
        let x1 = ((hi(0) - 0.5).floor()).min(w as f64 - 1.0);
        let y1 = ((hi(1) - 0.5).floor()).min(h as f64 - 1.0);
        let n = tri_normal(&tri);
        let before = queries.len();
        if x1 >= 0.0 && y1 >= 0.0 {
            for y in y0..=y1 as usize {
                for x in x0..=x1 as usize {
                    let q = [x as f64 + 0.5, y as f64 + 0.5];
                    // Barycentric coordinates of the texel centre (edges included).
                    let edge = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]) * (q[1] - a[1]) - (q[0] - a[0]) * (b[1] - a[1]);
                    let l = [edge(p[1], p[2]) / area2, edge(p[2], p[0]) / area2, edge(p[0], p[1]) / area2];
                    if l.iter().any(|&v| v < 0.0) {
                        continue;
                    }
                    let position = tri[0] * l[0] + tri[1] * l[1] + tri[2] * l[2];
                    queries.push(Query { triangle: t as u32, position, normal: n });
                    feeds.push(((y * w + x) as u32, 1.0));
                }
            }
        }
        if queries.len() == before {
            lm.triangles_without_texel += 1;
        }
    }
    let groups = w * h;
    let missing = lm.triangles_without_uv + lm.triangles_without_texel;
    (BakeQueries { queries, feeds, group_of: (0..groups as u32).collect(), groups, missing }, lm)
}

/// A lightmap's values (`gather`ed from `bq`) padded by `padding` rounds past the chart
/// borders, and its record's texel counts.
pub fn finish_lightmap(image: &mut [f32], bq: &BakeQueries, lm: &mut Lightmap, padding: u32) {
    let mut covered = bq.covered();
    lm.texels_baked = covered.iter().filter(|&&c| c).count();
    pad(image, &mut covered, lm.width, lm.height, padding);
    lm.padding = padding;
    lm.texels_padded_or_baked = covered.iter().filter(|&&c| c).count();
}

impl BakeQueries {
    /// Per target: whether any query feeds it (the texels inside a chart).
    pub fn covered(&self) -> Vec<bool> {
        let mut fed = vec![false; self.groups];
        for &(g, w) in &self.feeds {
            if w > 0.0 {
                fed[g as usize] = true;
            }
        }
        self.group_of.iter().map(|&g| fed[g as usize]).collect()
    }
}

/// Padding past the chart borders: `texels` rounds of filling every empty texel that has filled
/// 8-neighbours with their mean (the "extend" margin of texture bakers). `covered` is updated.
pub fn pad(image: &mut [f32], covered: &mut [bool], width: u32, height: u32, texels: u32) {
    let (w, h) = (width as usize, height as usize);
    for _ in 0..texels {
        let mut fill = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if covered[y * w + x] {
                    continue;
                }
                let (mut sum, mut n) = (0f64, 0u32);
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                        if (dx, dy) != (0, 0) && (0..w as i64).contains(&xx) && (0..h as i64).contains(&yy) {
                            let k = yy as usize * w + xx as usize;
                            if covered[k] {
                                sum += image[k] as f64;
                                n += 1;
                            }
                        }
                    }
                }
                if n > 0 {
                    fill.push((y * w + x, (sum / n as f64) as f32));
                }
            }
        }
        if fill.is_empty() {
            break;
        }
        for (k, v) in fill {
            image[k] = v;
            covered[k] = true;
        }
    }
}

/// Run a bake's queries: ambient occlusion with `ao` (its complement when asked), else soft
/// shadows (Σ radiance × irradiance over the lights); the values per target.
pub fn run_queries(
    scene: &Scene,
    bvh: &linespace_geom::bvh::SceneBvh,
    bq: &BakeQueries,
    ao: Option<&crate::ao::AoOptions>,
    complement: bool,
    opts: &crate::shade::ShadeOptions,
) -> (Vec<f32>, crate::stats::ShadeStats) {
    let (values, stats) = match ao {
        Some(a) => crate::ao::ambient_occlusion(scene, bvh, &bq.queries, a, opts),
        None => crate::shade::shade(scene, bvh, &bq.queries, opts),
    };
    let entries = if ao.is_some() { 1 } else { scene.lights.len() };
    (bq.gather(&per_query_values(&values, entries, complement)), stats)
}

/// Bake a `width × height` lightmap in `uv` (of the `receivers`' triangles, or all) with
/// `padding` texels past the chart borders: the image (row-major, top row first; 0 where
/// nothing was baked), the run's statistics and the lightmap's record.
#[allow(clippy::too_many_arguments)]
pub fn bake_texels(
    scene: &Scene,
    bvh: &linespace_geom::bvh::SceneBvh,
    uv: &[[[f32; 2]; 3]],
    receivers: Option<&[bool]>,
    (width, height): (u32, u32),
    padding: u32,
    ao: Option<&crate::ao::AoOptions>,
    complement: bool,
    opts: &crate::shade::ShadeOptions,
) -> (Vec<f32>, crate::stats::ShadeStats, Lightmap) {
    let (bq, mut lm) = texel_queries(scene, uv, receivers, width, height);
    let (mut image, stats) = run_queries(scene, bvh, &bq, ao, complement, opts);
    finish_lightmap(&mut image, &bq, &mut lm, padding);
    (image, stats, lm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use linespace_scene::Mesh;

    fn quad_scene() -> Scene {
        let positions = vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        let mesh = Mesh { positions, triangles: vec![[0, 1, 2], [0, 2, 3]], material: vec![u32::MAX; 2], ..Default::default() };
        Scene::from_parts(mesh, Vec::new(), None)
    }

    #[test]
    fn texel_centres_inside_their_triangles() {
        let sc = quad_scene();
        // The quad's UVs over the left half of a 4 x 2 image.
        let uv = vec![[[0.0, 0.0], [0.5, 0.0], [0.5, 1.0]], [[0.0, 0.0], [0.5, 1.0], [0.0, 1.0]]];
        let (bq, lm) = texel_queries(&sc, &uv, None, 4, 2);
        let cov = bq.covered();
        assert_eq!(cov, vec![true, true, false, false, true, true, false, false]);
        // Texel (0, 1) has its centre (0.125, 0.75) in UV: triangle 1, at (0.25, 0.75, 0).
        let (k, _) = bq.feeds.iter().enumerate().find(|(_, f)| f.0 == 4).unwrap();
        assert!((bq.queries[k].position - DVec3::new(0.25, 0.75, 0.0)).length() < 1e-12);
        assert_eq!(bq.queries[k].triangle, 1);
        assert!((lm.uv_area - 0.5).abs() < 1e-12 && lm.triangles_without_uv == 0 && lm.triangles_without_texel == 0);
        // NaN UVs: no texels, counted.
        let (_, lm) = texel_queries(&sc, &[uv[0], linespace_scene::mesh::NO_UV], None, 4, 2);
        assert_eq!(lm.triangles_without_uv, 1);
        // Receivers: only triangle 0's texels, the other not counted as without UVs.
        let (bq, lm) = texel_queries(&sc, &[uv[0], linespace_scene::mesh::NO_UV], Some(&[true, false]), 4, 2);
        assert!(bq.queries.iter().all(|q| q.triangle == 0) && lm.triangles_without_uv == 0);
        // The record's texel counts.
        let (bq, mut lm) = texel_queries(&sc, &uv, None, 4, 2);
        let mut image = vec![1.0; 8];
        finish_lightmap(&mut image, &bq, &mut lm, 1);
        assert_eq!((lm.texels_baked, lm.texels_padded_or_baked, lm.padding), (4, 6, 1));
    }

    #[test]
    fn padding_extends_the_border_and_stops() {
        let (w, h) = (5u32, 1u32);
        let mut img = vec![0.0, 0.0, 2.0, 0.0, 0.0];
        let mut cov = vec![false, false, true, false, false];
        pad(&mut img, &mut cov, w, h, 1);
        assert_eq!(img, vec![0.0, 2.0, 2.0, 2.0, 0.0]);
        assert_eq!(cov, vec![false, true, true, true, false]);
        pad(&mut img, &mut cov, w, h, 5);
        assert!(cov.iter().all(|&c| c) && img.iter().all(|&v| v == 2.0));
    }
}
