"""linespace's exact ambient occlusion against an independent Monte Carlo reference
(ao_reference.py: 512 x 512 stratified cosine-weighted rays per point, brute-force ray casting in
numpy), on image-like query sets of real scenes and on adversarial configurations, fixed seeds.

Accuracy target (issue: exact ambient occlusion): mean absolute error <= 0.003 and maximum
<= 0.02 per query set. The reference's own error (stratified, 262144 samples) is about 1e-3 at
worst, so these bounds test the engine, not the sampler.
"""

from pathlib import Path

import json

import numpy as np
import pytest

import ao_reference as aoref
import boundary
import exact_reference as ref
from conftest import ROOT, write_queries

SCENES = ROOT.parent / "shared" / "scenes"
SAMPLES_SIDE = 512


def reference_ao(tris: np.ndarray, q, delta: float, falloff: bool, m: int = SAMPLES_SIDE) -> np.ndarray:
    out = np.zeros(len(q["triangle"]))
    for k, (t, x, n) in enumerate(zip(q["triangle"], q["position"], q["normal"])):
        tri = tris[t]
        ng = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        ln = np.linalg.norm(ng)
        if ln > 0:
            ng = ng / ln
            if ng @ n < 0:
                ng = -ng
            x = x - ng * ((x - tri[0]) @ ng)
            x = boundary.interior_point(tris, int(t), x, delta)
        else:
            ng = n / np.linalg.norm(n)
        out[k] = aoref.ambient_occlusion(tris, x, ng, delta, falloff=falloff, m=m, seed=1000 + k, skip=int(t))
    return out


def check(got: np.ndarray, want: np.ndarray, mae=0.003, worst=0.02):
    got = got.astype(np.float64)
    assert got.shape == want.shape
    assert np.isfinite(got).all() and (got >= 0).all() and (got <= 1).all()
    err = np.abs(got - want)
    k = int(np.argmax(err))
    assert err.max() <= worst, f"max error {err.max():.4f} at query {k}: got {got[k]:.5f}, want {want[k]:.5f}"
    assert err.mean() <= mae, f"mean absolute error {err.mean():.5f}"
    print(f"{len(err)} points: mean |error| {err.mean():.2e}, max {err.max():.2e}")
    return float(err.mean()), float(err.max())


def shade_ao(linespace, tmp_path, scene, q_path, *extra):
    out = tmp_path / "ao.npy"
    linespace("shade", scene, "--mode", "ao", "--queries", q_path, "--out", out, *extra)
    return np.load(out)


def image_queries(linespace, tmp_path, scene, width, height, stride):
    q_path = tmp_path / "q.npz"
    linespace("queries", scene, "--out", q_path, "--width", width, "--height", height, "--stride", stride)
    return q_path, dict(np.load(q_path))


@pytest.mark.parametrize("falloff", [False, True])
def test_cornell_image_like(linespace, tmp_path, falloff):
    scene = ROOT / "scenes" / "cornell" / "cornell.toml"
    q_path, q = image_queries(linespace, tmp_path, scene, 48, 48, 37)
    got = shade_ao(linespace, tmp_path, scene, q_path, "--falloff", str(falloff).lower())
    tris, _ = ref.load_scene(scene)
    check(got, reference_ao(tris, q, 0.5, falloff))


@pytest.mark.parametrize(
    "name,toml,delta,stride",
    [
        ("sibenik", "sibenik.toml", 2.0, 211),
        ("sponza", "sponza.toml", 1.0, 211),
        ("conference", "conference.toml", 100.0, 211),
    ],
)
def test_real_scene_image_like(linespace, tmp_path, name, toml, delta, stride):
    scene = ROOT / "scenes" / "bench" / toml
    if not scene.exists():
        pytest.skip(f"{toml} missing")
    q_path, q = image_queries(linespace, tmp_path, scene, 96, 72, stride)
    got = shade_ao(linespace, tmp_path, scene, q_path)
    tris, _ = ref.load_scene(scene)
    check(got, reference_ao(tris, q, delta, False))


