"""Peak memory of large renders (issue: robustness): `linespace render` at 1280 x 720 with exact
soft shadows, under GNU time, for the Stanford dragon and Conference, at the default tree
budget and at a small one (which must give the same image). Writes docs/results/memory/.

    python3 bench/memory.py [--binary target/release/linespace] [--quick] [--budget-mb 64]
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from harness import machine, run as _run  # noqa: E402


def run(cmd):
    """(seconds, max RSS bytes, stderr) of a command run under GNU time."""
    dt, rss, p = _run(cmd)
    return dt, rss, p.stderr

ROOT = Path(__file__).resolve().parents[1]
SCENES = [ROOT / "scenes" / "bench" / "dragon.toml", ROOT / "scenes" / "bench" / "conference.toml"]


def shown_args():
    """The command-line arguments worth repeating in the report (not the binary's or the
    output's location)."""
    a, out, skip = sys.argv[1:], [], False
    for x in a:
        if skip:
            skip = False
        elif x in ("--binary", "--out"):
            skip = True
        elif not x.startswith(("--binary=", "--out=")):
            out.append(x)
    return out


def render(binary, scene, w, h, tmp, extra=()):
    raw, st = tmp / "raw.npy", tmp / "stats.json"
    dt, rss, _ = run([binary, "render", scene, "--out", tmp / "img.exr", "--raw", raw, "--stats", st, "--width", w, "--height", h, "--quiet", *extra])
    stats = json.load(open(st))
    stats.pop("per_tree", None)
    return {"seconds": dt, "max_rss_bytes": rss, "stats": stats}, np.load(raw)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default=str(ROOT / "target" / "release" / "linespace"))
    ap.add_argument("--quick", action="store_true", help="320 x 180 instead of 1280 x 720")
    ap.add_argument("--budget-mb", type=int, default=64, help="the small tree budget to compare with")
    ap.add_argument("--dragon", default=None, help="the dragon's image size WxH (default: as the others)")
    ap.add_argument("--scenes", default="dragon,conference", help="which of dragon, conference")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "memory"))
    args = ap.parse_args()
    results = {"machine": machine(), "scenes": []}
    for scene in [p for p in SCENES if p.stem in args.scenes.split(",")]:
        w, h = (320, 180) if args.quick else (1280, 720)
        if args.dragon and scene.stem == "dragon":
            w, h = map(int, args.dragon.lower().split("x"))
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            default, img = render(args.binary, scene, w, h, tmp)
            small, img2 = render(args.binary, scene, w, h, tmp, ["--tree-budget-mb", args.budget_mb])
            diff = float(np.abs(img.astype(np.float64) - img2).max())
            results["scenes"].append({"scene": scene.name, "width": w, "height": h, "default": default, "small_budget": small, "budget_mb": args.budget_mb,
                                      "max_abs_diff": diff, "max_value": float(img.max())})
            print(f"{scene.name}: {default['seconds']:.1f} s, peak RSS {default['max_rss_bytes'] / 2**20:.0f} MiB; "
                  f"budget {args.budget_mb} MiB: {small['seconds']:.1f} s, {small['max_rss_bytes'] / 2**20:.0f} MiB, max |diff| {diff:.2e}", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    m = results["machine"]
    lines = [
        "# Peak memory of large renders",
        "",
        f"`python3 bench/memory.py {' '.join(shown_args())}` on {m['cpu']} ({m['cores']} cores), "
        "exact soft shadows, all threads; one run each. Peak RSS is the whole process "
        "(scene, BVH, all live trees, image); peak tree is the largest single tree. The small "
        "budget must give the same image (last column).",
        "",
        "| scene | size | triangles | budget | time | peak RSS | peak tree | max occluders / tree | trees | tree restarts | max abs diff vs default |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results["scenes"]:
        for name, key in (("default", "default"), (f"{r['budget_mb']} MiB", "small_budget")):
            x = r[key]
            s = x["stats"]
            diff = "—" if key == "default" else f"{r['max_abs_diff']:.1e} (of max {r['max_value']:.3g})"
            lines.append(
                f"| {r['scene']} | {r['width']} x {r['height']} | {s.get('scene_triangles', '?')} | {name} | {x['seconds']:.1f} s | {x['max_rss_bytes'] / 2**20:.0f} MiB | "
                f"{s['peak_tree_bytes'] / 2**20:.1f} MiB | {s['occluders_max']} | {s['trees']} | {s['tree_resets']} | {diff} |"
            )
    lines += ["", "The raw numbers, with every counter of `--stats`, are in `results.json`."]
    (out / "README.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
