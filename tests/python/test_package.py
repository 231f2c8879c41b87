"""The Python package against the CLI on the same inputs (same engine: the values must be
identical), against the independent exact reference (visible_light), and its errors, threads,
GIL release and Ctrl-C."""

import base64
import json
import signal
import struct
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from pathlib import Path

import os

import numpy as np
import pytest

import linespace

ROOT = Path(__file__).resolve().parents[2]
# The independent reference (no code shared with the engine) lives beside the CLI's tests.
sys.path.insert(0, str(ROOT / "tests" / "reference"))
import exact_reference as ref  # noqa: E402

CORNELL = ROOT / "scenes" / "cornell" / "cornell.toml"


from conftest import default_sigint, runner, wait_or_report  # noqa: E402  (the reference tests' CLI runner)


@pytest.fixture(scope="module")
def cli():
    """Run the CLI (LINESPACE_BIN, or the release build)."""
    return runner()


@pytest.fixture(scope="module")
def cornell():
    return linespace.Scene.load(CORNELL)


@pytest.fixture(scope="module")
def cornell_queries(cli, tmp_path_factory):
    """The CLI's queries for the Cornell box at 48 × 48 (a file and its arrays)."""
    d = tmp_path_factory.mktemp("q")
    cli("queries", CORNELL, "--out", d / "q.npz", "--width", 48, "--height", 48)
    return d / "q.npz", dict(np.load(d / "q.npz"))


def test_camera_queries_match_the_cli(cornell, cornell_queries):
    _, q = cornell_queries
    mine = cornell.camera_queries(width=48, height=48)
    for k in ("triangle", "position", "normal", "pixel"):
        assert mine[k].shape == q[k].shape, k
        assert np.array_equal(mine[k], q[k]), k


@pytest.mark.parametrize("method", ["exact", "stochastic"])
def test_irradiance_matches_cli_shade(cli, cornell, cornell_queries, tmp_path, method):
    path, q = cornell_queries
    extra = ["--samples", 64] if method == "stochastic" else []
    cli("shade", CORNELL, "--queries", path, "--out", tmp_path / "e.npy", "--method", method, "--seed", 3, *extra)
    want = np.load(tmp_path / "e.npy")
    got = cornell.irradiance(q["triangle"], q["position"], q["normal"], method=method, seed=3, samples=64 if extra else None)
    assert got.dtype == np.float32 and got.shape == (len(q["triangle"]), 1)
    assert np.array_equal(got, want)
    one = cornell.irradiance(q["triangle"], q["position"], q["normal"], light=0, method=method, seed=3, samples=64 if extra else None)
    assert np.array_equal(one, want)
    st = cornell.stats
    assert st["queries"] == len(q["triangle"]) and st["method"].startswith(method)


@pytest.mark.parametrize("method", ["exact", "aov", "stochastic"])
def test_ambient_occlusion_matches_cli_shade(cli, cornell, cornell_queries, tmp_path, method):
    path, q = cornell_queries
    extra = ["--samples", 64] if method == "stochastic" else []
    cli("shade", CORNELL, "--queries", path, "--out", tmp_path / "a.npy", "--mode", "ao", "--delta", 0.3, "--falloff", "true", "--method", method, *extra)
    want = np.load(tmp_path / "a.npy")
    got = cornell.ambient_occlusion(q["triangle"], q["position"], q["normal"], delta=0.3, falloff=True, method=method, samples=64 if extra else None)
    assert got.shape == (len(q["triangle"]),)
    assert np.array_equal(got, want)


@pytest.mark.parametrize("mode", ["shadows", "ao"])
def test_render_matches_cli_raw(cli, cornell, tmp_path, mode):
    cli("render", CORNELL, "--mode", mode, "--width", 40, "--height", 30, "--out", tmp_path / "i.exr", "--raw", tmp_path / "r.npy", "--quiet")
    want = np.load(tmp_path / "r.npy")
    got = cornell.render(mode, width=40, height=30)
    assert got.shape == (30, 40) and got.dtype == np.float32
    assert np.array_equal(got, want)
    assert cornell.stats["width"] == 40


