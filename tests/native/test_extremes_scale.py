"""The same scene at scale 1e-4 … 1e4 and translated by up to 1e6, rays moved with it: kdcast
agrees with the float64 reference on hit/miss and triangle, its t error stays inside a documented
bound, and shadows far from the origin or at tiny scales have no acne.

The mesh and rays are scaled and offset in float64 and then rounded to float32, so the reference
sees exactly the coordinates kdcast stores; a disagreement comes from kdcast's arithmetic, not from
the data. Configurations where the offset is so large against the scale that float32 would erase
the mesh are left out on purpose: that is a limit of float32 input, not of the tree
(docs/robustness.md states it).

Run this file as a script to print the table of measured figures that docs/robustness.md quotes.
"""
import sys

import numpy as np
import pytest

import kdcast

import geometry
from culled_reference import CulledReference
from test_render import look_at, perspective, reference_rays

FLOAT32_EPS = 2.0 ** -24  # unit roundoff

# (scale, offset): scale 1e-4 … 1e4; offsets up to 1e6 where float32 still resolves the mesh to
# better than ~1e-2 of its size (offset / scale <= 1e6 / 1e2: ulp(1e6) = 0.0625 against a 1-unit
# sphere leaves it as coarse as a 16-step grid, the harshest case kept).
CONFIGS = [(1e-4, 0.0), (1e-4, 1e-2), (1e-2, 0.0), (1e-2, 10.0), (1.0, 0.0), (1.0, 1e3), (1.0, 1e6),
           (1e2, 1e4), (1e2, 1e6), (1e4, 0.0), (1e4, 1e6)]

# Documented limits (docs/robustness.md). Measured maxima on these configurations, in comments.
MIN_AGREEMENT = 0.9999   # hit/miss and triangle, ties at one shared edge counted as agreeing (measured: 1.0)
# |t - t_ref| <= T_ERROR_ULPS * eps * (t |d| + M) / (|d| cos), M = largest coordinate magnitude of the
# ray origin and the triangle, cos = |cos| between ray and the triangle's normal: the conditioning
# of the watertight test. Measured max 2.2.
T_ERROR_ULPS = 8.0
# Plain relative error |t - t_ref| / t_ref for hits at cos > 0.1 and t |d| above 1e-3 of the scene
# scale (measured max 1.3e-5 over all configurations).
T_RELATIVE_ERROR = 5e-5


def scene_and_rays():
    """A GOAL-like scene (floor, spheres, torus, dense sphere inside a sparse one) and 10 000 rays:
    a camera's primary rays, rays aimed at triangles and random rays, in unit-scale coordinates."""
    mesh = geometry.goal_scene(800)
    lower, upper = geometry.bounds(mesh)
    rng = np.random.default_rng(1)
    o1, d1 = geometry.camera_rays((0.0, -12.0, 5.0), (0.0, 0.0, 0.8), 100, 60)
    o2, d2 = geometry.rays_at_triangles(rng, mesh, 3000, lower, upper)
    o3, d3 = geometry.random_rays(rng, 1000, lower, upper)
    return mesh, np.concatenate([o1, o2, o3]).astype(np.float64), np.concatenate([d1, d2, d3]).astype(np.float64)


def offset_vector(offset):
    # Different per axis, so no axis is left near zero where float32 is finest.
    return np.array([offset, -0.5 * offset, 0.25 * offset])


def moved(mesh, origins, directions, scale, offset):
    shift = offset_vector(offset)
    v = (np.asarray(mesh[0], np.float64) * scale + shift).astype(np.float32)
    o = (origins * scale + shift).astype(np.float32)
    d = (directions * scale).astype(np.float32)
    return v, mesh[1], o, d


