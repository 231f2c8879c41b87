"""Differential property tests (Hypothesis, derandomized: the same examples every run): the
exact engine, through the Python package, against the independent references on generated
triangle soups and lights — soft shadows against the exact polygon-boolean reference, ambient
occlusion against Monte Carlo.

Coordinates are drawn on a coarse grid part of the time, so that the generated scenes are full
of exact coincidences (shared vertices, coplanar and collinear occluders, occluders touching the
receiver or the light's plane, points on shadow boundaries) — the cases that decide topology.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import linespace

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "reference"))
import ao_reference  # noqa: E402
import boundary  # noqa: E402
import exact_reference as ref  # noqa: E402

PROFILE = settings(derandomize=True, deadline=None, suppress_health_check=list(HealthCheck), database=None)

FLOOR = np.array([[-3.0, 0.0, -3.0], [-3.0, 0.0, 3.0], [3.0, 0.0, 3.0]])


def coord(lo, hi):
    """A float in [lo, hi]: on a 1/8 grid half the time, anywhere otherwise."""
    grid = st.integers(int(lo * 8), int(hi * 8)).map(lambda k: k / 8.0)
    return st.one_of(grid, st.floats(lo, hi, allow_nan=False, allow_infinity=False))


def point(lo=(-1.5, -0.3, -1.5), hi=(1.5, 2.3, 1.5)):
    return st.tuples(*(coord(a, b) for a, b in zip(lo, hi)))


triangles = st.lists(st.tuples(point(), point(), point()), min_size=0, max_size=14)


@st.composite
def lights(draw):
    """A convex planar light above the floor, emitting down: a regular k-gon (k = 3..7),
    stretched, rotated, possibly tilted, or a long thin quad."""
    k = draw(st.integers(3, 7))
    cx, cz = draw(coord(-0.8, 0.8)), draw(coord(-0.8, 0.8))
    h = draw(coord(1.2, 2.5))
    sx, sz = draw(st.floats(0.05, 1.0)), draw(st.floats(0.02, 1.0))
    rot = draw(st.floats(0, np.pi))
    tilt = draw(st.sampled_from([0.0, 0.0, 0.3, -0.5]))
    a = -np.arange(k) * 2 * np.pi / k  # clockwise seen from above: emits down
    u, w = np.cos(a) * sx, np.sin(a) * sz
    x = cx + u * np.cos(rot) - w * np.sin(rot)
    z = cz + u * np.sin(rot) + w * np.cos(rot)
    y = h + tilt * (x - cx)
    return np.stack([x, y, z], axis=1)


def nondegenerate(tris):
    out = []
    for t in tris:
        t = np.array(t, dtype=float)
        n = np.linalg.norm(np.cross(t[1] - t[0], t[2] - t[0]))
        if n > 1e-9 * max(np.sum((t[1] - t[0]) ** 2), np.sum((t[2] - t[0]) ** 2), 1e-300):
            out.append(t)
    return out


def scene_of(tris, light=None):
    all_tris = [FLOOR] + list(tris)
    v = np.concatenate(all_tris)
    f = np.arange(len(v)).reshape(-1, 3)
    lights = [{"vertices": light, "radiance": 1.0}] if light is not None else None
    return linespace.Scene.from_arrays(v, f, lights=lights)


def contact_points(tris, lo, hi, limit=2):
    """Points of the floor where generated occluders touch it (their edges crossing y = 0, or
    vertices on it) inside [lo, hi]², and one point on the floor triangle's edge x = z: the
    points whose value is the limit from the floor's interior (issue: vertex and edge values)."""
    out = [(0.37 * hi, 0.0, 0.37 * hi)]
    for t in tris:
        t = np.array(t, dtype=float)
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            if a[1] == 0.0:
                p = a
            elif a[1] * b[1] < 0:
                p = a + (b - a) * (a[1] / (a[1] - b[1]))
            else:
                continue
            if lo <= p[0] <= hi and lo <= p[2] <= hi and len(out) <= limit:
                out.append((float(p[0]), 0.0, float(p[2])))
    return out


points_on_floor = st.lists(st.tuples(coord(-1.5, 1.5), coord(-1.5, 1.5)), min_size=1, max_size=6)


