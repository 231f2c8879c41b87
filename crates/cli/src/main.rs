//! `linespace`: exact soft shadows by visibility in Plücker space.

mod atlas;
mod image_out;
mod mesh_out;
mod npy;
mod progress;
mod ray;

use clap::{Args, Parser, Subcommand, ValueEnum};
use linespace_geom::bvh::SceneBvh;
use linespace_geom::DVec3;
use linespace_render::ao::AoOptions;
use linespace_render::camera::CameraFrame;
use linespace_render::image::Rendered;
use linespace_render::{Method, Query, ShadeOptions};
use linespace_scene::Scene;
use std::path::{Path, PathBuf};
use std::time::Instant;
use std::process::ExitCode;
use std::sync::Arc;

#[derive(Parser)]
#[command(name = "linespace", version, about = "Exact, analytic visibility in Plücker space: noise-free soft shadows")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum MethodArg {
    Exact,
    Stochastic,
    /// Ambient Occlusion Volumes (McGuire 2010): analytic per polygon, no visibility (--mode ao).
    Aov,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum OccludersArg {
    /// Every edge of every occluder triangle is a hyperplane (the thesis).
    Triangles,
    /// Occluders as meshes: only the edges that can be visual events for the light or the points.
    Silhouettes,
    /// Per tree: silhouettes where few edges can be events (dense meshes), else triangles.
    Auto,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum PerArg {
    Vertex,
    Face,
    Texel,
}

/// Where a lightmap's UVs come from.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum UvArg {
    /// The mesh's own UVs when every triangle has them, else generated.
    Auto,
    /// The mesh's own UVs (OBJ `vt`, glTF `TEXCOORD_0`, PLY `u v`); an error when missing.
    Mesh,
    /// A new atlas from xatlas (through `python3 -m linespace.atlas`).
    Generate,
}

/// The lightmap options of `bake --per texel`.
#[derive(Args, Clone, Debug)]
struct TexelArgs {
    /// Lightmap size in texels: N (square) or WxH.
    #[arg(long, default_value = "1024")]
    resolution: String,
    /// Texels filled past the chart borders (and between generated charts), so that filtering
    /// reads no unbaked texels.
    #[arg(long, default_value_t = 4)]
    padding: u32,
    /// UVs of the lightmap.
    #[arg(long, value_enum, default_value = "auto")]
    uv: UvArg,
    /// Write the mesh with the lightmap's UVs (.obj with `vt`); with generated UVs it is
    /// written anyway, by default beside --out as NAME.obj.
    #[arg(long)]
    mesh_out: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum ModeArg {
    /// Soft shadows: irradiance from the scene's area lights.
    Shadows,
    /// Ambient occlusion within the distance δ of the scene's [ao] table.
    Ao,
}

/// Ambient occlusion settings, overriding the scene's [ao] table.
#[derive(Args, Clone, Debug)]
struct AoArgs {
    #[arg(long, value_enum, default_value = "shadows")]
    mode: ModeArg,
    /// Occlusion distance δ (scene units; `inf`: no limit). Also `--max-distance`.
    #[arg(long, visible_alias = "max-distance")]
    delta: Option<f64>,
    /// Weight visible geometry by 1 − √(d/δ).
    #[arg(long)]
    falloff: Option<bool>,
    /// Elevation bands of the polygonal hemisphere (4·bands² faces).
    #[arg(long)]
    hemisphere: Option<u32>,
    /// Depth limit: the true δ sphere, or the hemisphere's faces (the thesis).
    #[arg(long, value_parser = ["sphere", "polygon"])]
    depth_limit: Option<String>,
    /// How directions count: cosine-weighted (Lambert; the default) or uniform over the
    /// hemisphere (the fraction of directions, as libigl and MeshLab's GPU filter count).
    #[arg(long, value_parser = ["cosine", "uniform"])]
    weighting: Option<String>,
}

impl AoArgs {
    /// The AO settings: the scene's [ao] table with the overrides applied.
    fn options(&self, scene: &Scene) -> Result<linespace_render::ao::AoOptions, String> {
        let base = scene.ao.clone();
        let delta = self.delta.or(base.as_ref().map(|a| a.delta)).ok_or_else(|| {
            format!("{}: --mode ao needs an occlusion distance: an [ao] table with delta, or --delta", scene.path.display())
        })?;
        let falloff = self.falloff.or(base.as_ref().map(|a| a.falloff)).unwrap_or(false);
        // δ = inf: unlimited (twice the scene's bounding-box diagonal, exactly the same values).
        let delta = scene.ao_delta(delta, falloff).map_err(|e| format!("--{e}"))?;
        if !(delta > 0.0 && delta.is_finite()) {
            return Err(format!("--delta must be positive (or inf: no distance limit), got {delta}"));
        }
        let rings = self.hemisphere.or(base.as_ref().map(|a| a.hemisphere)).unwrap_or(linespace_scene::DEFAULT_HEMISPHERE_RINGS);
        if !(1..=64).contains(&rings) {
            return Err(format!("--hemisphere must be between 1 and 64, got {rings}"));
        }
        let polygon = match self.depth_limit.as_deref() {
            Some(d) => d == "polygon",
            None => base.as_ref().is_some_and(|a| a.polygon_depth),
        };
        Ok(linespace_render::ao::AoOptions {
            delta,
            falloff,
            rings,
            depth: if polygon { linespace_render::DepthLimit::Polygon } else { linespace_render::DepthLimit::Sphere },
            weighting: if self.weighting.as_deref() == Some("uniform") { linespace_render::ao::Weighting::Uniform } else { linespace_render::ao::Weighting::Cosine },
        })
    }

