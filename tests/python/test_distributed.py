"""Ray scale-out (linespace.distributed and the CLI's --ray): renders, point queries and
camera paths on a local Ray instance and on a two-node cluster started on the loopback address
are bit-identical to the single-process results; a worker killed mid-render is restarted and
the result is unchanged; warm trees are reused across frames and agree with cold renders."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import linespace

ray = pytest.importorskip("ray")
from linespace import distributed  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CORNELL = ROOT / "scenes" / "cornell" / "cornell.toml"
sys.path.insert(0, str(ROOT / "tests" / "reference"))
from conftest import default_sigint, process_stacks, runner  # noqa: E402

# Three nearby views of the Cornell box (a short dolly).
PATH = [
    {"eye": [0.0, 1.25, 3.9], "target": [0.0, 0.9, 0.0]},
    {"eye": [0.06, 1.24, 3.88], "target": [0.0, 0.9, 0.0]},
    {"eye": [0.12, 1.23, 3.86], "target": [0.01, 0.9, 0.0]},
]


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.view(np.uint32), b.view(np.uint32))


def check_cluster(cl, scene):
    """The image, point queries (shadows, AO; exact and stochastic) and a 3-frame warm path."""
    img = cl.render("shadows", width=64, height=64)
    assert same_bits(img, scene.render("shadows", width=64, height=64))
    q = scene.camera_queries(width=48, height=40)
    t, p, n = q["triangle"], q["position"], q["normal"]
    assert same_bits(cl.shade(t, p, n), scene.irradiance(t, p, n))
    assert same_bits(cl.shade(t, p, n, mode="ao", delta=0.4, falloff=True), scene.ambient_occlusion(t, p, n, delta=0.4, falloff=True))
    st = {"method": "stochastic", "samples": 16, "seed": 3}
    assert same_bits(cl.shade(t, p, n, **st), scene.irradiance(t, p, n, **st))
    assert same_bits(cl.shade(t, p, n, mode="ao", **st), scene.ambient_occlusion(t, p, n, **st))
    assert cl.stats["units_run"] == cl.stats["units_total"]
    # A camera path with warm trees: the same bits as the single-process warm path.
    local = linespace.Scene.load(CORNELL)
    frames = [local.render("shadows", width=64, height=64, camera=c, warm=True) for c in PATH]
    cl.frame = 0
    got = [img for _, img, _ in cl.render_path(PATH, "shadows", width=64, height=64)]
    for a, b in zip(got, frames):
        assert same_bits(a, b)
    assert sum(w["warm"]["reused"] for w in cl.stats["workers"] if w["warm"]) > 0


@pytest.fixture
def scene():
    return linespace.Scene.load(CORNELL)


@pytest.fixture(scope="module")
def local_ray():
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_local_instance_bit_identical(local_ray, scene):
    with distributed.Cluster(CORNELL, workers=2, warm=True) as cl:
        assert len(cl.workers) == 2
        check_cluster(cl, scene)
    # One worker: the same.
    with distributed.Cluster(CORNELL, workers=1) as cl:
        assert same_bits(cl.render("ao", width=40, height=40), scene.render("ao", width=40, height=40))


def test_partition_balances_cost(local_ray, scene):
    q = scene.camera_queries(width=64, height=64)
    plan = scene.plan(q["triangle"], q["position"], q["normal"])
    with distributed.Cluster(CORNELL, workers=2) as cl:
        parts = cl._assign(plan, sticky=False)
        items = [r[0] for p in parts for r in p]
        whole = [i for i in items if isinstance(i, int)]
        split = {i[0] for i in items if not isinstance(i, int)}
        assert sorted(whole + sorted(split)) == list(range(len(plan["cost"])))
        loads = [sum(r[1] for r in p) for p in parts]
        assert max(loads) <= 0.5 * sum(loads) + max(r[1] for p in parts for r in p)  # greedy bound


def test_split_units_assemble_bit_for_bit(local_ray, monkeypatch):
    """Large units cut into parts (their tiles) on different calls give the whole call's bits;
    tiling forced down to a few occluders per tile so that Cornell's receivers have many."""
    monkeypatch.setenv("LINESPACE_TILE_MAX_OCCLUDERS", "2")
    monkeypatch.setenv("LINESPACE_TILE_MIN_POINTS", "2")
    scene = linespace.Scene.load(CORNELL)
    q = scene.camera_queries(width=48, height=48)
    t, p, n = q["triangle"], q["position"], q["normal"]
    for mode, kw in (("shadows", {}), ("ao", {"delta": 0.5})):
        whole = (scene.irradiance(t, p, n) if mode == "shadows" else scene.ambient_occlusion(t, p, n, **kw)).reshape(-1)
        plan = scene.plan(t, p, n, mode=mode, **kw)
        assert plan["splittable"].any()
        out = np.full(whole.shape, np.nan, dtype=np.float32)
        units = np.flatnonzero(~plan["splittable"])
        e, v = scene.shade_part(t, p, n, mode=mode, units=units, **kw)
        out[e] = v
        for j in range(3):
            pieces = [(u, j, 3) for u in np.flatnonzero(plan["splittable"])]
            e, v = scene.shade_part(t, p, n, mode=mode, pieces=pieces, **kw)
            assert np.isnan(out[e]).all(), "an entry shaded by two parts"
            out[e] = v
        assert same_bits(out, whole), mode
    # Through the cluster too (the workers get the same tiling).
    env = {"env_vars": {"LINESPACE_TILE_MAX_OCCLUDERS": "2", "LINESPACE_TILE_MIN_POINTS": "2"}}
    with distributed.Cluster(CORNELL, workers=2, runtime_env=env) as cl:
        got = cl.shade(t, p, n)
        assert same_bits(got, scene.irradiance(t, p, n))
        assert any(isinstance(r[0], tuple) for w in cl._assign(scene.plan(t, p, n), False) for r in w)