def test_no_reuse_and_hemisphere_agree(linespace, tmp_path):
    """The answer does not depend on tree reuse, seeds or the hemisphere tessellation."""
    scene = ROOT / "scenes" / "cornell" / "cornell.toml"
    q_path, _ = image_queries(linespace, tmp_path, scene, 64, 64, 5)
    base = shade_ao(linespace, tmp_path, scene, q_path)
    for extra in (["--no-reuse"], ["--seed", "7"], ["--hemisphere", "3"], ["--threads", "1"]):
        other = shade_ao(linespace, tmp_path, scene, q_path, *extra)
        assert np.abs(other - base).max() < 1e-5, extra


# --- adversarial configurations -------------------------------------------------------------

FLOOR = [[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2]]


def write_scene(tmp_path: Path, quads_and_tris, delta: float, scale: float = 1.0, shift=(0.0, 0.0, 0.0)):
    """An OBJ of the floor (two triangles, indices 0 and 1) and the given polygons (fans), and
    its TOML. Returns (toml path, triangles as loaded)."""
    polys = [FLOOR] + list(quads_and_tris)
    lines, k = [], 1
    for p in polys:
        for v in p:
            lines.append("v %.17g %.17g %.17g" % tuple(np.asarray(v, dtype=np.float64) * scale + np.asarray(shift)))
        lines.append("f " + " ".join(str(k + i) for i in range(len(p))))
        k += len(p)
    (tmp_path / "adv.obj").write_text("\n".join(lines) + "\n")
    light = (np.array([[-0.2, 3, -0.2], [0.2, 3, -0.2], [0.2, 3, 0.2], [-0.2, 3, 0.2]]) * scale + np.asarray(shift)).tolist()
    (tmp_path / "adv.toml").write_text(
        'mesh = "adv.obj"\n[[light]]\nvertices = %s\nradiance = 1.0\n[ao]\ndelta = %.17g\n' % (light, delta * scale)
    )
    tris, _ = ref.load_scene(tmp_path / "adv.toml")
    return tmp_path / "adv.toml", tris


def floor_points(scale=1.0, shift=(0.0, 0.0, 0.0), extra=()):
    rng = np.random.default_rng(11)
    pts = [[u, 0.0, v] for u, v in rng.uniform(-1.2, 1.2, size=(14, 2))] + list(extra)
    pos = np.array(pts) * scale + np.asarray(shift)
    # The floor quad is fanned (0: v0 v1 v2, 1: v0 v2 v3): x > z lies in triangle 0.
    tri = [0 if p[0] >= p[2] else 1 for p in pts]
    return tri, pos, np.tile([0.0, 1.0, 0.0], (len(pts), 1))


ADVERSARIAL = {
    # Two large triangles crossing each other above the floor.
    "interpenetrating": [
        [[-1.5, 0.2, -1.5], [1.5, 0.2, -1.5], [0.0, 0.9, 1.5]],
        [[-1.5, 0.8, -1.5], [1.5, 0.8, -1.5], [0.0, 0.15, 1.5]],
    ],
    # A wall standing on the floor (points right at its base), and one piercing the floor.
    "walls_on_and_through_floor": [
        [[0.3, 0.0, -2], [0.3, 0.0, 2], [0.3, 1.5, 2], [0.3, 1.5, -2]],
        [[-0.6, -0.5, -1], [-0.6, 1.0, -1], [-0.6, 1.0, 1], [-0.6, -0.5, 1]],
    ],
    # A z-fighting twin of the floor 1e-8 above it (must not occlude) and a low lid.
    "coplanar_twin_and_lid": [
        [[-2, 1e-8, -2], [2, 1e-8, -2], [2, 1e-8, 2]],
        [[-0.5, 0.05, -0.5], [0.5, 0.05, -0.5], [0.5, 0.05, 0.5], [-0.5, 0.05, 0.5]],
    ],
    # Duplicate and overlapping triangles, a needle, a sliver, a zero-area triangle.
    "duplicates_needles_slivers": [
        [[-1, 0.4, -1], [1, 0.4, -1], [0, 0.4, 1]],
        [[-1, 0.4, -1], [1, 0.4, -1], [0, 0.4, 1]],
        [[-0.8, 0.4, -0.9], [1.1, 0.4, -0.9], [0.1, 0.4, 1.2]],
        [[-1.5, 0.3, 0.0], [1.5, 0.3, 0.001], [1.5, 0.31, 0.0]],
        [[-1, 0.6, 0.2], [1, 0.6000001, 0.2], [0, 0.6, 0.2000001]],
        [[0, 0.5, 0], [0.5, 0.5, 0], [1.0, 0.5, 0]],
    ],
    # Geometry straddling the delta sphere and parallel to the floor at exactly delta.
    "at_the_sphere": [
        [[-2, 0.999, -2], [2, 0.999, -2], [2, 1.0, 2], [-2, 1.0, 2]],
        [[0.9, 0.0, -2], [0.9, 0.0, 2], [0.9, 2.0, 2], [0.9, 2.0, -2]],
    ],
    # Two occluders crossing the floor that share a vertex exactly at distance delta straight
    # above a point (the origin): found by fuzzing, the disc clip lost or doubled fragments
    # whose projection ends on the sphere, and two trees disagreed (0.311 vs 0.282 at delta 10).
    "shared_vertex_on_the_sphere": [
        [[-0.25, -1.53125, 1.21875], [3.78125, 1.0, 0.0], [0.0, 1.0, 0.0]],
        [[0.0, 1.0, 0.0], [-3.3125, 2.5625, -1.25], [-2.15625, -0.75, 2.78125]],
    ],
    # A box corner: points in the corner itself.
    "corner": [
        [[1.0, 0.0, -2], [1.0, 0.0, 2], [1.0, 1.0, 2], [1.0, 1.0, -2]],
        [[-2, 0.0, 1.0], [2, 0.0, 1.0], [2, 1.0, 1.0], [-2, 1.0, 1.0]],
    ],
}


