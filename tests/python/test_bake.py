"""Baking (`linespace bake`, `Scene.bake`): per-face values are the engine's at the centroids,
per-vertex values the angle-weighted mean of the limits from the faces around the vertex;
closed forms (a floor's corner between two walls, the foot of a wall, the form factor of a wall
of height H at distance d); the PLY the CLI writes against `Scene.bake`."""

import sys
from pathlib import Path

import numpy as np
import pytest

import linespace

ROOT = Path(__file__).resolve().parents[2]
CORNELL = ROOT / "scenes" / "cornell" / "cornell.toml"
sys.path.insert(0, str(ROOT / "tests" / "reference"))
from conftest import runner  # noqa: E402


def quad(a, b, c, d):
    """Two triangles (a, b, c), (a, c, d): the winding normal is (b - a) x (c - a)."""
    return [a, b, c, d], [[0, 1, 2], [0, 2, 3]]


def grid(o, u, v, k=2):
    """A k x k grid of quads from o along u and v (winding normal u x v)."""
    o, u, v = (np.asarray(x, float) for x in (o, u, v))
    verts = [o + u * (i / k) + v * (j / k) for j in range(k + 1) for i in range(k + 1)]
    faces = []
    for j in range(k):
        for i in range(k):
            a, b, c, d = j * (k + 1) + i, j * (k + 1) + i + 1, (j + 1) * (k + 1) + i + 1, (j + 1) * (k + 1) + i
            faces += [[a, b, c], [a, c, d]]
    return verts, faces


def corner_scene(size=4.0, delta=0.5):
    """A floor (y = 0, facing +y) with walls on x = 0 (facing +x) and z = 0 (facing +z), each a
    2 x 2 grid (so that the foot of a wall has a vertex in its middle)."""
    s = size
    parts = [
        grid([0, 0, 0], [0, 0, s], [s, 0, 0]),   # floor: (0,0,s) x (s,0,0) = +y
        grid([0, 0, 0], [s, 0, 0], [0, s, 0]),   # wall z = 0: +z
        grid([0, 0, 0], [0, s, 0], [0, 0, s]),   # wall x = 0: +x
    ]
    verts, faces = [], []
    for v, f in parts:  # vertices duplicated per face of the box: the bake welds them by position
        faces += [[i + len(verts) for i in t] for t in f]
        verts += v
    return linespace.Scene.from_arrays(np.array(verts, float), np.array(faces), ao={"delta": delta})


def test_corner_and_wall_foot_closed_forms():
    sc = corner_scene()
    v = sc.bake("ao", per="vertex")
    pos = sc.vertices

    def at(p):
        k = np.flatnonzero(np.all(pos == p, axis=1))
        assert len(k) >= 1
        assert np.all(v[k] == v[k[0]]), "welded vertices get one value"
        return float(v[k[0]])

    # The corner between the floor and both walls: three quarters of every face's hemisphere.
    assert at([0, 0, 0]) == pytest.approx(0.75, abs=1e-6)
    # The foot of one wall, away from its ends: half.
    assert at([2, 0, 0]) == pytest.approx(0.5, abs=1e-6)
    assert at([0, 0, 2]) == pytest.approx(0.5, abs=1e-6)
    # The middle of the floor: nothing within delta.
    assert at([2, 0, 2]) == pytest.approx(0.0, abs=1e-6)
    # Where a wall ends (its edge meets the floor's), the limit depends on the direction it is
    # approached from (here towards each face's centroid): between the quarter and the half.
    assert 0.25 - 1e-6 <= at([4, 0, 0]) <= 0.5 + 1e-6
    # Nothing within delta of the floor's far corner.
    assert at([4, 0, 4]) == pytest.approx(0.0, abs=1e-6)
    acc = sc.bake("ao", per="vertex", complement=True)
    assert np.allclose(acc, 1 - v, atol=1e-6)


