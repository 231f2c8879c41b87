#!/usr/bin/env python3
"""Two builds of linespace on the same points, in one run: the scene's camera view, 2 threads,
each case run by the baseline build, then the candidate build, then (optionally) the candidate's
stochastic baseline at 1024 rays per point. Reports wall seconds, ratios and the largest
difference between the two builds' images.

  python3 bench/compare_builds.py --base OLD/linespace [--binary target/release/linespace]
      [--width 640 --height 360] [--out docs/results/builds] [--only sponza,...] [--no-rays]

Build the baseline from an older commit, for example
  git worktree add /tmp/base REV && (cd /tmp/base && cargo build --release -p linespace-cli)
Writes results.json and README.md in --out.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from occluder_ablation import run as ablation_run  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

# (name, scene, mode, delta, width, height); None: the command line's size.
CASES = [
    ("Cornell", "scenes/cornell/cornell.toml", "shadows", None, None, None),
    ("Sibenik", "scenes/bench/sibenik.toml", "shadows", None, None, None),
    ("Sponza", "scenes/bench/sponza.toml", "shadows", None, None, None),
    ("Conference", "scenes/bench/conference.toml", "shadows", None, None, None),
    ("dragon", "scenes/bench/dragon.toml", "shadows", None, None, None),
    ("Cornell", "scenes/cornell/cornell.toml", "ao", 0.5, None, None),
    ("Sibenik", "scenes/bench/sibenik.toml", "ao", 0.5, None, None),
    ("Sibenik", "scenes/bench/sibenik.toml", "ao", 1.0, None, None),
    ("Sibenik", "scenes/bench/sibenik.toml", "ao", 2.0, None, None),
    ("Sponza", "scenes/bench/sponza.toml", "ao", 1.0, None, None),
    ("Conference", "scenes/bench/conference.toml", "ao", 100.0, None, None),
    ("dragon", "scenes/bench/dragon.toml", "ao", 0.02, 160, 90),
]

KEYS = ["fragments", "expansions", "locate_tests", "peak_tree_bytes", "trees", "tracer", "missed_all", "shaft_clipped"]


def run(binary: Path, scene: str, mode: str, delta, width: int, height: int, flags: list[str], tmp: Path):
    return ablation_run(binary, scene, mode, delta, width, height, flags, tmp, KEYS)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="the baseline build's linespace binary")
    ap.add_argument("--binary", type=Path, default=ROOT / "target/release/linespace")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--out", type=Path, default=ROOT / "docs/results/builds")
    ap.add_argument("--only", default="", help="comma-separated scene names")
    ap.add_argument("--mode", choices=["shadows", "ao"], help="only the rows of this mode")
    ap.add_argument("--no-rays", action="store_true", help="skip the 1024-ray stochastic runs")
    ap.add_argument("--label", default="", help="what the baseline is (for the report)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="runs of each build, alternating (base, candidate, rays, base, ...); the report gives medians")
    a = ap.parse_args()
    only = {s.lower() for s in a.only.split(",") if s}
    rows = []
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for name, scene, mode, delta, w, h in CASES:
            if (only and name.lower() not in only) or (a.mode and mode != a.mode) or not (ROOT / scene).exists():
                continue
            w, h = w or a.width, h or a.height
            row = {"scene": name, "mode": mode, "delta": delta, "width": w, "height": h, "measured": time.strftime("%Y-%m-%d")}
            # Alternating runs, so that a slow spell of the shared machine falls on all three.
            times = {"base": [], "candidate": [], "rays": []}
            rss = {"base": [], "candidate": [], "rays": []}
            for _ in range(max(1, a.repeats)):
                tb, ib, sb = run(a.base, scene, mode, delta, w, h, [], tmp)
                tc, ic, sc = run(a.binary, scene, mode, delta, w, h, [], tmp)
                times["base"].append(tb)
                times["candidate"].append(tc)
                rss["base"].append(sb["peak_rss_mb"])
                rss["candidate"].append(sc["peak_rss_mb"])
                if not a.no_rays:
                    tr, _, sr = run(a.binary, scene, mode, delta, w, h, ["--method", "stochastic", "--samples", "1024"], tmp)
                    times["rays"].append(tr)
                    rss["rays"].append(sr["peak_rss_mb"])
            tb, tc = float(np.median(times["base"])), float(np.median(times["candidate"]))
            top = float(np.abs(ib).max()) or 1.0
            row.update(base_seconds=tb, seconds=tc, base=sb, candidate=sc, max_rel_diff=float(np.abs(ic - ib).max()) / top,
                       runs={k: v for k, v in times.items() if v}, peak_rss_mb={k: float(np.median(v)) for k, v in rss.items() if v})
            if not a.no_rays:
                row.update(rays_seconds=float(np.median(times["rays"])), tracer=sr["tracer"])
            rows.append(row)
            print(f"{name} {mode} {delta or ''} {w}x{h}: base {tb:.2f} s, candidate {tc:.2f} s (x{tb / tc:.2f}), "
                  f"1024 rays {row.get('rays_seconds', float('nan')):.2f} s, max diff {row['max_rel_diff']:.1e}", flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "results.json").write_text(json.dumps(rows, indent=1))
    lines = [
        "# Two builds on the same points (bench/compare_builds.py)",
        "",
        f"Baseline: {a.label or a.base}. The scene's camera view, 2 threads, on a shared 2-core machine, "
        f"{'one run each' if a.repeats <= 1 else f'the median of {a.repeats} runs each'}, in one run: per row the baseline, "
        "then the candidate, then the candidate's stochastic baseline at 1024 rays per point (Embree 3 when linked)"
        f"{'' if a.repeats <= 1 else ', alternating, the whole range in results.json'}.",
        "",
        "| scene | mode | δ | size | baseline s | candidate s | candidate vs baseline | 1024 rays s | candidate vs 1024 rays | peak RSS MB base → candidate (rays) | expansions base → candidate | max diff |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        rays = r.get("rays_seconds")
        vs_rays = "" if rays is None else f"×{rays / r['seconds']:.2f}"
        m = r.get("peak_rss_mb", {})
        mem = "" if not m else f"{m['base']:.0f} → {m['candidate']:.0f}" + (f" ({m['rays']:.0f})" if "rays" in m else "")
        lines.append(
            f"| {r['scene']} | {r['mode']} | {r['delta'] or ''} | {r['width']}×{r['height']} | {r['base_seconds']:.2f} | {r['seconds']:.2f} | "
            f"×{r['base_seconds'] / r['seconds']:.2f} | {'' if rays is None else f'{rays:.2f}'} | {vs_rays} | {mem} | "
            f"{r['base']['expansions']} → {r['candidate']['expansions']} | {r['max_rel_diff']:.1e} |"
        )
    lines += ["", "Max diff: the largest difference between the two builds' images, relative to the baseline image's largest value (float32 outputs). "
              "Peak RSS: each process's own (the median of its runs).", ""]
    (a.out / "README.md").write_text("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
