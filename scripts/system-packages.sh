#!/usr/bin/env bash
# Optional system libraries for the tests and benchmarks, installed best effort with apt-get:
#   libembree-dev  Embree 3: the stochastic baseline traces its shadow rays with it (else obvhs)
#   libllvm19      libLLVM >= 16: Mitsuba's vectorised llvm_ad_mono variant (else scalar_rgb,
#                  slower; linespace.mitsuba.set_variant never picks LLVM with an older libLLVM)
# Never fails: prints what it installed, what was already there, and what it skipped and why.
# LINESPACE_SYSTEM_PACKAGES=0 skips it.
set -uo pipefail
if [ "${LINESPACE_SYSTEM_PACKAGES:-1}" = "0" ]; then
  echo "system packages: skipped (LINESPACE_SYSTEM_PACKAGES=0)"
  exit 0
fi
# Whether any of the paths (globs expanded) exists: `ls a b c` fails when one of them is missing.
any_exists() { local f; for f in "$@"; do [ -e "$f" ] && return 0; done; return 1; }
have_embree() { any_exists /usr/lib/*/libembree3.so /usr/lib/libembree3.so /usr/local/lib/libembree3.so; }
have_llvm16() { any_exists /usr/lib/*/libLLVM-1[6-9]*.so* /usr/lib/*/libLLVM-2[0-9]*.so* /usr/lib/*/libLLVM.so.1[6-9]* /usr/lib/*/libLLVM.so.2[0-9]* /usr/lib/llvm-1[6-9]/lib/libLLVM*.so* /usr/lib/llvm-2[0-9]/lib/libLLVM*.so*; }
want=()
have_embree && echo "system packages: Embree 3 found" || want+=(libembree-dev)
have_llvm16 && echo "system packages: libLLVM >= 16 found" || want+=(libllvm19)
[ ${#want[@]} -eq 0 ] && exit 0
SUDO=""
if [ "$(id -u)" != "0" ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
    echo "system packages: not installing ${want[*]} (not root, no password-less sudo); the tests use the fallbacks"
    exit 0
  fi
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "system packages: not installing ${want[*]} (no apt-get); the tests use the fallbacks"
  exit 0
fi
echo "system packages: installing ${want[*]} with apt-get"
if ! { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${want[@]}" >/dev/null; }; then
  # One at a time, so that one missing package does not keep the other out.
  for p in "${want[@]}"; do
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$p" >/dev/null 2>&1 \
      && echo "system packages: installed $p" || echo "system packages: could not install $p; the tests use its fallback"
  done
fi
have_embree || echo "note: Embree 3 not available; the stochastic baseline uses the BVH"
have_llvm16 || echo "note: no libLLVM >= 16; Mitsuba runs its scalar_rgb variant"
exit 0
