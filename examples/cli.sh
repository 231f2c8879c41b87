#!/usr/bin/env bash
# The same pictures from the command line (run from the repository root).
set -euo pipefail
cargo build --release -p linespace-cli
ls=target/release/linespace
mkdir -p out/examples
# Exact soft shadows of the Cornell box (EXR + PNG preview), with statistics.
$ls render scenes/cornell/cornell.toml --out out/examples/cornell.exr --png out/examples/cornell.png --stats out/examples/cornell.json
# The same scene given as Mitsuba 3 XML (linespace warns about what it skips).
$ls render scenes/cornell/cornell.xml --out out/examples/cornell_xml.exr --png out/examples/cornell_xml.png
# Exact ambient occlusion of Sibenik (1 − AO), δ = 0.5, at 480 × 270.
$ls render scenes/bench/sibenik.toml --mode ao --delta 0.5 --width 480 --height 270 \
    --out out/examples/sibenik_ao.exr --png out/examples/sibenik_ao.png
# Irradiance at chosen points: make queries from the camera (every 97th hit), shade them.
$ls queries scenes/cornell/cornell.toml --out out/examples/q.npz --stride 97
$ls shade scenes/cornell/cornell.toml --queries out/examples/q.npz --out out/examples/e.npy
python3 -c "import numpy as np; e = np.load('out/examples/e.npy'); print('irradiance at', len(e), 'points: min', e.min(), 'max', e.max())"
