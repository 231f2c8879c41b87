"""Tiny image writers for the examples (standard library + NumPy only): 8-bit PNG and SVG."""

import struct
import zlib
from pathlib import Path

import numpy as np


def srgb(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] values to 8-bit sRGB."""
    x = np.clip(np.nan_to_num(linear), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (s * 255 + 0.5).astype(np.uint8)


def write_png(path, image: np.ndarray) -> None:
    """An (H, W) grey or (H, W, 3) RGB uint8 image as PNG (written to a temporary, renamed)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    h, w, _ = img.shape
    raw = b"".join(b"\0" + img[j].tobytes() for j in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(png)
    tmp.replace(path)
