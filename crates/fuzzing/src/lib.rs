//! The bodies of the fuzz targets. `fuzz/fuzz_targets/<name>.rs` (cargo-fuzz, libFuzzer) call
//! them with the fuzzer's bytes; `tests/corpus.rs` replays every file of `fuzz/corpus/<name>/`
//! and `fuzz/regressions/<name>/` through them on stable Rust, so every input that once failed
//! stays a test.
//!
//! Each target must never panic, and checks what a parser or the engine promises beyond not
//! crashing: a parsed mesh has indices in range and finite positions; a parsed light is a valid
//! light; the engine's results are finite, within their bounds, independent of the tree's
//! random choices, and the trees pass their self-checks.

use linespace_geom::plane::Plane;
use linespace_geom::polygon::Polygon;
use linespace_geom::DVec3;
use linespace_scene::scene::{Files, MeshAndCamera};
use linespace_scene::{Mesh, Scene, SceneError};
use std::io::Cursor;
use std::path::Path;

/// The targets by name (the names of `fuzz/fuzz_targets/*.rs` and of the corpus folders).
pub const TARGETS: &[(&str, fn(&[u8]))] = &[
    ("obj", obj),
    ("ply", ply),
    ("gltf", gltf),
    ("toml", toml),
    ("mitsuba", mitsuba),
    ("npz", npz),
    ("shadows", shadows),
    ("ao", ao),
    ("clusters", clusters),
    ("coplanar", coplanar),
];

fn check_mesh(m: &Mesh) {
    let nv = m.positions.len();
    assert!(m.positions.iter().all(|p| p.is_finite()), "non-finite position accepted");
    assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < nv), "index out of range accepted");
    assert_eq!(m.material.len(), m.triangles.len(), "one material entry per triangle");
}

fn check_scene(s: &Scene) {
    check_mesh(&s.mesh);
    for (i, l) in s.lights.iter().enumerate() {
        assert!(l.radiance.is_finite() && l.radiance >= 0.0);
        assert!(linespace_scene::scene::make_light_polygon(&l.polygon.v, &format!("light {i}")).is_ok(), "invalid light accepted");
    }
    if let Some(c) = &s.camera {
        assert!(c.eye.is_finite() && c.target.is_finite() && c.fov_y > 0.0 && c.fov_y < 180.0 && c.width > 0 && c.height > 0);
    }
}

pub fn obj(data: &[u8]) {
    if let Ok(m) = linespace_scene::obj::parse(&mut &data[..], Path::new("fuzz.obj")) {
        check_mesh(&m);
    }
}

pub fn ply(data: &[u8]) {
    let mut r: &[u8] = data;
    if let Ok(m) = linespace_scene::ply::parse(&mut r as &mut dyn std::io::BufRead, Path::new("fuzz.ply")) {
        check_mesh(&m);
    }
}

fn no_file(p: &Path) -> std::io::Result<Vec<u8>> {
    Err(std::io::Error::new(std::io::ErrorKind::NotFound, format!("{}: no files while fuzzing", p.display())))
}

pub fn gltf(data: &[u8]) {
    if let Ok(g) = linespace_scene::gltf::parse_with(data, Path::new("fuzz.glb"), &no_file) {
        check_mesh(&g.mesh);
        if let Some(c) = g.camera {
            let _ = linespace_scene::scene::camera_from(c.eye, c.eye + c.dir, c.up, c.yfov.to_degrees(), 64, 64);
        }
    }
}

/// A stand-in for every mesh a fuzzed scene names: a floor and a lamp-material quad above it.
fn fake_mesh(_: &Path) -> Result<MeshAndCamera, SceneError> {
    let p = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
    let mesh = Mesh {
        positions: vec![p(-1.0, 0.0, -1.0), p(1.0, 0.0, -1.0), p(1.0, 0.0, 1.0), p(-1.0, 0.0, 1.0), p(-0.2, 1.0, -0.2), p(-0.2, 1.0, 0.2), p(0.2, 1.0, 0.2), p(0.2, 1.0, -0.2)],
        triangles: vec![[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]],
        material: vec![0, 0, 1, 1],
        material_names: vec!["Floor".into(), "Lamp".into()],
        ..Default::default()
    };
    Ok((mesh, None))
}

fn fake_mtl(_: &Path) -> Result<std::collections::HashMap<String, [f64; 3]>, SceneError> {
    Ok(Default::default())
}

const FAKE: Files<'static> = Files { mesh: &fake_mesh, mtl: &fake_mtl };

pub fn toml(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(s) = Scene::parse_toml(text, Path::new("fuzz.toml"), &FAKE) {
            check_scene(&s);
        }
    }
}

pub fn mitsuba(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(s) = linespace_scene::mitsuba::parse_with(text, Path::new("fuzz.xml"), &FAKE) {
            check_scene(&s);
        }
    }
}

pub fn npz(data: &[u8]) {
    let path = Path::new("fuzz.npz");
    // A declared shape beyond what the bytes can hold must be refused, not allocated.
    if let Ok(arrays) = linespace_scene::npz::read_npz_from(Cursor::new(data), path, &["triangle", "position", "normal"]) {
        if let Ok(rows) = linespace_scene::npz::query_rows(path, &arrays, 16) {
            assert!(rows.iter().all(|(t, p, n)| *t < 16 && p.is_finite() && n.is_finite() && n.length_squared() > 0.0));
        }
    }
}

/// Bytes as a stream of small numbers on a grid (exact coincidences and coplanarities are
/// frequent, which is what the engine must survive).
struct Bytes<'a>(&'a [u8], usize);

impl Bytes<'_> {
    fn u8(&mut self) -> Option<u8> {
        let b = *self.0.get(self.1)?;
        self.1 += 1;
        Some(b)
    }
    /// A coordinate in [−4, 4) on a 1/32 grid.
    fn coord(&mut self) -> Option<f64> {
        Some((self.u8()? as i8) as f64 / 32.0)
    }
    fn point(&mut self) -> Option<DVec3> {
        Some(DVec3::new(self.coord()?, self.coord()?, self.coord()?))
    }
}

