"""An independent Monte Carlo reference for ambient occlusion (shares no code with linespace).

AO(x) = (1/pi) * integral over the upper hemisphere of vis(x, w) cos(theta) dw (or, uniform,
(1/2pi) * integral of vis(x, w) dw), vis = 1 when a
triangle is hit within distance delta (weighted by 1 - sqrt(t / delta) with falloff). Estimated
with an m x m stratified, jittered grid of cosine-weighted directions (r = sqrt(u), phi = 2 pi v),
each ray tested against every triangle that can come within delta of x (brute-force
Moller-Trumbore in numpy, float64). 512 x 512 = 262144 samples per point by default; the
stratification makes its error far smaller than that of as many independent samples.

A triangle lying entirely within `band` of the tangent plane through x does not count (the
coplanar band linespace documents: 1e-6 of the configuration's size), nor does the part within
the band of a triangle nearly parallel to that plane (within 1e-3 rad: a z-fighting twin of the
receiver), nor the point's own triangle; any other hit at t > 0 does, however close.
"""

from __future__ import annotations

import numpy as np


def directions(m: int, n: np.ndarray, rng: np.random.Generator, uniform: bool = False) -> np.ndarray:
    """m*m cosine-weighted (or, with `uniform`, uniformly distributed: z = u) unit directions
    about unit normal n, one per jittered stratum."""
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    u = (i.ravel() + rng.random(m * m)) / m
    v = (j.ravel() + rng.random(m * m)) / m
    r = np.sqrt(1.0 - u * u) if uniform else np.sqrt(u)
    phi = 2.0 * np.pi * v
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t = np.cross(n, a)
    t /= np.linalg.norm(t)
    b = np.cross(n, t)
    z = u if uniform else np.sqrt(np.maximum(0.0, 1.0 - u))
    return (r * np.cos(phi))[:, None] * t + (r * np.sin(phi))[:, None] * b + z[:, None] * n


def candidates(tris: np.ndarray, x: np.ndarray, n: np.ndarray, delta: float, band: float, skip: int | None) -> np.ndarray:
    """Indices of triangles that may be hit within delta: bounding sphere near x, not entirely
    within the band below/at the tangent plane."""
    c = tris.mean(axis=1)
    rad = np.linalg.norm(tris - c[:, None, :], axis=2).max(axis=1)
    near = np.linalg.norm(c - x, axis=1) - rad <= delta
    h = (tris - x) @ n
    above = (h > band).any(axis=1)
    keep = near & above
    if skip is not None and 0 <= skip < len(tris):
        keep[skip] = False
    return np.nonzero(keep)[0]


def ambient_occlusion(
    tris: np.ndarray,
    x: np.ndarray,
    n: np.ndarray,
    delta: float,
    falloff: bool = False,
    m: int = 512,
    seed: int = 0,
    skip: int | None = None,
    band: float | None = None,
    uniform: bool = False,
) -> float:
    n = np.asarray(n, dtype=np.float64)
    n = n / np.linalg.norm(n)
    x = np.asarray(x, dtype=np.float64)
    if band is None:
        band = 1e-6 * delta
    rng = np.random.default_rng(seed)
    d = directions(m, n, rng, uniform)
    best = np.full(len(d), np.inf)
    for k in candidates(tris, x, n, delta, band, skip):
        t0, t1, t2 = tris[k]
        e1, e2 = t1 - t0, t2 - t0
        p = np.cross(d, e2)
        det = p @ e1
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = x - t0
            u = (p @ s) * inv
            q = np.cross(s, e1)
            v = (d @ q) * inv
            t = np.full(len(d), q @ e2) * inv
            hit = (np.abs(det) > 1e-300) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t <= delta)
        # A triangle within 1e-3 rad of parallel to the tangent plane: its part within the band
        # lies in that plane (a z-fighting twin of the receiver) and does not count.
        nt = np.cross(e1, e2)
        lt = np.linalg.norm(nt)
        if lt > 0 and np.linalg.norm(np.cross(n, nt / lt)) < 1e-3:
            with np.errstate(invalid="ignore"):
                hit &= t * (d @ n) > band
        best = np.where(hit & (t < best), t, best)
    seen = np.isfinite(best)
    if falloff:
        w = np.where(seen, 1.0 - np.sqrt(np.minimum(best, delta) / delta), 0.0)
    else:
        w = seen.astype(np.float64)
    return float(w.mean())
