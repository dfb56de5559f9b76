"""Unit tests of the sweep's steps at one node, through kdcast.sweep_trace().

Expected values come from hand-made inputs and from an independent Python recomputation of the
documented algorithm (Wald & Havran 2006, section 4.2):
  C(p) = lambda(p) * [K_T + K_I * (SA_L/SA * N_L + SA_R/SA * N_R)],
  lambda = empty_bonus when one side has no triangles, leaf cost K_I * N, split iff C < K_I * N.
Costs are compared to 1e-6 relative: the cost parameters may be stored as float32 (0.8 -> 0.8f).
"""
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast

import geometry

REPO_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
TYPE_ORDER = {"end": 0, "planar": 1, "start": 2}
UNIT = ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
F32 = lambda x: float(np.float32(x))  # noqa: E731


def surface_area(lower, upper):
    e = np.asarray(upper, dtype=np.float64) - np.asarray(lower, dtype=np.float64)
    return 2.0 * (e[0] * e[1] + e[1] * e[2] + e[2] * e[0])


def sah_cost(lower, upper, axis, position, n_left, n_right, traversal_cost=15.0, intersection_cost=20.0,
             empty_bonus=0.8):
    """The documented split cost, recomputed from scratch in float64."""
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    left_upper, right_lower = upper.copy(), lower.copy()
    left_upper[axis] = right_lower[axis] = position
    sa = surface_area(lower, upper)
    lam = empty_bonus if (n_left == 0 or n_right == 0) else 1.0
    return lam * (traversal_cost + intersection_cost * (surface_area(lower, left_upper) / sa * n_left
                                                        + surface_area(right_lower, upper) / sa * n_right))


def trace(mesh, voxel=UNIT, **kw):
    return kdcast.sweep_trace(mesh[0], mesh[1], np.asarray(voxel[0], np.float32), np.asarray(voxel[1], np.float32), **kw)


def candidates_on(tr, axis):
    return [c for c in tr["candidates"] if c[0] == axis]


# ----------------------------------------------------------------------------------------------
# Hand-made inputs with known answers.

def test_two_boxes_with_a_gap_split_in_the_gap():
    # Box A spans x in [0, 0.3], box B x in [0.7, 1]; their x faces are planar in x, the other
    # faces span [0, 1] on y and z, so the only candidates are x = 0.3 and x = 0.7.
    mesh = geometry.combine(geometry.subdivided_cube(1, (0, 0, 0), (0.3, 1, 1)),
                            geometry.subdivided_cube(1, (0.7, 0, 0), (1, 1, 1)))
    tr = trace(mesh)
    assert candidates_on(tr, 1) == [] and candidates_on(tr, 2) == []
    xs = candidates_on(tr, 0)
    assert [c[1] for c in xs] == [F32(0.3), F32(0.7)]
    # At x = 0.3: 8 side triangles of A end there and its 2 triangles of the x = 0.3 face lie in it;
    # its 2 at x = 0 are left. Right of it: all 12 of B.
    assert xs[0][2:5] == (10, 2, 12)
    assert xs[1][2:5] == (12, 2, 10)
    # Planar triangles on the left at 0.3: 15 + 20 (3.2/6 * 12 + 4.8/6 * 12) = 335; on the right: 345.67.
    assert xs[0][5] == pytest.approx(335.0, rel=1e-6)
    assert xs[0][6] == pytest.approx(15 + 20 * (3.2 / 6 * 10 + 4.8 / 6 * 14), rel=1e-6)
    best = tr["best"]
    assert best["axis"] == 0
    assert F32(0.3) <= best["position"] <= F32(0.7)
    assert best["cost"] == pytest.approx(335.0, rel=1e-6)
    assert tr["leaf_cost"] == pytest.approx(20.0 * 24)
    assert tr["split"] is True


