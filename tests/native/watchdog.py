"""A per-test watchdog: a hung build or query kills the run with a traceback instead of stalling CI.

The limit is generous on purpose (it catches hangs, not slowness) and grows tenfold under the
sanitizer run (scripts/sanitize.sh sets KDCAST_UNDER_ASAN=1), whose instrumented code on a busy
2-core machine has run a single extreme-scale case for over two minutes.
"""
import faulthandler
import os

import pytest

SLOWDOWN = 10 if os.environ.get("KDCAST_UNDER_ASAN") == "1" else 1


def no_hang(seconds):
    """An autouse fixture that arms the watchdog for `seconds` (times SLOWDOWN) around each test."""
    @pytest.fixture(autouse=True)
    def watchdog():
        faulthandler.dump_traceback_later(seconds * SLOWDOWN, exit=True)
        yield
        faulthandler.cancel_dump_traceback_later()
    return watchdog