def test_direct_points_and_cull_closed(cli, cornell, tmp_path):
    """Tiles of a few points are answered without a tree by default; `direct_points=0` grows a
    tree for every tile, `cull_closed=False` subtracts every candidate: the same values (to
    rounding), and the CLI's flags give the same arrays."""
    cli("queries", CORNELL, "--out", tmp_path / "q.npz", "--width", 6, "--height", 6)
    q = dict(np.load(tmp_path / "q.npz"))
    args = (q["triangle"], q["position"], q["normal"])
    a = cornell.irradiance(*args)
    assert cornell.stats["direct_points"] > 0
    b = cornell.irradiance(*args, direct_points=0)
    assert cornell.stats["direct_points"] == 0 and cornell.stats["trees"] > 0
    c = cornell.irradiance(*args, cull_closed=False)
    assert cornell.stats["direct_culled"] == 0
    top = float(a.max())
    assert top > 0 and np.allclose(a, b, rtol=0, atol=1e-6 * top) and np.allclose(a, c, rtol=0, atol=1e-6 * top)
    for flags, want in ((["--direct-points", 0], b), (["--no-cull-closed"], c), ([], a)):
        cli("shade", CORNELL, "--queries", tmp_path / "q.npz", "--out", tmp_path / "e.npy", *flags)
        assert np.array_equal(np.load(tmp_path / "e.npy"), want), flags
    img = cornell.render(width=6, height=6, direct_points=0)
    assert img.shape[:2] == (6, 6) and cornell.stats["direct_points"] == 0
    with pytest.raises((OverflowError, TypeError, ValueError)):
        cornell.irradiance(*args, direct_points=-1)


def test_results_do_not_depend_on_threads(cornell, cornell_queries):
    _, q = cornell_queries
    a = cornell.irradiance(q["triangle"], q["position"], q["normal"], threads=1)
    b = cornell.irradiance(q["triangle"], q["position"], q["normal"], threads=2)
    assert np.array_equal(a, b)
    # Under a budget that restarts trees within and between queries: still bit-identical (a
    # tree's restarts depend on its own growth, never on scheduling).
    e = cornell.irradiance(q["triangle"], q["position"], q["normal"], threads=1, tree_budget_mb=0)
    assert cornell.stats["tree_resets"] > 0
    f = cornell.irradiance(q["triangle"], q["position"], q["normal"], threads=2, tree_budget_mb=0)
    assert np.array_equal(e, f) and np.allclose(e, a, rtol=1e-6, atol=1e-7)
    g = cornell.ambient_occlusion(q["triangle"], q["position"], q["normal"], threads=1, tree_budget_mb=0)
    h = cornell.ambient_occlusion(q["triangle"], q["position"], q["normal"], threads=2, tree_budget_mb=0)
    assert np.array_equal(g, h)
    c = cornell.ambient_occlusion(q["triangle"], q["position"], q["normal"], threads=1, reuse=False)
    d = cornell.ambient_occlusion(q["triangle"], q["position"], q["normal"], threads=2)
    assert np.allclose(c, d, atol=1e-6)


def test_from_arrays_equals_load(cornell, cornell_queries):
    _, q = cornell_queries
    s = linespace.Scene.from_arrays(
        cornell.vertices, cornell.faces.astype(np.int32), lights=cornell.lights, camera=cornell.camera, ao=cornell.ao
    )
    assert s.triangle_count == cornell.triangle_count
    got = s.irradiance(q["triangle"], q["position"], q["normal"])
    assert np.array_equal(got, cornell.irradiance(q["triangle"], q["position"], q["normal"]))
    assert np.array_equal(s.render(width=20, height=20), cornell.render(width=20, height=20))
    # A bare (k, 3) array is a light of radiance 1.
    s1 = linespace.Scene.from_arrays(cornell.vertices, cornell.faces, lights=[cornell.lights[0]["vertices"]])
    e1 = s1.irradiance(q["triangle"][:50], q["position"][:50], q["normal"][:50])
    assert np.allclose(e1 * cornell.lights[0]["radiance"], got[:50], rtol=1e-6)


