"""The Blender add-on (blender/linespace_bake) under `bpy` from PyPI, headless: closed forms
through the operator (a floor's corner, a floor before a wall, the irradiance under a square
light), per vertex into a colour attribute and per texel into an image (UV and row
conventions), the errors a user meets, and Cycles' own AO bake at a high sample count against
the exact values (same convention: cosine-weighted, within the distance)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "blender"))
import linespace_bake  # noqa: E402


@pytest.fixture(autouse=True)
def empty_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    linespace_bake.register()
    yield
    linespace_bake.unregister()


def select_only(obj):
    bpy.ops.object.select_all(action="DESELECT")
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def floor_before_wall(subdivisions=9, height=1.0):
    """A 2 x 2 floor (z = 0) with a wall along its edge y = -1, `height` high, 2000 wide."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=2)
    floor = bpy.context.active_object
    bpy.ops.mesh.primitive_plane_add(size=2, location=(0, -1, height / 2), rotation=(math.pi / 2, 0, 0))
    bpy.context.active_object.scale = (1000, height / 2, 1)
    select_only(floor)
    return floor


def colours(me, name):
    a = me.color_attributes[name]
    c = np.empty(len(a.data) * 4, np.float32)
    a.data.foreach_get("color", c)
    return c.reshape(-1, 4)


def cycles_ao_bake(obj, samples, distance):
    """Cycles' AO bake of the selected `obj` into a new float colour attribute (per vertex):
    CPU, no adaptive sampling (it stops at a noise threshold), no denoising, seed 7; the AO
    distance is the world's. Returns the baked accessibility per vertex."""
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.use_adaptive_sampling = False
    sc.cycles.use_denoising = False
    sc.cycles.samples = samples
    sc.cycles.seed = 7
    sc.world = sc.world or bpy.data.worlds.new("World")
    sc.world.light_settings.distance = distance
    ca = obj.data.color_attributes.new("cycles", "FLOAT_COLOR", "POINT")
    obj.data.color_attributes.active_color = ca
    sc.render.bake.target = "VERTEX_COLORS"
    bpy.ops.object.bake(type="AO")
    return colours(obj.data, "cycles")[:, 0]


def wall_accessibility(d, H=1.0):
    """Cosine-weighted accessibility of a floor point at distance d from an infinite wall."""
    return 1 - 0.5 * (1 - d / np.hypot(d, H))


def test_vertex_colours_match_the_closed_form():
    floor = floor_before_wall()
    assert bpy.ops.object.linespace_bake(mode="AO", distance=100.0) == {"FINISHED"}
    c = colours(floor.data, "linespace_AO")
    co = np.array([v.co[:] for v in floor.data.vertices])
    assert np.abs(c[:, 0] - wall_accessibility(co[:, 1] + 1)).max() < 2e-5
    assert np.all(c[:, 3] == 1) and floor.data.color_attributes.active_color.name == "linespace_AO"
    # Occlusion instead of accessibility, uniform weighting (the fraction of directions).
    bpy.ops.object.linespace_bake(mode="AO", distance=100.0, output="OCCLUSION", weighting="UNIFORM", name="occ")
    o = colours(floor.data, "occ")[:, 0]
    foot = np.isclose(co[:, 1], -1)
    assert np.allclose(o[foot], 0.5, atol=1e-5)  # half the directions at the wall's foot
    d = co[~foot, 1] + 1
    assert np.allclose(o[~foot], np.arctan(1 / d) / np.pi, atol=1e-4)  # uniform: the wall's angle over pi


