"""Lightmaps (`linespace bake --per texel`, `Scene.bake(per="texel")`): texel-centre values
are the engine's exact values at those points of the triangles (and match the closed form of a
floor before a wall); padding past the chart borders; the mesh's own UVs (OBJ `vt`, PLY `u v`,
glTF `TEXCOORD_0`, one top-left convention) and generated ones (xatlas) through the CLI."""

import base64
import json
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

import linespace

ROOT = Path(__file__).resolve().parents[2]
CORNELL = ROOT / "scenes" / "cornell" / "cornell.toml"
sys.path.insert(0, str(ROOT / "tests" / "reference"))
from conftest import runner  # noqa: E402

H_WALL, WIDE = 1.0, 1000.0


def floor_and_wall_obj(path, uv_lo=0.0, uv_hi=1.0):
    """A floor (x, z in [0, 4], y = 0, facing +y) with UVs u = x/4, v = z/4 mapped into
    [uv_lo, uv_hi], before a wide wall on z = 0 of height 1 facing +z (no UVs)."""
    s = uv_hi - uv_lo
    lines = [
        "v 0 0 0", "v 0 0 4", "v 4 0 4", "v 4 0 0",                    # floor
        f"v {-WIDE} 0 0", f"v {WIDE} 0 0", f"v {WIDE} {H_WALL} 0", f"v {-WIDE} {H_WALL} 0",  # wall
    ]
    # OBJ's vt has v up: the texel row of floor point z is at image v = z/4 (top-left), vt = 1 - that.
    for x, z in ((0, 0), (0, 4), (4, 4), (4, 0)):
        lines.append(f"vt {uv_lo + s * x / 4} {1 - (uv_lo + s * z / 4)}")
    lines += ["f 1/1 2/2 3/3", "f 1/1 3/3 4/4", "f 5 6 7", "f 5 7 8"]
    path.write_text("\n".join(lines) + "\n")
    return path


def texel_centres(w, h):
    x, y = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    return x, y


def test_texels_are_the_engines_exact_values_and_the_closed_form(tmp_path):
    sc = linespace.Scene.load(floor_and_wall_obj(tmp_path / "fw.obj"))
    uv = sc.uv
    assert uv.shape == (4, 3, 2) and np.isnan(uv[2:]).all()
    assert np.allclose(uv[0], [[0, 0], [0, 1], [1, 1]])  # top-left convention: v = z / 4
    n = 16
    img = sc.bake("ao", per="texel", resolution=n, padding=0, delta=1e4)
    assert img.shape == (n, n) and np.isfinite(img).all()
    x, y = texel_centres(n, n)
    px, pz = 4 * x, 4 * y
    # The closed form for a floor point at distance d from a wall of height H: (1 - d/sqrt(d^2 + H^2)) / 2.
    want = 0.5 * (1 - pz / np.hypot(pz, H_WALL))
    assert np.abs(img - want).max() < 2e-3
    # The engine's value at the texel centre's point of its triangle; on the diagonal, where
    # both triangles hold the centre, the mean of both (each the limit from its own interior).
    pts = np.stack([px.ravel(), np.zeros(n * n), pz.ravel()], axis=1)
    up = np.tile([0.0, 1.0, 0.0], (n * n, 1))
    # Triangle 0 is (0,0,0) (0,0,4) (4,0,4): the side z >= x; triangle 1 the side x >= z.
    a0 = sc.ambient_occlusion(np.zeros(n * n, int), pts, up, delta=1e4)
    a1 = sc.ambient_occlusion(np.ones(n * n, int), pts, up, delta=1e4)
    zx, xx = pz.ravel(), px.ravel()
    want_engine = np.where(zx > xx, a0, np.where(xx > zx, a1, (a0.astype(np.float64) + a1) / 2))
    assert np.allclose(img.ravel(), want_engine, atol=1e-7)
    # Accessibility is the complement, and soft shadows need a light.
    acc = sc.bake("ao", per="texel", resolution=n, padding=0, delta=1e4, complement=True)
    assert np.allclose(acc, 1 - img, atol=1e-6)