def test_killed_worker_is_restarted_and_result_unchanged(local_ray, scene):
    # A render long enough (stochastic, 1024 rays per pixel) that the worker dies mid-way.
    opts = {"method": "stochastic", "samples": 1024, "seed": 1}
    want = scene.render("shadows", width=96, height=96, **opts)
    with distributed.Cluster(CORNELL, workers=2) as cl:
        victim = cl.pids[0]
        killed = []

        def kill_once(done, total):
            if not killed:
                os.kill(victim, signal.SIGKILL)
                killed.append(done)

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            got = cl.render("shadows", width=96, height=96, on_progress=kill_once, **opts)
        assert killed
        assert same_bits(got, want)
        assert cl.pids[0] != victim and cl.restarts >= 1
        assert any("restarted" in str(w.message) for w in caught)


def test_warm_frames_reuse_trees_and_agree_with_cold(scene):
    cold = [linespace.Scene.load(CORNELL).render("shadows", width=64, height=64, camera=c) for c in PATH]
    warm = [scene.render("shadows", width=64, height=64, camera=c, warm=True) for c in PATH]
    ws = scene.warm_stats
    assert ws["reused"] > 0 and ws["built"] > 0 and ws["frame"] == 3
    assert scene.stats["trees_warm"] > 0
    for w, c in zip(warm, cold):
        assert np.abs(w - c).max() <= 1e-5 * c.max()
    # Explicit frames, eviction by age, and a reset.
    scene.warm_trees(keep_frames=0)
    scene.render("shadows", width=32, height=32, warm=True, frame=1)
    scene.render("shadows", width=32, height=32, camera=PATH[1], warm=True, frame=5)
    assert scene.warm_stats["evicted_age"] > 0
    with pytest.raises(ValueError, match="warm"):
        scene.render("ao", width=8, height=8, warm=True)
    with pytest.raises(ValueError, match="frame"):
        scene.render("shadows", width=8, height=8, frame=2)


def test_plan_and_units(scene):
    q = scene.camera_queries(width=40, height=40)
    t, p, n = q["triangle"], q["position"], q["normal"]
    plan = scene.plan(t, p, n)
    assert plan["unit_of"].shape == (len(t) * len(scene.lights),)
    assert plan["points"].sum() == len(t) * len(scene.lights)
    whole = scene.irradiance(t, p, n)
    half = np.arange(0, len(plan["cost"]), 2)
    part = scene.irradiance(t, p, n, units=half)
    mine = np.isin(plan["unit_of"], half).reshape(whole.shape)
    assert same_bits(part[mine], whole[mine]) and not part[~mine].any()
    assert scene.stats["units_run"] == len(half)
    with pytest.raises(ValueError, match="units"):
        scene.irradiance(t, p, n, units=[-1])


