#!/usr/bin/env bash
# The whole test suite: Rust unit and integration tests, then the Python tests that check the
# binary against the independent exact reference and Monte Carlo. Installs what they need.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -r tests/requirements.txt
cargo build --release --locked -p linespace-cli
cargo test --release --locked --workspace
# The optional Embree backend of the stochastic baseline, where Embree 3 is installed.
if [ -f /usr/include/embree3/rtcore.h ]; then
  cargo test --release --locked -p linespace-render --features embree
else
  echo "Embree 3 not installed (apt-get install libembree-dev): skipping the embree feature tests"
fi
LINESPACE_BIN="$PWD/target/release/linespace" python3 -m pytest -q tests/reference
