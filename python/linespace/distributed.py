"""Renders, point queries and camera paths on a Ray cluster (https://www.ray.io).

The work of a call is split into the engine's *work units* (``Scene.plan``): for exact soft
shadows one receiving triangle's side (or a cluster of small receivers) for one light, for exact
ambient occlusion one receiving triangle's side, for the stochastic methods a block of queries.
A unit's values depend only on the whole call's queries and options, so the units computed on
different workers assemble into the single-process result **bit for bit**, whatever the number
of workers or nodes.

- Workers are Ray actors (``num_cpus`` = their threads), each with the scene loaded once (from
  a path every node can read) and its BVH built once.
- Units go to workers by their cost estimate (points × candidate occluders of the receiver's
  shaft), largest first to the least loaded worker. With ``warm=True`` (camera paths, exact soft
  shadows) the partition is *sticky*: a receiver that a worker had in an earlier frame goes to
  the same worker, which still holds its tree (``Scene.warm_trees``), so a frame pays only for
  new points and new trees. Warm values agree with cold ones to rounding, and a warm sequence
  is deterministic for any cluster size (see the render crate's ``warm`` module).
- Faults: actors restart (``max_restarts``) and Ray re-runs the calls they had not finished
  (``max_task_retries``); the result is the same (a restarted worker has lost its warm trees:
  you are told, and its receivers' next frames are exact, cold).
- Ctrl-C kills the actors (the cluster's work stops) and raises ``KeyboardInterrupt``.

``python -m linespace.distributed serve ...`` is the process the ``linespace`` CLI starts for
``--ray``; it reads one request per line on stdin and answers on stdout.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
import warnings
from typing import Any, Dict, Iterable, List, Optional, Sequence

import numpy as np

import linespace

#: Calls per worker per frame: more calls, finer progress and retries of less work.
CHUNKS_PER_WORKER = 8

#: The most parts a large unit is cut into (its pieces are its tiles; see ``Scene.shade_part``).
MAX_PARTS = 64

#: Option names the engine takes (everything else is the driver's).
SHADOW_OPTIONS = ("method", "samples", "reuse", "seed", "backface_culling", "tree_budget_mb", "occluders", "direct_points", "cull_closed")
AO_OPTIONS = ("method", "samples", "reuse", "seed", "backface_culling", "tree_budget_mb", "delta", "falloff", "hemisphere", "depth_limit", "weighting")

_SUMMED = (
    "time_select_seconds", "time_init_seconds", "time_query_seconds", "trees", "clusters", "cluster_points",
    "tree_resets", "polytopes_total", "nodes_total", "expansions", "plane_tests", "splits", "fragments",
    "locate_tests", "depth_tests", "depth_pieces", "far_cutoffs", "edges_total", "event_edges_total", "probes",
    "event_tests", "rays", "trees_warm", "units_run", "trees_given_up", "given_up_points",
)
_MAXED = ("occluders_max", "nodes_max", "peak_tree_bytes")


def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise RuntimeError("linespace.distributed needs Ray: pip install ray") from e
    return ray


class _Worker:
    """A Ray actor: the scene loaded once, its warm trees kept between calls."""

    def __init__(self, scene_path: str, threads: int, warm_keep: int, warm_budget_mb: Optional[float]):
        import linespace as ls

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.scene = ls.Scene.load(scene_path)
        self.threads = threads
        self.scene.warm_trees(keep_frames=warm_keep, budget_mb=warm_budget_mb)

    def info(self) -> Dict[str, Any]:
        import ray

        return {"pid": os.getpid(), "node": ray.get_runtime_context().get_node_id()}

    def run(self, queries, items, frame, mode, opts, warm) -> Dict[str, Any]:
        t = time.perf_counter()
        units = np.array([i for i in items if isinstance(i, int)], dtype=np.int64)
        pieces = np.array([i for i in items if not isinstance(i, int)], dtype=np.int64).reshape(-1, 3)
        tri, pos, nrm = queries["triangle"], queries["position"], queries["normal"]
        kw = {"warm": True, "frame": frame} if warm else {}
        idx, v = self.scene.shade_part(tri, pos, nrm, mode=mode, units=units, pieces=pieces, threads=self.threads, **opts, **kw)
        return {
            "entries": idx,
            "values": v,
            "stats": self.scene.stats,
            "warm": self.scene.warm_stats if warm else None,
            "pid": os.getpid(),
            "seconds": time.perf_counter() - t,
        }


def connect(address: Optional[str] = "auto", *, num_cpus: Optional[int] = None):
    """Join the Ray cluster at ``address`` ("auto": a running local instance, else start one);
    ``ray.init`` is not called again when Ray is already initialised. Returns the module."""
    ray = _ray()
    if ray.is_initialized():
        return ray
    quiet = {"logging_level": logging.WARNING, "log_to_driver": False, "include_dashboard": False}
    if address in (None, "", "local"):
        ray.init(num_cpus=num_cpus, **quiet)
    elif address == "auto":
        try:
            ray.init(address="auto", **quiet)
        except (ConnectionError, RuntimeError):
            ray.init(num_cpus=num_cpus, **quiet)
    else:
        ray.init(address=address, **quiet)
    return ray


class _Bar:
    """Progress of the whole cluster's work on stderr: a bar on a terminal, else nothing."""

    def __init__(self, total: int, quiet: bool, what: str):
        self.total, self.done, self.t0, self.what = max(total, 1), 0, time.perf_counter(), what
        self.on = not quiet and sys.stderr.isatty()
        self.last = 0.0

    def add(self, n: int, workers: int) -> None:
        self.done += n
        now = time.perf_counter()
        if not self.on or (now - self.last < 0.1 and self.done < self.total):
            return
        self.last = now
        f = self.done / self.total
        el = now - self.t0
        left = el / f - el if f > 0 else 0.0
        bar = "#" * int(40 * f)
        sys.stderr.write(f"\r{bar:<40} {self.done}/{self.total} {self.what}, {workers} workers, {el:.0f} s elapsed, {left:.0f} s left")
        sys.stderr.flush()

    def close(self) -> None:
        if self.on:
            sys.stderr.write("\r" + " " * 100 + "\r")
            sys.stderr.flush()


