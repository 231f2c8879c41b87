"""The experiments harness: the thesis's tables and figures, side by side with sampling and Mitsuba 3.

    python3 bench/harness.py bench/suite.toml --report docs/results/suite [--quick] [--binary PATH]

Runs the suite file's scenes and experiments with the `linespace` binary (built here when
--binary is not given) and, when `mitsuba` imports, with Mitsuba 3 (bench/mitsuba_peer.py, in
its own process), all in this one invocation and on this machine; writes DIR/README.md (the
report, with PNG plots and images beside it), DIR/results.json (every number, every repeat)
and DIR/*.csv (the tables). `--quick` applies the suite's [quick] table (fewer scenes, smaller
images, fewer repeats): the version CI runs. Nothing in the report is typed in by hand.

What it measures (thesis numbering):
- soft shadows, Table 2.1: peak RSS, the time split (occluder selection / initialisation /
  queries), total time, --no-reuse time per point and the coherence factor;
- Fig. 2.19: exact vs stochastic shadow rays (ours, Embree when built with it) and vs Mitsuba's
  `direct` integrator, at equal time and at equal quality (RMS error against the exact image,
  relative to its mean over the covered pixels, equal to the suite's `quality`), with a
  difference heat map at equal time;
- Fig. 2.20 / 2.21: the light grown in area, the light split into 2..36 lights;
- Fig. 2.22: the largest tree of a render, query by query (time and tree memory);
- the memory complexity: least-squares fit of peak tree memory against occluders per tree;
- ambient occlusion, Tables 3.1 / 3.2 (time, per point, per-thread tree memory, init / query,
  coherence, queries per tree), exact vs stochastic vs Mitsuba (the `linespace_ao` plugin) at
  equal time and equal quality, Fig. 3.26 (exact vs AOV), Table 3.3 / Fig. 3.24 (δ sweep with
  the maximum occluders per surface), Fig. 3.23 (memory per tree along a render).
"""

from __future__ import annotations

import argparse
import copy
import datetime
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent


# ---------------------------------------------------------------------------------------------
# Running things

def run(cmd, env=None, ok=(0,)):
    """Run under GNU time: (wall seconds, max RSS bytes, completed process)."""
    t = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-f", "%M", *map(str, cmd)], capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t
    if p.returncode not in ok:
        sys.exit(f"harness: command failed ({p.returncode}): {' '.join(map(str, cmd))}\n{p.stderr[-4000:]}")
    try:
        rss = int(p.stderr.strip().splitlines()[-1]) * 1024
    except (ValueError, IndexError):
        rss = 0
    return dt, rss, p


def machine():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = 0
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal"):
                mem = int(line.split()[1]) * 1024
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": round(mem / 2**30, 1),
            "python": platform.python_version(), "system": platform.platform()}


def med(xs):
    return statistics.median(xs) if xs else float("nan")


def spread(xs):
    """(min, max) over the median, as a ± note."""
    m = med(xs)
    return (min(xs) / m, max(xs) / m) if xs and m > 0 else (1.0, 1.0)


# ---------------------------------------------------------------------------------------------
# Scene variants (written to the temporary directory, paths made absolute)

def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(v)


def toml_dump(d):
    out = [f"{k} = {toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)
           and not (isinstance(v, list) and v and isinstance(v[0], dict))]
    for k, v in d.items():
        if isinstance(v, dict):
            out.append(f"\n[{k}]")
            out += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for t in v:
                out.append(f"\n[[{k}]]")
                out += [f"{kk} = {toml_value(vv)}" for kk, vv in t.items()]
    return "\n".join(out) + "\n"


def load_scene_toml(path: Path):
    d = tomllib.loads(path.read_text())
    for key in ("mesh", "mtl"):
        if key in d:
            v = d[key]
            d[key] = [str((path.parent / x).resolve()) for x in v] if isinstance(v, list) else str((path.parent / v).resolve())
    return d


def light_frame(v):
    v = np.asarray(v, dtype=np.float64)
    c = v.mean(axis=0)
    n = np.cross(v[1] - v[0], v[2] - v[0])
    n /= np.linalg.norm(n)
    # The longest edge gives the split direction.
    e = [v[(i + 1) % len(v)] - v[i] for i in range(len(v))]
    a = max(e, key=np.linalg.norm)
    a = a / np.linalg.norm(a)
    return c, n, a


def clip_halfspace(poly, p0, d):
    """Keep the part of a convex polygon with (x - p0)·d >= 0."""
    out = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        sa, sb = np.dot(a - p0, d), np.dot(b - p0, d)
        if sa >= 0:
            out.append(a)
        if (sa >= 0) != (sb >= 0):
            out.append(a + (b - a) * (sa / (sa - sb)))
    return out


