import os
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

    def run(*args, check=True):
        p = subprocess.run([str(b), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"linespace {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")
        return p

    return run


def write_queries(path: Path, tri, pos, nrm):
    np.savez(path, triangle=np.asarray(tri, dtype=np.int64), position=np.asarray(pos, dtype=np.float64), normal=np.asarray(nrm, dtype=np.float64))
