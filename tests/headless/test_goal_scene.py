"""The built-in GOAL scene, checked with Blender's own view of it (bpy wheels and `blender -b`)."""

import math

import pytest

bpy = pytest.importorskip("bpy", reason="needs Blender's bpy (a bpy venv or run_in_blender.py)")
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Vector  # noqa: E402

import goal_scene  # noqa: E402  (blender_scripts/ is on the path via conftest)

CLOSED_SPHERES = ("Core", "Ball", "Pillar")


def mesh_objects():
    return [obj for obj in bpy.context.scene.objects if obj.type == "MESH"]


def loop_triangles(obj):
    mesh = obj.data
    mesh.calc_loop_triangles()
    return len(mesh.loop_triangles)


def world_box(obj):
    corners = [obj.matrix_world @ Vector(corner) for corner in obj.bound_box]
    return ([min(c[i] for c in corners) for i in range(3)],
            [max(c[i] for c in corners) for i in range(3)])


@pytest.fixture(scope="module")
def goal_1000():
    bpy.ops.wm.read_factory_settings(use_empty=False)  # starts with the default cube, light, camera
    info = goal_scene.build_goal_scene(1000)
    yield info
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.mark.parametrize("goal, low, high", [
    (100, 120, 150),             # the course framework: GOAL=100 -> ~134 triangles
    (1000, 1150, 1300),          # ~1.2k
    (10_000, 11_500, 12_500),
    (100_000, 115_000, 125_000),
])
def test_triangle_count_follows_goal(goal, low, high):
    info = goal_scene.build_goal_scene(goal)
    counted = sum(loop_triangles(obj) for obj in mesh_objects())
    assert low <= counted <= high
    assert info["triangles"] == counted
    assert info["objects"] == {obj.name: loop_triangles(obj) for obj in mesh_objects()}


def test_replaces_the_scene_content(goal_1000):
    names = sorted(obj.name for obj in bpy.context.scene.objects)
    assert "Cube" not in names
    assert names == sorted(["Floor", "Crate", "Ring", "Core", "Ball", "Pillar", "Camera", "Light"])


def test_rebuilding_leaves_no_stale_data():
    goal_scene.build_goal_scene(100)
    meshes, materials = len(bpy.data.meshes), len(bpy.data.materials)
    goal_scene.build_goal_scene(100)
    assert len(bpy.data.meshes) == meshes
    assert len(bpy.data.materials) == materials
    assert len(bpy.context.scene.objects) == 8


def test_one_point_light_and_an_active_camera(goal_1000):
    scene = bpy.context.scene
    lights = [obj for obj in scene.objects if obj.type == "LIGHT"]
    assert len(lights) == 1 and lights[0].data.type == "POINT"
    assert scene.camera is not None and scene.camera.type == "CAMERA"


def test_every_object_is_in_front_of_the_camera_and_in_frame(goal_1000):
    scene = bpy.context.scene
    for obj in mesh_objects():
        if obj.name == "Floor":
            continue  # the floor runs out of the frame on purpose
        for corner in obj.bound_box:
            x, y, depth = world_to_camera_view(scene, scene.camera, obj.matrix_world @ Vector(corner))
            assert depth > 0, obj.name
            assert 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0, (obj.name, x, y)


def test_objects_have_distinct_colours(goal_1000):
    colours = []
    for obj in mesh_objects():
        assert len(obj.data.materials) == 1, obj.name
        colours.append(tuple(round(c, 3) for c in obj.data.materials[0].diffuse_color[:3]))
    assert len(set(colours)) == len(colours)


def test_principled_base_colour_matches_the_viewport_colour(goal_1000):
    for obj in mesh_objects():
        material = obj.data.materials[0]
        principled = [n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED"]
        assert principled, material.name
        base = principled[0].inputs["Base Color"].default_value
        assert tuple(base[:3]) == pytest.approx(tuple(material.diffuse_color[:3]))


def test_small_dense_core_inside_the_large_sparse_ring(goal_1000):
    objects = {obj.name: obj for obj in mesh_objects()}
    core_low, core_high = world_box(objects["Core"])
    ring_low, ring_high = world_box(objects["Ring"])
    for axis in range(3):
        assert ring_low[axis] <= core_low[axis] and core_high[axis] <= ring_high[axis]
    # Density = triangles per unit of surface; the Core's must dwarf the Ring's.
    def density(obj):
        mesh = obj.data
        area = sum(polygon.area for polygon in mesh.polygons)
        return loop_triangles(obj) / area
    assert density(objects["Core"]) > 20 * density(objects["Ring"])


@pytest.mark.parametrize("name, euler_characteristic", [("Core", 2), ("Ball", 2), ("Pillar", 2),
                                                        ("Ring", 0), ("Crate", 2)])
def test_closed_surfaces_are_watertight(goal_1000, name, euler_characteristic):
    mesh = bpy.context.scene.objects[name].data
    edge_faces = {}
    for polygon in mesh.polygons:
        for key in polygon.edge_keys:
            edge_faces[key] = edge_faces.get(key, 0) + 1
    assert set(edge_faces.values()) == {2}  # every edge between exactly two faces
    assert len(mesh.vertices) - len(mesh.edges) + len(mesh.polygons) == euler_characteristic


@pytest.mark.parametrize("name", CLOSED_SPHERES + ("Ring", "Crate"))
def test_normals_point_outward(goal_1000, name):
    obj = bpy.context.scene.objects[name]
    mesh = obj.data
    if name == "Ring":  # outward = away from the tube's centre circle
        for polygon in mesh.polygons:
            c = polygon.center
            radial = Vector((c.x, c.y, 0.0)).normalized() * 3.0
            assert polygon.normal.dot(c - radial) > 0
    else:
        for polygon in mesh.polygons:
            assert polygon.normal.dot(polygon.center) > 0  # object origin is the centre


def test_meshes_are_valid(goal_1000):
    for obj in mesh_objects():
        assert not obj.data.validate(verbose=False), obj.name  # True would mean it had to fix it


@pytest.mark.parametrize("goal", [0, -5, 1.5, True, "100", None])
def test_bad_goal_is_a_clear_error(goal):
    with pytest.raises(ValueError, match="goal must be a positive integer"):
        goal_scene.build_goal_scene(goal)


def test_segments_reproduce_the_counts():
    for goal in (100, 1000, 12345, 1_000_000):
        plan = goal_scene.plan_tessellation(goal)
        total = goal_scene.FIXED_TRIANGLES + goal_scene.torus_triangles(plan["Ring"]) + sum(
            goal_scene.sphere_triangles(plan[name]) for name in CLOSED_SPHERES)
        assert math.isclose(total, goal_scene.target_triangles(goal), rel_tol=0.1 if goal < 1000 else 0.01)
