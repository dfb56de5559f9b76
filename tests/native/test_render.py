"""kdcast.Scene / kdcast.render against a float64 numpy re-implementation of the course's camera,
ray casting and each lighting formula, plus kd-tree vs brute-force images, shadow acne far from
the origin, progress / cancel, and argument validation.

The numpy side follows the issue text, not the C++: NDC of the pixel centre, unprojection at
Z = -1 through ViewInverse · ProjectionInverse, Möller–Trumbore closest hit, then the formulas.
Pixels whose ray passes within rounding distance of a triangle edge may go either way in float32
and are left out of the comparison (they are few, and counted).
"""
import math
import os
import signal
import threading
import time

import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast
from geometry import combine, grid_patch, soup, torus, uv_sphere

BACKGROUND = 0.25
AMBIENT = 0.5            # Ia, and the simple model's constant term
LIGHT_INTENSITY = 3.0    # Ii
DEFAULT_DIFFUSE = 0.8
EDGE_MARGIN = 1e-4       # barycentric distance to an edge treated as "either way"


# ---------------------------------------------------------------------------------------------
# Cameras, the way Blender hands them over: camera-to-world (view inverse) and projection inverse.

def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """View inverse (camera-to-world) of a camera at eye looking at target; the camera looks
    down its -Z with +Y up, as in Blender and OpenGL."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = s, u, -f, eye
    return m


def perspective(fov_y, aspect, near, far):
    t = 1.0 / math.tan(fov_y / 2.0)
    return np.array([[t / aspect, 0, 0, 0], [0, t, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2.0 * far * near / (far - near)],
                     [0, 0, -1, 0]], dtype=np.float64)


def orthographic(half_width, half_height, near, far):
    return np.array([[1.0 / half_width, 0, 0, 0], [0, 1.0 / half_height, 0, 0],
                     [0, 0, -2.0 / (far - near), -(far + near) / (far - near)], [0, 0, 0, 1]], dtype=np.float64)


def camera(eye, target, width, height, fov=0.9, ortho=None):
    proj = orthographic(ortho * width / height, ortho, 0.1, 100.0) if ortho else perspective(fov, width / height, 0.1, 100.0)
    return look_at(eye, target), np.linalg.inv(proj)


# ---------------------------------------------------------------------------------------------
# The numpy reference.

def reference_rays(view_inverse, projection_inverse, width, height):
    """Per pixel (height, width) origins and unit directions, rounded to float32 as kdcast stores them."""
    m = view_inverse @ projection_inverse
    i, j = np.meshgrid(np.arange(width), np.arange(height))  # j = row, counted from the bottom
    ndc = np.stack([2.0 * (i + 0.5) / width - 1.0, 2.0 * (j + 0.5) / height - 1.0], -1)

    def unproject(z):
        h = np.concatenate([ndc, np.full(ndc.shape[:2] + (1,), z), np.ones(ndc.shape[:2] + (1,))], -1) @ m.T
        return h[..., :3] / h[..., 3:]

    near = unproject(-1.0)
    if np.allclose(np.linalg.inv(projection_inverse)[3], [0, 0, 0, 1]):
        origins, directions = near, unproject(1.0) - near
    else:
        eye = view_inverse @ np.array([0.0, 0.0, 0.0, 1.0])
        origins = np.broadcast_to(eye[:3] / eye[3], near.shape)
        directions = near - origins
    directions = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    f32 = lambda a: np.asarray(a, dtype=np.float32).astype(np.float64)  # noqa: E731
    return f32(origins), f32(directions)


def moller_trumbore(origins, directions, corners, t_max=None):
    """Closest hit of (N, 3) rays on (F, 3, 3) triangles in float64: t, triangle (-1 on miss), u, v,
    and whether some triangle's edge passes within EDGE_MARGIN (barycentric) of the ray."""
    p0, p1, p2 = corners[:, 0], corners[:, 1], corners[:, 2]
    e1, e2 = p1 - p0, p2 - p0
    pvec = np.cross(directions[:, None, :], e2[None])
    det = np.einsum("fk,nfk->nf", e1, pvec)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tvec = origins[:, None, :] - p0[None]
        u = np.einsum("nfk,nfk->nf", tvec, pvec) * inv
        qvec = np.cross(tvec, e1[None])
        v = np.einsum("nk,nfk->nf", directions, qvec) * inv
        t = np.einsum("fk,nfk->nf", e2, qvec) * inv
    ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0)
    if t_max is not None:
        ok &= t <= t_max[:, None]
    b = np.stack([1 - u - v, u, v], -1)
    near_edge = ((det != 0) & (t > 0) & (np.abs(b) < EDGE_MARGIN).any(-1) & (b > -EDGE_MARGIN).all(-1)).any(1)
    tt = np.where(ok, t, np.inf)
    tri = np.argmin(tt, axis=1)
    rows = np.arange(len(origins))
    hit_t = tt[rows, tri]
    hit = np.isfinite(hit_t)
    return hit_t, np.where(hit, tri, -1), u[rows, tri], v[rows, tri], near_edge


