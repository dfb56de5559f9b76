"""kdcast.estimate_build_memory: an upper estimate of a build's peak memory, for the add-on's memory
guard. Checked against builds measured in a fresh process (peak resident size, Linux /proc), and
for its arguments."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import kdcast

HERE = os.path.dirname(os.path.abspath(__file__))

MEASURE = r"""
import gc, json, sys
sys.path.insert(0, {here!r})
import numpy as np, kdcast, geometry

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024

kind, algorithm, threads = {kind!r}, {algorithm!r}, {threads!r}
if kind == "goal":
    v, t = geometry.goal_scene(200_000)
else:
    v, t = geometry.icosphere(5)
v, t = np.ascontiguousarray(v, np.float32), np.ascontiguousarray(t, np.int32)
m = np.stack([np.eye(4)] * 20_000)
m[:, 0, 3] = np.arange(20_000) * 3.0
gc.collect()
open("/proc/self/clear_refs", "w").write("5")
before = status("VmRSS:")
tree = kdcast.KdTree(v, t, algorithm=algorithm, threads=threads)
refs = tree.stats["references"]
if kind == "instances":
    tree = kdcast.InstanceTree([tree], np.zeros(len(m), np.int32), m, threads=threads)
peak = status("VmHWM:") - before
print(json.dumps(dict(triangles=len(t), vertices=len(v), references=refs, peak=peak)))
"""


def measured_peak(kind, algorithm, threads):
    code = MEASURE.format(here=HERE, kind=kind, algorithm=algorithm, threads=threads)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def can_measure():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


@pytest.mark.skipif(not can_measure(), reason="needs Linux /proc/self/clear_refs to measure a peak")
@pytest.mark.skipif(os.environ.get("KDCAST_UNDER_ASAN") == "1",
                    reason="under ASan (scripts/sanitize.sh) every allocation carries redzones and "
                           "shadow memory: the peak measures the sanitizer, not kdcast")
@pytest.mark.parametrize("kind, algorithm, threads", [
    ("goal", "nlog2n", 1), ("goal", "nlog2n", 2), ("goal", "nlogn", 1), ("goal", "nlogn", 2),
    ("instances", "nlog2n", 2)])
def test_the_estimate_is_above_the_measured_peak(kind, algorithm, threads):
    m = measured_peak(kind, algorithm, threads)
    instances = 20_000 if kind == "instances" else None
    guess = kdcast.estimate_build_memory(m["triangles"], m["vertices"], instances=instances, algorithm=algorithm,
                                         threads=threads)
    known = kdcast.estimate_build_memory(m["triangles"], m["vertices"], references=m["references"],
                                         instances=instances, algorithm=algorithm, threads=threads)
    assert guess >= m["peak"] and known >= m["peak"], (guess, known, m)
    # An upper estimate, not a wild one: knowing the references, within 3x of the peak.
    assert known <= 3 * m["peak"], (known, m)


def test_counts_and_sequences():
    one = kdcast.estimate_build_memory(100_000, 50_000)
    assert isinstance(one, int) and one > 100_000 * 100
    assert kdcast.estimate_build_memory(200_000, 100_000) > one
    assert kdcast.estimate_build_memory(100_000, 50_000, references=200_000) < one  # fewer than the default 5/tri
    assert kdcast.estimate_build_memory(100_000) > one  # vertices default to the triangle count
    assert kdcast.estimate_build_memory(np.int64(100_000), np.int32(50_000)) == one
    assert kdcast.estimate_build_memory(100_000, 50_000, algorithm="nlogn", threads=1) > \
        kdcast.estimate_build_memory(100_000, 50_000, algorithm="nlog2n", threads=1)
    # An InstanceTree: its meshes' trees, the largest build on top, and each instance.
    few = kdcast.estimate_build_memory([70_000, 1_000], [35_000, 600], instances=10)
    many = kdcast.estimate_build_memory([70_000, 1_000], [35_000, 600], instances=10_000)
    assert many - few == (10_000 - 10) * kdcast.memory.BYTES_PER_INSTANCE
    # 1,000 bunnies instanced need a sliver of what the flattened scene would.
    flattened = kdcast.estimate_build_memory(69_666_000, 34_835_000)
    instanced = kdcast.estimate_build_memory([69_666], [34_835], instances=1000)
    assert instanced * 100 < flattened
    assert kdcast.estimate_build_memory([], [], instances=0) == kdcast.memory.FIXED_BYTES


@pytest.mark.parametrize("kwargs, exception, message", [
    (dict(triangles=-1), ValueError, r"triangles must be >= 0"),
    (dict(triangles="many"), TypeError, r"triangles must be a count or a sequence of counts"),
    (dict(triangles=True), TypeError, r"triangles"),
    (dict(triangles=1.5), TypeError, r"triangles"),
    (dict(triangles=[10, 20], vertices=[5]), ValueError, r"one count per mesh"),
    (dict(triangles=[10, 20]), ValueError, r"several meshes are an InstanceTree's: give instances="),
    (dict(triangles=[10], instances=-2), ValueError, r"instances must be >= 0"),
    (dict(triangles=10, algorithm="fast"), ValueError, r"algorithm must be 'nlog2n' or 'nlogn'"),
    (dict(triangles=10, threads=0), ValueError, r"threads must be >= 1"),
])
def test_bad_arguments(kwargs, exception, message):
    with pytest.raises(exception, match=message):
        kdcast.estimate_build_memory(**kwargs)
