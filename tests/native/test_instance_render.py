"""kdcast.render with an InstanceTree and an InstanceScene draws the flattened scene's picture.

The flattened scene is every instance's mesh moved to world space (float32 vertices, each instance
a material of its own object, vertex normals through the inverse transpose). The two images are
compared pixel by pixel; a pixel may differ only where float rounding may legitimately decide
either way, and the test checks each such pixel against the float64 reference:

* its primary ray passes within rounding of a triangle edge (the two trees may see different
  triangles), or
* its shadow ray passes within rounding of a blocker's edge or grazes it (one may be in shadow).

The instanced scene rounds differently from the flattened one (its triangles stay in object space,
the ray is moved instead), so a few such pixels are expected; the count is bounded too.
"""
import numpy as np
import pytest

import kdcast

import geometry
import instancing
import reference

WIDTH, HEIGHT = 128, 96
LIGHT = np.array([4.0, -6.0, 9.0])
# Shading colours differ by this much at most where both images see the same surface and shadow.
COLOUR_TOLERANCE = 1e-4


def camera(eye=(0.0, -11.0, 9.0), target=(0.0, 0.0, 0.8), fov=0.8):
    eye, target = np.asarray(eye, np.float64), np.asarray(target, np.float64)
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, (0.0, 0.0, 1.0))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    view_inverse = np.eye(4)
    view_inverse[:3, 0], view_inverse[:3, 1], view_inverse[:3, 2], view_inverse[:3, 3] = r, u, -f, eye
    near, far, a = 0.1, 100.0, 1.0 / np.tan(fov / 2)
    projection = np.zeros((4, 4))
    projection[0, 0], projection[1, 1] = a * HEIGHT / WIDTH, a
    projection[2, 2], projection[2, 3], projection[3, 2] = -(far + near) / (far - near), -2 * far * near / (far - near), -1
    return view_inverse, np.linalg.inv(projection)


