"""Write the stored image reference of the Cornell scene: Σ radiance·E at every pixel centre,
computed entirely by the independent reference (its own camera rays, its own ray/triangle
intersection, its own exact irradiance). Run from the repository root:

    python3 tests/reference/make_image_reference.py 32 32 tests/data/cornell-32x32-reference.npy
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import exact_reference as ref  # noqa: E402

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib


def primary(tris, eye, d):
    """Closest hit of the ray eye + t d over all triangles (double precision, brute force)."""
    e1 = tris[:, 1] - tris[:, 0]
    e2 = tris[:, 2] - tris[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = eye - tris[:, 0]
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
    ok = (np.abs(det) > 1e-300) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    if not ok.any():
        return None
    k = int(np.argmin(np.where(ok, t, np.inf)))
    return k, eye + t[k] * d


def main(width, height, out, scene="scenes/cornell/cornell.toml"):
    spec = tomllib.loads(Path(scene).read_text())
    cam = spec["camera"]
    tris, lights = ref.load_scene(Path(scene))
    eye, target, up = (np.array(cam[k], dtype=float) for k in ("eye", "target", "up"))
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    tup = np.cross(right, fwd)
    th = np.tan(np.radians(cam["fov_y"]) / 2)
    img = np.zeros((height, width))
    for j in range(height):
        for i in range(width):
            x = 2 * (i + 0.5) / width - 1
            y = 1 - 2 * (j + 0.5) / height
            d = fwd + x * th * (width / height) * right + y * th * tup
            hit = primary(tris, eye, d)
            if hit is None:
                continue
            k, p = hit
            tri = tris[k]
            n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
            n /= np.linalg.norm(n)
            if n @ d > 0:
                n = -n
            img[j, i] = sum(rad * ref.irradiance_factor(tris, lv, p, n, skip=k) for lv, rad in lights)
    np.save(out, img.astype(np.float64))


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3])
