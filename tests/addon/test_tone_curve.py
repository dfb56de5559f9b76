"""tone_curve: the Highlights setting; SOFT keeps the dark values and never clips a lit face."""

import numpy as np
import pytest
from hypothesis import given, strategies as st

from kdcast_addon import tone_curve

LEVEL = 1.0 / 255.0


def test_clip_is_the_renderers_values():
    rgb = np.array([0.0, 0.25, 0.8, 1.2, 3.0], np.float32)
    np.testing.assert_array_equal(tone_curve.apply(rgb, tone_curve.CLIP), rgb)


def test_soft_keeps_the_background_and_values_up_to_the_knee():
    rgb = np.linspace(0.0, tone_curve.KNEE, 101, dtype=np.float32)
    np.testing.assert_array_equal(tone_curve.apply(rgb, tone_curve.SOFT), rgb)
    assert tone_curve.apply(np.float32(0.25), tone_curve.SOFT) == np.float32(0.25)


@given(st.floats(0.0, 100.0), st.floats(0.0, 100.0))
def test_soft_is_increasing_and_stays_below_one(a, b):
    low, high = sorted((a, b))
    out = tone_curve.apply(np.array([low, high], np.float32), tone_curve.SOFT)
    assert out[0] <= out[1] <= 1.0


def test_the_default_grey_facing_the_light_is_not_white():
    # (0.5 + |N.L|) 0.8 at |N.L| = 1: 1.2, which CLIP shows as white.
    shown = tone_curve.apply(np.float32(1.2), tone_curve.SOFT)
    assert shown < 1.0 - 10 * LEVEL
    assert shown > tone_curve.apply(np.float32(0.9), tone_curve.SOFT)  # still brighter


def test_soft_meets_the_line_with_its_slope():
    knee, step = tone_curve.KNEE, 1e-3
    rise = tone_curve.apply(np.float32(knee + step), tone_curve.SOFT) - knee
    assert rise == pytest.approx(step, rel=1e-2)


def test_an_unknown_setting_is_refused():
    with pytest.raises(ValueError, match="Highlights"):
        tone_curve.apply([0.5], "FILMIC")
