#!/usr/bin/env bash
# Build the Blender extension (blender/linespace_bake) as an installable zip, with a wheel of the
# linespace package for Blender's Python (3.11 for Blender 4.2 to 5.0) inside: install it from
# Blender's Preferences > Get Extensions > Install from Disk.
#
#   bash scripts/blender_extension.sh [OUT.zip]        (default dist/linespace_bake.zip)
#   WHEEL=path/to/linespace-*.whl bash scripts/blender_extension.sh   (use a wheel built before)
#
# The wheel is built here for this machine's platform and Python; build it on (or for) the
# platform Blender runs on, with the Python version Blender bundles.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-dist/linespace_bake.zip}
wheel=${WHEEL:-}
if [ -z "$wheel" ]; then
  python3 -m pip wheel --quiet --disable-pip-version-check --no-deps -w dist/wheels .
  wheel=$(ls -t dist/wheels/linespace-*.whl | head -1)
fi
python3 - "$wheel" "$out" <<'PY'
import re, sys, zipfile
from pathlib import Path

wheel, out = Path(sys.argv[1]), Path(sys.argv[2])
src = Path("blender/linespace_bake")
tags = wheel.stem.split("-")[-1]
platform = "linux-x64" if "linux" in tags and "x86_64" in tags else \
    "macos-arm64" if "macosx" in tags and "arm64" in tags else \
    "macos-x64" if "macosx" in tags else "windows-x64" if "win_amd64" in tags else None
manifest = (src / "blender_manifest.toml").read_text()
line = f'wheels = ["./wheels/{wheel.name}"]'
if platform:
    line += f'\nplatforms = ["{platform}"]'
manifest = manifest.replace("wheels = []", line)
out.parent.mkdir(parents=True, exist_ok=True)
tmp = out.with_suffix(".zip.tmp")
with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    for f in sorted(src.glob("*.py")):
        z.write(f, f.name)
    z.writestr("blender_manifest.toml", manifest)
    z.write(wheel, f"wheels/{wheel.name}")
tmp.replace(out)
print(f"{out}: the add-on with {wheel.name}")
PY
