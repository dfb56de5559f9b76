"""memory_guard: a build whose estimate exceeds the free memory is refused with the numbers."""

import numpy as np
import pytest

from kdcast_addon import memory_guard
from kdcast_addon.memory_guard import MemoryGuardError


def test_the_estimate_is_the_build_plus_the_exported_arrays(kdcast):
    build = kdcast.estimate_build_memory(1_000_000, 600_000, threads=2)
    flat = memory_guard.build_memory_bytes(kdcast, 1_000_000, 600_000, threads=2)
    smooth = memory_guard.build_memory_bytes(kdcast, 1_000_000, 600_000, smooth_normals=True, threads=2)
    assert flat == build + 48 * 1_000_000 + 24 * 600_000
    assert smooth == flat + 24 * 600_000


def test_the_estimate_covers_a_real_build_and_its_arrays(kdcast):
    """Not a measurement of the peak (bench/bench_memory.py does that): a sanity bound, that the
    estimate is at least what the tree keeps plus the arrays handed to it."""
    rng = np.random.default_rng(1)
    vertices = rng.uniform(-1, 1, (30_000, 3)).astype(np.float32)
    triangles = rng.integers(0, len(vertices), (20_000, 3)).astype(np.int32)
    tree = kdcast.KdTree(vertices, triangles)
    kept = tree.stats["memory_bytes"] + vertices.nbytes + triangles.nbytes
    assert memory_guard.build_memory_bytes(kdcast, len(triangles), len(vertices)) >= kept


def test_a_build_that_fits_passes_and_says_the_numbers(kdcast):
    needed, available = memory_guard.check(kdcast, 10_000, 5_000, available=10**9)
    assert 0 < needed < 10**9 and available == 10**9


def test_a_build_that_does_not_fit_is_refused_with_needed_free_and_remedy(kdcast):
    with pytest.raises(MemoryGuardError) as caught:
        memory_guard.check(kdcast, 70_000_000, 35_000_000, threads=2, available=int(8e9))
    message = str(caught.value)
    needed = memory_guard.build_memory_bytes(kdcast, 70_000_000, 35_000_000, threads=2)
    assert needed > 8e9
    assert "the build of 70,000,000 triangles would need about {:.1f} GB".format(needed / 1e9) in message
    assert "but only 8.0 GB is free; nothing was built" in message
    assert "render fewer objects" in message


def test_sizes_read_in_gb_or_in_mb_below_a_tenth_of_a_gb():
    assert memory_guard.size_text(12.34e9) == "12.3 GB"
    assert memory_guard.size_text(1e8) == "0.1 GB"
    assert memory_guard.size_text(9.96e7) == "99.6 MB"
    assert memory_guard.size_text(1e6) == "1.0 MB"


def test_the_limit_can_say_what_it_is(kdcast):
    with pytest.raises(MemoryGuardError, match=r"only 0\.5 GB is allowed \(--max-memory-gb\)"):
        memory_guard.check(kdcast, 10_000_000, 5_000_000, available=int(5e8),
                           available_means="is allowed (--max-memory-gb)")


def test_available_memory_reads_memavailable(tmp_path):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       24576000 kB\nMemFree:         1000 kB\nMemAvailable:   12288000 kB\n")
    assert memory_guard.available_memory_bytes(str(meminfo)) == 12288000 * 1024
    meminfo.write_text("MemTotal:       24576000 kB\n")
    assert memory_guard.available_memory_bytes(str(meminfo)) is None
    assert memory_guard.available_memory_bytes(str(tmp_path / "missing")) is None


def test_unknown_available_memory_lets_the_build_through(kdcast, monkeypatch):
    monkeypatch.setattr(memory_guard, "available_memory_bytes", lambda: None)
    needed, available = memory_guard.check(kdcast, 10**9, 10**9)
    assert available is None and needed > 10**11


def test_this_machine_reports_its_available_memory():
    available = memory_guard.available_memory_bytes()
    assert available is None or available > 0


def test_an_instanced_build_counts_each_mesh_once(kdcast):
    one = memory_guard.instanced_memory_bytes(kdcast, [70_000, 2], [35_000, 4], 2, threads=2)
    many = memory_guard.instanced_memory_bytes(kdcast, [70_000, 2], [35_000, 4], 1001, threads=2)
    flat = memory_guard.build_memory_bytes(kdcast, 1000 * 70_000 + 2, 1000 * 35_000 + 4, threads=2)
    assert many - one == 999 * (memory_guard.EXPORT_BYTES_PER_INSTANCE + 300)
    assert many < flat / 100
    needed, _ = memory_guard.check(kdcast, 70_000_002, 35_000_004, available=10**9, needed=many)
    assert needed == many
