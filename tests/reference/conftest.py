import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).parent))


def binary() -> Path:
    env = os.environ.get("LINESPACE_BIN")
    if env:
        return Path(env)
    return ROOT / "target" / "release" / "linespace"


@pytest.fixture(scope="session")
def linespace():
    return runner()


def runner():
    """A function running the CLI with arguments (built first if missing); it raises with the
    CLI's stderr on failure unless check=False."""
    b = binary()
    if not b.exists():
        subprocess.run(["cargo", "build", "--release", "-p", "linespace-cli"], cwd=ROOT, check=True)

    def run(*args, check=True, env=None):
        """`env`: variables added to the CLI's environment (the test process's own is left as
        it is)."""
        full = None if env is None else {**os.environ, **env}
        p = subprocess.run([str(b), *map(str, args)], capture_output=True, text=True, env=full)
        if check and p.returncode != 0:
            raise AssertionError(f"linespace {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")
        return p

    return run


def default_sigint() -> None:
    """`preexec_fn` for a child that a test interrupts as Ctrl-C in a terminal would: SIGINT
    back to its default action. A test run started as a background job (`cmd &` in a
    non-interactive shell, `nohup`) has SIGINT ignored, and children inherit that: Python then
    installs no KeyboardInterrupt handler and the child never sees the signal."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def process_stacks(pid: int) -> str:
    """What a process that will not exit is doing: each thread's name, state and kernel wait
    channel (from /proc), and its native stacks when gdb is installed. For the failure message
    of tests that wait for a process to stop (so a hang on a loaded machine can be diagnosed)."""
    lines = []
    tasks = Path(f"/proc/{pid}/task")
    for t in sorted(tasks.iterdir(), key=lambda t: int(t.name)) if tasks.exists() else []:
        try:
            comm = (t / "comm").read_text().strip()
            state = (t / "stat").read_text().rsplit(")", 1)[1].split()[0]
            wchan = (t / "wchan").read_text().strip()
        except OSError:
            continue
        lines.append(f"thread {t.name} {comm}: state {state}, waiting in {wchan or '-'}")
    gdb = shutil.which("gdb")
    if gdb:
        try:
            r = subprocess.run([gdb, "-p", str(pid), "-batch", "-ex", "thread apply all bt 30"],
                               capture_output=True, text=True, timeout=60)
            lines.append(r.stdout[-20000:])
        except (subprocess.TimeoutExpired, OSError) as e:
            lines.append(f"gdb: {e}")
    return "\n".join(lines)


def wait_or_report(p: subprocess.Popen, timeout: float, pids=()):
    """p.communicate(timeout): the process's (stdout, stderr); when it has not exited in time,
    an AssertionError naming what it (and `pids`, e.g. its workers) was doing, after a kill."""
    try:
        return p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        report = "\n".join(process_stacks(q) for q in (p.pid, *pids))
        p.kill()
        out, err = p.communicate()
        raise AssertionError(f"process {p.pid} had not exited {timeout} s after the signal\n"
                             f"stderr tail: {(err or '')[-4000:]}\n{report}")


def write_queries(path: Path, tri, pos, nrm):
    np.savez(path, triangle=np.asarray(tri, dtype=np.int64), position=np.asarray(pos, dtype=np.float64), normal=np.asarray(nrm, dtype=np.float64))
