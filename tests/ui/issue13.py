"""The problems of issue 13 that its second phase fixes, as test markers.

A test marked ``known(item, what)`` checks the behaviour the issue asks for and fails on the code
of today with an AssertionError; any other error (the harness, a button it cannot find) still
fails the test. Once the fix lands the test passes, strict xfail turns that into a failure, and
the marker goes.
"""

import pytest


def known(item, what):
    return pytest.mark.xfail(strict=True, raises=AssertionError,
                             reason="issue 13 item {}: {}".format(item, what))
