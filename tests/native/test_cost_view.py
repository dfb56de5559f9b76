"""The renderer's cost view: kdcast.render(..., shading="cost", cost=..., return_counts=True).

Each pixel's counts must be what KdTree.intersect(..., stats=True) counts for the same primary
ray (kdcast.camera_rays gives the renderer's rays), 0 outside the region; each colour the colour
map's entry for the pixel's value on the range reported; the range 0 .. numpy's 99th percentile
unless given; the statistics numpy's over the region; and all of it the same for any thread count
and SIMD level.
"""
import numpy as np
import pytest

import kdcast

import geometry
from test_render import camera

WIDTH, HEIGHT = 48, 36
LIGHT = (3.0, -6.0, 9.0)


@pytest.fixture(scope="module")
def goal():
    mesh = geometry.goal_scene(3000)
    view_inverse, projection_inverse = camera((0.0, -9.0, 4.0), (0.0, 0.0, 0.8), WIDTH, HEIGHT)
    return mesh, kdcast.Scene(*mesh), kdcast.KdTree(*mesh), view_inverse, projection_inverse


def render(goal, accel=None, **arguments):
    mesh, scene, tree, view_inverse, projection_inverse = goal
    return kdcast.render(scene, tree if accel is None else accel, view_inverse, projection_inverse, WIDTH,
                         HEIGHT, LIGHT, **arguments)


def ray_counts(goal, accel=None):
    """(3, HEIGHT, WIDTH) counts of the renderer's primary rays, traced by intersect(stats=True)."""
    mesh, _, tree, view_inverse, projection_inverse = goal
    origins, directions = kdcast.camera_rays(view_inverse, projection_inverse, WIDTH, HEIGHT)
    _, counts = (tree if accel is None else accel).intersect(origins.reshape(-1, 3), directions.reshape(-1, 3),
                                                             stats=True)
    return np.stack([np.asarray(c).reshape(HEIGHT, WIDTH) for c in (counts.nodes, counts.leaves, counts.tests)])


def stacked(counts):
    return np.stack([counts.nodes, counts.leaves, counts.tests])


def expected_colours(values, low, high):
    table = kdcast.cost_colour_map()
    index = np.clip(np.floor(256 * (values - low) / (high - low)), 0, 255).astype(int)
    return table[index]


def test_camera_rays_are_the_render_rays(goal):
    mesh, _, tree, view_inverse, projection_inverse = goal
    origins, directions = kdcast.camera_rays(view_inverse, projection_inverse, WIDTH, HEIGHT)
    assert origins.shape == directions.shape == (HEIGHT, WIDTH, 3) and origins.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(directions, axis=-1), 1.0, rtol=1e-6)
    # Their closest hits give the simple shading's hit / miss pattern.
    hits = tree.intersect(origins.reshape(-1, 3), directions.reshape(-1, 3))
    image, _ = render(goal)
    background = np.all(image == 0.25, axis=-1)
    np.testing.assert_array_equal(background, (np.asarray(hits.triangle) < 0).reshape(HEIGHT, WIDTH))


@pytest.mark.parametrize("accel_kind", ["kdtree", "brute"])
def test_each_pixel_counts_its_primary_ray(goal, accel_kind):
    accel = kdcast.BruteForce(*goal[0]) if accel_kind == "brute" else None
    _, _, counts = render(goal, accel, shading="cost", return_counts=True)
    want = ray_counts(goal, accel)
    np.testing.assert_array_equal(stacked(counts), want)
    for array in (counts.nodes, counts.leaves, counts.tests):
        assert array.dtype == np.uint32 and array.shape == (HEIGHT, WIDTH)
    assert counts.region == (0, 0, WIDTH, HEIGHT)
    if accel_kind == "kdtree":
        assert (counts.nodes == 0).any() and (counts.nodes > 0).any()  # the camera sees sky and scene


@pytest.mark.parametrize("cost", ["nodes", "leaves", "tests", "sah"])
def test_colours_are_the_colour_map_over_the_robust_range(goal, cost):
    image, _, counts = render(goal, shading="cost", cost=cost, return_counts=True)
    tree = goal[2]
    k_t, k_i = tree.stats["traversal_cost"], tree.stats["intersection_cost"]
    assert (counts.traversal_cost, counts.intersection_cost) == (k_t, k_i)
    nodes, leaves, tests = (a.astype(np.float64) for a in stacked(counts))
    values = {"nodes": nodes, "leaves": leaves, "tests": tests, "sah": k_t * nodes + k_i * tests}[cost]
    np.testing.assert_array_equal(counts.values(), values)
    np.testing.assert_array_equal(counts.values(cost), values)
    assert counts.cost == cost
    low, high = counts.cost_range
    assert low == 0.0 and high == np.percentile(values, 99)
    assert high < values.max()  # the robust top leaves the worst pixels out
    np.testing.assert_array_equal(image, expected_colours(values, low, high))
    # Reading the legend: the darkest colour is 0, the brightest the range's top or more.
    table = kdcast.cost_colour_map()
    np.testing.assert_array_equal(image[values == 0], np.broadcast_to(table[0], image[values == 0].shape))
    np.testing.assert_array_equal(image[values >= high], np.broadcast_to(table[-1], image[values >= high].shape))


def test_a_given_range_is_used(goal):
    _, _, counts = render(goal, shading="cost", cost="tests", return_counts=True)
    values = counts.tests.astype(np.float64)
    for given, (low, high) in ((5, (0.0, 5.0)), (2.5, (0.0, 2.5)), ((1, 4), (1.0, 4.0)), (np.float32(3), (0.0, 3.0))):
        image, _, counts = render(goal, shading="cost", cost="tests", cost_range=given, return_counts=True)
        assert counts.cost_range == (low, high)
        np.testing.assert_array_equal(image, expected_colours(values, low, high))
    # Without return_counts the image is the same.
    image, seconds = render(goal, shading="cost", cost="tests", cost_range=(1, 4))
    np.testing.assert_array_equal(image, expected_colours(values, 1.0, 4.0))
    assert seconds > 0