def test_planar_triangles_in_one_plane_split_off_by_that_plane():
    # A unit square made of two triangles lying in z = 0.5: planar events only on z, and x, y
    # extents covering the voxel (no candidate there).
    mesh = geometry.as_mesh([[0, 0, 0.5], [1, 0, 0.5], [1, 1, 0.5], [0, 1, 0.5]], [[0, 1, 2], [0, 2, 3]])
    tr = trace(mesh)
    assert [(e[0], e[1]) for e in tr["events"][2]] == [(0.5, "planar"), (0.5, "planar")]
    assert sorted(e[2] for e in tr["events"][2]) == [0, 1]
    assert tr["groups"][2] == [(0.5, 0, 2, 0)]
    assert tr["candidates"] == [(2, 0.5, 0, 2, 0, pytest.approx(0.8 * (15 + 20 * 4 / 6 * 2)),
                                 pytest.approx(0.8 * (15 + 20 * 4 / 6 * 2)))]
    best = tr["best"]
    assert (best["axis"], best["position"], best["n_left"], best["n_planar"], best["n_right"]) == (2, 0.5, 0, 2, 0)
    assert best["side"] in ("left", "right")
    assert best["cost"] == pytest.approx(0.8 * (15 + 20 * 4 / 6 * 2))
    assert tr["leaf_cost"] == pytest.approx(40.0)
    assert tr["split"] is True  # 33.3 < 40


def test_events_at_one_position_order_end_planar_start():
    t0 = [[0.2, 0.1, 0.1], [0.5, 0.9, 0.2], [0.35, 0.5, 0.9]]   # x in [0.2, 0.5]: ends at 0.5
    t1 = [[0.5, 0.1, 0.1], [0.5, 0.9, 0.5], [0.5, 0.3, 0.9]]    # lies in x = 0.5
    t2 = [[0.5, 0.2, 0.3], [0.8, 0.7, 0.1], [0.6, 0.4, 0.8]]    # x in [0.5, 0.8]: starts at 0.5
    # Stored in an order that a stable sort by position alone would get wrong.
    mesh = geometry.soup([t2, t1, t0])
    tr = trace(mesh)
    x = F32(0.5)
    assert tr["events"][0] == [(F32(0.2), "start", 2), (x, "end", 2), (x, "planar", 1), (x, "start", 0),
                               (F32(0.8), "end", 0)]
    assert tr["groups"][0] == [(F32(0.2), 0, 0, 1), (x, 1, 1, 1), (F32(0.8), 1, 0, 0)]
    xs = candidates_on(tr, 0)
    assert [c[1:5] for c in xs] == [(F32(0.2), 0, 0, 3), (x, 1, 1, 1), (F32(0.8), 3, 0, 0)]
    for c in xs:
        assert c[5] == pytest.approx(sah_cost(*UNIT, 0, c[1], c[2] + c[3], c[4]), rel=1e-6)
        assert c[6] == pytest.approx(sah_cost(*UNIT, 0, c[1], c[2], c[3] + c[4]), rel=1e-6)


def test_terminate_when_no_plane_is_cheaper_than_a_leaf():
    small = geometry.soup([[[0.4, 0.4, 0.4], [0.6, 0.4, 0.4], [0.4, 0.6, 0.6]]])
    tr = trace(small)
    assert tr["leaf_cost"] == pytest.approx(20.0)
    # Cutting off empty space at x = 0.4: 0.8 (15 + 20 * 4.4/6) = 23.7 > 20, and no other plane
    # is cheaper: keep the leaf.
    assert tr["best"]["cost"] >= 20.0
    assert tr["split"] is False
    assert min(min(c[5], c[6]) for c in tr["candidates"]) == pytest.approx(tr["best"]["cost"])
    # A cheap traversal step makes the same cut worth it: 0.8 (1 + 20 * 4.4/6) = 12.5 < 20.
    cheap = trace(small, traversal_cost=1.0)
    assert cheap["split"] is True
    assert cheap["best"]["cost"] < 20.0
    assert cheap["best"]["cost"] == pytest.approx(min(
        sah_cost(*UNIT, c[0], c[1], c[2] + c[3], c[4], traversal_cost=1.0) for c in cheap["candidates"]), rel=1e-6)