def split_light(light, n):
    """The light cut into n strips across its longest edge (same total area and radiance)."""
    v = [np.asarray(x, dtype=np.float64) for x in light["vertices"]]
    c, _, a = light_frame(v)
    s = [np.dot(x - c, a) for x in v]
    lo, hi = min(s), max(s)
    parts = []
    for k in range(n):
        p = clip_halfspace(v, c + a * (lo + (hi - lo) * k / n), a)
        p = clip_halfspace(p, c + a * (lo + (hi - lo) * (k + 1) / n), -a)
        # Drop repeated vertices made by the cuts.
        q = [x for i, x in enumerate(p) if np.linalg.norm(x - p[i - 1]) > 1e-12 * (hi - lo)]
        parts.append({**light, "vertices": [list(map(float, x)) for x in q]})
    return parts


def scale_light(light, f):
    v = np.asarray(light["vertices"], dtype=np.float64)
    c = v.mean(axis=0)
    return {**light, "vertices": [list(map(float, x)) for x in c + (v - c) * f]}


# ---------------------------------------------------------------------------------------------
# Images and masks

def camera_rays(cam, w, h):
    eye, target, up = (np.asarray(cam[k], dtype=np.float64) for k in ("eye", "target", "up"))
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    th = math.tan(math.radians(cam["fov_y"]) / 2)
    x = 2 * (np.arange(w) + 0.5) / w - 1
    y = 1 - 2 * (np.arange(h) + 0.5) / h
    X, Y = np.meshgrid(x, y)
    d = f + (X * th * w / h)[..., None] * r + (Y * th)[..., None] * u
    return eye, d


class Frame:
    """The primary hits of a view (from `linespace queries`): coverage, triangle ids, depth,
    and the mask of pixels away from geometric edges and from the visible lights."""

    def __init__(self, npz, scene, w, h):
        q = dict(np.load(npz))
        self.w, self.h = w, h
        pix = q["pixel"].astype(np.int64)
        self.covered = np.zeros((h, w), bool)
        self.covered[pix[:, 1], pix[:, 0]] = True
        tri = np.full((h, w), -1, np.int64)
        tri[pix[:, 1], pix[:, 0]] = q["triangle"]
        eye, d = camera_rays(scene["camera"], w, h)
        depth = np.full((h, w), np.inf)
        dist = np.linalg.norm(q["position"] - eye, axis=1)
        dn = np.linalg.norm(d[pix[:, 1], pix[:, 0]], axis=1)
        depth[pix[:, 1], pix[:, 0]] = dist / dn  # in units of the unnormalised direction
        sees_light = np.zeros((h, w), bool)
        for light in scene.get("light", []):
            v = np.asarray(light.get("vertices", []), dtype=np.float64)
            if len(v) < 3:
                continue
            n = np.cross(v[1] - v[0], v[2] - v[0])
            den = d @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                t = ((v[0] - eye) @ n) / den
            p = eye + d * t[..., None]
            inside = (t > 0) & (t <= depth * (1 + 1e-5))  # a light in a ceiling's plane counts as seen
            for i in range(len(v)):
                e = v[(i + 1) % len(v)] - v[i]
                inside &= (np.cross(e, p - v[i]) @ n) >= 0
            sees_light |= inside
        # Interior: the same triangle in the 3x3 neighbourhood, no light within one pixel.
        pad = np.pad(tri, 1, constant_values=-2)
        lp = np.pad(sees_light, 1)
        interior = self.covered & ~sees_light
        for dj in range(3):
            for di in range(3):
                interior &= pad[dj:dj + h, di:di + w] == tri
                interior &= ~lp[dj:dj + h, di:di + w]
        self.tri = tri
        self.interior = interior
        self.sees_light = sees_light
        self.points = len(pix)


def rms_rel(got, want, mask):
    """RMS error over the mask, relative to the mean of `want` there."""
    m = float(np.abs(want[mask]).mean()) if mask.any() else 0.0
    e = (got - want)[mask]
    return float(np.sqrt((e ** 2).mean()) / m) if m > 0 else float("nan")


