"""Threads change speed, never answers: queries and builds give identical results at any thread
count; threads=1 runs on the calling thread only; queries release the GIL."""
import os
import threading
import time

import numpy as np
import pytest

import kdcast

import geometry


@pytest.fixture(scope="module")
def scene():
    mesh = geometry.goal_scene(20000)
    rng = np.random.default_rng(11)
    lower, upper = geometry.bounds(mesh)
    o1, d1 = geometry.camera_rays((0.0, -12.0, 5.0), (0.0, 0.0, 0.8), 160, 100)
    o2, d2 = geometry.random_rays(rng, 20000, lower, upper)
    return mesh, np.concatenate([o1, o2]), np.concatenate([d1, d2])


def test_query_results_identical_for_1_and_2_threads(scene):
    mesh, origins, directions = scene
    for accel in (kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)):
        n = len(origins) if isinstance(accel, kdcast.KdTree) else 3000
        o, d = origins[:n], directions[:n]
        one = accel.intersect(o, d, threads=1)
        two = accel.intersect(o, d, threads=2)
        default = accel.intersect(o, d)
        for name in ("t", "triangle", "u", "v"):
            np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)
            np.testing.assert_array_equal(getattr(one, name), getattr(default, name), err_msg=name)
        t_max = np.where(np.isfinite(one.t), one.t * 0.5, 5.0).astype(np.float32)
        np.testing.assert_array_equal(accel.occluded(o, d, t_max, threads=1), accel.occluded(o, d, t_max, threads=2))


def tree_signature(tree):
    stats = dict(tree.stats)
    stats.pop("build_seconds")
    lower, upper, depth = tree.boxes()
    leaves = [None if x is None else np.asarray(x).tolist() for x in tree.leaf_triangles()]
    return stats, np.asarray(lower).tobytes(), np.asarray(upper).tobytes(), np.asarray(depth).tobytes(), leaves


@pytest.mark.parametrize("clip", [True, False])
def test_build_identical_for_1_and_2_threads(scene, clip):
    mesh = scene[0]
    one = tree_signature(kdcast.KdTree(*mesh, threads=1, clip=clip))
    two = tree_signature(kdcast.KdTree(*mesh, threads=2, clip=clip))
    default = tree_signature(kdcast.KdTree(*mesh, clip=clip))
    assert one[0] == two[0] == default[0], "stats differ"
    assert one[1:4] == two[1:4] == default[1:4], "boxes differ"
    assert one[4] == two[4] == default[4], "leaf contents differ"


def os_thread_count():
    return len(os.listdir("/proc/self/task"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs Linux /proc to count threads")
def test_threads_1_creates_no_worker_threads(scene):
    """While a threads=1 query or build runs, the process never has more OS threads than before."""
    mesh, origins, directions = scene
    tree = kdcast.KdTree(*mesh)
    many_o = np.tile(origins, (8, 1))
    many_d = np.tile(directions, (8, 1))
    for work in (lambda: tree.intersect(many_o, many_d, threads=1),
                 lambda: tree.occluded(many_o, many_d, np.inf, threads=1),
                 lambda: kdcast.KdTree(*geometry.goal_scene(60000), threads=1)):
        done = threading.Event()
        worker = threading.Thread(target=lambda: (work(), done.set()))
        baseline = os_thread_count() + 1  # + the Python thread that runs the work
        worker.start()
        peak = 0
        while not done.is_set():
            peak = max(peak, os_thread_count())
            time.sleep(0.0005)
        worker.join()
        assert peak <= baseline, f"{peak - baseline} extra threads appeared with threads=1"


def test_queries_release_the_gil(scene):
    """A Python thread keeps running while another thread is inside a long query."""
    mesh, origins, directions = scene
    tree = kdcast.KdTree(*mesh)
    many_o = np.tile(origins, (20, 1))
    many_d = np.tile(directions, (20, 1))
    started, done = threading.Event(), threading.Event()

    def query():
        started.set()
        tree.intersect(many_o, many_d, threads=1)
        done.set()

    t0 = time.perf_counter()
    worker = threading.Thread(target=query)
    worker.start()
    started.wait()
    ticks = 0
    while not done.is_set():
        ticks += 1
        time.sleep(0)
    worker.join()
    elapsed = time.perf_counter() - t0
    # Holding the GIL would freeze this loop for the whole query; with it released the loop spins
    # thousands of times. (Only asserted when the query is long enough to tell the two apart.)
    if elapsed > 0.05:
        assert ticks > 100, f"only {ticks} iterations in {elapsed:.2f} s: the query holds the GIL"