def normalize(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def reference_render(vertices, triangles, view_inverse, projection_inverse, width, height, light, *,
                     shading="simple", shadows=False, triangle_object=None, diffuse=None, specular=None,
                     shininess=None, vertex_normals=None):
    """(image (H, W, 3), uncertain (H, W) bool) by the issue's formulas, all in float64."""
    v = np.asarray(vertices, dtype=np.float32).astype(np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    corners = v[t]
    f = len(t)
    obj = np.zeros(f, dtype=np.int64) if triangle_object is None else np.asarray(triangle_object)
    n_obj = int(obj.max()) + 1 if f else 1
    kd = np.full((n_obj, 3), DEFAULT_DIFFUSE) if diffuse is None else np.asarray(diffuse, dtype=np.float32).astype(np.float64)
    ks = np.full((n_obj, 3), 0.04) if specular is None else np.asarray(specular, dtype=np.float32).astype(np.float64)
    alpha = np.full(n_obj, 32.0) if shininess is None else np.asarray(shininess, dtype=np.float32).astype(np.float64)
    light = np.asarray(light, dtype=np.float64)

    o, d = reference_rays(view_inverse, projection_inverse, width, height)
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    ht, tri, u, vv, uncertain = moller_trumbore(o, d, corners)
    image = np.full((len(o), 3), BACKGROUND)
    hit = tri >= 0
    k = tri[hit]
    uh, vh = u[hit][:, None], vv[hit][:, None]
    p = corners[k, 0] * (1 - uh - vh) + corners[k, 1] * uh + corners[k, 2] * vh
    ng = normalize(np.cross(corners[k, 2] - corners[k, 0], corners[k, 1] - corners[k, 0]))
    if vertex_normals is not None:
        vn = np.asarray(vertex_normals, dtype=np.float32).astype(np.float64)[t[k]]
        n = normalize(vn[:, 0] * (1 - uh - vh) + vn[:, 1] * uh + vn[:, 2] * vh)
    else:
        n = ng
    to_light = light - p
    l = normalize(to_light)
    material = obj[k]

    dark = np.zeros(len(k), dtype=bool)
    if shadows:
        # Occluders strictly between the hit point and the light (the hit's own triangle excluded,
        # as any robust offset must achieve); rays skimming an occluder's edge are uncertain.
        dist = np.linalg.norm(to_light, axis=1)
        occ_t, occ_tri, _, _, occ_edge = moller_trumbore(p + l * 1e-6, l, corners, t_max=dist * (1 - 1e-9))
        dark = occ_tri >= 0
        own = occ_tri == k
        if own.any():  # re-test without the own triangle
            mask = np.ones(len(corners), dtype=bool)
            for i in np.nonzero(own)[0]:
                mask[:] = True
                mask[k[i]] = False
                _, tri_i, _, _, _ = moller_trumbore((p[i] + l[i] * 1e-6)[None], l[i][None], corners[mask],
                                                    t_max=np.array([dist[i]]))
                dark[i] = tri_i[0] >= 0
        unc = uncertain[hit]
        unc |= occ_edge
        uncertain[hit] = unc

    if shading == "simple":
        lit = np.where(dark, 0.0, np.abs(np.einsum("ij,ij->i", n, l)))
        colour = (AMBIENT + lit)[:, None] * kd[material]
    else:
        view = -d[hit]
        n = np.where((np.einsum("ij,ij->i", n, view) < 0)[:, None], -n, n)
        nl = np.maximum(0.0, np.einsum("ij,ij->i", n, l))
        nl = np.where(dark, 0.0, nl)
        h = normalize(l + view)
        lh = np.maximum(0.0, np.einsum("ij,ij->i", l, h))
        hn = np.maximum(0.0, np.einsum("ij,ij->i", h, n))
        a = alpha[material]
        dist_term = (a + 2) / (2 * math.pi) * hn ** a
        fresnel = ks[material] + (1 - ks[material]) * ((1 - lh) ** 5)[:, None]
        spec = fresnel * (dist_term / (4 * lh * lh))[:, None]
        brdf = kd[material] / math.pi + spec
        colour = AMBIENT * kd[material] + LIGHT_INTENSITY * nl[:, None] * brdf
    image[hit] = colour
    return image.reshape(height, width, 3), uncertain.reshape(height, width)


def assert_matches_reference(image, expected, uncertain, max_uncertain=0.05):
    assert image.shape == expected.shape and image.dtype == np.float32
    assert uncertain.mean() <= max_uncertain, "test scene has too many edge pixels to be meaningful"
    sure = ~uncertain
    np.testing.assert_allclose(image[sure], expected[sure], rtol=1e-4, atol=2e-5)


def render(scene, accel, cam, width, height, light, **kw):
    image, seconds = kdcast.render(scene, accel, cam[0], cam[1], width, height, light, **kw)
    assert seconds >= 0.0
    return image


# ---------------------------------------------------------------------------------------------
# Scenes.

ONE_TRIANGLE = (np.array([[-1.0, -1.0, 0.0], [1.2, -0.8, 0.1], [-0.2, 1.3, -0.2]], dtype=np.float32),
                np.array([[0, 1, 2]], dtype=np.int32))


def two_facing_triangles():
    """Two triangles facing each other across x = 0, seen from the side, the light between them:
    each is lit on the face that points at the other."""
    return soup([[[-1, -1, -1], [-1, 1, -1], [-1.2, 0, 1]], [[1, -1, -1], [1.1, 0, 1], [1, 1, -1]]])


def floor_and_blocker(offset=(0.0, 0.0, 0.0)):
    floor = grid_patch(4, (-4.0, -4.0, 0.0), (8.0, 0.0, 0.0), (0.0, 8.0, 0.0))
    blocker = soup([[[-1, -1, 1.5], [1.2, -0.8, 1.5], [0, 1.1, 1.6]]])
    v, t = combine(floor, blocker)
    return (v.astype(np.float64) + offset).astype(np.float32), t


def many_objects():
    """Spheres and tori with distinct materials on a floor, for kd-tree vs brute-force images."""
    parts = [grid_patch(6, (-4.0, -4.0, 0.0), (8.0, 0.0, 0.0), (0.0, 8.0, 0.0)),
             uv_sphere(16, 8, 0.9, (-1.5, 0.0, 0.9)), uv_sphere(12, 6, 0.5, (1.2, -1.2, 0.5)),
             torus(16, 8, 0.8, 0.25, (1.0, 1.3, 0.4)), uv_sphere(10, 5, 0.3, (0.0, -2.2, 1.4))]
    objects = np.concatenate([np.full(len(p[1]), i) for i, p in enumerate(parts)])
    v, t = combine(*parts)
    rng = np.random.default_rng(5)
    n = len(parts)
    return v, t, objects, rng.uniform(0.1, 1.0, (n, 3)), rng.uniform(0.0, 0.6, (n, 3)), rng.uniform(1, 80, n)


def smooth_normals_of(vertices, triangles):
    """Area-weighted vertex normals, as Blender's smooth shading would give."""
    v = vertices.astype(np.float64)
    c = v[triangles]
    face = np.cross(c[:, 2] - c[:, 0], c[:, 1] - c[:, 0])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, triangles[:, k], face)
    return normalize(n + 1e-30)


# ---------------------------------------------------------------------------------------------
# Formulas against numpy.

@pytest.mark.parametrize("shading", ["simple", "brdf"])
@pytest.mark.parametrize("ortho", [None, 1.6])
def test_one_triangle_matches_numpy(shading, ortho):
    v, t = ONE_TRIANGLE
    cam = camera((0.3, -2.5, 3.0), (0, 0, 0), 48, 40, ortho=ortho)
    light = (1.0, -1.0, 2.0)
    scene = kdcast.Scene(v, t, object_specular=[[0.3, 0.2, 0.1]], object_roughness=[20.0])
    image = render(scene, kdcast.KdTree(v, t), cam, 48, 40, light, shading=shading)
    expected, uncertain = reference_render(v, t, *cam, 48, 40, light, shading=shading,
                                           specular=[[0.3, 0.2, 0.1]], shininess=[20.0])
    assert (expected != BACKGROUND).any() and (expected == BACKGROUND).any()
    assert_matches_reference(image, expected, uncertain)


@pytest.mark.parametrize("shading", ["simple", "brdf"])
def test_two_facing_triangles_match_numpy(shading):
    v, t = two_facing_triangles()
    cam = camera((0.0, -4.0, 0.5), (0, 0, 0), 64, 32)
    light = (0.0, 0.5, 0.3)
    scene = kdcast.Scene(v, t, triangle_object=[0, 1], object_diffuse=[[0.9, 0.2, 0.1], [0.1, 0.3, 0.9]],
                         object_specular=[[0.5, 0.5, 0.5], [0.05, 0.05, 0.05]], object_roughness=[8.0, 60.0])
    image = render(scene, kdcast.BruteForce(v, t), cam, 64, 32, light, shading=shading)
    expected, uncertain = reference_render(v, t, *cam, 64, 32, light, shading=shading, triangle_object=[0, 1],
                                           diffuse=[[0.9, 0.2, 0.1], [0.1, 0.3, 0.9]],
                                           specular=[[0.5, 0.5, 0.5], [0.05, 0.05, 0.05]], shininess=[8.0, 60.0])
    assert_matches_reference(image, expected, uncertain)


def test_simple_formula_values_by_hand():
    """A triangle facing the camera head on with the light behind the camera: N·L = 1 at the
    centre pixel, so the colour is (0.5 + 1) · Kd exactly; the corner pixel misses."""
    v = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], dtype=np.float32)
    t = np.array([[0, 1, 2]])
    cam = look_at((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), np.linalg.inv(orthographic(2.0, 2.0, 0.1, 10))
    scene = kdcast.Scene(v, t, object_diffuse=[[0.2, 0.4, 0.6]])
    image = render(scene, kdcast.KdTree(v, t), cam, 9, 9, (0, 0, 50))
    np.testing.assert_allclose(image[4, 4], 1.5 * np.array([0.2, 0.4, 0.6]), rtol=1e-5)
    np.testing.assert_array_equal(image[0, 0], [BACKGROUND] * 3)
    np.testing.assert_array_equal(image[8, 8], [BACKGROUND] * 3)
    # Row 0 is the bottom: the triangle's wide base is at the bottom, its apex at the top.
    hit_per_row = (image != BACKGROUND).all(axis=-1).sum(axis=1)
    assert hit_per_row[1] == 0 and hit_per_row[7] == 0
    assert hit_per_row[2] > hit_per_row[6] > 0


def test_winding_does_not_matter():
    """Both faces are lit (simple) and a normal facing away from the eye is flipped (brdf)."""
    v, t = ONE_TRIANGLE
    flipped = t[:, ::-1].copy()
    cam = camera((0.3, -2.5, 3.0), (0, 0, 0), 32, 32)
    for shading in ("simple", "brdf"):
        a = render(kdcast.Scene(v, t), kdcast.KdTree(v, t), cam, 32, 32, (1, -1, 2), shading=shading)
        b = render(kdcast.Scene(v, flipped), kdcast.KdTree(v, flipped), cam, 32, 32, (1, -1, 2), shading=shading)
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_brdf_light_behind_surface_is_ambient_only():
    v, t = ONE_TRIANGLE
    cam = camera((0.3, -2.5, 3.0), (0, 0, 0), 16, 16)
    # The eye is above the triangle; a light far below lights only the other face.
    image = render(kdcast.Scene(v, t), kdcast.KdTree(v, t), cam, 16, 16, (0, 0, -50), shading="brdf")
    hit = (image != BACKGROUND).any(-1)
    assert hit.any()
    np.testing.assert_allclose(image[hit], AMBIENT * DEFAULT_DIFFUSE, rtol=1e-6)


@pytest.mark.parametrize("shading", ["simple", "brdf"])
def test_smooth_normals_match_numpy(shading):
    v, t = uv_sphere(12, 6, 1.0)
    normals = smooth_normals_of(v, t)
    cam = camera((0.5, -3.5, 1.5), (0, 0, 0), 40, 40)
    scene = kdcast.Scene(v, t, vertex_normals=normals)
    image = render(scene, kdcast.KdTree(v, t), cam, 40, 40, (2, -2, 3), shading=shading, smooth_normals=True)
    expected, uncertain = reference_render(v, t, *cam, 40, 40, (2, -2, 3), shading=shading, vertex_normals=normals)
    assert_matches_reference(image, expected, uncertain, max_uncertain=0.15)
    flat = render(scene, kdcast.KdTree(v, t), cam, 40, 40, (2, -2, 3), shading=shading)
    assert np.abs(flat - image).max() > 0.05  # interpolation really changes the picture


def test_smooth_with_face_normals_equals_flat():
    """Vertex normals equal to the (single) face normal interpolate to that normal."""
    v, t = ONE_TRIANGLE
    c = v.astype(np.float64)[t[0]]
    n = normalize(np.cross(c[2] - c[0], c[1] - c[0]))
    scene = kdcast.Scene(v, t, vertex_normals=np.tile(n, (3, 1)))
    cam = camera((0.3, -2.5, 3.0), (0, 0, 0), 24, 24)
    for shading in ("simple", "brdf"):
        smooth = render(scene, kdcast.KdTree(v, t), cam, 24, 24, (1, -1, 2), shading=shading, smooth_normals=True)
        flat = render(scene, kdcast.KdTree(v, t), cam, 24, 24, (1, -1, 2), shading=shading)
        np.testing.assert_allclose(smooth, flat, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# Shadows.

@pytest.mark.parametrize("shading", ["simple", "brdf"])
def test_triangle_between_light_and_floor_casts_shadow(shading):
    v, t = floor_and_blocker()
    cam = camera((0.0, -7.0, 6.0), (0, 0, 0), 64, 48)
    light = (0.3, 0.2, 4.0)
    scene = kdcast.Scene(v, t)
    image = render(scene, kdcast.KdTree(v, t), cam, 64, 48, light, shading=shading, shadows=True)
    expected, uncertain = reference_render(v, t, *cam, 64, 48, light, shading=shading, shadows=True)
    assert_matches_reference(image, expected, uncertain, max_uncertain=0.1)
    # The shadow is really there: floor pixels at ambient only, that are lit without shadows.
    unshadowed = render(scene, kdcast.KdTree(v, t), cam, 64, 48, light, shading=shading)
    ambient = np.isclose(image, AMBIENT * DEFAULT_DIFFUSE, rtol=1e-6).all(-1)
    assert ambient.sum() > 30
    assert (unshadowed[ambient] > AMBIENT * DEFAULT_DIFFUSE + 0.05).all()


@pytest.mark.parametrize("offset", [0.0, 1e3, 1e5])
@pytest.mark.parametrize("light_height", [3.0, 0.3])  # overhead and grazing light
def test_no_shadow_acne_far_from_origin(offset, light_height):
    """A lit floor with nothing above it is never in shadow, even translated by 1e5 (where a
    float32 ulp is ~0.008) and under grazing light. Camera and light move with the scene."""
    shift = np.array([offset, -offset, offset])
    v, t = grid_patch(8, (-4.0, -4.0, 0.0), (8.0, 0.0, 0.0), (0.0, 8.0, 0.0))
    v = (v.astype(np.float64) + shift).astype(np.float32)
    cam = camera(shift + (0.0, -6.0, 4.0), shift, 64, 48)
    light = shift + (0.5, 4.5, light_height)
    scene, tree = kdcast.Scene(v, t), kdcast.KdTree(v, t)
    for shading in ("simple", "brdf"):
        lit = render(scene, tree, cam, 64, 48, light, shading=shading)
        shadowed = render(scene, tree, cam, 64, 48, light, shading=shading, shadows=True)
        floor = (lit != BACKGROUND).any(-1)
        assert floor.mean() > 0.5
        acne = (np.abs(lit - shadowed) > 1e-6).any(-1)
        assert acne.sum() == 0, f"{acne.sum()} floor pixels in shadow by themselves"


def test_shadow_far_from_origin_still_found():
    """The magnitude-scaled offset must not let light leak through a blocker 1.5 units above the
    floor when everything sits at 1e5."""
    shift = np.array([1e5, 1e5, 1e5])
    v, t = floor_and_blocker(shift)
    cam = camera(shift + (0.0, -7.0, 6.0), shift, 48, 36)
    light = shift + (0.3, 0.2, 4.0)
    scene = kdcast.Scene(v, t)
    image = render(scene, kdcast.KdTree(v, t), cam, 48, 36, light, shadows=True)
    base, _ = reference_render(*floor_and_blocker(), *camera((0.0, -7.0, 6.0), (0, 0, 0), 48, 36), 48, 36,
                               (0.3, 0.2, 4.0), shadows=True)
    in_shadow_ref = np.isclose(base, AMBIENT * DEFAULT_DIFFUSE).all(-1)
    in_shadow = np.isclose(image, AMBIENT * DEFAULT_DIFFUSE, rtol=1e-5).all(-1)
    assert in_shadow_ref.sum() > 20
    # Same picture up to a few pixels on the shadow's rim (the camera rays are rounded at 1e5).
    assert (in_shadow != in_shadow_ref).sum() <= 0.1 * in_shadow_ref.sum()


@pytest.mark.parametrize("scale", [1e-4, 1e-2, 1e3])
def test_shadow_kept_at_any_scene_scale(scale):
    """The offset along L shrinks with small scenes: a blocker 1.5e-4 above a floor at scale 1e-4
    still casts the same shadow as at scale 1 (a fixed 1e-3 would jump right over it)."""
    v, t = floor_and_blocker()
    cam1 = camera((0.0, -7.0, 6.0), (0, 0, 0), 48, 36)
    base, uncertain = reference_render(v, t, *cam1, 48, 36, (0.3, 0.2, 4.0), shadows=True)
    scaled = (v.astype(np.float64) * scale).astype(np.float32)
    view = cam1[0].copy()
    view[:3, 3] *= scale
    proj = np.linalg.inv(perspective(0.9, 48 / 36, 0.1 * scale, 100.0 * scale))
    image = render(kdcast.Scene(scaled, t), kdcast.KdTree(scaled, t), (view, proj), 48, 36,
                   np.array([0.3, 0.2, 4.0]) * scale, shadows=True)
    in_shadow_ref = np.isclose(base, AMBIENT * DEFAULT_DIFFUSE).all(-1)
    in_shadow = np.isclose(image, AMBIENT * DEFAULT_DIFFUSE, rtol=1e-5).all(-1)
    assert in_shadow_ref.sum() > 20
    assert ((in_shadow != in_shadow_ref) & ~uncertain).sum() <= 0.05 * in_shadow_ref.sum()


# ---------------------------------------------------------------------------------------------
# With and without the kd-tree.

@pytest.mark.parametrize("shading,shadows,smooth", [("simple", False, False), ("simple", True, False),
                                                    ("brdf", False, False), ("brdf", True, False),
                                                    ("brdf", True, True), ("simple", True, True)])
def test_kdtree_and_brute_force_images_identical(shading, shadows, smooth):
    v, t, obj, kd, ks, alpha = many_objects()
    scene = kdcast.Scene(v, t, obj, kd, ks, alpha, vertex_normals=smooth_normals_of(v, t))
    cam = camera((3.0, -6.0, 4.0), (0, 0, 0.5), 80, 60)
    light = (2.0, -1.0, 5.0)
    a = render(scene, kdcast.KdTree(v, t), cam, 80, 60, light, shading=shading, shadows=shadows,
               smooth_normals=smooth, threads=2)
    b = render(scene, kdcast.BruteForce(v, t), cam, 80, 60, light, shading=shading, shadows=shadows,
               smooth_normals=smooth, threads=1)
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 100  # a real picture, not a blank one
    assert np.abs(a - b).max() <= 1e-6


@given(st.integers(0, 2 ** 32 - 1), st.sampled_from(["simple", "brdf"]), st.booleans())
def test_random_soups_same_image_with_and_without_tree(seed, shading, shadows):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 120))
    centres = rng.uniform(-1, 1, (n, 1, 3))
    corners = centres + rng.normal(scale=0.3, size=(n, 3, 3))
    v, t = soup(corners)
    obj = rng.integers(0, 4, n)
    scene = kdcast.Scene(v, t, obj, rng.uniform(0, 1, (4, 3)), rng.uniform(0, 1, (4, 3)), rng.uniform(0, 100, 4))
    cam = camera(rng.normal(size=3) * 0.5 + (0, -4, 1), (0, 0, 0), 24, 20)
    light = rng.uniform(-3, 3, 3)
    a = render(scene, kdcast.KdTree(v, t), cam, 24, 20, light, shading=shading, shadows=shadows)
    b = render(scene, kdcast.BruteForce(v, t), cam, 24, 20, light, shading=shading, shadows=shadows)
    assert np.abs(a - b).max() <= 1e-6