    /// Reject options that make no sense in this mode.
    fn check(&self, engine: &EngineArgs) -> Result<(), String> {
        if self.mode == ModeArg::Shadows && engine.method == MethodArg::Aov {
            return Err("--method aov is an ambient occlusion method: add --mode ao".into());
        }
        Ok(())
    }
}

/// Options of the shading engine, shared by `shade` and `render`.
#[derive(Args, Clone, Debug)]
struct EngineArgs {
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Write statistics as JSON.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Reset each tree to its root between queries (to measure what coherence buys).
    #[arg(long)]
    no_reuse: bool,
    /// Exact methods: every triangle its own occluder, as in the thesis (to measure what
    /// merging coplanar neighbours into convex polygons buys; same values to rounding).
    #[arg(long)]
    no_merge_coplanar: bool,
    /// Exact ambient occlusion: sort every first hit, as in the thesis (to measure what
    /// settling cells wholly occluded within δ buys; same values to rounding).
    #[arg(long)]
    no_settle_near: bool,
    /// Exact ambient occlusion with settled cells: every edge of an occluder near the whole
    /// tile is a hyperplane, as in the thesis (to measure what mesh events buy; same values to
    /// rounding).
    #[arg(long)]
    no_mesh_events: bool,
    /// Exact ambient occlusion by the union within δ, and exact soft shadows' tiles answered
    /// without a tree: take every face one by one, not meshlets as one piece (to measure what
    /// meshlets buy; same values to rounding).
    #[arg(long)]
    no_meshlets: bool,
    /// Exact soft shadows: clip occluders to each tree's shaft, not only by the light's and the
    /// receiver's planes as in the thesis (to measure what the shaft clip buys; same values to
    /// rounding).
    #[arg(long)]
    shaft_clip: bool,
    /// Exact soft shadows: locate the occluders of a new chain's leaves all at once, as in the
    /// thesis, not when a fragment first reaches each (to measure what lazy location buys; the
    /// same values bit for bit).
    #[arg(long)]
    no_lazy_location: bool,
    /// Exact soft shadows: keep the thesis's light parts, every line through the light and an
    /// occluder, not only those that reach the tile (to measure what narrowing buys; the same
    /// values to rounding).
    #[arg(long)]
    no_narrow_parts: bool,
    /// Exact soft shadows: tiles of at most this many points are answered without a tree (the
    /// light minus the cone through each candidate), and so are the rest of a tile's points
    /// once its tree costs far more per point than that; 0: every tile grows a tree and keeps
    /// it, as in the thesis (the same values to rounding). Ambient occlusion: 0 also turns off
    /// the union within δ of tiles under tessellated meshes.
    #[arg(long, default_value_t = linespace_render::shade::DIRECT_MAX_POINTS)]
    direct_points: usize,
    /// Exact soft shadows, points answered without a tree: subtract every candidate, not only
    /// the triangles a point sees from the front on closed surfaces (to measure what the
    /// culling buys; the same values to rounding).
    #[arg(long)]
    no_cull_closed: bool,
    #[arg(long, value_enum, default_value = "exact")]
    method: MethodArg,
    /// Shadow rays per point and light, for --method stochastic.
    #[arg(long, default_value_t = 256)]
    samples: u32,
    /// Ignore occluders whose back faces the whole light.
    #[arg(long)]
    backface_culling: bool,
    /// Seed of the random choices (tree growth, samples).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Memory budget per tree in MiB, within and between queries: past it the tree restarts,
    /// exact either way (default: 1/8 of the machine's memory over its cores, at least 64).
    #[arg(long)]
    tree_budget_mb: Option<usize>,
    /// Record, in --stats, the time and memory after each query of the largest tree
    /// (`tree_trace`; soft shadows, exact method).
    #[arg(long)]
    trace_tree: bool,
    /// Soft shadows, exact: the occluder model (same values to rounding).
    #[arg(long, value_enum, default_value = "auto")]
    occluders: OccludersArg,
    /// Run on a Ray cluster: "auto" (a running local Ray instance, else a new one), "local" (a
    /// new one) or the cluster's address. Same values bit for bit; --threads is then per
    /// worker (default 1). Needs Python with the linespace package and ray.
    #[arg(long, value_name = "ADDRESS")]
    ray: Option<String>,
    /// With --ray: the number of workers (default: the cluster's CPUs over --threads).
    #[arg(long)]
    ray_workers: Option<usize>,
}

impl EngineArgs {
    /// Check the options, set the thread pool, and make the engine's options.
    fn options(&self, progress: Option<Arc<linespace_render::Progress>>) -> Result<ShadeOptions, String> {
        if self.ray.is_some() && self.trace_tree {
            return Err("--trace-tree is not available with --ray".into());
        }
        if self.ray.is_none() && self.ray_workers.is_some() {
            return Err("--ray-workers needs --ray".into());
        }
        if self.ray_workers == Some(0) {
            return Err("--ray-workers must be at least 1".into());
        }
        if self.ray.is_some() && self.threads == Some(0) {
            return Err("--threads must be at least 1".into());
        }
        if self.ray.is_none() {
            set_threads(self.threads)?;
        }
        if self.method == MethodArg::Stochastic && self.samples == 0 {
            return Err("--samples must be at least 1".into());
        }
        if self.ray.is_some() && (self.no_merge_coplanar || self.no_settle_near || self.no_mesh_events || self.no_meshlets || self.shaft_clip || self.no_lazy_location || self.no_narrow_parts) {
            return Err("--no-merge-coplanar, --no-settle-near, --no-mesh-events, --no-meshlets, --shaft-clip, --no-lazy-location and --no-narrow-parts measure the local engine; they do not go with --ray".into());
        }
        Ok(ShadeOptions {
            method: match self.method {
                MethodArg::Exact => Method::Exact,
                MethodArg::Stochastic => Method::Stochastic { samples: self.samples },
                MethodArg::Aov => Method::Aov,
            },
            reuse: !self.no_reuse,
            backface_culling: self.backface_culling,
            seed: self.seed,
            tree_budget_bytes: self.tree_budget_mb.map(|m| m << 20).unwrap_or_else(linespace_render::shade::default_tree_budget),
            progress,
            trace_largest_tree: self.trace_tree,
            clusters: true,
            occluders: match self.occluders {
                OccludersArg::Triangles => linespace_render::Occluders::Triangles,
                OccludersArg::Silhouettes => linespace_render::Occluders::Silhouettes,
                OccludersArg::Auto => linespace_render::Occluders::Auto,
            },
            units: None,
            pieces: None,
            warm: None,
            merge_coplanar: !self.no_merge_coplanar,
            settle_near: !self.no_settle_near,
            mesh_events: !self.no_mesh_events,
            meshlets: !self.no_meshlets,
            clip_to_shaft: self.shaft_clip,
            lazy_location: !self.no_lazy_location,
            narrow_parts: !self.no_narrow_parts,
            direct_points: self.direct_points,
            cull_closed: !self.no_cull_closed,
        })
    }

