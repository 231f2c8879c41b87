"""Adversarial configurations, each checked against the independent exact reference.

Every scene has a floor quad (triangles 0 and 1, y = 0, normal +y) as the receiver, a light, and
occluders built to hit one degenerate case of the engine. Query points are random points of the
floor (fixed seed) plus points chosen on shadow boundaries and contact lines.
"""

import numpy as np
import pytest

from conftest import write_queries
from test_soft_shadows import check, reference_values

FLOOR = [[(-2, 0, -2), (-2, 0, 2), (2, 0, 2)], [(-2, 0, -2), (2, 0, 2), (2, 0, -2)]]
QUAD = [(-0.5, 2.0, -0.3), (0.5, 2.0, -0.3), (0.5, 2.0, 0.3), (-0.5, 2.0, 0.3)]  # emits down


def write_scene(dir, tris, light, scale=1.0, offset=(0.0, 0.0, 0.0)):
    tris = (np.asarray(FLOOR + list(tris), dtype=np.float64) * scale) + np.asarray(offset)
    light = np.asarray(light, dtype=np.float64) * scale + np.asarray(offset)
    with open(dir / "m.obj", "w") as f:
        for t in tris:
            for v in t:
                f.write("v %.17g %.17g %.17g\n" % tuple(v))
        for i in range(len(tris)):
            f.write(f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}\n")
    verts = ", ".join("[%.17g, %.17g, %.17g]" % tuple(v) for v in light)
    (dir / "s.toml").write_text(f'mesh = "m.obj"\n[[light]]\nvertices = [{verts}]\nradiance = 1.0\n')
    return dir / "s.toml"


def floor_points(rng, n, extra=(), scale=1.0, offset=(0.0, 0.0, 0.0)):
    pts = [(rng.uniform(-1.9, 1.9), 0.0, rng.uniform(-1.9, 1.9)) for _ in range(n)] + list(extra)
    pts = np.asarray(pts) * scale + np.asarray(offset)
    tri = []
    for p in (pts - np.asarray(offset)) / scale:
        tri.append(0 if p[2] - p[0] >= 0 else 1)  # the diagonal x = z splits the quad
    return np.asarray(tri), pts, np.tile([0.0, 1.0, 0.0], (len(pts), 1))


def run_case(linespace, tmp_path, tris, light=QUAD, n=60, extra=(), scale=1.0, offset=(0.0, 0.0, 0.0), seed=1):
    scene = write_scene(tmp_path, tris, light, scale, offset)
    rng = np.random.default_rng(seed)
    tri, pos, nrm = floor_points(rng, n, extra, scale, offset)
    write_queries(tmp_path / "q.npz", tri, pos, nrm)
    linespace("shade", scene, "--queries", tmp_path / "q.npz", "--out", tmp_path / "o.npy")
    got = np.load(tmp_path / "o.npy")
    want = reference_values(scene, {"triangle": tri, "position": pos, "normal": nrm})
    return check(got, want), got, want


def soup(rng, n, lo=(-1.5, -0.3, -1.5), hi=(1.5, 2.3, 1.5), size=0.8):
    c = rng.uniform(lo, hi, size=(n, 1, 3))
    return c + rng.uniform(-0.5, 0.5, size=(n, 3, 3)) * size


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_interpenetrating_soup_crossing_both_planes(linespace, tmp_path, seed):
    rng = np.random.default_rng(seed)
    run_case(linespace, tmp_path, soup(rng, 40), seed=seed)


@pytest.mark.parametrize(
    "light",
    [
        [(-0.4, 2.0, -0.3), (0.5, 2.0, 0.1), (-0.2, 2.0, 0.4)][::-1],  # triangle
        [(-1.5, 2.0, -0.05), (1.5, 2.0, -0.05), (1.5, 2.0, 0.05), (-1.5, 2.0, 0.05)],  # long thin quad
        [(0.6 * np.cos(a), 2.0, -0.6 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 7)[:-1]],  # hexagon
        [(-0.5, 1.5, -0.5), (0.5, 2.5, -0.5), (0.5, 2.5, 0.5), (-0.5, 1.5, 0.5)],  # tilted quad
    ],
    ids=["triangle", "long-thin-quad", "hexagon", "tilted"],
)
def test_light_shapes(linespace, tmp_path, light):
    rng = np.random.default_rng(5)
    run_case(linespace, tmp_path, soup(rng, 25), light=light)