@pytest.mark.parametrize("intersector", ["fast", "float64"])
def test_other_intersectors_render_the_same_picture(intersector):
    """The speed / accuracy knob: Möller–Trumbore and the float64 watertight test change at most a
    few edge pixels, and the kd-tree and brute force still agree under each."""
    v, t, obj, kd, ks, alpha = many_objects()
    scene = kdcast.Scene(v, t, obj, kd, ks, alpha)
    cam = camera((3.0, -6.0, 4.0), (0, 0, 0.5), 80, 60)
    light = (2.0, -1.0, 5.0)
    base = render(scene, kdcast.KdTree(v, t), cam, 80, 60, light, shading="brdf", shadows=True)
    other = render(scene, kdcast.KdTree(v, t), cam, 80, 60, light, shading="brdf", shadows=True,
                   intersector=intersector)
    other_brute = render(scene, kdcast.BruteForce(v, t), cam, 80, 60, light, shading="brdf", shadows=True,
                         intersector=intersector)
    assert np.abs(other - other_brute).max() <= 1e-6
    assert (np.abs(other - base) > 1e-4).any(-1).mean() < 0.02


def test_float64_intersector_matches_numpy():
    v, t = ONE_TRIANGLE
    cam = camera((0.3, -2.5, 3.0), (0, 0, 0), 48, 40)
    image = render(kdcast.Scene(v, t), kdcast.KdTree(v, t), cam, 48, 40, (1, -1, 2), shading="brdf",
                   intersector="float64")
    expected, uncertain = reference_render(v, t, *cam, 48, 40, (1, -1, 2), shading="brdf")
    assert_matches_reference(image, expected, uncertain)