def test_a_region_counts_only_its_pixels(goal):
    region = (10, 5, 37, 30)
    image, _, counts = render(goal, shading="cost", region=region, return_counts=True)
    want = ray_counts(goal)
    inside = np.zeros((HEIGHT, WIDTH), bool)
    inside[5:30, 10:37] = True
    np.testing.assert_array_equal(stacked(counts)[:, inside], want[:, inside])
    np.testing.assert_array_equal(stacked(counts)[:, ~inside], 0)
    assert (image[~inside] == 0.25).all()  # outside: the background, as in every shading
    values = counts.nodes[inside].astype(np.float64)
    assert counts.cost_range == (0.0, np.percentile(values, 99))
    stats = counts.statistics
    assert stats["pixels"] == inside.sum()
    assert stats["entered"] == np.count_nonzero((counts.nodes + counts.leaves)[inside])
    assert stats["nodes"]["mean"] == pytest.approx(values.mean(), rel=1e-12)
    assert stats["nodes"]["p99"] == np.percentile(values, 99)
    assert stats["nodes"]["max"] == values.max()
    entered = (counts.nodes + counts.leaves)[inside] > 0
    sah = counts.values("sah")[inside]
    assert stats["sah"]["mean_entered"] == pytest.approx(sah[entered].mean(), rel=1e-12)
    assert stats["sah"]["mean"] == pytest.approx(sah.mean(), rel=1e-12)
    assert set(stats) == {"pixels", "entered", "nodes", "leaves", "tests", "sah"}


def test_the_cost_image_is_reproducible(goal):
    first_image, _, first = render(goal, shading="cost", cost="sah", threads=1, return_counts=True)
    before = kdcast.simd_level()
    try:
        for level in kdcast.simd_levels():
            kdcast.set_simd_level(level)
            for threads in (1, 2, 5):
                image, _, counts = render(goal, shading="cost", cost="sah", threads=threads, return_counts=True)
                np.testing.assert_array_equal(image, first_image)
                np.testing.assert_array_equal(stacked(counts), stacked(first))
                assert counts.cost_range == first.cost_range
    finally:
        kdcast.set_simd_level(before)


def test_other_shadings_keep_their_image_and_can_count_too(goal):
    for shading in ("simple", "brdf"):
        plain = render(goal, shading=shading)
        assert len(plain) == 2  # (image, seconds), as before
        image, _, counts = render(goal, shading=shading, return_counts=True)
        np.testing.assert_array_equal(image, plain[0])
        np.testing.assert_array_equal(stacked(counts), ray_counts(goal))


def test_shadow_rays_count_only_when_asked_for(goal):
    _, _, primary = render(goal, shading="cost", return_counts=True)
    _, _, with_shadows = render(goal, shading="cost", shadows=True, return_counts=True)
    _, _, simple_shadows = render(goal, shading="simple", shadows=True, return_counts=True)
    np.testing.assert_array_equal(stacked(with_shadows), stacked(simple_shadows))
    hit = np.asarray(goal[2].intersect(*(a.reshape(-1, 3) for a in kdcast.camera_rays(*goal[3:], WIDTH, HEIGHT)))
                     .triangle).reshape(HEIGHT, WIDTH) >= 0
    extra = stacked(with_shadows).astype(np.int64) - stacked(primary)
    assert (extra >= 0).all()
    np.testing.assert_array_equal(extra[:, ~hit], 0)  # a miss has no shadow ray
    assert (extra[0][hit] > 0).mean() > 0.5  # most shadow rays toward the light cross the tree


def test_the_colour_map_is_viridis():
    table = kdcast.cost_colour_map()
    assert table.shape == (256, 3) and table.dtype == np.float32
    assert ((table >= 0) & (table <= 1)).all()
    # Perceptually ordered: lightness rises monotonically from dark purple to yellow.
    luminance = table @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    assert (np.diff(luminance) > 0).all()
    matplotlib = pytest.importorskip("matplotlib")
    np.testing.assert_allclose(table, np.asarray(matplotlib.colormaps["viridis"].colors), atol=5e-7)


@pytest.mark.parametrize("arguments, error, match", [
    (dict(shading="cost", cost="foo"), ValueError, "cost must be 'nodes', 'leaves', 'tests' or 'sah'"),
    (dict(shading="cost", cost=3), TypeError, "cost must be"),
    (dict(shading="costs"), ValueError, "shading must be 'simple', 'brdf' or 'cost'"),
    (dict(shading="cost", return_counts=1), TypeError, "return_counts must be True or False"),
    (dict(shading="cost", return_counts=None), TypeError, "return_counts must be True or False"),
    (dict(shading="cost", cost_range=(3, 1)), ValueError, "cost_range must be finite with low < high"),
    (dict(shading="cost", cost_range=0), ValueError, "cost_range must be finite with low < high"),
    (dict(shading="cost", cost_range=float("nan")), ValueError, "cost_range"),
    (dict(shading="cost", cost_range=(0, float("inf"))), ValueError, "cost_range"),
    (dict(shading="cost", cost_range="10"), TypeError, "cost_range"),
    (dict(shading="cost", cost_range=(1, 2, 3)), TypeError, "cost_range"),
    (dict(shading="cost", cost_range=(True, 2)), TypeError, "cost_range low must be a number"),
])
def test_bad_arguments_are_clear_errors(goal, arguments, error, match):
    with pytest.raises(error, match=match):
        render(goal, **arguments)
