//! Python bindings: a thin layer over the Rust crates (no logic of its own beyond checking
//! arguments and converting arrays). Work runs with the GIL released on a thread pool of the
//! size asked; the calling thread polls for signals so that Ctrl-C stops a long call (the
//! engine skips its remaining trees and the call raises `KeyboardInterrupt`).

use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::ao::AoOptions;
use linespace_render::camera::CameraFrame;
use linespace_render::{DepthLimit, Method, Progress, Query, ShadeOptions, ShadeStats};
use linespace_scene::{Light, Mesh, Scene};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

pyo3::create_exception!(
    _linespace,
    SceneError,
    PyValueError,
    "A scene or mesh file could not be read: the message names the file and the line or element."
);

fn scene_err(e: linespace_scene::SceneError) -> PyErr {
    match &e {
        linespace_scene::SceneError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(e.to_string()),
        linespace_scene::SceneError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => SceneError::new_err(e.to_string()),
    }
}

fn value_err(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// `numpy.asarray(obj, dtype)`, as a contiguous array.
fn asarray<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, dtype: &str, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = py.import("numpy")?;
    np.getattr("ascontiguousarray")?
        .call1((obj, dtype))
        .map_err(|e| value_err(format!("{name}: cannot be read as an array of {dtype}: {}", e.value(py))))
}