    /// The keyword arguments of `Scene.irradiance` / `Scene.ambient_occlusion` that give the
    /// same run as `opts` (for the Ray driver).
    fn python_options(&self, opts: &ShadeOptions, ao: Option<&linespace_render::ao::AoOptions>) -> serde_json::Value {
        let method = match self.method {
            MethodArg::Exact => "exact",
            MethodArg::Stochastic => "stochastic",
            MethodArg::Aov => "aov",
        };
        let mut o = serde_json::json!({
            "method": method,
            "reuse": opts.reuse,
            "seed": opts.seed,
            "backface_culling": opts.backface_culling,
            "tree_budget_mb": opts.tree_budget_bytes as f64 / 1048576.0,
        });
        let m = o.as_object_mut().expect("object");
        if self.method == MethodArg::Stochastic {
            m.insert("samples".into(), self.samples.into());
        }
        match ao {
            Some(a) => {
                m.insert("delta".into(), a.delta.into());
                m.insert("falloff".into(), a.falloff.into());
                m.insert("hemisphere".into(), a.rings.into());
                m.insert("depth_limit".into(), (if a.depth == linespace_render::DepthLimit::Polygon { "polygon" } else { "sphere" }).into());
                m.insert("weighting".into(), format!("{:?}", a.weighting).to_lowercase().into());
            }
            None => {
                m.insert("occluders".into(), opts.occluders.name().into());
                m.insert("direct_points".into(), opts.direct_points.into());
                m.insert("cull_closed".into(), opts.cull_closed.into());
            }
        }
        o
    }

    /// Start the Ray driver when `--ray` was given.
    fn ray_driver(&self, scene: &Path, opts: &ShadeOptions, ao: Option<&linespace_render::ao::AoOptions>, warm: bool, warm_budget_mb: Option<f64>, quiet: bool) -> Result<Option<ray::RayDriver>, String> {
        let Some(address) = &self.ray else { return Ok(None) };
        let setup = ray::RaySetup {
            address,
            workers: self.ray_workers,
            threads: self.threads.unwrap_or(1),
            mode: if ao.is_some() { "ao" } else { "shadows" },
            warm,
            warm_budget_mb,
            quiet,
        };
        let d = ray::RayDriver::start(scene, &setup, &self.python_options(opts, ao))?;
        if !quiet {
            eprintln!("linespace: Ray: {} workers on {} nodes", d.workers, d.nodes);
        }
        Ok(Some(d))
    }
}

/// Write `--stats`: the statistics `v` plus the given extra fields.
fn write_stats_value(path: &Option<PathBuf>, mut v: serde_json::Value, extra: serde_json::Value) -> Result<(), String> {
    let Some(p) = path else { return Ok(()) };
    if let (Some(o), Some(e)) = (v.as_object_mut(), extra.as_object()) {
        o.extend(e.clone());
    }
    let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
    npy::write_atomic(p, text.as_bytes())
}

#[derive(Subcommand)]
enum Command {
    /// Irradiance at query points, for every light of the scene.
    Shade {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Queries: an .npz with `triangle` (N), `position` (N,3) and `normal` (N,3).
        #[arg(long)]
        queries: PathBuf,
        /// Output: float32 .npy of shape (N, lights), radiance × irradiance; with --mode ao,
        /// shape (N,), the ambient occlusion (0 open, 1 occluded).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        engine: EngineArgs,
        #[command(flatten)]
        ao: AoArgs,
    },
    /// Render the scene's camera view with exact (or sampled) soft shadows, or (--mode ao)
    /// ambient occlusion: the image is then 1 − AO (0 on the background).
    Render {
        /// The scene file (TOML), with a [camera].
        scene: PathBuf,
        /// OpenEXR output: linear radiance leaving a white Lambertian surface, (1/π) Σ L·E.
        #[arg(long)]
        out: PathBuf,
        /// Tone-mapped sRGB preview.
        #[arg(long)]
        png: Option<PathBuf>,
        /// float32 .npy of shape (height, width) with Σ radiance·E (--mode ao: the ambient
        /// occlusion, 0 on the background).
        #[arg(long)]
        raw: Option<PathBuf>,
        #[command(flatten)]
        engine: EngineArgs,
        #[command(flatten)]
        ao: AoArgs,
        #[command(flatten)]
        size: SizeArgs,
        #[command(flatten)]
        look: RenderLook,
    },
    /// Render a camera path (the scene's [[camera_path]] or --cameras FILE) to numbered images
    /// in --out-dir (frame_0000.exr, ...), keeping trees warm from frame to frame.
    Path {
        /// The scene file (TOML).
        scene: PathBuf,
        /// A TOML file of [[camera_path]] tables (eye, target; optional up, fov_y), instead of the
        /// scene's own.
        #[arg(long)]
        cameras: Option<PathBuf>,
        /// The directory of the frames.
        #[arg(long)]
        out_dir: PathBuf,
        /// Also write a PNG preview per frame.
        #[arg(long)]
        png: bool,
        /// Also write the raw values per frame (.npy).
        #[arg(long)]
        raw: bool,
        #[command(flatten)]
        engine: EngineArgs,
        #[command(flatten)]
        ao: AoArgs,
        #[command(flatten)]
        size: SizeArgs,
        #[command(flatten)]
        warm: WarmArgs,
        #[command(flatten)]
        look: RenderLook,
    },
    /// Bake exact ambient occlusion (--mode ao) or soft shadows onto the mesh's vertices or
    /// faces (a PLY with a float `quality` and a grey colour, or a GLB), or into a lightmap.
    Bake {
        /// The scene file, or a bare mesh (.obj, .ply, .gltf, .glb) for ambient occlusion.
        scene: PathBuf,
        /// Output: per vertex or face a mesh, .ply (binary; `quality` and grey colour) or .glb
        /// (glTF: `_OCCLUSION`, `_ACCESSIBILITY` or `_IRRADIANCE` and `COLOR_0`); per texel an
        /// image, .exr (float channel `Y`) or .png (16-bit grey, linear).
        #[arg(long)]
        out: PathBuf,
        /// Per vertex (angle-weighted mean of the limits from its faces), per face (at the
        /// centroid) or per texel (a lightmap at texel centres, padded past chart borders).
        #[arg(long, value_enum, default_value = "vertex")]
        per: PerArg,
        /// Also write the values as float32 .npy ((vertices,), (faces,) or (H, W)).
        #[arg(long)]
        raw: Option<PathBuf>,
        #[command(flatten)]
        texel: TexelArgs,
        /// Ambient occlusion: bake the accessibility 1 − AO instead of the occlusion.
        #[arg(long)]
        complement: bool,
        #[command(flatten)]
        engine: EngineArgs,
        #[command(flatten)]
        ao: AoArgs,
        /// No summary line.
        #[arg(long)]
        quiet: bool,
    },
    /// Primary hits of the scene's camera, as a query file for `shade` (scan-line order).
    Queries {
        /// The scene file (TOML), with a [camera].
        scene: PathBuf,
        /// Output .npz with `triangle`, `position`, `normal` and `pixel` (i, j).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        size: SizeArgs,
        /// Keep every k-th hit only (in scan-line order).
        #[arg(long, default_value_t = 1)]
        stride: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
}

/// Image size overrides.
#[derive(Args, Clone, Copy, Debug)]
struct SizeArgs {
    /// Override the camera's image width.
    #[arg(long)]
    width: Option<u32>,
    /// Override the camera's image height.
    #[arg(long)]
    height: Option<u32>,
}

impl SizeArgs {
    /// The scene's camera with the size applied.
    fn camera(&self, scene: &Scene) -> Result<(linespace_scene::Camera, u32, u32), String> {
        let cam = scene.camera.clone().ok_or_else(|| format!("{}: the scene has no [camera]", scene.path.display()))?;
        let (w, h) = (self.width.unwrap_or(cam.width), self.height.unwrap_or(cam.height));
        if w == 0 || h == 0 {
            return Err("--width and --height must be positive".into());
        }
        Ok((cam, w, h))
    }
}

fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        eprintln!("linespace: internal error: {info}. This is a bug; please report it with the input.");
    }));
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("linespace: error: {msg}");
            ExitCode::FAILURE
        }
    }
}

