#!/usr/bin/env python3
"""Scale-out measurements (the experiments of the Ray issue), all with the CLI:

1. one render per scene: here (all threads), and on a local Ray instance with 1 and 2 workers
   of one thread each: wall time (with Ray's start-up) and the driver's shading time, checked
   bit-identical;
2. a camera path (a dolly of N frames): here with warm trees, here cold (--no-warm), and on 2 Ray
   workers warm: total time, first frame against the later ones;
3. from the per-unit rows of the largest render's --stats: the makespan of the partitioning
   rule (cost estimate, largest first to the least loaded) for 8, 64 and 512 workers, against
   total/N and the largest unit, and with units split into their trees (tiles, light parts).

    python3 bench/distributed.py --binary target/release/linespace --out docs/results/distributed
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(binary, *args):
    t = time.perf_counter()
    p = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"linespace {' '.join(map(str, args))} failed:\n{p.stderr}")
    return time.perf_counter() - t


def lpt(costs, seconds, n):
    """Makespan (in seconds) of units assigned by cost, largest first, to the least loaded."""
    order = np.argsort(-np.asarray(costs), kind="stable")
    est = np.zeros(n)
    real = np.zeros(n)
    for u in order:
        w = int(np.argmin(est))
        est[w] += costs[u]
        real[w] += seconds[u]
    return float(real.max())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default=str(ROOT / "target" / "release" / "linespace"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "distributed"))
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="linespace-dist-"))
    renders = [("sibenik", 640, 360), ("conference", 320, 180)] if not a.quick else [("sibenik", 160, 90)]
    res = {"renders": [], "paths": [], "makespan": []}
    for name, w, h in renders:
        scene = ROOT / "scenes" / "bench" / f"{name}.toml"
        row = {"scene": name, "width": w, "height": h}
        base = ["--width", w, "--height", h, "--quiet"]
        row["local_seconds"] = run(a.binary, "render", scene, "--out", tmp / "l.exr", "--raw", tmp / "l.npy", "--stats", tmp / f"{name}-local.json", *base)
        ref = np.load(tmp / "l.npy")
        for k in (1, 2):
            row[f"ray{k}_seconds"] = run(a.binary, "render", scene, "--out", tmp / "r.exr", "--raw", tmp / "r.npy", "--stats", tmp / "r.json", "--ray", "local", "--ray-workers", k, *base)
            st = json.loads((tmp / "r.json").read_text())
            row[f"ray{k}_shade_seconds"] = st["wall_seconds"]
            row[f"ray{k}_bit_identical"] = bool(np.array_equal(np.load(tmp / "r.npy").view(np.uint32), ref.view(np.uint32)))
        res["renders"].append(row)
        print(row, flush=True)
    # A camera path: a dolly down the nave.
    frames = 10 if not a.quick else 3
    path = tmp / "path.toml"
    path.write_text("".join(f"[[camera_path]]\neye = [{-18.0 + 0.3 * k}, -11.0, 0.0]\ntarget = [0.0, -8.0, 0.0]\n" for k in range(frames)))
    pw, ph = (320, 180) if not a.quick else (96, 54)
    scene = ROOT / "scenes" / "bench" / "sibenik.toml"
    for label, extra in (("warm, here", []), ("cold, here", ["--no-warm"]), ("warm, 2 Ray workers", ["--ray", "local", "--ray-workers", "2"]), ("cold, 2 Ray workers", ["--ray", "local", "--ray-workers", "2", "--no-warm"])):
        total = run(a.binary, "path", scene, "--cameras", path, "--out-dir", tmp / "frames", "--width", pw, "--height", ph, "--quiet", "--stats", tmp / "p.json", *extra)
        st = json.loads((tmp / "p.json").read_text())
        fs = [f["frame_seconds"] for f in st["frames"]]
        row = {
            "run": label, "frames": frames, "width": pw, "height": ph, "total_seconds": total,
            "first_frame_seconds": fs[0], "later_frames_mean_seconds": float(np.mean(fs[1:])),
            "trees_warm_later_mean": float(np.mean([f.get("trees_warm", 0) for f in st["frames"][1:]])),
            "trees_later_mean": float(np.mean([f.get("trees", 0) for f in st["frames"][1:]])),
        }
        res["paths"].append(row)
        print(row, flush=True)
    # Makespan from the per-unit (and per-tree) rows of large renders on one thread (so that
    # a unit's seconds are its work, not a wall time shared with its own parallel tiles).
    big = [("sibenik", 1280, 720), ("conference", 640, 360)] if not a.quick else [("sibenik", 160, 90)]
    res["distribution"] = []
    for name, w, h in big:
        scene = ROOT / "scenes" / "bench" / f"{name}.toml"
        wall = run(a.binary, "render", scene, "--out", tmp / "b.exr", "--width", w, "--height", h, "--threads", 1, "--quiet", "--stats", tmp / "big.json")
        st = json.loads((tmp / "big.json").read_text())
        units = st["per_unit"]
        cost = np.array([u["cost"] for u in units])
        secs = np.array([u["seconds"] for u in units])
        trees = np.array([t["seconds"] for t in st["per_tree"]])
        tree_est = np.array([t["points"] * (1 + t["occluders"]) for t in st["per_tree"]], dtype=float)
        total = float(secs.sum())
        top = np.sort(secs)[::-1]
        dist = {"scene": name, "width": w, "height": h, "wall_seconds_one_thread": wall, "units": len(units),
                "total_unit_seconds": total, "largest_unit_seconds": float(top[0]),
                "largest_units_share": {k: float(top[:k].sum() / total) for k in (1, 10, 100)},
                "unit_seconds_percentiles": {p: float(np.percentile(secs, p)) for p in (50, 90, 99, 99.9)},
                "cost_seconds_log_correlation": float(np.corrcoef(np.log1p(cost), np.log1p(secs))[0, 1]),
                "trees": len(trees), "largest_tree_seconds": float(trees.max())}
        res["distribution"].append(dist)
        print(dist, flush=True)
        for n in (8, 64, 512):
            row = {"scene": name, "workers": n, "ideal": total / n, "largest_unit": float(secs.max()),
                   "units_by_estimate": lpt(cost, secs, n), "units_by_true_seconds": lpt(secs, secs, n),
                   "trees_by_estimate": lpt(tree_est, trees, n), "trees_bound": float(max(trees.sum() / n, trees.max()))}
            res["makespan"].append(row)
            print(row, flush=True)
    (out / "results.json").write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
