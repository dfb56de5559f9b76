"""kdcast.PRESETS: Draft / Balanced / Exact.

Exact must give the float64 reference's answer on every ray tried here: random rays, rays aimed at
triangles, and rays aimed exactly at the shared edges and vertices of closed meshes, at normal
scale and at the extremes of the robustness tests. Balanced is today's defaults; every preset's
arguments are accepted by KdTree, intersect, occluded and render.
"""
import numpy as np
import pytest

import kdcast

import geometry
from culled_reference import CulledReference
from test_extremes_scale import offset_vector
from test_leaf_size import tree_digest
from test_render import camera
from test_watertight import surface_targets


def test_the_three_presets():
    assert kdcast.PRESET_NAMES == ("draft", "balanced", "exact")
    assert set(kdcast.PRESETS) == set(kdcast.PRESET_NAMES)
    for name in kdcast.PRESET_NAMES:
        p = kdcast.preset(name)
        assert set(p) == {"build", "query", "render", "resolution_scale"}
        assert 0.0 < p["resolution_scale"] <= 1.0
    assert kdcast.preset("Draft") == kdcast.PRESETS["draft"]


def test_preset_returns_a_copy():
    p = kdcast.preset("draft")
    p["build"]["clip"] = "changed"
    assert kdcast.PRESETS["draft"]["build"]["clip"] is not "changed"  # noqa: F632


def test_unknown_preset_names_the_choices():
    with pytest.raises(ValueError, match="draft, balanced, exact"):
        kdcast.preset("fastest")


def test_balanced_is_todays_defaults():
    p = kdcast.preset("balanced")
    mesh = geometry.goal_scene(3000)
    assert tree_digest(kdcast.KdTree(*mesh, **p["build"])) == tree_digest(kdcast.KdTree(*mesh))
    assert p["query"] == {"intersector": "watertight"}
    assert p["render"] == {"intersector": "watertight", "shadow_offset": "scaled"}
    assert p["resolution_scale"] == 1.0


def test_draft_is_cheaper_to_build_and_coarser():
    mesh = geometry.goal_scene(20000)
    draft = kdcast.KdTree(*mesh, **kdcast.preset("draft")["build"])
    balanced = kdcast.KdTree(*mesh, **kdcast.preset("balanced")["build"])
    assert draft.stats["nodes"] < balanced.stats["nodes"]
    assert kdcast.preset("draft")["resolution_scale"] < 1.0


@pytest.mark.parametrize("name", ["draft", "balanced", "exact"])
def test_every_preset_queries_and_renders(name):
    p = kdcast.preset(name)
    rng = np.random.default_rng(3)
    mesh = geometry.goal_scene(2000)
    lower, upper = geometry.bounds(mesh)
    tree = kdcast.KdTree(*mesh, **p["build"])
    brute = kdcast.BruteForce(*mesh)
    o, d = geometry.rays_at_triangles(rng, mesh, 2000, lower, upper)
    hits = tree.intersect(o, d, **p["query"])
    expected = brute.intersect(o, d, **p["query"])
    np.testing.assert_array_equal(hits.triangle >= 0, expected.triangle >= 0)
    np.testing.assert_array_equal(tree.occluded(o, d, 5.0, **p["query"]), brute.occluded(o, d, 5.0, **p["query"]))

    width, height = 64, 48
    w, h = kdcast.scaled_size(width, height, p["resolution_scale"])
    view_inverse, projection_inverse = camera((0.0, -9.0, 5.0), (0.0, 0.0, 0.5), w, h)
    image, seconds = kdcast.render(kdcast.Scene(*mesh), tree, view_inverse, projection_inverse, w, h,
                                   (2.0, -3.0, 8.0), shadows=True, **p["render"])
    full = kdcast.upscale(image, width, height)
    assert full.shape == (height, width, 3) and seconds >= 0.0
    assert (full != 0.25).any(), "the scene must be in view"


# --- Exact against the float64 reference -------------------------------------------------------

def exact_hits(vertices, triangles, origins, directions):
    p = kdcast.preset("exact")
    return kdcast.KdTree(vertices, triangles, **p["build"]).intersect(origins, directions, **p["query"])


