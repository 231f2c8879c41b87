"""Exact ambient occlusion of the Sibenik cathedral (from the shared scene set; © Marko
Dabrovic, non-commercial use), rendered from Python and written as a PNG of 1 − AO.

    python3 examples/sibenik_ao.py [--delta 0.5] [--width 480]   # out/examples/sibenik_ao.png
"""

import argparse
import time
from pathlib import Path

import numpy as np

import linespace
from _images import srgb, write_png

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "examples"

ap = argparse.ArgumentParser()
ap.add_argument("--delta", type=float, default=0.5, help="occlusion distance (scene units)")
ap.add_argument("--width", type=int, default=480)
args = ap.parse_args()

scene = linespace.Scene.load(ROOT / "scenes" / "bench" / "sibenik.toml")
height = args.width * scene.camera["height"] // scene.camera["width"]
t = time.perf_counter()
ao = scene.render("ao", width=args.width, height=height, delta=args.delta)  # Ctrl-C stops it
st = scene.stats
print(f"{args.width}x{height}, δ = {args.delta}: {time.perf_counter() - t:.1f} s, {st['trees']} trees, "
      f"peak tree {st['peak_tree_bytes'] / 2**20:.1f} MiB")
# Pixels that see geometry (AO is 0 both for the background and for fully open surfaces).
hit = np.zeros(ao.shape, bool)
px = scene.camera_queries(width=args.width, height=height)["pixel"]
hit[px[:, 1], px[:, 0]] = True
write_png(OUT / "sibenik_ao.png", srgb((1.0 - ao) * hit))
print(f"wrote {OUT / 'sibenik_ao.png'}")
