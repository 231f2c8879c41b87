"""Ambient-occlusion benchmark (thesis Tables 3.1-3.3): exact vs stochastic vs AOV.

    python3 bench/ao.py [--quick] [--out docs/results/ambient-occlusion] [--scene scenes/bench/sibenik.toml]

In one invocation, on the same points and threads:
1. the hemisphere tessellation: time of the exact method (true sphere) per number of elevation
   bands, and the error of the thesis's polygonal depth limit against it;
2. the main view (1280x960; --quick 320x240) at delta = 0.5: exact (time, time per point, init /
   query split, peak RSS, peak tree per thread, maximum occluders per surface), --no-reuse on
   every 16th point (the coherence factor of Table 3.2), stochastic at 256 and 1024 rays (time,
   mean / RMS / max error against exact) and AOV (time, over-occlusion);
3. a delta sweep (Table 3.3) at 640x480 (--quick 160x120): exact and stochastic-1024 per delta.
Writes DIR/results.json, DIR/README.md and PNG images. Needs the `linespace` binary.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402  (the shared runner and machine description)


def run(cmd):
    """Run under GNU time; return (seconds, max RSS in bytes)."""
    dt, rss, _ = harness.run(cmd)
    return dt, rss


machine = harness.machine


def render(binary, scene, tmp, name, w, h, threads, *extra, png_dir=None):
    raw, st = tmp / f"{name}.npy", tmp / f"{name}.json"
    cmd = [binary, "render", scene, "--mode", "ao", "--out", tmp / f"{name}.exr", "--raw", raw, "--stats", st,
           "--width", w, "--height", h, "--threads", threads, "--quiet", *extra]
    if png_dir is not None:
        cmd += ["--png", png_dir / f"{name}.png"]
    dt, rss = run(cmd)
    stats = json.load(open(st))
    return np.load(raw).astype(np.float64), stats, dt, rss


def shade(binary, scene, tmp, q, name, threads, *extra):
    out, st = tmp / f"{name}.npy", tmp / f"{name}.json"
    dt, rss = run([binary, "shade", scene, "--mode", "ao", "--queries", q, "--out", out, "--stats", st, "--threads", threads, *extra])
    return np.load(out).astype(np.float64), json.load(open(st)), dt, rss


def errors(got, want, mask):
    e = np.abs(got - want)[mask]
    return {"mae": float(e.mean()), "rms": float(np.sqrt((e ** 2).mean())), "max": float(e.max())}


def summary(stats, n):
    per_tree = stats.pop("per_tree", [])
    return {
        "wall_seconds": stats["wall_seconds"],
        "us_per_point": 1e6 * stats["wall_seconds"] / max(n, 1),
        "init_seconds": stats["time_init_seconds"] + stats["time_select_seconds"],
        "query_seconds": stats["time_query_seconds"],
        "trees": stats["trees"],
        "points_per_tree": n / max(stats["trees"], 1),
        "occluders_max": stats["occluders_max"],
        "occluders_mean": stats["occluders_mean"],
        "peak_tree_bytes": stats["peak_tree_bytes"],
        "peak_tree_bytes_per_thread": stats["peak_tree_bytes_per_thread"],
        "fragments_per_point": stats["fragments"] / max(n, 1),
        "expansions": stats["expansions"],
        "tree_resets": stats["tree_resets"],
        "rays": stats["rays"],
        "tracer": stats["tracer"],
        "tree_memory_along_render": [r["peak_bytes"] for r in per_tree][:20000],
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "ambient-occlusion"))
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "bench" / "sibenik.toml"))
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--binary", default=str(ROOT / "target" / "release" / "linespace"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    binary, scene, thr = a.binary, a.scene, a.threads
    res = {"machine": machine(), "scene": os.path.relpath(scene, ROOT), "threads": thr, "quick": a.quick}
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        # 1. Tessellation.
        tw, th = (160, 120) if a.quick else (320, 240)
        tess = []
        base, _, _, _ = render(binary, scene, tmp, "tess_base", tw, th, thr, "--delta", 0.5, "--hemisphere", 1)
        mask = base >= 0
        for rings in (1, 2, 4, 8):
            row = {"rings": rings, "faces": 4 * rings * rings}
            for limit in ("sphere", "polygon"):
                v, st, dt, _ = render(binary, scene, tmp, f"tess_{limit}_{rings}", tw, th, thr, "--delta", 0.5, "--hemisphere", rings, "--depth-limit", limit)
                row[limit] = {"seconds": st["wall_seconds"], **errors(v, base, mask)}
            tess.append(row)
        res["tessellation"] = {"width": tw, "height": th, "delta": 0.5, "rows": tess}
        # 2. Main view.
        w, h = (320, 240) if a.quick else (1280, 960)
        delta = 0.5
        q = tmp / "q.npz"
        run([binary, "queries", scene, "--out", q, "--width", w, "--height", h])
        qd = dict(np.load(q))
        hit = np.zeros((h, w), dtype=bool)
        hit[qd["pixel"][:, 1], qd["pixel"][:, 0]] = True
        exact, st, dt, rss = render(binary, scene, tmp, "exact", w, h, thr, "--delta", delta, png_dir=out)
        n = int(st["queries"])
        main = {"width": w, "height": h, "delta": delta, "points": n, "exact": {"seconds": dt, "max_rss_bytes": rss, **summary(st, n)}}
        for s in (256, 1024):
            v, st2, dt2, rss2 = render(binary, scene, tmp, f"stochastic_{s}", w, h, thr, "--delta", delta, "--method", "stochastic", "--samples", s, png_dir=out if s == 256 else None)
            main[f"stochastic_{s}"] = {"seconds": dt2, "wall_seconds": st2["wall_seconds"], "max_rss_bytes": rss2, "tracer": st2["tracer"], **errors(v, exact, hit)}
        v, st3, dt3, rss3 = render(binary, scene, tmp, "aov", w, h, thr, "--delta", delta, "--method", "aov", png_dir=out)
        over = (v - exact)[hit]
        main["aov"] = {"seconds": dt3, "wall_seconds": st3["wall_seconds"], **errors(v, exact, hit),
                       "mean_over_occlusion": float(over.mean()), "share_over_by_0.05": float((over > 0.05).mean())}
        # No reuse on every 16th primary hit.
        k = 16
        sub = tmp / "q_sub.npz"
        np.savez(sub, **{key: val[::k] for key, val in qd.items()})
        nsub = len(qd["triangle"][::k])
        v4, st4, dt4, _ = shade(binary, scene, tmp, sub, "noreuse", thr, "--delta", delta, "--no-reuse")
        us_noreuse = 1e6 * st4["wall_seconds"] / nsub
        main["no_reuse"] = {"stride": k, "points": nsub, "wall_seconds": st4["wall_seconds"], "us_per_point": us_noreuse,
                            "coherence_factor": us_noreuse / main["exact"]["us_per_point"]}
        res["main"] = main
        # 3. Delta sweep.
        sw, sh = (160, 120) if a.quick else (640, 480)
        sweep = []
        for d in (0.25, 0.5, 1.0, 2.0):
            v, st5, dt5, rss5 = render(binary, scene, tmp, f"sweep_{d}", sw, sh, thr, "--delta", d)
            n5 = int(st5["queries"])
            s5 = summary(st5, n5)
            s5.pop("tree_memory_along_render")
            vs, st6, _, _ = render(binary, scene, tmp, f"sweep_st_{d}", sw, sh, thr, "--delta", d, "--method", "stochastic", "--samples", 1024)
            sweep.append({"delta": d, "max_rss_bytes": rss5, **s5, "stochastic_1024_seconds": st6["wall_seconds"],
                          "stochastic_1024_mae": errors(vs, v, v >= 0)["mae"],
                          "exact_vs_1024": st6["wall_seconds"] / st5["wall_seconds"]})
        res["delta_sweep"] = {"width": sw, "height": sh, "rows": sweep}
    (out / "results.json").write_text(json.dumps(res, indent=1))
    report(res, out)


def report(r, out):
    m = r["main"]
    e = m["exact"]
    L = [
        "# Ambient occlusion: exact vs stochastic vs AOV",
        "",
        f"Generated by `bench/ao.py{' --quick' if r['quick'] else ''}` on {r['machine']['cpu']} ({r['machine']['cores']} cores), "
        f"{r['threads']} threads; scene `{r['scene']}`. One run per configuration (no repeats): treat ratios as ±10%.",
        "",
        f"## Main view: {m['width']}×{m['height']}, δ = {m['delta']} ({m['points']} points)",
        "",
        "| method | time [s] | µs / point | mean abs. error | RMS | max | notes |",
        "|---|---:|---:|---:|---:|---:|---|",
        f"| exact | {e['wall_seconds']:.2f} | {e['us_per_point']:.1f} | 0 | 0 | 0 | init {e['init_seconds']:.1f} s / queries {e['query_seconds']:.1f} s (thread-seconds), "
        f"peak RSS {e['max_rss_bytes'] / 2**20:.0f} MiB, peak tree {max(e['peak_tree_bytes_per_thread'] or [0]) / 2**20:.1f} MiB per thread, "
        f"max occluders / tree {e['occluders_max']}, {e['points_per_tree']:.1f} points / tree, {e['fragments_per_point']:.0f} fragments / point |",
    ]
    for s in (256, 1024):
        x = m[f"stochastic_{s}"]
        L.append(f"| stochastic {s} ({x['tracer']}) | {x['wall_seconds']:.2f} | {1e6 * x['wall_seconds'] / m['points']:.1f} | {x['mae']:.2e} | {x['rms']:.2e} | {x['max']:.2e} | time over exact ×{x['wall_seconds'] / e['wall_seconds']:.2f} (> 1: exact faster) |")
    x = m["aov"]
    L.append(f"| AOV | {x['wall_seconds']:.2f} | {1e6 * x['wall_seconds'] / m['points']:.1f} | {x['mae']:.2e} | {x['rms']:.2e} | {x['max']:.2e} | mean over-occlusion {x['mean_over_occlusion']:.3f}, {100 * x['share_over_by_0.05']:.1f}% of points over by > 0.05 |")
    nr = m["no_reuse"]
    L += [
        "",
        f"No reuse (every {nr['stride']}th point, tree reset before each query): {nr['us_per_point']:.1f} µs / point, "
        f"coherence factor ×{nr['coherence_factor']:.1f} (thesis Table 3.2: ×4.2 to ×9).",
        "",
        "Images: `exact.png` (1 − AO), `stochastic_256.png`, `aov.png`.",
        "",
        f"## δ sweep ({r['delta_sweep']['width']}×{r['delta_sweep']['height']}, Table 3.3)",
        "",
        "| δ | max occluders / tree | exact [s] | µs / point | peak tree / thread [MiB] | peak RSS [MiB] | stochastic 1024 [s] | its MAE | exact vs 1024 |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in r["delta_sweep"]["rows"]:
        L.append(f"| {row['delta']} | {row['occluders_max']} | {row['wall_seconds']:.2f} | {row['us_per_point']:.1f} | {max(row['peak_tree_bytes_per_thread'] or [0]) / 2**20:.1f} | "
                 f"{row['max_rss_bytes'] / 2**20:.0f} | {row['stochastic_1024_seconds']:.2f} | {row['stochastic_1024_mae']:.1e} | {row['exact_vs_1024']:.2f}× |")
    t = r["tessellation"]
    L += [
        "",
        f"## Hemisphere tessellation ({t['width']}×{t['height']}, δ = {t['delta']})",
        "",
        "Errors against the exact method with the true δ sphere and 1 band (the default). `sphere`: the depth limit is the",
        "true sphere (tessellation changes only the work); `polygon`: the thesis's limit, the faces themselves.",
        "",
        "| bands | faces | sphere: time [s] | max diff | polygon: time [s] | MAE | max error |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in t["rows"]:
        L.append(f"| {row['rings']} | {row['faces']} | {row['sphere']['seconds']:.2f} | {row['sphere']['max']:.1e} | {row['polygon']['seconds']:.2f} | {row['polygon']['mae']:.2e} | {row['polygon']['max']:.2e} |")
    (out / "README.md").write_text("\n".join(L) + "\n")


if __name__ == "__main__":
    main()
