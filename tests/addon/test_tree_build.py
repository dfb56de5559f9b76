"""tree_build: one build (also on a worker thread, with progress and cancel), and when the
session's tree is stale."""

from types import SimpleNamespace

import numpy as np
import pytest

from kdcast_addon import tree_build
from kdcast_addon.background import BackgroundJob
from test_scene_arrays import moved, scene


def session():
    """The fields of session.SessionState that a build writes and reads."""
    state = SimpleNamespace(tree=None, scene_name=None, arrays=None, brute=None, stats={},
                            build_settings={}, threads=None, export_seconds=None, rendered=True)
    state.clear_render = lambda: setattr(state, "rendered", False)
    return state


ARGUMENTS = dict(traversal_cost=15.0, intersection_cost=20.0, empty_bonus=0.8, max_depth=None,
                 clip=True, leaf_size=0, threads=None)
KEY = {k: v for k, v in ARGUMENTS.items() if k != "threads"}


def test_run_builds_kdcasts_tree_and_store_makes_it_the_sessions(kdcast):
    arrays = scene([5, 7, 3])
    build = tree_build.TreeBuild(kdcast, arrays, ARGUMENTS, "Scene")
    tree, seconds = build.run()
    direct = kdcast.KdTree(arrays.vertices, arrays.triangles)
    assert tree.stats["nodes"] == direct.stats["nodes"] and seconds >= 0
    state = build.store(session(), tree, seconds)
    assert state.tree is tree and state.arrays is arrays and state.build_settings == KEY
    assert state.stats["triangles"] == 15 and not state.rendered
    assert tree_build.stale_reason(state, "Scene", KEY, scene([5, 7, 3])) is None


def test_stale_reasons(kdcast):
    arrays = scene([5, 7])
    state = session()
    assert tree_build.stale_reason(state, "Scene", KEY, arrays) == "no tree built yet"
    build = tree_build.TreeBuild(kdcast, arrays, ARGUMENTS, "Scene")
    build.store(state, *build.run())
    assert "scene 'Scene'" in tree_build.stale_reason(state, "Other", KEY, arrays)
    assert "settings" in tree_build.stale_reason(state, "Scene", dict(KEY, clip=False), arrays)
    assert "geometry" in tree_build.stale_reason(state, "Scene", KEY, moved(arrays, 0, 1.0))
    # Collision detection may keep the tree when only the query object moved.
    assert tree_build.fits_all_but(state, "Scene", KEY, moved(arrays, 0, 1.0), "Object0")
    assert not tree_build.fits_all_but(state, "Scene", KEY, moved(arrays, 0, 1.0), "Object1")


def test_a_build_on_a_worker_thread_reports_progress_and_cancels(kdcast):
    # Large enough that the build is polled (about every 40 ms) before it ends.
    rng = np.random.default_rng(4)
    vertices = rng.uniform(-1, 1, (300000, 3)).astype(np.float32)
    triangles = np.arange(300000, dtype=np.int32).reshape(-1, 3)
    arrays = SimpleNamespace(vertices=vertices, triangles=triangles, seconds=0.0)
    build = tree_build.TreeBuild(kdcast, arrays, dict(ARGUMENTS, threads=1), "Scene")
    worker = BackgroundJob(build.run, cancelled_type=kdcast.Cancelled)
    worker.start()
    assert worker.wait(timeout=120) and worker.error is None
    tree, _ = worker.result
    assert worker.fraction == 1.0
    assert tree.stats["nodes"] == kdcast.KdTree(vertices, triangles).stats["nodes"]
    stopped = BackgroundJob(build.run, cancelled_type=kdcast.Cancelled)
    stopped.cancelled = True
    stopped.start()
    assert stopped.wait(timeout=120)
    assert stopped.was_cancelled() and stopped.result is None


def test_brute_force_is_built_once(kdcast):
    arrays = scene([4])
    state = session()
    state.arrays = arrays
    first = tree_build.brute_force(kdcast, state)
    assert tree_build.brute_force(kdcast, state) is first
    assert first.stats["triangles"] == 4


def test_stats_summary():
    line = tree_build.stats_summary(dict(triangles=12, nodes=5, leaves=3, min_depth=1, max_depth=2,
                                         build_seconds=0.0015))
    assert line == "12 triangles, 5 nodes, 3 leaves, depth 1-2, built in 1.5 ms"
    line = tree_build.stats_summary(dict(triangles=1322823, nodes=2645645, leaves=1322823,
                                         min_depth=3, max_depth=26, build_seconds=8.24))
    assert line == ("1,322,823 triangles, 2,645,645 nodes, 1,322,823 leaves, depth 3-26, "
                    "built in 8.24 s")


def test_a_failing_job_hands_its_error_over():
    def work(progress):
        raise ValueError("bad input")
    worker = BackgroundJob(work)
    worker.start()
    assert worker.wait(timeout=10)
    assert isinstance(worker.error, ValueError) and not worker.was_cancelled()
    with pytest.raises(ValueError):
        raise worker.error