def save_png(path, img, vmax=None, cmap="gray"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = np.asarray(img, dtype=np.float64)
    if cmap == "gray":
        vmax = vmax or float(np.percentile(a[a > 0], 99.5)) if (a > 0).any() else 1.0
        a = np.clip(a / vmax, 0, 1) ** (1 / 2.2)
        plt.imsave(path, a, cmap="gray", vmin=0, vmax=1)
    else:
        plt.imsave(path, a, cmap=cmap, vmin=0, vmax=vmax or float(a.max() or 1))


# ---------------------------------------------------------------------------------------------
# Fits

def noise_fit(rows):
    """Fits over sampled runs: rms = a N^k (least squares in log space; k is -1/2 for
    independent samples and steeper for stratified ones, so it is fitted, within [-1.5, -0.25])
    and time = c + b N.

    Where the rows carry the render's parts (ours: `fixed_seconds` for the BVH and primary rays,
    `shade_seconds` for shading), b is fitted on the shading time alone and c is the measured
    fixed part plus the shading fit's intercept: on a small image of a large scene the BVH's
    build dominates every run, and its noise would otherwise decide the slope. Otherwise (Mitsuba)
    time = c + b N over the whole render. `time_resolved` says whether the sample-dependent part
    was measurable: the fit's slope is positive and, at the largest count, at least a tenth of
    the run."""
    rows = [r for r in rows if np.isfinite(r["rms"]) and r["rms"] > 0]
    if len(rows) < 2:
        return None
    N = np.array([r["n"] for r in rows], float)
    E = np.array([r["rms"] for r in rows], float)
    k, la = (float(x) for x in np.polyfit(np.log(N), np.log(E), 1))
    if not -1.5 <= k <= -0.25:
        k = -0.5
        la = float(np.mean(np.log(E) - k * np.log(N)))
    parts = all("shade_seconds" in r and "fixed_seconds" in r for r in rows)
    T = np.array([r["shade_seconds" if parts else "seconds"] for r in rows], float)
    b, c = (float(x) for x in np.polyfit(N, T, 1))
    fallback = b <= 0 or c < 0
    if fallback:
        # Timings dominated by fixed costs or noise: time ∝ N through the largest run.
        b, c = float(T[np.argmax(N)] / N.max()), 0.0
    fixed = float(med([r["fixed_seconds"] for r in rows])) if parts else 0.0
    top = rows[int(np.argmax(N))]
    variable = b * N.max()
    return {"a": math.exp(la), "k": k, "b": b, "c": c + fixed, "fixed": fixed, "split": parts,
            "time_resolved": bool(not fallback and variable >= 0.1 * top["seconds"])}


def equal_time_quality(fit, exact_seconds, quality):
    if fit is None:
        return {}
    a, k = fit["a"], fit.get("k", -0.5)
    n_eq = max((exact_seconds - fit["c"]) / fit["b"], 0.0)
    n_q = (quality / a) ** (1.0 / k)
    return {"n_equal_time": n_eq, "rms_equal_time": a * n_eq ** k if n_eq > 0 else float("inf"),
            "n_equal_quality": n_q, "seconds_equal_quality": fit["c"] + fit["b"] * n_q,
            "speedup_equal_quality": (fit["c"] + fit["b"] * n_q) / exact_seconds}


def power_fit(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (x > 0) & (y > 0)
    if ok.sum() < 3:
        return None
    k, c = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    pred = k * np.log(x[ok]) + c
    ss = ((np.log(y[ok]) - pred) ** 2).sum()
    st = ((np.log(y[ok]) - np.log(y[ok]).mean()) ** 2).sum()
    return {"exponent": float(k), "coefficient": float(np.exp(c)), "r2": float(1 - ss / st) if st > 0 else 1.0,
            "trees": int(ok.sum())}


def occluder_row(r, points):
    """One run of the occluder-model ablation: time, memory and the work per point."""
    st = r["stats"]
    n = max(points, 1)
    return {"seconds": r["seconds"], "render_seconds": r["render_seconds"], "rss": r["rss"],
            "shade_seconds": st["wall_seconds"], "trees": st["trees"], "peak_tree_bytes": st["peak_tree_bytes"],
            "edges_total": st.get("edges_total", 0), "event_edges_total": st.get("event_edges_total", 0),
            "event_fraction": st.get("event_edges_total", 0) / max(st.get("edges_total", 0), 1),
            "plane_tests_per_point": st["plane_tests"] / n, "locate_tests_per_point": st["locate_tests"] / n,
            "fragments_per_point": st["fragments"] / n, "expansions": st["expansions"],
            "probes": st.get("probes", 0), "event_tests": st.get("event_tests", 0),
            "trees_silhouettes": st.get("trees_silhouettes", 0)}


# ---------------------------------------------------------------------------------------------
# The harness

class Harness:
    def __init__(self, suite_path: Path, report: Path, quick: bool, binary: Path, tmp: Path, repeats=None):
        self.suite_path = suite_path
        suite = tomllib.loads(suite_path.read_text())
        self.settings = dict(suite.get("settings", {}))
        if quick:
            self.settings.update(suite.get("quick", {}))
        self.quick = quick
        self.suite = suite
        self.report = report
        self.binary = binary
        self.tmp = tmp
        self.threads = int(self.settings.get("threads", os.cpu_count() or 1))
        self.repeats = int(repeats or self.settings.get("repeats", 3))
        self.scale = float(self.settings.get("scale", 1.0))
        self.quality = float(self.settings.get("quality", 0.01))
        self.results = {"machine": machine(), "suite": str(suite_path.relative_to(ROOT)) if suite_path.is_relative_to(ROOT) else suite_path.name,
                        "quick": quick, "threads": self.threads, "repeats": self.repeats, "quality": self.quality,
                        "date": datetime.date.today().isoformat(), "scenes": {}, "experiments": {}}
        names = self.settings.get("scenes")
        self.scenes = [s for s in suite.get("scene", []) if names is None or s["name"] in names]
        self.mitsuba = self._mitsuba_ok()
        self.log_t0 = time.perf_counter()
        self.scene_repeats = self.repeats

    def log(self, msg):
        print(f"[{time.perf_counter() - self.log_t0:7.1f} s] {msg}", flush=True)

    def _mitsuba_ok(self):
        if not self.settings.get("mitsuba"):
            return False
        p = subprocess.run([sys.executable, "-c", "import mitsuba, linespace.mitsuba"], capture_output=True)
        if p.returncode != 0:
            self.results["mitsuba_missing"] = p.stderr.decode(errors="replace").strip().splitlines()[-1:]
        return p.returncode == 0

    def size(self, s):
        w = max(8, int(round(s.get("width", 640) * self.scale)))
        h = max(8, int(round(s.get("height", 360) * self.scale)))
        return w, h

    def scene_file(self, s):
        return (self.suite_path.parent / s["file"]).resolve()

    def write_variant(self, name, d):
        p = self.tmp / f"{name}.toml"
        p.write_text(toml_dump(d))
        return p

    # -- one render, repeated ------------------------------------------------------------------
    def render(self, scene, name, w, h, *extra, repeats=None, keep=True):
        raw, st = self.tmp / f"{name}.npy", self.tmp / f"{name}.json"
        cmd = [self.binary, "render", scene, "--out", self.tmp / f"{name}.exr", "--raw", raw, "--stats", st,
               "--width", w, "--height", h, "--threads", self.threads, "--quiet", *extra]
        secs, inproc, rss, stats, shade, fixed = [], [], [], None, [], []
        for r in range(repeats or self.scene_repeats):
            dt, m, _ = run(cmd)
            secs.append(dt)
            rss.append(m)
            sr = json.load(open(st))
            # In-process render time (BVH, primary rays, shading): what Mitsuba's render call is
            # compared with (its scene loading and kernel compilation are reported apart).
            fixed.append(sr.get("bvh_build_seconds", 0.0) + sr.get("primary_rays_seconds", 0.0))
            shade.append(sr["wall_seconds"])
            inproc.append(fixed[-1] + shade[-1])
            if r == 0:
                stats = sr
                img = np.load(raw).astype(np.float64)
        return {"seconds": secs, "render_seconds": inproc, "shade_seconds": shade, "fixed_seconds": fixed, "rss": rss,
                "stats": stats, "image": img if keep else None}

    def frame(self, scene, sd, name, w, h):
        q = self.tmp / f"{name}_q.npz"
        run([self.binary, "queries", scene, "--out", q, "--width", w, "--height", h, "--threads", self.threads])
        return Frame(q, sd, w, h), q

    def noreuse(self, scene, q, name, *extra):
        """--no-reuse on every k-th primary hit: seconds of shading per point."""
        k = int(self.settings.get("noreuse_stride", 16))
        sub = self.tmp / f"{name}_sub.npz"
        d = dict(np.load(q))
        np.savez(sub, **{key: v[::k] for key, v in d.items()})
        st = self.tmp / f"{name}_nr.json"
        out = self.tmp / f"{name}_nr.npy"
        dt, rss, _ = run([self.binary, "shade", scene, "--queries", sub, "--out", out, "--stats", st,
                          "--threads", self.threads, "--no-reuse", *extra])
        s = json.load(open(st))
        return {"stride": k, "points": s["queries"], "wall_seconds": s["wall_seconds"],
                "per_point_seconds": s["wall_seconds"] / max(s["queries"], 1), "process_seconds": dt}

    def mitsuba_runs(self, scene, name, w, h, integrator, spps, delta=None):
        out = self.tmp / f"{name}_mi"
        cmd = [sys.executable, HERE / "mitsuba_peer.py", scene, "--out", out, "--spp", ",".join(map(str, spps)),
               "--width", w, "--height", h, "--integrator", integrator, "--threads", self.threads,
               "--repeats", self.scene_repeats]
        if delta is not None:
            cmd += ["--delta", delta]
        dt, rss, _ = run(cmd)
        meta = json.load(open(out / "mitsuba.json"))
        meta["rss"] = rss
        meta["process_seconds"] = dt
        imgs = {r["spp"]: np.load(out / f"mitsuba_{r['spp']}.npy").astype(np.float64) for r in meta["runs"]}
        return meta, imgs

    # -- soft shadows --------------------------------------------------------------------------
    def shadows(self, s):
        name = s["name"]
        path = self.scene_file(s)
        sd = load_scene_toml(path)
        w, h = self.size(s)
        self.log(f"{name}: shadows {w}x{h}")
        fr, q = self.frame(path, sd, f"{name}", w, h)
        res = {"width": w, "height": h, "points": fr.points, "lights_def": sd.get("light", []), "camera": sd.get("camera", {})}
        ex = self.render(path, f"{name}_exact", w, h, "--trace-tree")
        res["triangles"] = ex["stats"].get("scene_triangles")
        exact = ex["image"] / math.pi
        st = ex["stats"]
        res["exact"] = {"seconds": ex["seconds"], "rss": ex["rss"], "shade_seconds": st["wall_seconds"],
                        "select": st["time_select_seconds"], "init": st["time_init_seconds"], "query": st["time_query_seconds"],
                        "bvh_seconds": st.get("bvh_build_seconds"), "primary_seconds": st.get("primary_rays_seconds"),
                        "trees": st["trees"], "occluders_max": st["occluders_max"], "occluders_mean": st["occluders_mean"],
                        "nodes_max": st["nodes_max"], "peak_tree_bytes": st["peak_tree_bytes"],
                        "peak_tree_bytes_per_thread": st["peak_tree_bytes_per_thread"], "tree_resets": st["tree_resets"],
                        "lights": st["lights"]}
        res["trees"] = [[t["occluders"], t["peak_bytes"], t["points"]] for t in st["per_tree"] if not t.get("direct")]
        if st.get("tree_trace"):
            res["tree_trace"] = st["tree_trace"]
        save_png(self.report / f"{name}_exact.png", exact)
        # The occluder-model ablation: the same render with triangle trees only and with
        # silhouette trees only, against the default (auto: per tree); time, memory, events,
        # hyperplanes and fragments per point, max difference from the triangle trees.
        if self.settings.get("ablation", True):
            runs = {"auto": ex}
            for m in ("triangles", "silhouettes"):
                self.log(f"{name}: exact with --occluders {m}")
                runs[m] = self.render(path, f"{name}_{m}", w, h, "--occluders", m)
            res["occluders"] = {m: occluder_row(r, fr.points) for m, r in runs.items()}
            base = runs["triangles"]["image"]
            for m in ("silhouettes", "auto"):
                res["occluders"][m]["max_rel_diff"] = float(np.abs(runs[m]["image"] - base).max() / max(float(base.max()), 1e-30))
        self.log(f"{name}: exact {med(ex['seconds']):.2f} s; no-reuse")
        nr = self.noreuse(path, q, name)
        nr["coherence_factor"] = nr["per_point_seconds"] / (st["wall_seconds"] / max(st["queries"], 1))
        res["noreuse"] = nr
        # Stochastic shadow rays (ours).
        self.sampled(res, path, name, w, h, ex, exact, fr, "st", (), scale=math.pi)
        t_exact = med(ex["render_seconds"])
        # One stochastic render at the equal-time sample count, for the heat map.
        n_eq = min(int(round(res["stochastic_equal"].get("n_equal_time", 0))), 1 << 16)
        if n_eq >= 1:
            r = self.render(path, f"{name}_steq", w, h, "--method", "stochastic", "--samples", n_eq, "--seed", 2, repeats=1)
            img = r["image"] / math.pi
            res["stochastic_at_equal_time"] = {"n": n_eq, "seconds": r["render_seconds"][0], "rms": rms_rel(img, exact, fr.covered)}
            diff = np.abs(img - exact) / max(float(exact[fr.covered].mean()), 1e-30)
            save_png(self.report / f"{name}_heat_equal_time.png", diff, vmax=max(float(np.percentile(diff[fr.covered], 99.5)), 1e-12), cmap="inferno")
            res["heat_vmax"] = float(np.percentile(diff[fr.covered], 99.5))
            save_png(self.report / f"{name}_stochastic_{n_eq}.png", img, vmax=float(np.percentile(exact[exact > 0], 99.5)) if (exact > 0).any() else 1)
        # Mitsuba 3.
        if self.mitsuba:
            self.log(f"{name}: mitsuba")
            meta, imgs = self.mitsuba_runs(path, name, w, h, "direct", self.settings.get("mitsuba", [16, 64, 256]))
            mrows = []
            for r in meta["runs"]:
                img = imgs[r["spp"]]
                e = (img - exact)[fr.interior]
                mrows.append({"n": r["spp"], "seconds": med(r["seconds"]), "all_seconds": r["seconds"],
                              "rms": rms_rel(img, exact, fr.interior),
                              "bias": float(e.mean() / exact[fr.interior].mean()) if fr.interior.any() else float("nan")})
            top = imgs[max(imgs)]
            rel = np.abs(top - exact)[fr.interior & (exact > 0.05 * exact.max())] / exact[fr.interior & (exact > 0.05 * exact.max())]
            mfit = noise_fit(mrows)
            res["mitsuba"] = {"variant": meta["variant"], "version": meta["mitsuba"], "rss": meta["rss"],
                              "load_seconds": meta["load_seconds"], "compile_seconds": meta["compile_seconds"],
                              "runs": mrows, "fit": mfit, "equal": equal_time_quality(mfit, t_exact, self.quality),
                              "interior_fraction": float(fr.interior.sum() / max(fr.covered.sum(), 1)),
                              "agreement_median_rel": float(np.median(rel)) if len(rel) else float("nan"),
                              "agreement_p95_rel": float(np.percentile(rel, 95)) if len(rel) else float("nan")}
            save_png(self.report / f"{name}_mitsuba_{max(imgs)}.png", np.where(fr.sees_light, 0, top),
                     vmax=float(np.percentile(exact[exact > 0], 99.5)) if (exact > 0).any() else 1)
        return res

    def sampled(self, res, path, name, w, h, ex, exact, fr, tag, extra, scale=1.0):
        """Our stochastic method at the suite's sample counts against the exact image (divided by
        `scale`), the fits, and equal time / equal quality, into `res`."""
        rows = []
        for n in self.settings.get("stochastic", [16, 64, 256]):
            self.log(f"{name}: {tag} stochastic {n}")
            r = self.render(path, f"{name}_{tag}{n}", w, h, *extra, "--method", "stochastic", "--samples", n, "--seed", 1)
            img = r["image"] / scale
            rows.append({"n": n, "seconds": med(r["render_seconds"]), "all_seconds": r["render_seconds"],
                         "shade_seconds": med(r["shade_seconds"]), "fixed_seconds": med(r["fixed_seconds"]),
                         "process_seconds": r["seconds"], "rss": max(r["rss"]),
                         "rms": rms_rel(img, exact, fr.covered), "rms_interior": rms_rel(img, exact, fr.interior),
                         "tracer": r["stats"].get("tracer", "")})
        res["stochastic"] = rows
        res["exact"]["render_seconds"] = ex["render_seconds"]
        fit = noise_fit(rows)
        res["stochastic_fit"] = fit
        res["stochastic_equal"] = equal_time_quality(fit, med(ex["render_seconds"]), self.quality)

    # -- light area and light count ------------------------------------------------------------
    def light_sweeps(self):
        out = {}
        for key, kind in (("light_area", "area"), ("light_count", "count")):
            cfg = self.suite.get(key)
            if not cfg or (self.quick and not cfg.get("quick", True)):
                continue
            s = next((x for x in self.suite["scene"] if x["name"] == cfg["scene"]), None)
            path = self.scene_file(s)
            base = load_scene_toml(path)
            w = max(8, int(round(cfg.get("width", 320) * self.scale)))
            h = max(8, int(round(cfg.get("height", 180) * self.scale)))
            values = cfg.get("quick_values" if self.quick else "values")
            rows = []
            ref = None
            for v in values:
                d = copy.deepcopy(base)
                if kind == "area":
                    d["light"] = [scale_light(L, math.sqrt(v)) for L in base["light"]]
                else:
                    d["light"] = [p for L in base["light"] for p in split_light(L, int(v))]
                p = self.write_variant(f"{cfg['scene']}_{kind}{v}", d)
                self.log(f"{key}: {cfg['scene']} {kind} {v}")
                r = self.render(p, f"{cfg['scene']}_{kind}{v}", w, h, repeats=int(cfg.get("repeats", 1)))
                st = r["stats"]
                row = {"value": v, "seconds": med(r["seconds"]), "all_seconds": r["seconds"], "rss": max(r["rss"]),
                       "peak_tree_bytes": st["peak_tree_bytes"], "trees": st["trees"], "occluders_max": st["occluders_max"],
                       "lights": st["lights"]}
                if kind == "count":
                    # Splitting a light does not change its light: the sum must match 1 light.
                    if ref is None and int(v) == 1:
                        ref = r["image"]
                    if ref is not None:
                        row["max_rel_diff_vs_one_light"] = float(np.abs(r["image"] - ref).max() / max(ref.max(), 1e-30))
                rows.append(row)
            out[key] = {"scene": cfg["scene"], "width": w, "height": h, "rows": rows}
        return out

    # -- ambient occlusion ---------------------------------------------------------------------
    def ao(self, s):
        name = s["name"]
        path = self.scene_file(s)
        sd = load_scene_toml(path)
        w, h = self.size(s)
        delta = float(s.get("delta", (sd.get("ao") or {}).get("delta", 0)))
        self.log(f"{name}: ao {w}x{h} delta {delta}")
        fr, q = self.frame(path, sd, f"{name}_ao", w, h)
        dl = ["--mode", "ao", "--delta", delta]
        res = {"width": w, "height": h, "points": fr.points, "delta": delta}
        ex = self.render(path, f"{name}_aoexact", w, h, *dl)
        exact = ex["image"]
        st = ex["stats"]
        res["exact"] = {"seconds": ex["seconds"], "rss": ex["rss"], "shade_seconds": st["wall_seconds"],
                        "init": st["time_init_seconds"], "query": st["time_query_seconds"], "select": st["time_select_seconds"],
                        "trees": st["trees"], "queries_per_tree": st["queries"] / max(st["trees"], 1),
                        "occluders_max": st["occluders_max"], "occluders_mean": st["occluders_mean"],
                        "peak_tree_bytes_per_thread": st["peak_tree_bytes_per_thread"], "peak_tree_bytes": st["peak_tree_bytes"]}
        res["trees_along_render"] = [[t["triangle"], t["peak_bytes"], t["occluders"], t["points"]] for t in st["per_tree"]]
        save_png(self.report / f"{name}_ao_exact.png", np.where(fr.covered, 1 - exact, 0), vmax=1)
        nr = self.noreuse(path, q, f"{name}_ao", *dl)
        nr["coherence_factor"] = nr["per_point_seconds"] / (st["wall_seconds"] / max(st["queries"], 1))
        res["noreuse"] = nr
        self.sampled(res, path, name, w, h, ex, exact, fr, "aost", dl)
        t_exact = med(ex["render_seconds"])
        # AOV (Fig. 3.26).
        r = self.render(path, f"{name}_aov", w, h, *dl, "--method", "aov")
        aov = r["image"]
        over = (aov - exact)[fr.covered]
        res["aov"] = {"seconds": med(r["render_seconds"]), "all_seconds": r["render_seconds"], "rms": rms_rel(aov, exact, fr.covered),
                      "mean_over_occlusion": float(over.mean()), "fraction_over_005": float((over > 0.05).mean())}
        save_png(self.report / f"{name}_ao_aov.png", np.where(fr.covered, 1 - aov, 0), vmax=1)
        save_png(self.report / f"{name}_ao_aov_over.png", np.where(fr.covered, np.clip(aov - exact, 0, None), 0), vmax=0.5, cmap="inferno")
        if self.mitsuba:
            self.log(f"{name}: mitsuba ao")
            meta, imgs = self.mitsuba_runs(path, f"{name}_ao", w, h, "ao", self.settings.get("mitsuba", [16, 64, 256]), delta=delta)
            mrows = []
            want = np.where(fr.covered, 1 - exact, 0)
            for rr in meta["runs"]:
                img = imgs[rr["spp"]]
                mrows.append({"n": rr["spp"], "seconds": med(rr["seconds"]), "all_seconds": rr["seconds"],
                              "rms": rms_rel(1 - img, exact, fr.interior),
                              "bias": float((want - img)[fr.interior].mean() / max(exact[fr.interior].mean(), 1e-30))})
            mfit = noise_fit(mrows)
            res["mitsuba"] = {"variant": meta["variant"], "version": meta["mitsuba"], "rss": meta["rss"], "runs": mrows,
                              "fit": mfit, "equal": equal_time_quality(mfit, t_exact, self.quality),
                              "compile_seconds": meta["compile_seconds"]}
        return res

    def ao_delta(self):
        cfg = self.suite.get("ao_delta")
        if not cfg:
            return None
        s = next((x for x in self.suite["scene"] if x["name"] == cfg["scene"]), None)
        path = self.scene_file(s)
        w = max(8, int(round(cfg.get("width", 320) * self.scale)))
        h = max(8, int(round(cfg.get("height", 180) * self.scale)))
        rows = []
        for dlt in cfg.get("quick_values" if self.quick else "values"):
            self.log(f"ao_delta: {cfg['scene']} {dlt}")
            r = self.render(path, f"{cfg['scene']}_delta{dlt}", w, h, "--mode", "ao", "--delta", dlt, repeats=int(cfg.get("repeats", 1)))
            st = r["stats"]
            n = cfg.get("stochastic", 256)
            rs = self.render(path, f"{cfg['scene']}_delta{dlt}_st", w, h, "--mode", "ao", "--delta", dlt, "--method", "stochastic",
                             "--samples", n, "--seed", 1, repeats=int(cfg.get("repeats", 1)))
            cov = r["image"] > -1  # every pixel; background is 0 in both
            rows.append({"delta": dlt, "seconds": med(r["seconds"]), "rss": max(r["rss"]), "occluders_max": st["occluders_max"],
                         "occluders_mean": st["occluders_mean"], "peak_tree_bytes_per_thread": st["peak_tree_bytes_per_thread"],
                         "per_point_us": st["wall_seconds"] / max(st["queries"], 1) * 1e6, "trees": st["trees"],
                         "stochastic_n": n, "stochastic_seconds": med(rs["seconds"]),
                         "stochastic_rms": rms_rel(rs["image"], r["image"], cov)})
        return {"scene": cfg["scene"], "width": w, "height": h, "rows": rows}

    # -- everything ------------------------------------------------------------------------------
    def run_all(self):
        for s in self.scenes:
            self.scene_repeats = int(s.get("repeats", self.repeats)) if not self.quick else self.repeats
            r = self.results["scenes"].setdefault(s["name"], {"file": s["file"]})
            if s.get("shadows", True):
                r["shadows"] = self.shadows(s)
            if s.get("ao", False):
                r["ao"] = self.ao(s)
        self.results["experiments"].update(self.light_sweeps())
        d = self.ao_delta()
        if d:
            self.results["experiments"]["ao_delta"] = d
        trees = [(o, b) for s in self.results["scenes"].values() if "shadows" in s for o, b, _ in s["shadows"]["trees"]]
        fit = power_fit([t[0] for t in trees if t[0] >= 8], [t[1] for t in trees if t[0] >= 8])
        self.results["experiments"]["memory_fit"] = {"fit": fit, "min_occluders": 8}
        self.results["total_seconds"] = time.perf_counter() - self.log_t0


DETAILS = ("trees", "trees_along_render", "tree_trace")


def save_results(res, d: Path):
    """results.json (the numbers, readable) and details.json.gz (per-tree rows and the traced
    tree, which are large)."""
    import gzip

    res = copy.deepcopy(res)
    details = {}
    for name, s in res.get("scenes", {}).items():
        for part in ("shadows", "ao"):
            for key in DETAILS:
                if key in s.get(part, {}):
                    details[f"{name}/{part}/{key}"] = s[part].pop(key)
    with open(d / "results.json", "w") as f:
        json.dump(res, f, indent=1, default=float)
    with gzip.open(d / "details.json.gz", "wt") as f:
        json.dump(details, f, default=float)


def load_results(path: Path):
    import gzip

    res = json.load(open(path))
    det = path.with_name("details.json.gz")
    if det.exists():
        with gzip.open(det, "rt") as f:
            for key, v in json.load(f).items():
                name, part, field = key.split("/")
                res["scenes"][name][part][field] = v
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("suite", type=Path, nargs="?")
    ap.add_argument("--report", type=Path, required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--binary", type=Path)
    ap.add_argument("--keep-tmp", action="store_true")
    ap.add_argument("--repeats", type=int, help="override the suite's repeats (timed runs per configuration)")
    ap.add_argument("--from-results", type=Path, help="rewrite the report from a results.json, running nothing")
    a = ap.parse_args()
    if a.from_results:
        import report as rep

        res = load_results(a.from_results)
        a.report.mkdir(parents=True, exist_ok=True)
        rep.write(res, a.report)
        save_results(res, a.report)
        print(f"harness: report in {a.report}")
        return
    if a.suite is None or not a.suite.is_file():
        sys.exit(f"harness: {a.suite}: no such suite file")
    binary = a.binary
    if binary is None:
        subprocess.run(["cargo", "build", "--release", "--locked", "-p", "linespace-cli"], cwd=ROOT, check=True)
        binary = ROOT / "target" / "release" / "linespace"
    binary = binary.resolve()
    # Write into a fresh directory beside the report, then swap it in: no half-written report.
    report = a.report.resolve()
    staging = report.with_name(report.name + ".partial")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    tmp = Path(tempfile.mkdtemp(prefix="linespace-bench-"))
    try:
        hs = Harness(a.suite.resolve(), staging, a.quick, binary, tmp, repeats=a.repeats)
        hs.run_all()
        save_results(hs.results, staging)
        import report as rep

        rep.write(hs.results, staging)
    finally:
        if not a.keep_tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    if report.exists():
        shutil.rmtree(report)
    staging.rename(report)
    print(f"harness: report in {a.report}")


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    main()