def test_triangle_spanning_the_voxel_has_no_candidate_and_stays_a_leaf():
    tr = trace(geometry.soup([[[0, 0, 0], [1, 1, 0], [0, 1, 1]]]))
    assert tr["candidates"] == []
    assert tr["best"] is None
    assert tr["split"] is False
    assert tr["leaf_cost"] == pytest.approx(20.0)


def test_empty_bonus_applies_only_when_one_side_is_empty():
    mesh = geometry.soup([[[0.1, 0.1, 0.1], [0.3, 0.1, 0.2], [0.2, 0.3, 0.3]],
                          [[0.6, 0.5, 0.5], [0.9, 0.6, 0.7], [0.7, 0.9, 0.6]]])
    for bonus in (0.8, 0.5, 1.0):
        tr = trace(mesh, empty_bonus=bonus)
        assert tr["candidates"], "every triangle bound inside the voxel is a candidate"
        for axis, p, nl, npl, nr, c_left, c_right in tr["candidates"]:
            assert c_left == pytest.approx(sah_cost(*UNIT, axis, p, nl + npl, nr, empty_bonus=bonus), rel=1e-6)
            assert c_right == pytest.approx(sah_cost(*UNIT, axis, p, nl, nr + npl, empty_bonus=bonus), rel=1e-6)


def clip_polygon(corners, lower, upper):
    """Sutherland–Hodgman in float64: the part of a triangle inside the box, as a vertex list."""
    poly = [np.asarray(c, dtype=np.float64) for c in corners]
    for axis in range(3):
        for plane, keep in ((lower[axis], lambda x, p: x >= p), (upper[axis], lambda x, p: x <= p)):
            out = []
            for i, p in enumerate(poly):
                q = poly[(i + 1) % len(poly)]
                p_in, q_in = keep(p[axis], plane), keep(q[axis], plane)
                if p_in:
                    out.append(p)
                if p_in != q_in:
                    s = (plane - p[axis]) / (q[axis] - p[axis])
                    r = p + s * (q - p)
                    r[axis] = plane
                    out.append(r)
            poly = out
            if not poly:
                return np.zeros((0, 3))
    return np.array(poly)


def test_clipping_uses_the_part_of_the_triangle_inside_the_voxel():
    # x in [0.2, 3] sticks out of the unit voxel; inside it (x <= 1) the y extent shrinks from
    # [0.1, 0.9] to about [0.386, 0.614].
    tri = [[0.2, 0.5, 0.5], [3.0, 0.1, 0.5], [3.0, 0.9, 0.5]]
    mesh = geometry.soup([tri])
    exact = clip_polygon(geometry.corners_of(mesh)[0], *UNIT)
    lo, hi = exact.min(axis=0), exact.max(axis=0)
    assert 0.38 < lo[1] < 0.39 and 0.61 < hi[1] < 0.62
    tr = trace(mesh, clip=True)
    ys = tr["events"][1]
    assert [e[1] for e in ys] == ["start", "end"]
    # Bounds are rounded outward to float32: at most one float32 step outside the exact ones.
    assert ys[0][0] <= lo[1] and lo[1] - ys[0][0] <= np.spacing(np.float32(lo[1]))
    assert ys[1][0] >= hi[1] and ys[1][0] - hi[1] <= np.spacing(np.float32(hi[1]))
    xs = tr["events"][0]
    assert [(e[0], e[1]) for e in xs] == [(F32(0.2), "start"), (1.0, "end")]
    assert [(e[0], e[1]) for e in tr["events"][2]] == [(0.5, "planar")]
    # Without clipping the triangle's own y extent is used.
    unclipped = trace(mesh, clip=False)
    assert [(e[0], e[1]) for e in unclipped["events"][1]] == [(F32(0.1), "start"), (F32(0.9), "end")]
    assert unclipped["events"][0][0][:2] == (F32(0.2), "start")