def test_occluder_plane_splits_the_light(linespace, tmp_path):
    # Vertical walls whose planes cut through the light (Fig. 2.13), one crossing the light plane.
    tris = [
        [(0.0, 0.5, -1.0), (0.0, 1.8, -1.0), (0.0, 1.8, 1.0)],
        [(0.1, 0.2, -0.5), (-0.2, 2.6, 0.0), (0.1, 0.9, 0.7)],
        [(-1.0, 1.0, 0.1), (1.0, 1.0, 0.1), (0.0, 2.5, 0.1)],
    ]
    run_case(linespace, tmp_path, tris)


def test_occluders_touching_and_piercing_the_receiver(linespace, tmp_path):
    # A wall standing on the floor, a leg piercing it, a ramp touching it; points on the contact line.
    tris = [
        [(0.3, 0.0, -1.0), (0.3, 1.0, -1.0), (0.3, 0.0, 1.0)],
        [(-0.5, -0.4, -0.5), (-0.4, 1.2, -0.5), (-0.5, 1.2, -0.4)],
        [(-1.5, 0.0, 0.5), (-0.5, 0.6, 0.5), (-1.5, 0.0, 1.5)],
    ]
    extra = [(0.3, 0.0, z) for z in np.linspace(-0.9, 0.9, 7)] + [(-1.5, 0.0, 0.8)]
    run_case(linespace, tmp_path, tris, extra=extra)


def test_coplanar_duplicate_and_degenerate_occluders(linespace, tmp_path):
    t = [(-0.3, 1.0, -0.3), (0.3, 1.0, -0.2), (0.0, 1.0, 0.4)]
    tris = [
        t, t, t[::-1],  # duplicates, one reversed
        [(-0.2, 1.0, -0.3), (0.35, 1.0, -0.1), (0.05, 1.0, 0.45)],  # overlapping, coplanar
        [(-1.0, 0.0, -1.0), (1.0, 0.0, -1.0), (0.0, 0.0, 1.0)],  # on the receiver plane
        [(-0.5, 2.0, 0.4), (0.5, 2.0, 0.4), (0.0, 2.0, 0.9)],  # in the light's plane
        [(0.0, 1.5, 0.0), (0.0, 1.5, 0.0), (0.3, 1.4, 0.2)],  # zero area
        [(-1.0, 1.2, 0.0), (1.0, 1.2, 0.0), (0.0, 1.2, 1e-7)],  # sliver
        [(-1.0, 0.7, -0.8), (1.0, 0.71, -0.8), (1.0, 0.7, -0.79)],  # needle
    ]
    run_case(linespace, tmp_path, tris)


def test_points_on_shadow_boundaries(linespace, tmp_path):
    # An occluder edge aligned with the light's edge: the umbra/penumbra boundaries fall on
    # x = +-0.25 (light edge to occluder edge projected), sampled exactly.
    tris = [[(-0.25, 1.0, -0.15), (0.25, 1.0, -0.15), (0.25, 1.0, 0.15)], [(-0.25, 1.0, -0.15), (0.25, 1.0, 0.15), (-0.25, 1.0, 0.15)]]
    extra = [(x, 0.0, z) for x in (-0.75, -0.5, 0.0, 0.5, 0.75) for z in (-0.45, -0.3, 0.0, 0.3, 0.45)]
    run_case(linespace, tmp_path, tris, extra=extra)


@pytest.mark.parametrize("scale,offset", [(1e-4, (0, 0, 0)), (1e4, (0, 0, 0)), (1.0, (1e5, -3e4, 2e5)), (1e-3, (50.0, 10.0, -20.0))])
def test_scaled_and_translated_scenes(linespace, tmp_path, scale, offset):
    rng = np.random.default_rng(11)
    run_case(linespace, tmp_path, soup(rng, 20), scale=scale, offset=offset)


