"""Lightmap UVs for meshes that have none, from xatlas (the atlas generator of many game
engines and of Blender's add-on ecosystem), packed for one square lightmap.

``unwrap(vertices, faces, resolution, padding)`` returns per-corner UVs, shape (F, 3, 2), in
linespace's convention (origin at the image's top-left, ``v`` down; OBJ's ``vt`` is ``1 - v``),
with every chart inside the unit square, at least ``padding`` texels apart at ``resolution``.
``python -m linespace.atlas --input IN.npz --output OUT.npz`` does the same for ``linespace
bake --per texel --uv generate`` (``vertices`` (V, 3) and ``faces`` (F, 3) in, ``uv`` out).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np


def unwrap(vertices, faces, resolution: int = 1024, padding: int = 4):
    """Per-corner lightmap UVs (F, 3, 2) float32 for a square ``resolution``² lightmap."""
    try:
        import xatlas
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("UV generation needs the xatlas package (pip install xatlas)") from e
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.uint32)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"vertices must be (V, 3) and faces (F, 3), got {v.shape} and {f.shape}")
    if resolution < 8 or padding < 0:
        raise ValueError(f"resolution must be at least 8 and padding non-negative, got {resolution}, {padding}")
    # One pass at the resolution asked; xatlas' estimate of the texel density tends to give a
    # smaller atlas, which is scaled up to the square (the padding only grows). An atlas larger
    # than the resolution (or split into several) is packed again at a lower density.
    tpu = 0.0
    for _ in range(4):
        atlas = xatlas.Atlas()
        atlas.add_mesh(v, f)
        pack = xatlas.PackOptions()
        pack.padding = int(padding)
        pack.bilinear = True
        pack.resolution = 0 if tpu > 0 else int(resolution)
        pack.texels_per_unit = float(tpu)
        atlas.generate(xatlas.ChartOptions(), pack)
        side = max(atlas.width, atlas.height)
        if atlas.atlas_count <= 1 and side <= resolution:
            break
        tpu = atlas.texels_per_unit * 0.95 * min(1.0, resolution / max(side, 1))
    side = max(atlas.width, atlas.height)
    if side > resolution * 1.05:
        import warnings

        warnings.warn(
            f"xatlas needs {side}x{side} texels for its {atlas.chart_count} charts with padding {padding}: "
            f"in {resolution}x{resolution} they are scaled down (small charts fall between texel centres; "
            "use a larger resolution or a smaller padding)",
            stacklevel=2,
        )
    vmapping, indices, uvs = atlas[0]
    # xatlas normalises by the atlas' width and height: back to texels, then over the square.
    px = uvs.astype(np.float64) * np.array([atlas.width, atlas.height])
    sq = px / max(atlas.width, atlas.height, 1)
    out = np.full((f.shape[0], 3, 2), np.nan, dtype=np.float32)
    out[:] = sq[indices.reshape(-1, 3)].astype(np.float32)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m linespace.atlas", description=__doc__.splitlines()[0])
    p.add_argument("--input", required=True)
    p.add_argument("--output", required=True)
    p.add_argument("--resolution", type=int, default=1024)
    p.add_argument("--padding", type=int, default=4)
    a = p.parse_args(argv)
    try:
        with np.load(a.input) as z:
            uv = unwrap(z["vertices"], z["faces"], a.resolution, a.padding)
    except (ImportError, ValueError, KeyError, OSError) as e:
        print(f"linespace.atlas: {a.input}: {e}", file=sys.stderr)
        return 2
    tmp = a.output + f".tmp{os.getpid()}.npz"
    np.savez(tmp, uv=uv)
    os.replace(tmp, a.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
