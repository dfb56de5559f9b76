"""Plot the scaling table written by blender_scripts/kdcast_scaling.py (run with the project's .venv).

    .venv/bin/python scripts/plot_scaling.py out/scaling/scaling.json [--out out/scaling]

Writes two PNGs:
- build_time.png: build seconds against N·log²N with a least-squares line through the origin, and
  their ratio against N; points on the line (a flat ratio) mean the O(N log² N) bound holds.
- fps.png: frames per second against N on log-log axes, with and without the kd-tree; linear-list
  values that were extrapolated rather than measured are drawn hollow with a dashed line.
"""

import argparse
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402


def n_log2_squared(n):
    return n * math.log2(n) ** 2


def load_rows(path):
    with open(path, encoding="utf-8") as handle:
        result = json.load(handle)
    rows = result.get("rows")
    if not rows:
        raise ValueError("{} has no rows: is it kdcast_scaling.py's scaling.json?".format(path))
    for index, row in enumerate(rows):
        for key in ("triangles", "build_seconds", "fps_kdtree"):
            if row.get(key) is None:
                raise ValueError("{}: rows[{}] has no {!r}".format(path, index, key))
    return result, rows


def subtitle(result):
    return "{} · {} thread(s) · {}".format(result.get("cpu", "?"), result.get("threads", "?"),
                                           result.get("date", "?")[:10])


def fit_through_origin(x, y):
    """Slope a of y ≈ a·x by least squares (the model has no constant term)."""
    return sum(xi * yi for xi, yi in zip(x, y)) / sum(xi * xi for xi in x)


def plot_build_time(result, rows, path):
    """Left: seconds against N·log²N (a straight line through 0); right: their ratio against N."""
    n = [row["triangles"] for row in rows]
    x = [n_log2_squared(v) for v in n]
    y = [row["build_seconds"] for row in rows]
    slope = fit_through_origin(x, y)
    figure, (linear, ratio) = plt.subplots(1, 2, figsize=(10.5, 4.4))
    linear.plot(x, y, "o", color="tab:blue", label="measured")
    line_x = [0.0, max(x) * 1.05]
    linear.plot(line_x, [slope * v for v in line_x], "--", color="tab:gray",
                label="least squares: {:.3g} s · N·log²N".format(slope))
    for xi, yi, count in zip(x, y, n):
        if xi > 0.2 * max(x):  # small scenes crowd the origin; the right panel shows them
            linear.annotate("{:,} triangles".format(count), (xi, yi), textcoords="offset points",
                            xytext=(8, -4), ha="left", va="top", fontsize=8)
    linear.set_xlabel("N·log₂²N  (N = triangles)")
    linear.set_ylabel("build time (s)")
    linear.set_title("Build time against N·log²N", fontsize=10)
    linear.grid(True, alpha=0.3)
    linear.legend(loc="upper left")
    ratio.semilogx(n, [yi / xi * 1e9 for xi, yi in zip(x, y)], "o-", color="tab:blue")
    ratio.set_ylim(bottom=0)
    ratio.set_xlabel("triangles")
    ratio.set_ylabel("build time / (N·log₂²N)  (ns)")
    ratio.set_title("Flat (or falling): no worse than O(N log² N)", fontsize=10)
    ratio.grid(True, which="both", alpha=0.3)
    figure.suptitle("kd-tree build (Wald & Havran sweep) · " + subtitle(result), fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_fps(result, rows, path):
    n = [row["triangles"] for row in rows]
    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    axes.loglog(n, [row["fps_kdtree"] for row in rows], "o-", color="tab:blue", label="kd-tree")
    measured = [(row["triangles"], row["fps_brute"]) for row in rows if row.get("fps_brute")]
    guessed = [(row["triangles"], row["fps_brute_extrapolated"]) for row in rows
               if row.get("fps_brute") is None and row.get("fps_brute_extrapolated")]
    if measured:
        axes.loglog(*zip(*measured), "s-", color="tab:red", label="no kd-tree (linear list)")
    if guessed:
        # Join the extrapolation to the last measured point so the line reads as one series.
        line = (measured[-1:] if measured else []) + guessed
        axes.loglog(*zip(*line), "--", color="tab:red")
        axes.loglog(*zip(*guessed), "s", markerfacecolor="none", color="tab:red",
                    label="no kd-tree, extrapolated (not measured)")
    region = result.get("region_size")
    axes.set_xlabel("triangles")
    axes.set_ylabel("frames per second")
    axes.set_title("Ray-cast FPS, centred {0}×{0} pixels\n{1}".format(region, subtitle(result)),
                   fontsize=10)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main(argv=None):
    parser = argparse.ArgumentParser(description="Plot kdcast_scaling.py's JSON as PNGs.")
    parser.add_argument("json", help="scaling.json from blender_scripts/kdcast_scaling.py")
    parser.add_argument("--out", help="folder for the PNGs (default: next to the JSON)")
    args = parser.parse_args(argv)
    try:
        result, rows = load_rows(args.json)
    except (OSError, ValueError) as exc:
        print("plot_scaling: error: {}".format(exc), file=sys.stderr)
        return 1
    out = args.out or os.path.dirname(os.path.abspath(args.json))
    os.makedirs(out, exist_ok=True)
    written = [os.path.join(out, "build_time.png"), os.path.join(out, "fps.png")]
    plot_build_time(result, rows, written[0])
    plot_fps(result, rows, written[1])
    for path in written:
        print("plot_scaling: wrote {}".format(path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