@pytest.mark.parametrize("name", sorted(ADVERSARIAL))
def test_adversarial(linespace, tmp_path, name):
    extra = [[0.3 - 1e-7, 0.0, 0.2], [0.3 + 1e-9, 0.0, -0.4], [1.0 - 1e-7, 0.0, 1.0 - 1e-7], [0.999999, 0.0, 0.5], [0.0, 0.0, 0.0]]
    scene, tris = write_scene(tmp_path, ADVERSARIAL[name], 1.0)
    tri, pos, nrm = floor_points(extra=extra)
    q_path = tmp_path / "q.npz"
    write_queries(q_path, tri, pos, nrm)
    q = dict(np.load(q_path))
    for falloff in (False, True):
        got = shade_ao(linespace, tmp_path, scene, q_path, "--falloff", str(falloff).lower())
        check(got, reference_ao(tris, q, 1.0, falloff, m=256))


@pytest.mark.parametrize("scale,shift", [(1e-4, (0, 0, 0)), (1e4, (0, 0, 0)), (1.0, (1e5, -3e4, 2e5))])
def test_scaled_and_translated(linespace, tmp_path, scale, shift):
    scene, tris = write_scene(tmp_path, ADVERSARIAL["interpenetrating"] + ADVERSARIAL["walls_on_and_through_floor"], 1.0, scale, shift)
    tri, pos, nrm = floor_points(scale, shift)
    q_path = tmp_path / "q.npz"
    write_queries(q_path, tri, pos, nrm)
    q = dict(np.load(q_path))
    got = shade_ao(linespace, tmp_path, scene, q_path)
    check(got, reference_ao(tris, q, 1.0 * scale, False, m=256))


def test_aov_over_occludes_and_stochastic_converges(linespace, tmp_path):
    """The baselines: AOV counts hidden geometry (never below exact, above it behind stacked
    occluders); 4096 stochastic rays land within their noise of the exact answer."""
    layers = [[[-1.5, h, -1.5], [1.5, h, -1.5], [1.5, h, 1.5], [-1.5, h, 1.5]] for h in (0.4, 0.6)]
    scene, tris = write_scene(tmp_path, layers, 1.0)
    tri, pos, nrm = floor_points()
    q_path = tmp_path / "q.npz"
    write_queries(q_path, tri, pos, nrm)
    exact = shade_ao(linespace, tmp_path, scene, q_path)
    aov = shade_ao(linespace, tmp_path, scene, q_path, "--method", "aov")
    sto = shade_ao(linespace, tmp_path, scene, q_path, "--method", "stochastic", "--samples", "4096")
    assert (aov >= exact - 1e-6).all() and (aov - exact).max() > 0.1
    assert np.abs(sto - exact).max() < 0.03 and np.abs(sto - exact).mean() < 0.01


