"""blender_scripts/png_file.py against an independent decoder (Pillow, installed with matplotlib)."""

import numpy as np
import pytest

from png_file import to_bytes, write_png

Image = pytest.importorskip("PIL.Image", reason="Pillow comes with matplotlib in .venv")


def read(path):
    with Image.open(path) as image:
        assert image.mode == "RGB"
        return np.asarray(image)


def test_uint8_pixels_round_trip_exactly(tmp_path):
    rng = np.random.default_rng(7)
    pixels = rng.integers(0, 256, size=(13, 29, 3), dtype=np.uint8)
    assert np.array_equal(read(write_png(tmp_path / "a.png", pixels)), pixels)


def test_floats_are_clamped_and_rounded_without_a_transfer_curve(tmp_path):
    values = np.array([[[0.0, 0.25, 1.0], [-0.5, 1.5, 0.5]]], dtype=np.float32)
    decoded = read(write_png(tmp_path / "b.png", values))
    # 0.25 is the course's background grey: 63.75 rounds to 64.
    assert decoded.tolist() == [[[0, 64, 255], [0, 255, 128]]]


def test_bottom_up_rows_are_flipped(tmp_path):
    rows = np.zeros((2, 1, 3), dtype=np.uint8)
    rows[0] = 200  # row 0 is the bottom row in Blender's order
    decoded = read(write_png(tmp_path / "c.png", rows, bottom_up=True))
    assert decoded[:, 0, 0].tolist() == [0, 200]


def test_alpha_channel_is_dropped(tmp_path):
    rgba = np.full((3, 4, 4), 0.5, dtype=np.float32)
    assert read(write_png(tmp_path / "d.png", rgba)).shape == (3, 4, 3)


def test_non_finite_values_do_not_crash():
    assert to_bytes(np.array([[[np.nan, np.inf, -np.inf]]])).tolist() == [[[0, 255, 0]]]


@pytest.mark.parametrize("shape", [(4, 4), (0, 4, 3), (4, 0, 3), (4, 4, 2)])
def test_bad_shapes_are_clear_errors(tmp_path, shape):
    with pytest.raises(ValueError, match="height, width, 3"):
        write_png(tmp_path / "e.png", np.zeros(shape, dtype=np.uint8))