# ---------------------------------------------------------------------------------------------
# Region, threads, progress, cancel.

def test_region_renders_only_its_pixels():
    v, t, obj, kd, ks, alpha = many_objects()
    scene, tree = kdcast.Scene(v, t, obj, kd), kdcast.KdTree(v, t)
    cam = camera((3.0, -6.0, 4.0), (0, 0, 0.5), 70, 50)
    full = render(scene, tree, cam, 70, 50, (2, -1, 5), shadows=True)
    part = render(scene, tree, cam, 70, 50, (2, -1, 5), shadows=True, region=(10, 5, 41, 30))
    np.testing.assert_array_equal(part[5:30, 10:41], full[5:30, 10:41])
    outside = np.ones((50, 70), dtype=bool)
    outside[5:30, 10:41] = False
    assert (part[outside] == BACKGROUND).all()


def test_threads_give_the_same_image():
    v, t, obj, kd, ks, alpha = many_objects()
    scene, tree = kdcast.Scene(v, t, obj, kd, ks, alpha), kdcast.KdTree(v, t)
    cam = camera((3.0, -6.0, 4.0), (0, 0, 0.5), 64, 64)
    one = render(scene, tree, cam, 64, 64, (2, -1, 5), shading="brdf", shadows=True, threads=1)
    two = render(scene, tree, cam, 64, 64, (2, -1, 5), shading="brdf", shadows=True, threads=2)
    np.testing.assert_array_equal(one, two)