def measure(scale, offset):
    """Runs the tree on one configuration and returns (figures, reference, hits, arrays)."""
    mesh, origins, directions = scene_and_rays()
    v, f, o, d = moved(mesh, origins, directions, scale, offset)
    tree = kdcast.KdTree(v, f)
    hits = tree.intersect(o, d)
    tri = np.asarray(hits.triangle).astype(np.int64)
    t = np.asarray(hits.t, dtype=np.float64)
    ref = CulledReference(v, f, o, d, reported=tri)

    hit = tri >= 0
    same_hit = hit == (ref.exact_triangle >= 0)
    same_triangle = tri == ref.exact_triangle
    # A ray through an edge shared by two triangles hits both at the same t: either is right.
    tie = hit & (ref.exact_triangle >= 0) & ~same_triangle & (np.abs(ref.reported_t - ref.exact_t) <= ref.reported_t_tol)
    agree = same_hit & (same_triangle | tie)

    err = np.abs(t - ref.reported_t)
    dl = np.linalg.norm(d.astype(np.float64), axis=1)
    corners = v.astype(np.float64)[f]
    tri_mag = np.zeros(len(t))
    tri_mag[hit] = np.abs(corners[tri[hit]]).max(axis=(1, 2))
    magnitude = np.maximum(np.abs(o.astype(np.float64)).max(axis=1), tri_mag)
    with np.errstate(divide="ignore", invalid="ignore"):
        condition = FLOAT32_EPS * (t * dl + magnitude) / (dl * np.maximum(ref.reported_cosine, 1e-12))
        ulps = np.where(hit, err / condition, 0.0)
        relative = np.where(hit & (ref.reported_t > 0), err / ref.reported_t, 0.0)
    well_posed = hit & (ref.reported_cosine > 0.1) & (ref.reported_t * dl > 1e-3 * scale)
    figures = dict(scale=scale, offset=offset, rays=len(t), hit_fraction=float(hit.mean()),
                   hit_miss_agreement=float(same_hit.mean()), triangle_agreement=float(same_triangle.mean()),
                   agreement=float(agree.mean()), t_error_ulps=float(np.max(ulps[hit], initial=0.0)),
                   t_relative_error=float(np.max(relative[well_posed], initial=0.0)),
                   t_relative_error_all=float(np.max(relative[hit], initial=0.0)),
                   well_posed_hits=int(well_posed.sum()))
    return figures, ref, hits, (v, f, o, d, tree)


def config_id(config):
    return f"scale{config[0]:g}-offset{config[1]:g}"


@pytest.mark.parametrize("scale, offset", CONFIGS, ids=[config_id(c) for c in CONFIGS])
def test_hits_agree_with_float64_reference(scale, offset):
    figures, ref, hits, (v, f, o, d, tree) = measure(scale, offset)
    assert figures["hit_fraction"] > 0.4, "the rays must mostly hit for the comparison to mean anything"
    assert figures["hit_miss_agreement"] >= MIN_AGREEMENT, figures
    assert figures["agreement"] >= MIN_AGREEMENT, figures
    problems = ref.violations(hits.t, hits.triangle)
    assert not problems, "\n".join(problems[:10])
    assert figures["t_error_ulps"] <= T_ERROR_ULPS, figures
    assert figures["well_posed_hits"] > 2000
    assert figures["t_relative_error"] <= T_RELATIVE_ERROR, figures

    # Any-hit queries agree too, and the linear list answers bit-identically.
    occluded = np.asarray(tree.occluded(o, d, np.inf))
    assert not np.any(ref.sure_hit & ~occluded), "occluded() misses a sure hit"
    assert not np.any(occluded & ~ref.possible_hit), "occluded() reports an impossible hit"
    brute = kdcast.BruteForce(v, f).intersect(o, d)
    np.testing.assert_array_equal(brute.t, hits.t)


# ----------------------------------------------------------------------------------------------
# Shadows: a lit floor and a floating sphere, far from the origin and at tiny and huge scales.
#
# Truth comes from geometry, not from a renderer: the icosphere lies between its inscribed sphere
# (radius r_in) and its circumscribed one (radius R). A floor point whose segment to the light
# clears the circumscribed sphere by a margin is surely lit; one whose segment passes through the
# inscribed sphere's interior by a margin is surely shadowed. The sphere's own points facing the
# light (from the centre, cos > 0.3 to the light) are surely lit: nothing but the floor, below
# everything, is there to shadow them.

SPHERE_CENTRE = np.array([0.0, 0.0, 1.4])
SPHERE_RADIUS = 1.0
LIGHT = np.array([0.6, -0.4, 5.0])
EYE = np.array([0.0, -7.0, 4.5])
WIDTH, HEIGHT = 96, 72
MARGIN = 0.02  # in scene units at scale 1: far above every rounding at the configurations kept

SHADOW_CONFIGS = [(1e-4, 0.0), (1e-2, 10.0), (1.0, 0.0), (1.0, 1e4), (1e2, 1e6), (1e4, 1e6)]


def floor_and_sphere(scale, offset):
    floor = geometry.grid_patch(8, (-6.0, -6.0, 0.0), (12.0, 0.0, 0.0), (0.0, 12.0, 0.0))
    sphere = geometry.icosphere(3, SPHERE_RADIUS, SPHERE_CENTRE)
    mesh = geometry.combine(floor, sphere)
    return geometry.transformed(mesh, offset=offset_vector(offset), scale=scale), len(floor[1])