def test_wall_form_factor():
    """A floor point at distance d from a wall of height H (wide enough to be infinite):
    cosine-weighted occlusion = (1 - d / sqrt(d^2 + H^2)) / 2."""
    d, H, W = 1.0, 1.0, 1000.0
    wall, wf = quad([-W, 0, 0], [W, 0, 0], [W, H, 0], [-W, H, 0])  # normal +z
    e = 1e-3
    tri = [[-e, 0, d - e], [0, 0, d + 2 * e], [e, 0, d - e]]       # centroid (0, 0, d), normal +y?
    if np.cross(np.subtract(tri[1], tri[0]), np.subtract(tri[2], tri[0]))[1] < 0:
        tri = [tri[0], tri[2], tri[1]]
    verts = np.array(wall + tri, float)
    faces = np.array(wf + [[4, 5, 6]])
    sc = linespace.Scene.from_arrays(verts, faces, ao={"delta": 1e4})
    f = sc.bake("ao", per="face")
    want = 0.5 * (1 - d / np.hypot(d, H))
    assert f[2] == pytest.approx(want, abs=2e-3)
    # The face value is the engine's at the centroid, bit for bit.
    c = verts[faces[2]].mean(axis=0)
    ao = sc.ambient_occlusion([2], [c], [[0, 1, 0]])
    assert np.float32(f[2]) == ao[0]