@pytest.fixture(scope="module")
def two_nodes():
    """A head and a second node on the loopback address, one CPU each."""
    if ray.is_initialized():
        ray.shutdown()
    exe = shutil.which("ray") or str(Path(sys.executable).with_name("ray"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    common = ["--num-cpus=1", "--node-ip-address=127.0.0.1", "--disable-usage-stats"]
    subprocess.run([exe, "start", "--head", f"--port={port}", "--include-dashboard=false", *common], check=True, env=env, capture_output=True)
    try:
        subprocess.run([exe, "start", f"--address=127.0.0.1:{port}", *common], check=True, env=env, capture_output=True)
        address = f"127.0.0.1:{port}"
        for _ in range(60):  # wait for both nodes
            distributed.connect(address)
            if len([n for n in ray.nodes() if n["Alive"]]) >= 2:
                break
            ray.shutdown()
            time.sleep(1)
        yield address
    finally:
        if ray.is_initialized():
            ray.shutdown()
        subprocess.run([exe, "stop", "--force"], env=env, capture_output=True)


def test_two_node_cluster_bit_identical(two_nodes, scene):
    distributed.connect(two_nodes)
    assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    with distributed.Cluster(CORNELL, address=two_nodes, workers=2, warm=True) as cl:
        assert len({i["node"] for i in cl.info}) == 2, "the workers should be spread over both nodes"
        check_cluster(cl, scene)


def test_cli_ray_matches_local(tmp_path, two_nodes):
    run = runner()
    base = ["--width", "48", "--height", "48", "--quiet"]
    run("render", str(CORNELL), "--out", str(tmp_path / "a.exr"), "--raw", str(tmp_path / "a.npy"), *base)
    run("render", str(CORNELL), "--out", str(tmp_path / "b.exr"), "--raw", str(tmp_path / "b.npy"), "--ray", two_nodes, "--stats", str(tmp_path / "b.json"), *base)
    assert same_bits(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"))
    st = json.loads((tmp_path / "b.json").read_text())
    assert st["ray_workers"] == 2 and len(st["per_unit"]) == st["units_total"]
    # Point queries, ambient occlusion, and the engine options the driver forwards.
    run("queries", str(CORNELL), "--out", str(tmp_path / "q.npz"), "--width", "32", "--height", "32")
    for extra in ([], ["--mode", "ao", "--delta", "0.3"], ["--direct-points", "0", "--no-cull-closed"]):
        run("shade", str(CORNELL), "--queries", str(tmp_path / "q.npz"), "--out", str(tmp_path / "s1.npy"), "--stats", str(tmp_path / "s1.json"), *extra)
        run("shade", str(CORNELL), "--queries", str(tmp_path / "q.npz"), "--out", str(tmp_path / "s2.npy"), "--ray", two_nodes, "--stats", str(tmp_path / "s2.json"), *extra)
        assert same_bits(np.load(tmp_path / "s1.npy"), np.load(tmp_path / "s2.npy"))
        # The same trees: the options reached the workers (tiles answered without a tree
        # grow none).
        s1, s2 = (json.loads((tmp_path / f).read_text()) for f in ("s1.json", "s2.json"))
        assert s1["trees"] == s2["trees"], (extra, s1["trees"], s2["trees"])
    # A 3-frame camera path, warm, here and on the cluster.
    cams = tmp_path / "path.toml"
    cams.write_text("".join(f"[[camera_path]]\neye = {c['eye']}\ntarget = {c['target']}\n" for c in PATH))
    for d, extra in (("p1", []), ("p2", ["--ray", two_nodes])):
        run("path", str(CORNELL), "--cameras", str(cams), "--out-dir", str(tmp_path / d), "--raw", "--stats", str(tmp_path / f"{d}.json"), *base, *extra)
    for k in range(3):
        assert same_bits(np.load(tmp_path / "p1" / f"frame_{k:04d}.npy"), np.load(tmp_path / "p2" / f"frame_{k:04d}.npy"))
        assert (tmp_path / "p1" / f"frame_{k:04d}.exr").exists()
    frames = json.loads((tmp_path / "p1.json").read_text())["frames"]
    assert frames[0]["trees_warm"] == 0 and frames[1]["trees_warm"] > 0


def test_cli_ray_interrupt_writes_nothing(tmp_path):
    exe = os.environ.get("LINESPACE_BIN", str(ROOT / "target" / "release" / "linespace"))
    out = tmp_path / "x.exr"
    p = subprocess.Popen(
        [exe, "render", str(CORNELL), "--out", str(out), "--width", "256", "--height", "256", "--method", "stochastic", "--samples", "65536", "--ray", "local", "--ray-workers", "2"],
        stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=default_sigint,
    )
    line = ""
    deadline = time.time() + 120
    while "Ray:" not in line and time.time() < deadline:
        line = p.stderr.readline()
        if not line and p.poll() is not None:
            break
    assert "Ray:" in line, line
    # Keep draining stderr: a child that fills the pipe (Ray's warnings on a slow machine)
    # blocks on write and never exits.
    rest = []
    drain = threading.Thread(target=lambda: rest.extend(p.stderr), daemon=True)
    drain.start()
    time.sleep(1.0)
    os.killpg(p.pid, signal.SIGINT)
    try:
        p.wait(timeout=60)
    except subprocess.TimeoutExpired:
        report = process_stacks(p.pid)
        os.killpg(p.pid, signal.SIGKILL)
        raise AssertionError(f"the CLI had not exited 60 s after Ctrl-C\n{''.join(rest)[-4000:]}\n{report}")
    assert p.returncode != 0
    assert not out.exists()


def test_cli_ray_errors(tmp_path):
    run = runner()
    r = run("render", str(CORNELL), "--out", str(tmp_path / "x.exr"), "--ray-workers", "2", check=False)
    assert r.returncode != 0 and "--ray-workers needs --ray" in r.stderr
    r = run("path", str(CORNELL), "--out-dir", str(tmp_path / "p"), check=False)
    assert r.returncode != 0 and "no camera path" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[[camera_path]]\neye = [0, 0, 0]\ntarget = [0, 0, 0]\n")
    r = run("path", str(CORNELL), "--cameras", str(bad), "--out-dir", str(tmp_path / "p"), check=False)
    assert r.returncode != 0 and "frame 0" in r.stderr and "bad.toml" in r.stderr
