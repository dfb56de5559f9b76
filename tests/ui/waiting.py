"""Waiting for what the window does, with a deadline (software GL makes every step slow)."""

import time


class WaitTimeout(RuntimeError):
    """A step of the test set-up did not happen in time (a harness problem, not a finding)."""


def wait_for(condition, timeout=30.0, interval=0.2, what="the condition", finding=False):
    """Call ``condition()`` until it returns something true; that value.

    On timeout: AssertionError when the wait is what the test checks (``finding=True``, e.g.
    "Esc stops the render"), else WaitTimeout, so an expected failure (xfail) of one issue
    cannot hide a broken set-up.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            error = AssertionError if finding else WaitTimeout
            raise error("timed out after {:.0f} s waiting for {}".format(timeout, what))
        time.sleep(interval)