@settings(PROFILE, max_examples=200)
@given(tris=triangles, light=lights(), pts=points_on_floor)
def test_soft_shadows_match_the_exact_reference(tris, light, pts):
    s = scene_of(tris, light)
    x = np.array([[px, 0.0, pz] for px, pz in pts] + contact_points(tris, -1.5, 1.5))
    n = np.tile([0.0, 1.0, 0.0], (len(x), 1))
    got = s.irradiance(np.zeros(len(x), dtype=np.int64), x, n)[:, 0].astype(float)
    # The silhouette engine (grid coordinates make shared edges between the soup's triangles).
    sil = s.irradiance(np.zeros(len(x), dtype=np.int64), x, n, occluders="silhouettes")[:, 0].astype(float)
    occ = np.array(nondegenerate(tris)).reshape(-1, 3, 3)
    everything = np.array([FLOOR] + [np.array(t, dtype=float) for t in tris]).reshape(-1, 3, 3)
    for k in range(len(x)):
        assert abs(sil[k] - got[k]) <= 1e-6 * max(abs(got[k]), 1e-3) + 1e-7, (k, x[k], got[k], sil[k])
        # A point where an occluder touches the floor is answered as the limit from inside.
        xk = boundary.interior_point(everything, 0, x[k], boundary.shadow_size([light], x[k]))
        want = ref.irradiance_factor(occ, light, xk, n[k])
        free = ref.irradiance_factor(occ[:0], light, xk, n[k])
        # float32 output; the reference's band rule and the engine's agree up to rounding.
        assert abs(got[k] - want) <= 2e-6 * max(free, 1e-3) + 1e-7, (k, x[k], got[k], want, free)


@settings(PROFILE, max_examples=40)
@given(
    tris=st.lists(st.tuples(point((-1, -0.3, -1), (1, 1.2, 1)), point((-1, -0.3, -1), (1, 1.2, 1)), point((-1, -0.3, -1), (1, 1.2, 1))), max_size=10),
    pts=st.lists(st.tuples(coord(-0.6, 0.6), coord(-0.6, 0.6)), min_size=1, max_size=3),
    delta=st.sampled_from([0.25, 0.5, 1.0]),
    falloff=st.booleans(),
)
def test_ambient_occlusion_matches_monte_carlo(tris, pts, delta, falloff):
    s = scene_of(tris)
    x = np.array([[px, 0.0, pz] for px, pz in pts] + contact_points(tris, -0.6, 0.6, limit=1))
    n = np.tile([0.0, 1.0, 0.0], (len(x), 1))
    got = s.ambient_occlusion(np.zeros(len(x), dtype=np.int64), x, n, delta=delta, falloff=falloff).astype(float)
    occ = np.array(nondegenerate(tris)).reshape(-1, 3, 3)
    everything = np.array([FLOOR] + [np.array(t, dtype=float) for t in tris]).reshape(-1, 3, 3)
    for k in range(len(x)):
        xk = boundary.interior_point(everything, 0, x[k], delta)
        want = ao_reference.ambient_occlusion(occ, xk, n[k], delta, falloff=falloff, m=256, seed=k) if len(occ) else 0.0
        # 65536 stratified rays: the estimate's error is a few 1e-3 at worst.
        assert abs(got[k] - want) <= 0.012, (k, x[k], got[k], want)


@settings(PROFILE, max_examples=30)
@given(tris=triangles, light=lights(), pts=points_on_floor, budget=st.sampled_from([0, 1]))
def test_tree_budget_and_reuse_do_not_change_values(tris, light, pts, budget):
    """Restarting trees under a memory budget (0 MiB: after every settled fragment, within
    each query; 1 MiB: mostly between queries) and
    resetting them (no reuse) are other routes to the same exact values."""
    s = scene_of(tris, light)
    x = np.array([[px, 0.0, pz] for px, pz in pts])
    n = np.tile([0.0, 1.0, 0.0], (len(x), 1))
    t = np.zeros(len(x), dtype=np.int64)
    base = s.irradiance(t, x, n)
    tight = s.irradiance(t, x, n, tree_budget_mb=budget)
    if budget == 0 and len(x) > 1 and s.stats["nodes_total"] > 0:
        assert s.stats["tree_resets"] > 0
    fresh = s.irradiance(t, x, n, reuse=False, seed=7)
    scale = max(float(base.max()), 1e-6)
    assert np.allclose(base, tight, atol=1e-6 * scale) and np.allclose(base, fresh, atol=1e-6 * scale)


@settings(PROFILE, max_examples=20)
@given(
    tris=st.lists(st.tuples(point((-1, -0.3, -1), (1, 1.2, 1)), point((-1, -0.3, -1), (1, 1.2, 1)), point((-1, -0.3, -1), (1, 1.2, 1))), max_size=10),
    pts=st.lists(st.tuples(coord(-0.6, 0.6), coord(-0.6, 0.6)), min_size=2, max_size=5),
)
def test_ao_budget_and_reuse_do_not_change_values(tris, pts):
    s = scene_of(tris)
    x = np.array([[px, 0.0, pz] for px, pz in pts])
    n = np.tile([0.0, 1.0, 0.0], (len(x), 1))
    t = np.zeros(len(x), dtype=np.int64)
    base = s.ambient_occlusion(t, x, n, delta=0.8)
    tight = s.ambient_occlusion(t, x, n, delta=0.8, tree_budget_mb=0)
    fresh = s.ambient_occlusion(t, x, n, delta=0.8, reuse=False, seed=5)
    assert np.allclose(base, tight, atol=1e-6) and np.allclose(base, fresh, atol=1e-6)
