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
AO = 128  # the AO checks' image size (64 with the scalar variant)


@pytest.fixture(scope="module")
def scene():
    global AO
    if lm.set_variant() == "scalar_rgb":
        # Without libLLVM >= 16 (see set_variant's warning) the Python AO integrator runs one
        # sample at a time: 64 x 64 pixels keep these tests to about a minute.
        AO = 64
        print("note: Mitsuba's scalar_rgb variant (no libLLVM >= 16): its AO checks run at 64 x 64")
    return linespace.Scene.load(CORNELL)


def interior(scene, W=W, H=H):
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
    W = H = AO
    ao = scene.render(width=W, height=H, mode="ao")
    img = lm.render(scene, spp=1024, width=W, height=H, integrator="ao")
    m = interior(scene, W, H)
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
    W = H = AO
    small = lm.render(scene, spp=256, width=W, height=H, integrator="ao", delta=0.05)
    large = lm.render(scene, spp=256, width=W, height=H, integrator="ao", delta=0.5)
    fall = lm.render(scene, spp=256, width=W, height=H, integrator="ao", delta=0.5, falloff=True)
    m = interior(scene, W, H)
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


# The variant choice (issue: the README's test command aborted with libLLVM 15). Each runs in
# its own process, since Dr.Jit loads libLLVM once, when first imported.

import glob  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

CHOOSE = """
import warnings, sys
{pre}
import linespace.mitsuba as lm
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    v = lm.set_variant()
print(v)
print(any("scalar_rgb" in str(x.message) and "libLLVM" in str(x.message) for x in w))
{post}
"""


def choose(pre="", post="", **env):
    e = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    e.update(env)
    code = CHOOSE.format(pre=pre, post=post)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=600)
    assert p.returncode == 0, f"exit {p.returncode}: {p.stderr[-2000:]}"
    return p.stdout.split()


def test_variant_without_any_libllvm_is_scalar_with_a_warning():
    out = choose(DRJIT_LIBLLVM_PATH="/nonexistent/libLLVM.so")
    assert out[:2] == ["scalar_rgb", "True"], out


def test_variant_never_llvm_when_drjit_reports_an_old_libllvm():
    # Dr.Jit reporting libLLVM 15 (what it loads by itself on a machine with 14 and 15 only).
    out = choose(pre="import drjit\ndrjit.detail.llvm_version = lambda: (15, 0, 6)")
    assert out[:2] == ["scalar_rgb", "True"], out
    p = subprocess.run([sys.executable, "-c", "import drjit\ndrjit.detail.llvm_version = lambda: (15, 0, 6)\n"
                        "import linespace.mitsuba as lm\ntry:\n    lm.set_variant('llvm_ad_mono')\nexcept RuntimeError as e:\n    print('refused', e)"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and p.stdout.startswith("refused") and "libLLVM 15" in p.stdout, (p.stdout, p.stderr[-1000:])


OLD_LLVM = sorted(f for f in glob.glob("/usr/lib/*/libLLVM-1[0-5].so*") + glob.glob("/usr/lib/llvm-1[0-5]/lib/libLLVM*.so*"))


@pytest.mark.skipif(not OLD_LLVM, reason="no libLLVM older than 16 on this machine")
def test_old_system_libllvm_renders_with_scalar_instead_of_aborting():
    # The real thing: Dr.Jit pointed at libLLVM 15 (or older) used to compile its probe kernel
    # and abort the process on the first real one.
    out = choose(post=f"""
import linespace
s = linespace.Scene.load({str(CORNELL)!r})
img = lm.render(s, spp=4, width=16, height=16)
ao = lm.render(s, spp=4, width=16, height=16, integrator="ao")
print(img.shape, float(img.sum()) > 0, float(ao.sum()) > 0)
""", DRJIT_LIBLLVM_PATH=OLD_LLVM[-1])
    assert out[:2] == ["scalar_rgb", "True"] and out[-2:] == ["True", "True"], out