def test_light_facing_away_gives_zero(linespace, tmp_path):
    scene = write_scene(tmp_path, [], QUAD[::-1])
    rng = np.random.default_rng(3)
    tri, pos, nrm = floor_points(rng, 10)
    write_queries(tmp_path / "q.npz", tri, pos, nrm)
    linespace("shade", scene, "--queries", tmp_path / "q.npz", "--out", tmp_path / "o.npy")
    assert (np.load(tmp_path / "o.npy") == 0).all()


def test_receiver_seen_edge_on_and_points_behind_light(linespace, tmp_path):
    # The light is vertical (its plane contains floor points); points behind it get nothing.
    light = [(0.0, 0.5, -0.5), (0.0, 0.5, 0.5), (0.0, 1.5, 0.5), (0.0, 1.5, -0.5)]  # emits towards -x
    rng = np.random.default_rng(4)
    run_case(linespace, tmp_path, soup(rng, 15, size=0.5), light=light, extra=[(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)])


def test_z_fighting_twin_of_the_receiver_does_not_black_it_out(linespace, tmp_path):
    # The floor again, 3e-7 of the scene's size above itself (single-precision duplicate), and a
    # genuine occluder: the twin is part of the receiver, not a blocker hovering over it.
    twin = [[(-2, 1e-6, -2), (-2, 1e-6, 2), (2, 1e-6, 2)], [(-2, 1e-6, -2), (2, 1e-6, 2), (2, 1e-6, -2)]]
    tris = twin + [[(-0.2, 1.0, -0.2), (0.3, 1.0, -0.1), (0.0, 1.0, 0.3)]]
    (_, _), got, want = run_case(linespace, tmp_path, tris)
    assert (got > 0).mean() > 0.9


def test_lid_hovering_within_the_coplanar_band_does_not_block(linespace, tmp_path):
    # A large triangle lying over the floor at heights 0 to 2e-6 (a single-precision modelling
    # slip, as in Conference): within the coplanar band, so part of the receiver.
    lid = [[(-2, 0, -2), (2, 1e-6, -2), (0, 2e-6, 2)]]
    (_, _), got, want = run_case(linespace, tmp_path, lid)
    assert (got > 0).all()


def test_no_light_leaks_under_a_wall_standing_on_the_receiver(linespace, tmp_path):
    """A wall standing on the floor between the light and points at its foot (1e-7 to 1e-9 from
    it, on the dark side): no light may pass under it. Clipping every occluder by the receiver's
    plane lifted by the coplanar band used to leave a slit there."""
    wall = [[(0.3, 0.0, -2.0), (0.3, 0.0, 2.0), (0.3, 1.5, 2.0)], [(0.3, 0.0, -2.0), (0.3, 1.5, 2.0), (0.3, 1.5, -2.0)]]
    light = [(-1.5, 1.0, -0.3), (-0.5, 1.0, -0.3), (-0.5, 1.0, 0.3), (-1.5, 1.0, 0.3)]
    extra = [(0.3 + 1e-7, 0.0, 0.1), (0.3 + 1e-9, 0.0, -0.2), (0.3 + 1e-6, 0.0, 0.4), (0.3 - 1e-7, 0.0, 0.2)]
    _, got, want = run_case(linespace, tmp_path, wall, light=light, n=20, extra=extra)
    assert np.all(got[-4:-1] == 0.0), got[-4:]
    assert got[-1] > 0.0