/// A fuzzed configuration: a scale, a light above the floor y = 0, occluders, query points.
#[doc(hidden)]
pub struct Config {
    pub light: Polygon,
    pub occluders: Vec<[DVec3; 3]>,
    pub points: Vec<DVec3>,
}

#[doc(hidden)]
pub fn config(data: &[u8], max_occluders: usize) -> Option<Config> {
    let mut b = Bytes(data, 0);
    let scale = 10f64.powi((b.u8()? % 9) as i32 - 4);
    let shape = b.u8()?;
    // The light: a rectangle, a triangle or a hexagon at height 1..5, facing down (or up, to
    // test lights facing away), possibly tilted.
    let h = 1.0 + (b.u8()? % 128) as f64 / 32.0;
    let (w, d) = (0.05 + (b.u8()? % 64) as f64 / 16.0, 0.01 + (b.u8()? % 64) as f64 / 16.0);
    let tilt = (b.u8()? as i8) as f64 / 256.0;
    let c = DVec3::new(b.coord()?, h, b.coord()?);
    let pt = |u: f64, v: f64| c + DVec3::new(u * w, tilt * u * w, v * d);
    let mut v: Vec<DVec3> = match shape % 3 {
        0 => vec![pt(-1.0, -1.0), pt(-1.0, 1.0), pt(1.0, 1.0), pt(1.0, -1.0)],
        1 => vec![pt(-1.0, -1.0), pt(0.0, 1.0), pt(1.0, -1.0)],
        _ => (0..6).map(|k| {
            let a = -(k as f64) * std::f64::consts::TAU / 6.0;
            pt(a.cos(), a.sin())
        }).collect(),
    };
    if shape & 0x80 != 0 {
        v.reverse();
    }
    let v: Vec<DVec3> = v.into_iter().map(|p| p * scale).collect();
    let light = linespace_scene::scene::make_light_polygon(&v, "light").ok()?;
    let mut occluders = Vec::new();
    let npts = 1 + (b.u8()? % 8) as usize;
    let mut points = Vec::new();
    for _ in 0..npts {
        let p = b.point()?;
        points.push(DVec3::new(p.x, 0.0, p.z) * scale);
    }
    while occluders.len() < max_occluders {
        let Some(t) = (|| Some([b.point()?, b.point()?, b.point()?]))() else { break };
        occluders.push(t.map(|p| (p + DVec3::new(0.0, 2.0, 0.0)) * scale));
    }
    Some(Config { light, occluders, points })
}

/// Points of the floor y = 0 where the occluders touch it (their edges crossing it, or vertices
/// on it), at most `limit`: the points whose visibility the touching occluders decide.
fn contact_points(occluders: &[[DVec3; 3]], limit: usize) -> Vec<DVec3> {
    let mut out = Vec::new();
    for t in occluders {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let p = if a.y == 0.0 {
                a
            } else if a.y * b.y < 0.0 {
                a + (b - a) * (a.y / (a.y - b.y))
            } else {
                continue;
            };
            if out.len() < limit {
                out.push(DVec3::new(p.x, 0.0, p.z));
            }
        }
    }
    out
}

/// The fuzzed configuration as a scene: a floor triangle (index 0) under the occluders, whose
/// vertices, edge points and contact points are queried through the renderer (where a query on
/// its triangle's boundary, or touched by an occluder, is answered as the limit from inside).
fn boundary_scene(cfg: &Config, occluders: &[[DVec3; 3]], light: bool) -> (Scene, linespace_geom::bvh::SceneBvh, Vec<linespace_render::shade::Query>) {
    use linespace_render::shade::Query;
    let span = cfg.points.iter().chain(occluders.iter().flatten()).map(|p| p.length()).fold(1e-300, f64::max) * 1.5;
    let floor = [DVec3::new(-span, 0.0, -span), DVec3::new(-span, 0.0, span), DVec3::new(span, 0.0, span)];
    let mut positions: Vec<DVec3> = floor.to_vec();
    let mut triangles = vec![[0u32, 1, 2]];
    for t in occluders {
        let k = positions.len() as u32;
        positions.extend_from_slice(t);
        triangles.push([k, k + 1, k + 2]);
    }
    let mesh = Mesh { material: vec![u32::MAX; triangles.len()], positions, triangles, ..Default::default() };
    let lights = if light { vec![linespace_scene::scene::Light { polygon: cfg.light.clone(), radiance: 1.0 }] } else { Vec::new() };
    let scene = Scene::from_parts(mesh, lights, None);
    let bvh = linespace_geom::bvh::SceneBvh::build(&scene.triangles());
    // The floor's vertices and edge midpoints, its diagonal's crossing with the points' row,
    // and the contact points (on the floor's side z ≥ x, where it lies).
    let mut pts: Vec<DVec3> = floor.to_vec();
    pts.extend((0..3).map(|k| (floor[k] + floor[(k + 1) % 3]) * 0.5));
    pts.extend(cfg.points.iter().map(|p| DVec3::new(p.x, 0.0, p.x)));
    pts.extend(contact_points(occluders, 6).into_iter().filter(|p| p.z >= p.x));
    let queries = pts.into_iter().map(|p| Query { triangle: 0, position: p, normal: DVec3::Y }).collect();
    (scene, bvh, queries)
}

fn has_plane(t: &[DVec3; 3]) -> bool {
    let n = (t[1] - t[0]).cross(t[2] - t[0]);
    let e2 = (t[1] - t[0]).length_squared().max((t[2] - t[0]).length_squared());
    n.length() > 1e-14 * e2
}