def test_padding_fills_past_the_chart_and_nothing_else(tmp_path):
    sc = linespace.Scene.load(floor_and_wall_obj(tmp_path / "fw.obj", 0.25, 0.75))
    n = 16
    img0 = sc.bake("ao", per="texel", resolution=n, padding=0, delta=1e4)
    img = sc.bake("ao", per="texel", resolution=n, padding=2, delta=1e4)
    st = sc.stats["lightmap"]
    assert (st["width"], st["height"], st["padding"], st["texels_baked"], st["texels_padded_or_baked"]) == (n, n, 2, 64, 144)
    assert st["triangles_without_uv"] == 2 and st["uv_area"] == pytest.approx(0.25)
    # Restricted to the floor's first triangle: the other's texels stay empty (before padding).
    half = sc.bake("ao", per="texel", resolution=n, padding=0, delta=1e4, triangles=[0])
    assert sc.stats["lightmap"]["triangles_without_uv"] == 0
    # Off the diagonal (shared by both triangles, where the full bake takes their mean) the
    # values are the full bake's.
    off = (half != 0) & ~np.eye(n, dtype=bool)
    assert 0 < np.count_nonzero(half) < 64 and np.array_equal(half[off], img0[off])
    inside = np.zeros((n, n), bool)
    inside[4:12, 4:12] = True
    ring = np.zeros((n, n), bool)
    ring[2:14, 2:14] = True
    ring &= ~inside
    assert (img0[inside] > 0).all() and (img0[~inside] == 0).all()
    assert np.array_equal(img[inside], img0[inside])
    assert (img[ring] > 0).all() and (img[~(inside | ring)] == 0).all()
    # A padded texel is the mean of its filled neighbours: within their range.
    assert img[3, 4:12].min() >= img0[4, 4:12].min() - 1e-6 and img[3, 4:12].max() <= img0[4, 4:12].max() + 1e-6
    # The first ring next to a chart edge repeats the edge (its three neighbours along the edge).
    assert img[3, 6] == pytest.approx(img0[4, 5:8].mean(), abs=1e-6)


def test_uv_loaders_agree_on_the_convention(tmp_path):
    # PLY u v (v up, as OBJ's vt).
    ply = tmp_path / "q.ply"
    ply.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "property float u\nproperty float v\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 0 1\n1 0 0 1 1\n1 1 0 1 0\n0 1 0 0 0\n4 0 1 2 3\n"
    )
    u_ply = linespace.Scene.load(ply).uv
    # glTF TEXCOORD_0 (already top-left).
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    tex = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = pos.tobytes() + tex.tobytes() + idx.tobytes()
    g = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}]}],
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                        {"buffer": 0, "byteOffset": 80, "byteLength": 12}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
                      {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
                      {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    }
    (tmp_path / "q.gltf").write_text(json.dumps(g))
    u_gltf = linespace.Scene.load(tmp_path / "q.gltf").uv
    # OBJ vt (v up).
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nf 1/1 2/2 3/3 4/4\n")
    u_obj = linespace.Scene.load(tmp_path / "q.obj").uv
    want = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], np.float32)
    for u in (u_ply, u_gltf, u_obj):
        assert np.array_equal(u, want)
    assert linespace.Scene.load(CORNELL).uv is None


def test_texel_errors(tmp_path):
    sc = linespace.Scene.load(CORNELL)
    with pytest.raises(ValueError, match="no UVs"):
        sc.bake("ao", per="texel")
    with pytest.raises(ValueError, match="shape"):
        sc.bake("ao", per="texel", uv=np.zeros((3, 3, 2)))
    with pytest.raises(ValueError, match="resolution"):
        sc.bake("ao", per="texel", uv=np.zeros((sc.triangle_count, 3, 2)), resolution=0)
    with pytest.raises(ValueError, match="texel"):
        sc.bake("ao", per="vertex", resolution=64)
    run = runner()
    r = run("bake", CORNELL, "--mode", "ao", "--per", "texel", "--uv", "mesh", "--out", tmp_path / "x.exr", check=False)
    assert r.returncode != 0 and "cornell" in r.stderr and "no UVs" in r.stderr and not (tmp_path / "x.exr").exists()
    r = run("bake", CORNELL, "--per", "texel", "--resolution", "12y", "--out", tmp_path / "x.exr", check=False)
    assert r.returncode != 0 and "--resolution" in r.stderr
    r = run("bake", CORNELL, "--per", "texel", "--out", tmp_path / "x.ply", check=False)
    assert r.returncode != 0 and ".exr or .png" in r.stderr