def test_progress_reports_increasing_fractions_ending_at_one():
    v, t = uv_sphere(32, 16)
    # Brute force keeps the frame long enough (~0.1-1 s) for several 40 ms polls.
    scene, brute = kdcast.Scene(v, t), kdcast.BruteForce(v, t)
    cam = camera((0, -4, 1), (0, 0, 0), 200, 150)
    calls, callers = [], set()

    def record(fraction):
        calls.append(fraction)
        callers.add(threading.get_ident())

    image = render(scene, brute, cam, 200, 150, (2, -2, 3), shadows=True, progress=record, threads=2)
    assert len(calls) >= 2 and calls[-1] == 1.0
    assert all(0.0 <= a <= b <= 1.0 for a, b in zip(calls, calls[1:]))
    assert callers == {threading.get_ident()}  # always called on the calling thread
    same = render(scene, kdcast.KdTree(v, t), cam, 200, 150, (2, -2, 3), shadows=True)
    assert np.abs(image - same).max() <= 1e-6


def test_progress_returning_false_cancels():
    v, t = uv_sphere(64, 32)
    scene, tree = kdcast.Scene(v, t), kdcast.BruteForce(v, t)  # brute force: slow enough to poll
    cam = camera((0, -4, 1), (0, 0, 0), 400, 300)
    calls = []

    def stop_at_first_call(fraction):
        calls.append(fraction)
        return False

    with pytest.raises(kdcast.Cancelled):
        render(scene, tree, cam, 400, 300, (2, -2, 3), progress=stop_at_first_call)
    assert len(calls) == 1 and calls[0] < 1.0