class Cluster:
    """Workers on a Ray cluster for one scene.

    ``scene``: the path of a scene file every node can read. ``address``: "auto" (a running
    local Ray instance, else a new one), "local" (always a new one), or a cluster address.
    ``workers``: actors (default: the cluster's CPUs over ``threads``); ``threads``: threads per
    worker. ``warm=True`` keeps trees across calls (frames) with a sticky partition.
    ``max_retries``: restarts of a worker and re-runs of its unfinished calls.
    ``runtime_env``: Ray's runtime environment of the workers (e.g. ``{"env_vars": {...}}``).
    """

    def __init__(
        self,
        scene: str,
        *,
        address: Optional[str] = "auto",
        workers: Optional[int] = None,
        threads: int = 1,
        warm: bool = False,
        keep_frames: int = 2,
        warm_budget_mb: Optional[float] = None,
        max_retries: int = 3,
        quiet: bool = True,
        num_cpus: Optional[int] = None,
        runtime_env: Optional[Dict[str, Any]] = None,
    ):
        if threads < 1:
            raise ValueError("threads must be at least 1")
        self.scene_path = os.path.abspath(os.fspath(scene))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.scene = linespace.Scene.load(self.scene_path)
        self.ray = connect(address, num_cpus=num_cpus)
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        n = workers if workers is not None else max(1, cpus // threads)
        if n < 1:
            raise ValueError("workers must be at least 1")
        self.threads, self.warm, self.quiet = threads, warm, quiet
        # The tree budget of this machine, for every worker: the same results on any node.
        self.tree_budget_mb = linespace.default_tree_budget() / 2**20
        actor = self.ray.remote(_Worker)
        self.workers = [
            actor.options(num_cpus=threads, max_restarts=max_retries, max_task_retries=max_retries, scheduling_strategy="SPREAD", runtime_env=runtime_env).remote(
                self.scene_path, threads, keep_frames, warm_budget_mb
            )
            for _ in range(n)
        ]
        self.info = self.ray.get([w.info.remote() for w in self.workers])
        self.pids = [i["pid"] for i in self.info]
        self.owner: Dict[int, int] = {}  # receiver key -> worker (sticky partition)
        self.measured: Dict[int, tuple] = {}  # receiver key -> (seconds, entries) last shaded
        self.frame = 0
        self.stats: Optional[Dict[str, Any]] = None
        self.restarts = 0

    # -- context manager ------------------------------------------------------------------
    def __enter__(self) -> "Cluster":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers (the Ray instance stays up)."""
        for w in self.workers:
            try:
                self.ray.kill(w, no_restart=True)
            except Exception:  # already gone
                pass
        self.workers = []

    # -- work -----------------------------------------------------------------------------
    def _engine(self, mode: str, opts: Dict[str, Any]) -> Dict[str, Any]:
        allowed = SHADOW_OPTIONS if mode == "shadows" else AO_OPTIONS
        bad = sorted(set(opts) - set(allowed))
        if bad:
            raise ValueError(f"unknown option(s) for mode={mode!r}: {', '.join(bad)}")
        out = {k: v for k, v in opts.items() if v is not None}
        out.setdefault("tree_budget_mb", self.tree_budget_mb)
        return out

    def _costs(self, plan: Dict[str, np.ndarray]) -> np.ndarray:
        """The cost of each unit: for a receiver shaded in an earlier call (a camera path's
        previous frame), its measured seconds scaled to its entries now, in the estimate's
        units; else the plan's estimate (points x candidates of the receiver's shaft), which
        correlates far less with time."""
        cost = plan["cost"].astype(np.float64)
        if not self.measured:
            return cost
        key, pts = plan["key"], plan["points"]
        known = [u for u in range(len(cost)) if int(key[u]) in self.measured]
        if not known:
            return cost
        secs = np.array([self.measured[int(key[u])][0] * pts[u] / max(self.measured[int(key[u])][1], 1) for u in known])
        scale = cost[known].sum() / max(secs.sum(), 1e-12)
        out = cost.copy()
        out[known] = np.maximum(secs * scale, 1e-9)
        return out

    def _remember(self, plan: Dict[str, np.ndarray], per_unit: List[Dict[str, Any]]) -> None:
        """Keep the measured seconds of each receiver for the next call's costs."""
        key = plan["key"]
        by_unit: Dict[int, list] = {}
        for r in per_unit:  # a unit cut into parts has one row per part, each with all its points
            a = by_unit.setdefault(int(r["unit"]), [0.0, 0])
            a[0] += r["seconds"]
            a[1] = max(a[1], r["points"])
        acc: Dict[int, list] = {}
        for u, (sec, pts) in by_unit.items():
            a = acc.setdefault(int(key[u]), [0.0, 0])
            a[0] += sec
            a[1] += pts
        self.measured = {k: (v[0], v[1]) for k, v in acc.items()}

    def _items(self, plan: Dict[str, np.ndarray]):
        """The work items: whole units, and large splittable units cut into parts (unit, j, m)
        so that no item holds much more than a quarter of a worker's share. Returns (item,
        cost, entries) rows."""
        n = len(self.workers)
        cost, pts, split = self._costs(plan), plan["points"], plan.get("splittable", np.zeros(len(plan["cost"]), bool))
        target = float(cost.sum()) / (4 * n) if n > 1 else float("inf")
        rows = []
        for u in range(len(cost)):
            c = float(cost[u])
            if split[u] and c > target:
                m = int(min(MAX_PARTS, np.ceil(c / target)))
                rows.extend(((u, j, m), c / m, pts[u] / m) for j in range(m))
            else:
                rows.append((u, c, float(pts[u])))
        return rows

    def _assign(self, plan: Dict[str, np.ndarray], sticky: bool):
        """Items per worker: largest cost first to the least loaded; with `sticky`, a whole
        unit whose receiver a worker had before goes to it again (it holds the warm tree)."""
        n = len(self.workers)
        load = np.zeros(n)
        rows = self._items(plan)
        mine: List[list] = [[] for _ in range(n)]
        key = plan["key"]
        order = sorted(range(len(rows)), key=lambda r: (-rows[r][1], r))
        placed = set()
        if sticky:
            for r in order:
                item = rows[r][0]
                if isinstance(item, int):
                    w = self.owner.get(int(key[item]))
                    if w is not None and w < n:
                        mine[w].append(rows[r])
                        load[w] += rows[r][1]
                        placed.add(r)
        for r in order:
            if r in placed:
                continue
            w = int(np.argmin(load))
            mine[w].append(rows[r])
            load[w] += rows[r][1]
            if sticky and isinstance(rows[r][0], int):
                self.owner[int(key[rows[r][0]])] = w
        return mine

    def shade(self, triangle, position, normal, *, mode: str = "shadows", frame: Optional[int] = None, on_progress=None, **opts) -> np.ndarray:
        """``Scene.irradiance`` (mode "shadows", (N, L)) or ``Scene.ambient_occlusion`` (mode
        "ao", (N,)) of the queries, on the cluster; the same values bit for bit. Statistics of
        the call in ``self.stats``. ``on_progress(done, total)`` is called as parts finish."""
        if mode not in ("shadows", "ao"):
            raise ValueError(f'mode must be "shadows" or "ao", got "{mode}"')
        if not self.workers:
            raise RuntimeError("the cluster was closed")
        t0 = time.perf_counter()
        engine = self._engine(mode, opts)
        warm = self.warm and mode == "shadows" and engine.get("method", "exact") == "exact" and engine.get("reuse", True)
        self.frame = frame if frame is not None else self.frame + 1
        q = {
            "triangle": np.ascontiguousarray(triangle, dtype=np.int64),
            "position": np.ascontiguousarray(position, dtype=np.float64),
            "normal": np.ascontiguousarray(normal, dtype=np.float64),
        }
        plan = self.scene.plan(q["triangle"], q["position"], q["normal"], mode=mode, **engine)
        plan_seconds = time.perf_counter() - t0
        lights = len(self.scene.lights) if mode == "shadows" else 1
        out = np.zeros(plan["unit_of"].shape[0], dtype=np.float32)
        seen = np.zeros(out.shape[0], dtype=bool)
        q_ref = self.ray.put(q)
        per_worker = self._assign(plan, warm)
        calls = []  # (future, worker, rows)
        for w, rows in enumerate(per_worker):
            for chunk in _chunks(rows, CHUNKS_PER_WORKER):
                f = self.workers[w].run.remote(q_ref, [r[0] for r in chunk], self.frame, mode, engine, warm)
                calls.append((f, w, chunk))
        bar = _Bar(int(plan["points"].sum()), self.quiet, "points·lights" if mode == "shadows" else "points")
        pending = {c[0]: c for c in calls}
        results = []
        try:
            while pending:
                done, _ = self.ray.wait(list(pending), num_returns=1)
                for f in done:
                    _, w, chunk = pending.pop(f)
                    r = self.ray.get(f)
                    out[r["entries"]] = r["values"]
                    seen[r["entries"]] = True
                    results.append((w, chunk, r))
                    bar.add(int(round(sum(c[2] for c in chunk))), len(self.workers))
                    if on_progress is not None:
                        on_progress(bar.done, bar.total)
        except KeyboardInterrupt:
            bar.close()
            self.close()
            raise
        bar.close()
        if not seen.all():
            raise RuntimeError(f"linespace: {int((~seen).sum())} entries were not shaded by any worker (a bug; please report)")
        self._note_restarts(results, warm)
        self.stats = _merge_stats(results, plan, len(self.workers), time.perf_counter() - t0, plan_seconds, self.frame)
        self._remember(plan, self.stats["per_unit"])
        self.stats["lights"] = lights if mode == "shadows" else 0
        self.stats["queries"] = int(q["triangle"].shape[0])
        return out.reshape(-1, lights) if mode == "shadows" else out

    def _note_restarts(self, results, warm: bool) -> None:
        for w, _, r in results:
            if r["pid"] != self.pids[w]:
                self.restarts += 1
                msg = f"linespace: worker {w} restarted (process {self.pids[w]} ended); Ray re-ran its unfinished units: the result is unchanged"
                if warm:
                    msg += "; its warm trees were lost (its receivers' trees start cold again: exact, equal to rounding)"
                warnings.warn(msg, RuntimeWarning, stacklevel=3)
                self.pids[w] = r["pid"]

    def render(self, mode: str = "shadows", *, width=None, height=None, camera=None, frame=None, on_progress=None, **opts) -> np.ndarray:
        """``Scene.render`` on the cluster: float32 (H, W), the same bits."""
        q = self.scene.camera_queries(width=width, height=height, camera=camera)
        cam = self.scene.camera or {"width": 640, "height": 480}  # camera=: the size defaults of Scene.render
        w = width or cam["width"]
        h = height or cam["height"]
        v = self.shade(q["triangle"], q["position"], q["normal"], mode=mode, frame=frame, on_progress=on_progress, **opts)
        img = np.zeros((h, w), dtype=np.float32)
        if mode == "shadows":
            acc = np.zeros(v.shape[0], dtype=np.float64)
            for l in range(v.shape[1]):  # the engine's order: Σ over lights in f64
                acc += v[:, l].astype(np.float64)
            vals = acc.astype(np.float32)
        else:
            vals = v
        img[q["pixel"][:, 1], q["pixel"][:, 0]] = vals
        return img

    def render_path(self, cameras: Iterable[Dict[str, Any]], mode: str = "shadows", **opts):
        """Render each camera (dicts of eye, target, optional up, fov_y) in turn: yields
        (frame index, image, stats). With ``warm=True`` the trees stay on their workers."""
        for k, cam in enumerate(cameras):
            img = self.render(mode, camera=cam, frame=self.frame + 1, **opts)
            yield k, img, self.stats