def test_corner_of_a_room_and_modifiers_and_transforms():
    # A floor and two walls meeting at the origin, made of transformed (and one mirrored) planes.
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=4, y_subdivisions=4, size=2, location=(1, 1, 0))
    floor = bpy.context.active_object
    bpy.ops.mesh.primitive_plane_add(size=2, location=(1, 0, 1), rotation=(math.pi / 2, 0, 0))
    bpy.ops.mesh.primitive_plane_add(size=2, location=(0, 1, 1), rotation=(0, math.pi / 2, 0))
    bpy.context.active_object.scale = (-1, 1, 1)
    select_only(floor)
    bpy.ops.object.linespace_bake(mode="AO", distance=0.5, output="OCCLUSION")
    c = colours(floor.data, "linespace_AO")[:, 0]
    world = np.array([floor.matrix_world @ v.co for v in floor.data.vertices])
    at = lambda p: c[np.flatnonzero(np.all(np.isclose(world, p), axis=1))[0]]  # noqa: E731
    assert at([0, 0, 0]) == pytest.approx(0.75, abs=1e-5)   # the corner: three quarters
    assert at([1, 0, 0]) == pytest.approx(0.5, abs=1e-5)    # the foot of one wall
    assert at([1, 1, 0]) == pytest.approx(0.0, abs=1e-6)    # nothing within 0.5
    # A subdivision modifier changes the vertices: a colour attribute cannot take them.
    floor.modifiers.new("sub", "SUBSURF")
    with pytest.raises(RuntimeError, match="modifiers change its vertices"):
        bpy.ops.object.linespace_bake(mode="AO", distance=0.5)


def test_image_texture_in_the_uv_map(tmp_path):
    bpy.ops.mesh.primitive_plane_add(size=2)
    floor = bpy.context.active_object
    bpy.ops.mesh.primitive_plane_add(size=2, location=(0, -1, 0.5), rotation=(math.pi / 2, 0, 0))
    bpy.context.active_object.scale = (1000, 0.5, 1)
    select_only(floor)
    out = tmp_path / "lm.exr"
    bpy.ops.object.linespace_bake(mode="AO", distance=100.0, target="IMAGE", resolution=32, margin=2, name="lm", filepath=str(out))
    im = bpy.data.images["lm"]
    assert tuple(im.size) == (32, 32) and im.is_float and out.exists()
    px = np.empty(32 * 32 * 4, np.float32)
    im.pixels.foreach_get(px)
    px = px.reshape(32, 32, 4)  # Blender's rows from the bottom: v = (row + 1/2) / 32, y = 2v - 1
    d = 2 * (np.arange(32) + 0.5) / 32
    assert np.abs(px[:, :, 0] - wall_accessibility(d)[:, None]).max() < 2e-5
    # The arrays the add-on gathers: UVs (flipped to top-left) only for the target's triangles.
    from linespace_bake import core

    dg = bpy.context.evaluated_depsgraph_get()
    v, f, uv, ranges = core.gather(dg, list(bpy.context.scene.objects), [floor], True)
    s, n, t0, k = ranges[floor.name]
    assert (s, n, t0, k) == (0, 4, 0, 2) and len(f) == 4
    assert np.isfinite(uv[:2]).all() and np.isnan(uv[2:]).all()
    assert sorted(map(tuple, np.round(uv[:2].reshape(-1, 2), 6))) == sorted([(0, 1), (1, 1), (1, 0), (0, 1), (1, 0), (0, 0)])


def test_square_light_irradiance_and_shadow():
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=10, y_subdivisions=10, size=4)
    floor = bpy.context.active_object
    a, h, power = 1.0, 2.0, 100.0
    bpy.ops.object.light_add(type="AREA", location=(0, 0, h))
    light = bpy.context.active_object
    light.data.shape, light.data.size, light.data.energy = "SQUARE", a, power
    select_only(floor)
    bpy.ops.object.linespace_bake(mode="SHADOWS", name="E")
    E = colours(floor.data, "E")[:, 0]
    centre = int(np.flatnonzero(np.all(np.isclose(np.array([v.co[:] for v in floor.data.vertices]), 0), axis=1))[0])
    # Under the centre of a square: 4 x the corner formula of a rectangle; L = P / (pi a^2).
    X = Y = (a / 2) / h
    F = (X / np.sqrt(1 + X * X) * np.arctan(Y / np.sqrt(1 + X * X)) + Y / np.sqrt(1 + Y * Y) * np.arctan(X / np.sqrt(1 + Y * Y))) / (2 * np.pi)
    L = power / (np.pi * a * a)
    assert E[centre] == pytest.approx(L * np.pi * 4 * F, rel=1e-5)
    # A blocker between them shadows the centre entirely.
    bpy.ops.mesh.primitive_plane_add(size=2, location=(0, 0, 1))
    select_only(floor)
    bpy.ops.object.linespace_bake(mode="SHADOWS", name="E2")
    assert colours(floor.data, "E2")[centre, 0] == pytest.approx(0.0, abs=1e-9)


