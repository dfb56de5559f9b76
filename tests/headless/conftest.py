"""Shared fixtures of the headless tests: the checkout, and running `blender -b` on a script.

Only the standard library here: Blender's own Python loads this file too (run_in_blender.py).
"""

import os
import shutil
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(REPO, "blender_scripts")
if SCRIPTS not in sys.path:
    sys.path.insert(0, SCRIPTS)

# A GOAL-100 run takes a few seconds; a hung Blender must fail the test, not the whole CI job.
BLENDER_TIMEOUT = 300


def blender_executable():
    return os.environ.get("KDCAST_BLENDER") or os.environ.get("BLENDER") or shutil.which("blender")


@pytest.fixture(scope="session")
def blender():
    path = blender_executable()
    if not path or not os.access(path, os.X_OK):
        if os.environ.get("KDCAST_REQUIRE_BLENDER"):
            pytest.fail("no Blender executable (KDCAST_BLENDER, BLENDER or blender on PATH)")
        pytest.skip("no Blender executable: set KDCAST_BLENDER or put blender on PATH")
    return path


@pytest.fixture(scope="session")
def run_blender(blender):
    """run_blender(script, *script_args, blend=None) -> CompletedProcess (text, both streams)."""
    def run(script, *script_args, blend=None):
        command = [blender, "-b"] + ([blend] if blend else []) + [
            "--factory-startup", "--python-exit-code", "1", "-P", os.path.join(REPO, script), "--",
        ] + [str(arg) for arg in script_args]
        return subprocess.run(command, cwd=REPO, capture_output=True, text=True,
                              timeout=BLENDER_TIMEOUT)
    return run


def describe(completed):
    """What a failed assertion should show: the status and the tail of Blender's output."""
    return "status {}\n--- stdout\n{}\n--- stderr\n{}".format(
        completed.returncode, completed.stdout[-4000:], completed.stderr[-4000:])
