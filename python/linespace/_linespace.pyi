"""Type stubs of the native module (the Rust core through PyO3)."""

import os
from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
PathLike = Union[str, "os.PathLike[str]"]

class SceneError(ValueError):
    """A scene or mesh file could not be read; the message names the file and the line or
    element."""

class LightDict(TypedDict):
    vertices: npt.NDArray[np.float64]
    radiance: float

class CameraDict(TypedDict, total=False):
    eye: Sequence[float]
    target: Sequence[float]
    up: Sequence[float]
    fov_y: float
    width: int
    height: int

class AoDict(TypedDict, total=False):
    delta: float
    falloff: bool
    hemisphere: int
    depth_limit: Literal["sphere", "polygon"]

def default_tree_budget() -> int:
    """The default memory budget of one tree in bytes (it depends on the machine)."""

def ray_tracer() -> Literal["embree", "bvh"]:
    """Which ray tracer the stochastic baselines use: Embree 3 when it was found at build time,
    else the built-in BVH."""

class Scene:
    """A scene ready to shade: triangles, lights, an optional camera and AO settings, and a BVH
    over the triangles (built once, at load).

    Units are the scene's. Triangle indices follow the file order (see ``faces``). Every
    computing method releases the GIL, runs on ``threads`` worker threads (default: all cores),
    can be interrupted with Ctrl-C (``KeyboardInterrupt``), and gives the same result for any
    thread count. Bad arguments raise ``ValueError`` naming the argument (and the row, for
    query arrays).
    """

    @staticmethod
    def load(path: PathLike) -> "Scene":
        """Load a scene: TOML (``.toml``), Mitsuba 3 XML (``.xml``: obj/ply/rectangle/cube
        shapes, area emitters, a perspective sensor), or a bare mesh (``.obj``, ``.obj.gz``,
        ``.ply``, ``.ply.gz``, ``.gltf``, ``.glb``; no lights, a glTF camera if any).

        Raises ``FileNotFoundError`` for a missing file and ``SceneError`` (a ``ValueError``)
        naming the file and line or element for a malformed one. Content that is skipped
        (unsupported elements) is reported as ``UserWarning``s and kept in ``warnings``.
        """

    @staticmethod
    def from_arrays(
        vertices: ArrayLike,
        faces: ArrayLike,
        lights: Optional[Sequence[Union[Dict[str, Any], ArrayLike]]] = None,
        camera: Optional[CameraDict] = None,
        ao: Optional[AoDict] = None,
    ) -> "Scene":
        """Build a scene from arrays.

        Parameters
        ----------
        vertices : (V, 3) float array of positions.
        faces : (F, 3) integer array of vertex indices (triangle i is row i).
        lights : list of ``{"vertices": (k, 3), "radiance": float}`` (radiance defaults to 1)
            or bare (k, 3) arrays: convex planar polygons emitting towards
            ``(v1 - v0) x (v2 - v0)``.
        camera : ``{"eye", "target", "up"=(0, 1, 0), "fov_y"=45 (vertical, degrees),
            "width"=640, "height"=480}``.
        ao : ``{"delta", "falloff"=False, "hemisphere"=1, "depth_limit"="sphere"}``.
        """

    def irradiance(
        self,
        triangle: ArrayLike,
        position: ArrayLike,
        normal: ArrayLike,
        *,
        light: Optional[int] = None,
        method: Literal["exact", "stochastic"] = "exact",
        samples: Optional[int] = None,
        reuse: bool = True,
        seed: int = 0,
        threads: Optional[int] = None,
        backface_culling: bool = False,
        tree_budget_mb: Optional[float] = None,
        occluders: Literal["triangles", "silhouettes", "auto"] = "auto",
        units: Optional[ArrayLike] = None,
        warm: bool = False,
        frame: Optional[int] = None,
        direct_points: Optional[int] = None,
        cull_closed: bool = True,
    ) -> npt.NDArray[np.float32]:
        """Irradiance from each light at query points.

        Parameters
        ----------
        triangle : (N,) integer triangle indices the points lie on.
        position : (N, 3) points (projected onto their triangle's plane). A point on the
            triangle's boundary (a vertex, an edge), or where an occluder touches it (the foot
            of a wall, a neighbouring face sharing the vertex), gets the limit of the value
            from the triangle's interior, towards its centroid: what the surface shows next to
            it (the point is moved 1e-7 of the configuration's size inside; ARCHITECTURE.md).
        normal : (N, 3) normals; only their side of the triangle matters.
        light : one light's index (the result then has L = 1), or None for all.
        method : "exact" (line-space BSP trees) or "stochastic" (shadow rays).
        samples : shadow rays per point and light for "stochastic" (default 256).
        reuse : keep each tree between the points of its triangle (False: reset per point,
            to measure what coherence buys; same result).
        seed : seed of the trees' random choices and of the samples.
        tree_budget_mb : memory budget per tree, within and between queries; past it the tree
            restarts (still exact).
        occluders : "triangles" (every edge of every occluder is a hyperplane, the thesis),
            "silhouettes" (occluders as meshes: only the edges that can be visual events for
            the light or the tree's points) or "auto" (per tree: silhouettes where few edges
            can be events, else triangles; the default); same values to rounding. Exact
            method only.
        units : indices into ``plan(...)["light"]``: shade only those work units (the other
            entries are 0; the units' entries are the whole call's, bit for bit).
        warm : keep the trees of whole receivers in the scene's cache for the next call (a
            camera path's next frame); values agree with a cold call to rounding.
        frame : the frame number of a warm call (default: the last + 1); trees unused for
            more than ``keep_frames`` frames are dropped (``warm_trees``).
        direct_points : tiles of at most this many points (default 8) are answered without
            a tree: the light minus the cone through each candidate occluder, exact to
            rounding (0: every tile grows a tree, as in the thesis). Also in ``render``,
            ``plan``, ``shade_part`` and ``bake`` (soft shadows).
        cull_closed : such points skip the back faces of closed surfaces they and the light
            lie outside of (False: every candidate is subtracted); same values.

        Returns
        -------
        float32 (N, L): radiance x irradiance (divide by pi for the radiance leaving a white
        Lambertian surface).
        """

    def ambient_occlusion(
        self,
        triangle: ArrayLike,
        position: ArrayLike,
        normal: ArrayLike,
        *,
        delta: Optional[float] = None,
        falloff: Optional[bool] = None,
        method: Literal["exact", "stochastic", "aov"] = "exact",
        samples: Optional[int] = None,
        hemisphere: Optional[int] = None,
        depth_limit: Optional[Literal["sphere", "polygon"]] = None,
        weighting: Optional[Literal["cosine", "uniform"]] = None,
        reuse: bool = True,
        seed: int = 0,
        threads: Optional[int] = None,
        backface_culling: bool = False,
        tree_budget_mb: Optional[float] = None,
        units: Optional[ArrayLike] = None,
    ) -> npt.NDArray[np.float32]:
        """Ambient occlusion at query points: the cosine-weighted fraction of the hemisphere
        whose first hit lies within ``delta`` (0 open, 1 occluded), weighted by
        ``1 - sqrt(d / delta)`` with ``falloff``. Settings default to the scene's ``ao``.
        ``weighting="uniform"`` counts directions uniformly (the fraction of the hemisphere's
        directions that hit within delta) instead of by Lambert's cosine.
        Points on their triangle's vertices or edges, or touched by an occluder, get the limit
        from the triangle's interior, as in ``irradiance`` (a floor's corner between two walls
        reads 0.75, not the 0 of the literal point that sees both walls edge on).

        Returns float32 (N,).
        """

    def visible_light(
        self,
        point: ArrayLike,
        normal: ArrayLike,
        light: int = 0,
        *,
        triangle: Optional[int] = None,
        backface_culling: bool = False,
    ) -> List[npt.NDArray[np.float64]]:
        """The exact visible part of a light from one point: convex polygons, each a float64
        (k, 3) array of vertices in the light's plane, counter-clockwise about its emitting
        normal. The light is first clipped to the point's upper half-space (``normal``).

        With ``triangle``, the point is a query on that triangle, as in ``irradiance`` (the
        Lambert integral of the fragments times the radiance equals the irradiance returned,
        and a point on the triangle's boundary is moved inside as there); without, a free
        point, taken literally.
        """

    def render(
        self,
        mode: Literal["shadows", "ao"] = "shadows",
        *,
        width: Optional[int] = None,
        height: Optional[int] = None,
        method: Literal["exact", "stochastic", "aov"] = "exact",
        samples: Optional[int] = None,
        delta: Optional[float] = None,
        falloff: Optional[bool] = None,
        hemisphere: Optional[int] = None,
        depth_limit: Optional[Literal["sphere", "polygon"]] = None,
        weighting: Optional[Literal["cosine", "uniform"]] = None,
        reuse: bool = True,
        seed: int = 0,
        threads: Optional[int] = None,
        backface_culling: bool = False,
        tree_budget_mb: Optional[float] = None,
        occluders: Literal["triangles", "silhouettes", "auto"] = "auto",
        camera: Optional[Dict[str, Any]] = None,
        warm: bool = False,
        frame: Optional[int] = None,
        direct_points: Optional[int] = None,
        cull_closed: bool = True,
    ) -> npt.NDArray[np.float32]:
        """Render the camera's view with one primary ray per pixel centre: float32 (H, W).

        ``camera`` (eye, target, optional up and fov_y) renders another view than the scene's
        (its size defaults to the scene camera's). ``warm`` / ``frame`` as in ``irradiance``
        (soft shadows): rendering a camera path frame after frame with ``warm=True`` reuses
        the trees of the receivers the frames share.

        "shadows": sum over lights of radiance x irradiance (0 on the background; /pi gives
        the radiance of a white Lambertian surface, as the CLI's EXR). "ao": the ambient
        occlusion (0 on the background). Same values as ``linespace render --raw``.
        """

    def camera_queries(
        self, *, width: Optional[int] = None, height: Optional[int] = None, threads: Optional[int] = None,
        camera: Optional[Dict[str, Any]] = None,
    ) -> Dict[str, npt.NDArray[Any]]:
        """The camera's primary hits as queries, in scan-line order without the background:
        ``triangle`` (N,) int64, ``position`` (N, 3), ``normal`` (N, 3) float64, ``pixel``
        (N, 2) int64 (column, row). The same arrays as ``linespace queries``."""

    def plan(
        self,
        triangle: ArrayLike,
        position: ArrayLike,
        normal: ArrayLike,
        *,
        mode: Literal["shadows", "ao"] = "shadows",
        **options: Any,
        direct_points: Optional[int] = None,
        cull_closed: bool = True,
    ) -> Dict[str, npt.NDArray[Any]]:
        """The work units of the call ``irradiance`` (mode "shadows") or ``ambient_occlusion``
        (mode "ao") would make with these queries and options: per unit ``light``, ``points``
        (entries), ``cost`` (points x (1 + candidate occluders of the receiver's shaft)),
        ``key`` (names the same receiver in other frames) and ``splittable``; and ``unit_of``,
        the unit of each flat output entry. For distributed runs (``linespace.distributed``)."""

    def shade_part(
        self,
        triangle: ArrayLike,
        position: ArrayLike,
        normal: ArrayLike,
        *,
        mode: Literal["shadows", "ao"] = "shadows",
        units: Optional[ArrayLike] = None,
        pieces: Optional[ArrayLike] = None,
        **options: Any,
        direct_points: Optional[int] = None,
        cull_closed: bool = True,
    ) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float32]]:
        """A part of a call: the entries (flat indices into its (N, L) or (N,) output) and
        values of work units ``units`` and unit parts ``pieces`` (rows (unit, j, m): the
        unit's tiles p with p % m == j), bit for bit the whole call's. The queries'
        preparation is kept for the next part of the same call."""

    def bake(
        self,
        mode: Literal["ao", "shadows"] = "ao",
        *,
        per: Literal["vertex", "face", "texel"] = "vertex",
        complement: bool = False,
        resolution: Union[int, Tuple[int, int], None] = None,
        padding: int = 4,
        uv: Optional[npt.ArrayLike] = None,
        triangles: Optional[npt.ArrayLike] = None,
        **options: Any,
        direct_points: Optional[int] = None,
        cull_closed: bool = True,
    ) -> npt.NDArray[np.float32]:
        """Exact values on the mesh: float32 (V,) per vertex, (F,) per face or (H, W) per
        texel. "ao": the occlusion (``complement``: the accessibility 1 - AO); "shadows": sum
        of radiance x irradiance. Per face: at the centroid, on the winding normal's side. Per
        vertex: the angle-weighted mean over its faces of the limit at the vertex from each
        face's interior (vertices at the same position are one). Per texel: a lightmap of
        ``resolution`` (N or (W, H), default 1024) in per-corner ``uv`` ((F, 3, 2), origin
        top-left; default the mesh's own, ``Scene.uv``): texel centres inside a triangle's UV
        image take the exact value there, ``padding`` rounds fill past the chart borders.
        ``triangles`` restricts the bake to those faces. Options as in ``ambient_occlusion``
        / ``irradiance``; the values of ``linespace bake``."""

    @property
    def warm_stats(self) -> Optional[Dict[str, Any]]:
        """The warm tree cache's counters (frame, reused, built, evicted_age, evicted_budget,
        cleared, trees, bytes, keep_frames, budget_bytes), or None before any warm call."""

    def warm_trees(self, *, keep_frames: int = 2, budget_mb: Optional[float] = None) -> None:
        """Set up (or reset) the warm tree cache: trees unused for more than ``keep_frames``
        frames are dropped; past ``budget_mb`` (default a quarter of the machine's memory)
        the least recently used go first."""

    @property
    def stats(self) -> Optional[Dict[str, Any]]:
        """Statistics of the last call (trees, time split, memory, counters), as ``--stats``."""
    @property
    def vertices(self) -> npt.NDArray[np.float64]:
        """(V, 3) vertex positions."""
    @property
    def faces(self) -> npt.NDArray[np.int64]:
        """(F, 3) vertex indices, row i = triangle i."""
    @property
    def uv(self) -> Optional[npt.NDArray[np.float32]]:
        """(F, 3, 2) texture coordinates per triangle corner, origin top-left (OBJ/PLY v
        flipped), NaN for triangles without; None when the mesh has none."""
    @property
    def triangle_count(self) -> int: ...
    @property
    def lights(self) -> List[LightDict]: ...
    @property
    def camera(self) -> Optional[Dict[str, Any]]: ...
    @property
    def ao(self) -> Optional[Dict[str, Any]]: ...
    @property
    def warnings(self) -> List[str]:
        """What the files held that was skipped (also issued as UserWarnings at load)."""
    @property
    def path(self) -> str: ...
