"""Write an RGB image as an 8-bit PNG with numpy and zlib only (no Pillow inside Blender).

The preview's float values are written as they are, clamped to [0, 1]: the course framework showed
them on screen without a transfer curve, so the PNG looks like the course's window (its 0.25 grey
background stays dark grey).
"""

import struct
import zlib

import numpy as np


def _chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def to_bytes(rgb):
    """float (H, W, 3+) in [0, 1] -> uint8 (H, W, 3), rounding to the nearest level."""
    rgb = np.asarray(rgb, dtype=np.float64)[..., :3]
    rgb = np.nan_to_num(rgb, nan=0.0, posinf=1.0, neginf=0.0)
    return np.rint(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


def write_png(path, rgb, *, bottom_up=False):
    """Write (height, width, 3) pixels: uint8 as they are, floats via `to_bytes`.

    bottom_up=True takes row 0 as the bottom row (Blender's image.pixels and kdcast.render order).
    """
    pixels = np.asarray(rgb)
    if pixels.ndim != 3 or pixels.shape[2] < 3 or pixels.shape[0] < 1 or pixels.shape[1] < 1:
        raise ValueError("rgb must have shape (height, width, 3), got {}".format(pixels.shape))
    if pixels.dtype != np.uint8:
        pixels = to_bytes(pixels)
    pixels = np.ascontiguousarray(pixels[..., :3])
    if bottom_up:
        pixels = pixels[::-1]
    height, width = pixels.shape[:2]
    # Each scanline starts with its filter type; 0 = none (zlib does the compressing).
    scanlines = np.zeros((height, 1 + 3 * width), dtype=np.uint8)
    scanlines[:, 1:] = pixels.reshape(height, 3 * width)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB, no interlace
    with open(path, "wb") as handle:
        handle.write(b"\x89PNG\r\n\x1a\n")
        handle.write(_chunk(b"IHDR", header))
        handle.write(_chunk(b"IDAT", zlib.compress(scanlines.tobytes(), 6)))
        handle.write(_chunk(b"IEND", b""))
    return path