def _chunks(rows: Sequence[tuple], n: int) -> List[list]:
    """Split a worker's items (largest first) into at most n calls of similar cost."""
    if not rows:
        return []
    total = float(sum(r[1] for r in rows))
    out, cur, acc = [], [], 0.0
    for r in rows:
        cur.append(r)
        acc += float(r[1])
        if acc >= total / n * (len(out) + 1) and len(out) < n - 1:
            out.append(cur)
            cur = []
    if cur:
        out.append(cur)
    return out


def _merge_stats(results, plan, workers: int, wall: float, plan_seconds: float, frame: int) -> Dict[str, Any]:
    s: Dict[str, Any] = {"method": None, "wall_seconds": wall, "plan_seconds": plan_seconds, "frame": frame}
    for k in _SUMMED:
        s[k] = 0
    for k in _MAXED:
        s[k] = 0
    per_unit, per_worker = [], {}
    for w, chunk, r in results:
        st = r["stats"] or {}
        s["method"] = st.get("method", s["method"])
        s["occluders"] = st.get("occluders", s.get("occluders"))
        s["tracer"] = st.get("tracer", s.get("tracer"))
        for k in _SUMMED:
            s[k] += st.get(k, 0) or 0
        for k in _MAXED:
            s[k] = max(s[k], st.get(k, 0) or 0)
        per_unit.extend(st.get("per_unit", []))
        pw = per_worker.setdefault(w, {"worker": w, "pid": r["pid"], "calls": 0, "units": 0, "points": 0, "seconds": 0.0, "warm": None})
        pw["calls"] += 1
        pw["units"] += len(chunk)
        pw["points"] += int(round(sum(c[2] for c in chunk)))
        pw["seconds"] += r["seconds"]
        if r["warm"] is not None:
            pw["warm"] = r["warm"]
        pw["pid"] = r["pid"]
    per_unit.sort(key=lambda u: (u["unit"], -u["points"]))
    s["units_total"] = int(len(plan["cost"]))
    s["per_unit"] = per_unit
    s["workers"] = [per_worker[k] for k in sorted(per_worker)]
    s["ray_workers"] = workers
    secs = [p["seconds"] for p in s["workers"]] or [0.0]
    s["worker_seconds_max"], s["worker_seconds_sum"] = max(secs), sum(secs)
    return s