def test_clipping_drops_a_triangle_whose_box_overlaps_but_itself_does_not():
    # Its bounding box overlaps the voxel's corner [0.9, 1]^2, the triangle itself (x + y >= 2.4) does not.
    outside = [[0.9, 1.5, 0.5], [1.5, 0.9, 0.5], [1.5, 1.5, 0.5]]
    inside = [[0.2, 0.2, 0.2], [0.4, 0.2, 0.3], [0.3, 0.4, 0.4]]
    mesh = geometry.soup([inside, outside])
    clipped = trace(mesh, clip=True)
    assert {e[2] for axis in range(3) for e in clipped["events"][axis]} == {0}
    assert clipped["leaf_cost"] == pytest.approx(20.0)
    unclipped = trace(mesh, clip=False)
    assert {e[2] for axis in range(3) for e in unclipped["events"][axis]} == {0, 1}
    assert unclipped["leaf_cost"] == pytest.approx(40.0)


# ----------------------------------------------------------------------------------------------
# Random soups: every step recomputed independently in Python.

def expected_events(corners, axis):
    events = []
    for i, c in enumerate(corners):
        lo, hi = c[:, axis].min(), c[:, axis].max()
        if lo == hi:
            events.append((float(lo), "planar", i))
        else:
            events += [(float(lo), "start", i), (float(hi), "end", i)]
    return sorted(events, key=lambda e: (e[0], TYPE_ORDER[e[1]], e[2]))


def expected_candidates(corners, axis, lower, upper):
    lo, hi = corners[:, :, axis].min(axis=1), corners[:, :, axis].max(axis=1)
    planar = lo == hi
    out = []
    for p in np.unique(np.concatenate([lo, hi])):
        if not (lower[axis] < p < upper[axis]):
            continue
        n_left = int(np.sum(~planar & (lo < p)) + np.sum(planar & (lo < p)))
        n_planar = int(np.sum(planar & (lo == p)))
        n_right = int(np.sum(~planar & (hi > p)) + np.sum(planar & (lo > p)))
        out.append((axis, float(p), n_left, n_planar, n_right))
    return out


SOUP_KINDS = st.sampled_from(["random", "grid", "planar", "sliver", "spanning"])


@given(seed=st.integers(0, 2**32 - 1), kind=SOUP_KINDS, n=st.integers(1, 40),
       traversal_cost=st.floats(0.5, 50.0), intersection_cost=st.floats(1.0, 50.0), empty_bonus=st.floats(0.1, 1.0))
def test_every_step_matches_a_python_recomputation(seed, kind, n, traversal_cost, intersection_cost, empty_bonus):
    rng = np.random.default_rng(seed)
    mesh = geometry.adversarial_soup(rng, {kind: n})
    corners = geometry.corners_of(mesh)
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    keep = area > 0
    mesh = geometry.as_mesh(mesh[0], mesh[1][keep])
    corners = corners[keep]
    if len(corners) == 0:
        return
    # The voxel is the soup's bounding box: clipping changes nothing, so the trace's events are
    # exactly the triangles' own float32 bounds.
    lower, upper = corners.min(axis=(0, 1)), corners.max(axis=(0, 1))
    costs = dict(traversal_cost=traversal_cost, intersection_cost=intersection_cost, empty_bonus=empty_bonus)
    tr = trace(mesh, (lower, upper), **costs)

    all_candidates = []
    for axis in range(3):
        events = expected_events(corners, axis)
        assert tr["events"][axis] == events, f"axis {axis}: gather/sort differ"
        groups = {}
        for pos, typ, _ in events:
            g = groups.setdefault(pos, [pos, 0, 0, 0])
            g[1 + TYPE_ORDER[typ]] += 1
        assert tr["groups"][axis] == [tuple(g) for g in groups.values()], f"axis {axis}: groups differ"
        expected = expected_candidates(corners, axis, lower, upper) if upper[axis] > lower[axis] else []
        got = candidates_on(tr, axis)
        assert [c[:5] for c in got] == expected, f"axis {axis}: swept counts differ"
        for c in got:
            assert c[5] == pytest.approx(sah_cost(lower, upper, axis, c[1], c[2] + c[3], c[4], **costs), rel=1e-6)
            assert c[6] == pytest.approx(sah_cost(lower, upper, axis, c[1], c[2], c[3] + c[4], **costs), rel=1e-6)
        all_candidates += got

    assert tr["leaf_cost"] == pytest.approx(intersection_cost * len(corners), rel=1e-6)
    if not all_candidates:
        assert tr["best"] is None and tr["split"] is False
        return
    best_cost = min(min(c[5], c[6]) for c in all_candidates)
    best = tr["best"]
    assert best["cost"] == pytest.approx(best_cost, rel=1e-12)
    # The chosen (axis, position, side) is one of the minimum-cost choices, with its counts.
    chosen = [c for c in all_candidates if c[0] == best["axis"] and c[1] == best["position"]]
    assert len(chosen) == 1
    c = chosen[0]
    assert (best["n_left"], best["n_planar"], best["n_right"]) == c[2:5]
    assert (c[5] if best["side"] == "left" else c[6]) == pytest.approx(best_cost, rel=1e-12)
    assert tr["split"] == (best["cost"] < tr["leaf_cost"])


