#!/usr/bin/env python3
"""Ablation of the exact engine's occluder levers, one run each, same points (the scene's camera
view at one resolution), 2 threads: the default engine, each lever off alone, both off (the
engine before them), and the stochastic baseline at 1024 rays per point for the ratio.

  python3 bench/occluder_ablation.py [--width 320 --height 180] [--out docs/results/ablation]

Levers: --no-merge-coplanar (every triangle its own occluder; exact soft shadows and AO),
--no-settle-near (AO cells hidden within δ by an occluder near the whole tile are not settled) and
--no-mesh-events (with settled cells, every edge of a near occluder is an event, as without mesh
connectivity); --shaft-clip (soft shadows, off by default: occluders clipped to each tree's
shaft, not only by the light's and the receiver's planes) and --no-lazy-location (soft shadows: a new
chain's occluders located all at once, as the thesis does) and --no-narrow-parts (soft shadows: every
polytope holds all lines through the light and its occluder, not only those that reach the tile) and
--direct-points 0 (soft shadows: every tile grows a tree, none of a few points is answered directly) are
run as variants too. "both off" is the
engine before merging and settling
(mesh events need settled cells).
Writes results.json (every run's wall seconds and counters, and the largest difference of each
variant from the default) and README.md (the tables).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

CASES = [
    # (name, scene, mode, delta)
    ("Cornell", "scenes/cornell/cornell.toml", "ao", 0.5),
    ("Sibenik", "scenes/bench/sibenik.toml", "ao", 0.5),
    ("Sibenik", "scenes/bench/sibenik.toml", "ao", 1.0),
    ("Sibenik", "scenes/bench/sibenik.toml", "ao", 2.0),
    ("Sponza", "scenes/bench/sponza.toml", "ao", 1.0),
    ("Conference", "scenes/bench/conference.toml", "ao", 100.0),
    ("dragon", "scenes/bench/dragon.toml", "ao", 0.02),
    ("Cornell", "scenes/cornell/cornell.toml", "shadows", None),
    ("Sibenik", "scenes/bench/sibenik.toml", "shadows", None),
    ("Sponza", "scenes/bench/sponza.toml", "shadows", None),
    ("Conference", "scenes/bench/conference.toml", "shadows", None),
]

VARIANTS = {
    "default": [],
    "no merge": ["--no-merge-coplanar"],
    "no settle": ["--no-settle-near"],
    "no mesh events": ["--no-mesh-events"],
    "shaft clip": ["--shaft-clip"],
    "eager location": ["--no-lazy-location"],
    "wide parts": ["--no-narrow-parts"],
    "no direct": ["--direct-points", "0"],
    "both off": ["--no-merge-coplanar", "--no-settle-near"],
    "stochastic 1024": ["--method", "stochastic", "--samples", "1024"],
}

KEYS = ["fragments", "expansions", "locate_tests", "depth_tests", "settled_near", "occluders_mean", "peak_tree_bytes", "trees", "tracer"]


def run(binary: Path, scene: str, mode: str, delta, width: int, height: int, flags: list[str], tmp: Path, keys: list[str] = KEYS):
    """One render of the scene's camera view, 2 threads: (wall seconds, the raw image, the stats' `keys`)."""
    raw, stats = tmp / "raw.npy", tmp / "stats.json"
    cmd = [str(binary), "render", str(ROOT / scene), "--width", str(width), "--height", str(height), "--threads", "2",
           "--out", str(tmp / "o.exr"), "--raw", str(raw), "--stats", str(stats), "--quiet"]
    if mode == "ao":
        cmd += ["--mode", "ao", "--delta", repr(delta)]
    t0 = time.perf_counter()
    # wait4 gives this child's own peak resident set (Linux: KiB), not the largest of all.
    p = subprocess.Popen(cmd + flags, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = p.stderr.read()
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise subprocess.CalledProcessError(code, cmd + flags, stderr=err)
    s = json.loads(stats.read_text())
    out = {k: s.get(k) for k in keys}
    out["peak_rss_mb"] = usage.ru_maxrss / 1024
    return wall, np.load(raw).astype(np.float64), out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=180)
    ap.add_argument("--binary", type=Path, default=ROOT / "target/release/linespace")
    ap.add_argument("--out", type=Path, default=ROOT / "docs/results/ablation")
    ap.add_argument("--only", default="", help="comma-separated scene names")
    ap.add_argument("--report-only", action="store_true", help="rewrite README.md from results.json, running nothing")
    ap.add_argument("--mode", default="", choices=["", "ao", "shadows"], help="run only these rows (the others are kept from an existing results.json)")
    ap.add_argument("--variants", default="", help="comma-separated variants to (re)run, kept with the other rows' runs in an existing results.json")
    a = ap.parse_args()
    only = {s for s in a.only.split(",") if s}
    variants = {v for v in a.variants.split(",") if v} or set(VARIANTS)
    old = {}
    if a.report_only:
        rows = json.loads((a.out / "results.json").read_text())
        write_report(a, rows)
        return 0
    if (a.out / "results.json").exists() and (a.variants or a.mode or only):
        old = {(r["scene"], r["mode"], r["delta"]): r for r in json.loads((a.out / "results.json").read_text())}
    rows = []
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for name, scene, mode, delta in CASES:
            if (only and name not in only) or (a.mode and mode != a.mode):
                if (name, mode, delta) in old:
                    rows.append(old[(name, mode, delta)])
                continue
            if not (ROOT / scene).exists():
                continue
            row = old.get((name, mode, delta)) or {"scene": name, "mode": mode, "delta": delta, "width": a.width, "height": a.height, "runs": {}}
            row["measured"] = time.strftime("%Y-%m-%d")
            base = None
            for v, flags in VARIANTS.items():
                if mode == "shadows" and v in ("no settle", "no mesh events"):
                    continue
                if mode == "ao" and v in ("shaft clip", "eager location", "wide parts", "no direct"):
                    continue
                if v not in variants and v != "default":
                    continue
                wall, img, st = run(a.binary, scene, mode, delta, a.width, a.height, flags, tmp)
                if base is None:
                    base = img
                if v not in variants:
                    continue
                top = float(np.abs(base).max()) or 1.0
                st["max_abs_diff"] = float(np.abs(img - base).max())
                st["max_rel_diff"] = st["max_abs_diff"] / top
                st["seconds"] = wall
                row["runs"][v] = st
                print(f"{name} {mode} {delta or ''} {v}: {wall:.2f} s, max diff {st['max_abs_diff']:.2e}", flush=True)
            rows.append(row)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "results.json").write_text(json.dumps(rows, indent=1))
    write_report(a, rows)
    return 0


def write_report(a, rows) -> None:
    lines = [
        "# Occluder levers: ablation (bench/occluder_ablation.py)",
        "",
        f"The scene's camera view at {a.width}×{a.height}, 2 threads, one run each on a shared machine; "
        "same points for every column of a row (a row's variants run one after the other; rows rerun alone "
        "carry their date). Ratios are against the engine with merging and settling off and against the "
        "stochastic baseline at 1024 rays.",
        "",
        "| scene | mode | δ | measured | both off s | no merge s | no settle s | no mesh events s | shaft clip s | eager location s | wide parts s | no direct s | default s | default vs both off | default vs no mesh events | default vs shaft clip | default vs eager location | default vs wide parts | default vs no direct | default vs 1024 rays | 1024 rays s (tracer) | occluders/tree off → on | fragments off → on | max diff |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        R = r["runs"]
        d, off, st = R["default"], R["both off"], R["stochastic 1024"]
        ns = R.get("no settle", {}).get("seconds")
        ne = R.get("no mesh events", {}).get("seconds")
        ne_ratio = "" if ne is None else f"×{ne / d['seconds']:.2f}"
        nc = R.get("shaft clip", {}).get("seconds")
        nc_ratio = "" if nc is None else f"×{nc / d['seconds']:.2f}"
        el = R.get("eager location", {}).get("seconds")
        el_ratio = "" if el is None else f"×{el / d['seconds']:.2f}"
        wp = R.get("wide parts", {}).get("seconds")
        wp_ratio = "" if wp is None else f"×{wp / d['seconds']:.2f}"
        nd = R.get("no direct", {}).get("seconds")
        nd_ratio = "" if nd is None else f"×{nd / d['seconds']:.2f}"
        diffs = [R[v]["max_rel_diff"] for v in ("both off", "no merge", "no settle", "no mesh events", "shaft clip", "eager location", "wide parts", "no direct") if v in R]
        lines.append(
            f"| {r['scene']} | {r['mode']} | {r['delta'] or ''} | {r.get('measured', 'earlier')} | {off['seconds']:.2f} | {R['no merge']['seconds']:.2f} | "
            f"{'' if ns is None else f'{ns:.2f}'} | {'' if ne is None else f'{ne:.2f}'} | {'' if nc is None else f'{nc:.2f}'} | {'' if el is None else f'{el:.2f}'} | {'' if wp is None else f'{wp:.2f}'} | {'' if nd is None else f'{nd:.2f}'} | {d['seconds']:.2f} | ×{off['seconds'] / d['seconds']:.2f} | "
            f"{ne_ratio} | {nc_ratio} | {el_ratio} | {wp_ratio} | {nd_ratio} | "
            f"×{st['seconds'] / d['seconds']:.2f} | {st['seconds']:.2f} ({st['tracer']}) | {off['occluders_mean']:.0f} → {d['occluders_mean']:.0f} | "
            f"{off['fragments']} → {d['fragments']} | {max(diffs):.1e} |"
        )
    lines += ["", "Max diff: the largest difference of the exact variants from the default, relative to the image's largest value (float32 outputs).", ""]
    (a.out / "README.md").write_text("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