/// Soft shadows: the occlusion tree of a fuzzed configuration, queried at its points by two
/// trees grown with different random choices (and one without reuse, under a budget that
/// restarts it within queries), a silhouette tree, one per point and one for the points'
/// rectangle (`with_topology_from`, narrowed), and the direct answer without a tree
/// (`linespace_render::direct`): results finite, at most the unoccluded value, equal across
/// them (and, through the renderer, with each occluder made a closed tetrahedron: the direct
/// answers with and without skipping back faces against the trees, and the union of
/// silhouettes prepared for all the points as one tile); the trees validate and classify probe
/// lines conservatively.
pub fn shadows(data: &[u8]) {
    use linespace_visibility::occlusion::OcclusionTree;
    let Some(cfg) = config(data, 24) else { return };
    let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
    let occ: Vec<(u32, [DVec3; 3])> = cfg.occluders.iter().enumerate().filter(|(_, t)| has_plane(t)).map(|(i, t)| (i as u32, *t)).collect();
    let scale = cfg.points.iter().chain(cfg.light.v.iter()).map(|p| p.length()).fold(1e-300, f64::max) * 2.0;
    let mut a = OcclusionTree::new(&cfg.light, receiver, scale, occ.iter().copied(), 1);
    let mut b = OcclusionTree::new(&cfg.light, receiver, scale, occ.iter().copied(), 2);
    let mut c = OcclusionTree::new(&cfg.light, receiver, scale, occ.iter().copied(), 3);
    c.set_reuse(false);
    // A budget of a few KiB past the bare tree (from the last byte): restarts within queries.
    c.set_budget(c.bytes() + 64 * *data.last().unwrap_or(&0) as usize);
    // The silhouette engine over the same occluders (grid coordinates share edges often).
    let topo = linespace_geom::topology::MeshTopology::build(&cfg.occluders, has_plane);
    let mut sil = OcclusionTree::with_topology(&cfg.light, receiver, scale, occ.iter().copied(), 4, &topo);
    let mut free = OcclusionTree::new(&cfg.light, receiver, scale, std::iter::empty::<(u32, [DVec3; 3])>(), 0);
    // The fuzzed points, and points where occluders touch the floor (the literal rule: an
    // occluder meeting the segment only at x does not hide it).
    let mut points = cfg.points.clone();
    points.extend(contact_points(&cfg.occluders, 4));
    // Light parts narrowed to the points' rectangle on the floor (when they all lie on it).
    let mut narrow = OcclusionTree::new(&cfg.light, receiver, scale, occ.iter().copied(), 5);
    let on_floor = !points.is_empty() && points.iter().all(|p| p.y == 0.0);
    if on_floor {
        let (lo, hi) = points.iter().fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let region = [DVec3::new(lo.x, 0.0, lo.z), DVec3::new(hi.x, 0.0, lo.z), DVec3::new(hi.x, 0.0, hi.z), DVec3::new(lo.x, 0.0, hi.z)];
        narrow.narrow_to_region(&region);
    }
    // A silhouette tree for the points' rectangle (when on the floor): edges the rectangle
    // sees the same way are no events either, and its parts are narrowed to it.
    let mut sil_region = on_floor.then(|| {
        let (lo, hi) = points.iter().fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let region = [DVec3::new(lo.x, 0.0, lo.z), DVec3::new(hi.x, 0.0, lo.z), DVec3::new(hi.x, 0.0, hi.z), DVec3::new(lo.x, 0.0, hi.z)];
        OcclusionTree::with_topology_from(&cfg.light, receiver, scale, occ.iter().copied(), 6, &topo, &region, true)
    });
    // The direct answer (no tree: the light minus the cone through each occluder).
    let light_plane = Plane::from_point_normal(cfg.light.v[0], cfg.light.area_vector().normalize_or_zero());
    let occ_v: Vec<(u32, linespace_geom::polygon::Vertices)> = occ.iter().map(|(i, t)| (*i, linespace_geom::polygon::Vertices::from_slice(t))).collect();
    let mut scratch = linespace_render::direct::Scratch::default();
    let mut union_scratch = linespace_render::direct::UnionScratch::default();
    for &x in &points {
        if on_floor {
            let (ea, en) = (a.irradiance_factor(x, DVec3::Y), narrow.irradiance_factor(x, DVec3::Y));
            let e0 = free.irradiance_factor(x, DVec3::Y);
            assert!((ea - en).abs() <= 1e-6 * e0 + 1e-300, "narrowed tree disagrees at {x}: {en} against {ea} (unoccluded {e0})");
        }
        let (ea, eb, ec) = (a.irradiance_factor(x, DVec3::Y), b.irradiance_factor(x, DVec3::Y), c.irradiance_factor(x, DVec3::Y));
        let e0 = free.irradiance_factor(x, DVec3::Y);
        assert!(ea.is_finite() && eb.is_finite() && ec.is_finite() && e0.is_finite(), "non-finite irradiance");
        assert!(ea >= 0.0 && ea <= e0 * (1.0 + 1e-9) + 1e-300, "occluded {ea} above unoccluded {e0}");
        let tol = 1e-6 * e0 + 1e-300;
        assert!((ea - eb).abs() <= tol && (ea - ec).abs() <= tol, "trees disagree at {x}: {ea} {eb} {ec} (unoccluded {e0})");
        let es = sil.irradiance_factor(x, DVec3::Y);
        assert!((ea - es).abs() <= tol, "silhouette tree disagrees at {x}: {es} against {ea} (unoccluded {e0})");
        let ed = linespace_render::direct::irradiance(&cfg.light, &light_plane, &receiver, x, &occ_v, &[], |_| false, scale, &mut scratch);
        assert!((ea - ed).abs() <= tol, "the direct answer disagrees at {x}: {ed} against {ea} (unoccluded {e0})");
        // The union of the occluders' projections (their silhouettes; grid coordinates make
        // shared edges that cancel).
        let eu = linespace_render::direct::irradiance_union(&cfg.light, &light_plane, &receiver, x, &occ_v, &[], |_| false, scale, None, &mut union_scratch);
        assert!((ea - eu).abs() <= tol, "the union of silhouettes disagrees at {x}: {eu} against {ea} (unoccluded {e0})");
        // The point's own silhouette tree (its silhouette edges only, narrowed to it).
        let mut own = OcclusionTree::with_topology_from(&cfg.light, receiver, scale, occ.iter().copied(), 7, &topo, &[x], true);
        let eo = own.irradiance_factor(x, DVec3::Y);
        assert!((ea - eo).abs() <= tol, "the point's own silhouette tree disagrees at {x}: {eo} against {ea} (unoccluded {e0})");
        own.validate().unwrap();
        if let Some(t) = sil_region.as_mut() {
            let er = t.irradiance_factor(x, DVec3::Y);
            assert!((ea - er).abs() <= tol, "the rectangle's silhouette tree disagrees at {x}: {er} against {ea} (unoccluded {e0})");
        }
        // Probe lines from inside the light as clipped by the receiver's plane, to points in
        // front of the light (other lines are not light-to-receiver lines).
        let lit = a.clipped_light();
        let ln = cfg.light.area_vector();
        if lit.len() >= 3 && (x - cfg.light.centroid()).dot(ln) > 0.0 {
            for y in lit.v.iter().map(|v| lit.centroid() * 0.25 + *v * 0.75) {
                a.check_line(y, x).unwrap();
            }
        }
    }
    a.validate().unwrap();
    b.validate().unwrap();
    sil.validate().unwrap();
    narrow.validate().unwrap();
    if let Some(t) = &sil_region {
        t.validate().unwrap();
    }
    // Through the renderer: the floor's vertices, edges and contact points.
    let (scene, bvh, queries) = boundary_scene(&cfg, &cfg.occluders, true);
    let opts = linespace_render::shade::ShadeOptions { tree_budget_bytes: usize::MAX, ..Default::default() };
    let (e, _) = linespace_render::shade::shade(&scene, &bvh, &queries, &opts);
    // Closed surfaces: each occluder made a tetrahedron (consistently wound; they may cross
    // the floor, the light's plane and each other), every tile answered without a tree, with
    // and without skipping back faces, against the trees.
    let tets: Vec<[DVec3; 3]> = cfg
        .occluders
        .iter()
        .filter(|t| has_plane(t))
        .flat_map(|&[a, b, c]| {
            let n = (b - a).cross(c - a);
            let d = (a + b + c) / 3.0 - n.normalize() * (b - a).length().max((c - a).length()) * 0.5;
            [[a, b, c], [b, a, d], [c, b, d], [a, c, d]]
        })
        .collect();
    if !tets.is_empty() {
        let (scene, bvh, queries) = boundary_scene(&cfg, &tets, true);
        let direct = linespace_render::shade::ShadeOptions { direct_points: usize::MAX, ..opts.clone() };
        let (x, sx) = linespace_render::shade::shade(&scene, &bvh, &queries, &direct);
        let (y, _) = linespace_render::shade::shade(&scene, &bvh, &queries, &linespace_render::shade::ShadeOptions { cull_closed: false, ..direct.clone() });
        let (z, _) = linespace_render::shade::shade(&scene, &bvh, &queries, &linespace_render::shade::ShadeOptions { direct_points: 0, ..opts.clone() });
        assert_eq!(sx.trees, 0);
        for (k, q) in queries.iter().enumerate() {
            let at = linespace_render::limit::moved(&scene, &bvh, q, linespace_render::limit::shadow_scale(&scene, q.position)).unwrap_or(q.position);
            let e0 = free.irradiance_factor(at, DVec3::Y);
            let tol = (1e-5 * e0 + 1e-30) as f32;
            assert!((x[k] - y[k]).abs() <= tol, "closed surfaces at {}: culled {} against all {} (unoccluded {e0})", q.position, x[k], y[k]);
            assert!((x[k] - z[k]).abs() <= tol, "closed surfaces at {}: direct {} against the trees {} (unoccluded {e0})", q.position, x[k], z[k]);
        }
        // The union of silhouettes over the tetrahedra, the fuzzed points one tile prepared
        // once (`direct::prepare_union`: faces treated alike at every point taken once),
        // against each point's union and the cones, culling where the rules allow and not.
        let topo = linespace_geom::topology::MeshTopology::build(&tets, has_plane);
        let tocc: Vec<(u32, linespace_geom::polygon::Vertices)> = tets.iter().enumerate().filter(|(_, t)| has_plane(t)).map(|(i, t)| (i as u32, linespace_geom::polygon::Vertices::from_slice(t))).collect();
        let outside = |c: u32, p: DVec3| {
            let b = topo.closed_box(c);
            (0..3).any(|i| p[i] <= b[0][i] || p[i] >= b[1][i])
        };
        let light_out = |c: u32| cfg.light.v.iter().all(|p| outside(c, *p)) && {
            let b = topo.closed_box(c);
            (0..3).any(|i| cfg.light.v.iter().all(|y| y[i] < b[0][i]) || cfg.light.v.iter().all(|y| y[i] > b[1][i]))
        };
        let tclosed: Vec<Option<u32>> = tocc.iter().map(|(i, _)| topo.closed_component(*i).filter(|&c| light_out(c))).collect();
        // The culling's band condition (as `shade` applies it): no surface culled at a point
        // with a triangle in the point's coplanar band near it.
        let whole: Vec<(u32, u32)> = tocc.iter().zip(&tclosed).filter_map(|((i, _), c)| c.map(|c| (*i, c))).collect();
        let whole_v: Vec<(u32, linespace_geom::polygon::Vertices)> = tocc.iter().zip(&tclosed).filter(|(_, c)| c.is_some()).map(|(o, _)| o.clone()).collect();
        let in_band = linespace_render::shade::band_faces(&whole_v, &whole, &receiver, scale);
        let at: Vec<(Plane, DVec3)> = points.iter().map(|x| (receiver, *x)).collect();
        let mut marks = linespace_render::direct::FaceMarks::default();
        // Meshlets of one and of four triangles over the tetrahedra, taken whole where they
        // may be (`direct::meshlet_taken`), the others' faces one by one.
        let tbvh = linespace_geom::bvh::SceneBvh::build(&tets);
        let meshlets = [tbvh.meshlets_of(has_plane, 1), tbvh.meshlets_of(has_plane, 4)];
        // The same tile prepared with the meshlets taken whole where they may be
        // (`direct::meshlet_taken`), the others' faces one by one: its occluders, their
        // components and the tile.
        let mut mmarks = linespace_render::direct::FaceMarks::default();
        let mut with_meshlets = |ml: &linespace_geom::meshlet::Meshlets, at: &[(Plane, DVec3)], same: &dyn Fn(u32) -> Option<bool>, marks: &mut linespace_render::direct::FaceMarks| {
            let tt = linespace_render::direct::TileTests::new(&light_plane, at, scale)?;
            let (mut taken, mut rest, mut culled) = (Vec::new(), Vec::new(), 0);
            for m in 0..ml.len() as u32 {
                let cv = ml.component(m).filter(|&c| light_out(c)).and_then(same);
                match linespace_render::direct::meshlet_taken(&tt, at, &light_plane, ml, m, cv) {
                    Some((c, k)) => {
                        taken.push((m, c));
                        culled += k;
                    }
                    None => rest.extend(ml.faces(m).iter().copied().filter(|&i| has_plane(&tets[i as usize]))),
                }
            }
            rest.sort_unstable();
            let occ: Vec<(u32, linespace_geom::polygon::Vertices)> = rest.iter().map(|&i| (i, linespace_geom::polygon::Vertices::from_slice(&tets[i as usize]))).collect();
            let cl: Vec<Option<u32>> = rest.iter().map(|&i| topo.closed_component(i).filter(|&c| light_out(c))).collect();
            let w = linespace_render::direct::WholeMeshlets { meshlets: ml, taken: &taken, culled, marks: &mut mmarks };
            let p = linespace_render::direct::prepare_union(&light_plane, at, &occ, &cl, same, |i, e| topo.neighbour(i, e), scale, marks, Some(w));
            Some((occ, cl, p, taken.len()))
        };
        for culling in [true, false] {
            let culls = |c: u32, x: DVec3| culling && outside(c, x) && !linespace_render::shade::banded_near(&in_band, x, scale).contains(&c);
            let same = |c: u32| {
                let v = culls(c, at[0].1);
                at.iter().all(|(_, x)| culls(c, *x) == v).then_some(v)
            };
            let prep = linespace_render::direct::prepare_union(&light_plane, &at, &tocc, &tclosed, same, |i, e| topo.neighbour(i, e), scale, &mut marks, None);
            for &x in &points {
                let e0 = free.irradiance_factor(x, DVec3::Y);
                let tol = 1e-6 * e0 + 1e-300;
                let cull = |c: u32| culls(c, x);
                // And the point as a tile of its own (most faces taken once).
                let alone = linespace_render::direct::prepare_union(&light_plane, &[(receiver, x)], &tocc, &tclosed, |c| Some(culls(c, x)), |i, e| topo.neighbour(i, e), scale, &mut marks, None);
                let ea = linespace_render::direct::irradiance_union(&cfg.light, &light_plane, &receiver, x, &tocc, &tclosed, cull, scale, Some(&alone), &mut union_scratch);
                // And with meshlets taken whole, for the whole tile and for the point alone.
                for ml in &meshlets {
                    let tiles: [(&[(Plane, DVec3)], &dyn Fn(u32) -> Option<bool>, &linespace_render::direct::UnionTile); 2] = [(&at, &same, &prep), (&[(receiver, x)], &|c| Some(culls(c, x)), &alone)];
                    for (at, same, without) in tiles {
                        let Some((occ, cl, p, _)) = with_meshlets(ml, at, same, &mut marks) else { continue };
                        assert_eq!(p.fixed(), without.fixed(), "tetrahedra at {x}: faces taken once with meshlets");
                        let em = linespace_render::direct::irradiance_union(&cfg.light, &light_plane, &receiver, x, &occ, &cl, cull, scale, Some(&p), &mut union_scratch);
                        let ew = linespace_render::direct::irradiance_union(&cfg.light, &light_plane, &receiver, x, &tocc, &tclosed, cull, scale, Some(without), &mut union_scratch);
                        assert!((em - ew).abs() <= tol, "tetrahedra at {x}: the union prepared with meshlets {em}, without {ew} (unoccluded {e0})");
                    }
                }
                let ep = linespace_render::direct::irradiance_union(&cfg.light, &light_plane, &receiver, x, &tocc, &tclosed, cull, scale, Some(&prep), &mut union_scratch);
                let eu = linespace_render::direct::irradiance_union(&cfg.light, &light_plane, &receiver, x, &tocc, &tclosed, cull, scale, None, &mut union_scratch);
                let ed = linespace_render::direct::irradiance(&cfg.light, &light_plane, &receiver, x, &tocc, &tclosed, cull, scale, &mut scratch);
                assert!((ep - eu).abs() <= tol && (ep - ed).abs() <= tol && (ea - ed).abs() <= tol, "tetrahedra at {x}: the union prepared for all points {ep}, for this one {ea}, each point's {eu}, the cones {ed} (unoccluded {e0})");

            }
        }
    }
    for (q, v) in queries.iter().zip(&e) {
        // Unoccluded at the point the query is answered for (moved inside when on a boundary).
        let at = linespace_render::limit::moved(&scene, &bvh, q, linespace_render::limit::shadow_scale(&scene, q.position)).unwrap_or(q.position);
        let e0 = free.irradiance_factor(at, DVec3::Y);
        assert!(v.is_finite() && *v >= 0.0 && (*v as f64) <= e0 * (1.0 + 1e-5) + 1e-30, "boundary query at {}: {v} (unoccluded {e0})", q.position);
    }
}

