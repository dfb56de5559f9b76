"""Fuzz target for kdcast's builder and queries: hypothesis-driven random soups with adversarial
values, bounded in time.

Each case is a mesh (adversarial soup, possibly poisoned with NaN/Inf/huge/tiny values or
out-of-range indices), a ray batch (random, axis-parallel with +-0, from triangles, possibly
poisoned), an interval and build parameters. The oracle:

* KdTree and BruteForce either both refuse the input with ValueError/TypeError, or both accept it;
  any other exception (or a crash) is a failure.
* Accepted: both answer every closest-hit and any-hit query alike (ties: the tree's triangle
  really is hit at that t), and the answers are self-consistent (no NaN t, misses at t = inf,
  hits inside [t_min, t_max]).

    python tests/fuzz/fuzz_kdcast.py --seconds 60            # fuzz for a minute
    python tests/fuzz/fuzz_kdcast.py --replay tests/fuzz/corpus
    python tests/fuzz/fuzz_kdcast.py --write-seed-corpus tests/fuzz/corpus

A failing case is shrunk by hypothesis and written as an .npz into --failures (default
$TMPDIR/kdcast-fuzz-failures); replay it with --replay FILE. The seed corpus in
tests/fuzz/corpus/ is replayed by tests/native/test_fuzz_corpus.py on every test run.
atheris (libFuzzer for Python) also installs from PyPI for Python 3.11, but it adds a dependency
and gives nothing here that hypothesis' shrinking does not, so this target does not use it.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import zlib

import numpy as np
from hypothesis import HealthCheck, given, seed as hypothesis_seed, settings, strategies as st

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "native"))

import kdcast  # noqa: E402

import geometry  # noqa: E402

ACCEPTED_ERRORS = (ValueError, TypeError)
# Values that stress validation and float32 arithmetic. Mesh poison goes anywhere; the finite
# ones must then build and answer alike in both accelerators.
SPECIAL = [np.nan, np.inf, -np.inf, 1e39, -1e39, 3.4e38, -3.4e38, 1e12, -1e12, 1e-45, -1e-45, 1e-38, 0.0, -0.0]


# ----------------------------------------------------------------------------------------------
# Cases: plain dicts of numpy arrays and JSON-able parameters, so they round-trip through .npz.

def make_case(seed: int, counts: dict, scale: float, offset: float, n_rays: int, poison: list, params: dict,
              interval: str) -> dict:
    rng = np.random.default_rng(seed)
    vertices, triangles = geometry.adversarial_soup(rng, counts, duplicates=int(rng.integers(0, 8)))
    vertices = vertices.astype(np.float64) * scale + offset
    triangles = triangles.astype(np.int64)
    kinds = rng.integers(0, 4, size=n_rays)
    o1, d1 = geometry.random_rays(rng, n_rays, (0, 0, 0), (1, 1, 1))
    o2, d2 = geometry.axis_parallel_rays(rng, n_rays)
    o3, d3 = geometry.rays_from_triangles(rng, (vertices.astype(np.float32), triangles), n_rays)
    o4, d4 = geometry.rays_at_triangles(rng, (vertices.astype(np.float32), triangles), n_rays, (0, 0, 0), (1, 1, 1))
    origins = np.choose(kinds[:, None], [o1 * scale + offset, o2 * scale + offset, o3, o4]).astype(np.float64)
    directions = np.choose(kinds[:, None], [d1, d2, d3, d4]).astype(np.float64) * scale
    directions[np.all(directions == 0, axis=1)] = (0.0, 0.0, 1.0)
    t_min, t_max = 0.0, np.inf
    if interval == "per_ray":
        t_min = np.where(rng.random(n_rays) < 0.5, 0.0, rng.uniform(0, 1.5, n_rays))
        t_max = np.where(rng.random(n_rays) < 0.3, np.inf, t_min + rng.uniform(0, 2, n_rays))
    elif interval == "closed":
        t_min, t_max = 0.5, 0.5
    elif interval == "inverted":
        t_min, t_max = 2.0, 1.0
    elif interval == "negative":
        t_min = -np.inf
    for target, position, value in poison:
        array = {"vertices": vertices, "origins": origins, "directions": directions}.get(target)
        if array is not None and array.size:
            flat = array.reshape(-1)
            flat[position % flat.size] = value
        elif target == "triangles" and triangles.size:
            triangles.reshape(-1)[position % triangles.size] = int(value)
    return dict(vertices=vertices, triangles=triangles, origins=origins, directions=directions,
                t_min=np.asarray(t_min, np.float64), t_max=np.asarray(t_max, np.float64), params=params)


POISON = st.lists(st.one_of(
    st.tuples(st.sampled_from(["vertices", "origins", "directions"]), st.integers(0, 10**6), st.sampled_from(SPECIAL)),
    st.tuples(st.just("triangles"), st.integers(0, 10**6),
              st.sampled_from([-1, -2**31, 2**31 - 1, 2**40, -2**63, 2**63 - 1, 10**6]))), max_size=2)

PARAMS = st.fixed_dictionaries({
    "traversal_cost": st.sampled_from([1.0, 15.0, 80.0]),
    "intersection_cost": st.sampled_from([1.0, 20.0, 100.0]),
    "empty_bonus": st.sampled_from([0.8, 1.0, 0.1]),
    "max_depth": st.sampled_from([None, 0, 1, 3, 8]),
    "clip": st.booleans(),
})


@st.composite
def cases(draw):
    counts = draw(st.fixed_dictionaries({k: st.integers(0, 30) for k in geometry.ADVERSARIAL_KINDS}))
    # Poison is rare: most cases must build, so the tree-vs-list comparison gets exercised.
    poison = draw(st.one_of(st.just([]), st.just([]), st.just([]), POISON))
    return make_case(seed=draw(st.integers(0, 2**32 - 1)), counts=counts,
                     scale=draw(st.sampled_from([1.0, 1e-4, 1e-2, 37.5, 1e4])),
                     offset=draw(st.sampled_from([0.0, -0.5, 100.0, 1e4])),
                     n_rays=draw(st.integers(1, 64)), poison=poison, params=draw(PARAMS),
                     interval=draw(st.sampled_from(["default", "per_ray", "closed", "inverted", "negative"])))


# ----------------------------------------------------------------------------------------------
# The oracle.

def outcome(make):
    """('ok', value) or ('refused', exception type); anything else propagates."""
    try:
        return "ok", make()
    except ACCEPTED_ERRORS as e:
        if not str(e).strip():
            raise AssertionError(f"{type(e).__name__} without a message") from e
        return "refused", type(e)


def check_sane(hits, n_triangles, t_min, t_max):
    t = np.asarray(hits.t, np.float64)
    tri = np.asarray(hits.triangle)
    assert not np.isnan(t).any(), "NaN t"
    assert np.all((tri >= -1) & (tri < n_triangles)), "triangle index out of range"
    assert np.array_equal(tri < 0, np.isinf(t)), "a miss must be t = inf and a hit finite"
    with np.errstate(over="ignore"):
        lo = np.broadcast_to(np.asarray(t_min, np.float32), t.shape)
        hi = np.broadcast_to(np.asarray(t_max, np.float32), t.shape)
    hit = tri >= 0
    assert np.all((t[hit] >= lo[hit]) & (t[hit] <= hi[hit])), "hit outside [t_min, t_max]"


def check_case(case: dict) -> None:
    v, f = case["vertices"], case["triangles"]
    o, d = case["origins"], case["directions"]
    t_min, t_max = case["t_min"], case["t_max"]
    params = case["params"]
    tree_state, tree = outcome(lambda: kdcast.KdTree(v, f, **params))
    brute_state, brute = outcome(lambda: kdcast.BruteForce(v, f))
    assert tree_state == brute_state and (tree_state == "ok" or tree is brute), \
        f"KdTree {tree_state} {tree if tree_state != 'ok' else ''} but BruteForce {brute_state}"
    if tree_state != "ok":
        return
    stats = tree.stats
    limit = params["max_depth"] if params["max_depth"] is not None else kdcast.KdTree.default_max_depth(len(f))
    assert stats["max_depth"] <= limit

    a_state, a = outcome(lambda: tree.intersect(o, d, t_min=t_min, t_max=t_max))
    b_state, b = outcome(lambda: brute.intersect(o, d, t_min=t_min, t_max=t_max))
    assert a_state == b_state, f"intersect: KdTree {a_state}, BruteForce {b_state}"
    if a_state != "ok":
        return
    check_sane(a, len(f), t_min, t_max)
    tree_tri, brute_tri = np.asarray(a.triangle), np.asarray(b.triangle)
    assert np.array_equal(tree_tri >= 0, brute_tri >= 0), \
        f"hit/miss differs on rays {np.flatnonzero((tree_tri >= 0) != (brute_tri >= 0))[:5]}"
    assert np.array_equal(np.asarray(a.t), np.asarray(b.t)), \
        f"t differs on rays {np.flatnonzero(np.asarray(a.t) != np.asarray(b.t))[:5]}"
    t_min_b = np.broadcast_to(t_min, (len(o),))
    t_max_b = np.broadcast_to(t_max, (len(o),))
    for i in np.flatnonzero(tree_tri != brute_tri):
        alone = kdcast.BruteForce(v, f[[tree_tri[i]]]).intersect(o[i:i + 1], d[i:i + 1], t_min=t_min_b[i:i + 1],
                                                                 t_max=t_max_b[i:i + 1])
        assert alone.triangle[0] == 0 and alone.t[0] == a.t[i], f"ray {i}: tie on triangle {tree_tri[i]} not real"
    occ_tree = tree.occluded(o, d, t_max, t_min=t_min)
    occ_brute = brute.occluded(o, d, t_max, t_min=t_min)
    assert np.array_equal(occ_tree, occ_brute), "occluded differs"
    assert np.array_equal(np.asarray(occ_tree), tree_tri >= 0), "occluded disagrees with intersect"


# Known, reported bugs the fuzzer steps over (like a sanitizer's suppression list) so a short CI
# run keeps looking for new ones. Each has a saved reproducer in tests/fuzz/regressions/, replayed
# by tests/native/test_fuzz_corpus.py (as a strict xfail until fixed, then as a plain regression test);
# delete the entry when the bug is fixed. --strict turns them back into failures.
KNOWN_BUGS = {}  # name -> (description, matches(case, error)); none known at present


def known_bug(case, error):
    for name, (_, matches) in KNOWN_BUGS.items():
        if matches(case, error):
            return name
    return None


# ----------------------------------------------------------------------------------------------
# Corpus files.

def save_case(case: dict, path: str) -> None:
    arrays = {k: np.asarray(case[k]) for k in ("vertices", "triangles", "origins", "directions", "t_min", "t_max")}
    np.savez_compressed(path, params=np.array(json.dumps(case["params"])), **arrays)


def load_case(path: str) -> dict:
    with np.load(path, allow_pickle=False) as z:
        case = {k: z[k] for k in ("vertices", "triangles", "origins", "directions", "t_min", "t_max")}
        case["params"] = json.loads(str(z["params"]))
    return case


def corpus_files(path: str) -> list:
    if os.path.isfile(path):
        return [path]
    return sorted(os.path.join(path, n) for n in os.listdir(path) if n.endswith(".npz"))


def seed_corpus() -> dict:
    """Hand-picked starting points: each a known hard case that must keep passing."""
    default = dict(traversal_cost=15.0, intersection_cost=20.0, empty_bonus=0.8, max_depth=None, clip=True)
    zero = dict(kinds={k: 0 for k in geometry.ADVERSARIAL_KINDS})

    def kinds(**n):
        return {**zero["kinds"], **n}
    corpus = {
        "random_soup": make_case(1, kinds(random=30), 1.0, 0.0, 64, [], default, "default"),
        "planar_grid_axis_rays": make_case(2, kinds(planar=25, grid=25), 1.0, 0.0, 64, [], default, "per_ray"),
        "slivers_far": make_case(3, kinds(sliver=30), 1e4, 1e4, 64, [], default, "default"),
        "degenerate_only": make_case(4, kinds(degenerate=30), 1.0, 0.0, 32, [], default, "default"),
        "spanning_tiny_scale": make_case(5, kinds(spanning=20, random=10), 1e-4, -0.5, 48, [], default, "closed"),
        "everything_no_clip": make_case(6, kinds(**{k: 12 for k in geometry.ADVERSARIAL_KINDS}), 37.5, 100.0, 64, [],
                                        dict(default, clip=False, traversal_cost=1.0), "negative"),
        "inverted_interval": make_case(7, kinds(grid=20), 1.0, 0.0, 16, [], default, "inverted"),
        "max_depth_zero": make_case(8, kinds(random=20, planar=20), 1.0, 0.0, 32, [], dict(default, max_depth=0),
                                    "default"),
        "nan_vertex": make_case(9, kinds(random=10), 1.0, 0.0, 8, [("vertices", 17, np.nan)], default, "default"),
        "inf_origin": make_case(10, kinds(random=10), 1.0, 0.0, 8, [("origins", 4, -np.inf)], default, "default"),
        "denormal_direction": make_case(11, kinds(random=10), 1.0, 0.0, 8, [("directions", 2, 1e-45)], default,
                                        "default"),
        "index_out_of_range": make_case(12, kinds(random=10), 1.0, 0.0, 8, [("triangles", 5, 2**40)], default,
                                        "default"),
        "negative_index": make_case(13, kinds(grid=10), 1.0, 0.0, 8, [("triangles", 0, -1)], default, "default"),
        "huge_vertex": make_case(14, kinds(random=10), 1.0, 0.0, 16, [("vertices", 3, 1e12)], default, "default"),
        "empty_mesh": make_case(15, zero["kinds"], 1.0, 0.0, 8, [], default, "default"),
    }
    return corpus


# ----------------------------------------------------------------------------------------------
# Driver.

def fuzz(seconds: float, start_seed: int, failures: str, batch: int = 25, verbose: bool = True,
         strict: bool = False) -> dict:
    """Runs hypothesis batches with consecutive seeds until `seconds` have passed. Returns
    {"cases": tried, "known": {bug name: count}}; raises on the first (shrunk) failure after
    saving it."""
    deadline = time.monotonic() + seconds
    tried = 0
    index = 0
    known = {}
    while time.monotonic() < deadline:
        @hypothesis_seed(start_seed + index)
        @settings(max_examples=batch, deadline=None, database=None, derandomize=False, print_blob=True,
                  suppress_health_check=list(HealthCheck))
        @given(case=cases())
        def run(case):
            try:
                check_case(case)
            except AssertionError as error:
                name = None if strict else known_bug(case, error)
                if name is None:
                    # Hypothesis replays the shrunk example last, so the file ends up holding it.
                    os.makedirs(failures, exist_ok=True)
                    kind = zlib.crc32(str(error).split("\n")[0].encode()) % 10000
                    path = os.path.join(failures, f"failure-seed{start_seed + index}-{kind:04d}.npz")
                    save_case(case, path)
                    saved.add(path)
                    raise
                known[name] = known.get(name, 0) + 1

        saved = set()
        try:
            run()
        except BaseException:
            for path in sorted(saved):
                print(f"fuzz: failing case saved to {path} (replay with --replay {path})", file=sys.stderr)
            raise
        tried += batch
        index += 1
    if verbose:
        print(f"fuzz: {tried} cases in {seconds:g} s (seeds {start_seed}..{start_seed + index - 1}), no new failure")
        for name, count in known.items():
            print(f"fuzz: known bug {name!r} met {count} times: {KNOWN_BUGS[name][0]}")
    return {"cases": tried, "known": known}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="time budget for fuzzing")
    parser.add_argument("--seed", type=int, default=0, help="first hypothesis seed (each batch takes the next)")
    parser.add_argument("--failures", default=os.path.join(tempfile.gettempdir(), "kdcast-fuzz-failures"),
                        help="where failing cases are saved")
    parser.add_argument("--strict", action="store_true", help="fail on the known bugs too")
    parser.add_argument("--known-bug", metavar="NPZ", help="check one saved minimal reproducer "
                        "(vertices, o, d: one ray, t_min = -inf) and say whether KdTree and BruteForce agree")
    parser.add_argument("--replay", help="a corpus directory or one .npz file to check instead of fuzzing")
    parser.add_argument("--write-seed-corpus", metavar="DIR", help="(re)write the seed corpus into DIR and exit")
    args = parser.parse_args(argv)
    if args.write_seed_corpus:
        os.makedirs(args.write_seed_corpus, exist_ok=True)
        for name, case in seed_corpus().items():
            save_case(case, os.path.join(args.write_seed_corpus, f"{name}.npz"))
        print(f"fuzz: wrote {len(seed_corpus())} seed cases to {args.write_seed_corpus}")
        return 0
    if args.known_bug:
        with np.load(args.known_bug) as z:
            v, o, d = z["vertices"], z["o"], z["d"]
        f = np.arange(len(v)).reshape(-1, 3)
        tree = kdcast.KdTree(v, f, traversal_cost=1.0, intersection_cost=1.0).intersect(o, d, t_min=-np.inf)
        brute = kdcast.BruteForce(v, f).intersect(o, d, t_min=-np.inf)
        print(f"KdTree t={tree.t[0]!r} triangle {tree.triangle[0]}; BruteForce t={brute.t[0]!r} triangle {brute.triangle[0]}")
        return 0 if tree.t[0] == brute.t[0] else 1
    if args.replay:
        for path in corpus_files(args.replay):
            check_case(load_case(path))
            print(f"ok  {path}")
        return 0
    fuzz(args.seconds, args.seed, args.failures, strict=args.strict)
    return 0


if __name__ == "__main__":
    sys.exit(main())