/// A float array of shape (N, 3) (a single (3,) row is read as N = 1), every value finite.
fn points(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<DVec3>> {
    let a = asarray(py, obj, "float64", name)?;
    let a = a.cast_into::<numpy::PyArrayDyn<f64>>().map_err(|_| value_err(format!("{name}: not a float64 array")))?;
    let shape = a.shape().to_vec();
    let n = match shape.as_slice() {
        [3] => 1,
        [n, 3] => *n,
        _ => return Err(value_err(format!("{name} must have shape (N, 3), got {shape:?}"))),
    };
    let ro = a.readonly();
    let data = ro.as_slice().map_err(|e| value_err(format!("{name}: {e}")))?;
    let out: Vec<DVec3> = (0..n).map(|i| DVec3::new(data[3 * i], data[3 * i + 1], data[3 * i + 2])).collect();
    if let Some(i) = out.iter().position(|p| !p.is_finite()) {
        return Err(value_err(format!("{name}: row {i} is not finite")));
    }
    Ok(out)
}

/// [`points`] that are positions: within ±`MAX_COORDINATE` too (the error names the row).
fn positions(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<DVec3>> {
    let out = points(py, obj, name)?;
    if let Some(e) = out.iter().enumerate().find_map(|(i, p)| linespace_scene::mesh::coordinate_out_of_range(*p, &format!("{name}: row {i}"))) {
        return Err(value_err(e));
    }
    Ok(out)
}

/// An integer array (any integer dtype; a scalar is one element), flattened to the given shape.
fn integers(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str, cols: Option<usize>) -> PyResult<(Vec<i64>, Vec<usize>)> {
    let np = py.import("numpy")?;
    let a = np.getattr("asarray")?.call1((obj,)).map_err(|e| value_err(format!("{name}: not an array: {}", e.value(py))))?;
    let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
    let size: usize = a.getattr("size")?.extract()?;
    if kind != "i" && kind != "u" && size > 0 {
        let dt = a.getattr("dtype")?.str()?.to_string();
        return Err(value_err(format!("{name} must hold integers, got dtype {dt}")));
    }
    let a = np.getattr("ascontiguousarray")?.call1((a, "int64"))?;
    let a = a.cast_into::<numpy::PyArrayDyn<i64>>().map_err(|_| value_err(format!("{name}: not an int64 array")))?;
    let shape = a.shape().to_vec();
    let ok = match cols {
        None => shape.len() <= 1,
        Some(c) => shape.len() == 2 && shape[1] == c,
    };
    if !ok {
        let want = cols.map(|c| format!("(N, {c})")).unwrap_or_else(|| "(N,)".into());
        return Err(value_err(format!("{name} must have shape {want}, got {shape:?}")));
    }
    let ro = a.readonly();
    let data = ro.as_slice().map_err(|e| value_err(format!("{name}: {e}")))?.to_vec();
    Ok((data, shape))
}

/// Query rows: triangle indices (N,), positions and normals (N, 3); errors name the row.
fn queries(py: Python<'_>, scene: &Scene, triangle: &Bound<'_, PyAny>, position: &Bound<'_, PyAny>, normal: &Bound<'_, PyAny>) -> PyResult<Vec<Query>> {
    let (tri, _) = integers(py, triangle, "triangle", None)?;
    let pos = positions(py, position, "position")?;
    let nrm = points(py, normal, "normal")?;
    if pos.len() != tri.len() || nrm.len() != tri.len() {
        return Err(value_err(format!(
            "triangle, position and normal must have the same number of rows, got {}, {} and {}",
            tri.len(),
            pos.len(),
            nrm.len()
        )));
    }
    let nt = scene.triangle_count();
    (0..tri.len())
        .map(|i| {
            let t = tri[i];
            if !(t >= 0 && (t as usize) < nt) {
                return Err(value_err(format!("row {i}: triangle {t} is out of range (the scene has {nt} triangles)")));
            }
            if nrm[i].length_squared() == 0.0 {
                return Err(value_err(format!("row {i}: normal is zero")));
            }
            Ok(Query { triangle: t as u32, position: pos[i], normal: nrm[i] })
        })
        .collect()
}

/// Run `work` with the GIL released on the calling thread; a panic becomes a `RuntimeError`.
fn guarded<T: Send>(py: Python<'_>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(work))).map_err(|_| internal())
}

fn internal() -> PyErr {
    PyRuntimeError::new_err("linespace: internal error (a bug; please report it with the input)")
}

/// Run `work` with the GIL released on a pool of `threads` workers (None: all cores), polling
/// for Ctrl-C; a panic becomes a `RuntimeError`.
fn run<T: Send>(py: Python<'_>, threads: Option<usize>, progress: &Arc<Progress>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    if threads == Some(0) {
        return Err(value_err("threads must be at least 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("could not start the worker threads: {e}")))?;
    let (result, interrupted) = py.detach(|| {
        std::thread::scope(|s| {
            let handle = s.spawn(|| pool.install(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(work))));
            let mut interrupted = None;
            while !handle.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if interrupted.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        progress.cancel.store(true, Ordering::Relaxed);
                        interrupted = Some(e);
                    }
                }
            }
            (handle.join(), interrupted)
        })
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    match result {
        Ok(Ok(v)) => Ok(v),
        _ => Err(internal()),
    }
}

fn method(name: &str, samples: Option<u32>, ao: bool) -> PyResult<Method> {
    match (name, samples) {
        ("exact", None) => Ok(Method::Exact),
        ("aov", None) if ao => Ok(Method::Aov),
        ("stochastic", s) => match s.unwrap_or(256) {
            0 => Err(value_err("samples must be at least 1")),
            s => Ok(Method::Stochastic { samples: s }),
        },
        ("exact" | "aov", Some(_)) => Err(value_err("samples is only for method=\"stochastic\"")),
        (m, _) => Err(value_err(format!(
            "method must be {}, got \"{m}\"",
            if ao { "\"exact\", \"stochastic\" or \"aov\"" } else { "\"exact\" or \"stochastic\"" }
        ))),
    }
}

/// Engine options shared by every call.
struct Engine {
    method: Method,
    reuse: bool,
    seed: u64,
    backface_culling: bool,
    tree_budget_mb: Option<f64>,
    occluders: linespace_render::Occluders,
    /// Only these work units of the run's plan (`Scene.plan`).
    units: Option<Arc<Vec<u32>>>,
    /// The scene's warm tree cache and the frame, when asked.
    warm: Option<linespace_render::warm::Warm>,
    /// Soft shadows: tiles of at most this many points answered without a tree (0: none), and
    /// whether such points skip back faces of closed surfaces (`ShadeOptions`).
    direct_points: usize,
    cull_closed: bool,
}

/// The occluder model of soft shadows: "triangles" (the thesis), "silhouettes" or "auto".
fn occluder_model(name: &str) -> PyResult<linespace_render::Occluders> {
    match name {
        "triangles" => Ok(linespace_render::Occluders::Triangles),
        "silhouettes" => Ok(linespace_render::Occluders::Silhouettes),
        "auto" => Ok(linespace_render::Occluders::Auto),
        o => Err(value_err(format!("occluders must be \"triangles\", \"silhouettes\" or \"auto\", got \"{o}\""))),
    }
}

impl Engine {
    fn options(&self, progress: &Arc<Progress>) -> ShadeOptions {
        ShadeOptions {
            method: self.method,
            reuse: self.reuse,
            backface_culling: self.backface_culling,
            seed: self.seed,
            tree_budget_bytes: self.tree_budget_mb.map(|m| (m * 1048576.0) as usize).unwrap_or_else(linespace_render::shade::default_tree_budget),
            progress: Some(progress.clone()),
            trace_largest_tree: false,
            clusters: true,
            occluders: self.occluders,
            units: self.units.clone(),
            pieces: None,
            warm: self.warm.clone(),
            merge_coplanar: true,
            settle_near: true,
            mesh_events: true,
            meshlets: true,
            clip_to_shaft: false,
            lazy_location: true,
            narrow_parts: true,
            direct_points: self.direct_points,
            cull_closed: self.cull_closed,
        }
    }
}

/// A tree budget in MiB: finite and not negative (0: a restart after every query).
fn budget(mb: Option<f64>) -> PyResult<Option<f64>> {
    match mb {
        Some(m) if !(m >= 0.0 && m.is_finite()) => Err(value_err(format!("tree_budget_mb must be 0 or more, got {m}"))),
        m => Ok(m),
    }
}

/// `units=`: indices into the run's plan, sorted and deduplicated.
fn unit_list(py: Python<'_>, units: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Arc<Vec<u32>>>> {
    let Some(u) = units else { return Ok(None) };
    let (v, _) = integers(py, u, "units", None)?;
    let mut out = Vec::with_capacity(v.len());
    for (i, k) in v.into_iter().enumerate() {
        if !(0..=u32::MAX as i64).contains(&k) {
            return Err(value_err(format!("units[{i}] = {k} is not a unit index")));
        }
        out.push(k as u32);
    }
    out.sort_unstable();
    out.dedup();
    Ok(Some(Arc::new(out)))
}

/// A camera dict (`eye`, `target`, optional `up`, `fov_y`) over the scene's camera.
fn camera_override(py: Python<'_>, base: Option<&linespace_scene::Camera>, cam: &Bound<'_, PyAny>) -> PyResult<linespace_scene::Camera> {
    let d = cam.cast::<PyDict>().map_err(|_| value_err("camera must be a dict with eye and target (optional up, fov_y)"))?;
    for k in d.keys() {
        let k: String = k.extract()?;
        if !["eye", "target", "up", "fov_y"].contains(&k.as_str()) {
            return Err(value_err(format!("camera: unknown key \"{k}\" (eye, target, up, fov_y)")));
        }
    }
    let get = |k: &str| -> PyResult<Option<DVec3>> {
        match d.get_item(k)? {
            Some(v) => {
                let p = points(py, &v, &format!("camera {k}"))?;
                if p.len() != 1 {
                    return Err(value_err(format!("camera {k} must be 3 numbers")));
                }
                Ok(Some(p[0]))
            }
            None => Ok(None),
        }
    };
    let eye = get("eye")?.ok_or_else(|| value_err("camera needs eye"))?;
    let target = get("target")?.ok_or_else(|| value_err("camera needs target"))?;
    let up = get("up")?.or(base.map(|c| c.up)).unwrap_or(DVec3::Y);
    let fov: Option<f64> = d.get_item("fov_y")?.map(|v| v.extract()).transpose()?;
    let fov = fov.or(base.map(|c| c.fov_y)).unwrap_or(60.0);
    let (w, h) = base.map_or((640, 480), |c| (c.width, c.height));
    linespace_scene::scene::camera_from(eye, target, up, fov, w, h).map_err(|m| value_err(m.replace("[camera] ", "camera: ")))
}

/// AO settings: the arguments over the scene's `ao` settings.
fn ao_options(scene: &Scene, delta: Option<f64>, falloff: Option<bool>, hemisphere: Option<i64>, depth_limit: Option<&str>, weighting: Option<&str>) -> PyResult<AoOptions> {
    let weighting = match weighting.unwrap_or("cosine") {
        "cosine" => linespace_render::ao::Weighting::Cosine,
        "uniform" => linespace_render::ao::Weighting::Uniform,
        w => return Err(value_err(format!("weighting must be \"cosine\" or \"uniform\", got \"{w}\""))),
    };
    let base = scene.ao.clone();
    let delta = delta
        .or(base.as_ref().map(|a| a.delta))
        .ok_or_else(|| value_err("ambient occlusion needs delta (the scene has no ao settings)"))?;
    let rings = hemisphere.or(base.as_ref().map(|a| a.hemisphere as i64));
    let depth = depth_limit.map(str::to_string).or(base.as_ref().map(|a| if a.polygon_depth { "polygon".into() } else { "sphere".into() }));
    let falloff = falloff.or(base.as_ref().map(|a| a.falloff)).unwrap_or(false);
    // delta = inf: no distance limit (twice the scene's bounding-box diagonal: the same values).
    let delta = scene.ao_delta(delta, falloff).map_err(value_err)?;
    let a = linespace_scene::scene::make_ao(delta, falloff, rings, depth.as_deref()).map_err(|m| value_err(m.replace("[ao] ", "")))?;
    Ok(AoOptions {
        delta: a.delta,
        falloff: a.falloff,
        rings: a.hemisphere,
        depth: if a.polygon_depth { DepthLimit::Polygon } else { DepthLimit::Sphere },
        weighting,
    })
}

/// A scene ready to shade: triangles, lights, optional camera and AO settings, and its BVH.
///
/// Load one with `Scene.load(path)` or build one with `Scene.from_arrays(...)`.
#[pyclass(module = "linespace", name = "Scene", frozen)]
struct PyScene {
    scene: Arc<Scene>,
    bvh: Arc<SceneBvh>,
    stats: Mutex<Option<String>>,
    /// The warm tree cache (created by the first call with `warm=True`) and its last frame.
    warm: Mutex<(Option<Arc<linespace_render::warm::TreeCache>>, u64)>,
    /// The last run prepared by `shade_part` (boundary moves, work units), by a hash of its
    /// queries and options: the parts of one frame sent to a worker prepare it once.
    prepared: Mutex<Option<(u64, Arc<linespace_render::shade::Prepared>)>>,
}

impl PyScene {
    fn new(py: Python<'_>, scene: Scene) -> PyResult<PyScene> {
        for w in &scene.warnings {
            py.import("warnings")?.call_method1("warn", (w.as_str(),))?;
        }
        let scene = Arc::new(scene);
        let s2 = scene.clone();
        let bvh = guarded(py, move || SceneBvh::build_with_topology(&s2.triangles(), linespace_render::shade::has_plane))?;
        Ok(PyScene { scene, bvh: Arc::new(bvh), stats: Mutex::new(None), warm: Mutex::new((None, 0)), prepared: Mutex::new(None) })
    }

    fn record(&self, stats: &ShadeStats, extra: serde_json::Value) {
        let mut v = serde_json::to_value(stats).unwrap_or(serde_json::Value::Null);
        if let (Some(o), Some(e)) = (v.as_object_mut(), extra.as_object()) {
            o.extend(e.clone());
        }
        if let Ok(mut s) = self.stats.lock() {
            *s = Some(v.to_string());
        }
    }

    /// The scene restricted to one light (a cheap copy for `light=`).
    fn one_light(&self, light: Option<i64>) -> PyResult<Arc<Scene>> {
        let nl = self.scene.lights.len();
        match light {
            None => Ok(self.scene.clone()),
            Some(l) if l >= 0 && (l as usize) < nl => {
                let mut s = (*self.scene).clone();
                s.lights = vec![self.scene.lights[l as usize].clone()];
                Ok(Arc::new(s))
            }
            Some(l) => Err(value_err(format!("light {l} is out of range (the scene has {nl} lights)"))),
        }
    }

    /// The warm cache use of a call: `warm=True` takes the scene's cache (made on first use)
    /// at `frame` (default: the last frame + 1).
    fn warm_use(&self, warm: bool, frame: Option<u64>) -> PyResult<Option<linespace_render::warm::Warm>> {
        if !warm {
            if frame.is_some() {
                return Err(value_err("frame is for warm=True"));
            }
            return Ok(None);
        }
        let mut w = self.warm.lock().map_err(|_| PyRuntimeError::new_err("warm lock poisoned"))?;
        let frame = frame.unwrap_or(w.1 + 1);
        w.1 = w.1.max(frame);
        let cache = w
            .0
            .get_or_insert_with(|| Arc::new(linespace_render::warm::TreeCache::new(linespace_render::warm::DEFAULT_KEEP_FRAMES, linespace_render::warm::default_warm_budget())))
            .clone();
        Ok(Some(linespace_render::warm::Warm { cache, frame }))
    }

    /// `mode` ("shadows" or "ao") and its AO settings: None for soft shadows (which need a
    /// light and take no AO setting).
    #[allow(clippy::too_many_arguments)]
    fn mode_options(&self, mode: &str, delta: Option<f64>, falloff: Option<bool>, hemisphere: Option<i64>, depth_limit: Option<&str>, weighting: Option<&str>) -> PyResult<Option<AoOptions>> {
        match mode {
            "shadows" => {
                if delta.is_some() || falloff.is_some() || hemisphere.is_some() || depth_limit.is_some() || weighting.is_some() {
                    return Err(value_err("delta, falloff, hemisphere, depth_limit and weighting are for mode=\"ao\""));
                }
                self.need_lights()?;
                Ok(None)
            }
            "ao" => Ok(Some(ao_options(&self.scene, delta, falloff, hemisphere, depth_limit, weighting)?)),
            m => Err(value_err(format!("mode must be \"shadows\" or \"ao\", got \"{m}\""))),
        }
    }

    fn need_lights(&self) -> PyResult<()> {
        if self.scene.lights.is_empty() {
            return Err(value_err("the scene has no light: soft shadows need one (ambient occlusion needs none)"));
        }
        Ok(())
    }

    /// The frame of the scene's camera, or of `camera` over it.
    fn frame_for(&self, py: Python<'_>, camera: Option<&Bound<'_, PyAny>>, width: Option<u32>, height: Option<u32>) -> PyResult<CameraFrame> {
        let cam = match camera {
            Some(c) => camera_override(py, self.scene.camera.as_ref(), c)?,
            None => self.scene.camera.clone().ok_or_else(|| value_err("the scene has no camera (pass camera=)"))?,
        };
        let (w, h) = (width.unwrap_or(cam.width), height.unwrap_or(cam.height));
        if w == 0 || h == 0 {
            return Err(value_err("width and height must be positive"));
        }
        Ok(CameraFrame::new(&cam, w, h))
    }
}

fn vec3_list(py: Python<'_>, v: DVec3) -> PyResult<Bound<'_, PyList>> {
    PyList::new(py, v.to_array())
}

fn rows<'py>(py: Python<'py>, v: &[DVec3]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = v.iter().flat_map(|p| p.to_array()).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([v.len(), 3])?.into_any())
}

#[pymethods]
impl PyScene {
    /// Load a scene file: TOML (`.toml`), Mitsuba 3 XML (`.xml`), or a bare mesh (`.obj`,
    /// `.obj.gz`, `.ply`, `.ply.gz`, `.gltf`, `.glb`; no lights). Warnings on skipped content
    /// are issued as `UserWarning`s.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyScene> {
        let scene = guarded(py, || Scene::load(&path))?.map_err(scene_err)?;
        PyScene::new(py, scene)
    }

    /// Build a scene from arrays: `vertices` (V, 3) float, `faces` (F, 3) integer indices into
    /// them; `lights` a list of `{"vertices": (k, 3), "radiance": float}` dicts (or bare (k, 3)
    /// arrays, radiance 1); `camera` a dict with `eye`, `target`, and optionally `up` ((0, 1,
    /// 0)), `fov_y` (vertical, degrees, 45), `width` (640), `height` (480); `ao` a dict with
    /// `delta` and optionally `falloff`, `hemisphere`, `depth_limit`.
    #[staticmethod]
    #[pyo3(signature = (vertices, faces, lights=None, camera=None, ao=None))]
    fn from_arrays(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
        lights: Option<&Bound<'_, PyAny>>,
        camera: Option<&Bound<'_, PyDict>>,
        ao: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyScene> {
        let positions = points(py, vertices, "vertices")?;
        let (f, shape) = integers(py, faces, "faces", Some(3))?;
        let nv = positions.len() as i64;
        if shape[0] == 0 {
            return Err(value_err("faces is empty: the scene has no triangles"));
        }
        if let Some(k) = f.iter().position(|&i| i < 0 || i >= nv) {
            return Err(value_err(format!("faces: row {}: index {} is out of range (there are {nv} vertices)", k / 3, f[k])));
        }
        let triangles: Vec<[u32; 3]> = f.chunks_exact(3).map(|c| [c[0] as u32, c[1] as u32, c[2] as u32]).collect();
        let material = vec![u32::MAX; triangles.len()];
        let mesh = Mesh { positions, triangles, material, ..Default::default() };
        if let Some(m) = mesh.out_of_range(|k| format!("vertices: row {k}")) {
            return Err(value_err(m));
        }
        let mut ls = Vec::new();
        if let Some(lights) = lights {
            for (i, item) in lights.try_iter()?.enumerate() {
                let item = item?;
                let what = format!("light {i}");
                let (verts, radiance) = match item.cast::<PyDict>() {
                    Ok(d) => {
                        for k in d.keys() {
                            let k: String = k.extract()?;
                            if k != "vertices" && k != "radiance" {
                                return Err(value_err(format!("{what}: unknown key \"{k}\" (vertices, radiance)")));
                            }
                        }
                        let v = d.get_item("vertices")?.ok_or_else(|| value_err(format!("{what}: needs \"vertices\"")))?;
                        let r: f64 = match d.get_item("radiance")? {
                            Some(r) => r.extract().map_err(|_| value_err(format!("{what}: radiance must be a number")))?,
                            None => 1.0,
                        };
                        (points(py, &v, &format!("{what} vertices"))?, r)
                    }
                    Err(_) => (points(py, &item, &format!("{what} vertices"))?, 1.0),
                };
                let polygon = linespace_scene::scene::make_light_polygon(&verts, &what).map_err(value_err)?;
                let radiance = linespace_scene::scene::make_radiance(radiance, &what).map_err(value_err)?;
                ls.push(Light { polygon, radiance });
            }
        }
        let cam = match camera {
            None => None,
            Some(d) => {
                let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> { d.get_item(k) };
                for k in d.keys() {
                    let k: String = k.extract()?;
                    if !["eye", "target", "up", "fov_y", "width", "height"].contains(&k.as_str()) {
                        return Err(value_err(format!("camera: unknown key \"{k}\" (eye, target, up, fov_y, width, height)")));
                    }
                }
                let v3 = |o: Option<Bound<'_, PyAny>>, k: &str, def: Option<DVec3>| -> PyResult<DVec3> {
                    match o {
                        Some(o) => {
                            let p = points(py, &o, &format!("camera {k}"))?;
                            if p.len() != 1 {
                                return Err(value_err(format!("camera {k} must be 3 numbers")));
                            }
                            Ok(p[0])
                        }
                        None => def.ok_or_else(|| value_err(format!("camera: needs \"{k}\""))),
                    }
                };
                let eye = v3(get("eye")?, "eye", None)?;
                let target = v3(get("target")?, "target", None)?;
                let up = v3(get("up")?, "up", Some(DVec3::Y))?;
                let fov: f64 = get("fov_y")?.map(|v| v.extract()).transpose().map_err(|_| value_err("camera fov_y must be a number"))?.unwrap_or(45.0);
                let width: u32 = get("width")?.map(|v| v.extract()).transpose().map_err(|_| value_err("camera width must be a positive integer"))?.unwrap_or(640);
                let height: u32 = get("height")?.map(|v| v.extract()).transpose().map_err(|_| value_err("camera height must be a positive integer"))?.unwrap_or(480);
                Some(linespace_scene::scene::camera_from(eye, target, up, fov, width, height).map_err(|m| value_err(m.replace("[camera] ", "camera: ")))?)
            }
        };
        let ao_settings = match ao {
            None => None,
            Some(d) => {
                for k in d.keys() {
                    let k: String = k.extract()?;
                    if !["delta", "falloff", "hemisphere", "depth_limit"].contains(&k.as_str()) {
                        return Err(value_err(format!("ao: unknown key \"{k}\" (delta, falloff, hemisphere, depth_limit)")));
                    }
                }
                let delta: f64 = d.get_item("delta")?.ok_or_else(|| value_err("ao: needs \"delta\""))?.extract().map_err(|_| value_err("ao delta must be a number"))?;
                let falloff: bool = d.get_item("falloff")?.map(|v| v.extract()).transpose()?.unwrap_or(false);
                let hemi: Option<i64> = d.get_item("hemisphere")?.map(|v| v.extract()).transpose()?;
                let depth: Option<String> = d.get_item("depth_limit")?.map(|v| v.extract()).transpose()?;
                Some(linespace_scene::scene::make_ao(delta, falloff, hemi, depth.as_deref()).map_err(|m| value_err(m.replace("[ao] ", "ao: ")))?)
            }
        };
        let mut scene = Scene::from_parts(mesh, ls, cam);
        scene.ao = ao_settings;
        PyScene::new(py, scene)
    }

    /// Irradiance at query points from each light: `triangle` (N,) integer indices, `position`
    /// and `normal` (N, 3) (the normal picks the triangle's side). Returns float32 (N, L),
    /// radiance × irradiance (W/m² for radiance in W/(m² sr)); L = 1 with `light=`.
    /// `method` is "exact" or "stochastic" (`samples` shadow rays per point and light, 256).
    /// A point on its triangle's boundary or touched by an occluder gets the limit from the
    /// triangle's interior (towards its centroid).
    ///
    /// `units` (indices into `Scene.plan(...)["units"]`): shade only those work units; the
    /// other entries are 0 and the units' entries are those of the whole call, bit for bit.
    /// `warm=True` keeps the trees of whole receivers in the scene's cache for the next call
    /// (`frame`, default the last + 1; see `Scene.warm_stats`): the values agree with a cold
    /// call to rounding.
    /// `direct_points` (default 8): tiles of at most this many points are answered without a
    /// tree (the light minus the cone through each candidate, exact to rounding), and so are
    /// the rest of a tile's points once its tree costs far more per point; 0: every tile grows
    /// a tree and keeps it, as in the thesis; `cull_closed=False` makes such points subtract every
    /// candidate (else back faces of closed surfaces they lie outside of are skipped). The
    /// same two arguments in `render`, `plan`, `shade_part` and `bake` (soft shadows).
    #[pyo3(signature = (triangle, position, normal, *, light=None, method="exact", samples=None, reuse=true, seed=0, threads=None, backface_culling=false, tree_budget_mb=None, occluders="auto", units=None, warm=false, frame=None, direct_points=None, cull_closed=true))]
    #[allow(clippy::too_many_arguments)]
    fn irradiance<'py>(
        &self,
        py: Python<'py>,
        triangle: &Bound<'py, PyAny>,
        position: &Bound<'py, PyAny>,
        normal: &Bound<'py, PyAny>,
        light: Option<i64>,
        method: &str,
        samples: Option<u32>,
        reuse: bool,
        seed: u64,
        threads: Option<usize>,
        backface_culling: bool,
        tree_budget_mb: Option<f64>,
        occluders: &str,
        units: Option<&Bound<'py, PyAny>>,
        warm: bool,
        frame: Option<u64>,
        direct_points: Option<usize>,
        cull_closed: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.need_lights()?;
        let m = self::method(method, samples, false)?;
        let silhouettes = occluder_model(occluders)?;
        if light.is_some() && (units.is_some() || warm) {
            return Err(value_err("light= cannot be combined with units= or warm=True"));
        }
        let scene = self.one_light(light)?;
        let qs = queries(py, &scene, triangle, position, normal)?;
        let engine = Engine { method: m, reuse, seed, backface_culling, tree_budget_mb: budget(tree_budget_mb)?, occluders: silhouettes, units: unit_list(py, units)?, warm: self.warm_use(warm, frame)?, direct_points: direct_points.unwrap_or(linespace_render::shade::DIRECT_MAX_POINTS), cull_closed };
        let progress = Arc::new(Progress::default());
        let opts = engine.options(&progress);
        let bvh = self.bvh.clone();
        let (values, stats) = run(py, threads, &progress, || linespace_render::shade(&scene, &bvh, &qs, &opts))?;
        self.record(&stats, serde_json::json!({"scene_triangles": scene.triangle_count()}));
        let nl = scene.lights.len();
        Ok(PyArray1::from_vec(py, values).reshape([qs.len(), nl])?.into_any())
    }

    /// Ambient occlusion at query points (0 open, 1 fully occluded within `delta`): float32
    /// (N,). `delta`, `falloff` (weight by 1 − √(d/δ)), `hemisphere` (elevation bands, 1–64) and
    /// `depth_limit` ("sphere" or "polygon") default to the scene's ao settings. `method` is
    /// "exact", "stochastic" (`samples` cosine-weighted rays, 256) or "aov" (no visibility).
    /// A point on its triangle's boundary or touched by an occluder gets the limit from the
    /// triangle's interior (towards its centroid).
    /// `units`: as in `irradiance` (with a plan made with mode="ao").
    #[pyo3(signature = (triangle, position, normal, *, delta=None, falloff=None, method="exact", samples=None, hemisphere=None, depth_limit=None, weighting=None, reuse=true, seed=0, threads=None, backface_culling=false, tree_budget_mb=None, units=None))]
    #[allow(clippy::too_many_arguments)]
    fn ambient_occlusion<'py>(
        &self,
        py: Python<'py>,
        triangle: &Bound<'py, PyAny>,
        position: &Bound<'py, PyAny>,
        normal: &Bound<'py, PyAny>,
        delta: Option<f64>,
        falloff: Option<bool>,
        method: &str,
        samples: Option<u32>,
        hemisphere: Option<i64>,
        depth_limit: Option<&str>,
        weighting: Option<&str>,
        reuse: bool,
        seed: u64,
        threads: Option<usize>,
        backface_culling: bool,
        tree_budget_mb: Option<f64>,
        units: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = self::method(method, samples, true)?;
        let a = ao_options(&self.scene, delta, falloff, hemisphere, depth_limit, weighting)?;
        let qs = queries(py, &self.scene, triangle, position, normal)?;
        let engine = Engine { method: m, reuse, seed, backface_culling, tree_budget_mb: budget(tree_budget_mb)?, occluders: linespace_render::Occluders::Triangles, units: unit_list(py, units)?, warm: None, direct_points: linespace_render::shade::DIRECT_MAX_POINTS, cull_closed: true };
        let progress = Arc::new(Progress::default());
        let opts = engine.options(&progress);
        let (scene, bvh) = (self.scene.clone(), self.bvh.clone());
        let (values, stats) = run(py, threads, &progress, || linespace_render::ao::ambient_occlusion(&scene, &bvh, &qs, &a, &opts))?;
        self.record(&stats, serde_json::json!({"scene_triangles": scene.triangle_count(), "mode": "ao", "delta": a.delta, "falloff": a.falloff}));
        Ok(PyArray1::from_vec(py, values).into_any())
    }

    /// The exact visible part of a light seen from one point: a list of convex polygons, each a
    /// float64 (k, 3) array of world-space vertices in the light's plane, counter-clockwise
    /// about the light's emitting normal. `normal` picks the upper side (the light is clipped
    /// to it). With `triangle`, the point is a query on that triangle (as in `irradiance`);
    /// without, a free point whose receiver plane passes through it normal to `normal`.
    #[pyo3(signature = (point, normal, light=0, *, triangle=None, backface_culling=false))]
    fn visible_light<'py>(
        &self,
        py: Python<'py>,
        point: &Bound<'py, PyAny>,
        normal: &Bound<'py, PyAny>,
        light: i64,
        triangle: Option<i64>,
        backface_culling: bool,
    ) -> PyResult<Bound<'py, PyList>> {
        self.need_lights()?;
        let nl = self.scene.lights.len();
        if !(light >= 0 && (light as usize) < nl) {
            return Err(value_err(format!("light {light} is out of range (the scene has {nl} lights)")));
        }
        let x = positions(py, point, "point")?;
        let n = points(py, normal, "normal")?;
        if x.len() != 1 || n.len() != 1 {
            return Err(value_err("point and normal must each be 3 numbers"));
        }
        if n[0].length_squared() == 0.0 {
            return Err(value_err("normal is zero"));
        }
        let nt = self.scene.triangle_count();
        let tri = match triangle {
            None => None,
            Some(t) if t >= 0 && (t as usize) < nt => Some(t as u32),
            Some(t) => return Err(value_err(format!("triangle {t} is out of range (the scene has {nt} triangles)"))),
        };
        let opts = ShadeOptions { backface_culling, ..Default::default() };
        let (scene, bvh) = (self.scene.clone(), self.bvh.clone());
        let frags = guarded(py, || linespace_render::visible_light(&scene, &bvh, x[0], n[0], tri, light as usize, &opts))?;
        let out = PyList::empty(py);
        for f in frags {
            out.append(rows(py, &f.v)?)?;
        }
        Ok(out)
    }

    /// Render the scene's camera view (pixel-centre primary rays): float32 (H, W). Mode
    /// "shadows": Σ radiance × irradiance over the lights (divide by π for the radiance leaving
    /// a white Lambertian surface; 0 on the background). Mode "ao": the ambient occlusion (0 on
    /// the background). Other options as in `irradiance` and `ambient_occlusion`.
    /// `camera` (a dict of eye, target and optional up, fov_y) renders from another view than
    /// the scene's; `warm=True` (soft shadows, exact) keeps trees for the next frame, as in
    /// `irradiance`.
    #[pyo3(signature = (mode="shadows", *, width=None, height=None, method="exact", samples=None, delta=None, falloff=None, hemisphere=None, depth_limit=None, weighting=None, reuse=true, seed=0, threads=None, backface_culling=false, tree_budget_mb=None, occluders="auto", camera=None, warm=false, frame=None, direct_points=None, cull_closed=true))]
    #[allow(clippy::too_many_arguments)]
    fn render<'py>(
        &self,
        py: Python<'py>,
        mode: &str,
        width: Option<u32>,
        height: Option<u32>,
        method: &str,
        samples: Option<u32>,
        delta: Option<f64>,
        falloff: Option<bool>,
        hemisphere: Option<i64>,
        depth_limit: Option<&str>,
        weighting: Option<&str>,
        reuse: bool,
        seed: u64,
        threads: Option<usize>,
        backface_culling: bool,
        tree_budget_mb: Option<f64>,
        occluders: &str,
        camera: Option<&Bound<'py, PyAny>>,
        warm: bool,
        frame: Option<u64>,
        direct_points: Option<usize>,
        cull_closed: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let silhouettes = occluder_model(occluders)?;
        let ao = self.mode_options(mode, delta, falloff, hemisphere, depth_limit, weighting)?;
        let m = self::method(method, samples, ao.is_some())?;
        if warm && ao.is_some() {
            return Err(value_err("warm=True is for mode=\"shadows\" (ambient occlusion trees are cut to each frame's points)"));
        }
        let warm = self.warm_use(warm, frame)?;
        let frame = self.frame_for(py, camera, width, height)?;
        let engine = Engine { method: m, reuse, seed, backface_culling, tree_budget_mb: budget(tree_budget_mb)?, occluders: silhouettes, units: None, warm, direct_points: direct_points.unwrap_or(linespace_render::shade::DIRECT_MAX_POINTS), cull_closed };
        let progress = Arc::new(Progress::default());
        let opts = engine.options(&progress);
        let (scene, bvh) = (self.scene.clone(), self.bvh.clone());
        let img = run(py, threads, &progress, || match &ao {
            Some(a) => linespace_render::image::render_ao(&scene, &bvh, &frame, a, &opts),
            None => linespace_render::image::render(&scene, &bvh, &frame, &opts),
        })?;
        self.record(&img.stats, serde_json::json!({"scene_triangles": scene.triangle_count(), "width": img.width, "height": img.height, "primary_rays_seconds": img.primary_seconds, "mode": mode}));
        Ok(PyArray1::from_vec(py, img.irradiance).reshape([img.height as usize, img.width as usize])?.into_any())
    }

    /// The camera's primary hits as queries (scan-line order, background pixels left out): a
    /// dict of `triangle` (N,) int64, `position` and `normal` (N, 3) float64 and `pixel` (N, 2)
    /// int64 (column, row) — the arrays `linespace queries` writes.
    /// `camera`: another view, as in `render`.
    #[pyo3(signature = (*, width=None, height=None, threads=None, camera=None))]
    fn camera_queries<'py>(&self, py: Python<'py>, width: Option<u32>, height: Option<u32>, threads: Option<usize>, camera: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        let frame = self.frame_for(py, camera, width, height)?;
        let progress = Arc::new(Progress::default());
        let (scene, bvh) = (self.scene.clone(), self.bvh.clone());
        let hits = run(py, threads, &progress, || linespace_render::camera::primary_hits(&scene, &bvh, &frame))?;
        let (mut tri, mut pos, mut nrm, mut pix) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (k, h) in hits.iter().enumerate() {
            if let Some(h) = h {
                tri.push(h.triangle as i64);
                pos.push(h.position);
                nrm.push(h.normal);
                pix.extend([(k % frame.width as usize) as i64, (k / frame.width as usize) as i64]);
            }
        }
        let d = PyDict::new(py);
        let n = tri.len();
        d.set_item("triangle", PyArray1::from_vec(py, tri))?;
        d.set_item("position", rows(py, &pos)?)?;
        d.set_item("normal", rows(py, &nrm)?)?;
        d.set_item("pixel", PyArray1::from_vec(py, pix).reshape([n, 2])?)?;
        Ok(d)
    }

    /// The work units of a call with these queries and options (for running its parts on other
    /// workers, e.g. `linespace.distributed`): a dict of `light`, `points` (entries), `cost`
    /// (points × (1 + candidate occluders of the receiver's shaft)) and `key` (names the same
    /// receiver in other frames) per unit, and `unit_of`, the unit of each output entry (row-major
    /// (N, L) for shadows, (N,) for ao). Pass a subset of unit indices as `units=` to
    /// `irradiance` / `ambient_occlusion` with the same queries and options.
    #[pyo3(signature = (triangle, position, normal, *, mode="shadows", method="exact", samples=None, delta=None, falloff=None, hemisphere=None, depth_limit=None, weighting=None, reuse=true, seed=0, threads=None, backface_culling=false, tree_budget_mb=None, occluders="auto", direct_points=None, cull_closed=true))]
    #[allow(clippy::too_many_arguments)]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        triangle: &Bound<'py, PyAny>,
        position: &Bound<'py, PyAny>,
        normal: &Bound<'py, PyAny>,
        mode: &str,
        method: &str,
        samples: Option<u32>,
        delta: Option<f64>,
        falloff: Option<bool>,
        hemisphere: Option<i64>,
        depth_limit: Option<&str>,
        weighting: Option<&str>,
        reuse: bool,
        seed: u64,
        threads: Option<usize>,
        backface_culling: bool,
        tree_budget_mb: Option<f64>,
        occluders: &str,
        direct_points: Option<usize>,
        cull_closed: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let silhouettes = occluder_model(occluders)?;
        let ao = self.mode_options(mode, delta, falloff, hemisphere, depth_limit, weighting)?;
        let m = self::method(method, samples, ao.is_some())?;
        let qs = queries(py, &self.scene, triangle, position, normal)?;
        let engine = Engine { method: m, reuse, seed, backface_culling, tree_budget_mb: budget(tree_budget_mb)?, occluders: silhouettes, units: None, warm: None, direct_points: direct_points.unwrap_or(linespace_render::shade::DIRECT_MAX_POINTS), cull_closed };
        let progress = Arc::new(Progress::default());
        let opts = engine.options(&progress);
        let (scene, bvh) = (self.scene.clone(), self.bvh.clone());
        let p = run(py, threads, &progress, || {
            let mode = match &ao {
                Some(a) => linespace_render::plan::Mode::Ao(a),
                None => linespace_render::plan::Mode::Shadows,
            };
            linespace_render::plan::plan(&scene, &bvh, &qs, mode, &opts)
        })?;
        let d = PyDict::new(py);
        d.set_item("light", PyArray1::from_vec(py, p.units.iter().map(|u| u.light).collect::<Vec<u32>>()))?;
        d.set_item("points", PyArray1::from_vec(py, p.units.iter().map(|u| u.points).collect::<Vec<u32>>()))?;
        d.set_item("cost", PyArray1::from_vec(py, p.units.iter().map(|u| u.cost).collect::<Vec<f64>>()))?;
        d.set_item("key", PyArray1::from_vec(py, p.units.iter().map(|u| u.key).collect::<Vec<u64>>()))?;
        d.set_item("splittable", PyArray1::from_vec(py, p.units.iter().map(|u| u.splittable).collect::<Vec<bool>>()))?;
        d.set_item("unit_of", PyArray1::from_vec(py, p.unit_of))?;
        Ok(d)
    }

    /// A part of a call, for distributed workers: the entries of work units `units` and of the
    /// unit parts `pieces` (rows `(unit, j, m)`: of that unit only the pieces p with p % m == j,
    /// a piece being a tile of its points with all its light parts) of the call `irradiance`
    /// (mode "shadows") or `ambient_occlusion` (mode "ao") would make with these queries and
    /// options. Returns `(entries, values)`: the flat indices into the call's (N, L) or (N,)
    /// output and their values, bit for bit the call's. The queries' preparation (boundary
    /// points, work units) is kept for the next part of the same call.
    #[pyo3(signature = (triangle, position, normal, *, mode="shadows", units=None, pieces=None, method="exact", samples=None, delta=None, falloff=None, hemisphere=None, depth_limit=None, weighting=None, reuse=true, seed=0, threads=None, backface_culling=false, tree_budget_mb=None, occluders="auto", warm=false, frame=None, direct_points=None, cull_closed=true))]
    #[allow(clippy::too_many_arguments)]
    fn shade_part<'py>(
        &self,
        py: Python<'py>,
        triangle: &Bound<'py, PyAny>,
        position: &Bound<'py, PyAny>,
        normal: &Bound<'py, PyAny>,
        mode: &str,
        units: Option<&Bound<'py, PyAny>>,
        pieces: Option<&Bound<'py, PyAny>>,
        method: &str,
        samples: Option<u32>,
        delta: Option<f64>,
        falloff: Option<bool>,
        hemisphere: Option<i64>,
        depth_limit: Option<&str>,
        weighting: Option<&str>,
        reuse: bool,
        seed: u64,
        threads: Option<usize>,
        backface_culling: bool,
        tree_budget_mb: Option<f64>,
        occluders: &str,
        warm: bool,
        frame: Option<u64>,
        direct_points: Option<usize>,
        cull_closed: bool,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let silhouettes = occluder_model(occluders)?;
        let ao = self.mode_options(mode, delta, falloff, hemisphere, depth_limit, weighting)?;
        if warm && ao.is_some() {
            return Err(value_err("warm=True is for mode=\"shadows\""));
        }
        let m = self::method(method, samples, ao.is_some())?;
        let qs = queries(py, &self.scene, triangle, position, normal)?;
        let mut units = unit_list(py, units)?;
        if units.is_none() && pieces.is_none() {
            units = Some(Arc::new(Vec::new()));
        }
        let pieces = match pieces {
            None => None,
            Some(p) => {
                let (v, _) = integers(py, p, "pieces", Some(3))?;
                let mut rows = Vec::with_capacity(v.len() / 3);
                for (i, r) in v.chunks_exact(3).enumerate() {
                    if r.iter().any(|x| !(0..=u32::MAX as i64).contains(x)) || r[2] == 0 || r[1] >= r[2] {
                        return Err(value_err(format!("pieces[{i}] = {r:?} is not (unit, j, m) with 0 <= j < m")));
                    }
                    rows.push((r[0] as u32, r[1] as u32, r[2] as u32));
                }
                rows.sort_unstable();
                Some(Arc::new(rows))
            }
        };
        let engine = Engine { method: m, reuse, seed, backface_culling, tree_budget_mb: budget(tree_budget_mb)?, occluders: silhouettes, units, warm: self.warm_use(warm, frame)?, direct_points: direct_points.unwrap_or(linespace_render::shade::DIRECT_MAX_POINTS), cull_closed };
        let progress = Arc::new(Progress::default());
        let mut opts = engine.options(&progress);
        opts.pieces = pieces;
        // The preparation of this call, reused when the queries and options match.
        let key = qs.iter().fold(
            linespace_geom::rng::SplitMix64::from_parts(&[ao.as_ref().map_or(u64::MAX, |a| a.delta.to_bits()), matches!(m, Method::Stochastic { .. }) as u64, opts.clusters as u64]).next_u64(),
            |h, q| {
                let (p, n) = (q.position.to_array().map(f64::to_bits), q.normal.to_array().map(f64::to_bits));
                linespace_geom::rng::SplitMix64::from_parts(&[h, q.triangle as u64, p[0], p[1], p[2], n[0], n[1], n[2]]).next_u64()
            },
        );
        let cached = self.prepared.lock().ok().and_then(|c| c.as_ref().filter(|(k, _)| *k == key).map(|(_, p)| p.clone()));
        let (scene, bvh) = (self.scene.clone(), self.bvh.clone());
        let (stats, values, prep) = run(py, threads, &progress, || {
            let prep = cached.unwrap_or_else(|| {
                Arc::new(match &ao {
                    Some(a) => linespace_render::ao::prepare_ao(&scene, &bvh, &qs, a),
                    None => linespace_render::shade::prepare(&scene, &bvh, &qs, &opts),
                })
            });
            let (out, stats) = match &ao {
                Some(a) => linespace_render::ao::ambient_occlusion_prepared(&scene, &bvh, &prep, a, &opts),
                None => linespace_render::shade::shade_prepared(&scene, &bvh, &prep, &opts),
            };
            let values: Vec<f32> = stats.covered.iter().map(|&i| out[i as usize]).collect();
            (stats, values, prep)
        })?;
        if let Ok(mut c) = self.prepared.lock() {
            *c = Some((key, prep));
        }
        let entries: Vec<i64> = stats.covered.iter().map(|&i| i as i64).collect();
        self.record(&stats, serde_json::json!({"scene_triangles": scene.triangle_count()}));
        Ok((PyArray1::from_vec(py, entries).into_any(), PyArray1::from_vec(py, values).into_any()))
    }

    /// Bake exact values onto the mesh: float32 (V,) per vertex or (F,) per face, in the
    /// scene's vertex / triangle order. Mode "ao": the ambient occlusion (with `complement`,
    /// the accessibility 1 − AO); mode "shadows": Σ radiance × irradiance over the lights.
    /// Per face: the value at the centroid, on the side of the face's winding normal. Per
    /// vertex: the angle-weighted mean, over the faces around the vertex, of the limit at the
    /// vertex from each face's interior (vertices at the same position count as one). Zero-area
    /// faces, and vertices only they touch, get 0. Options as in `ambient_occlusion` /
    /// `irradiance`; the same values as `linespace bake`.
    ///
    /// Per texel (`per="texel"`): a lightmap, float32 (H, W) (row 0 at the top), in the
    /// per-corner UVs `uv` ((F, 3, 2), origin at the image's top-left, `v` down: OBJ's
    /// `1 - vt`), or the mesh's own (`Scene.uv`) when `uv` is None. Every texel whose centre
    /// lies in a triangle's UV image takes the exact value at that point of the triangle (the
    /// mean where several triangles cover it); `padding` rounds then fill the texels past the
    /// chart borders with the mean of their filled neighbours; the rest is 0.
    /// `resolution` is N or (W, H). `linespace.atlas.unwrap` makes UVs for meshes without.
    ///
    /// `triangles` (indices) restricts the bake to those faces (per face), their vertices (per
    /// vertex, from those faces only) or their texels; everything else is 0 and the whole
    /// scene still occludes.
    #[pyo3(signature = (mode="ao", *, per="vertex", complement=false, resolution=None, padding=4, uv=None, triangles=None, method="exact", samples=None, delta=None, falloff=None, hemisphere=None, depth_limit=None, weighting=None, reuse=true, seed=0, threads=None, backface_culling=false, tree_budget_mb=None, occluders="auto", direct_points=None, cull_closed=true))]
    #[allow(clippy::too_many_arguments)]
    fn bake<'py>(
        &self,
        py: Python<'py>,
        mode: &str,
        per: &str,
        complement: bool,
        resolution: Option<&Bound<'py, PyAny>>,
        padding: u32,
        uv: Option<&Bound<'py, PyAny>>,
        triangles: Option<&Bound<'py, PyAny>>,
        method: &str,
        samples: Option<u32>,
        delta: Option<f64>,
        falloff: Option<bool>,
        hemisphere: Option<i64>,
        depth_limit: Option<&str>,
        weighting: Option<&str>,
        reuse: bool,
        seed: u64,
        threads: Option<usize>,
        backface_culling: bool,
        tree_budget_mb: Option<f64>,
        occluders: &str,
        direct_points: Option<usize>,
        cull_closed: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let silhouettes = occluder_model(occluders)?;
        let ao = self.mode_options(mode, delta, falloff, hemisphere, depth_limit, weighting)?;
        if complement && ao.is_none() {
            return Err(value_err("complement is for mode=\"ao\" (accessibility = 1 - AO)"));
        }
        let per = match per {
            "vertex" => Some(linespace_render::bake::Per::Vertex),
            "face" => Some(linespace_render::bake::Per::Face),
            "texel" => None,
            p => return Err(value_err(format!("per must be \"vertex\", \"face\" or \"texel\", got \"{p}\""))),
        };
        if per.is_some() && (resolution.is_some() || uv.is_some()) {
            return Err(value_err("resolution and uv are for per=\"texel\""));
        }
        let m = self::method(method, samples, ao.is_some())?;
        let engine = Engine { method: m, reuse, seed, backface_culling, tree_budget_mb: budget(tree_budget_mb)?, occluders: silhouettes, units: None, warm: None, direct_points: direct_points.unwrap_or(linespace_render::shade::DIRECT_MAX_POINTS), cull_closed };
        let progress = Arc::new(Progress::default());
        let opts = engine.options(&progress);
        let (scene, bvh) = (self.scene.clone(), self.bvh.clone());
        let nt = scene.triangle_count();
        let receivers: Option<Vec<bool>> = match triangles {
            None => None,
            Some(t) => {
                let (idx, _) = integers(py, t, "triangles", None)?;
                let mut mask = vec![false; nt];
                for (k, &i) in idx.iter().enumerate() {
                    if i < 0 || i as usize >= nt {
                        return Err(value_err(format!("triangles: entry {k} is {i}, but the scene has {nt} triangles")));
                    }
                    mask[i as usize] = true;
                }
                Some(mask)
            }
        };
        let Some(per) = per else {
            let (w, h) = match resolution {
                None => (1024, 1024),
                Some(r) => match r.extract::<u32>() {
                    Ok(n) => (n, n),
                    Err(_) => r.extract::<(u32, u32)>().map_err(|_| value_err("resolution must be N or (W, H)"))?,
                },
            };
            let max = linespace_render::bake::MAX_LIGHTMAP_SIDE;
            if !(1..=max).contains(&w) || !(1..=max).contains(&h) {
                return Err(value_err(format!("resolution must be 1 to {max} texels a side, got ({w}, {h})")));
            }
            let corners: Vec<[[f32; 2]; 3]> = match uv {
                Some(u) => {
                    let a = asarray(py, u, "float32", "uv")?;
                    let a = a.cast_into::<numpy::PyArrayDyn<f32>>().map_err(|_| value_err("uv: not a float32 array"))?;
                    if a.shape() != [nt, 3, 2] {
                        return Err(value_err(format!("uv must have shape ({nt}, 3, 2) (per triangle corner), got {:?}", a.shape())));
                    }
                    let ro = a.readonly();
                    let d = ro.as_slice().map_err(|e| value_err(format!("uv: {e}")))?;
                    d.chunks_exact(6).map(|c| [[c[0], c[1]], [c[2], c[3]], [c[4], c[5]]]).collect()
                }
                None if scene.mesh.uv.is_empty() => {
                    return Err(value_err(format!(
                        "{}: the mesh has no UVs for per=\"texel\": pass uv= (linespace.atlas.unwrap(scene.vertices, scene.faces) makes a lightmap atlas)",
                        scene.path.display()
                    )))
                }
                None => scene.mesh.uv.clone(),
            };
            let (image, stats, lightmap) = run(py, threads, &progress, || {
                linespace_render::bake::bake_texels(&scene, &bvh, &corners, receivers.as_deref(), (w, h), padding, ao.as_ref(), complement, &opts)
            })?;
            self.record(&stats, serde_json::json!({"scene_triangles": scene.triangle_count(), "mode": mode, "lightmap": lightmap}));
            return Ok(PyArray1::from_vec(py, image).reshape([h as usize, w as usize])?.into_any());
        };
        let (baked, stats, _) = run(py, threads, &progress, || linespace_render::bake::bake(&scene, &bvh, per, receivers.as_deref(), ao.as_ref(), complement, &opts))?;
        self.record(&stats, serde_json::json!({"scene_triangles": scene.triangle_count(), "mode": mode}));
        Ok(PyArray1::from_vec(py, baked).into_any())
    }

    /// The warm tree cache's counters (a dict: frame, reused, built, evicted_age,
    /// evicted_budget, cleared, trees, bytes, keep_frames, budget_bytes), or None before the
    /// first call with `warm=True`.
    #[getter]
    fn warm_stats<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let w = self.warm.lock().map_err(|_| PyRuntimeError::new_err("warm lock poisoned"))?;
        let Some(c) = &w.0 else { return Ok(None) };
        let text = serde_json::to_string(&c.stats()).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(Some(py.import("json")?.call_method1("loads", (text,))?))
    }

    /// Set up (or reset) the warm tree cache: trees unused for more than `keep_frames` frames
    /// are dropped, and past `budget_mb` (default: a quarter of the machine's memory) the least
    /// recently used go first. Drops the trees held.
    #[pyo3(signature = (*, keep_frames=2, budget_mb=None))]
    fn warm_trees(&self, keep_frames: u64, budget_mb: Option<f64>) -> PyResult<()> {
        if let Some(m) = budget_mb {
            if !(m > 0.0 && m.is_finite()) {
                return Err(value_err(format!("budget_mb must be positive, got {m}")));
            }
        }
        let b = budget_mb.map_or_else(linespace_render::warm::default_warm_budget, |m| (m * 1048576.0) as usize);
        let mut w = self.warm.lock().map_err(|_| PyRuntimeError::new_err("warm lock poisoned"))?;
        *w = (Some(Arc::new(linespace_render::warm::TreeCache::new(keep_frames, b))), 0);
        Ok(())
    }

    /// Statistics of the last call (a dict, as `--stats` writes), or None before any.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let s = self.stats.lock().map_err(|_| PyRuntimeError::new_err("stats lock poisoned"))?.clone();
        match s {
            Some(text) => Ok(Some(py.import("json")?.call_method1("loads", (text,))?)),
            None => Ok(None),
        }
    }

    /// Vertex positions, float64 (V, 3).
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        rows(py, &self.scene.mesh.positions)
    }

    /// Triangles as vertex indices, int64 (F, 3), in the scene's triangle order.
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let f: Vec<i64> = self.scene.mesh.triangles.iter().flat_map(|t| t.map(|i| i as i64)).collect();
        Ok(PyArray1::from_vec(py, f).reshape([self.scene.triangle_count(), 3])?.into_any())
    }

    /// Texture coordinates per triangle corner, float32 (F, 3, 2), origin at the image's
    /// top-left (`v` down; OBJ's `vt` and PLY's `v` are `1 - v`); NaN for triangles without.
    /// None when the mesh has none.
    #[getter]
    fn uv<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let uv = &self.scene.mesh.uv;
        if uv.is_empty() {
            return Ok(None);
        }
        let flat: Vec<f32> = uv.iter().flatten().flatten().copied().collect();
        Ok(Some(PyArray1::from_vec(py, flat).reshape([uv.len(), 3, 2])?.into_any()))
    }

    /// Number of triangles.
    #[getter]
    fn triangle_count(&self) -> usize {
        self.scene.triangle_count()
    }

    /// The lights: a list of `{"vertices": (k, 3) array, "radiance": float}`; each emits
    /// towards (v1 − v0) × (v2 − v0).
    #[getter]
    fn lights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for l in &self.scene.lights {
            let d = PyDict::new(py);
            d.set_item("vertices", rows(py, &l.polygon.v)?)?;
            d.set_item("radiance", l.radiance)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The camera as a dict (eye, target, up, fov_y, width, height), or None.
    #[getter]
    fn camera<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(c) = &self.scene.camera else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("eye", vec3_list(py, c.eye)?)?;
        d.set_item("target", vec3_list(py, c.target)?)?;
        d.set_item("up", vec3_list(py, c.up)?)?;
        d.set_item("fov_y", c.fov_y)?;
        d.set_item("width", c.width)?;
        d.set_item("height", c.height)?;
        Ok(Some(d))
    }

    /// The ambient-occlusion settings as a dict (delta, falloff, hemisphere, depth_limit), or None.
    #[getter]
    fn ao<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(a) = &self.scene.ao else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("delta", a.delta)?;
        d.set_item("falloff", a.falloff)?;
        d.set_item("hemisphere", a.hemisphere)?;
        d.set_item("depth_limit", if a.polygon_depth { "polygon" } else { "sphere" })?;
        Ok(Some(d))
    }

    /// What the scene files held that linespace skipped (as warned at load).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.scene.warnings.clone()
    }

    /// The file the scene was loaded from ("<memory>" for `from_arrays`).
    #[getter]
    fn path(&self) -> String {
        self.scene.path.display().to_string()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene('{}', triangles={}, lights={}, camera={}, ao={})",
            self.scene.path.display(),
            self.scene.triangle_count(),
            self.scene.lights.len(),
            if self.scene.camera.is_some() { "yes" } else { "no" },
            self.scene.ao.as_ref().map(|a| format!("delta={}", a.delta)).unwrap_or_else(|| "no".into())
        )
    }
}

/// Whether the stochastic baselines trace with Embree 3 (linked at build time) or the BVH.
#[pyfunction]
fn ray_tracer() -> &'static str {
    if linespace_render::EMBREE {
        "embree"
    } else {
        "bvh"
    }
}

/// The default memory budget of one tree, in bytes (it depends on the machine: pass it as
/// `tree_budget_mb=default_tree_budget() / 2**20` to get the same results on another).
#[pyfunction]
fn default_tree_budget() -> usize {
    linespace_render::shade::default_tree_budget()
}

#[pymodule]
fn _linespace(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScene>()?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(ray_tracer, m)?)?;
    m.add_function(wrap_pyfunction!(default_tree_budget, m)?)?;
    Ok(())
}
