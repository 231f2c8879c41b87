"""The point a query on its triangle's boundary is answered for (linespace's documented rule,
re-implemented here in numpy without the engine's code, so that the references can be asked
at the same point).

A query x on triangle T (projected onto T's plane) is *on the boundary* when it lies within
tau = 1e-8 s of an edge line of T and no farther than tau outside T, and *touched* when a
triangle with a plane not parallel to T's comes within tau of x; s is the configuration's size
(delta for ambient occlusion; for soft shadows the distance from x to the farthest light
vertex). Such a query is answered for x' = x + eta u, u the unit direction to T's centroid,
eta = min(1e-7 s, 1e-3 |c - x|): the limit from T's interior. When x' is touched again
(within 1e-3 eta: the direction lies in a touching face), the directions to (c + v_i) / 2 are tried in turn.
"""

from __future__ import annotations

import numpy as np

ON_BOUNDARY_REL = 1e-8
INTO_TRIANGLE_REL = 1e-7


def shadow_size(lights, x) -> float:
    """The configuration's size of a soft-shadow query at x: the distance to the farthest vertex
    of any light (`lights` as exact_reference.load_scene gives them, or bare vertex arrays)."""
    vs = [np.asarray(l[0] if isinstance(l, tuple) else l, dtype=np.float64) for l in lights]
    return max((float(np.linalg.norm(v - x, axis=1).max()) for v in vs), default=0.0)


def point_triangle_distance(p: np.ndarray, t: np.ndarray) -> float:
    """Distance from p to the closed triangle t (3 x 3), by projection and edge segments."""
    a, b, c = t
    n = np.cross(b - a, c - a)
    ln = np.linalg.norm(n)
    if ln == 0:
        best = np.inf
    else:
        n = n / ln
        q = p - n * ((p - a) @ n)
        inside = all(np.cross(t[(k + 1) % 3] - t[k], q - t[k]) @ n >= 0 for k in range(3))
        best = abs((p - a) @ n) if inside else np.inf
    for k in range(3):
        u, v = t[k], t[(k + 1) % 3]
        e = v - u
        le = e @ e
        s = 0.0 if le == 0 else min(1.0, max(0.0, ((p - u) @ e) / le))
        best = min(best, float(np.linalg.norm(p - (u + s * e))))
    return best


def _unit_normal(t):
    n = np.cross(t[1] - t[0], t[2] - t[0])
    ln = np.linalg.norm(n)
    return None if ln <= 1e-14 * max((t[1] - t[0]) @ (t[1] - t[0]), (t[2] - t[0]) @ (t[2] - t[0])) else n / ln


def _touched(tris, own, n, x, tau):
    tris = np.asarray(tris, dtype=np.float64)
    near = ((tris.min(axis=1) <= x + tau) & (tris.max(axis=1) >= x - tau)).all(axis=1)
    for i in np.nonzero(near)[0]:
        t = tris[i]
        if i == own:
            continue
        nt = _unit_normal(t)
        if nt is None or abs(nt @ n) >= 1.0 - 1e-9:
            continue
        if point_triangle_distance(x, t) <= tau:
            return True
    return False


def interior_point(tris: np.ndarray, own: int, x, s: float) -> np.ndarray:
    """The point the query (triangle `own` of `tris`, position x) is answered for, at size s."""
    t = np.asarray(tris[own], dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    n = _unit_normal(t)
    if n is None or not (s > 0):
        return x
    x = x - n * ((x - t[0]) @ n)
    tau = ON_BOUNDARY_REL * s
    d = [np.cross(n, t[(k + 1) % 3] - t[k]) @ (x - t[k]) / np.linalg.norm(t[(k + 1) % 3] - t[k]) for k in range(3)]
    on_boundary = min(d) >= -tau and min(d) < tau
    if not (on_boundary or _touched(tris, own, n, x, tau)):
        return x
    c = t.mean(axis=0)
    first = None
    for target in (c, (c + t[0]) / 2, (c + t[1]) / 2, (c + t[2]) / 2):
        dist = np.linalg.norm(target - x)
        if dist == 0:
            continue
        eta = min(INTO_TRIANGLE_REL * s, 1e-3 * dist)
        p = x + (target - x) * (eta / dist)
        if not _touched(tris, own, n, p, 1e-3 * eta):
            return p
        if first is None:
            first = p
    return first if first is not None else x
