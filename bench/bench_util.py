"""Timing and memory helpers the benchmarks share. Plain Python and the standard library only, so
Blender's own Python (bench_mathutils.py) can import this file as well as the project's venvs."""
from __future__ import annotations

import time


def rss_bytes():
    """This process's resident set size (Linux /proc), or None where that cannot be read."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def peak_rss_bytes():
    """The largest resident set size this process has had (Linux VmHWM), or None."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def reset_peak_rss():
    """Restarts peak_rss_bytes() from the current resident size (Linux 4.0+: clear_refs 5).
    Returns False where that is not possible (then the peak covers the whole process)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def best_time(fn, repeat):
    """(wall seconds, process CPU seconds) of the fastest of `repeat` runs, and its result.
    With threads=1 the CPU time is the work itself, even when other jobs share the cores."""
    best, best_cpu, result = float("inf"), float("inf"), None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        result = fn()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best, best_cpu = wall, cpu
    return best, best_cpu, result
