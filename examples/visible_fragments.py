"""What no sampler can give: the exact visible part of the light seen from one point.

A point on the Cornell box floor in the penumbra of the blockers; `visible_light` returns the
visible fragments of the ceiling light as convex polygons. They are drawn over the light
polygon (grey: hidden, yellow: visible) as an SVG and a PNG, and their Lambert integral is
checked against `irradiance`.

    python3 examples/visible_fragments.py        # writes out/examples/fragments.{svg,png}
"""

from pathlib import Path

import numpy as np

import linespace
from _images import write_png

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "examples"

scene = linespace.Scene.load(ROOT / "scenes" / "cornell" / "cornell.toml")
light = scene.lights[0]
# A floor point (y = 0) under the blockers, looking up; find its triangle by a camera-free
# search: the floor triangle whose projection contains the point.
x = np.array([0.02, 0.0, -0.02])
n = np.array([0.0, 1.0, 0.0])
tris = scene.vertices[scene.faces]
on_floor = [i for i, t in enumerate(tris) if np.allclose(t[:, 1], 0.0)]


def inside(t, p):
    a, b, c = t[:, [0, 2]]
    q = p[[0, 2]]
    cross = lambda u, v: u[0] * v[1] - u[1] * v[0]  # noqa: E731
    d = [cross(b - a, q - a), cross(c - b, q - b), cross(a - c, q - c)]
    return all(v >= 0 for v in d) or all(v <= 0 for v in d)


tri = next(i for i in on_floor if inside(tris[i], x))
frags = scene.visible_light(x, n, 0, triangle=tri)
e = scene.irradiance([tri], x, n)[0, 0]


def lambert(poly, x, n):
    """∫cos dω over a polygon seen from x: ½ Σ θ_i n·γ_i (Lambert's formula)."""
    u = poly - x
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.roll(u, -1, axis=0)
    c = np.cross(u, v)
    s = np.linalg.norm(c, axis=1)
    theta = np.arctan2(s, np.einsum("ij,ij->i", u, v))
    return abs(0.5 * np.sum(theta * ((c / s[:, None]) @ n)))


total = light["radiance"] * sum(lambert(f, x, n) for f in frags)
full = light["radiance"] * lambert(light["vertices"], x, n)
print(f"{len(frags)} visible fragments; irradiance {e:.5f} = Σ fragments {total:.5f} "
      f"({100 * total / full:.1f}% of the unoccluded {full:.5f})")

# Draw in the light's plane (x, z), 512 px wide.
lv = light["vertices"]
lo, hi = lv.min(0), lv.max(0)
scale = 512 / (hi[0] - lo[0])
W, H = 512, int((hi[2] - lo[2]) * scale) + 1


def px(p):
    return (p[0] - lo[0]) * scale, (p[2] - lo[2]) * scale


def path(poly):
    return "M " + " L ".join(f"{a:.2f},{b:.2f}" for a, b in map(px, poly)) + " Z"


svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}">',
       f'<path d="{path(lv)}" fill="#555" stroke="black"/>']
svg += [f'<path d="{path(f)}" fill="#ffd23f" stroke="#b08000" stroke-width="0.5"/>' for f in frags]
svg.append("</svg>")
OUT.mkdir(parents=True, exist_ok=True)
(OUT / "fragments.svg").write_text("\n".join(svg))

# The same as a PNG, by testing pixel centres against the convex fragments.
jj, ii = np.mgrid[0:H, 0:W]
P = np.stack([lo[0] + (ii + 0.5) / scale, lo[2] + (jj + 0.5) / scale], axis=-1)


def covers(poly):
    q = poly[:, [0, 2]]
    r = np.roll(q, -1, axis=0)
    cr = [(b[0] - a[0]) * (P[..., 1] - a[1]) - (b[1] - a[1]) * (P[..., 0] - a[0]) for a, b in zip(q, r)]
    return np.all(np.stack(cr) >= 0, axis=0) | np.all(np.stack(cr) <= 0, axis=0)


img = np.zeros((H, W, 3), np.uint8)
img[covers(lv)] = (85, 85, 85)
for f in frags:
    img[covers(f)] = (255, 210, 63)
write_png(OUT / "fragments.png", img)
print(f"wrote {OUT / 'fragments.svg'} and fragments.png")
