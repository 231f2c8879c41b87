"""Queries on the boundary of their triangle — its vertices and edges — and where an occluder
touches the point (the foot of a wall, the shared vertex of a mesh's faces): the value is the
limit from the interior of the query's triangle (see `render::limit` and ARCHITECTURE.md).

Checked three ways, with fixed seeds: against the engine itself a step inside (the jump that
the literal rule made: a floor corner of the Cornell box read AO 0 instead of 0.75), against
the independent references at a step inside (exact polygon booleans for soft shadows, Monte
Carlo for AO), and against the references at the very point the documented rule names
(`tests/reference/boundary.py`, a separate implementation of the rule).
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import linespace

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "reference"))
import ao_reference  # noqa: E402
import boundary  # noqa: E402
import exact_reference as ref  # noqa: E402

CORNELL = ROOT / "scenes" / "cornell" / "cornell.toml"


def unit_normal(t):
    n = np.cross(t[1] - t[0], t[2] - t[0])
    ln = np.linalg.norm(n)
    return n / ln if ln > 1e-12 * max(np.sum((t[1] - t[0]) ** 2), np.sum((t[2] - t[0]) ** 2)) else None


def boundary_queries(tris, which, normal_sign=1.0, edge_fractions=(0.5,)):
    """Vertex and edge points of the triangles `which`, each with its triangle's own normal."""
    tri, pos, nrm = [], [], []
    for t in which:
        n = unit_normal(tris[t])
        if n is None:
            continue
        for k in range(3):
            a, b = tris[t][k], tris[t][(k + 1) % 3]
            for f in (0.0,) + tuple(edge_fractions):
                tri.append(t)
                pos.append(a + f * (b - a))
                nrm.append(normal_sign * n)
    return np.array(tri), np.array(pos), np.array(nrm)


def step_inside(tris, tri, pos, step):
    c = tris[tri].mean(axis=1)
    d = c - pos
    return pos + step * d / np.linalg.norm(d, axis=1)[:, None]


@pytest.fixture(scope="module")
def cornell():
    return linespace.Scene.load(CORNELL)


def test_cornell_ao_at_vertices_and_edges_is_the_limit_from_inside(cornell):
    tris = np.asarray(cornell.vertices)[np.asarray(cornell.faces)]
    tri, pos, nrm = boundary_queries(tris, range(len(tris)))
    assert len(tri) > 200
    at = cornell.ambient_occlusion(tri, pos, nrm, delta=0.5).astype(float)
    near = cornell.ambient_occlusion(tri, step_inside(tris, tri, pos, 1e-6), nrm, delta=0.5).astype(float)
    # The old rule gave 0 at the floor's back corners (0.75 inside) and jumped at 63 of the
    # 129 vertices by more than 0.05.
    assert np.abs(at - near).max() < 1e-4, np.abs(at - near).max()
    corner = [i for i in range(len(tri)) if np.allclose(pos[i], [1.0, 0.0, -1.04], atol=1e-6) and tri[i] in (0, 1)]
    assert corner and all(abs(at[i] - 0.75) < 2e-3 for i in corner), at[corner]
    # Against Monte Carlo a step inside (every 4th point: 65,536 rays each).
    sel = np.arange(0, len(tri), 4)
    xin = step_inside(tris, tri[sel], pos[sel], 1e-6)
    want = np.array([ao_reference.ambient_occlusion(tris, x, n, 0.5, m=256, seed=int(k), skip=int(t)) for k, (t, x, n) in enumerate(zip(tri[sel], xin, nrm[sel]))])
    err = np.abs(at[sel] - want)
    assert err.mean() < 3e-3 and err.max() < 0.012, (err.mean(), err.max())


def test_cornell_soft_shadows_at_vertices_and_edges(cornell):
    tris = np.asarray(cornell.vertices)[np.asarray(cornell.faces)]
    light = np.asarray(cornell.lights[0]["vertices"])
    rad = float(cornell.lights[0]["radiance"])
    tri, pos, nrm = boundary_queries(tris, range(len(tris)), edge_fractions=(0.5, 0.25))
    at = cornell.irradiance(tri, pos, nrm)[:, 0].astype(float)
    near = cornell.irradiance(tri, step_inside(tris, tri, pos, 1e-6), nrm)[:, 0].astype(float)
    top = at.max()
    assert top > 0 and np.abs(at - near).max() < 1e-4 * top
    for k in range(0, len(tri), 3):
        x = boundary.interior_point(tris, int(tri[k]), pos[k], boundary.shadow_size([light], pos[k]))
        want = rad * ref.irradiance_factor(tris, light, x, nrm[k], skip=int(tri[k]))
        free = rad * ref.irradiance_factor(tris[:0], light, x, nrm[k])
        assert abs(at[k] - want) <= 2e-6 * max(free, 1e-3 * top) + 1e-6, (k, tri[k], pos[k], at[k], want)