def test_progress_exception_propagates():
    v, t = uv_sphere(64, 32)
    scene, tree = kdcast.Scene(v, t), kdcast.BruteForce(v, t)
    cam = camera((0, -4, 1), (0, 0, 0), 400, 300)

    def boom(fraction):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        render(scene, tree, cam, 400, 300, (2, -2, 3), progress=boom)


def test_ctrl_c_stops_a_long_render():
    """SIGINT during a frame that would take many seconds raises KeyboardInterrupt within a poll
    period or so, with or without a progress callback."""
    v, t = uv_sphere(64, 32)
    scene, brute = kdcast.Scene(v, t), kdcast.BruteForce(v, t)  # brute force: ~10 s for this frame
    cam = camera((0, -4, 1), (0, 0, 0), 640, 480)
    for progress in (None, lambda fraction: True):
        timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
        start = time.perf_counter()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            kdcast.render(scene, brute, cam[0], cam[1], 640, 480, (2, -2, 3), shadows=True, progress=progress)
        timer.join()
        assert time.perf_counter() - start < 3.0


def test_render_releases_the_gil():
    """Python keeps running on other threads while a frame renders (the add-on renders on a
    worker thread and keeps Blender's UI responsive): the main thread is never stalled for a
    large part of the frame, as it would be if the render held the GIL throughout."""
    v, t = uv_sphere(32, 16)
    scene, brute = kdcast.Scene(v, t), kdcast.BruteForce(v, t)
    cam = camera((0, -4, 1), (0, 0, 0), 200, 150)
    result = {}

    def work():
        result["seconds"] = kdcast.render(scene, brute, cam[0], cam[1], 200, 150, (2, -2, 3), shadows=True,
                                          threads=1)[1]

    worker = threading.Thread(target=work)
    worker.start()
    last, longest_stall = time.perf_counter(), 0.0
    while worker.is_alive():
        now = time.perf_counter()
        longest_stall, last = max(longest_stall, now - last), now
    worker.join()
    assert result["seconds"] > 0.1, "frame too short to tell"
    assert longest_stall < 0.5 * result["seconds"]


