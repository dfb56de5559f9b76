"""How the preview shows colours brighter than white: the Highlights setting (no bpy).

The renderer's simple lighting is (0.5 + |N.L|) times the albedo, so Blender's default 0.8 grey
facing the light comes out at 1.2, and clipped at white it shows as flat white patches. SOFT
keeps every value up to KNEE as rendered (the 0.25 background stays grey 64) and rolls the rest
off toward white along an exponential that meets the line with the same slope, so nothing below
about 2.7 reaches the 8-bit white. CLIP is the renderer's values as they are (kdcast_run.py's
preview.png and the course framework's picture).
"""

import numpy as np

SOFT, CLIP = "SOFT", "CLIP"
KNEE = 0.6


def apply(rgb, tone):
    """``rgb`` (any shape, floats) as the Highlights setting ``tone`` shows it, before the image
    clamps it to [0, 1]."""
    rgb = np.asarray(rgb, np.float32)
    if tone == CLIP:
        return rgb
    if tone != SOFT:
        raise ValueError("unknown Highlights setting {!r}: use {} or {}".format(tone, SOFT, CLIP))
    room = 1.0 - KNEE
    over = np.maximum(rgb - KNEE, 0.0)
    rolled = KNEE + room * -np.expm1(-over / room)
    return np.where(rgb > KNEE, rolled, rgb).astype(np.float32)