def test_errors_a_user_meets():
    bpy.ops.mesh.primitive_plane_add(size=2)
    plane = bpy.context.active_object
    bpy.ops.object.select_all(action="DESELECT")
    with pytest.raises(RuntimeError, match="no mesh object is selected"):
        bpy.ops.object.linespace_bake(mode="AO")
    select_only(plane)
    with pytest.raises(RuntimeError, match="no visible Square or Rectangle area light"):
        bpy.ops.object.linespace_bake(mode="SHADOWS")
    bpy.ops.object.light_add(type="AREA", location=(0, 0, 2))
    bpy.context.active_object.data.shape = "DISK"
    bpy.context.active_object.name = "Round"
    select_only(plane)
    with pytest.raises(RuntimeError, match="'Round' is a disk: linespace needs polygonal lights"):
        bpy.ops.object.linespace_bake(mode="SHADOWS")
    plane.data.uv_layers.remove(plane.data.uv_layers[0])
    with pytest.raises(RuntimeError, match="has no UV map"):
        bpy.ops.object.linespace_bake(mode="AO", target="IMAGE", resolution=16)
    assert bpy.context.scene.linespace_bake.distance == 1.0  # the panel's settings exist


def test_cycles_ao_bake_agrees_within_its_noise():
    """Cycles' AO bake (accessibility, cosine-weighted, within world distance) at 4096 samples
    without adaptive sampling or denoising, into a colour attribute of the same vertices."""
    floor = floor_before_wall()
    bpy.ops.object.linespace_bake(mode="AO", distance=100.0)
    exact = colours(floor.data, "linespace_AO")[:, 0]
    bpy.ops.object.linespace_bake(mode="AO", distance=100.0, weighting="UNIFORM", name="uniform")
    uniform = colours(floor.data, "uniform")[:, 0]
    cyc = cycles_ao_bake(floor, samples=4096, distance=100.0)
    # Binomial sigma at 4096 samples is at most 0.008; Cycles' stratified samples do better.
    assert np.abs(cyc - exact).max() < 0.01 and abs(np.mean(cyc - exact)) < 0.002
    # Uniform weighting is another quantity: Cycles is far from it (about 0.08 on average here).
    assert np.mean(cyc - uniform) > 0.05


def test_extension_zip_installs_and_bakes(tmp_path):
    """scripts/blender_extension.sh builds an extension zip (with a linespace wheel) that
    Blender installs, enables and runs (in a fresh process with its own user folder)."""
    import os
    import subprocess

    env = dict(os.environ, HOME=str(tmp_path / "home"))
    zip_path = tmp_path / "linespace_bake.zip"
    subprocess.run(["bash", str(ROOT / "scripts" / "blender_extension.sh"), str(zip_path)], check=True, cwd=ROOT)
    script = f"""
import math, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
assert bpy.ops.extensions.package_install_files(filepath={str(zip_path)!r}, repo="user_default", enable_on_install=True) == {{"FINISHED"}}
assert "bl_ext.user_default.linespace_bake" in bpy.context.preferences.addons.keys()
bpy.ops.mesh.primitive_plane_add(size=2)
floor = bpy.context.active_object
bpy.ops.mesh.primitive_plane_add(size=2, location=(0, -1, 0.5), rotation=(math.pi / 2, 0, 0))
bpy.context.active_object.scale = (1000, 0.5, 1)
bpy.ops.object.select_all(action="DESELECT"); floor.select_set(True)
bpy.context.view_layer.objects.active = floor
assert bpy.ops.object.linespace_bake(mode="AO", distance=100.0, output="OCCLUSION") == {{"FINISHED"}}
a = floor.data.color_attributes["linespace_AO"]
foot = [a.data[i].color[0] for i, v in enumerate(floor.data.vertices) if abs(v.co.y + 1) < 1e-6]
print("FOOT", foot)
assert all(abs(x - 0.5) < 1e-5 for x in foot), foot
"""
    r = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "FOOT" in r.stdout