def fragments_factor(frags, x, n):
    """∫cos over the fragments, by the reference's own Lambert formula (no shared code)."""
    return sum(abs(ref.lambert_ring(f, x, n)) for f in frags)


def test_visible_light_against_the_independent_reference(cornell):
    tris = cornell.vertices[cornell.faces]
    light = cornell.lights[0]
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        # Free points in the box, normals towards the upper hemisphere (light above).
        x = np.array([rng.uniform(-0.9, 0.9), rng.uniform(0.05, 1.7), rng.uniform(-0.9, 0.9)])
        n = np.array([rng.normal(), abs(rng.normal()) + 0.2, rng.normal()])
        n /= np.linalg.norm(n)
        frags = cornell.visible_light(x, n)
        for f in frags:
            assert f.shape[1] == 3 and f.shape[0] >= 3 and f.dtype == np.float64
            assert np.allclose(f[:, 1], 1.98, atol=1e-9)  # in the light's plane
        got = fragments_factor(frags, x, n)
        want = ref.irradiance_factor(tris, light["vertices"], x, n)
        assert abs(got - want) <= 1e-6 * max(want, 1e-3), (x, n, got, want)
        checked += want > 0
    assert checked > 20


def test_visible_light_on_a_triangle_integrates_to_irradiance(cornell, cornell_queries):
    _, q = cornell_queries
    e = cornell.irradiance(q["triangle"], q["position"], q["normal"])
    rad = cornell.lights[0]["radiance"]
    for k in np.linspace(0, len(e) - 1, 25).astype(int):
        t, x, n = int(q["triangle"][k]), q["position"][k], q["normal"][k]
        tri = cornell.vertices[cornell.faces[t]]
        ng = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        ng /= np.linalg.norm(ng)
        ng = ng if ng @ n >= 0 else -ng
        frags = cornell.visible_light(x, n, 0, triangle=t)
        got = rad * fragments_factor(frags, x - ng * ((x - tri[0]) @ ng), ng)
        assert abs(got - e[k, 0]) <= 1e-5 * max(e.max(), 1e-9), (k, got, e[k, 0])


def test_errors(cornell, tmp_path):
    q = cornell.camera_queries(width=8, height=8)
    t, p, n = q["triangle"], q["position"], q["normal"]
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        linespace.Scene.load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 x\nf 1 2 3\n")
    with pytest.raises(linespace.SceneError, match=r"bad\.obj:3"):
        linespace.Scene.load(bad)
    assert issubclass(linespace.SceneError, ValueError)
    with pytest.raises(ValueError, match="out of range"):
        cornell.irradiance(np.full_like(t, 10**6), p, n)
    with pytest.raises(ValueError, match="integers"):
        cornell.irradiance(t.astype(float), p, n)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        cornell.irradiance(t, p[:, :2], n)
    with pytest.raises(ValueError, match="same number of rows"):
        cornell.irradiance(t[:-1], p, n)
    pn = p.copy()
    pn[2, 1] = np.nan
    with pytest.raises(ValueError, match="position: row 2 is not finite"):
        cornell.irradiance(t, pn, n)
    nz = n.copy()
    nz[1] = 0
    with pytest.raises(ValueError, match="row 1: normal is zero"):
        cornell.ambient_occlusion(t, p, nz)
    with pytest.raises(ValueError, match="method"):
        cornell.irradiance(t, p, n, method="magic")
    with pytest.raises(ValueError, match="samples"):
        cornell.irradiance(t, p, n, samples=4)
    with pytest.raises(ValueError, match="aov"):
        cornell.irradiance(t, p, n, method="aov")
    with pytest.raises(ValueError, match="threads"):
        cornell.irradiance(t, p, n, threads=0)
    with pytest.raises(ValueError, match="light 3 is out of range"):
        cornell.irradiance(t, p, n, light=3)
    with pytest.raises(ValueError, match="delta"):
        cornell.ambient_occlusion(t, p, n, delta=-1.0)
    with pytest.raises(ValueError, match="mode"):
        cornell.render("fancy")
    with pytest.raises(ValueError, match="not convex"):
        linespace.Scene.from_arrays(cornell.vertices, cornell.faces, lights=[[[0, 0, 0], [2, 0, 0], [1, 0.3, 0], [1, 2, 0]]])
    with pytest.raises(ValueError, match="index"):
        linespace.Scene.from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]])
    with pytest.raises(ValueError, match=r"vertices: row 2 .* lies beyond"):
        linespace.Scene.from_arrays([[0, 0, 0], [1, 0, 0], [0, 0, 1e300]], [[0, 1, 2]])
    with pytest.raises(ValueError, match="up is parallel"):
        linespace.Scene.from_arrays(cornell.vertices, cornell.faces, camera={"eye": [0, 0, 5], "target": [0, 0, 0], "up": [0, 0, 1]})
    # Positions past the range rays are traced in: queries, lights and cameras too.
    pf = p.copy()
    pf[1, 0] = 1e200
    with pytest.raises(ValueError, match=r"position: row 1 at .* lies beyond"):
        cornell.irradiance(t, pf, n)
    with pytest.raises(ValueError, match=r"light 0 vertex 1 at .* lies beyond"):
        linespace.Scene.from_arrays(cornell.vertices, cornell.faces, lights=[[[0, 2, 0], [1e200, 2, 0], [1e200, 2, 1e200], [0, 2, 1e200]]])
    with pytest.raises(ValueError, match=r"camera.*eye at .* lies beyond"):
        linespace.Scene.from_arrays(cornell.vertices, cornell.faces, camera={"eye": [0, 1, 1e200], "target": [0, 0, 0]})
    nolight = linespace.Scene.from_arrays(cornell.vertices, cornell.faces)
    with pytest.raises(ValueError, match="no light"):
        nolight.irradiance(t, p, n)
    with pytest.raises(ValueError, match="no camera"):
        nolight.render("ao", delta=0.5)
    assert nolight.ambient_occlusion(t, p, n, delta=0.5).shape == t.shape


