"""Exact soft shadows in the Cornell box, from Python: the image and, beside it, a stochastic
render with 16 shadow rays per pixel for comparison (the noise exact visibility removes).

    python3 examples/cornell_soft_shadows.py        # writes out/examples/cornell_*.png
"""

import time
from pathlib import Path

import numpy as np

import linespace
from _images import srgb, write_png

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "examples"

scene = linespace.Scene.load(ROOT / "scenes" / "cornell" / "cornell.toml")
print(scene)

t = time.perf_counter()
exact = scene.render("shadows", width=384, height=384)  # Σ radiance × irradiance per pixel
print(f"exact:      {time.perf_counter() - t:.2f} s, {scene.stats['trees']} trees")
t = time.perf_counter()
noisy = scene.render("shadows", width=384, height=384, method="stochastic", samples=16)
print(f"stochastic: {time.perf_counter() - t:.2f} s (16 rays per pixel)")

# The radiance leaving a white Lambertian surface is E / π; scale for display.
for name, img in (("exact", exact), ("stochastic16", noisy)):
    write_png(OUT / f"cornell_{name}.png", srgb(img / np.pi))
err = np.abs(noisy - exact)[exact > 0]
print(f"stochastic-16 mean |error| = {err.mean():.4f} (irradiance units), exact has none")
print(f"wrote {OUT}/cornell_exact.png and cornell_stochastic16.png")