@pytest.mark.parametrize("delta", [0.3, 1.5])
def test_merged_and_settled_against_monte_carlo(linespace, tmp_path, delta):
    """AO under a tessellated plate (y = 1, an L-shaped hole, diagonals both ways, a fan, a
    flipped triangle) beside a tessellated wall standing on the floor, δ smaller and larger than
    their features, with and without falloff: the default engine (coplanar neighbours merged,
    cells settled within δ) against Monte Carlo over the triangles, and against the engine
    with both off to rounding (points off the wall's foot)."""
    from test_adversarial import tessellated_plate_and_wall

    scene, tris = write_scene(tmp_path, tessellated_plate_and_wall(), delta)
    extra = [[x, 0.0, z] for x in (-0.5, 0.0, 0.25) for z in (-0.2, 0.0, 0.2)] + [[0.6, 0.0, 0.0], [0.6 - 1e-7, 0.0, 0.3], [0.59, 0.0, -0.1]]
    tri, pos, nrm = floor_points(extra=extra)
    q_path = tmp_path / "q.npz"
    write_queries(q_path, tri, pos, nrm)
    q = dict(np.load(q_path))
    away = np.abs(pos[:, 0] - 0.6) > 1e-3
    for falloff in (False, True):
        f = ("--falloff", str(falloff).lower())
        got = shade_ao(linespace, tmp_path, scene, q_path, *f)
        check(got, reference_ao(tris, q, delta, falloff, m=256))
        off = shade_ao(linespace, tmp_path, scene, q_path, *f, "--no-merge-coplanar", "--no-settle-near")
        assert np.abs(off - got)[away].max() < 1e-5