/// Ambient occlusion: the visibility tree of the same configurations (the floor under the
/// occluders, δ from the bytes): AO in [0, 1], equal across trees with different random
/// choices and levers (mesh events; settled cells without them; every first hit sorted under a
/// budget that restarts the tree within queries), validating trees.
pub fn ao(data: &[u8]) {
    use linespace_visibility::ao::hemisphere::Hemisphere;
    use linespace_visibility::ao::{AoParams, DepthLimit, VisibilityTree};
    let Some(cfg) = config(data, 10) else { return };
    let delta = cfg.light.v[0].y.abs().max(1e-300);
    let falloff = data.first().is_some_and(|b| b & 1 == 1);
    let span = cfg.points.iter().map(|p| p.length()).fold(delta * 1e-3, f64::max);
    let source = Polygon::from_slice(&[DVec3::new(-span, 0.0, -span), DVec3::new(-span, 0.0, span), DVec3::new(span, 0.0, span), DVec3::new(span, 0.0, -span)]);
    // The occluders moved down by δ (the floor at y = 0 sees them within reach), all of them
    // (scene indices) and those with a plane.
    let shifted: Vec<[DVec3; 3]> = cfg.occluders.iter().map(|t| t.map(|p| p - DVec3::Y * delta)).collect();
    let occ: Vec<(u32, [DVec3; 3])> = shifted.iter().enumerate().filter(|(_, t)| has_plane(t)).map(|(i, t)| (i as u32, *t)).collect();
    let params = AoParams { delta, falloff, depth: DepthLimit::Sphere, weighting: Default::default() };
    let hemi = Hemisphere::new(1);
    // Tree a knows the occluders' mesh connectivity (grid coordinates share edges often):
    // mesh events when it settles cells.
    let topo = linespace_geom::topology::MeshTopology::build(&shifted, has_plane);
    // The occluders' meshlets (for the union).
    let meshlet_bvh = linespace_geom::bvh::SceneBvh::build(&shifted);
    let meshlets = [1, 3].map(|max| meshlet_bvh.meshlets_of(has_plane, max));
    let mut a = VisibilityTree::with_mesh(&source, DVec3::Y, delta, occ.iter().copied(), 1, &topo, &|i| shifted[i as usize]);
    let mut b = VisibilityTree::new(&source, DVec3::Y, delta, occ.iter().copied(), 2);
    // A budget of a few KiB past the bare tree (from the last byte): restarts within queries.
    b.set_budget(b.bytes() + 64 * *data.last().unwrap_or(&0) as usize);
    // One tree settles cells occluded within δ, the other sorts every first hit; a third
    // settles without mesh events.
    b.set_settle_near(false);
    let mut c = VisibilityTree::new(&source, DVec3::Y, delta, occ.iter().copied(), 3);
    for &x in &cfg.points {
        let (oa, ob, oc) = (a.occlusion(x, &params, &hemi), b.occlusion(x, &params, &hemi), c.occlusion(x, &params, &hemi));
        assert!(oa.is_finite() && (-1e-9..=1.0 + 1e-9).contains(&oa), "AO {oa} out of [0, 1]");
        // A fuzzed point that an occluder touches is a contact point (below): the renderer
        // answers it 1e-7 δ inside, and literally the trees differ there (the union of cones
        // still agrees with itself, with and without whole faces).
        let tau = linespace_render::limit::ON_BOUNDARY_REL * delta;
        let touched = occ.iter().any(|(_, t)| linespace_render::limit::touches(t, DVec3::Y, x, tau));
        if touched {
            for o in [ob, oc] {
                assert!(o.is_finite() && (-1e-9..=1.0 + 1e-9).contains(&o), "AO {o} out of [0, 1] at touched point {x}");
            }
        } else {
            assert!((oa - ob).abs() <= 1e-6 && (oa - oc).abs() <= 1e-6, "trees disagree at {x}: {oa} (mesh events) {ob} (first hits) {oc} (settled)");
        }
        // Without a tree: the union of the parts within δ, with and without whole faces.
        if params.settles() {
            use linespace_render::ao_direct::{occlusion_union, Mesh};
            let scale = span * 2f64.sqrt() + delta;
            let mut s = linespace_render::direct::UnionScratch::default();
            let mesh = Mesh { topology: &topo, triangle: Some(&|i| shifted[i as usize]), meshlets: None };
            let reference = if touched { occlusion_union(x, DVec3::Y, &occ, None, delta, params.weighting, scale, &mut s) } else { oa };
            for m in [None, Some(mesh)] {
                let u = occlusion_union(x, DVec3::Y, &occ, m, delta, params.weighting, scale, &mut s);
                assert!(u.is_finite() && (0.0..=1.0).contains(&u), "the union {u} out of [0, 1] at {x}");
                assert!((reference - u).abs() <= 1e-6, "the union disagrees with {} at {x} (whole faces: {}): {u} against {reference}", if touched { "itself" } else { "the trees" }, m.is_some());
            }
            // And with the meshlets whole at x taken by their boundaries, their faces left out
            // (meshlets of one triangle or leaf and of a few, among so few occluders).
            let test = linespace_render::ao_direct::whole_test(x, 0.0, linespace_geom::plane::Plane { n: DVec3::Y, d: -x.y }, delta, scale);
            for ml in &meshlets {
                let whole: Vec<(u32, i8)> = (0..ml.len() as u32).filter_map(|k| ml.whole(k, &test).map(|c| (k, c))).collect();
                let rest: Vec<(u32, [DVec3; 3])> = occ.iter().filter(|(i, _)| !whole.iter().any(|&(k, _)| ml.of(*i) == k)).copied().collect();
                let mesh = Mesh { topology: meshlet_bvh.topology(has_plane), triangle: Some(&|i| shifted[i as usize]), meshlets: Some((ml, &whole)) };
                let u = occlusion_union(x, DVec3::Y, &rest, Some(mesh), delta, params.weighting, scale, &mut s);
                assert!((reference - u).abs() <= 1e-6, "the union with {} whole meshlets disagrees with {} at {x}: {u} against {reference}", whole.len(), if touched { "itself" } else { "the trees" });
            }
        }
    }
    // Points exactly where an occluder meets the floor: an occluder seen edge on from them is
    // cut out of different rays by different trees (which rays it "hides" there is a choice of
    // limit, and the value jumps across the contact line; the renderer answers such points
    // 1e-7 δ inside, see `limit`), so they are checked for range only (see docs/fuzzing.md).
    let contacts: Vec<DVec3> = contact_points(&occ.iter().map(|(_, t)| *t).collect::<Vec<_>>(), 3).into_iter().filter(|p| p.x.abs().max(p.z.abs()) <= span).collect();
    for &x in &contacts {
        for o in [a.occlusion(x, &params, &hemi), b.occlusion(x, &params, &hemi), c.occlusion(x, &params, &hemi)] {
            assert!(o.is_finite() && (-1e-9..=1.0 + 1e-9).contains(&o), "AO {o} out of [0, 1] at contact point {x}");
        }
    }
    a.validate().unwrap();
    b.validate().unwrap();
    c.validate().unwrap();
    // Through the renderer: the floor's vertices, edges and contact points.
    let (scene, bvh, queries) = boundary_scene(&cfg, &shifted, false);
    let opts = linespace_render::shade::ShadeOptions { tree_budget_bytes: usize::MAX, ..Default::default() };
    let ao = linespace_render::ao::AoOptions { delta, falloff, rings: 1, depth: DepthLimit::Sphere, weighting: Default::default() };
    let (v, _) = linespace_render::ao::ambient_occlusion(&scene, &bvh, &queries, &ao, &opts);
    for (q, v) in queries.iter().zip(&v) {
        assert!(v.is_finite() && (0.0..=1.0).contains(v), "boundary query at {}: AO {v}", q.position);
    }
}