def test_cli_generated_atlas_round_trip(tmp_path):
    """--uv generate: xatlas charts in the unit square, the mesh written with them (OBJ vt), and
    the same lightmap again from that OBJ's own UVs."""
    run = runner()
    out = tmp_path / "lm.exr"
    run("bake", CORNELL, "--mode", "ao", "--delta", "0.3", "--per", "texel", "--resolution", "128", "--padding", "2",
        "--uv", "generate", "--out", out, "--raw", tmp_path / "lm.npy", "--stats", tmp_path / "st.json", "--quiet")
    img = np.load(tmp_path / "lm.npy")
    st = json.loads((tmp_path / "st.json").read_text())["lightmap"]
    assert img.shape == (128, 128) and np.isfinite(img).all() and (img >= 0).all() and (img <= 1 + 1e-6).all()
    assert st["triangles_without_uv"] == 0 and st["uv_area"] <= 1.0 and st["texels_baked"] > 0.3 * 128 * 128
    assert st["texels_padded_or_baked"] > st["texels_baked"]
    assert out.exists() and (tmp_path / "lm.obj").exists()
    meshed = linespace.Scene.load(tmp_path / "lm.obj")
    assert meshed.triangle_count == linespace.Scene.load(CORNELL).triangle_count
    uv = meshed.uv
    assert np.isfinite(uv).all() and uv.min() >= 0 and uv.max() <= 1
    # The scene's own lights and settings are not in the OBJ: compare AO, which needs none.
    again = meshed.bake("ao", per="texel", resolution=128, padding=2, delta=0.3)
    # UVs pass through text (1 - v in float32): a texel centre on a chart edge may change side.
    assert np.mean(np.abs(again - img) > 1e-5) < 0.01
    # The PNG is 16-bit linear grey.
    run("bake", tmp_path / "lm.obj", "--mode", "ao", "--delta", "0.3", "--per", "texel", "--resolution", "128",
            "--padding", "2", "--uv", "mesh", "--out", tmp_path / "again.png", "--quiet")
    data = (tmp_path / "again.png").read_bytes()
    w, h, depth, colour = struct.unpack(">IIBB", data[16:26])
    assert (w, h, depth, colour) == (128, 128, 16, 0)


def test_atlas_unwrap_packs_charts_in_the_unit_square():
    from linespace import atlas

    sc = linespace.Scene.load(CORNELL)
    uv = atlas.unwrap(sc.vertices, sc.faces, resolution=256, padding=3)
    assert uv.shape == (sc.triangle_count, 3, 2) and uv.dtype == np.float32
    assert np.isfinite(uv).all() and uv.min() >= 0 and uv.max() <= 1
    # Charts do not overlap: the triangles' UV areas sum to at most the square, and no texel
    # centre lies strictly inside two triangles.
    a = uv[:, 1] - uv[:, 0]
    b = uv[:, 2] - uv[:, 0]
    area = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum() / 2
    assert 0.2 < area <= 1.0
    x, y = texel_centres(256, 256)
    count = np.zeros((256, 256), int)
    for t in uv.astype(np.float64):
        def edge(p, q):
            return (q[0] - p[0]) * (y - p[1]) - (x - p[0]) * (q[1] - p[1])
        e = np.stack([edge(t[1], t[2]), edge(t[2], t[0]), edge(t[0], t[1])])
        tol = 1e-9
        count += (np.all(e > tol, axis=0) | np.all(e < -tol, axis=0)).astype(int)
    assert count.max() == 1 and count.sum() > 0.2 * 256 * 256
    with pytest.raises(ValueError, match="must be"):
        atlas.unwrap(sc.vertices[:, :2], sc.faces)