def test_face_and_vertex_values_are_the_engines():
    sc = linespace.Scene.load(CORNELL)
    faces, verts = sc.faces, sc.vertices
    tri = np.arange(len(faces))
    # Per face: AO and shadows at the centroids (normals of the winding's side).
    a, b, c = (verts[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    ok = np.linalg.norm(n, axis=1) > 0
    cen = (a + b + c) / 3
    f = sc.bake("ao", per="face", delta=0.3)
    ao = sc.ambient_occlusion(tri[ok], cen[ok], n[ok], delta=0.3)
    assert np.array_equal(f[ok], ao)
    fs = sc.bake("shadows", per="face")
    E = sc.irradiance(tri[ok], cen[ok], n[ok])
    assert np.array_equal(fs[ok], E.astype(np.float64).sum(axis=1).astype(np.float32))
    # Per vertex: the angle-weighted mean of the per-face limits.
    v = sc.bake("ao", per="vertex", delta=0.3)
    rows, vals, wts = [], [], []
    for t, (i, j, k) in enumerate(faces):
        if not ok[t]:
            continue
        for p, q, r in ((i, j, k), (j, k, i), (k, i, j)):
            u, w = verts[q] - verts[p], verts[r] - verts[p]
            ang = np.arccos(np.clip(u @ w / np.linalg.norm(u) / np.linalg.norm(w), -1, 1))
            rows.append((t, p))
            wts.append(ang)
    qa = sc.ambient_occlusion([t for t, _ in rows], verts[[p for _, p in rows]], n[[t for t, _ in rows]], delta=0.3)
    key = {tuple(p): k for k, p in enumerate(map(tuple, verts))}
    num, den = {}, {}
    for (t, p), val, w in zip(rows, qa, wts):
        g = key[tuple(verts[p])]
        num[g] = num.get(g, 0.0) + w * float(val)
        den[g] = den.get(g, 0.0) + w
    for k, p in enumerate(verts):
        g = key[tuple(p)]
        if g in den:
            assert v[k] == pytest.approx(num[g] / den[g], abs=1e-6)


def read_ply(path):
    data = Path(path).read_bytes()
    head, body = data.split(b"end_header\n", 1)
    lines = head.decode().splitlines()
    nv = int(next(l for l in lines if l.startswith("element vertex")).split()[-1])
    nf = int(next(l for l in lines if l.startswith("element face")).split()[-1])
    per_vertex = lines.index(next(l for l in lines if l.startswith("element face"))) > lines.index("property float quality")
    vdt = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")] + ([("q", "<f4"), ("r", "u1"), ("g", "u1"), ("b", "u1")] if per_vertex else [])
    fdt = [("n", "u1"), ("i", "<i4", 3)] + ([] if per_vertex else [("q", "<f4"), ("r", "u1"), ("g", "u1"), ("b", "u1")])
    V = np.frombuffer(body, dtype=np.dtype(vdt), count=nv)
    F = np.frombuffer(body, dtype=np.dtype(fdt), count=nf, offset=V.nbytes)
    assert V.nbytes + F.nbytes == len(body)
    return V, F, per_vertex, lines


def test_cli_bake_ply(tmp_path):
    run = runner()
    sc = linespace.Scene.load(CORNELL)
    run("bake", CORNELL, "--mode", "ao", "--delta", "0.3", "--out", tmp_path / "v.ply", "--raw", tmp_path / "v.npy", "--quiet")
    V, F, pv, lines = read_ply(tmp_path / "v.ply")
    want = sc.bake("ao", per="vertex", delta=0.3)
    assert pv and len(V) == len(sc.vertices) and len(F) == len(sc.faces)
    assert np.array_equal(V["q"], want) and np.array_equal(np.load(tmp_path / "v.npy"), want)
    assert np.array_equal(V["r"], np.round(np.clip(1 - want, 0, 1) * 255).astype(np.uint8))
    assert np.array_equal(F["i"], sc.faces) and any("ambient occlusion" in l for l in lines)
    # Our own loader reads it back.
    assert linespace.Scene.load(tmp_path / "v.ply").triangle_count == sc.triangle_count
    run("bake", CORNELL, "--per", "face", "--out", tmp_path / "f.ply", "--quiet")
    V, F, pv, _ = read_ply(tmp_path / "f.ply")
    assert not pv and np.array_equal(F["q"], sc.bake("shadows", per="face"))
    r = run("bake", CORNELL, "--complement", "--out", tmp_path / "x.ply", check=False)
    assert r.returncode != 0 and "--complement is for --mode ao" in r.stderr and not (tmp_path / "x.ply").exists()


def test_bake_errors():
    sc = linespace.Scene.load(CORNELL)
    with pytest.raises(ValueError, match="per"):
        sc.bake("ao", per="edge")
    with pytest.raises(ValueError, match="complement"):
        sc.bake("shadows", complement=True)


def read_glb(path):
    import json
    import struct

    data = Path(path).read_bytes()
    magic, version, total = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and total == len(data)
    jlen, jtype = struct.unpack_from("<I4s", data, 12)
    js = json.loads(data[20:20 + jlen])
    blen, btype = struct.unpack_from("<I4s", data, 20 + jlen)
    assert jtype == b"JSON" and btype == b"BIN\0"
    bin_ = data[28 + jlen:28 + jlen + blen]

    def acc(k):
        a = js["accessors"][k]
        v = js["bufferViews"][a["bufferView"]]
        dt = {5126: "<f4", 5125: "<u4"}[a["componentType"]]
        width = {"SCALAR": 1, "VEC3": 3}[a["type"]]
        return np.frombuffer(bin_, dtype=dt, count=a["count"] * width, offset=v["byteOffset"]).reshape(a["count"], width).squeeze()

    prim = js["meshes"][0]["primitives"][0]
    return {k: acc(i) for k, i in prim["attributes"].items()} | {"indices": acc(prim["indices"])}


def test_cli_bake_glb(tmp_path):
    run = runner()
    sc = linespace.Scene.load(CORNELL)
    run("bake", CORNELL, "--mode", "ao", "--delta", "0.3", "--out", tmp_path / "v.glb", "--quiet")
    g = read_glb(tmp_path / "v.glb")
    want = sc.bake("ao", per="vertex", delta=0.3)
    assert np.array_equal(g["_OCCLUSION"], want)
    assert np.allclose(g["COLOR_0"][:, 0], 1 - want)
    assert np.allclose(g["POSITION"], sc.vertices.astype(np.float32))
    assert np.array_equal(g["indices"].reshape(-1, 3), sc.faces)
    # Per face: the faces get their own vertices, each with the face's value.
    run("bake", CORNELL, "--mode", "ao", "--complement", "--per", "face", "--out", tmp_path / "f.glb", "--quiet")
    g = read_glb(tmp_path / "f.glb")
    f = sc.bake("ao", per="face", complement=True)
    assert np.array_equal(g["_ACCESSIBILITY"], np.repeat(f, 3))
    # Our own loader reads it back.
    assert linespace.Scene.load(tmp_path / "f.glb").triangle_count == sc.triangle_count
    r = run("bake", CORNELL, "--out", tmp_path / "x.obj", check=False)
    assert r.returncode != 0 and ".ply or .glb" in r.stderr
    # The uniform weighting through the CLI: the same values as the package.
    run("bake", CORNELL, "--mode", "ao", "--weighting", "uniform", "--out", tmp_path / "u.glb", "--quiet")
    assert np.array_equal(read_glb(tmp_path / "u.glb")["_OCCLUSION"], sc.bake("ao", weighting="uniform"))


def test_uniform_weighting_closed_forms_and_monte_carlo():
    """weighting="uniform": the fraction of directions. A wall of height H at distance d covers
    asin(H / sqrt(d^2 + H^2)) / pi of the hemisphere; a corner between two walls 3/4; and
    Cornell points against uniform Monte Carlo (independent reference)."""
    import ao_reference

    sc = corner_scene()
    v = sc.bake("ao", per="vertex", weighting="uniform")
    pos = sc.vertices
    at = lambda p: float(v[np.flatnonzero(np.all(pos == p, axis=1))[0]])
    assert at([0, 0, 0]) == pytest.approx(0.75, abs=1e-6)
    assert at([2, 0, 0]) == pytest.approx(0.5, abs=1e-6)
    d, H, W = 1.0, 1.0, 1000.0
    wall, wf = quad([-W, 0, 0], [W, 0, 0], [W, H, 0], [-W, H, 0])
    e = 1e-3
    tri = [[-e, 0, d - e], [e, 0, d - e], [0, 0, d + 2 * e]]
    if np.cross(np.subtract(tri[1], tri[0]), np.subtract(tri[2], tri[0]))[1] < 0:
        tri = [tri[0], tri[2], tri[1]]
    w = linespace.Scene.from_arrays(np.array(wall + tri, float), np.array(wf + [[4, 5, 6]]), ao={"delta": 1e4})
    assert w.bake("ao", per="face", weighting="uniform")[2] == pytest.approx(np.arcsin(H / np.hypot(d, H)) / np.pi, abs=2e-3)
    # Cornell box points: exact uniform AO against uniform Monte Carlo.
    c = linespace.Scene.load(CORNELL)
    q = c.camera_queries(width=12, height=12)
    rng = np.random.default_rng(5)
    pick = rng.choice(len(q["triangle"]), size=6, replace=False)
    t, p, n = q["triangle"][pick], q["position"][pick], q["normal"][pick]
    got = c.ambient_occlusion(t, p, n, delta=0.5, weighting="uniform")
    cos = c.ambient_occlusion(t, p, n, delta=0.5)
    tris = c.vertices[c.faces]
    for k in range(len(pick)):
        nn = np.cross(tris[t[k]][1] - tris[t[k]][0], tris[t[k]][2] - tris[t[k]][0])
        nn = nn if nn @ n[k] >= 0 else -nn
        want = ao_reference.ambient_occlusion(tris, p[k], nn, 0.5, m=256, seed=k, skip=int(t[k]), uniform=True)
        assert got[k] == pytest.approx(want, abs=3e-3)
    assert not np.allclose(got, cos), "the weighting changes the values"
    # The stochastic method with the same weighting converges to it.
    st = c.ambient_occlusion(t, p, n, delta=0.5, weighting="uniform", method="stochastic", samples=16384)
    assert np.abs(st - got).max() < 0.01
    with pytest.raises(ValueError, match="weighting"):
        c.ambient_occlusion(t, p, n, delta=0.5, weighting="sine")


def test_uniform_ao_against_libigl():
    """libigl's `ambient_occlusion` (uniform over the hemisphere, no distance limit, its own
    ray caster) on the Stanford bunny's face centroids, against the exact uniform value: within
    libigl's own noise (binomial, 16384 rays). The bunny is scaled to unit size first: at its
    native size (0.16) libigl misses hits (0.367 where the exact value and an independent Monte
    Carlo give 0.504), an absolute tolerance of its ray caster (docs/results/bake.md)."""
    igl = pytest.importorskip("igl")
    path = ROOT.parent / "shared" / "scenes" / "stanford-bunny" / "bun_zipper.obj.gz"
    if not path.exists():
        pytest.skip("the shared scene set is not beside the repository")
    raw = linespace.Scene.load(path)
    ext = float(np.ptp(raw.vertices, axis=0).max())
    V = raw.vertices / ext
    F = raw.faces
    s = linespace.Scene.from_arrays(V, F)
    rng = np.random.default_rng(7)
    pick = rng.choice(len(F), 24, replace=False)
    a, b, c = (V[F[pick][:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    cen = (a + b + c) / 3
    ours = s.ambient_occlusion(pick, cen, n, delta=10.0, weighting="uniform")
    theirs = igl.ambient_occlusion(V, F.astype(np.int64), cen + n * 1e-6, n, 16384)
    sigma = np.sqrt(np.maximum(ours * (1 - ours), 1e-4) / 16384)
    assert np.all(np.abs(theirs - ours) <= 5 * sigma + 1e-3), np.c_[ours, theirs]


def meshlab_ao(V, F, rays):
    """MeshLab's Embree AO filter (pymeshlab `compute_scalar_ambient_occlusion`): per vertex,
    the sum of n.d over the unoccluded ones of `rays` Fibonacci sphere directions; over rays/4
    (the sum over the hemisphere), the cosine-weighted accessibility."""
    ml = pytest.importorskip("pymeshlab")
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=np.asarray(V, float), face_matrix=np.asarray(F, np.int32)))
    ms.compute_scalar_ambient_occlusion(rays=rays)
    return ms.current_mesh().vertex_scalar_array() / (rays / 4)


def face_average(per_face, F, nv):
    acc, cnt = np.zeros(nv), np.zeros(nv)
    for k in range(3):
        np.add.at(acc, F[:, k], per_face)
        np.add.at(cnt, F[:, k], 1)
    return acc / np.maximum(cnt, 1)


def test_meshlab_embree_ao_is_the_face_average_of_cosine_accessibility():
    """MeshLab's Embree AO, normalised by rays/4, is the cosine-weighted accessibility at the
    face centroids averaged (unweighted) over the faces around each vertex, without distance
    limit: so it agrees with linespace's per-face bake averaged that way within its direction
    set's error, and differs by design from linespace's per-vertex value (the limit at the
    vertex) where AO varies across a face (near the wall: up to 0.05 here)."""
    k, s, W, H = 8, 4.0, 1000.0, 1.0
    V = [[s * i / k, s * j / k, 0.0] for j in range(k + 1) for i in range(k + 1)]
    F = []
    for j in range(k):
        for i in range(k):
            a = j * (k + 1) + i
            F += [[a, a + 1, a + k + 2], [a, a + k + 2, a + k + 1]]
    n0 = len(V)
    V += [[-W, 0, 0], [W, 0, 0], [W, 0, H], [-W, 0, H]]
    F += [[n0, n0 + 1, n0 + 2], [n0, n0 + 2, n0 + 3]]
    V, F = np.array(V), np.array(F)
    theirs = meshlab_ao(V, F, 4096)[:n0]
    sc = linespace.Scene.from_arrays(V, F, ao={"delta": 1e4})
    faces = sc.bake("ao", per="face", complement=True)
    ours = face_average(faces[:-2], F[:-2], len(V))[:n0]
    assert np.abs(theirs - ours).max() < 3e-3
    vertex = sc.bake("ao", per="vertex", complement=True)[:n0]
    near = V[:n0, 1] == 0.5
    assert np.all(np.abs(theirs[near] - vertex[near]) > 0.01)  # the face average is not the vertex value


def test_meshlab_embree_ao_on_the_bunny():
    """The same convention on the unit-scaled Stanford bunny, at 24 vertices (seed 7)."""
    path = ROOT.parent / "shared" / "scenes" / "stanford-bunny" / "bun_zipper.obj.gz"
    if not path.exists():
        pytest.skip("the shared scene set is not beside the repository")
    raw = linespace.Scene.load(path)
    V = raw.vertices / float(np.ptp(raw.vertices, axis=0).max())
    F = raw.faces
    theirs = meshlab_ao(V, F, 4096)
    sc = linespace.Scene.from_arrays(V, F)
    pick = np.random.default_rng(7).choice(len(V), 24, replace=False)
    around = np.flatnonzero(np.isin(F, pick).any(axis=1))
    faces = sc.bake("ao", per="face", complement=True, delta=10.0, triangles=around)
    ours = face_average(faces[around], F[around], len(V))[pick]
    assert np.abs(theirs[pick] - ours).max() < 0.02, np.c_[theirs[pick], ours]


def test_unlimited_distance(tmp_path):
    """delta = inf (the convention of libigl, MeshLab and ray tracers without a distance): the
    values of delta = twice the bounding-box diagonal, where every triangle is within reach."""
    sc = corner_scene()
    diag = float(np.linalg.norm(np.ptp(sc.vertices, axis=0)))
    inf = sc.bake("ao", per="vertex", delta=float("inf"))
    assert np.array_equal(inf, sc.bake("ao", per="vertex", delta=2 * diag))
    assert inf[np.all(sc.vertices == [0, 0, 0], axis=1)][0] == pytest.approx(0.75, abs=1e-6)
    with pytest.raises(ValueError, match="finite delta"):
        sc.bake("ao", delta=float("inf"), falloff=True)
    run = runner()
    run("bake", CORNELL, "--mode", "ao", "--max-distance", "inf", "--per", "face", "--raw", tmp_path / "f.npy", "--out", tmp_path / "f.ply", "--quiet")
    cb = linespace.Scene.load(CORNELL)
    assert np.array_equal(np.load(tmp_path / "f.npy"), cb.bake("ao", per="face", delta=float("inf")))
    r = run("bake", CORNELL, "--mode", "ao", "--delta", "inf", "--falloff", "true", "--out", tmp_path / "x.ply", check=False)
    assert r.returncode != 0 and "--falloff needs a finite delta" in r.stderr
