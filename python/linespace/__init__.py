"""linespace: exact, analytic visibility in Plücker space.

Noise-free soft shadows from polygonal area lights and exact ambient occlusion, computed per
point from the exact visible part of the light (or of the surrounding geometry), with the
coherence between neighbouring points exploited by lazily grown BSP trees in line space.

Conventions (see ARCHITECTURE.md of the project):

- Triangles are indexed in file order (meshes concatenated in the order listed, polygons
  fan-split ``(v0, vk, vk+1)``); ``Scene.faces`` gives them.
- A light is a convex planar polygon emitting, one-sided, towards ``(v1 - v0) x (v2 - v0)``,
  a uniform Lambertian emitter of the given radiance.
- A query's normal only picks the side of its triangle; irradiance is for the triangle's
  geometric normal on that side.
- Irradiance values are ``radiance x irradiance``; the radiance leaving a white Lambertian
  surface is that over pi. Ambient occlusion is 0 (open) to 1 (occluded within delta).

Everything runs in the Rust core with the GIL released; Ctrl-C interrupts a long call.
"""

from ._linespace import Scene, SceneError, __version__, default_tree_budget, ray_tracer

__all__ = ["Scene", "SceneError", "__version__", "default_tree_budget", "ray_tracer"]
