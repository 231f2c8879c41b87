"""Soft-shadow benchmark: exact vs stochastic on the primary hits of a 1280x720 view.

    python3 bench/soft_shadows.py [--quick] [--out docs/results/soft-shadows] SCENE.toml ...

Per scene, in one invocation and on the same points and threads:
- the exact method: wall time, time split, peak memory (max RSS of the process), tree stats;
- `--no-reuse` on every 16th point (or a sample): per-point cost, and the coherence factor
  (no-reuse time per point over reuse time per point);
- `--method stochastic` at 256, 1024 and 4096 samples: time and error against the exact result
  (RMS and max, relative to the largest exact value).
Writes DIR/results.json and DIR/README.md. Needs the `linespace` binary; the stochastic
baseline traces with Embree when the binary was built with `--features embree`.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(cmd):
    """Run under GNU time; return (seconds, max RSS in bytes, stderr)."""
    t = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-f", "%M", *map(str, cmd)], capture_output=True, text=True)
    dt = time.perf_counter() - t
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(map(str, cmd))}\n{p.stderr}")
    rss = int(p.stderr.strip().splitlines()[-1]) * 1024
    return dt, rss, p.stderr


def machine():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "system": platform.platform()}


def bench_scene(binary, scene, threads, quick, tmp, noreuse_stride):
    q = tmp / "q.npz"
    w, h = (320, 180) if quick else (1280, 720)
    run([binary, "queries", scene, "--out", q, "--width", w, "--height", h])
    qd = dict(np.load(q))
    n = len(qd["triangle"])
    res = {"scene": str(scene), "width": w, "height": h, "points": n, "threads": threads}
    # Exact.
    out, st = tmp / "exact.npy", tmp / "exact.json"
    dt, rss, _ = run([binary, "shade", scene, "--queries", q, "--out", out, "--stats", st, "--threads", threads])
    exact = np.load(out).astype(np.float64)
    stats = json.load(open(st))
    per_tree = stats.pop("per_tree")
    res["exact"] = {"seconds": dt, "max_rss_bytes": rss, "stats": stats, "us_per_point": 1e6 * stats["wall_seconds"] / n,
                    "trees_over_1M_nodes": sum(1 for r in per_tree if r["nodes"] > 1_000_000)}
    # The same view through `render` (primary rays + shading + image outputs).
    rs = tmp / "render.json"
    dtr, rssr, _ = run([binary, "render", scene, "--out", tmp / "i.exr", "--width", w, "--height", h, "--stats", rs, "--threads", threads, "--quiet"])
    rj = json.load(open(rs))
    res["render"] = {"seconds": dtr, "max_rss_bytes": rssr, "primary_rays_seconds": rj["primary_rays_seconds"], "bvh_build_seconds": rj["bvh_build_seconds"], "shade_seconds": rj["wall_seconds"]}
    # No reuse, on a sample of the points (every k-th), same threads.
    k = noreuse_stride or (64 if quick else 16)
    sub = tmp / "q_sub.npz"
    np.savez(sub, **{key: v[::k] for key, v in qd.items()})
    out2, st2 = tmp / "noreuse.npy", tmp / "noreuse.json"
    dt2, rss2, _ = run([binary, "shade", scene, "--queries", sub, "--out", out2, "--stats", st2, "--threads", threads, "--no-reuse"])
    s2 = json.load(open(st2))
    s2.pop("per_tree")
    nr = np.load(out2).astype(np.float64)
    agree = float(np.abs(nr - exact[::k]).max() / max(exact.max(), 1e-300))
    res["no_reuse"] = {"stride": k, "points": len(qd["triangle"][::k]), "seconds": s2["wall_seconds"], "us_per_point": 1e6 * s2["wall_seconds"] / len(qd["triangle"][::k]),
                       "max_rel_diff_vs_reuse": agree}
    res["coherence_factor"] = res["no_reuse"]["us_per_point"] / res["exact"]["us_per_point"]
    # Stochastic.
    top = max(exact.max(), 1e-300)
    res["stochastic"] = []
    for spp in ([64, 256] if quick else [256, 1024, 4096]):
        o, s = tmp / f"st{spp}.npy", tmp / f"st{spp}.json"
        dts, rsss, _ = run([binary, "shade", scene, "--queries", q, "--out", o, "--stats", s, "--threads", threads, "--method", "stochastic", "--samples", spp])
        sj = json.load(open(s))
        v = np.load(o).astype(np.float64)
        err = v - exact
        res["stochastic"].append({"samples": spp, "seconds": sj["wall_seconds"], "tracer": sj["tracer"], "rays": sj["rays"],
                                  "mrays_per_s": sj["rays"] / sj["wall_seconds"] / 1e6, "max_rss_bytes": rsss,
                                  "rms_rel": float(np.sqrt((err ** 2).mean()) / top), "max_rel": float(np.abs(err).max() / top)})
    return res


def report(results, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "results.json").write_text(json.dumps(results, indent=2))
    m = results["machine"]
    lines = ["# Soft shadows: exact vs stochastic", "",
             f"Machine: {m['cpu']}, {m['cores']} cores. Generated by `bench/soft_shadows.py` on {results['date']}; every number below is from that run.", ""]
    lines += ["| scene | points | exact s | µs/point | peak RSS MiB | select / init / query s (thread-summed) | trees | occluders max / mean | nodes max | coherence factor (no-reuse) |",
              "|---|---:|---:|---:|---:|---|---:|---|---:|---:|"]
    for r in results["scenes"]:
        e, s = r["exact"], r["exact"]["stats"]
        lines.append(f"| {Path(r['scene']).stem} | {r['points']} | {s['wall_seconds']:.2f} | {e['us_per_point']:.1f} | {e['max_rss_bytes'] / 2**20:.0f} | "
                     f"{s['time_select_seconds']:.2f} / {s['time_init_seconds']:.2f} / {s['time_query_seconds']:.2f} | {s['trees']} | "
                     f"{s['occluders_max']} / {s['occluders_mean']:.0f} | {s['nodes_max']} | ×{r['coherence_factor']:.1f} |")
    lines += ["", "`render` of the same view (process wall time, including loading, BVH, primary rays, shading and writing the EXR):", "",
              "| scene | render s | BVH build s | primary rays s | shading s | peak RSS MiB |", "|---|---:|---:|---:|---:|---:|"]
    for r in results["scenes"]:
        if "render" in r:
            x = r["render"]
            lines.append(f"| {Path(r['scene']).stem} | {x['seconds']:.2f} | {x['bvh_build_seconds']:.2f} | {x['primary_rays_seconds']:.2f} | {x['shade_seconds']:.2f} | {x['max_rss_bytes'] / 2**20:.0f} |")
    lines += ["", "| scene | method | s | exact is faster by | rays/s (M) | tracer | RMS err / max | max err / max |", "|---|---|---:|---:|---:|---|---:|---:|"]
    for r in results["scenes"]:
        ex = r["exact"]["stats"]["wall_seconds"]
        lines.append(f"| {Path(r['scene']).stem} | exact | {ex:.2f} | | | | 0 | 0 |")
        for st in r["stochastic"]:
            lines.append(f"| {Path(r['scene']).stem} | stochastic {st['samples']} | {st['seconds']:.2f} | ×{st['seconds'] / ex:.2f} | {st['mrays_per_s']:.1f} | {st['tracer']} | {st['rms_rel']:.2e} | {st['max_rel']:.2e} |")
    lines += ["", "No-reuse is measured on a subset of the points (every k-th, k in results.json) and compared per point;",
              "its results agree with the reused trees to the max relative difference in results.json.", "",
              "Equal time and equal quality, from fits over the stochastic runs above (RMS error = a/√N by",
              "least squares in log space, time = b·N): the sample count the exact method's time buys and its",
              "error, and the samples and time the stochastic method needs to reach an RMS error of 1e-3 and",
              "1e-4 of the largest value (1e-4 is the exact method's accuracy bound, met with margin).", "",
              "| scene | N at equal time | RMS at equal time | N for RMS 1e-3 | time for 1e-3 s | N for RMS 1e-4 | time for 1e-4 s |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for r in results["scenes"]:
        st = r["stochastic"]
        n = np.array([x["samples"] for x in st], dtype=float)
        rms = np.array([x["rms_rel"] for x in st])
        t = np.array([x["seconds"] for x in st])
        a = float(np.exp(np.mean(np.log(rms) + 0.5 * np.log(n))))
        b = float((t * n).sum() / (n * n).sum())
        ex = r["exact"]["stats"]["wall_seconds"]
        n_eq = ex / b
        cells = [f"{n_eq:.0f}", f"{a / np.sqrt(n_eq):.2e}"]
        for target in (1e-3, 1e-4):
            nq = (a / target) ** 2
            cells += [f"{nq:.0f}", f"{b * nq:.1f}"]
        lines.append(f"| {Path(r['scene']).stem} | " + " | ".join(cells) + " |")
    (out_dir / "README.md").write_text("\n".join(lines) + "\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes", nargs="*")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--noreuse-stride", type=int, default=0, help="run --no-reuse on every k-th point (default 16, 64 with --quick)")
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "linespace"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "soft-shadows"))
    ap.add_argument("--from-json", help="rewrite the report from an earlier results.json, running nothing")
    a = ap.parse_args()
    if a.from_json:
        report(json.loads(Path(a.from_json).read_text()), Path(a.out))
        return
    results = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "scenes": []}
    with tempfile.TemporaryDirectory() as d:
        for s in a.scenes:
            print(f"benchmarking {s} ...", file=sys.stderr)
            results["scenes"].append(bench_scene(a.bin, Path(s), a.threads, a.quick, Path(d), a.noreuse_stride))
    report(results, Path(a.out))
    print((Path(a.out) / "README.md").read_text())


if __name__ == "__main__":
    main()