def bumpy_blob_and_folded_sheet():
    """A closed bumpy blob (an icosahedron subdivided twice, vertices pushed out by a function of
    their position, every fifth face wound the other way) sunk into the floor, and a folded open
    sheet (a V of 6 x 6 grid cells, diagonals both ways) over part of the floor: mesh faces near
    every point of a tile whose shared edges are, or are not, events."""
    t = (1 + 5 ** 0.5) / 2
    v = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], float)
    v /= np.linalg.norm(v, axis=1)[:, None]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
         (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    tris = [[v[a], v[b], v[c]] for a, b, c in f]
    for _ in range(2):
        mid = lambda a, b: (a + b) / np.linalg.norm(a + b)
        tris = [s for a, b, c in tris for s in ([a, mid(a, b), mid(c, a)], [mid(a, b), b, mid(b, c)], [mid(c, a), mid(b, c), c], [mid(a, b), mid(b, c), mid(c, a)])]
    centre, r = np.array([0.25, 0.12, -0.1]), 0.4
    push = lambda p: centre + p * r * (1 + 0.15 * np.sin(5 * p[0]) * np.cos(4 * p[1] + 1) * np.sin(3 * p[2]))
    out = []
    for k, tri in enumerate(tris):
        tri = [push(p) for p in tri]
        out.append(tri[::-1] if k % 5 == 0 else tri)
    xs, zs = np.linspace(-1.1, -0.1, 7), np.linspace(-0.2, 0.9, 7)
    h = lambda x: 0.25 + 0.8 * abs(x + 0.6)
    for i in range(6):
        for j in range(6):
            a, b = (xs[i], h(xs[i]), zs[j]), (xs[i + 1], h(xs[i + 1]), zs[j])
            c, d = (xs[i + 1], h(xs[i + 1]), zs[j + 1]), (xs[i], h(xs[i]), zs[j + 1])
            out += [[a, b, c], [a, c, d]] if (i + j) % 2 else [[a, b, d], [b, c, d]]
    return [[list(map(float, p)) for p in tri] for tri in out]


@pytest.mark.parametrize("delta", [0.3, 1.5])
def test_mesh_events_against_monte_carlo(linespace, tmp_path, delta):
    """AO on the floor beside and under connected meshes (`bumpy_blob_and_folded_sheet`), δ
    smaller and larger than their features, with and without falloff, at random points, at
    points next to where the blob meets the floor and under the sheet's fold: the default
    engine (mesh events with settled cells) against Monte Carlo over the triangles, and against
    the engine without mesh events to rounding."""
    scene, tris = write_scene(tmp_path, bumpy_blob_and_folded_sheet(), delta)
    # The blob's footprint on the floor (where it crosses y = 0), found from the triangles.
    rim = [[0.25 + 0.41 * np.cos(a), 0.0, -0.1 + 0.41 * np.sin(a)] for a in (0.3, 2.0, 4.0)]
    extra = rim + [[-0.6, 0.0, 0.3], [-0.6, 0.0, -0.1], [-0.3, 0.0, 0.5], [0.7, 0.0, -0.1]]
    tri, pos, nrm = floor_points(extra=extra)
    q_path = tmp_path / "q.npz"
    write_queries(q_path, tri, pos, nrm)
    q = dict(np.load(q_path))
    for falloff in (False, True):
        f = ("--falloff", str(falloff).lower())
        got = shade_ao(linespace, tmp_path, scene, q_path, *f)
        check(got, reference_ao(tris, q, delta, falloff, m=128))
        off = shade_ao(linespace, tmp_path, scene, q_path, *f, "--no-mesh-events")
        assert np.abs(off - got).max() < 1e-5


def fine_blob(levels: int = 5):
    """The bumpy blob of `bumpy_blob_and_folded_sheet` subdivided `levels` times (20·4^levels
    faces, every fifth wound the other way), sunk into the floor; and the outward normal of each
    face (by its centroid from the blob's centre)."""
    t = (1 + 5 ** 0.5) / 2
    v = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], float)
    v /= np.linalg.norm(v, axis=1)[:, None]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
         (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    tris = np.array([[v[a], v[b], v[c]] for a, b, c in f])
    for _ in range(levels):
        mid = lambda a, b: (a + b) / np.linalg.norm(a + b, axis=1)[:, None]
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        tris = np.concatenate([np.stack(s, axis=1) for s in ([a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca])])
    centre, r = np.array([0.25, 0.12, -0.1]), 0.4
    p = tris.reshape(-1, 3)
    p = centre + p * r * (1 + 0.15 * np.sin(5 * p[:, 0]) * np.cos(4 * p[:, 1] + 1) * np.sin(3 * p[:, 2]))[:, None]
    tris = p.reshape(-1, 3, 3)
    tris[::5] = tris[::5, ::-1]
    out = tris - centre
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normals *= np.sign(np.einsum("ij,ij->i", normals, out.mean(axis=1)))[:, None]
    return tris, normals


def test_union_within_delta_against_monte_carlo(linespace, tmp_path):
    """AO by the union within δ (tiles under a tessellated mesh answered without a tree,
    `render::ao_direct`): a 20,480-face bumpy blob sunk into the floor (every fifth face wound
    the other way), points on the floor around its foot and on its faces (at vertices, on
    edges, inside): against Monte Carlo over the triangles, against the trees to rounding, and
    the union must have answered the points under many faces."""
    delta = 0.45
    blob, normals = fine_blob()
    scene, tris = write_scene(tmp_path, blob.tolist(), delta)
    # The floor around the blob's foot (under its overhang, beside it, farther out).
    rim = [[0.25 + r * np.cos(a), 0.0, -0.1 + r * np.sin(a)] for r, a in zip(np.linspace(0.38, 0.7, 10), np.linspace(0.3, 6.0, 10))]
    tri, pos, nrm = [0 if p[0] >= p[2] else 1 for p in rim], rim, [[0.0, 1.0, 0.0]] * len(rim)
    # Faces above the floor: a vertex, a point on an edge, the centroid (scene index: +2).
    above = [k for k in range(len(blob)) if blob[k][:, 1].min() > 0.05]
    for k in above[:: max(1, len(above) // 6)][:6]:
        t = blob[k]
        for p in (t[0], 0.5 * (t[0] + t[1]), t.mean(axis=0)):
            tri.append(k + 2)
            pos.append(p)
            nrm.append(normals[k])
    q_path = tmp_path / "q.npz"
    write_queries(q_path, np.array(tri), np.array(pos), np.array(nrm))
    q = dict(np.load(q_path))
    stats = tmp_path / "stats.json"
    got = shade_ao(linespace, tmp_path, scene, q_path, "--stats", stats)
    s = json.loads(stats.read_text())
    # The floor's points beside the foot and the points in the bumps' hollows see past 1,024
    # faces (13 of 28 by the union when written); the blob's convex parts see few.
    assert s["direct_union_points"] >= 10, (s["direct_union_points"], len(tri))
    trees = shade_ao(linespace, tmp_path, scene, q_path, "--direct-points", "0")
    assert np.abs(trees - got).max() < 2e-6
    check(got, reference_ao(tris, q, delta, False, m=128))