def test_cycles_ao_bake_on_the_bunny():
    """Cycles' AO bake of the unit-size Stanford bunny (bun_zipper_res3, 1889 vertices) at 1024
    samples, distance 10 (unlimited), into a vertex colour attribute, against the mean over each
    vertex's faces of the exact accessibility at the vertex (the limit from the face): most
    vertices agree within Cycles' noise. Where they do not, the mesh folds at the vertex (a face
    turns more than 60 degrees from the vertex normal: creases, the open base): Cycles orients
    one hemisphere by the vertex normal there, while every face's value is checked against an independent Monte Carlo in
    docs/results/bake.md."""
    path = ROOT.parent / "shared" / "scenes" / "stanford-bunny" / "original" / "bun_zipper_res3.ply.gz"
    if not path.exists():
        pytest.skip("the shared scene set is not beside the repository")
    import linespace

    raw = linespace.Scene.load(path)
    V = (raw.vertices - raw.vertices.mean(axis=0)) / np.ptp(raw.vertices, axis=0).max()
    F = raw.faces
    me = bpy.data.meshes.new("bunny")
    me.from_pydata(V.tolist(), [], F.tolist())
    me.update()
    ob = bpy.data.objects.new("bunny", me)
    bpy.context.scene.collection.objects.link(ob)
    select_only(ob)
    cyc = cycles_ao_bake(ob, samples=1024, distance=10.0)
    s = linespace.Scene.from_arrays(V, F)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    corner = 1 - s.ambient_occlusion(np.repeat(np.arange(len(F)), 3), V[F.ravel()], np.repeat(n, 3, axis=0), delta=10.0)
    acc, cnt = np.zeros(len(V)), np.zeros(len(V))
    np.add.at(acc, F.ravel(), corner)
    np.add.at(cnt, F.ravel(), 1)
    mean = acc / np.maximum(cnt, 1)
    # How far the faces around a vertex turn from its (area-free) mean normal: folds of the scan.
    nu = n / np.linalg.norm(n, axis=1)[:, None]
    vn = np.zeros((len(V), 3))
    np.add.at(vn, F.ravel(), np.repeat(nu, 3, axis=0))
    vn /= np.maximum(np.linalg.norm(vn, axis=1), 1e-30)[:, None]
    fold = np.ones(len(V))
    np.minimum.at(fold, F.ravel(), np.einsum("ij,ij->i", np.repeat(nu, 3, axis=0), vn[F.ravel()]))
    d = np.abs(cyc - mean)
    assert np.median(d) < 0.002 and np.percentile(d, 90) < 0.01, np.percentile(d, [50, 90, 99])
    far = d > 0.05
    # Every vertex that disagrees is a fold: a face there turns more than 60 degrees from the
    # vertex normal Cycles orients its one hemisphere by.
    assert far.mean() < 0.05 and np.all(fold[far] < 0.5), fold[far]
    # The add-on's own bake (angle-weighted) of the same mesh is close to the unweighted mean.
    bpy.ops.object.linespace_bake(mode="AO", distance=10.0, weld_distance=0.0)
    ours = colours(me, "linespace_AO")[:, 0]
    assert np.median(np.abs(ours - mean)) < 0.002
