#!/usr/bin/env bash
# The whole test suite: Rust unit and integration tests, then the Python tests that check the
# binary against the independent exact reference and Monte Carlo. Installs what they need.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
# Optional system libraries, best effort (LINESPACE_SYSTEM_PACKAGES=0 skips this): Embree 3 for
# the stochastic baseline's tracer, libLLVM >= 16 for Mitsuba's vectorised variant. Installed
# with apt-get when this runs as root (or with password-less sudo) on Debian/Ubuntu; otherwise
# the tests run without them and say what they use instead.
bash scripts/system-packages.sh || true
python3 -m pip install --quiet --disable-pip-version-check -r tests/requirements.txt
cargo build --release --locked -p linespace-cli
cargo test --release --locked --workspace
# Without Embree 3 the stochastic baseline falls back to the BVH (and its test is not built).
[ -e /usr/lib/x86_64-linux-gnu/libembree3.so ] || echo "note: Embree 3 not installed; the stochastic baseline uses the BVH"
# The Python package (maturin builds it from crates/python), checked against the CLI.
python3 -m pip install --quiet --disable-pip-version-check .
LINESPACE_BIN="$PWD/target/release/linespace" python3 -m pytest -q tests/reference tests/python
# The experiments harness, small (`--quick`): every experiment and the Mitsuba peer end to end.
python3 bench/harness.py bench/suite.toml --quick --report out/bench-quick --binary target/release/linespace
