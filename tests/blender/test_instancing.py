"""Instanced scenes: each unique mesh exported once, a two-level tree (kdcast.InstanceTree), and
every result equal to the flattened scene's (Instancing Off) up to float rounding."""

import json
import math

import bpy
import numpy as np
import pytest

import scenes
from conftest import require_feature

WIDTH, HEIGHT = 96, 72


def collection_instances():
    """A collection of a two-material box and a sphere, shown four times: rotated, scaled
    non-uniformly, mirrored."""
    box = scenes.cube("Box", size=0.8, location=(0.0, 0.0, 0.4))
    box.data.materials.append(scenes.principled_material("Red", (0.8, 0.1, 0.1), roughness=0.3))
    box.data.materials.append(scenes.principled_material("Blue", (0.1, 0.2, 0.8)))
    box.data.polygons[0].material_index = 1
    box.data.polygons[3].material_index = 1
    ball = scenes.uv_sphere("Ball", radius=0.35, location=(0.6, 0.5, 0.35))
    scenes.assign(ball, scenes.principled_material("Green", (0.1, 0.7, 0.2), roughness=0.6))
    collection = scenes.source_collection("Props", box, ball)
    scenes.collection_instance("Props A", collection, location=(-2.5, 0.0, 0.0))
    scenes.collection_instance("Props B", collection, location=(0.0, 1.0, 0.0),
                               rotation=(0.0, 0.0, 0.7), scale=(1.4, 0.8, 1.1))
    scenes.collection_instance("Props C", collection, location=(2.5, -0.5, 0.0),
                               scale=(-1.0, 1.0, 1.0))
    scenes.collection_instance("Props D", collection, location=(1.0, 2.5, 0.5),
                               rotation=(0.4, 0.3, 0.0))
    scenes.floor_camera_light()


def linked_duplicates():
    """One mesh object and three Alt+D copies (one mirrored), one copy with its own modifier."""
    box = scenes.cube("Crate", size=1.0, location=(-2.0, 0.0, 0.5))
    scenes.assign(box, scenes.principled_material("Red", (0.8, 0.1, 0.1), roughness=0.3))
    scenes.linked_duplicate(box, "Crate.001", (0.0, 0.5, 0.6), rotation=(0.0, 0.0, 0.6))
    scenes.linked_duplicate(box, "Crate.002", (2.0, -0.5, 0.5), scale=(1.0, -1.5, 1.0))
    own = scenes.linked_duplicate(box, "Crate.003", (0.5, 2.5, 0.5))
    own.modifiers.new("Bevel", "BEVEL")  # its own evaluated mesh: not an instance of the others
    scenes.floor_camera_light()


def vertex_instances():
    """Vertex instancing: a cube on each vertex of a (mirrored) parent."""
    parent = scenes.mesh_object("Dots", [(-2, 0, 0.5), (0, 1, 0.5), (2, -1, 0.8)], [])
    parent.instance_type = "VERTS"
    parent.scale = (1.0, -1.0, 1.0)
    child = scenes.cube("Dice", size=0.6)
    scenes.assign(child, scenes.principled_material("Blue", (0.1, 0.2, 0.8)))
    child.parent = parent
    scenes.floor_camera_light()


def face_instances():
    """Face instancing: a cone on each face of a turned grid, scaled by the face size."""
    parent = scenes.grid("Tiles", cells=3, cell_size=1.5, location=(0.0, 0.5, 0.4))
    parent.rotation_euler = (0.3, 0.0, 0.4)
    parent.instance_type = "FACES"
    parent.use_instance_faces_scale = True
    cone = scenes.bmesh_object("Cone", lambda bm: __import__("bmesh").ops.create_cone(
        bm, cap_ends=True, segments=8, radius1=0.4, radius2=0.0, depth=0.8))
    scenes.assign(cone, scenes.principled_material("Red", (0.8, 0.1, 0.1)))
    cone.parent = parent
    scenes.floor_camera_light()


