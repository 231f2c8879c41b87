"""An independent exact reference for soft-shadow irradiance (shares no code with linespace).

For a point x with unit normal n and a convex polygonal light S, the irradiance factor
E/L = integral over the visible part of S of cos(theta) d(omega) is computed by:

1. clipping S to the upper half-space of the plane through x with normal n;
2. clipping every scene triangle to the region where it can meet a segment from x to the light:
   strictly in front of the light's plane, strictly nearer to it than x, and strictly above the
   receiver's plane, and then to the pyramid from x over the clipped light widened twice about
   its centre (a piece touching x would otherwise project to huge coordinates);
3. projecting each clipped piece centrally from x onto the light's plane, in 2D coordinates of
   that plane, and subtracting their union from the clipped light with GEOS (shapely),
   snap-rounded on a grid of 1e-12 of the configuration's size (the pieces share edges along
   the pyramid's planes, which a floating overlay can get wrong);
4. Lambert's contour formula over every ring of the visible region (holes included, by the
   orientation of their rings).

A Monte Carlo estimator with its own ray/triangle test is here too (numpy, brute force).
"""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon as ShPolygon

try:  # TOML reader: stdlib on 3.11+, the tomli package before.
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib


def load_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    opener = gzip.open if str(path).endswith(".gz") else open
    verts, faces = [], []
    with opener(path, "rt") as f:
        for line in f:
            p = line.split()
            if not p:
                continue
            if p[0] == "v":
                verts.append([float(c) for c in p[1:4]])
            elif p[0] == "f":
                idx = []
                for tok in p[1:]:
                    i = int(tok.split("/")[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                for k in range(1, len(idx) - 1):
                    faces.append([idx[0], idx[k], idx[k + 1]])
    return np.array(verts, dtype=np.float64), np.array(faces, dtype=np.int64)


def load_scene(toml_path: Path):
    """Triangles (T,3,3) in linespace's index order, and the lights [(vertices, radiance)]."""
    spec = tomllib.loads(Path(toml_path).read_text())
    meshes = spec["mesh"] if isinstance(spec["mesh"], list) else [spec["mesh"]]
    tris = []
    for m in meshes:
        v, f = load_obj(Path(toml_path).parent / m)
        tris.append(v[f])
    lights = [(np.array(l["vertices"], dtype=np.float64), float(l["radiance"])) for l in spec["light"]]
    return np.concatenate(tris), lights


def clip(poly: np.ndarray, n: np.ndarray, d: float, tol: float) -> np.ndarray:
    """Keep the part of a convex polygon where n.p + d > tol (Sutherland-Hodgman)."""
    if len(poly) == 0:
        return poly
    f = poly @ n + d - tol
    out = []
    k = len(poly)
    for i in range(k):
        a, b, fa, fb = poly[i], poly[(i + 1) % k], f[i], f[(i + 1) % k]
        if fa >= 0:
            out.append(a)
        if (fa > 0 > fb) or (fa < 0 < fb):
            out.append(a + (b - a) * (fa / (fa - fb)))
    return np.array(out) if len(out) >= 3 else np.zeros((0, 3))


def band(t: np.ndarray, n: np.ndarray, coplanar: float, tol: float) -> float:
    """The clipping offset of triangle t against a plane of unit normal n: the coplanar band for
    triangles within 1e-3 rad of parallel to the plane (their part within the band lies in it),
    the plain tolerance for steeper ones (a wall standing on the receiver is cut at the plane
    itself, leaving no slit under it)."""
    on = np.cross(t[1] - t[0], t[2] - t[0])
    ln = np.linalg.norm(on)
    if ln == 0:
        return coplanar
    return coplanar if np.linalg.norm(np.cross(n, on / ln)) < 1e-3 else tol


def lambert_ring(ring3d: np.ndarray, x: np.ndarray, n: np.ndarray) -> float:
    """Signed 1/2 sum theta_i n.gamma_i over a closed ring (without repeated end point)."""
    u = ring3d - x
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    v = np.roll(u, -1, axis=0)
    c = np.cross(u, v)
    s = np.linalg.norm(c, axis=1)
    dot = np.einsum("ij,ij->i", u, v)
    theta = np.arctan2(s, dot)
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.where(s[:, None] > 0, c / s[:, None], 0.0)
    return 0.5 * float(np.sum(theta * (g @ n)))


class LightFrame:
    def __init__(self, verts: np.ndarray):
        self.o = verts.mean(axis=0)
        nrm = np.cross(verts[1] - verts[0], verts[2] - verts[0])
        self.n = nrm / np.linalg.norm(nrm)  # emitting side
        e1 = verts[1] - verts[0]
        self.e1 = e1 / np.linalg.norm(e1)
        self.e2 = np.cross(self.n, self.e1)

    def to2d(self, p: np.ndarray) -> np.ndarray:
        q = p - self.o
        return np.stack([q @ self.e1, q @ self.e2], axis=-1)

    def to3d(self, uv: np.ndarray) -> np.ndarray:
        return self.o + uv[:, :1] * self.e1 + uv[:, 1:2] * self.e2

    def dist(self, p: np.ndarray) -> np.ndarray:
        return (p - self.o) @ self.n


def irradiance_factor(tris: np.ndarray, light: np.ndarray, x: np.ndarray, n: np.ndarray, skip: int | None = None) -> float:
    """Exact E/L at x (normal n) from the convex light polygon, occluded by the triangles."""
    n = n / np.linalg.norm(n)
    fr = LightFrame(light)
    dx = float(fr.dist(x[None])[0])
    if dx <= 0:
        return 0.0
    scale = max(float(np.abs(light - x).max()), 1e-300)
    tol = 1e-10 * scale
    # Nearly parallel geometry within 1e-6 of the configuration's size of the receiver's or the
    # light's plane lies in it (single-precision meshes carry z-fighting twins of their surfaces
    # that far apart); see band().
    coplanar = 1e-6 * scale
    lit = clip(light, n, -float(n @ x), 0.0)
    if len(lit) < 3:
        return 0.0
    lit2 = ShPolygon(fr.to2d(lit))
    # Cull: triangles entirely outside the pyramid from x over the clipped light, or outside the slab.
    cand = np.ones(len(tris), dtype=bool)
    if skip is not None:
        cand[skip] = False
    d = (tris - fr.o) @ fr.n
    cand &= ~(d <= tol).all(axis=1) & ~(d >= dx - tol).all(axis=1)
    above = (tris - x) @ n
    cand &= ~(above <= tol).all(axis=1)
    k = len(lit)
    centre = lit.mean(axis=0)
    wide = centre + 2.0 * (lit - centre)
    pyramid = []
    for i in range(k):
        pn = np.cross(lit[i] - x, lit[(i + 1) % k] - x)
        if pn @ (centre - x) < 0:
            pn = -pn
        cand &= ~(((tris - x) @ pn) < -1e-12 * np.linalg.norm(pn) * scale).all(axis=1)
        pw = np.cross(wide[i] - x, wide[(i + 1) % k] - x)
        pyramid.append(pw / np.linalg.norm(pw) * (1.0 if pw @ (centre - x) > 0 else -1.0))
    shadows = []
    for t in tris[cand]:
        p = clip(t, fr.n, -float(fr.n @ fr.o), band(t, fr.n, coplanar, tol))  # in front of the light
        # Above the receiver; a steep occluder is kept down to tol below its plane, so that no
        # slit of height tol opens under it (a face touching x along a crease let grazing light
        # through such a slit: a leak of (tol / distance)^2).
        p = clip(p, n, -float(n @ x), band(t, n, coplanar, -tol))
        if len(p) < 3:
            continue
        # What is left entirely within the band of either plane lies in it (decided before the
        # cut below, which is this reference's own: a steep face touching x — the other side
        # of a crease through x — keeps only a sliver nearer to the light than x, and that
        # sliver lies within the band although the face does not).
        if (fr.dist(p) <= coplanar).all() or ((p - x) @ n <= coplanar).all():
            continue
        p = clip(p, -fr.n, float(fr.n @ fr.o) + dx, tol)  # nearer to the light than x
        if len(p) < 3:
            continue
        # Within the pyramid from x over the lit part of the light, widened twice about its
        # centre (so that the cut edges stay off the light): a piece grazing x would otherwise
        # project to a polygon of huge coordinates, whose overlay with the light loses
        # GEOS's precision (a bumpy surface lit at grazing angles: errors of 1e-2).
        for pn in pyramid:
            p = clip(p, pn, -float(pn @ x), 0.0)
        if len(p) < 3:
            continue
        dp = fr.dist(p)
        proj = x + (p - x) * (dx / (dx - dp))[:, None]
        sp = ShPolygon(fr.to2d(proj))
        if not sp.is_valid:
            sp = sp.buffer(0)
        if sp.area > 0:
            shadows.append(sp)
    # Snap-rounded overlay (GEOS OverlayNG on a grid of 1e-12 of the configuration's size):
    # shadows cut along the same pyramid planes share edges, which floating overlay can get
    # wrong (a Cornell point lost 8% of its shadow so); the grid moves edges by 1e-12 at most.
    grid = 1e-12 * scale
    vis = shapely.difference(lit2, shapely.union_all(shadows, grid_size=grid), grid_size=grid) if shadows else lit2
    total = 0.0
    for g in getattr(vis, "geoms", [vis]):
        if g.is_empty or g.geom_type != "Polygon":
            continue
        g = shapely.geometry.polygon.orient(g, sign=1.0)
        for ring in [g.exterior, *g.interiors]:
            uv = np.array(ring.coords)[:-1]
            if len(uv) >= 3:
                total += lambert_ring(fr.to3d(uv), x, n)
    return abs(total)


def monte_carlo(tris: np.ndarray, light: np.ndarray, x: np.ndarray, n: np.ndarray, samples: int, rng: np.random.Generator, skip: int | None = None) -> float:
    """Brute-force estimate of E/L with uniform samples on the light (Moller-Trumbore in numpy)."""
    n = n / np.linalg.norm(n)
    fr = LightFrame(light)
    # Uniform points on the convex light by its fan.
    a = np.array([0.5 * np.linalg.norm(np.cross(light[k] - light[0], light[k + 1] - light[0])) for k in range(1, len(light) - 1)])
    area = a.sum()
    which = rng.choice(len(a), size=samples, p=a / area)
    r1, r2 = rng.random(samples), rng.random(samples)
    s = np.sqrt(r1)
    y = light[0] * (1 - s)[:, None] + light[1 + which] * (s * (1 - r2))[:, None] + light[2 + which] * (s * r2)[:, None]
    dvec = y - x
    r2n = np.einsum("ij,ij->i", dvec, dvec)
    cx = dvec @ n
    cy = -(dvec @ fr.n)
    ok = (cx > 0) & (cy > 0)
    visible = ok.copy()
    keep = np.ones(len(tris), dtype=bool)
    if skip is not None:
        keep[skip] = False
    for t in tris[keep]:
        e1, e2 = t[1] - t[0], t[2] - t[0]
        p = np.cross(dvec, e2)
        det = p @ e1
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            sv = x - t[0]
            u = (p @ sv) * inv
            q = np.cross(sv, e1)
            v = (dvec @ q) * inv
            tt = (q @ e2) * inv
        hit = (np.abs(det) > 1e-300) & (u >= 0) & (v >= 0) & (u + v <= 1) & (tt > 1e-7) & (tt < 1 - 1e-7)
        visible &= ~hit
    contrib = np.where(visible, cx * cy / (r2n * r2n), 0.0)
    return float(contrib.mean() * area)
