"""linespace's exact soft shadows against the independent reference (exact_reference.py) and
against brute-force Monte Carlo, on real scenes and adversarial ones, with fixed seeds.

Accuracy target (issue: exact soft shadows): on image-like query sets, max error < 1e-3 and RMS
error < 1e-4 of the largest irradiance of the set.
"""

from pathlib import Path

import numpy as np
import pytest

import boundary
import exact_reference as ref
from conftest import ROOT, write_queries

SCENES = ROOT.parent / "shared" / "scenes"


def reference_values(scene_toml: Path, q) -> np.ndarray:
    """E for every query and light, by the independent method (geometric normal on the query's side)."""
    tris, lights = ref.load_scene(scene_toml)
    out = np.zeros((len(q["triangle"]), len(lights)))
    for k, (t, x, n) in enumerate(zip(q["triangle"], q["position"], q["normal"])):
        tri = tris[t]
        ng = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        ng = ng / np.linalg.norm(ng)
        if ng @ n < 0:
            ng = -ng
        x = x - ng * ((x - tri[0]) @ ng)
        # On the triangle's boundary or touched by an occluder: the limit from the interior.
        x = boundary.interior_point(tris, int(t), x, boundary.shadow_size(lights, x))
        for l, (lv, rad) in enumerate(lights):
            out[k, l] = rad * ref.irradiance_factor(tris, lv, x, ng, skip=t)
    return out


def check(got: np.ndarray, want: np.ndarray, max_rel=1e-3, rms_rel=1e-4):
    got = got.astype(np.float64)
    assert got.shape == want.shape
    assert np.isfinite(got).all()
    top = max(float(want.max()), 1e-300)
    err = np.abs(got - want)
    worst = int(np.argmax(err.max(axis=1)))
    assert err.max() <= max_rel * top, f"max error {err.max() / top:.3e} of the largest value at query {worst}: got {got[worst]}, want {want[worst]}"
    rms = float(np.sqrt((err ** 2).mean()))
    assert rms <= rms_rel * top, f"RMS error {rms / top:.3e} of the largest value"
    return err.max() / top, rms / top


def image_like(linespace, tmp_path, scene, width, height, stride, *extra):
    q_path = tmp_path / "q.npz"
    linespace("queries", scene, "--out", q_path, "--width", width, "--height", height, "--stride", stride)
    q = dict(np.load(q_path))
    out = tmp_path / "e.npy"
    linespace("shade", scene, "--queries", q_path, "--out", out, *extra)
    return q, np.load(out)


@pytest.mark.parametrize("occluders", ["triangles", "silhouettes"])
def test_cornell_box_image_like_matches_reference(linespace, tmp_path, occluders):
    scene = ROOT / "scenes" / "cornell" / "cornell.toml"
    q, got = image_like(linespace, tmp_path, scene, 64, 64, 2, "--occluders", occluders)
    check(got, reference_values(scene, q))


@pytest.mark.parametrize("occluders", ["triangles", "silhouettes"])
@pytest.mark.parametrize("name", ["sibenik", "conference"])
def test_real_scene_image_like_matches_reference(linespace, tmp_path, name, occluders):
    scene = ROOT / "scenes" / "bench" / f"{name}.toml"
    if not (SCENES / name).exists():
        pytest.skip("shared scenes not present")
    q, got = image_like(linespace, tmp_path, scene, 160, 90, 97, "--occluders", occluders)
    check(got, reference_values(scene, q))


def test_shade_is_identical_with_and_without_reuse_and_across_threads(linespace, tmp_path):
    scene = ROOT / "scenes" / "cornell" / "cornell.toml"
    q_path = tmp_path / "q.npz"
    linespace("queries", scene, "--out", q_path, "--width", 48, "--height", 48)
    outs = []
    for extra in [["--threads", 1], ["--threads", 2], ["--no-reuse"]]:
        o = tmp_path / f"o{len(outs)}.npy"
        linespace("shade", scene, "--queries", q_path, "--out", o, *extra)
        outs.append(np.load(o))
    assert np.array_equal(outs[0], outs[1]), "thread count changed the output"
    assert np.abs(outs[0] - outs[2]).max() <= 1e-5 * outs[0].max()


def test_cornell_box_agrees_with_brute_force_monte_carlo(linespace, tmp_path):
    scene = ROOT / "scenes" / "cornell" / "cornell.toml"
    tris, lights = ref.load_scene(scene)
    rng = np.random.default_rng(7)
    # Points on the floor (triangles 0, 1) and the back wall, some in penumbra of the blockers.
    pts, tri_ids, nrms = [], [], []
    for t in [0, 1, 4, 5]:
        tri = tris[t]
        for _ in range(3):
            a, b = rng.random(2)
            if a + b > 1:
                a, b = 1 - a, 1 - b
            pts.append(tri[0] + a * (tri[1] - tri[0]) + b * (tri[2] - tri[0]))
            n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
            nrms.append(n if n[1] > 0 or n[2] > 0 else -n)
            tri_ids.append(t)
    q_path = tmp_path / "q.npz"
    write_queries(q_path, tri_ids, pts, nrms)
    out = tmp_path / "e.npy"
    linespace("shade", scene, "--queries", q_path, "--out", out)
    got = np.load(out)[:, 0]
    samples = 200_000
    for k in range(len(pts)):
        n = np.asarray(nrms[k]) / np.linalg.norm(nrms[k])
        mc = lights[0][1] * ref.monte_carlo(tris, lights[0][0], pts[k], n, samples, rng, skip=tri_ids[k])
        # Uniform light sampling: the relative standard error is below ~1/sqrt(samples) * 3 here.
        assert abs(got[k] - mc) <= 4.0 * 3.0 / np.sqrt(samples) * max(mc, 0.05 * got.max()) + 1e-9, (k, got[k], mc)


def test_rendered_raw_image_matches_stored_independent_reference(linespace, tmp_path):
    """`render --raw` at the pixel centres against an image made by make_image_reference.py."""
    scene = ROOT / "scenes" / "cornell" / "cornell.toml"
    want = np.load(ROOT / "tests" / "data" / "cornell-32x32-reference.npy")
    raw, exr, png = tmp_path / "r.npy", tmp_path / "i.exr", tmp_path / "i.png"
    linespace("render", scene, "--width", 32, "--height", 32, "--out", exr, "--png", png, "--raw", raw, "--quiet")
    got = np.load(raw)
    assert got.shape == (32, 32) and got.dtype == np.float32
    assert exr.stat().st_size > 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    check(got.reshape(-1, 1), want.reshape(-1, 1))