def primary_rays(view_inverse, projection_inverse):
    """The renderer's primary rays (camera.hpp), pixel (x, y) at row y * WIDTH + x."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    ndc = np.stack([2 * (x.ravel() + 0.5) / WIDTH - 1, 2 * (y.ravel() + 0.5) / HEIGHT - 1,
                    -np.ones(x.size), np.ones(x.size)], axis=1)
    h = ndc @ (view_inverse @ projection_inverse).T
    near = h[:, :3] / h[:, 3:]
    eye = view_inverse[:3, 3]
    d = near - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.repeat(eye[None].astype(np.float32), len(d), 0), d.astype(np.float32)


def meshes_with_normals():
    sphere_v, sphere_t = geometry.icosphere(2)
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    b = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    torus_v, torus_t = geometry.torus(24, 12, 1.0, 0.3)
    aa, bb = np.meshgrid(a, b, indexing="ij")
    torus_n = np.stack([np.cos(aa) * np.cos(bb), np.sin(aa) * np.cos(bb), np.sin(bb)], -1).reshape(-1, 3)
    ground = geometry.grid_patch(4, (-1.0, -1.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0))
    return [
        dict(vertices=sphere_v, triangles=sphere_t, vertex_normals=sphere_v / np.linalg.norm(sphere_v, axis=1)[:, None]),
        dict(vertices=torus_v, triangles=torus_t, vertex_normals=torus_n),
        dict(vertices=ground[0], triangles=ground[1]),  # flat: shades with its geometric normal
    ]


def instanced_scene(seed=7):
    rng = np.random.default_rng(seed)
    meshes = meshes_with_normals()
    instance_mesh = [2]
    ground = np.diag([7.0, 5.0, 1.0, 1.0])
    matrices = [ground]
    for i in range(24):
        k = int(rng.integers(0, 2))
        kind = ("rotation", "non_uniform", "mirror", "shear", "permutation")[i % 5]
        m = instancing.transform(rng, kind, 4.0)
        m[:3, :3] *= 0.8
        m[2, 3] = rng.uniform(0.9, 2.5)
        instance_mesh.append(k)
        matrices.append(m)
    instance_mesh = np.array(instance_mesh, np.int32)
    matrices = np.array(matrices)
    objects = np.arange(len(instance_mesh)) % 9
    materials = dict(object_diffuse=rng.uniform(0.1, 1.0, (9, 3)), object_specular=rng.uniform(0.0, 0.6, (9, 3)),
                     object_roughness=rng.uniform(4.0, 90.0, 9))
    return meshes, instance_mesh, matrices, objects, materials


def flattened(meshes, instance_mesh, matrices, objects, materials):
    vertices, triangles, triangle_object, normals, base = [], [], [], [], 0
    for i, k in enumerate(instance_mesh):
        m = meshes[k]
        linear = matrices[i, :3, :3]
        vertices.append(np.asarray(m["vertices"], np.float64) @ linear.T + matrices[i, :3, 3])
        triangles.append(np.asarray(m["triangles"]) + base)
        triangle_object.append(np.full(len(m["triangles"]), objects[i]))
        # The inverse transpose, unnormalised: the renderer interpolates, then normalises.
        n = m.get("vertex_normals")
        if n is None:  # a flat mesh shades with its faces' normal, which all its faces share
            c = vertices[-1][np.asarray(m["triangles"][0])]
            face = np.cross(c[2] - c[0], c[1] - c[0])
            n_world = np.repeat(face[None] / np.linalg.norm(face), len(m["vertices"]), 0)
        else:
            n_world = np.asarray(n, np.float64) @ np.linalg.inv(linear)
        normals.append(n_world)
        base += len(m["vertices"])
    v = np.concatenate(vertices).astype(np.float32)
    t = np.concatenate(triangles)
    scene = kdcast.Scene(v, t, np.concatenate(triangle_object), vertex_normals=np.concatenate(normals), **materials)
    return scene, kdcast.KdTree(v, t), (v, t)


@pytest.fixture(scope="module")
def scenes():
    meshes, instance_mesh, matrices, objects, materials = instanced_scene()
    trees = [kdcast.KdTree(m["vertices"], m["triangles"]) for m in meshes]
    tree = kdcast.InstanceTree(trees, instance_mesh, matrices)
    scene = kdcast.InstanceScene(meshes, objects, **materials)
    flat_scene, flat_tree, soup = flattened(meshes, instance_mesh, matrices, objects, materials)
    corners, first = instancing.world_corners([(m["vertices"], m["triangles"]) for m in meshes], instance_mesh, matrices)
    return dict(tree=tree, scene=scene, flat_scene=flat_scene, flat_tree=flat_tree, soup=soup, corners=corners,
                first=first, meshes=meshes, instance_mesh=instance_mesh, matrices=matrices, objects=objects,
                materials=materials)


def shadow_ray_ambiguous(s, origins, directions, hits):
    """For each pixel whose primary ray hits (the flattened tree's hit): whether its shadow ray may
    legitimately be blocked or not (possible but not sure in the float64 reference)."""
    v, t = s["soup"]
    corners = v.astype(np.float64)[t]
    tri = np.asarray(hits.triangle)
    c = corners[tri]
    u, w = np.asarray(hits.u, np.float64), np.asarray(hits.v, np.float64)
    p = c[:, 0] + (c[:, 1] - c[:, 0]) * u[:, None] + (c[:, 2] - c[:, 0]) * w[:, None]
    to_light = LIGHT - p
    l = to_light / np.linalg.norm(to_light, axis=1, keepdims=True)
    ng = np.cross(c[:, 2] - c[:, 0], c[:, 1] - c[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    magnitude = np.maximum(np.abs(p).max(1), np.abs(c).max((1, 2)))
    off = 1e-6 * magnitude
    along = np.maximum(1e-3, off)
    side = np.where((ng * l).sum(1) >= 0, 1.0, -1.0)
    o = (p + l * along[:, None] + ng * (side * off)[:, None]).astype(np.float32)
    d = LIGHT - o.astype(np.float64)
    dist = np.linalg.norm(d, axis=1)
    ref = reference.Reference(v, t, o, (d / dist[:, None]).astype(np.float32), 0.0, dist - along)
    return ref.possible_hit & ~ref.sure_hit


def rounding_sensitive(s, origins, directions):
    """Per pixel ray: whether float rounding may legitimately change its pixel, because the primary
    ray may see another triangle (the two trees disagree, or the reference has a possible but no
    sure hit) or its shadow ray may or may not be blocked."""
    ih = s["tree"].intersect(origins, directions)
    fh = s["flat_tree"].intersect(origins, directions)
    flat_index = instancing.flattened_index(s["first"], ih.instance, ih.triangle)
    corners = s["corners"]
    ref = reference.Reference(corners.reshape(-1, 3), np.arange(corners.size // 3).reshape(-1, 3), origins,
                              directions, float64=True)
    primary = (flat_index != np.asarray(fh.triangle)) | (ref.possible_hit & ~ref.sure_hit) | \
        (ref.possible_t < ref.sure_t - ref.sure_t_tol)
    hit = np.asarray(fh.triangle) >= 0
    shadow = np.zeros(len(origins), bool)
    if hit.any():
        shadow[hit] = shadow_ray_ambiguous(s, origins[hit], directions[hit], _subset(fh, hit))
    return primary | shadow


def test_rounding_sensitive_rays_are_those_at_edges(scenes):
    """The explanation above is not a blank cheque: a ray through a triangle's middle is not
    rounding-sensitive (unless its shadow ray grazes), one through a shared edge is."""
    s = scenes
    corners = s["corners"][s["first"][1]:s["first"][2]]  # the first sphere instance's triangles
    eye = np.array([0.0, -11.0, 9.0], np.float32)
    middles, edges = corners.mean(1), 0.5 * (corners[:, 0] + corners[:, 1])
    origins = np.repeat(eye[None], len(corners), 0)
    to_middle = (middles - eye).astype(np.float32)
    # The triangles the eye sees whole: the ray to their middle and to an edge's middle hit them.
    seen = np.asarray(s["flat_tree"].intersect(origins, to_middle).triangle) == s["first"][1] + np.arange(len(corners))
    assert seen.sum() >= 5
    to_edge = (edges[seen] - eye).astype(np.float32)
    middle_sensitive = rounding_sensitive(s, origins[seen], to_middle[seen])
    edge_sensitive = rounding_sensitive(s, origins[seen], to_edge)
    assert middle_sensitive.mean() < 0.2, "rays through triangles' middles are mostly unambiguous"
    # (An edge's middle may be hidden by another instance in front, where the middle is not.)
    assert edge_sensitive.mean() > 0.8, "a ray through a shared edge may see either triangle"


@pytest.mark.parametrize("shading", ["simple", "brdf"])
@pytest.mark.parametrize("smooth", [False, True])
def test_pixels_equal_the_flattened_render(scenes, shading, smooth):
    s = scenes
    view_inverse, projection_inverse = camera()
    args = (view_inverse, projection_inverse, WIDTH, HEIGHT, LIGHT)
    kw = dict(shading=shading, shadows=True, smooth_normals=smooth)
    image, _ = kdcast.render(s["scene"], s["tree"], *args, **kw)
    flat, _ = kdcast.render(s["flat_scene"], s["flat_tree"], *args, **kw)
    assert image.shape == flat.shape == (HEIGHT, WIDTH, 3) and image.dtype == np.float32
    background = np.all(flat == 0.25, axis=2)
    assert background.mean() < 0.6 and (~background).mean() > 0.4, "the scene should fill much of the frame"
    differ = np.flatnonzero(np.abs(image - flat).max(axis=2).ravel() > COLOUR_TOLERANCE)
    assert len(differ) <= max(3, 0.002 * WIDTH * HEIGHT), f"{len(differ)} pixels differ"
    # Explain each differing pixel (see the module docstring).
    origins, directions = primary_rays(view_inverse, projection_inverse)
    unexplained = differ[~rounding_sensitive(s, origins[differ], directions[differ])]
    assert not len(unexplained), (
        f"{len(unexplained)} pixels differ without a rounding-sensitive ray, e.g. pixel "
        f"{[(i % WIDTH, i // WIDTH) for i in unexplained[:5]]}: "
        f"{image.reshape(-1, 3)[unexplained[:3]]} vs {flat.reshape(-1, 3)[unexplained[:3]]}")


class _subset:
    def __init__(self, hits, mask):
        for name in ("t", "triangle", "u", "v"):
            setattr(self, name, np.asarray(getattr(hits, name))[mask])


def test_render_after_update_equals_a_fresh_build(scenes):
    s = scenes
    rng = np.random.default_rng(1)
    moved = s["matrices"].copy()
    moved[1:, :3, 3] += rng.uniform(-1.0, 1.0, (len(moved) - 1, 3))
    trees = s["tree"].meshes
    tree = kdcast.InstanceTree(trees, s["instance_mesh"], s["matrices"])
    tree.update(moved)
    fresh = kdcast.InstanceTree(trees, s["instance_mesh"], moved)
    view_inverse, projection_inverse = camera()
    a, _ = kdcast.render(s["scene"], tree, view_inverse, projection_inverse, WIDTH, HEIGHT, LIGHT, shadows=True)
    b, _ = kdcast.render(s["scene"], fresh, view_inverse, projection_inverse, WIDTH, HEIGHT, LIGHT, shadows=True)
    np.testing.assert_array_equal(a, b)
    before, _ = kdcast.render(s["scene"], s["tree"], view_inverse, projection_inverse, WIDTH, HEIGHT, LIGHT,
                              shadows=True)
    assert np.abs(a - before).max() > 0.1, "moving the instances changes the picture"


def test_threads_render_the_same_image(scenes):
    s = scenes
    view_inverse, projection_inverse = camera()
    images = [kdcast.render(s["scene"], s["tree"], view_inverse, projection_inverse, WIDTH, HEIGHT, LIGHT,
                            shading="brdf", shadows=True, smooth_normals=True, threads=n)[0] for n in (1, 2, None)]
    np.testing.assert_array_equal(images[0], images[1])
    np.testing.assert_array_equal(images[0], images[2])


def test_progress_and_cancel(scenes):
    s = scenes
    view_inverse, projection_inverse = camera()
    seen = []
    kdcast.render(s["scene"], s["tree"], view_inverse, projection_inverse, WIDTH, HEIGHT, LIGHT,
                  progress=lambda f: seen.append(f) or True)
    assert seen[-1] == 1.0
    with pytest.raises(kdcast.Cancelled):
        kdcast.render(s["scene"], s["tree"], view_inverse, projection_inverse, 2000, 1500, LIGHT, shadows=True,
                      progress=lambda f: False)


def test_materials_follow_instance_object(scenes):
    """Two instances of one mesh drawn with their own objects' colours."""
    v, t = geometry.icosphere(2)
    m = np.stack([np.eye(4)] * 2)
    m[0, 0, 3], m[1, 0, 3] = -1.5, 1.5
    tree = kdcast.InstanceTree([kdcast.KdTree(v, t)], [0, 0], m)
    scene = kdcast.InstanceScene([(v, t)], [1, 0], object_diffuse=[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    view_inverse, projection_inverse = camera(eye=(0.0, -8.0, 0.0), target=(0.0, 0.0, 0.0))
    image, _ = kdcast.render(scene, tree, view_inverse, projection_inverse, WIDTH, HEIGHT, LIGHT)
    left, right = image[HEIGHT // 2, WIDTH // 2 - 20], image[HEIGHT // 2, WIDTH // 2 + 20]
    assert left[0] > 0 and left[2] == 0, "instance 0 is object 1: red"
    assert right[2] > 0 and right[0] == 0, "instance 1 is object 0: blue"


# ----------------------------------------------------------------------------------------------
# Bad input.

def test_scene_and_accel_must_match(scenes):
    s = scenes
    view_inverse, projection_inverse = camera()
    args = (view_inverse, projection_inverse, 32, 24, LIGHT)
    with pytest.raises(TypeError, match=r"an InstanceTree renders a kdcast.InstanceScene, got Scene"):
        kdcast.render(s["flat_scene"], s["tree"], *args)
    with pytest.raises(TypeError, match=r"a kdcast.InstanceScene goes with a kdcast.InstanceTree"):
        kdcast.render(s["scene"], s["flat_tree"], *args)
    with pytest.raises(ValueError, match=r"intersector must be 'watertight', got 'fast'"):
        kdcast.render(s["scene"], s["tree"], *args, intersector="fast")
    for kw in (dict(shading="cost"), dict(return_counts=True)):
        with pytest.raises(ValueError, match=r"shading='cost' and return_counts=True need a KdTree or BruteForce"):
            kdcast.render(s["scene"], s["tree"], *args, **kw)
    fewer = kdcast.InstanceScene(s["meshes"][:2], s["objects"], **s["materials"])
    with pytest.raises(ValueError, match=r"the InstanceTree has 3 meshes, the InstanceScene 2"):
        kdcast.render(fewer, s["tree"], *args)
    swapped = kdcast.InstanceScene([s["meshes"][1], s["meshes"][0], s["meshes"][2]], s["objects"], **s["materials"])
    with pytest.raises(ValueError, match=r"mesh 0: accel was built from"):
        kdcast.render(swapped, s["tree"], *args)
    short = kdcast.InstanceScene(s["meshes"], s["objects"][:-1], **s["materials"])
    with pytest.raises(ValueError, match=r"InstanceTree has 25 instances, the InstanceScene's instance_object 24"):
        kdcast.render(short, s["tree"], *args)
    flat_only = kdcast.InstanceScene([{k: m[k] for k in ("vertices", "triangles")} for m in s["meshes"]])
    with pytest.raises(ValueError, match=r"smooth_normals=True needs an InstanceScene with vertex_normals"):
        kdcast.render(flat_only, s["tree"], *args, smooth_normals=True)
    kdcast.render(flat_only, s["tree"], *args)  # without instance_object: every instance is object 0


@pytest.mark.parametrize("meshes, kwargs, exception, message", [
    (5, {}, TypeError, r"meshes must be a sequence"),
    ({"vertices": 1}, {}, TypeError, r"meshes must be a sequence"),
    ([42], {}, TypeError, r"meshes\[0\] must be a dict\(vertices=..., triangles=..., vertex_normals=...\)"),
    ([dict(vertices=np.zeros((3, 3)))], {}, ValueError, r"meshes\[0\] needs 'vertices' and 'triangles'"),
    ([dict(vertices=np.zeros((3, 3)), triangles=[[0, 1, 2]], normals=None)], {}, ValueError,
     r"meshes\[0\] has an unknown key 'normals'"),
    ([(np.zeros((3, 3)), [[0, 1, 2]]), (np.zeros((3, 3)), [[0, 1, 5]])], {}, ValueError,
     r"meshes\[1\]: triangles\[0\] has index 5 outside \[0, 3\)"),
    ([(np.full((3, 3), np.nan), [[0, 1, 2]])], {}, ValueError, r"meshes\[0\]: vertices\[0\] has a NaN coordinate"),
    ([(np.zeros((3, 3)), [[0, 1, 2]], np.zeros((2, 3)))], {}, ValueError,
     r"meshes\[0\]: vertex_normals must have one row per vertex: 2 rows for 3 vertices"),
    ([(np.zeros((3, 3)), [[0, 1, 2]])], dict(instance_object=[[0]]), ValueError,
     r"instance_object must have shape \(I,\)"),
    ([(np.zeros((3, 3)), [[0, 1, 2]])], dict(instance_object=[0, 2], object_diffuse=np.ones((2, 3))), ValueError,
     r"instance_object\[1\] is 2, outside \[0, 2\)"),
    ([(np.zeros((3, 3)), [[0, 1, 2]])], dict(object_diffuse=-np.ones((2, 3))), ValueError,
     r"object_diffuse\[0\] has a negative component"),
])
def test_bad_instance_scene(meshes, kwargs, exception, message):
    with pytest.raises(exception, match=message):
        kdcast.InstanceScene(meshes, **kwargs)