def icosphere(level, centre, radius):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
         (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(level):
        mid, nf = {}, []

        def m(a, b):
            key = (min(a, b), max(a, b))
            if key not in mid:
                p = v[a] + v[b]
                v.append(p / np.linalg.norm(p))
                mid[key] = len(v) - 1
            return mid[key]

        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return np.array(v) * radius + np.asarray(centre, float), np.array(f)


def folded_sheet(n=12, seed=3):
    """An open sheet folded in a zigzag (creases of alternating sign), its vertices duplicated
    along one seam (unwelded), one strip's faces flipped, and a T-junction on its edge."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(-1, 1, n + 1)
    zs = np.linspace(-0.8, 0.8, 7)
    height = 0.25 * np.where(np.arange(n + 1) % 2 == 0, 0.0, 1.0) + 0.02 * rng.standard_normal(n + 1)
    verts, faces = [], []
    idx = {}
    for i, x in enumerate(xs):
        for j, z in enumerate(zs):
            idx[i, j] = len(verts)
            verts.append((x, 0.3 + height[i], z))
    seam = n // 2
    for j in range(len(zs)):  # unwelded seam: a second copy of column `seam`
        idx[seam, j, "dup"] = len(verts)
        verts.append(verts[idx[seam, j]])
    for i in range(n):
        for j in range(len(zs) - 1):
            a = idx[i, j] if i != seam else idx[seam, j, "dup"]
            b, c, d = idx[i + 1, j], idx[i + 1, j + 1], (idx[i, j + 1] if i != seam else idx[seam, j + 1, "dup"])
            if i == 2:  # flipped windings
                faces += [(a, c, b), (a, d, c)]
            elif i == n - 1 and j == 0:  # a T-junction: the edge (b, c) split by a vertex on it
                mvert = len(verts)
                verts.append(tuple((np.array(verts[b]) + np.array(verts[c])) / 2))
                faces += [(a, b, mvert), (a, mvert, c), (a, c, d)]
            else:
                faces += [(a, b, c), (a, c, d)]
    return np.array(verts, float), np.array(faces)


def generated_scene(kind):
    floor_v = np.array([[-3, 0, -3], [-3, 0, 3], [3, 0, 3], [3, 0, -3]], float)
    floor_f = np.array([[0, 1, 2], [0, 2, 3]])
    if kind == "blobs":
        v1, f1 = icosphere(2, (0, 0.9, 0), 0.8)
        v2, f2 = icosphere(2, (0.9, 1.0, 0.25), 0.6)
        v = np.concatenate([floor_v, v1, v2])
        f = np.concatenate([floor_f, f1 + 4, f2 + 4 + len(v1)])
    else:
        vs, fs = folded_sheet()
        v = np.concatenate([floor_v, vs])
        f = np.concatenate([floor_f, fs + 4])
    light = np.array([[-0.6, 2.6, -0.4], [0.6, 2.6, -0.4], [0.6, 2.6, 0.4], [-0.6, 2.6, 0.4]])  # emits down
    return v, f, light


@pytest.mark.parametrize("kind", ["blobs", "sheet"])
@pytest.mark.parametrize("inward", [False, True])
@pytest.mark.parametrize("delta,falloff", [(0.15, False), (1.5, False), (1.5, True)])
def test_generated_meshes_ao_at_vertices_and_edges(kind, inward, delta, falloff):
    v, f, _ = generated_scene(kind)
    s = linespace.Scene.from_arrays(v, f)
    tris = v[f]
    rng = np.random.default_rng(7)
    which = rng.choice(np.arange(2, len(f)), 10, replace=False)
    tri, pos, nrm = boundary_queries(tris, which, -1.0 if inward else 1.0)
    got = s.ambient_occlusion(tri, pos, nrm, delta=delta, falloff=falloff).astype(float)
    near = s.ambient_occlusion(tri, step_inside(tris, tri, pos, 1e-6), nrm, delta=delta, falloff=falloff).astype(float)
    # Inside the blobs, a vertex read 0.13 where the limit is 0.96 under the old rule.
    assert np.abs(got - near).max() < 2e-4, np.abs(got - near).max()
    sel = np.arange(0, len(tri), 3)
    # A step of 1e-6 δ: with falloff the weight 1 − √(d/δ) of the faces touching x changes as
    # √(step / δ), 1e-2 already at 1e-4 δ.
    xin = step_inside(tris, tri[sel], pos[sel], 1e-6 * delta)
    want = np.array([ao_reference.ambient_occlusion(tris, x, n, delta, falloff=falloff, m=256, seed=int(k), skip=int(t)) for k, (t, x, n) in enumerate(zip(tri[sel], xin, nrm[sel]))])
    err = np.abs(got[sel] - want)
    assert err.mean() < 4e-3 and err.max() < 0.02, (err.mean(), err.max(), tri[sel][np.argmax(err)])


@pytest.mark.parametrize("occluders", ["triangles", "silhouettes"])
@pytest.mark.parametrize("kind", ["blobs", "sheet"])
def test_generated_meshes_soft_shadows_at_vertices_and_edges(kind, occluders):
    """Also the silhouette engine (occluders as meshes) on meshes that stress connectivity:
    interpenetrating watertight blobs, a folded open sheet with an unwelded seam, flipped
    windings and a T-junction; boundary points and random floor points."""
    v, f, light = generated_scene(kind)
    s = linespace.Scene.from_arrays(v, f, lights=[{"vertices": light, "radiance": 1.0}])
    tris = v[f]
    rng = np.random.default_rng(8)
    which = list(rng.choice(np.arange(2, len(f)), 10, replace=False)) + [0, 1]
    tri, pos, nrm = boundary_queries(tris, which)
    floor = np.stack([rng.uniform(-1.5, 1.5, 40), np.zeros(40), rng.uniform(-1.5, 1.5, 40)], axis=1)
    tri = np.concatenate([tri, np.where(floor[:, 2] >= floor[:, 0], 0, 1)])
    pos = np.concatenate([pos, floor])
    nrm = np.concatenate([nrm, np.tile([0.0, 1.0, 0.0], (40, 1))])
    got = s.irradiance(tri, pos, nrm, occluders=occluders)[:, 0].astype(float)
    assert (got > 1e-3).sum() > len(got) // 4
    for k in range(len(tri)):
        x = boundary.interior_point(tris, int(tri[k]), pos[k], boundary.shadow_size([light], pos[k]))
        want = ref.irradiance_factor(tris, light, x, nrm[k], skip=int(tri[k]))
        free = ref.irradiance_factor(tris[:0], light, x, nrm[k])
        assert abs(got[k] - want) <= 2e-6 * max(free, 1e-3) + 1e-7, (k, tri[k], pos[k], got[k], want, free)


def test_wall_standing_on_the_floor_touches_the_point():
    """Points on a wall's foot line inside the floor triangle: the limit from the side of the
    triangle's centroid (here the shadowed side, where the literal rule saw the light)."""
    floor = [[-2, 0, -2], [-2, 0, 2], [2, 0, 2]]  # centroid (-2/3, 0, 2/3)
    wall = [[0.3, 0.0, -1.0], [0.3, 1.0, -1.0], [0.3, 0.0, 1.5]]
    v = np.array(floor + wall, float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    light = np.array([[0.8, 2.0, -0.3], [1.4, 2.0, -0.3], [1.4, 2.0, 0.3], [0.8, 2.0, 0.3]])  # emits down
    s = linespace.Scene.from_arrays(v, f, lights=[{"vertices": light, "radiance": 1.0}])
    z = np.linspace(0.4, 1.2, 5)
    pos = np.stack([np.full_like(z, 0.3), np.zeros_like(z), z], axis=1)
    tri = np.zeros(len(z), dtype=np.int64)
    nrm = np.tile([0.0, 1.0, 0.0], (len(z), 1))
    e = s.irradiance(tri, pos, nrm)[:, 0].astype(float)
    dark = s.irradiance(tri, pos - [1e-6, 0, 0], nrm)[:, 0].astype(float)
    lit = s.irradiance(tri, pos + [1e-6, 0, 0], nrm)[:, 0].astype(float)
    assert (lit > 0.02).all() and np.abs(e - dark).max() < 1e-4 * lit.max(), (e, dark, lit)
    ao = s.ambient_occlusion(tri, pos, nrm, delta=0.5).astype(float)
    ao_in = s.ambient_occlusion(tri, pos - [1e-6, 0, 0], nrm, delta=0.5).astype(float)
    assert np.abs(ao - ao_in).max() < 1e-4 and (ao > 0.45).all(), (ao, ao_in)
