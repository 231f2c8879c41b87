#!/usr/bin/env bash
# Shadow-ray throughput: the stochastic baseline's BVH (obvhs CWBVH) against Embree 3 on the
# same rays, single-threaded. Usage: bash bench/ray_throughput.sh SCENE.toml [STRIDE] [SAMPLES]
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-scenes/bench/sibenik.toml}; stride=${2:-16}; samples=${3:-64}
if [ ! -f /usr/include/embree3/rtcore.h ]; then
  apt-get update -qq && apt-get install -y -qq libembree-dev >/dev/null
fi
cargo build --release -q -p linespace-bench --bin ray_throughput
dir=$(mktemp -d)
gcc -O2 -o "$dir/shadow_rays" bench/embree/shadow_rays.c -lembree3
./target/release/ray_throughput "$scene" --stride "$stride" --samples "$samples" --dump "$dir"
"$dir/shadow_rays" "$dir"
rm -rf "$dir"