# ----------------------------------------------------------------------------------------------
# The sort step has several paths by list length (a branch-free rank sort up to 128 events where
# the SIMD level has AVX2, else std::sort; radix sorts of 8- and 12-bit digits beyond): each one,
# at every SIMD level this CPU has, against Python's sort.

@pytest.fixture
def each_simd_level():
    before = kdcast.simd_level()
    yield kdcast.simd_levels()
    kdcast.set_simd_level(before)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 8, 9, 16, 31, 47, 48, 49, 63, 64, 65, 100, 700, 1023, 1500])
def test_sort_orders_the_events_of_every_list_length_at_every_simd_level(n, each_simd_level):
    rng = np.random.default_rng(n)
    # Grid and planar triangles share positions, so ties are ordered by type and reference too.
    mesh = geometry.adversarial_soup(rng, {"grid": n - n // 2 - n // 4, "planar": n // 4, "random": n // 2})
    corners = geometry.corners_of(mesh)
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    mesh = geometry.as_mesh(mesh[0], mesh[1][area > 0])
    corners = corners[area > 0]
    lower, upper = corners.min(axis=(0, 1)), corners.max(axis=(0, 1))
    expected = [expected_events(corners, axis) for axis in range(3)]
    for level in each_simd_level:
        kdcast.set_simd_level(level)
        tr = trace(mesh, (lower, upper))
        for axis in range(3):
            assert tr["events"][axis] == expected[axis], f"{level}, axis {axis}: sorted events differ"


def test_the_tree_is_the_same_at_every_simd_level(each_simd_level):
    rng = np.random.default_rng(7)
    mesh = geometry.adversarial_soup(rng, {"grid": 1500, "planar": 500, "random": 2000, "sliver": 200})
    trees = {}
    for level in each_simd_level:
        kdcast.set_simd_level(level)
        tree = kdcast.KdTree(*mesh, threads=1)
        stats = {k: v for k, v in tree.stats.items() if k != "build_seconds"}
        trees[level] = (stats, [a.tobytes() for a in tree.boxes()])
    first = next(iter(trees.values()))
    for level, tree in trees.items():
        assert tree == first, f"the tree built at SIMD level {level} differs"


# ----------------------------------------------------------------------------------------------
# Where the steps live.

STEP_STEMS = {"gather": r"gather", "sort": r"sort", "group": r"group", "sweep": r"sweep", "terminate": r"terminat",
              "split_plane": r"split_?plane", "classify": r"classif", "clip": r"clip"}


def test_sweep_steps_point_at_the_functions_in_the_source():
    steps = kdcast.sweep_steps()
    assert set(steps) == set(STEP_STEMS)
    ranges = {}
    for name, (path, first, last) in steps.items():
        assert not os.path.isabs(path), f"{name}: {path} must be relative to the repository root"
        full = os.path.join(REPO_ROOT, path)
        assert os.path.isfile(full), f"{name}: {path} does not exist in the repository"
        lines = open(full, encoding="utf-8").read().splitlines()
        assert 1 <= first <= last <= len(lines), f"{name}: lines {first}-{last} outside {path} ({len(lines)} lines)"
        assert last - first < len(lines) // 2, f"{name}: the range covers most of {path}"
        text = "\n".join(lines[first - 1:last])
        # A whole function whose name says what the step is: `name(` ... balanced braces.
        assert re.search(rf"\b\w*{STEP_STEMS[name]}\w*\s*\(", text, re.IGNORECASE), \
            f"{name}: no function named for the step in {path}:{first}-{last}:\n{text}"
        assert text.count("{") == text.count("}") > 0, f"{name}: {path}:{first}-{last} is not a complete function"
        ranges.setdefault(path, []).append((first, last, name))
    for path, rs in ranges.items():
        rs.sort()
        for (a_first, a_last, a), (b_first, _, b) in zip(rs, rs[1:]):
            assert a_last < b_first, f"{a} and {b} overlap in {path}"


def test_sweep_steps_come_in_the_papers_order_from_one_list():
    # kdcast.SWEEP_STEPS is read from the native list, which names each step once.
    assert kdcast.SWEEP_STEPS == tuple(kdcast.sweep_steps()) == (
        "gather", "sort", "group", "sweep", "terminate", "split_plane", "classify", "clip")


def test_sweep_step_markers_are_statements():
    # `KDCAST_STEP_BEGIN(name);` with its semicolon: without it, tools that read the source without
    # expanding macros take the marker for a function header swallowing the step's code.
    for name, (path, first, last) in kdcast.sweep_steps().items():
        lines = open(os.path.join(REPO_ROOT, path), encoding="utf-8").read().splitlines()
        assert lines[first - 1].strip() == f"KDCAST_STEP_BEGIN({name});", f"{path}:{first}: {lines[first - 1]!r}"
        assert lines[last - 1].strip() == f"KDCAST_STEP_END({name});", f"{path}:{last}: {lines[last - 1]!r}"


def ctags_functions(path):
    """{name: [line, ...]} of the functions ctags (Universal or Exuberant) tags in a C++ file."""
    try:
        out = subprocess.run(["ctags", "-f", "-", "--fields=+nK", "--language-force=C++", path],
                             capture_output=True, text=True, check=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        pytest.skip("this ctags does not write a tags file to stdout (not Universal or Exuberant ctags)")
    functions = {}
    for row in out.splitlines():
        fields = row.split("\t")
        extra = dict(f.split(":", 1) for f in fields[3:] if ":" in f)
        kind = next((f for f in fields[3:] if ":" not in f), extra.get("kind"))
        if kind in ("function", "prototype") and "line" in extra:
            functions.setdefault(fields[0], []).append((kind, int(extra["line"])))
    return functions


@pytest.mark.skipif(shutil.which("ctags") is None, reason="ctags is not installed")
def test_ctags_sees_each_step_function():
    by_path = {}
    for name, (path, first, last) in kdcast.sweep_steps().items():
        by_path.setdefault(path, []).append((name, first, last))
    for path, steps in by_path.items():
        functions = ctags_functions(os.path.join(REPO_ROOT, path))
        assert not set(functions) & {"KDCAST_STEP_BEGIN", "KDCAST_STEP_END"}, \
            f"ctags reads a step marker in {path} as a function: {functions}"
        for name, first, last in steps:
            inside = [f for f, tags in functions.items() if re.search(STEP_STEMS[name], f, re.IGNORECASE)
                      and any(kind == "function" and first <= line <= last for kind, line in tags)]
            assert inside, f"ctags finds no function for the {name} step in {path}:{first}-{last}"
