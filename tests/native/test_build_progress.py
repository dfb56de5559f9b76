"""Build progress and cancellation: KdTree(..., progress=callback) as the add-on uses it."""
import numpy as np
import pytest

import kdcast

import geometry


def big_mesh():
    # Large enough that the build outlasts several 40 ms polls on a busy 2-core machine.
    return geometry.goal_scene(150_000)


def test_progress_is_reported_in_order_and_ends_at_one():
    vertices, triangles = big_mesh()
    seen = []
    tree = kdcast.KdTree(vertices, triangles, progress=lambda f: seen.append(f) or True)
    assert seen, "the callback was never called"
    assert seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert all(a <= b for a, b in zip(seen, seen[1:])), "progress went backwards"
    # A watched build is the same tree as an unwatched one.
    plain = kdcast.KdTree(vertices, triangles)
    for key in ("nodes", "leaves", "references", "min_depth", "max_depth", "sah_cost"):
        assert tree.stats[key] == plain.stats[key], key


def test_returning_false_cancels():
    vertices, triangles = big_mesh()
    calls = []

    def stop_at_first_call(fraction):
        calls.append(fraction)
        return False

    with pytest.raises(kdcast.Cancelled, match="cancelled"):
        kdcast.KdTree(vertices, triangles, progress=stop_at_first_call)
    assert len(calls) == 1, "no further callbacks after asking to stop"


def test_an_exception_in_the_callback_stops_the_build_and_propagates():
    vertices, triangles = big_mesh()

    def broken(fraction):
        raise RuntimeError("callback failed")

    with pytest.raises(RuntimeError, match="callback failed"):
        kdcast.KdTree(vertices, triangles, progress=broken)


def test_progress_must_be_callable():
    vertices, triangles = geometry.icosphere(1)
    with pytest.raises(TypeError, match="progress"):
        kdcast.KdTree(vertices, triangles, progress=42)


def test_tiny_build_still_reports_completion():
    vertices, triangles = geometry.icosphere(0)
    seen = []
    kdcast.KdTree(vertices, triangles, progress=lambda f: seen.append(f) or True)
    assert seen == [1.0]
    kdcast.KdTree(np.zeros((0, 3)), np.zeros((0, 3), np.int32), progress=lambda f: seen.append(f) or True)
    assert seen[-1] == 1.0