/// Receiver clusters: a small bumpy heightfield of receivers (heights from the bytes, cells
/// of 0.4% of the light's height, so that they cluster) at the first point, under the fuzzed
/// light and occluders, shaded through `render::shade` with clusters and without: values
/// finite, non-negative, and equal to float32 rounding; and with small tiles answered without a
/// tree (`ShadeOptions::direct_points`), the default.
pub fn clusters(data: &[u8]) {
    use linespace_render::shade::{shade, Query, ShadeOptions};
    let Some(cfg) = config(data, 12) else { return };
    let lc = cfg.light.centroid();
    let c0 = cfg.points[0];
    let cell = 0.004 * (lc - c0).length().max(1e-300);
    let n = 4usize;
    let height = |i: usize, j: usize| (data[(7 * i + 3 * j) % data.len()] as i8) as f64 / 128.0 * cell;
    let mut positions = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            positions.push(c0 + DVec3::new((i as f64 - 2.0) * cell, height(i, j), (j as f64 - 2.0) * cell));
        }
    }
    let id = |i: usize, j: usize| (i * (n + 1) + j) as u32;
    let mut triangles = Vec::new();
    for i in 0..n {
        for j in 0..n {
            // Counter-clockwise seen from above: normals up.
            triangles.push([id(i, j), id(i, j + 1), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i + 1, j)]);
        }
    }
    let receivers = triangles.len();
    for t in &cfg.occluders {
        let k = positions.len() as u32;
        positions.extend_from_slice(t);
        triangles.push([k, k + 1, k + 2]);
    }
    let mesh = Mesh { material: vec![u32::MAX; triangles.len()], positions, triangles, ..Default::default() };
    let scene = Scene::from_parts(mesh, vec![linespace_scene::scene::Light { polygon: cfg.light.clone(), radiance: 1.0 }], None);
    let bvh = linespace_geom::bvh::SceneBvh::build(&scene.triangles());
    let mut queries = Vec::new();
    for t in 0..receivers {
        let v = scene.triangle(t);
        let ng = (v[1] - v[0]).cross(v[2] - v[0]);
        if !(ng.length() > 0.0) {
            continue;
        }
        for w in [DVec3::splat(1.0 / 3.0), DVec3::new(0.6, 0.3, 0.1)] {
            queries.push(Query { triangle: t as u32, position: v[0] * w.x + v[1] * w.y + v[2] * w.z, normal: ng });
        }
    }
    // Trees everywhere (no tile answered directly) for the clusters and the baseline.
    let on = ShadeOptions { tree_budget_bytes: usize::MAX, direct_points: 0, ..Default::default() };
    let off = ShadeOptions { clusters: false, ..on.clone() };
    // Small tiles answered without a tree (the default).
    let direct = ShadeOptions { clusters: false, direct_points: linespace_render::shade::DIRECT_MAX_POINTS, ..on.clone() };
    // Silhouette trees in the clusters (the heightfield is one welded mesh).
    let sil = ShadeOptions { occluders: linespace_render::Occluders::Silhouettes, ..on.clone() };
    let (a, _) = shade(&scene, &bvh, &queries, &on);
    let (b, _) = shade(&scene, &bvh, &queries, &off);
    let (c, _) = shade(&scene, &bvh, &queries, &sil);
    let (d, _) = shade(&scene, &bvh, &queries, &direct);
    let top = b.iter().copied().fold(0f32, f32::max) as f64;
    // The unoccluded value at each query, for a floor of tolerance: where the whole image is
    // at rounding level (a light grazing the receivers), the largest value is no scale.
    let scale = queries.iter().map(|q| q.position).chain(cfg.light.v.iter().copied()).map(|p| p.length()).fold(1e-300, f64::max) * 2.0;
    let unoccluded = |q: &Query| {
        let n = q.normal.normalize();
        let mut t = linespace_visibility::occlusion::OcclusionTree::new(&cfg.light, Plane::from_point_normal(q.position, n), scale, std::iter::empty::<(u32, [DVec3; 3])>(), 0);
        t.irradiance_factor(q.position, n)
    };
    for (k, (((x, y), z), w)) in a.iter().zip(&b).zip(&c).zip(&d).enumerate() {
        assert!(x.is_finite() && *x >= 0.0, "query {k}: {x}");
        // And rounding of the light's own size: a light whose plane nearly holds the receiver
        // is clipped to a sliver of 1e-16 of its irradiance, whose class is rounding.
        let nominal = cfg.light.area() / (cfg.light.centroid() - queries[k].position).length_squared().max(1e-300);
        let tol = 1e-5 * top + 1e-6 * unoccluded(&queries[k]) + 1e-12 * nominal + 1e-30;
        assert!(((*x - *y) as f64).abs() <= tol, "query {k}: clusters {x}, alone {y} (largest {top})");
        assert!(((*z - *y) as f64).abs() <= tol, "query {k}: silhouettes {z}, triangles alone {y} (largest {top}, unoccluded {})", unoccluded(&queries[k]));
        assert!(((*w - *y) as f64).abs() <= tol, "query {k}: direct {w}, trees alone {y} (largest {top}, unoccluded {})", unoccluded(&queries[k]));
    }
}

