"""The unions' two 2D booleans held to each other on whole renders (`render::boolean`).

The points answered without a tree take the light part minus the silhouettes' non-zero
region (soft shadows) or the union of what lies within δ per half-cube face (AO) by a 2D
boolean: Clipper2 (`clipper2-rust`), cut into vertical strips beyond `STRIP_VERTICES`
vertices, up to `CLIPPER2_MAX_LOOPS` loops, `i_overlay` beyond.
`LINESPACE_UNION_BOOLEAN=i_overlay` runs `i_overlay` everywhere; the two libraries share no
code, so their images must agree to rounding on scenes where the union answers many points,
many of them by strips. (The default engine is also held to the independent references by the other
tests: `test_ambient_occlusion.py::test_union_within_delta_against_monte_carlo`, the fuzz
targets and `crates/render/tests`.)
"""

import json

import numpy as np
import pytest

from conftest import ROOT

SHARED = ROOT.parent / "shared" / "scenes"


def render(linespace, tmp_path, scene, name, extra, env=None, threads=2):
    raw, stats = tmp_path / f"{name}.npy", tmp_path / f"{name}.json"
    linespace("render", scene, *extra, "--threads", threads, "--out", tmp_path / f"{name}.exr", "--raw", raw, "--stats", stats, "--quiet", env=env)
    return np.load(raw), json.loads(stats.read_text())


@pytest.mark.parametrize("case", [
    # The dragon's self-shadowing and its penumbra on the ground: few loops per point, of
    # hundreds of vertices.
    ("dragon", "scenes/bench/dragon.toml", ["--width", 96, "--height", 54], 300, 300),
    # Conference's AO at δ 100: points that see thousands of chair loops within δ.
    ("conference-ao", "scenes/bench/conference.toml", ["--mode", "ao", "--delta", 100, "--width", 96, "--height", 54], 1000, 300),
])
def test_clipper2_and_i_overlay_agree_on_whole_renders(linespace, tmp_path, case):
    name, scene, extra, min_clipper2, min_strips = case
    if not (SHARED / "stanford-dragon").exists() and name == "dragon":
        pytest.skip("the shared dragon is not beside the repository")
    default, sd = render(linespace, tmp_path, ROOT / scene, "default", extra)
    other, so = render(linespace, tmp_path, ROOT / scene, "i_overlay", extra, env={"LINESPACE_UNION_BOOLEAN": "i_overlay"})
    assert np.isfinite(default).all() and np.isfinite(other).all()
    # Clipper2 ran by default, many booleans in strips; only i_overlay with the variable.
    assert sd["union_booleans_clipper2"] >= min_clipper2, sd["union_booleans_clipper2"]
    assert sd["union_boolean_strips"] >= min_strips, sd["union_boolean_strips"]
    assert sd["union_boolean_fallbacks"] == 0
    assert so["union_booleans_clipper2"] == 0 and so["union_booleans_i_overlay"] >= sd["union_booleans_clipper2"]
    assert sd["direct_union_points"] == so["direct_union_points"] > 0
    # Bit for bit on any number of threads: the loops reach the boolean in an order that
    # does not depend on a thread's history (Clipper2's output follows its input's order).
    one, _ = render(linespace, tmp_path, ROOT / scene, "one-thread", extra, threads=1)
    assert np.array_equal(one, default)
    top = float(np.abs(default).max())
    assert top > 0
    assert np.abs(default - other).max() <= 1e-7 * top, np.abs(default - other).max() / top
