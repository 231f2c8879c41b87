"""Mitsuba 3 as a peer: the same scene, camera and quantities, estimated by sampling.

    import linespace, linespace.mitsuba as lm
    lm.set_variant()                      # llvm_ad_mono with libLLVM >= 16, else scalar_rgb (warned)
    scene = linespace.Scene.load("scenes/cornell/cornell.toml")
    img = lm.render(scene, spp=64)                     # radiance, as linespace's EXR
    ao = lm.render(scene, spp=64, integrator="ao")     # 1 - AO, as `render --mode ao`

`scene_dict` exports a linespace scene as a Mitsuba scene dictionary: every triangle white
two-sided diffuse (reflectance 1), each light a polygon mesh with an `area` emitter on its emitting side
(the side `(v1 - v0) x (v2 - v0)` points to) and the light's radiance, the scene's camera as a
`perspective` sensor (vertical field of view, box pixel filter). With the `direct` integrator
limited to emitter samples, Mitsuba then estimates the radiance linespace writes to its EXR,
(1/π) Σ L·E, except on geometric edges (Mitsuba's rays spread over the pixel, linespace's go
through its centre) and on the emitter itself (Mitsuba sees its radiance).

Mitsuba has no ambient-occlusion integrator: `register()` adds `linespace_ao`, which casts
cosine-weighted rays limited to δ from the first hit (normal turned towards the camera) and
returns 1 - AO like `linespace render --mode ao` (optionally weighted by 1 - sqrt(d/δ), the
`falloff` of linespace's [ao] table). It runs in every variant, vectorised in the LLVM ones.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Optional

import numpy as np

__all__ = ["set_variant", "scene_dict", "register", "render", "luminance", "AmbientOcclusionIntegrator"]


_LLVM_MIN = 16


def _llvm_candidates():
    """System libLLVM shared libraries of version >= 16, oldest first, as (version, path)."""
    import glob
    import re

    found = []
    for f in glob.glob("/usr/lib/*/libLLVM*.so*") + glob.glob("/usr/lib/llvm-*/lib/libLLVM*.so*") + glob.glob("/usr/local/lib/libLLVM*.so*"):
        m = re.search(r"llvm-(\d+)/", f) or re.search(r"libLLVM-?(\d+)", f)
        if m and int(m.group(1)) >= _LLVM_MIN:
            found.append((int(m.group(1)), f))
    return sorted(found)


def _loaded_llvm_version():
    """The major version of the libLLVM Dr.Jit loaded (at its import), or None without one."""
    import drjit as dr

    try:
        v = dr.detail.llvm_version()
    except Exception:
        return None
    major = int(v[0]) if v else -1
    return major if major > 0 else None


def set_variant(want: Optional[str] = None) -> str:
    """Set a Mitsuba variant and return its name: `want`, or `llvm_ad_mono` (vectorised) when
    Dr.Jit has loaded a libLLVM >= 16, else `scalar_rgb` with a warning saying how to get the
    fast variant.

    Dr.Jit loads libLLVM when it is first imported, from DRJIT_LIBLLVM_PATH or the system's
    default `libLLVM.so`. When Dr.Jit is not imported yet and DRJIT_LIBLLVM_PATH is unset, it is
    pointed at the newest system libLLVM-16..29 found. The LLVM variant is never chosen with
    an older libLLVM: Dr.Jit accepts libLLVM 15 and compiles its first small kernels, then
    aborts the whole process inside LLVM's instruction selection on a real one. Asking for an
    LLVM variant by name with such a libLLVM raises RuntimeError instead."""
    import os
    import sys
    import warnings

    if "drjit" not in sys.modules and "DRJIT_LIBLLVM_PATH" not in os.environ:
        good = _llvm_candidates()
        if good:
            os.environ["DRJIT_LIBLLVM_PATH"] = good[-1][1]
    import mitsuba as mi

    llvm = _loaded_llvm_version()
    how = ("install libLLVM 16 or later (Debian: apt-get install libllvm19) and set "
           "DRJIT_LIBLLVM_PATH to it, or let linespace.mitsuba.set_variant() find it, before "
           "mitsuba or drjit is first imported")
    if want:
        if want.startswith("llvm") and (llvm is None or llvm < _LLVM_MIN):
            have = "no libLLVM" if llvm is None else f"libLLVM {llvm}"
            raise RuntimeError(f"Mitsuba variant {want!r} needs libLLVM >= {_LLVM_MIN}; Dr.Jit has {have} "
                               f"(it would abort the process): {how}")
        mi.set_variant(want)
        return want
    if llvm is not None and llvm >= _LLVM_MIN:
        try:
            mi.set_variant("llvm_ad_mono")
            import drjit as dr

            dr.eval(dr.ones(mi.Float, 4))
            return "llvm_ad_mono"
        except Exception:
            pass
    have = "no libLLVM" if llvm is None else f"libLLVM {llvm}, too old"
    try:
        mi.set_variant("scalar_rgb")
    except Exception as e:
        raise RuntimeError(f"no usable Mitsuba variant (llvm_ad_mono needs libLLVM >= {_LLVM_MIN}, "
                           f"Dr.Jit has {have}; scalar_rgb failed: {e})") from e
    warnings.warn(f"linespace.mitsuba: using Mitsuba's scalar_rgb variant (slow), since Dr.Jit has {have}; "
                  f"for the vectorised llvm_ad_mono, {how}", RuntimeWarning, stacklevel=2)
    return "scalar_rgb"


def _mi():
    import mitsuba as mi

    if mi.variant() is None:
        raise RuntimeError("set a Mitsuba variant first, e.g. mitsuba.set_variant('llvm_ad_mono')")
    return mi


def _mesh(mi, name: str, vertices: np.ndarray, faces: np.ndarray, bsdf, emitter=None):
    props = mi.Properties()
    props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    m = mi.Mesh(name, len(vertices), len(faces), props=props)
    params = mi.traverse(m)
    # The buffers' own array types (Dr.Jit arrays in vectorised variants, dynamic arrays in
    # scalar ones).
    for key, a in (("vertex_positions", np.float32(vertices)), ("faces", np.uint32(faces))):
        params[key] = type(params[key])(np.ascontiguousarray(a).ravel())
    params.update()
    return m


def scene_dict(
    scene,
    spp: int = 64,
    width: Optional[int] = None,
    height: Optional[int] = None,
    integrator: str = "direct",
    delta: Optional[float] = None,
    falloff: Optional[bool] = None,
    seed: int = 0,
    sampler: str = "stratified",
) -> Dict[str, Any]:
    """A Mitsuba scene dictionary for `mitsuba.load_dict`, from a `linespace.Scene`.

    `integrator`: "direct" (emitter samples only, one per pixel sample: `spp` shadow rays per
    pixel) or "ao" (the `linespace_ao` integrator of this module, `spp` rays per pixel; `delta`
    and `falloff` default to the scene's [ao] table; the lights are left out, as they are not
    geometry for linespace). The scene needs a camera. `sampler`: a Mitsuba sampler plugin;
    `stratified` (jittered, like linespace's stochastic baseline) rounds the sample count up to
    a square, so use squares. Triangles lying in a light's plane inside its polygon (the
    light's own quad kept in a mesh) are left out with the direct integrator: linespace drops
    them as occluders, while Mitsuba's shadow rays would hit them at their ends.
    """
    mi = _mi()
    cam = scene.camera
    if cam is None:
        raise ValueError(f"{scene.path}: the scene has no camera")
    w = int(width or cam["width"])
    h = int(height or cam["height"])
    # Two-sided: linespace shades the side of a triangle its query faces (Mitsuba's diffuse BSDF
    # alone is black from behind).
    white = mi.load_dict({"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}})
    d: Dict[str, Any] = {"type": "scene"}
    faces = np.asarray(scene.faces)
    if integrator == "direct" and len(faces):
        faces = faces[~_in_light_polygons(np.asarray(scene.vertices), faces, scene.lights)]
    if len(faces):
        d["mesh"] = _mesh(mi, "mesh", np.asarray(scene.vertices), faces, white)
    # The lights are not geometry for linespace; they are left out of the AO scene.
    for i, light in enumerate(scene.lights if integrator == "direct" else []):
        v = np.asarray(light["vertices"], dtype=np.float64)
        fan = np.array([[0, k, k + 1] for k in range(1, len(v) - 1)], dtype=np.uint32)
        L = float(light["radiance"])
        emitter = mi.load_dict({"type": "area", "radiance": {"type": "rgb", "value": [L, L, L]}})
        black = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}})
        d[f"light{i}"] = _mesh(mi, f"light{i}", v, fan, black, emitter)
    if integrator == "direct":
        d["integrator"] = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
    elif integrator == "ao":
        register()
        ao = scene.ao or {}
        dl = delta if delta is not None else ao.get("delta")
        if dl is None:
            raise ValueError(f"{scene.path}: ambient occlusion needs a delta (an [ao] table or delta=)")
        if not (float(dl) > 0 and math.isfinite(float(dl))):
            raise ValueError(f"delta must be positive and finite, got {dl}")
        fo = falloff if falloff is not None else bool(ao.get("falloff", False))
        d["integrator"] = {"type": "linespace_ao", "delta": float(dl), "falloff": fo}
    else:
        raise ValueError(f"integrator must be 'direct' or 'ao', got {integrator!r}")
    d["sensor"] = {
        "type": "perspective",
        "fov": float(cam["fov_y"]),
        "fov_axis": "y",
        "to_world": mi.ScalarTransform4f.look_at(origin=cam["eye"], target=cam["target"], up=cam["up"]),
        "sampler": {"type": sampler, "sample_count": int(spp), "seed": int(seed)},
        "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"}},
    }
    return d


def _in_light_polygons(vertices: np.ndarray, faces: np.ndarray, lights) -> np.ndarray:
    """Triangles whose vertices lie in a light's plane and whose centroid is inside it."""
    out = np.zeros(len(faces), bool)
    tri = vertices[faces]  # (F, 3, 3)
    for light in lights:
        v = np.asarray(light["vertices"], dtype=np.float64)
        n = np.cross(v[1] - v[0], v[2] - v[0])
        n /= np.linalg.norm(n)
        size = max(np.linalg.norm(v - v.mean(axis=0), axis=1).max(), 1e-300)
        planar = (np.abs((tri - v[0]) @ n) <= 1e-6 * size).all(axis=1)
        c = tri.mean(axis=1)
        inside = planar.copy()
        for i in range(len(v)):
            e = v[(i + 1) % len(v)] - v[i]
            inside &= (np.cross(e, c - v[i]) @ n) >= 0
        out |= inside
    return out


def luminance(img) -> np.ndarray:
    """A rendered Mitsuba image as a (height, width) float64 array (mean of RGB channels; the
    scenes exported here are grey, so the channels agree)."""
    a = np.asarray(img, dtype=np.float64)
    if a.ndim == 3:
        a = a[..., :3].mean(axis=2) if a.shape[2] >= 3 else a[..., 0]
    return a


def render(scene, spp: int = 64, **kwargs) -> np.ndarray:
    """Render `scene_dict(scene, spp, **kwargs)` with Mitsuba; returns a (height, width) array."""
    mi = _mi()
    s = mi.load_dict(scene_dict(scene, spp=spp, **kwargs))
    return luminance(mi.render(s, spp=spp))


_REGISTERED = False


def register() -> None:
    """Register the `linespace_ao` integrator with Mitsuba (once per variant)."""
    global _REGISTERED
    mi = _mi()
    if _REGISTERED:
        return
    mi.register_integrator("linespace_ao", lambda props: AmbientOcclusionIntegrator(props))
    _REGISTERED = True


class _Lazy(type):
    """Build the integrator class against the active variant on first use."""

    _cls = None

    def __call__(cls, props):
        import mitsuba as mi
        import drjit as dr

        if _Lazy._cls is None or _Lazy._cls[0] != mi.variant():
            class AO(mi.SamplingIntegrator):
                def __init__(self, props):
                    super().__init__(props)
                    self.delta = float(props.get("delta", 1.0))
                    self.falloff = bool(props.get("falloff", False))
                    if not (self.delta > 0 and math.isfinite(self.delta)):
                        raise ValueError(f"linespace_ao: delta must be positive and finite, got {self.delta}")

                def sample(self, scene, sampler, ray, medium=None, active=True):
                    si = scene.ray_intersect(ray, active)
                    hit = active & si.is_valid()
                    # The geometric normal on the camera's side.
                    n = dr.select(dr.dot(si.n, ray.d) < 0, si.n, -si.n)
                    frame = mi.Frame3f(n)
                    wl = mi.warp.square_to_cosine_hemisphere(sampler.next_2d())
                    d = frame.to_world(wl)
                    r = si.spawn_ray(d)
                    r.maxt = self.delta
                    if self.falloff:
                        s2 = scene.ray_intersect(r, hit)
                        occ = dr.select(s2.is_valid(), 1.0 - dr.sqrt(dr.minimum(s2.t / self.delta, 1.0)), 0.0)
                    else:
                        occ = dr.select(scene.ray_test(r, hit), 1.0, 0.0)
                    v = dr.select(hit, 1.0 - occ, 0.0)
                    return mi.Spectrum(v), hit, []

                def aov_names(self):
                    return []

                def to_string(self):
                    return f"linespace_ao[delta={self.delta}, falloff={self.falloff}]"

            _Lazy._cls = (mi.variant(), AO)
        return _Lazy._cls[1](props)


class AmbientOcclusionIntegrator(metaclass=_Lazy):
    """The `linespace_ao` Mitsuba integrator: `AmbientOcclusionIntegrator(props)` builds it for
    the active variant (properties `delta`, `falloff`). Use through `register()`."""