def test_t_junctions_and_cracks_between_neighbours(linespace, tmp_path):
    """A square occluder meshed with a T-junction (one side split by a vertex that lies on the
    neighbours' edge), and a second one cut along its diagonal with a crack of 1e-9 between the
    halves: the union blocks like the whole squares (the reference subtracts the union), light
    passes the crack only in proportion to its width; points under the junction and the crack."""
    y = 1.0
    t_junction = [
        [(-0.9, y, -0.4), (-0.5, y, -0.4), (-0.5, y, 0.4)],  # big triangle: edge (-0.5,-0.4)-(-0.5,0.4)
        [(-0.9, y, -0.4), (-0.5, y, 0.4), (-0.9, y, 0.4)],
        [(-0.5, y, -0.4), (-0.1, y, -0.4), (-0.5, y, 0.0)],  # two on the right share the midpoint
        [(-0.5, y, 0.0), (-0.1, y, -0.4), (-0.1, y, 0.4)],  # (-0.5, 0), which is a T-junction
        [(-0.5, y, 0.0), (-0.1, y, 0.4), (-0.5, y, 0.4)],
    ]
    g = 1e-9
    crack = [
        [(0.1, y, -0.4), (0.9, y, -0.4), (0.9, y, 0.4)],
        [(0.1, y + 0.0, -0.4 + g), (0.9 - g, y, 0.4), (0.1, y, 0.4)],
    ]
    extra = [(-0.5 * 2, 0.0, 0.0), (-1.0, 0.0, 0.4), (0.5 * 2 - 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (-1.0, 0.0, -0.3)]
    (_, _), got, want = run_case(linespace, tmp_path, t_junction + crack, extra=extra)


def test_occluder_parallel_to_the_light_just_below_it(linespace, tmp_path):
    """Occluders parallel to the light, 1e-3 and 1e-5 below its plane and overlapping it, and one
    exactly in its plane beside it: near-contact cases of the light's coplanar band."""
    tris = [
        [(-0.3, 2.0 - 1e-3, -0.2), (0.2, 2.0 - 1e-3, -0.2), (0.2, 2.0 - 1e-3, 0.25)],
        [(0.1, 2.0 - 1e-5, 0.0), (0.6, 2.0 - 1e-5, 0.0), (0.6, 2.0 - 1e-5, 0.5)],
        [(0.5, 2.0, -0.3), (1.0, 2.0, -0.3), (1.0, 2.0, 0.3)],
    ]
    run_case(linespace, tmp_path, tris)


@pytest.mark.parametrize("seed", [4, 5])
def test_light_split_into_parts_for_huge_shafts(linespace, tmp_path, seed, monkeypatch):
    """With the tiling threshold forced down to 2 candidates, tiles split to single points and
    the light is cut into up to 4096 parts per point (Section 2.5.3's route for shafts too big
    for one tree): the sum over the parts must still equal the reference, and the default run."""
    rng = np.random.default_rng(seed)
    tris = soup(rng, 90, size=0.6)
    scene = write_scene(tmp_path, tris, QUAD)
    tri, pos, nrm = floor_points(rng, 40, extra=[(0.0, 0.0, 0.0), (0.5, 0.0, 0.3)])
    write_queries(tmp_path / "q.npz", tri, pos, nrm)
    linespace("shade", scene, "--queries", tmp_path / "q.npz", "--out", tmp_path / "default.npy")
    monkeypatch.setenv("LINESPACE_TILE_MAX_OCCLUDERS", "2")
    monkeypatch.setenv("LINESPACE_TILE_MIN_POINTS", "2")
    # Every split made, whether or not it narrows the shafts (down to single points).
    monkeypatch.setenv("LINESPACE_TILE_NARROWING", "inf")
    # Trees for every tile (a single point is otherwise answered without one, on the whole light).
    linespace("shade", scene, "--queries", tmp_path / "q.npz", "--out", tmp_path / "split.npy", "--stats", tmp_path / "s.json", "--direct-points", 0)
    got, base = np.load(tmp_path / "split.npy"), np.load(tmp_path / "default.npy")
    import json
    st = json.load(open(tmp_path / "s.json"))
    assert st["trees"] > len(tri) + 10  # the light was split for many points
    want = reference_values(scene, {"triangle": tri, "position": pos, "normal": nrm})
    check(got, want)
    assert np.allclose(got, base, atol=1e-6 * base.max())


def bumpy_patch(rng, cells=24, size=0.25, height=0.3, amp=0.01):
    """A finely tessellated bumpy surface (a heightfield over a square of side `size`, cells of
    about 0.01) above the floor: a dense mesh whose triangles hold a few query points each."""
    u = np.linspace(-size / 2, size / 2, cells + 1)
    h = lambda x, z: height + amp * np.sin(80 * x + 1.0) * np.cos(60 * z) + amp * 0.3 * np.sin(360 * x * z)
    tris = []
    for i in range(cells):
        for j in range(cells):
            a, b, c, d = [(u[i + di], h(u[i + di], u[j + dj]), u[j + dj]) for di, dj in [(0, 0), (1, 0), (1, 1), (0, 1)]]
            tris += [[a, c, b], [a, d, c]]  # normals up (+y)
    return np.asarray(tris)


# A wall light low beside the patch (elevation 6-22 degrees, emitting towards -x): the bumps
# (slopes up to 39 degrees) shadow each other.
WALL_LIGHT = [(2.0, 0.5, -0.3), (2.0, 0.5, 0.3), (2.0, 1.1, 0.3), (2.0, 1.1, -0.3)]
# A wall light crossing the patch's plane (y = 0.3): the points see only its part above their
# own tangent planes, grazing, and the separating plane must tilt toward the light.
CROSSING_LIGHT = [(1.5, 0.0, -0.3), (1.5, 0.0, 0.3), (1.5, 0.9, 0.3), (1.5, 0.9, -0.3)]


@pytest.mark.parametrize("seed,light", [(6, WALL_LIGHT), (7, WALL_LIGHT), (8, CROSSING_LIGHT), (9, CROSSING_LIGHT)])
def test_dense_mesh_receivers_share_trees_in_clusters(linespace, tmp_path, seed, light, monkeypatch):
    """Receiver clusters (beyond the thesis): points on neighbouring small triangles of a bumpy
    tessellated surface share one tree above a separating plane, the surface's own bumps (the
    slab below it) subtracted per point. Self-shadowing of the bumps, occluders above, and the
    patch's shadow on the floor: against the reference, and against the run without clusters."""
    rng = np.random.default_rng(seed)
    patch = bumpy_patch(rng)
    above = soup(rng, 12, lo=(0.4, 0.3, -0.4), hi=(1.6, 0.9, 0.4), size=0.2)
    scene = write_scene(tmp_path, list(patch) + list(above), light)
    # Two or three points on each triangle of the patch's central part, and some on the floor.
    tri, pos = [], []
    for k, t in enumerate(patch):
        c = t.mean(axis=0)
        if abs(c[0]) > 0.07 or abs(c[2]) > 0.07:
            continue
        for _ in range(rng.integers(1, 4)):
            w = rng.dirichlet([1, 1, 1])
            tri.append(2 + k)
            pos.append(w @ t)
    ft, fp, _ = floor_points(rng, 30)
    tri, pos = np.concatenate([tri, ft]), np.concatenate([pos, fp])
    nrm = np.tile([0.0, 1.0, 0.0], (len(tri), 1))
    write_queries(tmp_path / "q.npz", tri, pos, nrm)
    linespace("shade", scene, "--queries", tmp_path / "q.npz", "--out", tmp_path / "o.npy", "--stats", tmp_path / "s.json")
    import json
    st = json.load(open(tmp_path / "s.json"))
    assert st["clusters"] >= 5 and st["cluster_points"] >= len(tri) // 3, (st["clusters"], st["cluster_points"])
    got = np.load(tmp_path / "o.npy")
    want = reference_values(scene, {"triangle": tri, "position": pos, "normal": nrm})
    assert (want > 0).sum() > 10 and (want < 0.99 * want.max()).sum() > 10  # lit and shadowed points
    check(got, want)
    # Silhouette trees in the clusters (the patch's triangles are welded by position).
    linespace("shade", scene, "--queries", tmp_path / "q.npz", "--out", tmp_path / "sil.npy", "--occluders", "silhouettes", "--stats", tmp_path / "t.json")
    assert np.allclose(got, np.load(tmp_path / "sil.npy"), rtol=0, atol=1e-6 * want.max())
    st = json.load(open(tmp_path / "t.json"))
    assert st["occluders"] == "silhouettes" and st["event_edges_total"] < st["edges_total"]
    monkeypatch.setenv("LINESPACE_CLUSTER_POINTS", "0")
    linespace("shade", scene, "--queries", tmp_path / "q.npz", "--out", tmp_path / "n.npy")
    assert np.allclose(got, np.load(tmp_path / "n.npy"), rtol=0, atol=1e-6 * want.max())


def tessellated_plate_and_wall():
    """A plate at y = 1 of 4 x 3 grid cells (two missing: an L-shaped hole), cells split along
    either diagonal, one fanned about its centre, one with a triangle wound the other way; and
    a wall standing on the floor at x = 0.6 of 2 x 2 quads: coplanar neighbours that merge into
    convex polygons, and some that must not."""
    tris = []
    xs, zs = np.linspace(-1.0, 1.0, 5), np.linspace(-0.6, 0.6, 4)
    for i in range(4):
        for j in range(3):
            a, b = (xs[i], 1.0, zs[j]), (xs[i + 1], 1.0, zs[j])
            c, d = (xs[i + 1], 1.0, zs[j + 1]), (xs[i], 1.0, zs[j + 1])
            mode = (i * 3 + j) % 5
            if (i, j) in ((1, 1), (2, 1)):
                continue  # the hole
            if mode == 0:
                tris += [[a, b, c], [a, c, d]]
            elif mode == 1:
                tris += [[a, b, d], [b, c, d]]
            elif mode == 2:
                e = tuple((np.asarray(a) + np.asarray(c)) / 2)
                tris += [[a, b, e], [b, c, e], [c, d, e], [d, a, e]]
            elif mode == 3:
                tris += [[a, b, c], [a, d, c]]  # the second wound the other way
            else:
                tris += [[a, c, b], [a, d, c]]
    ys, wz = np.linspace(0.0, 0.8, 3), np.linspace(-0.8, 0.8, 3)
    for i in range(2):
        for j in range(2):
            p = lambda y, z: (0.6, y, z)
            tris += [[p(ys[i], wz[j]), p(ys[i + 1], wz[j]), p(ys[i + 1], wz[j + 1])], [p(ys[i], wz[j]), p(ys[i + 1], wz[j + 1]), p(ys[i], wz[j + 1])]]
    return tris


def test_merged_coplanar_occluders_against_the_reference(linespace, tmp_path):
    """Soft shadows of a tessellated plate and wall: the default engine merges coplanar
    neighbours into convex polygons; the independent reference sees the triangles. Points under
    the plate's cell edges and hole, at the wall's foot (contact points) and beside it; the
    engine with every triangle alone must agree to rounding."""
    light = [(-0.8, 2.0, -0.5), (0.8, 2.0, -0.5), (0.8, 2.0, 0.5), (-0.8, 2.0, 0.5)]  # emits down, as QUAD
    extra = [(x, 0.0, z) for x in (-0.5, 0.0, 0.25) for z in (-0.2, 0.0, 0.2)]
    extra += [(0.6, 0.0, z) for z in (-0.4, 0.0, 0.4)] + [(0.6 + 1e-7, 0.0, 0.1), (0.6 - 1e-7, 0.0, -0.1)]
    (_, _), got, want = run_case(linespace, tmp_path, tessellated_plate_and_wall(), light=light, n=50, extra=extra)
    linespace("shade", tmp_path / "s.toml", "--queries", tmp_path / "q.npz", "--out", tmp_path / "t.npy", "--no-merge-coplanar")
    alone = np.load(tmp_path / "t.npy").astype(np.float64)
    assert np.abs(alone - got).max() <= 1e-6 * max(float(want.max()), 1e-300)
    assert (got[:, 0] < 0.5 * want.max()).any() and (got[:, 0] > 0.9 * want.max()).any()  # shadow and light both sampled
