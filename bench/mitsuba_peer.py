"""Render a linespace scene with Mitsuba 3 at several sample counts (the harness's external peer).

    python3 bench/mitsuba_peer.py SCENE.toml --out DIR --spp 16,64,256 [--width W --height H]
        [--integrator direct|ao] [--threads T] [--repeats R]

Exports the scene with `linespace.mitsuba.scene_dict` (white diffuse, area emitters, the same
camera), compiles once at 1 spp (not timed), then renders each sample count `--repeats` times;
writes DIR/mitsuba_<spp>.npy (the first repeat's image, float32) and DIR/mitsuba.json (variant,
seconds per repeat, scene export and load seconds). Picks `llvm_ad_mono` when Dr.Jit finds
libLLVM (set DRJIT_LIBLLVM_PATH, e.g. to Debian's libllvm19), else `scalar_rgb`.
Exit status 3 when Mitsuba cannot be imported.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--out", required=True)
    ap.add_argument("--spp", default="16,64,256")
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--integrator", default="direct", choices=["direct", "ao"])
    ap.add_argument("--delta", type=float)
    ap.add_argument("--threads", type=int)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--variant")
    a = ap.parse_args()
    import importlib.util

    if importlib.util.find_spec("mitsuba") is None:
        print("mitsuba not available: pip install mitsuba", file=sys.stderr)
        sys.exit(3)
    import linespace
    import linespace.mitsuba as lm

    # Before Mitsuba and Dr.Jit are imported: set_variant picks the libLLVM Dr.Jit loads.
    variant = lm.set_variant(a.variant)
    import drjit as dr
    import mitsuba as mi

    if a.threads:
        try:
            dr.set_thread_count(a.threads)
        except Exception:
            pass
    mi.set_log_level(mi.LogLevel.Error)

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scene = linespace.Scene.load(a.scene)
    spps = [int(s) for s in a.spp.split(",") if s]
    kw = dict(width=a.width, height=a.height, integrator=a.integrator, delta=a.delta)
    d = lm.scene_dict(scene, spp=1, **kw)
    t1 = time.perf_counter()
    ms = mi.load_dict(d)
    t2 = time.perf_counter()
    lm.luminance(mi.render(ms, spp=1))  # compile the kernels once
    t3 = time.perf_counter()
    rows = []
    for spp in spps:
        secs = []
        for r in range(a.repeats):
            t = time.perf_counter()
            img = lm.luminance(mi.render(ms, spp=spp, seed=r))
            secs.append(time.perf_counter() - t)
            if r == 0:
                np.save(out / f"mitsuba_{spp}.npy", img.astype(np.float32))
        rows.append({"spp": spp, "seconds": secs})
    json.dump({"variant": variant, "mitsuba": mi.__version__, "export_seconds": t1 - t0, "load_seconds": t2 - t1,
               "compile_seconds": t3 - t2, "integrator": a.integrator, "runs": rows},
              open(out / "mitsuba.json", "w"), indent=1)


if __name__ == "__main__":
    main()