def test_gil_is_released_during_a_call(cornell):
    ticks = [0]
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks[0] += 1

    th = threading.Thread(target=count)
    th.start()
    t0 = time.perf_counter()
    cornell.render(width=96, height=96, method="stochastic", samples=1024, threads=1)
    elapsed = time.perf_counter() - t0
    done.set()
    th.join()
    # A Python loop runs millions of iterations a second when it has the GIL; with the GIL
    # held by the call it would stay near zero.
    assert elapsed > 0.05 and ticks[0] > 10000 * elapsed, (ticks[0], elapsed)


def test_ctrl_c_interrupts_a_long_call():
    script = textwrap.dedent(f"""
        import sys, time, linespace
        s = linespace.Scene.load({str(CORNELL)!r})
        print("start", flush=True)
        t = time.time()
        try:
            s.render(width=1024, height=1024, method="stochastic", samples=65536)
        except KeyboardInterrupt:
            print("interrupted after", time.time() - t, flush=True)
            sys.exit(3)
        print("finished", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    assert p.stdout.readline().strip() == "start"
    time.sleep(1.0)
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    out, err = wait_or_report(p, 60)
    assert p.returncode == 3, (out, err)
    assert "interrupted" in out
    assert time.time() - t0 < 10


# --- formats ---------------------------------------------------------------------------------


def gltf_bytes(vertices: np.ndarray, faces: np.ndarray, groups, translation=(0.0, 0.0, 0.0), glb=False, camera=None):
    """A glTF 2.0 file written here from its specification (no shared code): one node with the
    given translation and a mesh with one primitive per (name, face indices, emissive) group."""
    pos = vertices.astype("<f4").tobytes()
    bufs = [pos]
    views = [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)}]
    accessors = [{"bufferView": 0, "componentType": 5126, "count": len(vertices), "type": "VEC3",
                  "min": vertices.min(0).astype(float).tolist(), "max": vertices.max(0).astype(float).tolist()}]
    prims, materials = [], []
    off = len(pos)
    for k, (name, idx, emissive) in enumerate(groups):
        data = faces[idx].astype("<u4").tobytes()
        bufs.append(data)
        views.append({"buffer": 0, "byteOffset": off, "byteLength": len(data)})
        off += len(data)
        accessors.append({"bufferView": k + 1, "componentType": 5125, "count": int(faces[idx].size), "type": "SCALAR"})
        m = {"name": name}
        if emissive:
            m["emissiveFactor"] = [1.0, 1.0, 1.0]
            m["extensions"] = {"KHR_materials_emissive_strength": {"emissiveStrength": emissive}}
        materials.append(m)
        prims.append({"attributes": {"POSITION": 0}, "indices": k + 1, "material": k})
    blob = b"".join(bufs)
    nodes = [{"mesh": 0, "translation": list(translation)}]
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": nodes,
           "meshes": [{"primitives": prims}], "materials": materials, "bufferViews": views,
           "accessors": accessors, "extensionsUsed": ["KHR_materials_emissive_strength"]}
    if camera:
        doc["cameras"] = [{"type": "perspective", "perspective": {"yfov": camera["yfov"], "znear": 0.01, "aspectRatio": 1.0}}]
        nodes.append({"camera": 0, "translation": camera["eye"]})
        doc["scenes"][0]["nodes"].append(1)
    if not glb:
        doc["buffers"] = [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}]
        return json.dumps(doc).encode()
    doc["buffers"] = [{"byteLength": len(blob)}]
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


@pytest.mark.parametrize("glb", [False, True])
def test_gltf_mesh_and_emissive_light(tmp_path, cli, glb):
    # A floor, a blocker and an emissive quad (the light, facing down) in one glTF.
    v = np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2],
                  [-0.3, 0.5, -0.3], [0.3, 0.5, -0.3], [0.3, 0.5, 0.3], [-0.3, 0.5, 0.3],
                  [-0.5, 1.5, -0.5], [0.5, 1.5, -0.5], [0.5, 1.5, 0.5], [-0.5, 1.5, 0.5]], dtype=float)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 6, 5], [4, 7, 6], [8, 9, 10], [8, 10, 11]])
    groups = [("Floor", [0, 1], 0), ("Block", [2, 3], 0), ("Lamp", [4, 5], 5.0)]
    name = "m.glb" if glb else "m.gltf"
    (tmp_path / name).write_bytes(gltf_bytes(v, f, groups, translation=(1.0, 0.0, 0.0), glb=glb,
                                             camera={"eye": [1.0, 1.0, 6.0], "yfov": 0.7}))
    (tmp_path / "s.toml").write_text(
        f'mesh = "{name}"\n[[light]]\nmaterial = "Lamp"\n[ao]\ndelta = 1.0\n'
        '[camera]\neye = [1, 1, 6]\ntarget = [1, 0.5, 0]\nup = [0, 1, 0]\nfov_y = 40\nwidth = 16\nheight = 16\n'
    )
    s = linespace.Scene.load(tmp_path / "s.toml")
    assert s.triangle_count == 6
    assert np.allclose(s.vertices[s.faces], (v + [1.0, 0, 0])[f])
    (l,) = s.lights
    assert l["radiance"] == pytest.approx(5.0)
    lv = l["vertices"]
    assert np.cross(lv[1] - lv[0], lv[2] - lv[0])[1] < 0  # emits down, as the quad faces
    assert {tuple(p) for p in lv.round(9)} == {tuple(p) for p in (v[8:12] + [1.0, 0, 0]).round(9)}
    # The same scene from arrays: identical values.
    t = np.array([0, 1, 0, 1])
    x = np.array([[1.0, 0, 0], [1.2, 0, 0.3], [2.9, 0, 1.9], [-0.8, 0, -1.9]])
    nrm = np.tile([0.0, 1.0, 0.0], (4, 1))
    twin = linespace.Scene.from_arrays(s.vertices, s.faces, lights=s.lights)
    assert np.array_equal(s.irradiance(t, x, nrm), twin.irradiance(t, x, nrm))
    tris = s.vertices[s.faces]
    for k in range(4):
        want = 5.0 * ref.irradiance_factor(tris, lv, x[k], nrm[k], skip=int(t[k]))
        assert s.irradiance(t[k:k + 1], x[k], nrm[k])[0, 0] == pytest.approx(want, rel=1e-6, abs=1e-9)
    # Without a [camera], the TOML takes the glTF's.
    (tmp_path / "nocam.toml").write_text(f'mesh = "{name}"\n[[light]]\nmaterial = "Lamp"\nradiance = 2.0\n')
    nc = linespace.Scene.load(tmp_path / "nocam.toml")
    assert nc.camera["eye"] == pytest.approx([1.0, 1.0, 6.0]) and nc.lights[0]["radiance"] == 2.0
    # The bare glTF: no light, its camera; the CLI renders its AO.
    bare = linespace.Scene.load(tmp_path / name)
    assert bare.lights == [] and bare.camera["eye"] == pytest.approx([1.0, 1.0, 6.0])
    assert bare.camera["fov_y"] == pytest.approx(np.degrees(0.7))
    cli("render", tmp_path / "s.toml", "--out", tmp_path / "o.exr", "--width", 16, "--height", 16, "--quiet")
    p = cli("render", tmp_path / name, "--out", tmp_path / "o.exr", "--width", 16, "--height", 16, check=False)
    assert p.returncode != 0 and "no light" in p.stderr
    cli("render", tmp_path / name, "--mode", "ao", "--delta", 1.0, "--out", tmp_path / "a.exr", "--width", 16, "--height", 16, "--quiet")


def test_gltf_errors(tmp_path):
    (tmp_path / "t.glb").write_bytes(b"glTF\x02\x00\x00\x00\x40\x00\x00\x00truncated")
    with pytest.raises(linespace.SceneError, match=r"t\.glb"):
        linespace.Scene.load(tmp_path / "t.glb")
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1.0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 4]])
    (tmp_path / "b.gltf").write_bytes(gltf_bytes(v, f, [("Bent", [0, 1], 1.0)]))
    (tmp_path / "s.toml").write_text('mesh = "b.gltf"\n[[light]]\nmaterial = "Bent"\n')
    with pytest.raises(linespace.SceneError, match="not planar"):
        linespace.Scene.load(tmp_path / "s.toml")
    (tmp_path / "s.toml").write_text('mesh = "b.gltf"\n[[light]]\nmaterial = "Nope"\n')
    with pytest.raises(linespace.SceneError, match="Nope"):
        linespace.Scene.load(tmp_path / "s.toml")
    # An L-shaped (non-convex) planar emitter is refused, saying so.
    v = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    (tmp_path / "l.gltf").write_bytes(gltf_bytes(v, f, [("L", [0, 1, 2, 3], 1.0)]))
    (tmp_path / "s.toml").write_text('mesh = "l.gltf"\n[[light]]\nmaterial = "L"\n')
    with pytest.raises(linespace.SceneError, match="not convex"):
        linespace.Scene.load(tmp_path / "s.toml")




def test_mitsuba_xml_matches_the_toml_scene(tmp_path, cli, cornell, cornell_queries):
    xml = ROOT / "scenes" / "cornell" / "cornell.xml"
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        s = linespace.Scene.load(xml)
    msgs = "\n".join(str(x.message) for x in w)
    assert "integrator" in msgs and "sampler" in msgs, msgs
    assert s.triangle_count == cornell.triangle_count + 2  # the emitter's rectangle
    (l,) = s.lights
    assert l["radiance"] == pytest.approx(10.0)
    a = l["vertices"]
    b = cornell.lights[0]["vertices"]
    assert np.allclose(np.sort(a, axis=0), np.sort(b, axis=0), atol=1e-12)
    assert np.allclose(np.cross(a[1] - a[0], a[2] - a[0]) / np.linalg.norm(np.cross(a[1] - a[0], a[2] - a[0])), [0, -1, 0])
    assert s.camera["width"] == 512 and s.camera["fov_y"] == pytest.approx(40.0)
    _, q = cornell_queries
    e_xml = s.irradiance(q["triangle"], q["position"], q["normal"])
    e_toml = cornell.irradiance(q["triangle"], q["position"], q["normal"])
    assert np.allclose(e_xml, e_toml, rtol=1e-6, atol=1e-7 * e_toml.max())
    # The CLI renders it too, and says what it skipped.
    p = cli("render", xml, "--out", tmp_path / "x.exr", "--raw", tmp_path / "x.npy", "--width", 64, "--height", 64)
    assert "warning" in p.stderr and "integrator" in p.stderr
    img = np.load(tmp_path / "x.npy")
    assert img.shape == (64, 64) and np.isfinite(img).all() and img.max() > 0


def test_mitsuba_errors(tmp_path):
    (tmp_path / "a.xml").write_text("<scene>\n<shape type='obj'>\n</scene>\n")
    with pytest.raises(linespace.SceneError, match=r"a\.xml:\d+.*XML"):
        linespace.Scene.load(tmp_path / "a.xml")
    (tmp_path / "b.xml").write_text("<scene>\n<shape type='obj'><string name='filename' value='missing.obj'/></shape>\n</scene>\n")
    with pytest.raises(FileNotFoundError, match="missing.obj"):
        linespace.Scene.load(tmp_path / "b.xml")
    (tmp_path / "c.xml").write_text(
        "<scene>\n<shape type='rectangle'>\n<transform name='to_world'><scale value='0'/></transform>\n</shape>\n</scene>\n"
    )
    with pytest.raises(linespace.SceneError, match=r"c\.xml:3.*singular"):
        linespace.Scene.load(tmp_path / "c.xml")


@pytest.mark.parametrize("script", ["cornell_soft_shadows.py", "visible_fragments.py"])
def test_examples_run(script):
    p = subprocess.run([sys.executable, str(ROOT / "examples" / script)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "wrote" in p.stdout
    if script == "visible_fragments.py":
        # "irradiance E = Σ fragments F": the two agree to the printed digits.
        words = p.stdout.split()
        e, f = float(words[words.index("irradiance") + 1]), float(words[words.index("fragments") + 1])
        assert e == f and e > 0


def test_ply_binary_ascii_and_several_files(tmp_path, cornell, cornell_queries):
    """The Cornell triangles split over a binary PLY, an ASCII PLY and an OBJ (written here
    from the formats' specifications), listed in one TOML: the same scene, the same values."""
    tris = cornell.vertices[cornell.faces]
    parts = np.array_split(np.arange(len(tris)), 3)

    def header(fmt, nv, nf):
        return (f"ply\nformat {fmt} 1.0\ncomment written by the test\nelement vertex {nv}\n"
                "property double x\nproperty double y\nproperty double z\n"
                f"element face {nf}\nproperty list uchar int vertex_indices\nend_header\n").encode()

    t0 = tris[parts[0]].reshape(-1, 3)
    body = t0.astype("<f8").tobytes() + b"".join(struct.pack("<B3i", 3, 3 * k, 3 * k + 1, 3 * k + 2) for k in range(len(parts[0])))
    (tmp_path / "a.ply").write_bytes(header("binary_little_endian", len(t0), len(parts[0])) + body)
    t1 = tris[parts[1]].reshape(-1, 3)
    text = "".join(f"{float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in t1) + "".join(f"3 {3 * k} {3 * k + 1} {3 * k + 2}\n" for k in range(len(parts[1])))
    (tmp_path / "b.ply").write_bytes(header("ascii", len(t1), len(parts[1])) + text.encode())
    t2 = tris[parts[2]].reshape(-1, 3)
    (tmp_path / "c.obj").write_text("".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in t2) + "".join(f"f {3 * k + 1} {3 * k + 2} {3 * k + 3}\n" for k in range(len(parts[2]))))
    lv = cornell.lights[0]["vertices"].tolist()
    (tmp_path / "s.toml").write_text(f'mesh = ["a.ply", "b.ply", "c.obj"]\n[[light]]\nvertices = {lv}\nradiance = 10.0\n')
    s = linespace.Scene.load(tmp_path / "s.toml")
    assert np.array_equal(s.vertices[s.faces], tris)
    _, q = cornell_queries
    assert np.array_equal(s.irradiance(q["triangle"], q["position"], q["normal"]), cornell.irradiance(q["triangle"], q["position"], q["normal"]))
    (tmp_path / "t.ply").write_bytes(header("binary_little_endian", len(t0), len(parts[0])) + body[:-7])
    with pytest.raises(linespace.SceneError, match=r"t\.ply"):
        linespace.Scene.load(tmp_path / "t.ply")