def test_empty_scene_is_background():
    v, t = np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32)
    cam = camera((0, -4, 1), (0, 0, 0), 8, 6)
    for accel in (kdcast.KdTree(v, t), kdcast.BruteForce(v, t)):
        image = render(kdcast.Scene(v, t), accel, cam, 8, 6, (0, 0, 1), shadows=True, shading="brdf")
        assert image.shape == (6, 8, 3) and (image == BACKGROUND).all()


def test_blender_style_matrices_are_accepted():
    """mathutils.Matrix converts like a nested sequence; lists of rows work the same way."""
    v, t = ONE_TRIANGLE
    cam = camera((0.3, -2.5, 3.0), (0, 0, 0), 16, 16)
    scene, tree = kdcast.Scene(v.tolist(), t.tolist()), kdcast.KdTree(v, t)
    a = render(scene, tree, cam, 16, 16, (1, -1, 2))
    b, _ = kdcast.render(scene, tree, cam[0].tolist(), cam[1].tolist(), 16, 16, [1, -1, 2])
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------------------------
# Bad arguments.

@pytest.fixture(scope="module")
def small():
    v, t = ONE_TRIANGLE
    return kdcast.Scene(v, t), kdcast.KdTree(v, t), camera((0.3, -2.5, 3.0), (0, 0, 0), 16, 16)


@pytest.mark.parametrize("kwargs,error,match", [
    (dict(width=0), ValueError, "width and height"),
    (dict(height=-3), ValueError, "width and height"),
    (dict(width=2.5), TypeError, "width must be an integer"),
    (dict(view_inverse=np.zeros((4, 4))), ValueError, "view_inverse is singular"),
    (dict(projection_inverse=np.ones((4, 4))), ValueError, "projection_inverse is singular"),
    (dict(view_inverse=np.eye(3)), ValueError, "view_inverse must be a 4x4"),
    (dict(projection_inverse=np.full((4, 4), np.nan)), ValueError, "projection_inverse has a NaN"),
    (dict(light_position=(0.0, np.nan, 1.0)), ValueError, "light_position has a NaN"),
    (dict(light_position=(0.0, 1.0)), ValueError, "light_position must have 3"),
    (dict(shading="phong"), ValueError, "shading must be 'simple', 'brdf' or 'cost'"),
    (dict(shading=None), TypeError, "shading must be"),
    (dict(smooth_normals=True), ValueError, "vertex_normals"),
    (dict(region=(0, 0, 17, 5)), ValueError, "region"),
    (dict(region=(5, 5, 5, 9)), ValueError, "region"),
    (dict(region=(1, 2, 3)), TypeError, "region"),
    (dict(threads=0), ValueError, "threads"),
    (dict(progress=42), TypeError, "progress must be a callable"),
    (dict(intersector="exact"), ValueError, "intersector must be 'watertight', 'fast' or 'float64'"),
])
def test_bad_render_arguments_raise(small, kwargs, error, match):
    scene, tree, cam = small
    args = dict(scene=scene, accel=tree, view_inverse=cam[0], projection_inverse=cam[1], width=16, height=16,
                light_position=(1, -1, 2))
    args.update(kwargs)
    with pytest.raises(error, match=match):
        kdcast.render(**args)