# -- the CLI's driver process -------------------------------------------------------------
def _serve(argv: List[str]) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m linespace.distributed serve")
    ap.add_argument("--scene", required=True)
    ap.add_argument("--address", default="auto")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--mode", choices=["shadows", "ao"], default="shadows")
    ap.add_argument("--options", default="{}", help="engine options as JSON")
    ap.add_argument("--warm", action="store_true")
    ap.add_argument("--warm-budget-mb", type=float)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    opts = json.loads(a.options)
    try:
        cl = Cluster(a.scene, address=a.address, workers=a.workers, threads=a.threads, warm=a.warm, warm_budget_mb=a.warm_budget_mb, quiet=a.quiet)
    except Exception as e:  # noqa: BLE001 - reported to the CLI, which exits non-zero
        print(json.dumps({"ok": False, "error": f"could not start the Ray workers: {e}"}), flush=True)
        return 1
    print(json.dumps({"ok": True, "workers": len(cl.workers), "nodes": len({i["node"] for i in cl.info})}), flush=True)
    try:
        for line in sys.stdin:
            if not line.strip():
                continue
            req = json.loads(line)
            try:
                with np.load(req["queries"]) as z:
                    tri, pos, nrm = z["triangle"], z["position"], z["normal"]
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    v = cl.shade(tri, pos, nrm, mode=a.mode, frame=req.get("frame"), **opts)
                for w in caught:
                    print(str(w.message), file=sys.stderr, flush=True)
                tmp = req["out"] + ".part"
                v.astype("<f4").tofile(tmp)
                os.replace(tmp, req["out"])
                print(json.dumps({"ok": True, "stats": cl.stats}), flush=True)
            except Exception as e:  # noqa: BLE001
                print(json.dumps({"ok": False, "error": f"{type(e).__name__}: {e}"}), flush=True)
    except KeyboardInterrupt:
        cl.close()
        return 130
    cl.close()
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] != "serve":
        print("usage: python -m linespace.distributed serve --scene SCENE [--address A] [--workers N] ...\n"
              "(the linespace CLI starts this for --ray; from Python use linespace.distributed.Cluster)", file=sys.stderr)
        return 2
    return _serve(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