def particle_instances():
    """A hair particle system showing an object at each of 25 hairs."""
    emitter = scenes.grid("Meadow", cells=4, cell_size=1.2, location=(0.0, 0.5, 0.2))
    emitter.modifiers.new("Particles", "PARTICLE_SYSTEM")
    particles = emitter.particle_systems[0].settings
    particles.type = "HAIR"
    particles.count = 25
    particles.hair_length = 0.5
    particles.render_type = "OBJECT"
    dice = scenes.cube("Die", size=0.4, location=(0.0, 0.0, 15.0))
    scenes.assign(dice, scenes.principled_material("Blue", (0.1, 0.2, 0.8)))
    particles.instance_object = dice
    particles.particle_size = 0.8
    emitter.show_instancer_for_render = True
    scenes.floor_camera_light()


SCENES = {"collection": collection_instances, "geometry nodes": scenes.pebble_scatter,
          "linked duplicates": linked_duplicates, "vertex instancing": vertex_instances,
          "face instancing": face_instances, "particles": particle_instances}


@pytest.fixture
def settings(addon):
    require_feature(addon, "render")
    settings = bpy.context.scene.kdcast
    settings.resolution_x, settings.resolution_y = WIDTH, HEIGHT
    settings.tone = "CLIP"
    return settings


