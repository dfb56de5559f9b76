"""Collision detection: the triangles touching the active object, known by construction."""

import bpy
import numpy as np
import pytest

import scenes
from conftest import require_feature


def polygons_with_normal(obj, normal):
    return sorted(p.index for p in obj.data.polygons
                  if np.allclose(tuple(p.normal), normal, atol=1e-6))


def floor_quad(floor, x, y):
    return next(p.index for p in floor.data.polygons
                if np.allclose(tuple(p.center)[:2], (x, y), atol=1e-6))


@pytest.fixture
def stage(addon):
    require_feature(addon, "collide")
    floor = scenes.grid("Floor", cells=10)              # unit quads from -5 to 5
    # Dips 0.1 below the floor, well inside the quad [0, 1]^2: crosses both its triangles.
    ball = scenes.uv_sphere("Ball", radius=0.5, segments=24, rings=12, location=(0.5, 0.5, 0.4))
    far = scenes.cube("Far", size=1.0, location=(4.0, 4.0, 0.5))
    bpy.context.view_layer.objects.active = ball
    scenes.update()
    return dict(floor=floor, ball=ball, far=far)


def test_finds_the_touching_floor_triangles_only(addon, kdcast, stage):
    before = {name: scenes.snapshot(obj) for name, obj in stage.items()}
    assert bpy.ops.kdcast.detect_collisions() == {"FINISHED"}
    result = addon.session.state().last_collision
    assert result["object"] == "Ball"
    assert result["polygons"] == {"Floor": [floor_quad(stage["floor"], 0.5, 0.5)]}
    assert result["count"] == 2
    arrays = addon.session.state().arrays
    assert not set(result["triangles"]) & set(arrays.triangles_of("Ball"))  # own ones excluded
    overlay = bpy.data.objects["kdcast Collisions"]
    assert len(overlay.data.polygons) == 2
    assert overlay.users_collection[0].name == "kdcast Highlights"
    for name, obj in stage.items():  # user meshes untouched
        np.testing.assert_array_equal(scenes.snapshot(obj)[0], before[name][0])


def test_wall_faces_touching_the_ball(addon, stage):
    wall = scenes.cube("Wall", size=1.0, location=(1.2, 0.5, 1.0))  # x 0.7..1.7, z 0.5..1.5
    scenes.update()
    bpy.ops.kdcast.detect_collisions()
    result = addon.session.state().last_collision
    expected = polygons_with_normal(wall, (-1, 0, 0)) + polygons_with_normal(wall, (0, 0, -1))
    assert result["polygons"]["Wall"] == sorted(expected)
    assert "Far" not in result["objects"]


def test_same_as_brute_force_collide(addon, kdcast, stage):
    scenes.cube("Wall", size=1.0, location=(1.2, 0.5, 1.0))
    scenes.update()
    bpy.ops.kdcast.detect_collisions()
    state = addon.session.state()
    arrays = state.arrays
    own = arrays.triangles_of("Ball")
    used, compact = np.unique(arrays.triangles[own], return_inverse=True)
    brute = kdcast.BruteForce(arrays.vertices, arrays.triangles)
    expected = kdcast.collide(brute, arrays.vertices[used], compact.reshape(-1, 3), exclude=own)
    np.testing.assert_array_equal(state.last_collision["triangles"], expected)


def test_moving_only_the_active_object_reuses_the_tree(addon, stage):
    bpy.ops.kdcast.detect_collisions()
    tree = addon.session.state().tree
    stage["ball"].location = (-3.0, 3.0, 2.0)  # now clear of everything
    scenes.update()
    bpy.ops.kdcast.detect_collisions()
    state = addon.session.state()
    assert state.tree is tree and state.last_collision["count"] == 0
    stage["far"].location.z += 0.1  # another object moved: the tree must be rebuilt
    scenes.update()
    bpy.ops.kdcast.detect_collisions()
    assert addon.session.state().tree is not tree


def test_live_mode_follows_the_object(addon, stage):
    from kdcast_blender import collisions
    settings = bpy.context.scene.kdcast
    settings.collision_live = True
    assert collisions.is_live()
    stage["ball"].location = (4.0, 4.0, 1.3)  # dips into the top of "Far"
    scenes.update()
    result = addon.session.state().last_collision
    assert result["object"] == "Ball" and result["polygons"] == {
        "Far": polygons_with_normal(stage["far"], (0, 0, 1))}
    settings.collision_live = False
    assert not collisions.is_live()
    stage["ball"].location = (0.5, 0.5, 0.4)
    scenes.update()
    assert addon.session.state().last_collision is result  # no handler any more


@pytest.mark.parametrize("active, message", [
    (None, "No active object"),
    ("camera", "is a camera, not a mesh"),
    ("hidden", "has no visible triangles"),
])
def test_bad_active_object_is_a_clear_error(addon, stage, active, message):
    if active == "camera":
        bpy.context.view_layer.objects.active = scenes.camera()
    elif active == "hidden":
        stage["ball"].hide_render = True
    else:
        bpy.context.view_layer.objects.active = None
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.kdcast.detect_collisions()


def test_live_mode_follows_a_loaded_file(addon, stage, tmp_path):
    from kdcast_blender import collisions
    path = str(tmp_path / "live.blend")
    bpy.context.scene.kdcast.collision_live = True
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    bpy.context.scene.kdcast.collision_live = False
    assert not collisions.is_live()
    bpy.ops.wm.open_mainfile(filepath=path)
    try:
        assert collisions.is_live()
    finally:
        bpy.context.scene.kdcast.collision_live = False
    assert not collisions.is_live()


def test_highlight_shows_its_colour_in_solid_shading(addon, stage):
    """Solid shading's default colour type is Material: the overlay's material carries the red;
    its object colour carries it for the Object colour type; no black wire over it."""
    from kdcast_blender.collisions import COLLISION_COLOR
    materials_before = set(bpy.data.materials)
    assert bpy.ops.kdcast.detect_collisions() == {"FINISHED"}
    overlay = bpy.data.objects["kdcast Collisions"]
    material = overlay.data.materials[0]
    assert tuple(material.diffuse_color) == pytest.approx(COLLISION_COLOR)
    assert tuple(overlay.color) == pytest.approx(COLLISION_COLOR)
    assert not overlay.show_wire and overlay.show_in_front
    assert bpy.ops.kdcast.clear_collisions() == {"FINISHED"}
    assert set(bpy.data.materials) == materials_before  # its material goes with it
