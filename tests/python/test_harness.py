"""The experiments harness's own arithmetic (bench/harness.py): scene variants, fits, TOML."""

import math
import sys
try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
import harness  # noqa: E402


def area(v):
    v = np.asarray(v, float)
    return 0.5 * np.linalg.norm(sum(np.cross(v[i], v[(i + 1) % len(v)]) for i in range(len(v))))


LIGHT = {"vertices": [[-10.0, 2.0, -1.0], [2.0, 2.0, -1.0], [2.0, 2.0, 1.0], [-10.0, 2.0, 1.0]], "radiance": 20.0}
TRI = {"vertices": [[0.0, 1.0, 0.0], [3.0, 1.0, 0.0], [0.0, 1.0, 1.0]], "radiance": 2.0}


@pytest.mark.parametrize("light", [LIGHT, TRI])
@pytest.mark.parametrize("n", [1, 2, 7, 36])
def test_split_light_tiles_it(light, n):
    parts = harness.split_light(light, n)
    assert len(parts) == n
    assert sum(area(p["vertices"]) for p in parts) == pytest.approx(area(light["vertices"]), rel=1e-12)
    n0 = np.cross(*(np.subtract(light["vertices"][1:3], light["vertices"][0])))
    for p in parts:
        assert p["radiance"] == light["radiance"] and len(p["vertices"]) >= 3
        v = np.asarray(p["vertices"])
        assert np.dot(np.cross(v[1] - v[0], v[2] - v[0]), n0) > 0  # emitting side kept


def test_scale_light_area():
    for f in (1, 4, 100):
        s = harness.scale_light(LIGHT, math.sqrt(f))
        assert area(s["vertices"]) == pytest.approx(f * area(LIGHT["vertices"]))
        assert np.mean(s["vertices"], axis=0) == pytest.approx(np.mean(LIGHT["vertices"], axis=0))


def test_toml_round_trip(tmp_path):
    d = {"mesh": ["a.obj", "b.obj"], "light": [LIGHT, TRI], "camera": {"eye": [0.0, 1.0, 2.5], "fov_y": 40.0, "width": 64},
         "ao": {"delta": 0.5, "falloff": False}}
    assert tomllib.loads(harness.toml_dump(d)) == d


def test_noise_fit_recovers_model():
    rows = [{"n": n, "seconds": 0.5 + 0.01 * n, "rms": 0.3 / math.sqrt(n)} for n in (16, 64, 256)]
    f = harness.noise_fit(rows)
    assert f["a"] == pytest.approx(0.3) and f["k"] == pytest.approx(-0.5)
    assert f["b"] == pytest.approx(0.01) and f["c"] == pytest.approx(0.5)
    e = harness.equal_time_quality(f, 2.5, 0.01)
    assert e["n_equal_time"] == pytest.approx(200)
    assert e["n_equal_quality"] == pytest.approx(900)
    assert e["seconds_equal_quality"] == pytest.approx(9.5)
    # Stratified samples converge faster: the slope is fitted.
    strat = [{"n": n, "seconds": 0.01 * n, "rms": 2.0 * n ** -0.75} for n in (16, 64, 256)]
    f = harness.noise_fit(strat)
    assert f["k"] == pytest.approx(-0.75) and f["a"] == pytest.approx(2.0)
    assert harness.equal_time_quality(f, 1.0, 0.01)["n_equal_quality"] == pytest.approx(200 ** (1 / 0.75))
    # Timings dominated by fixed costs: the fit falls back to time ∝ N through the largest run.
    flat = [{"n": n, "seconds": 1.0 - 1e-4 * n, "rms": 1 / math.sqrt(n)} for n in (16, 64, 256)]
    f = harness.noise_fit(flat)
    assert f["c"] == 0 and f["b"] == pytest.approx(flat[-1]["seconds"] / 256)
    assert not f["time_resolved"]


def test_noise_fit_on_split_times_ignores_the_fixed_parts_noise():
    # A small image of a large scene: a 2 s BVH build whose noise (±0.1 s) swamps the shading
    # (5 ms per 64 rays per point). Fitted over whole runs the slope would be that noise; fitted
    # over the shading alone it is the shading's, and the fixed part is what was measured.
    noise = {16: 0.1, 64: -0.1, 256: 0.0}
    rows = [{"n": n, "seconds": 2.0 + noise[n] + 5e-3 * n / 64, "fixed_seconds": 2.0 + noise[n],
             "shade_seconds": 5e-3 * n / 64, "rms": 0.3 / math.sqrt(n)} for n in (16, 64, 256)]
    f = harness.noise_fit(rows)
    assert f["split"] and f["b"] == pytest.approx(5e-3 / 64) and f["c"] == pytest.approx(2.0)
    assert f["fixed"] == pytest.approx(2.0)
    # The shading at 256 rays is 1% of the run: measurable in this model, but flagged.
    assert not f["time_resolved"]
    whole = harness.noise_fit([{k: v for k, v in r.items() if k not in ("fixed_seconds", "shade_seconds")} for r in rows])
    assert not whole["split"] and whole["b"] != pytest.approx(5e-3 / 64, rel=0.5)
    # Shading that dominates: resolved.
    busy = [dict(r, seconds=2.0 + 0.1 * n, shade_seconds=0.1 * n) for r, n in zip(rows, (16, 64, 256))]
    g = harness.noise_fit(busy)
    assert g["time_resolved"] and g["b"] == pytest.approx(0.1)


def test_power_fit():
    x = np.logspace(1, 4, 50)
    f = harness.power_fit(x, 3.0 * x ** 1.82)
    assert f["exponent"] == pytest.approx(1.82) and f["r2"] == pytest.approx(1.0)


def test_trace_tree_records_the_largest_tree(tmp_path):
    """`render --trace-tree` (Fig. 2.22): one row per query of the traced tree, which is the
    tree with the most points × occluders, and its memory never exceeds the run's peak."""
    import json

    sys.path.insert(0, str(ROOT / "tests" / "reference"))
    from conftest import runner

    run = runner()
    st = tmp_path / "s.json"
    run("render", ROOT / "scenes" / "cornell" / "cornell.toml", "--out", tmp_path / "c.exr", "--stats", st,
        "--width", 96, "--height", 96, "--trace-tree", "--quiet")
    s = json.load(open(st))
    tr = s["tree_trace"]
    n = len(tr["seconds"])
    assert n > 0 and len(tr["bytes"]) == n and len(tr["nodes"]) == n
    trees = [t for t in s["per_tree"] if not t["direct"]]  # tiles answered without a tree have no trace
    rows = [t for t in trees if t["triangle"] == tr["triangle"] and t["light"] == tr["light"]]
    assert any(t["points"] == n for t in rows)
    best = max(t["points"] * max(t["occluders"], 1) for t in trees)
    assert any(t["points"] * max(t["occluders"], 1) == best and t["points"] == n for t in rows)
    assert max(tr["bytes"]) <= s["peak_tree_bytes"] and sum(tr["seconds"]) <= s["time_query_seconds"] + 1e-9
    # Without the flag there is no trace.
    run("render", ROOT / "scenes" / "cornell" / "cornell.toml", "--out", tmp_path / "c.exr", "--stats", st,
        "--width", 32, "--height", 32, "--quiet")
    assert "tree_trace" not in json.load(open(st))