def test_render_rejects_wrong_accel_and_scene(small):
    scene, tree, cam = small
    with pytest.raises(TypeError, match="accel must be a kdcast.KdTree or kdcast.BruteForce"):
        kdcast.render(scene, "tree", cam[0], cam[1], 8, 8, (0, 0, 1))
    with pytest.raises(TypeError, match="scene must be a kdcast.Scene"):
        kdcast.render(tree, tree, cam[0], cam[1], 8, 8, (0, 0, 1))
    v, t = uv_sphere(8, 4)
    with pytest.raises(ValueError, match="same arrays"):
        kdcast.render(scene, kdcast.KdTree(v, t), cam[0], cam[1], 8, 8, (0, 0, 1))
    moved = ONE_TRIANGLE[0] + np.float32(1.0)
    with pytest.raises(ValueError, match="differ at triangle 0"):
        kdcast.render(scene, kdcast.KdTree(moved, ONE_TRIANGLE[1]), cam[0], cam[1], 8, 8, (0, 0, 1))


@pytest.mark.parametrize("kwargs,error,match", [
    (dict(vertices=[[0, 0, np.nan], [1, 0, 0], [0, 1, 0]]), ValueError, r"vertices\[0\] has a NaN"),
    (dict(triangles=[[0, 1, 3]]), ValueError, r"triangles\[0\] has index 3"),
    (dict(triangle_object=[0, 1]), ValueError, r"triangle_object must have shape \(1,\)"),
    (dict(triangle_object=[-1]), ValueError, r"triangle_object\[0\] is -1"),
    (dict(triangle_object=[2], object_diffuse=[[1, 1, 1], [1, 0, 0]]), ValueError, r"triangle_object\[0\] is 2"),
    (dict(triangle_object=[0.5]), TypeError, "triangle_object must have a integer"),
    (dict(object_diffuse=[[1, 0, np.inf]]), ValueError, r"object_diffuse\[0\] has an infinite"),
    (dict(object_diffuse=[[1, -0.5, 0]]), ValueError, r"object_diffuse\[0\] has a negative"),
    (dict(object_specular=[[1, 1]]), ValueError, r"object_specular must have shape \(O, 3\)"),
    (dict(object_roughness=[-1.0]), ValueError, r"object_roughness\[0\] must be a finite value >= 0"),
    (dict(object_diffuse=[[1, 1, 1]], object_roughness=[1.0, 2.0]), ValueError, "object_roughness has 2 rows"),
    (dict(vertex_normals=[[0, 0, 1]]), ValueError, "vertex_normals must have one row per vertex"),
    (dict(vertex_normals=[[0, 0, 1], [0, 0, 1], [0, np.nan, 1]]), ValueError, r"vertex_normals\[2\] has a NaN"),
])
def test_bad_scene_arguments_raise(kwargs, error, match):
    args = dict(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], triangles=[[0, 1, 2]])
    args.update(kwargs)
    with pytest.raises(error, match=match):
        kdcast.Scene(**args)


def test_scene_defaults_and_properties():
    v, t = two_facing_triangles()
    s = kdcast.Scene(v, t)
    assert (s.triangle_count, s.object_count, s.has_vertex_normals) == (2, 1, False)
    s = kdcast.Scene(v, t, triangle_object=[0, 3])
    assert s.object_count == 4  # objects without materials get the default grey
    s = kdcast.Scene(v, t, object_diffuse=np.ones((5, 3)), vertex_normals=np.ones((6, 3)))
    assert (s.object_count, s.has_vertex_normals) == (5, True)


def test_huge_object_index_without_materials_shares_the_default():
    """Object indices only name objects; without material arrays they all share the grey default,
    so an index near 2**31 needs no table of that size."""
    v, t = ONE_TRIANGLE
    scene = kdcast.Scene(v, t, triangle_object=[2 ** 31 - 1])
    assert scene.object_count == 2 ** 31
    cam = camera((0.3, -2.5, 3.0), (0, 0, 0), 16, 16)
    image = render(scene, kdcast.KdTree(v, t), cam, 16, 16, (1, -1, 2))
    np.testing.assert_array_equal(image, render(kdcast.Scene(v, t), kdcast.KdTree(v, t), cam, 16, 16, (1, -1, 2)))