def assert_agrees_with_float64(vertices, triangles, origins, directions, closed=False):
    hits = exact_hits(vertices, triangles, origins, directions)
    tri = np.asarray(hits.triangle).astype(np.int64)
    # kdcast's own float64 linear list: the same answer on every ray, triangle included.
    brute = kdcast.BruteForce(vertices, triangles).intersect(origins, directions, intersector="float64")
    np.testing.assert_array_equal(tri, brute.triangle)
    np.testing.assert_array_equal(hits.t, brute.t)
    # The independent numpy reference (plain float64, ties to the lower index): the same hit or
    # miss on every ray, the same triangle or one hit at the same t (a shared edge or vertex).
    ref = CulledReference(vertices, triangles, origins, directions, reported=tri)
    missed = (tri >= 0) != (ref.exact_triangle >= 0)
    assert not missed.any(), f"{missed.sum()} of {len(tri)} rays disagree on hit/miss, e.g. {np.flatnonzero(missed)[:5]}"
    other = (tri >= 0) & (tri != ref.exact_triangle)
    tie = np.abs(ref.reported_t - ref.exact_t) <= 1e-9 * np.maximum(1.0, np.abs(ref.exact_t))
    wrong = other & ~tie
    assert not wrong.any(), f"{wrong.sum()} rays hit another triangle at another t, e.g. {np.flatnonzero(wrong)[:5]}"
    if closed:
        assert (tri >= 0).all(), "rays at a closed mesh's edges and vertices must all hit"


EXTREMES = [(1.0, 0.0), (1e-4, 0.0), (1e-4, 1e-2), (1.0, 1e3), (1e4, 0.0), (1e2, 1e6)]


def moved(vertices, origins, directions, scale, offset):
    shift = offset_vector(offset)
    v = (np.asarray(vertices, np.float64) * scale + shift).astype(np.float32)
    o = (np.asarray(origins, np.float64) * scale + shift).astype(np.float32)
    return v, o, (np.asarray(directions, np.float64) * scale).astype(np.float32)


@pytest.mark.parametrize("scale, offset", EXTREMES)
def test_exact_agrees_on_random_and_aimed_rays(scale, offset):
    rng = np.random.default_rng(int(scale * 7 + offset) % 1000)
    mesh = geometry.goal_scene(1500)
    lower, upper = geometry.bounds(mesh)
    o1, d1 = geometry.random_rays(rng, 1500, lower, upper)
    o2, d2 = geometry.rays_at_triangles(rng, mesh, 1500, lower, upper)
    v, o, d = moved(mesh[0], np.concatenate([o1, o2]), np.concatenate([d1, d2]), scale, offset)
    assert_agrees_with_float64(v, mesh[1], o, d)


@pytest.mark.parametrize("scale, offset", EXTREMES)
@pytest.mark.parametrize("shape", ["icosphere", "cube"])
def test_exact_agrees_on_shared_edge_and_vertex_rays(shape, scale, offset):
    mesh = geometry.icosphere(2) if shape == "icosphere" else geometry.subdivided_cube(3, (-1, -1, -1), (1, 1, 1))
    targets = surface_targets(mesh)
    rng = np.random.default_rng(11)
    origins = np.concatenate([np.zeros((len(targets), 3)),
                              np.broadcast_to(rng.uniform(-0.4, 0.4, 3), targets.shape)])
    directions = np.concatenate([targets, targets]) - origins
    v, o, d = moved(mesh[0], origins, directions, scale, offset)
    assert_agrees_with_float64(v, mesh[1], o, d, closed=True)


# --- Resolution scale --------------------------------------------------------------------------

def test_scaled_size():
    assert kdcast.scaled_size(640, 480, 1.0) == (640, 480)
    assert kdcast.scaled_size(640, 480, 0.5) == (320, 240)
    assert kdcast.scaled_size(641, 481, 0.25) == (160, 120)
    assert kdcast.scaled_size(3, 3, 0.05) == (1, 1)
    for bad in (0.0, -1.0, 1.5):
        with pytest.raises(ValueError, match="resolution_scale"):
            kdcast.scaled_size(64, 48, bad)


def test_upscale_repeats_each_pixel():
    image = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    big = kdcast.upscale(image, 6, 4)
    assert big.shape == (4, 6, 3)
    np.testing.assert_array_equal(big[::2, ::2], image)
    np.testing.assert_array_equal(big[1::2, 1::2], image)
    assert kdcast.upscale(image, 3, 2) is image
