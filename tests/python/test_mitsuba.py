"""linespace.mitsuba: the exported scene and the `linespace_ao` integrator make Mitsuba 3 estimate
what linespace computes exactly. Mitsuba is an independent renderer (its own BVH, sampling and
camera code), so these are the external peer's checks: no bias beyond its noise on the pixels
where both see the same surface."""

import numpy as np
import pytest
from pathlib import Path

import linespace

mi = pytest.importorskip("mitsuba", reason="pip install mitsuba (tests/requirements.txt)")
import linespace.mitsuba as lm  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CORNELL = ROOT / "scenes" / "cornell" / "cornell.toml"
W = H = 128


@pytest.fixture(scope="module")
def scene():
    lm.set_variant()
    return linespace.Scene.load(CORNELL)


def interior(scene):
    """Pixels whose 3x3 neighbourhood sees one triangle (pixel filter and pixel centre agree)."""
    q = scene.camera_queries(width=W, height=H)
    tri = np.full((H, W), -1)
    tri[q["pixel"][:, 1], q["pixel"][:, 0]] = q["triangle"]
    pad = np.pad(tri, 1, constant_values=-2)
    ok = tri >= 0
    for dj in range(3):
        for di in range(3):
            ok &= pad[dj:dj + H, di:di + W] == tri
    return ok


def test_direct_matches_exact_radiance(scene):
    exact = scene.render(width=W, height=H) / np.pi
    img = lm.render(scene, spp=1024, width=W, height=H)
    assert img.shape == (H, W) and np.isfinite(img).all()
    m = interior(scene) & (img < 2.0)  # the emitter itself (radiance 10) is not shaded by linespace
    assert m.sum() > 0.3 * W * H
    bias = (img - exact)[m].mean() / exact[m].mean()
    assert abs(bias) < 0.01, bias
    lit = m & (exact > np.median(exact[m]))
    rel = np.abs(img - exact)[lit] / exact[lit]
    assert np.median(rel) < 0.05, np.median(rel)
    # Back faces too: the tilted plate under the light is seen from below its winding's side
    # (triangles 36 and 37), lit from the camera's side.
    q = scene.camera_queries(width=W, height=H)
    on = np.zeros((H, W), bool)
    sel = np.isin(q["triangle"], [36, 37])
    on[q["pixel"][sel, 1], q["pixel"][sel, 0]] = True
    pad = np.pad(on, 1)
    plate = on & (exact > 0)
    for dj in range(3):
        for di in range(3):
            plate &= pad[dj:dj + H, di:di + W]
    assert plate.sum() >= 3
    assert np.abs(img - exact)[plate].mean() < 0.05 * exact[plate].mean()
    # The blockers' shadows are in the compared pixels (a wrong occluder set would show).
    assert (exact[m] < 0.5 * np.median(exact[m])).any()


def test_ao_plugin_matches_exact_ao(scene):
    ao = scene.render(width=W, height=H, mode="ao")
    img = lm.render(scene, spp=1024, width=W, height=H, integrator="ao")
    m = interior(scene)
    err = (1.0 - img) - ao
    assert abs(err[m].mean()) < 0.005, err[m].mean()
    assert np.sqrt((err[m] ** 2).mean()) < 0.03
    # Off geometry both are 0 (the image is 1 - AO on geometry, as `render --mode ao` writes it).
    q = scene.camera_queries(width=W, height=H)
    covered = np.zeros((H, W), bool)
    covered[q["pixel"][:, 1], q["pixel"][:, 0]] = True
    bg = ~covered
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            bg &= ~np.roll(np.roll(covered, dj, 0), di, 1)  # away from geometry's edges
    assert bg.sum() > 0 and (img[bg] == 0).all() and (ao[~covered] == 0).all()


def test_ao_plugin_delta_and_falloff(scene):
    small = lm.render(scene, spp=256, width=W, height=H, integrator="ao", delta=0.05)
    large = lm.render(scene, spp=256, width=W, height=H, integrator="ao", delta=0.5)
    fall = lm.render(scene, spp=256, width=W, height=H, integrator="ao", delta=0.5, falloff=True)
    m = interior(scene)
    # Less occlusion with a shorter reach, and with the falloff weighting.
    assert small[m].mean() > large[m].mean() + 0.05
    assert fall[m].mean() > large[m].mean() + 0.02
    exact_fall = 1.0 - scene.render(width=W, height=H, mode="ao", delta=0.5, falloff=True)
    assert abs((fall - exact_fall)[m].mean()) < 0.01


def test_errors(scene):
    with pytest.raises(ValueError, match="integrator"):
        lm.scene_dict(scene, integrator="path")
    with pytest.raises(ValueError, match="delta must be positive"):
        lm.scene_dict(scene, integrator="ao", delta=-1.0)
    nocam = linespace.Scene.from_arrays(np.eye(3), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="no camera"):
        lm.scene_dict(nocam)