fn set_threads(threads: Option<usize>) -> Result<(), String> {
    if let Some(n) = threads {
        if n == 0 {
            return Err("--threads must be at least 1".into());
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Render { scene, out, png, raw, engine, ao, size, look } => {
            ao.check(&engine)?;
            cmd_render(&scene, &out, png, raw, &engine, &ao, size, look)
        }
        Command::Path { scene, cameras, out_dir, png, raw, engine, ao, size, warm, look } => {
            ao.check(&engine)?;
            cmd_path(&scene, cameras, &out_dir, png, raw, &engine, &ao, size, look, warm)
        }
        Command::Bake { scene, out, per, raw, texel, complement, engine, ao, quiet } => {
            ao.check(&engine)?;
            cmd_bake(&scene, &out, per, raw.as_deref(), &texel, complement, &engine, &ao, quiet)
        }
        Command::Queries { scene, out, size, stride, threads } => cmd_queries(&scene, &out, size, stride, threads),
        Command::Shade { scene, queries, out, engine, ao } => {
            ao.check(&engine)?;
            cmd_shade(&scene, &queries, &out, &engine, &ao)
        }
    }
}

fn load(scene: &Path) -> Result<(Scene, SceneBvh, f64), String> {
    let scene = Scene::load(scene).map_err(|e| e.to_string())?;
    for w in &scene.warnings {
        eprintln!("linespace: warning: {w}");
    }
    let t = Instant::now();
    let bvh = SceneBvh::build_with_topology(&scene.triangles(), linespace_render::shade::has_plane);
    Ok((scene, bvh, t.elapsed().as_secs_f64()))
}

/// What the render writes besides the radiance.
#[derive(Args, Clone, Copy, Debug)]
struct RenderLook {
    /// Multiply by the diffuse colours (Kd) of the materials (OBJ usemtl + mtl files).
    #[arg(long)]
    albedo: bool,
    /// Also write one EXR layer per light (`light0.R`, …).
    #[arg(long)]
    layers: bool,
    /// No progress bar, no summary.
    #[arg(long)]
    quiet: bool,
}

/// One frame: the camera's hits shaded here, or on the Ray cluster when a driver is given
/// (then also the driver's statistics).
fn render_frame(
    scene: &Scene,
    bvh: &SceneBvh,
    frame: &CameraFrame,
    ao: Option<&AoOptions>,
    opts: &ShadeOptions,
    driver: Option<&mut ray::RayDriver>,
    frame_no: u64,
) -> Result<(Rendered, Option<serde_json::Value>), String> {
    let Some(d) = driver else {
        let img = match ao {
            Some(a) => linespace_render::image::render_ao(scene, bvh, frame, a, opts),
            None => linespace_render::image::render(scene, bvh, frame, opts),
        };
        return Ok((img, None));
    };
    let cq = linespace_render::image::camera_queries(scene, bvh, frame);
    let lights = if ao.is_some() { 0 } else { scene.lights.len() };
    let (values, st) = d.shade(&cq.queries, frame_no, cq.queries.len() * lights.max(1))?;
    let stats = linespace_render::ShadeStats {
        method: st["method"].as_str().unwrap_or("").into(),
        trees: st["trees"].as_u64().unwrap_or(0) as usize,
        ..Default::default()
    };
    Ok((linespace_render::image::assemble(frame, cq, &values, lights, stats), Some(st)))
}

/// The image files of a rendered frame: OpenEXR (radiance leaving a white — or, with
/// `--albedo`, coloured — Lambertian surface; per-light layers when asked; for AO 1 − AO), an
/// optional PNG preview and raw values.
fn write_images(scene: &Scene, out: &Path, png: Option<&Path>, raw: Option<&Path>, ao: bool, img: &Rendered, look: &RenderLook) -> Result<(), String> {
    let (w, h) = (img.width, img.height);
    if img.irradiance.iter().any(|v| !v.is_finite()) {
        return Err("internal error: non-finite pixel (please report)".into());
    }
    let albedo = |t: u32| if look.albedo && t != u32::MAX { scene.triangle_albedo(t as usize).map(|c| c as f32) } else { [1.0; 3] };
    if ao {
        let rgb: Vec<[f32; 3]> = img.irradiance.iter().zip(&img.triangle).map(|(&a, &t)| if t == u32::MAX { [0.0; 3] } else { albedo(t).map(|c| c * (1.0 - a)) }).collect();
        let channels = ["R", "G", "B"].iter().enumerate().map(|(c, n)| (n.to_string(), rgb.iter().map(|p| p[c]).collect())).collect();
        image_out::write_exr(out, w, h, channels)?;
        if let Some(p) = png {
            image_out::write_png_exposed(p, w, h, &rgb, 1.0)?;
        }
    } else {
        // Outgoing radiance of a Lambertian surface of the pixel's albedo: Kd / π · Σ L·E.
        let kd: Vec<[f32; 3]> = img.triangle.iter().map(|&t| albedo(t)).collect();
        let to_rgb = |e: &[f32]| -> Vec<[f32; 3]> { e.iter().zip(&kd).map(|(&e, k)| k.map(|c| c * e * std::f32::consts::FRAC_1_PI)).collect() };
        let radiance = to_rgb(&img.irradiance);
        let mut channels: Vec<(String, Vec<f32>)> = Vec::new();
        let mut push = |prefix: &str, rgb: &[[f32; 3]]| {
            for (c, name) in ["R", "G", "B"].iter().enumerate() {
                channels.push((format!("{prefix}{name}"), rgb.iter().map(|p| p[c]).collect()));
            }
        };
        push("", &radiance);
        if look.layers {
            for (l, e) in img.per_light.iter().enumerate() {
                push(&format!("light{l}."), &to_rgb(e));
            }
        }
        image_out::write_exr(out, w, h, channels)?;
        if let Some(p) = png {
            image_out::write_png(p, w, h, &radiance)?;
        }
    }
    if let Some(p) = raw {
        npy::write_atomic(p, &npy::npy_f32_bytes(&[h as usize, w as usize], &img.irradiance))?;
    }
    Ok(())
}

/// The `--stats` of a frame: the engine's (or the Ray driver's) statistics and the frame's.
fn frame_stats(scene: &Scene, img: &Rendered, ray_stats: Option<serde_json::Value>, ao: Option<&AoOptions>, bvh_seconds: f64) -> Result<serde_json::Value, String> {
    let mut v = match ray_stats {
        Some(v) => v,
        None => serde_json::to_value(&img.stats).map_err(|e| e.to_string())?,
    };
    let extra = serde_json::json!({
        "bvh_build_seconds": bvh_seconds,
        "primary_rays_seconds": img.primary_seconds,
        "scene_triangles": scene.triangle_count(),
        "width": img.width,
        "height": img.height,
    });
    let extra = match ao {
        Some(a) => with_ao_fields(a, extra),
        None => extra,
    };
    if let (Some(o), Some(e)) = (v.as_object_mut(), extra.as_object()) {
        o.extend(e.clone());
    }
    Ok(v)
}

#[allow(clippy::too_many_arguments)]
fn cmd_render(scene_path: &Path, out: &Path, png: Option<PathBuf>, raw: Option<PathBuf>, engine: &EngineArgs, ao: &AoArgs, size: SizeArgs, look: RenderLook) -> Result<(), String> {
    let start = Instant::now();
    let counter = Arc::new(linespace_render::Progress::default());
    let opts = engine.options(Some(counter.clone()))?;
    let (scene, bvh, bvh_seconds) = load(scene_path)?;
    let (cam, w, h) = size.camera(&scene)?;
    let ao_opts = if ao.mode == ModeArg::Ao { Some(ao.options(&scene)?) } else { None };
    if ao_opts.is_none() {
        need_lights(&scene)?;
    }
    let mut driver = engine.ray_driver(scene_path, &opts, ao_opts.as_ref(), false, None, look.quiet)?;
    let frame = CameraFrame::new(&cam, w, h);
    let per_pixel = if ao_opts.is_some() { 1 } else { scene.lights.len() as u64 };
    let bar = progress::Bar::start(look.quiet || driver.is_some(), counter, w as u64 * h as u64 * per_pixel);
    let result = render_frame(&scene, &bvh, &frame, ao_opts.as_ref(), &opts, driver.as_mut(), 1);
    bar.finish();
    let (img, ray_stats) = result?;
    write_images(&scene, out, png.as_deref(), raw.as_deref(), ao_opts.is_some(), &img, &look)?;
    write_stats_value(&engine.stats, frame_stats(&scene, &img, ray_stats, ao_opts.as_ref(), bvh_seconds)?, serde_json::json!({}))?;
    if !look.quiet {
        let what = match &ao_opts {
            Some(a) => format!("ambient occlusion {w}x{h} (δ = {})", a.delta),
            None => format!("{w}x{h}, {} lights", scene.lights.len()),
        };
        summary(&what, &img, start, out);
    }
    Ok(())
}

/// `linespace path`: the frames of a camera path, rendered in turn to numbered images, the
/// trees of whole receivers kept warm from frame to frame (exact soft shadows).
#[allow(clippy::too_many_arguments)]
fn cmd_path(scene_path: &Path, cameras: Option<PathBuf>, out_dir: &Path, png: bool, raw: bool, engine: &EngineArgs, ao: &AoArgs, size: SizeArgs, look: RenderLook, warm_opts: WarmArgs) -> Result<(), String> {
    let start = Instant::now();
    let opts = engine.options(None)?;
    let (scene, bvh, bvh_seconds) = load(scene_path)?;
    let cams = match &cameras {
        Some(f) => linespace_scene::scene::load_camera_path(f, scene.camera.as_ref()).map_err(|e| e.to_string())?,
        None => scene.camera_path.clone(),
    };
    if cams.is_empty() {
        return Err(format!("{}: no camera path: add [[camera_path]] tables (eye, target) to the scene, or give --cameras FILE", scene.path.display()));
    }
    let ao_opts = if ao.mode == ModeArg::Ao { Some(ao.options(&scene)?) } else { None };
    if ao_opts.is_none() {
        need_lights(&scene)?;
    }
    let warm = !warm_opts.no_warm && ao_opts.is_none() && opts.method == Method::Exact && opts.reuse;
    if let Some(b) = warm_opts.warm_budget_mb {
        if !(b > 0.0 && b.is_finite()) {
            return Err(format!("--warm-budget-mb must be positive, got {b}"));
        }
    }
    let budget = warm_opts.warm_budget_mb.map_or_else(linespace_render::warm::default_warm_budget, |m| (m * 1048576.0) as usize);
    let cache = Arc::new(linespace_render::warm::TreeCache::new(linespace_render::warm::DEFAULT_KEEP_FRAMES, budget));
    let mut driver = engine.ray_driver(scene_path, &opts, ao_opts.as_ref(), warm, warm_opts.warm_budget_mb, look.quiet)?;
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let mut frames = Vec::new();
    for (k, cam) in cams.iter().enumerate() {
        let t = Instant::now();
        let (w, h) = (size.width.unwrap_or(cam.width), size.height.unwrap_or(cam.height));
        if w == 0 || h == 0 {
            return Err("--width and --height must be positive".into());
        }
        let frame = CameraFrame::new(cam, w, h);
        let counter = Arc::new(linespace_render::Progress::default());
        let warm_k = warm.then(|| linespace_render::warm::Warm { cache: cache.clone(), frame: k as u64 + 1 });
        let opts_k = ShadeOptions { progress: Some(counter.clone()), warm: warm_k, ..opts.clone() };
        let per_pixel = if ao_opts.is_some() { 1 } else { scene.lights.len() as u64 };
        let bar = progress::Bar::start(look.quiet || driver.is_some(), counter, w as u64 * h as u64 * per_pixel);
        let result = render_frame(&scene, &bvh, &frame, ao_opts.as_ref(), &opts_k, driver.as_mut(), k as u64 + 1);
        bar.finish();
        let (img, ray_stats) = result?;
        let name = |ext: &str| out_dir.join(format!("frame_{k:04}.{ext}"));
        write_images(&scene, &name("exr"), png.then(|| name("png")).as_deref(), raw.then(|| name("npy")).as_deref(), ao_opts.is_some(), &img, &look)?;
        let mut st = frame_stats(&scene, &img, ray_stats, ao_opts.as_ref(), bvh_seconds)?;
        let seconds = t.elapsed().as_secs_f64();
        if let Some(o) = st.as_object_mut() {
            o.insert("frame".into(), k.into());
            o.insert("frame_seconds".into(), seconds.into());
            o.remove("per_tree");
        }
        if !look.quiet {
            let reused = st["trees_warm"].as_u64().unwrap_or(0);
            eprintln!("linespace: frame {k}: {w}x{h} in {seconds:.2} s ({} trees, {reused} warm) -> {}", st["trees"], name("exr").display());
        }
        frames.push(st);
    }
    let total = start.elapsed().as_secs_f64();
    let v = serde_json::json!({
        "frames": frames,
        "total_seconds": total,
        "warm": warm,
        "ray": engine.ray.is_some(),
        "scene_triangles": scene.triangle_count(),
    });
    write_stats_value(&engine.stats, v, serde_json::json!({}))?;
    if !look.quiet {
        eprintln!("linespace: {} frames in {total:.2} s{} -> {}", cams.len(), if warm { " (warm trees)" } else { "" }, out_dir.display());
    }
    Ok(())
}

/// Warm trees of `linespace path`.
#[derive(Args, Clone, Copy, Debug)]
struct WarmArgs {
    /// Build every frame's trees anew (by default the trees of whole receivers are kept from
    /// frame to frame: exact soft shadows, equal to a cold render to rounding).
    #[arg(long)]
    no_warm: bool,
    /// Memory bound of the warm trees in MiB (per process or Ray worker; default: a quarter of
    /// the machine's memory); past it the least recently used trees go first.
    #[arg(long)]
    warm_budget_mb: Option<f64>,
}

/// `extra` (a JSON object) with the ambient-occlusion settings added, for `--stats`.
fn with_ao_fields(a: &linespace_render::ao::AoOptions, mut extra: serde_json::Value) -> serde_json::Value {
    if let Some(o) = extra.as_object_mut() {
        o.insert("mode".into(), "ao".into());
        o.insert("delta".into(), a.delta.into());
        o.insert("falloff".into(), a.falloff.into());
        o.insert("hemisphere_rings".into(), a.rings.into());
        o.insert("depth_limit".into(), format!("{:?}", a.depth).to_lowercase().into());
        o.insert("weighting".into(), format!("{:?}", a.weighting).to_lowercase().into());
    }
    extra
}

/// The closing line of `render`: what was rendered, how long it took, where it went.
fn summary(what: &str, img: &Rendered, start: Instant, out: &Path) {
    eprintln!(
        "linespace: rendered {what}, in {:.2} s ({}; {} trees, primary rays {:.2} s) -> {}",
        start.elapsed().as_secs_f64(),
        img.stats.method,
        img.stats.trees,
        img.primary_seconds,
        out.display()
    );
}

fn cmd_queries(scene: &Path, out: &Path, size: SizeArgs, stride: usize, threads: Option<usize>) -> Result<(), String> {
    set_threads(threads)?;
    if stride == 0 {
        return Err("--stride must be positive".into());
    }
    let (scene, bvh, _) = load(scene)?;
    let (cam, w, h) = size.camera(&scene)?;
    let frame = linespace_render::camera::CameraFrame::new(&cam, w, h);
    let hits = linespace_render::camera::primary_hits(&scene, &bvh, &frame);
    let (mut tri, mut pos, mut nrm, mut pix) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let le = |v: &mut Vec<u8>, p: DVec3| v.extend(p.to_array().iter().flat_map(|c| c.to_le_bytes()));
    for (k, hit) in hits.iter().enumerate().filter_map(|(k, h)| h.map(|h| (k, h))).step_by(stride) {
        tri.extend((hit.triangle as i64).to_le_bytes());
        le(&mut pos, hit.position);
        le(&mut nrm, hit.normal);
        pix.extend(((k % w as usize) as i64).to_le_bytes());
        pix.extend(((k / w as usize) as i64).to_le_bytes());
    }
    let n = tri.len() / 8;
    npy::write_npz(
        out,
        &[
            ("triangle", "<i8", vec![n], tri),
            ("position", "<f8", vec![n, 3], pos),
            ("normal", "<f8", vec![n, 3], nrm),
            ("pixel", "<i8", vec![n, 2], pix),
        ],
    )?;
    eprintln!("linespace: {n} queries ({w}x{h}, stride {stride}) written to {}", out.display());
    Ok(())
}

fn cmd_shade(scene_path: &Path, queries: &Path, out: &Path, engine: &EngineArgs, ao: &AoArgs) -> Result<(), String> {
    let opts = engine.options(None)?;
    let (scene, bvh, bvh_seconds) = load(scene_path)?;
    let qs = load_queries(queries, &scene)?;
    let ao_opts = if ao.mode == ModeArg::Ao { Some(ao.options(&scene)?) } else { None };
    if ao_opts.is_none() {
        need_lights(&scene)?;
    }
    let mut driver = engine.ray_driver(scene_path, &opts, ao_opts.as_ref(), false, None, false)?;
    let lights = if ao_opts.is_some() { 1 } else { scene.lights.len() };
    let (values, stats) = match (&mut driver, &ao_opts) {
        (Some(d), _) => d.shade(&qs, 1, qs.len() * lights)?,
        (None, Some(a)) => {
            let (v, st) = linespace_render::ao::ambient_occlusion(&scene, &bvh, &qs, a, &opts);
            (v, serde_json::to_value(&st).map_err(|e| e.to_string())?)
        }
        (None, None) => {
            let (v, st) = linespace_render::shade(&scene, &bvh, &qs, &opts);
            (v, serde_json::to_value(&st).map_err(|e| e.to_string())?)
        }
    };
    if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
        return Err(format!("internal error: non-finite result at query {} (please report)", bad / lights));
    }
    let shape = if ao_opts.is_some() { vec![qs.len()] } else { vec![qs.len(), lights] };
    npy::write_atomic(out, &npy::npy_f32_bytes(&shape, &values))?;
    let extra = serde_json::json!({"bvh_build_seconds": bvh_seconds, "scene_triangles": scene.triangle_count()});
    let extra = match &ao_opts {
        Some(a) => with_ao_fields(a, extra),
        None => extra,
    };
    let (wall, method, trees) = (stats["wall_seconds"].as_f64().unwrap_or(0.0), stats["method"].as_str().unwrap_or("").to_string(), stats["trees"].clone());
    write_stats_value(&engine.stats, stats, extra)?;
    match &ao_opts {
        Some(a) => eprintln!("linespace: ambient occlusion at {} points (δ = {}) in {wall:.3} s ({method}, {trees} trees)", qs.len(), a.delta),
        None => eprintln!("linespace: shaded {} points × {} lights in {wall:.3} s ({method}, {trees} trees)", qs.len(), scene.lights.len()),
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_bake(scene_path: &Path, out: &Path, per: PerArg, raw: Option<&Path>, texel: &TexelArgs, complement: bool, engine: &EngineArgs, ao: &AoArgs, quiet: bool) -> Result<(), String> {
    use linespace_render::bake;
    let start = Instant::now();
    let counter = Arc::new(linespace_render::Progress::default());
    let opts = engine.options(Some(counter.clone()))?;
    let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let outputs: &[&str] = if per == PerArg::Texel { &["exr", "png"] } else { &["ply", "glb"] };
    if !ext.as_deref().is_some_and(|e| outputs.contains(&e)) {
        let what = if per == PerArg::Texel { "a lightmap is written as .exr or .png" } else { "the baked mesh is written as .ply or .glb" };
        return Err(format!("{}: {what}", out.display()));
    }
    let size = if per == PerArg::Texel { Some(parse_resolution(&texel.resolution)?) } else { None };
    let (scene, bvh, bvh_seconds) = load(scene_path)?;
    let ao_opts = if ao.mode == ModeArg::Ao { Some(ao.options(&scene)?) } else { None };
    if ao_opts.is_none() {
        need_lights(&scene)?;
    }
    if complement && ao_opts.is_none() {
        return Err("--complement is for --mode ao (accessibility = 1 − AO)".into());
    }
    // The bake's queries: per vertex, face, or texel of a lightmap in the mesh's UVs or new ones
    // (the lightmap's record, its UVs, and where the mesh with them goes).
    let mut texels: Option<(bake::Lightmap, Vec<[[f32; 2]; 3]>, Option<PathBuf>)> = None;
    let bq = match (per, size) {
        (PerArg::Texel, Some((w, h))) => {
            let (uv, generated) = lightmap_uv(&scene, scene_path, texel, w.max(h), quiet)?;
            let (bq, lightmap) = bake::texel_queries(&scene, &uv, None, w, h);
            if bq.queries.is_empty() {
                return Err(format!("{}: no texel centre of the {w}x{h} lightmap falls in a triangle's UVs (are the UVs inside [0, 1]?)", scene_path.display()));
            }
            let mesh_out = match (&texel.mesh_out, generated) {
                (Some(p), _) => Some(p.clone()),
                (None, true) => Some(out.with_extension("obj")),
                (None, false) => None,
            };
            texels = Some((lightmap, uv, mesh_out));
            bq
        }
        (PerArg::Vertex, _) => bake::bake_queries(&scene, bake::Per::Vertex, None),
        _ => bake::bake_queries(&scene, bake::Per::Face, None),
    };
    let mut driver = engine.ray_driver(scene_path, &opts, ao_opts.as_ref(), false, None, quiet)?;
    // A progress bar over the bake's (point, light) pairs (the engine sets the total; with
    // --ray the driver draws its own).
    let bar = progress::Bar::start(quiet || driver.is_some(), counter, bq.queries.len() as u64);
    let result = match &mut driver {
        None => {
            let (b, st) = bake::run_queries(&scene, &bvh, &bq, ao_opts.as_ref(), complement, &opts);
            (b, serde_json::to_value(&st).map_err(|e| e.to_string())?)
        }
        Some(d) => {
            let lights = if ao_opts.is_some() { 1 } else { scene.lights.len() };
            let (values, st) = d.shade(&bq.queries, 1, bq.queries.len() * lights)?;
            (bq.gather(&bake::per_query_values(&values, lights, complement)), st)
        }
    };
    bar.finish();
    let (mut baked, stats) = result;
    if let Some(bad) = baked.iter().position(|v| !v.is_finite()) {
        return Err(format!("internal error: non-finite baked value at {bad} (please report)"));
    }
    if let Some((lm, ..)) = &mut texels {
        bake::finish_lightmap(&mut baked, &bq, lm, texel.padding);
    }
    // Grey levels: the accessibility for AO; for shadows the value over the largest, gamma 1/2.2.
    let top = baked.iter().fold(0f32, |m, v| m.max(*v)).max(f32::MIN_POSITIVE);
    let grey: Vec<f32> = baked
        .iter()
        .map(|&v| match (&ao_opts, complement) {
            (Some(_), true) => v,
            (Some(_), false) => 1.0 - v,
            (None, _) => (v / top).powf(1.0 / 2.2),
        })
        .collect();
    let per_name = match per {
        PerArg::Vertex => "vertex",
        PerArg::Face => "face",
        PerArg::Texel => "texel",
    };
    let what = match &ao_opts {
        Some(a) => format!(
            "{} delta {} falloff {} weighting {}",
            if complement { "ambient accessibility (1 - AO)" } else { "ambient occlusion" },
            a.delta,
            a.falloff,
            format!("{:?}", a.weighting).to_lowercase()
        ),
        None => format!("soft shadows (sum of radiance x irradiance over {} lights)", scene.lights.len()),
    };
    let comment = format!("linespace bake: {what}, per {per_name}");
    let attr = match (&ao_opts, complement) {
        (Some(_), false) => "_OCCLUSION",
        (Some(_), true) => "_ACCESSIBILITY",
        (None, _) => "_IRRADIANCE",
    };
    match (&texels, ext.as_deref()) {
        (Some((lm, ..)), Some("exr")) => image_out::write_exr(out, lm.width, lm.height, vec![("Y".into(), baked.clone())])?,
        (Some((lm, ..)), _) => {
            // Linear 16-bit grey: AO (or accessibility) as is; shadows over the largest value.
            let scale = if ao_opts.is_some() { 1.0 } else { 1.0 / top };
            image_out::write_png_grey16(out, lm.width, lm.height, &baked.iter().map(|v| v * scale).collect::<Vec<_>>())?
        }
        (None, Some("ply")) => mesh_out::write_ply(out, &scene, &baked, &grey, per == PerArg::Vertex, &comment)?,
        (None, _) => mesh_out::write_glb(out, &scene, &baked, &grey, per == PerArg::Vertex, attr, &comment)?,
    }
    let shape: Vec<usize> = match &texels {
        Some((lm, ..)) => vec![lm.height as usize, lm.width as usize],
        None => vec![baked.len()],
    };
    if let Some(p) = raw {
        npy::write_atomic(p, &npy::npy_f32_bytes(&shape, &baked))?;
    }
    if let Some((_, uv, Some(m))) = &texels {
        mesh_out::write_obj_uv(m, &scene, uv, &comment)?;
        if !quiet {
            eprintln!("linespace: the mesh with the lightmap's UVs -> {}", m.display());
        }
    }
    let mut extra = serde_json::json!({"bvh_build_seconds": bvh_seconds, "scene_triangles": scene.triangle_count(), "bake_per": per_name, "bake_targets": baked.len(), "bake_missing": bq.missing});
    if let Some((lm, ..)) = &texels {
        extra["lightmap"] = serde_json::to_value(lm).map_err(|e| e.to_string())?;
    }
    let extra = match &ao_opts {
        Some(a) => with_ao_fields(a, extra),
        None => extra,
    };
    write_stats_value(&engine.stats, stats, extra)?;
    match &texels {
        Some((lm, ..)) => {
            let (without_uv, no_texel, uv_area) = (lm.triangles_without_uv, lm.triangles_without_texel, lm.uv_area);
            if without_uv > 0 {
                eprintln!("linespace: warning: {without_uv} triangles have no UVs and are not in the lightmap (--uv generate makes UVs for all)");
            }
            if no_texel > 0 {
                eprintln!("linespace: warning: {no_texel} triangles cover no texel centre (zero UV area, or smaller than a texel): their values come from the padding of their neighbours");
            }
            if uv_area > 1.0 + 1e-6 {
                eprintln!("linespace: warning: the UV charts overlap (their area is {uv_area:.3} of the unit square): texels shared by several triangles get their mean; --uv generate makes a lightmap atlas");
            }
        }
        None if bq.missing > 0 => {
            let what = if per == PerArg::Vertex { "vertices are in no triangle of non-zero area" } else { "faces have zero area" };
            eprintln!("linespace: warning: {} {what} and were baked 0", bq.missing);
        }
        None => {}
    }
    if !quiet {
        let targets = match &texels {
            Some((lm, ..)) => format!("a {}x{} lightmap", lm.width, lm.height),
            None => format!("{} {}", baked.len(), if per == PerArg::Vertex { "vertices" } else { "faces" }),
        };
        eprintln!("linespace: baked {what} on {targets} ({} queries) in {:.2} s -> {}", bq.queries.len(), start.elapsed().as_secs_f64(), out.display());
    }
    Ok(())
}

/// `N` or `WxH`, each 1 to `MAX_LIGHTMAP_SIDE`.
fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let max = linespace_render::bake::MAX_LIGHTMAP_SIDE;
    let bad = || format!("--resolution: expected N or WxH (1 to {max} texels), got '{s}'");
    let parts: Vec<&str> = s.split(['x', 'X']).collect();
    let nums: Vec<u32> = parts.iter().map(|p| p.trim().parse::<u32>().map_err(|_| bad())).collect::<Result<_, _>>()?;
    let (w, h) = match nums[..] {
        [n] => (n, n),
        [w, h] => (w, h),
        _ => return Err(bad()),
    };
    if !(1..=max).contains(&w) || !(1..=max).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// The lightmap's per-corner UVs and whether they were generated.
fn lightmap_uv(scene: &Scene, scene_path: &Path, texel: &TexelArgs, side: u32, quiet: bool) -> Result<(Vec<[[f32; 2]; 3]>, bool), String> {
    let mesh = &scene.mesh;
    let all = !mesh.uv.is_empty() && (0..mesh.triangles.len()).all(|t| mesh.has_uv(t) || !linespace_render::shade::has_plane(&scene.triangle(t)));
    match texel.uv {
        UvArg::Mesh if mesh.uv.is_empty() => Err(format!(
            "{}: the mesh has no UVs (OBJ vt, glTF TEXCOORD_0, PLY u v) for --per texel: use --uv generate (or auto) to make a lightmap atlas with xatlas",
            scene_path.display()
        )),
        UvArg::Mesh => Ok((mesh.uv.clone(), false)),
        UvArg::Auto if all => Ok((mesh.uv.clone(), false)),
        _ => {
            if !quiet {
                eprintln!("linespace: generating lightmap UVs with xatlas ({side}x{side}, padding {})", texel.padding);
            }
            atlas::generate_uv(scene, side, texel.padding).map(|uv| (uv, true))
        }
    }
}

/// Soft shadows need a light.
fn need_lights(scene: &Scene) -> Result<(), String> {
    if scene.lights.is_empty() {
        return Err(format!(
            "{}: the scene has no light: soft shadows need one (a [[light]] in a TOML scene, an area emitter in Mitsuba XML); --mode ao needs none",
            scene.path.display()
        ));
    }
    Ok(())
}

/// Read and check the query arrays; errors name the row.
fn load_queries(path: &Path, scene: &Scene) -> Result<Vec<Query>, String> {
    let rows = linespace_scene::npz::load_queries(path, scene.triangle_count())?;
    Ok(rows.into_iter().map(|(triangle, position, normal)| Query { triangle, position, normal }).collect())
}
