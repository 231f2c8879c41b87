"""Bake benchmark: per-vertex ambient occlusion on the Stanford bunny, armadillo and dragon —
linespace exact against libigl's and MeshLab's samplers at several ray counts — and one
lightmap. One run, all on the same machine, one after the other; writes
docs/results/bake/results.json (and prints a table).

Conventions differ by design (docs/results/bake.md): linespace bakes the cosine-weighted
occlusion within delta (here the default), libigl the uniform fraction with no distance limit,
MeshLab (Embree) the cosine-weighted accessibility at face centroids averaged to vertices, with
no distance limit. So each sampler's error is measured against linespace's exact value *in that
sampler's own convention* on a sample of points (exact, unlimited distance: 10 x the extent),
and the bake times are for the whole mesh.

    python bench/bake.py [--meshes bunny,armadillo,dragon] [--rays 64,256,1024] [--delta-rel 0.005]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import linespace

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT.parent / "shared" / "scenes"
MESHES = {
    "bunny": SCENES / "stanford-bunny" / "bun_zipper.obj.gz",
    "armadillo": SCENES / "stanford-armadillo" / "armadillo.obj.gz",
    "dragon": SCENES / "stanford-dragon" / "dragon_vrip.obj.gz",
}


def face_average(per_face, F, nv):
    acc, cnt = np.zeros(nv), np.zeros(nv)
    for k in range(3):
        np.add.at(acc, F[:, k], per_face)
        np.add.at(cnt, F[:, k], 1)
    return acc / np.maximum(cnt, 1)


def run_mesh(name, rays, delta_rel, sample, threads, libigl_max_rays=None, skip_exact_bake=False):
    raw = linespace.Scene.load(MESHES[name])
    V0 = raw.vertices
    ext = float(np.ptp(V0, axis=0).max())
    V = (V0 - V0.mean(axis=0)) / ext  # unit size (libigl misses hits on small meshes)
    F = raw.faces
    sc = linespace.Scene.from_arrays(V, F)
    row = {"mesh": name, "vertices": len(V), "triangles": len(F)}
    # linespace exact, whole mesh, per vertex, default convention (cosine, within delta).
    if not skip_exact_bake:
        t = time.perf_counter()
        baked = sc.bake("ao", per="vertex", delta=delta_rel, threads=threads)
        row["linespace_seconds"] = time.perf_counter() - t
        row["linespace_delta_rel"] = delta_rel
        row["linespace_mean_ao"] = float(baked.mean())
        print(f"{name}: linespace per vertex {row['linespace_seconds']:.1f} s", flush=True)
    rng = np.random.default_rng(7)
    # Sample faces (libigl at centroids) and vertices (MeshLab).
    fs = rng.choice(len(F), sample, replace=False)
    a, b, c = (V[F[fs][:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    cen = (a + b + c) / 3
    t = time.perf_counter()
    exact_uniform = sc.ambient_occlusion(fs, cen, n, delta=10.0, weighting="uniform", threads=threads).astype(np.float64)
    row["linespace_unlimited_seconds_per_point"] = (time.perf_counter() - t) / sample
    print(f"{name}: exact unlimited {row['linespace_unlimited_seconds_per_point']:.2f} s per point", flush=True)
    vs = rng.choice(len(V), sample, replace=False)
    around = np.flatnonzero(np.isin(F, vs).any(axis=1))
    t = time.perf_counter()
    fa = sc.bake("ao", per="face", complement=True, delta=10.0, triangles=around, threads=threads)
    exact_meshlab = face_average(fa[around], F[around], len(V))[vs]
    row["linespace_unlimited_face_seconds"] = time.perf_counter() - t
    row["libigl"], row["meshlab"] = [], []
    try:
        import igl

        fn = igl.per_vertex_normals(V, F.astype(np.int64))
        for r in rays:
            if libigl_max_rays and r > libigl_max_rays:
                continue
            t = time.perf_counter()
            igl.ambient_occlusion(V, F.astype(np.int64), V + fn * 1e-6, fn, r)
            secs = time.perf_counter() - t
            got = igl.ambient_occlusion(V, F.astype(np.int64), cen + n * 1e-6, n, r)
            err = got - exact_uniform
            row["libigl"].append({"rays": r, "seconds": secs, "rms_error": float(np.sqrt(np.mean(err**2))), "max_error": float(np.abs(err).max())})
    except ImportError:
        pass
    try:
        import pymeshlab as ml

        for r in rays:
            ms = ml.MeshSet()
            ms.add_mesh(ml.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
            t = time.perf_counter()
            ms.compute_scalar_ambient_occlusion(rays=r)
            secs = time.perf_counter() - t
            q = ms.current_mesh().vertex_scalar_array() / (r / 4)
            err = q[vs] - exact_meshlab
            row["meshlab"].append({"rays": r, "seconds": secs, "rms_error": float(np.sqrt(np.mean(err**2))), "max_error": float(np.abs(err).max())})
    except ImportError:
        pass
    return row


def run_lightmap(binary, scene, resolution, delta, samples, workdir):
    """A lightmap of a Sponza-size scene: UVs generated once (xatlas, timed), then the same
    texels baked exactly and with `samples` cosine-weighted rays of length delta (linespace's
    own sampler, same BVH and queries), one after the other."""
    import subprocess

    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    row = {"scene": str(Path(scene).relative_to(ROOT)) if Path(scene).is_relative_to(ROOT) else Path(scene).name, "resolution": resolution, "delta": delta}
    t = time.perf_counter()
    subprocess.run([binary, "bake", scene, "--mode", "ao", "--delta", str(delta), "--per", "texel", "--resolution", str(resolution),
                    "--uv", "generate", "--out", work / "gen.exr", "--mesh-out", work / "uv.obj", "--quiet"], check=True)
    row["generate_and_bake_seconds"] = time.perf_counter() - t
    for method in ("exact", "stochastic"):
        extra = ["--samples", str(samples)] if method == "stochastic" else []
        t = time.perf_counter()
        subprocess.run([binary, "bake", work / "uv.obj", "--mode", "ao", "--delta", str(delta), "--per", "texel", "--resolution", str(resolution),
                        "--uv", "mesh", "--method", method, *extra, "--out", work / f"{method}.exr", "--raw", work / f"{method}.npy",
                        "--stats", work / f"{method}.json", "--quiet"], check=True)
        st = json.loads((work / f"{method}.json").read_text())
        row[method] = {"seconds": time.perf_counter() - t, "engine_wall_seconds": st["wall_seconds"], "queries": st["queries"], "lightmap": st["lightmap"]}
    a, b = np.load(work / "exact.npy"), np.load(work / "stochastic.npy")
    baked = a != 0
    row["stochastic_samples"] = samples
    row["stochastic_rms_difference"] = float(np.sqrt(np.mean((a - b)[baked] ** 2)))
    row["stochastic_max_difference"] = float(np.abs(a - b).max())
    return row


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default="bunny,armadillo,dragon")
    p.add_argument("--rays", default="64,256,1024")
    p.add_argument("--delta-rel", type=float, default=0.005)
    p.add_argument("--sample", type=int, default=32)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--skip-exact-bake", action="store_true", help="only the samplers and their errors (the dragon's exact per-vertex bake runs past 30 minutes)")
    p.add_argument("--libigl-max-rays", type=int, default=None, help="skip libigl's larger ray counts (its 1024-ray run on the dragon takes over 10 minutes)")
    p.add_argument("--out", default=str(ROOT / "docs" / "results" / "bake" / "results.json"))
    p.add_argument("--lightmap", action="store_true", help="also the Sponza lightmap (1024^2, AO delta 0.25)")
    p.add_argument("--lightmap-only", action="store_true")
    p.add_argument("--binary", default=str(ROOT / "target" / "release" / "linespace"))
    a = p.parse_args()
    rays = [int(r) for r in a.rays.split(",")]
    out = Path(a.out)
    if a.lightmap or a.lightmap_only:
        row = run_lightmap(a.binary, str(ROOT / "scenes" / "bench" / "sponza.toml"), 1024, 0.25, 1024, ROOT / "out" / "bake-lightmap")
        print(json.dumps(row))
        old = json.loads(out.read_text()) if out.exists() else {}
        old["lightmap"] = row
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(old, indent=1))
        if a.lightmap_only:
            return
    old = json.loads(out.read_text()) if out.exists() else {}
    rows = [r for r in old.get("per_vertex", []) if r["mesh"] not in a.meshes.split(",")]
    for m in a.meshes.split(","):
        r = run_mesh(m, rays, a.delta_rel, a.sample, a.threads, a.libigl_max_rays, a.skip_exact_bake)
        rows.append(r)
        print(json.dumps(r))
    out.parent.mkdir(parents=True, exist_ok=True)
    old["per_vertex"] = rows
    out.write_text(json.dumps(old, indent=1))


if __name__ == "__main__":
    main()