def inscribed_radius(mesh, first_sphere_triangle, centre):
    corners = geometry.corners_of(mesh)[first_sphere_triangle:]
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return float(np.min(np.abs(np.einsum("fk,fk->f", n, corners[:, 0] - centre))))


def segment_distance(points, target, centre):
    """Distance from centre to each segment points[i] -> target."""
    seg = target - points
    s = np.clip(np.einsum("nk,nk->n", centre - points, seg) / np.einsum("nk,nk->n", seg, seg), 0.0, 1.0)
    return np.linalg.norm(points + s[:, None] * seg - centre, axis=1)


def shadow_truth(scale, offset, mesh, n_floor, view_inverse, projection_inverse):
    """Per pixel: 'lit' (surely lit), 'shadow' (surely shadowed) or '' (unsure or background)."""
    shift = offset_vector(offset)
    centre = SPHERE_CENTRE * scale + shift
    light = LIGHT * scale + shift
    outer = SPHERE_RADIUS * scale
    inner = inscribed_radius(mesh, n_floor, centre)
    margin = MARGIN * scale
    o, d = reference_rays(view_inverse, projection_inverse, WIDTH, HEIGHT)
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    truth = np.full(len(o), "", dtype=object)

    # The pixel ray against the two spheres and the floor plane z = shift_z (exact in float32).
    oc = o - centre
    b = np.einsum("nk,nk->n", oc, d)
    closest = np.linalg.norm(oc - b[:, None] * d, axis=1)
    misses_sphere = closest > outer + margin
    hits_inner = closest < inner - margin
    floor_z = float(np.float32(shift[2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = (floor_z - o[:, 2]) / d[:, 2]
    p = o + t_floor[:, None] * d
    inside_floor = (t_floor > 0) & np.all(np.abs(p[:, :2] - shift[:2]) < (6.0 - MARGIN) * scale, axis=1)

    floor_pixel = misses_sphere & inside_floor
    dist = segment_distance(p, light, centre)
    truth[floor_pixel & (dist > outer + margin)] = "lit"
    truth[floor_pixel & (dist < inner - margin)] = "shadow"

    # Sphere pixels facing the light, seen through the inscribed sphere.
    t_in = -b - np.sqrt(np.maximum(inner ** 2 - closest ** 2, 0.0))
    q = o + t_in[:, None] * d
    facing = np.einsum("nk,nk->n", (q - centre) / inner, (light - q) / np.linalg.norm(light - q, axis=1, keepdims=True))
    truth[hits_inner & (facing > 0.3)] = "lit"
    return truth.reshape(HEIGHT, WIDTH)


def render_pair(scale, offset, shadow_offset="scaled"):
    mesh, n_floor = floor_and_sphere(scale, offset)
    shift = offset_vector(offset)
    view_inverse = look_at(EYE * scale + shift, SPHERE_CENTRE * scale * 0.5 + shift)
    projection_inverse = np.linalg.inv(perspective(0.9, WIDTH / HEIGHT, 0.05 * scale, 100.0 * scale))
    light = LIGHT * scale + shift
    scene, tree = kdcast.Scene(*mesh), kdcast.KdTree(*mesh)
    lit, _ = kdcast.render(scene, tree, view_inverse, projection_inverse, WIDTH, HEIGHT, light)
    shadowed, _ = kdcast.render(scene, tree, view_inverse, projection_inverse, WIDTH, HEIGHT, light, shadows=True,
                                shadow_offset=shadow_offset)
    in_shadow = (np.abs(lit - shadowed) > 1e-6).any(axis=-1)
    truth = shadow_truth(scale, offset, mesh, n_floor, view_inverse, projection_inverse)
    return truth, in_shadow


@pytest.mark.parametrize("scale, offset", SHADOW_CONFIGS, ids=[config_id(c) for c in SHADOW_CONFIGS])
def test_no_shadow_acne(scale, offset):
    truth, in_shadow = render_pair(scale, offset)
    lit = truth == "lit"
    assert lit.sum() > 0.3 * lit.size, "most pixels must be surely lit for the test to mean anything"
    acne = lit & in_shadow
    assert acne.sum() == 0, f"{acne.sum()} of {lit.sum()} surely lit pixels reported in shadow (rows, cols " \
                            f"{np.argwhere(acne)[:5].tolist()})"


# A blocker nearer to the floor than a fixed 1e-3 offset (scale 1e-4 puts the sphere 4e-5 above
# it) was skipped by the shadow ray until the offset was scaled with the scene (b6a14b2).
@pytest.mark.parametrize("scale, offset", SHADOW_CONFIGS, ids=[config_id(c) for c in SHADOW_CONFIGS])
def test_shadows_do_not_leak(scale, offset):
    truth, in_shadow = render_pair(scale, offset)
    shadow = truth == "shadow"
    assert shadow.sum() > 50, "the sphere's shadow must be in view for the test to mean anything"
    leaks = shadow & ~in_shadow
    assert leaks.sum() == 0, f"{leaks.sum()} of {shadow.sum()} surely shadowed floor pixels reported lit"


# The course's fixed offset (shadow_offset="fixed": hit point + 1e-3 along L) is what the scaled
# one replaced: far from the origin 1e-3 is below the coordinates' float32 spacing, so the shadow
# ray restarts inside the surface (acne); at scale 1e-4 it jumps over the blocker (leaks).
FAR = [(1e2, 1e6), (1e4, 1e6)]


@pytest.mark.parametrize("scale, offset", FAR, ids=[config_id(c) for c in FAR])
def test_fixed_offset_shows_acne_far_from_the_origin(scale, offset):
    truth, in_shadow = render_pair(scale, offset, shadow_offset="fixed")
    lit = truth == "lit"
    assert (lit & in_shadow).sum() > 0.5 * lit.sum()
    truth, in_shadow = render_pair(scale, offset)
    assert (lit & in_shadow).sum() == 0


def test_fixed_offset_leaks_at_tiny_scale():
    truth, in_shadow = render_pair(1e-4, 0.0, shadow_offset="fixed")
    shadow = truth == "shadow"
    assert (shadow & ~in_shadow).sum() == shadow.sum() > 50


UNIT = [(1.0, 0.0), (1e-2, 10.0)]


@pytest.mark.parametrize("scale, offset", UNIT, ids=[config_id(c) for c in UNIT])
def test_fixed_offset_is_clean_at_unit_scale(scale, offset):
    truth, in_shadow = render_pair(scale, offset, shadow_offset="fixed")
    assert (truth == "lit").sum() > 0 and ((truth == "lit") & in_shadow).sum() == 0
    assert ((truth == "shadow") & ~in_shadow).sum() == 0


def test_bad_shadow_offset_is_refused():
    mesh, _ = floor_and_sphere(1.0, 0.0)
    scene, tree = kdcast.Scene(*mesh), kdcast.KdTree(*mesh)
    view_inverse = look_at(EYE, SPHERE_CENTRE * 0.5)
    projection_inverse = np.linalg.inv(perspective(0.9, WIDTH / HEIGHT, 0.05, 100.0))
    with pytest.raises(ValueError, match="shadow_offset must be 'scaled'.*'fixed'"):
        kdcast.render(scene, tree, view_inverse, projection_inverse, 8, 8, LIGHT, shadow_offset="exact")
    with pytest.raises(TypeError, match="shadow_offset"):
        kdcast.render(scene, tree, view_inverse, projection_inverse, 8, 8, LIGHT, shadow_offset=1)


def main():
    print(f"{'scale':>8} {'offset':>8} {'rays':>6} {'hits':>6} {'hit/miss':>9} {'triangle':>9} {'w/ ties':>9} "
          f"{'t err (cond. ulps)':>19} {'rel t err':>10} {'rel t err (all)':>15}")
    for scale, offset in CONFIGS:
        f, *_ = measure(scale, offset)
        print(f"{scale:8g} {offset:8g} {f['rays']:6d} {f['hit_fraction']:6.3f} {f['hit_miss_agreement']:9.5f} "
              f"{f['triangle_agreement']:9.5f} {f['agreement']:9.5f} {f['t_error_ulps']:19.3g} "
              f"{f['t_relative_error']:10.3g} {f['t_relative_error_all']:15.3g}")
    print()
    print(f"{'offset':>7} {'scale':>8} {'offset':>8} {'sure lit':>9} {'acne':>5} {'sure shadow':>12} {'leaks':>6}")
    for shadow_offset in ("scaled", "fixed"):
        for scale, offset in SHADOW_CONFIGS:
            truth, in_shadow = render_pair(scale, offset, shadow_offset)
            lit, shadow = truth == "lit", truth == "shadow"
            print(f"{shadow_offset:>7} {scale:8g} {offset:8g} {lit.sum():9d} {(lit & in_shadow).sum():5d} "
                  f"{shadow.sum():12d} {(shadow & ~in_shadow).sum():6d}")


if __name__ == "__main__":
    sys.exit(main())
