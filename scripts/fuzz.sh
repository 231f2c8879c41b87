#!/usr/bin/env bash
# Fuzz every target of fuzz/ (cargo-fuzz, libFuzzer).
#
#   bash scripts/fuzz.sh smoke [SECONDS]   each target for SECONDS (default 10) on a copy of its
#                                          corpus; fails on any crash (CI runs this)
#   bash scripts/fuzz.sh run TARGET SECONDS  one target, growing fuzz/grown/TARGET (not committed;
#                                          seeded from fuzz/corpus and fuzz/regressions)
#
# Crashes land in fuzz/artifacts/TARGET/; once fixed, copy the input to fuzz/regressions/TARGET/
# (cargo test replays it on stable Rust) and note it in docs/fuzzing.md.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
TARGETS="obj ply gltf toml mitsuba npz shadows ao clusters coplanar"
FLAGS="-rss_limit_mb=2048 -max_len=4096 -timeout=30"

# cargo-fuzz needs nightly flags: nightly if installed (or installable), else the stable
# compiler with RUSTC_BOOTSTRAP=1.
toolchain() {
  if cargo +nightly --version >/dev/null 2>&1; then echo "+nightly"; return; fi
  if command -v rustup >/dev/null 2>&1 && rustup toolchain install nightly --profile minimal >/dev/null 2>&1; then echo "+nightly"; return; fi
  echo "stable"
}
TC=$(toolchain)
if [ "$TC" = "stable" ]; then export RUSTC_BOOTSTRAP=1; TC=""; fi
command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz --locked --quiet
echo "fuzzing with $(cargo $TC --version)${RUSTC_BOOTSTRAP:+ (RUSTC_BOOTSTRAP=1)}"
cargo $TC fuzz build

case "${1:-smoke}" in
  smoke)
    secs="${2:-10}"
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
    for t in $TARGETS; do
      mkdir -p "$work/$t"
      cp fuzz/corpus/"$t"/* "$work/$t/" 2>/dev/null || true
      cp fuzz/regressions/"$t"/* "$work/$t/" 2>/dev/null || true
      echo "== $t ($secs s)"
      before=$( (ls fuzz/artifacts/"$t" 2>/dev/null || true) | wc -l)
      cargo $TC fuzz run "$t" "$work/$t" -- $FLAGS -max_total_time="$secs" 2>&1 | grep -E "^#[0-9]+.*DONE|Done [0-9]+ runs|SUMMARY|panicked|ERROR" || true
      after=$( (ls fuzz/artifacts/"$t" 2>/dev/null || true) | wc -l)
      if [ "$after" -gt "$before" ]; then
        echo "fuzz target $t failed: see fuzz/artifacts/$t/" >&2
        exit 1
      fi
    done
    ;;
  run)
    t="$2"; secs="$3"
    mkdir -p fuzz/grown/"$t"
    cp -n fuzz/corpus/"$t"/* fuzz/regressions/"$t"/* fuzz/grown/"$t"/ 2>/dev/null || true
    cargo $TC fuzz run "$t" fuzz/grown/"$t" -- $FLAGS -max_total_time="$secs" -print_final_stats=1
    ;;
  *)
    echo "usage: $0 smoke [SECONDS] | run TARGET SECONDS" >&2
    exit 2
    ;;
esac