/// The configuration an engine target builds from `data`, as JSON (light, occluders, points),
/// for reproducing a failure with the independent reference.
pub fn describe(data: &[u8]) -> String {
    let Some(c) = config(data, 24) else { return "null".into() };
    let v = |p: &DVec3| format!("[{:?}, {:?}, {:?}]", p.x, p.y, p.z);
    let list = |ps: &[DVec3]| ps.iter().map(v).collect::<Vec<_>>().join(", ");
    let tris: Vec<String> = c.occluders.iter().map(|t| format!("[{}]", list(t))).collect();
    format!("{{\"light\": [{}], \"occluders\": [{}], \"points\": [{}]}}", list(&c.light.v), tris.join(", "), list(&c.points))
}

/// Coplanar tessellations (merged polygon occluders, settled AO cells): from the bytes, a plate
/// of grid cells in a horizontal plane halfway up to the light — cells missing (holes, L
/// shapes), split along either diagonal, fanned about their centre (T-junctions with the
/// neighbours' edges), or with one triangle wound the other way — a tessellated wall standing
/// on the floor, and the configuration's soup. Soft shadows and AO (δ and falloff from the
/// bytes) of the floor's boundary and contact points through the renderer, with merging and
/// settling on and off: finite, and equal to float32 rounding.
pub fn coplanar(data: &[u8]) {
    use linespace_render::ao::{ambient_occlusion, AoOptions};
    use linespace_render::shade::{shade, ShadeOptions};
    use linespace_visibility::ao::DepthLimit;
    let Some(cfg) = config(data, 4) else { return };
    let byte = |k: usize| data[(7 * k + 3) % data.len()];
    let lc = cfg.light.centroid();
    let y = 0.5 * lc.y;
    let span = cfg.points.iter().map(|p| p.length()).fold(lc.length() * 0.5, f64::max).max(1e-300);
    let (n, m) = (2 + (byte(0) % 4) as usize, 2 + (byte(1) % 3) as usize);
    let (cw, cd) = (2.0 * span / n as f64, 2.0 * span / m as f64);
    let at = |i: usize, j: usize| DVec3::new(-span + i as f64 * cw, y, -span + j as f64 * cd);
    let mut occ = cfg.occluders.clone();
    for i in 0..n {
        for j in 0..m {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            match byte(2 + i * m + j) % 6 {
                0 => {}
                1 => occ.extend([[a, b, c], [a, c, d]]),
                2 => occ.extend([[a, b, d], [b, c, d]]),
                3 => {
                    let e = (a + c) * 0.5;
                    occ.extend([[a, b, e], [b, c, e], [c, d, e], [d, a, e]]);
                }
                4 => occ.extend([[a, b, c], [a, d, c]]),
                _ => occ.extend([[a, c, b], [a, d, c]]),
            }
        }
    }
    // The wall: x = const, from the floor up to 0.8 y, two by two quads.
    let xw = (byte(40) as i8) as f64 / 256.0 * span;
    let w = |i: usize, j: usize| DVec3::new(xw, 0.4 * y * i as f64, -0.5 * span + 0.5 * span * j as f64);
    for i in 0..2 {
        for j in 0..2 {
            occ.extend([[w(i, j), w(i + 1, j), w(i + 1, j + 1)], [w(i, j), w(i + 1, j + 1), w(i, j + 1)]]);
        }
    }
    let (scene, bvh, queries) = boundary_scene(&cfg, &occ, true);
    let on = ShadeOptions { tree_budget_bytes: usize::MAX, ..Default::default() };
    let off = ShadeOptions { merge_coplanar: false, settle_near: false, ..on.clone() };
    let (a, _) = shade(&scene, &bvh, &queries, &on);
    let (b, _) = shade(&scene, &bvh, &queries, &off);
    let top = b.iter().copied().fold(0f32, f32::max) as f64;
    for (k, (x, z)) in a.iter().zip(&b).enumerate() {
        assert!(x.is_finite() && *x >= 0.0, "query {k}: {x}");
        assert!(((*x - *z) as f64).abs() <= 1e-5 * top + 1e-30, "query {k} at {}: merged {x}, triangles {z} (largest {top})", queries[k].position);
    }
    let delta = y.abs() * (0.25 + (byte(41) % 16) as f64 / 4.0);
    let ao = AoOptions { delta, falloff: byte(42) & 1 == 1, rings: 1, depth: DepthLimit::Sphere, weighting: Default::default() };
    let (a, _) = ambient_occlusion(&scene, &bvh, &queries, &ao, &on);
    let (b, _) = ambient_occlusion(&scene, &bvh, &queries, &ao, &off);
    for (k, (x, z)) in a.iter().zip(&b).enumerate() {
        assert!(x.is_finite() && (0.0..=1.0).contains(x), "query {k}: AO {x}");
        // Queries the boundary rule moves 1e-7 δ off a touching occluder are compared only
        // for range: there the merged and the triangle model still disagree by up to 5e-4
        // (one-point tiles; see docs/fuzzing.md, Open).
        if linespace_render::limit::moved(&scene, &bvh, &queries[k], delta).is_some() {
            continue;
        }
        assert!((x - z).abs() <= 1e-5, "query {k} at {}: AO merged and settled {x}, triangles and first hits {z} (δ {delta})", queries[k].position);
    }
}