def render(settings, instancing, **values):
    settings.instancing = instancing
    for key, value in values.items():
        setattr(settings, key, value)
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    image = bpy.data.images["kdcast Preview"]
    pixels = np.empty(WIDTH * HEIGHT * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(HEIGHT, WIDTH, 4)[..., :3].copy()


def assert_same_image(instanced, flat):
    """Equal up to float rounding: the 8-bit images agree but for a few rounding-sensitive
    pixels (a shadow ray grazing an edge, a value on a level boundary), each by little."""
    differs = np.any(np.abs(instanced - flat) > 1.5 / 255, axis=2)
    assert differs.mean() <= 0.005, "{} of {} pixels differ".format(differs.sum(), differs.size)
    assert np.abs(instanced - flat).mean() < 1e-3
    assert np.mean(np.any(np.abs(flat - 0.25) > 1e-3, axis=2)) > 0.3  # the scene is in view


@pytest.mark.parametrize("name", SCENES)
def test_export_keeps_each_mesh_once_and_flattens_to_the_plain_export(addon, settings, name):
    SCENES[name]()
    depsgraph = scenes.update()
    instanced = addon.export.export_instanced(depsgraph)
    flat = addon.export.export_scene(depsgraph)
    assert instanced.repeats and instanced.mesh_count < instanced.instance_count
    assert instanced.triangle_count == flat.triangle_count
    assert instanced.unique_triangles < instanced.triangle_count
    again = instanced.flatten()
    np.testing.assert_array_equal(again.triangles, flat.triangles)
    np.testing.assert_allclose(again.vertices, flat.vertices, atol=1e-6)
    np.testing.assert_array_equal(again.triangle_material, flat.triangle_material)
    assert [(o.name, o.instancer) for o in again.objects] == [(o.name, o.instancer)
                                                              for o in flat.objects]


def test_the_same_mesh_is_found_in_each_kind(addon, settings):
    """The sharing key in this Blender: every kind of repeat shares one exported mesh."""
    collection_instances()
    arrays = addon.export.export_instanced(scenes.update())
    names = [o.name for o in arrays.objects]
    by_name = {n: {int(arrays.instance_mesh[i]) for i, o in enumerate(names) if o == n}
               for n in names}
    assert len(by_name["Box"]) == 1 and len(by_name["Ball"]) == 1
    assert names.count("Box") == 4 and names.count("Ball") == 4
    assert arrays.mesh_count == 3  # box, ball, floor


def test_linked_duplicate_with_its_own_modifier_is_its_own_mesh(addon, settings):
    linked_duplicates()
    arrays = addon.export.export_instanced(scenes.update())
    mesh_of = {o.name: int(m) for o, m in zip(arrays.objects, arrays.instance_mesh)}
    assert mesh_of["Crate"] == mesh_of["Crate.001"] == mesh_of["Crate.002"]
    assert mesh_of["Crate.003"] != mesh_of["Crate"]


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("shading, smooth", [("SIMPLE", False), ("SHADOWS", False),
                                             ("BRDF", True)])
def test_preview_through_the_two_level_tree_equals_the_flattened_one(addon, kdcast, settings,
                                                                      name, shading, smooth):
    SCENES[name]()
    if smooth and name == "geometry nodes":  # see the test below
        bpy.data.objects["Scatter"].scale = (1.1, 1.1, 1.1)
    scenes.update()
    flat = render(settings, "OFF", shading=shading, smooth_normals=smooth)
    state = addon.session.state()
    assert isinstance(state.tree, kdcast.KdTree) and state.stats.get("instances") is None
    instanced = render(settings, "AUTO")
    state = addon.session.state()
    assert isinstance(state.tree, kdcast.InstanceTree)
    assert state.render_route == "two-level kd-tree"
    assert state.stats["instances"] > state.stats["meshes"]
    assert_same_image(instanced, flat)


def test_smooth_normals_under_a_non_uniform_scale_follow_blender(addon, kdcast, settings):
    """Smooth shading of a non-uniformly scaled instance interpolates inverse-transpose(L) n
    unnormalised (as Blender's viewport does), the flattened export unit normals per vertex: a
    real, small difference on the squashed pebbles (measured: 92 of 6,912 pixels, at most 6 of
    255 levels), none where the scale is uniform (the test above)."""
    scenes.pebble_scatter()
    scenes.update()
    flat = render(settings, "OFF", shading="BRDF", smooth_normals=True)
    instanced = render(settings, "AUTO")
    level = np.abs(instanced - flat).max(axis=2) * 255
    assert (level > 1.5).mean() < 0.03 and level.max() <= 10
    flat_shaded = render(settings, "OFF", smooth_normals=False)
    assert_same_image(render(settings, "AUTO"), flat_shaded)


@pytest.mark.parametrize("accelerator, shading", [("BRUTE", "SIMPLE"), ("KDTREE", "COST")])
def test_linear_list_and_cost_view_trace_the_flattened_scene(addon, kdcast, settings,
                                                             accelerator, shading):
    collection_instances()
    scenes.update()
    flat = render(settings, "OFF", accelerator=accelerator, shading=shading)
    instanced = render(settings, "AUTO")
    state = addon.session.state()
    assert isinstance(state.tree, kdcast.InstanceTree)  # the session keeps the two-level tree
    assert state.render_route.startswith("flattened")
    np.testing.assert_allclose(instanced, flat, atol=1e-6)


def test_a_scene_without_repeats_builds_the_plain_tree(addon, kdcast, settings):
    scenes.the_scene()
    bpy.ops.kdcast.build_tree()
    state = addon.session.state()
    assert isinstance(state.tree, kdcast.KdTree) and state.stats.get("instances") is None


def test_report_gives_instances_meshes_and_triangles(addon, kdcast, settings, tmp_path):
    scenes.pebble_scatter()
    scenes.update()
    render(settings, "AUTO")
    settings.report_json_path = str(tmp_path / "report.json")
    settings.report_markdown_path = str(tmp_path / "report.md")
    assert bpy.ops.kdcast.write_report() == {"FINISHED"}
    report = json.loads((tmp_path / "report.json").read_text())
    arrays = addon.session.state().arrays
    assert report["instancing"] == "two-level"
    assert report["instances"] == 21 and report["meshes"] == 2  # 20 pebbles + the floor
    assert report["shown_triangles"] == report["triangles"] == arrays.flatten().triangle_count
    assert report["unique_triangles"] == sum(len(m.triangles) for m in arrays.meshes)
    assert report["memory_bytes"] > 0
    markdown = (tmp_path / "report.md").read_text()
    assert "| instances | 21 |" in markdown and "| instancing | two-level |" in markdown
    render(settings, "OFF")
    assert bpy.ops.kdcast.write_report() == {"FINISHED"}
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["instancing"] == "flattened" and report["instances"] is None


def test_moving_an_instance_updates_only_the_top_level(addon, kdcast, settings):
    linked_duplicates()
    scenes.update()
    first = render(settings, "AUTO")
    state = addon.session.state()
    tree = state.tree
    assert state.stats["update"] is None
    bpy.data.objects["Crate.001"].location.x += 0.7
    scenes.update()
    moved = render(settings, "AUTO")
    state = addon.session.state()
    assert state.tree is tree and state.stats["update"].startswith("top level only")
    # The kept top level says whether its planes were refitted or it was rebuilt.
    how = {"refit": "(refitted)", "rebuilt": "(rebuilt)"}[tree.stats["top_level"]]
    assert how in state.stats["update"]
    assert not np.allclose(moved, first)
    # The same picture as a fresh build of the moved scene.
    addon.session.reset()
    fresh = render(settings, "AUTO")
    np.testing.assert_allclose(moved, fresh, atol=1e-6)
    # A change of the geometry itself is a full build again.
    bpy.data.objects["Crate"].data.vertices[0].co.z += 0.2
    scenes.update()
    render(settings, "AUTO")
    assert addon.session.state().stats["update"] is None


def test_a_zero_scale_instance_is_exported_flat(addon, kdcast, settings):
    """A singular transform (scale 0 on one axis) cannot enter an InstanceTree: that instance
    is kept as its own world-space mesh, drawn as Blender draws it (a flat shape)."""
    linked_duplicates()
    bpy.data.objects["Crate.001"].scale = (1.0, 1.0, 0.0)
    scenes.update()
    flat = render(settings, "OFF")
    instanced = render(settings, "AUTO")
    assert isinstance(addon.session.state().tree, kdcast.InstanceTree)
    assert_same_image(instanced, flat)


def test_build_tree_reports_the_instances(addon, kdcast, settings):
    scenes.pebble_scatter()
    scenes.update()
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    stats = addon.session.state().stats
    assert stats["instances"] == 21 and stats["unique_triangles"] < stats["triangles"]
    assert "instances of 2 meshes" in addon.tree_build.stats_summary(stats)
    assert math.isfinite(stats["build_seconds"])


# ----------------------------------------------------------------------------------------------
# Pick, collide and boxes on the two-level tree, against the flattened one

def camera_rays(count, seed=0):
    """Rays from the camera towards random points of the floor's middle."""
    rng = np.random.default_rng(seed)
    origin = np.array(bpy.context.scene.camera.location)
    targets = np.column_stack([rng.uniform(-3.5, 3.5, count), rng.uniform(-2.5, 3.0, count),
                               rng.uniform(0.0, 1.2, count)])
    return origin, targets - origin


def picks(settings, instancing, origin, directions):
    settings.instancing = instancing
    out = []
    for direction in directions:
        result = bpy.ops.kdcast.select_triangle(origin=origin, direction=direction)
        out.append(dict(addon_state().last_pick) if "FINISHED" in result else None)
    return out


def addon_state():
    import kdcast_blender
    return kdcast_blender.session.state()


@pytest.mark.parametrize("name", ["collection", "geometry nodes", "linked duplicates"])
def test_pick_names_the_instance_its_instancer_and_face_as_the_flattened_tree(addon, kdcast,
                                                                            settings, name):
    SCENES[name]()
    scenes.update()
    origin, directions = camera_rays(40)
    flat = picks(settings, "OFF", origin, directions)
    assert isinstance(addon.session.state().tree, kdcast.KdTree)
    instanced = picks(settings, "AUTO", origin, directions)
    assert isinstance(addon.session.state().tree, kdcast.InstanceTree)
    hit_instances = 0
    for a, b in zip(instanced, flat):
        assert (a is None) == (b is None)
        if a is None:
            continue
        for key in ("object", "instancer", "polygon", "triangle", "face_selected"):
            assert a[key] == b[key], (key, a, b)
        assert a["distance"] == pytest.approx(b["distance"], rel=1e-5, abs=1e-5)
        assert b["instance"] is None and a["instance"] is not None
        hit_instances += a["instancer"] is not None or a["object"] != "Floor"
    assert hit_instances >= 5  # the rays hit repeated geometry, not only the floor
    overlay = bpy.data.objects["kdcast Picked Triangle"]
    assert len(overlay.data.polygons) == 1


def test_collide_the_active_object_against_instances(addon, kdcast, settings):
    """A ball dropped among linked duplicates and a collection's instances touches the same
    triangles as in the flattened scene."""
    collection_instances()
    linked = scenes.cube("Crate", size=1.0, location=(-1.0, -2.0, 0.5))
    scenes.linked_duplicate(linked, "Crate.001", (0.2, -2.2, 0.5), rotation=(0.0, 0.0, 0.5))
    ball = scenes.uv_sphere("Probe", radius=0.9, segments=24, rings=12, location=(-0.4, -1.9, 0.6))
    bpy.context.view_layer.objects.active = ball
    scenes.update()
    results = {}
    for instancing in ("OFF", "AUTO"):
        settings.instancing = instancing
        assert bpy.ops.kdcast.detect_collisions() == {"FINISHED"}
        results[instancing] = addon.session.state().last_collision
    assert isinstance(addon.session.state().tree, kdcast.InstanceTree)
    flat, instanced = results["OFF"], results["AUTO"]
    assert flat["count"] > 10 and set(flat["objects"]) >= {"Crate", "Crate.001", "Floor"}
    assert instanced["objects"] == flat["objects"] and instanced["polygons"] == flat["polygons"]
    np.testing.assert_array_equal(instanced["triangles"], flat["triangles"])
    overlay = bpy.data.objects["kdcast Collisions"]
    assert len(overlay.data.polygons) == flat["count"]
    # Moving the probe onto a collection instance's box: found through the instance's transform.
    ball.location = (-2.5, 0.0, 0.9)
    scenes.update()
    settings.instancing = "OFF"
    bpy.ops.kdcast.detect_collisions()
    flat = dict(addon.session.state().last_collision)
    settings.instancing = "AUTO"
    bpy.ops.kdcast.detect_collisions()
    instanced = addon.session.state().last_collision
    assert "Props A" in flat["objects"]
    assert instanced["polygons"] == flat["polygons"]


def test_live_collisions_follow_a_linked_duplicate_and_update_only_the_top_level(addon, kdcast,
                                                                              settings):
    """Live mode on an instanced scene: the probe is itself one of three Alt+D copies; moving
    it re-runs the test from the depsgraph handler, on a tree whose top level was updated."""
    from kdcast_blender import collisions
    crate = scenes.cube("Crate", size=1.0, location=(-2.0, 0.0, 0.5))
    scenes.linked_duplicate(crate, "Crate.001", (0.0, 0.0, 0.5))
    probe = scenes.linked_duplicate(crate, "Crate.002", (3.0, 0.0, 0.5))
    scenes.floor_camera_light()
    bpy.context.view_layer.objects.active = probe
    scenes.update()
    assert bpy.ops.kdcast.detect_collisions() == {"FINISHED"}
    tree = addon.session.state().tree
    assert isinstance(tree, kdcast.InstanceTree)
    assert set(addon.session.state().last_collision["objects"]) == {"Floor"}
    settings.collision_live = True
    try:
        probe.location = (-1.3, 0.2, 0.6)  # into the first crate
        scenes.update()
        result = addon.session.state().last_collision
        assert result["object"] == "Crate.002" and "Crate" in result["objects"]
        assert addon.session.state().tree is tree
        assert addon.session.state().stats["update"].startswith("top level only")
    finally:
        settings.collision_live = False
    assert not collisions.is_live()


def test_boxes_draw_the_top_level(addon, kdcast, settings):
    scenes.pebble_scatter()
    scenes.update()
    settings.box_min_depth, settings.box_max_depth = 0, 30
    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    tree = addon.session.state().tree
    assert isinstance(tree, kdcast.InstanceTree)
    drawn = [o for o in bpy.data.collections["kdcast Boxes"].objects]
    assert sum(len(o.data.edges) for o in drawn) == 12 * tree.stats["nodes"]


def test_boxes_of_the_active_objects_mesh_tree_stand_where_it_does(addon, kdcast, settings):
    linked_duplicates()
    crate = bpy.data.objects["Crate.001"]
    bpy.context.view_layer.objects.active = crate
    scenes.update()
    settings.box_min_depth, settings.box_max_depth = 0, 0
    settings.box_level = "OBJECT"
    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    assert isinstance(addon.session.state().tree, kdcast.InstanceTree)
    root = bpy.data.objects["kdcast Boxes d00"]
    corners = np.array([tuple(v.co) for v in root.data.vertices])
    # The root box of the crate's own tree, turned and moved with the crate (a unit cube).
    local = np.array([tuple(crate.matrix_world.inverted() @ __import__("mathutils").Vector(c))
                      for c in corners])
    np.testing.assert_allclose(np.abs(local), 0.5, atol=1e-4)
    bpy.context.view_layer.objects.active = None
    with pytest.raises(RuntimeError, match="make an object active"):
        bpy.ops.kdcast.show_boxes()


def test_boxes_of_a_mesh_of_two_materials_show_both_of_its_trees(addon, kdcast, settings):
    # The box has two material slots: the InstanceTree holds one mesh tree per slot, and the
    # active collection empty's first instance (the box) is both of them.
    collection_instances()
    bpy.context.view_layer.objects.active = bpy.data.objects["Props B"]
    scenes.update()
    settings.box_min_depth, settings.box_max_depth = 0, 60
    settings.box_level = "OBJECT"
    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    state = addon.session.state()
    native = state.arrays.native
    box = [i for i, o in enumerate(state.arrays.objects)
           if o.name == "Box" and o.instancer == "Props B"]
    parts = native.instance_part[native.instance_source == box[0]]
    assert len(parts) == 2
    nodes = sum(state.tree.meshes[int(p)].stats["nodes"] for p in parts)
    drawn = bpy.data.collections["kdcast Boxes"].objects
    assert sum(len(o.data.edges) for o in drawn) == 12 * nodes
    # The two roots together bound the whole box (0.8 wide), where it stands in Props B.
    settings.box_max_depth = 0
    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    root = bpy.data.objects["kdcast Boxes d00"]
    assert len(root.data.vertices) == 2 * 8
    mathutils = __import__("mathutils")
    to_box = (bpy.data.objects["Props B"].matrix_world @ bpy.data.objects["Box"].matrix_world
              ).inverted()
    local = np.array([tuple(to_box @ mathutils.Vector(v.co)) for v in root.data.vertices])
    np.testing.assert_allclose(local.min(axis=0), -0.4, atol=1e-4)
    np.testing.assert_allclose(local.max(axis=0), 0.4, atol=1e-4)


# ----------------------------------------------------------------------------------------------
# The memory guard before every build

@pytest.fixture
def free_memory(addon, monkeypatch):
    """Set the memory the guard sees as available (bytes)."""
    def set_free(value):
        monkeypatch.setattr(addon.memory_guard, "available_memory_bytes", lambda *a: value)
    return set_free


def test_a_build_that_would_not_fit_is_refused_with_the_numbers(addon, kdcast, settings,
                                                                 free_memory):
    scenes.pebble_scatter()
    scenes.update()
    before = scenes.snapshot(bpy.data.objects["Pebble"])
    free_memory(200_000)  # 0.2 MB
    with pytest.raises(RuntimeError, match=r"Cannot build the kd-tree: the build of [\d,]+ "
                                           r"triangles would need about [\d.]+ MB of memory, but "
                                           r"only 0\.2 MB is free; nothing was built\. To fit:.*"
                                           r"Instancing to Auto.*Draft preset"):
        bpy.ops.kdcast.build_tree()
    assert addon.session.state().tree is None
    with pytest.raises(RuntimeError, match="Cannot build the kd-tree"):
        bpy.ops.kdcast.render_preview()
    assert "kdcast Preview" not in bpy.data.images
    after = scenes.snapshot(bpy.data.objects["Pebble"])
    np.testing.assert_array_equal(before[0], after[0])


def test_with_instancing_off_the_refusal_says_what_auto_would_need(addon, kdcast, settings,
                                                                  free_memory):
    scenes.pebble_scatter()
    scenes.update()
    depsgraph = scenes.update()
    counts = addon.export.count_instances(depsgraph)
    instanced = addon.memory_guard.instanced_memory_bytes(
        kdcast, counts.mesh_triangles, counts.mesh_vertices, counts.instances)
    flat = addon.memory_guard.build_memory_bytes(kdcast, counts.triangles, counts.vertices)
    assert instanced < flat
    free_memory((instanced + flat) // 2)  # enough for the two-level tree only
    settings.instancing = "OFF"
    with pytest.raises(RuntimeError, match=r"with Instancing Auto this scene would need about"):
        bpy.ops.kdcast.build_tree()
    settings.instancing = "AUTO"
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    assert isinstance(addon.session.state().tree, kdcast.InstanceTree)
    # The same scene again: its tree is current, the guard is not asked again.
    free_memory(0)
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
