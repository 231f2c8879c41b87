import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# The independent reference (exact_reference.py) lives beside the CLI's tests.
sys.path.insert(0, str(ROOT / "tests" / "reference"))


def binary() -> Path:
    env = os.environ.get("LINESPACE_BIN")
    return Path(env) if env else ROOT / "target" / "release" / "linespace"


@pytest.fixture(scope="session")
def cli():
    b = binary()
    if not b.exists():
        subprocess.run(["cargo", "build", "--release", "-p", "linespace-cli"], cwd=ROOT, check=True)

    def run(*args, check=True):
        p = subprocess.run([str(b), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"linespace {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")
        return p

    return run
