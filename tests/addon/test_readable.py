"""readable: the one way the panel and the Info line write counts, durations and rates."""

import pytest

from kdcast_addon import readable


@pytest.mark.parametrize("n, text", [(0, "0"), (999, "999"), (1000, "1,000"),
                                     (1322823, "1,322,823"), (None, "—")])
def test_counts_have_thousands_separators(n, text):
    assert readable.count(n) == text


@pytest.mark.parametrize("seconds, text", [
    (0.000154, "154 µs"), (0.0015, "1.5 ms"), (0.0123, "12.3 ms"), (0.999, "999 ms"),
    (1.0, "1 s"), (8.2351, "8.24 s"), (59.4, "59.4 s"), (125.0, "2 min 5 s"),
    (3725.0, "1 h 2 min"), (None, "—")])
def test_durations_use_the_unit_that_fits(seconds, text):
    assert readable.duration(seconds) == text


def test_rates():
    assert readable.rate(41.234) == "41.2 FPS"
    assert readable.rate(12345.4) == "12,345 FPS"
    assert readable.rate(None) == "— FPS"


@pytest.mark.parametrize("n_bytes, text", [(None, "—"), (812, "812 B"), (31_500, "31.5 kB"),
                                            (5_320_000, "5.32 MB"), (1_250_000_000, "1.25 GB")])
def test_sizes_use_the_unit_that_fits(n_bytes, text):
    assert readable.size(n_bytes) == text
