"""The add-on at the extremes: every operator on an empty scene, on a scene with only non-mesh
objects and on a mesh with NaN vertices (Blender allows them) gives a clear report and no crash;
a big scene (about 500k triangles) builds, draws and clears its boxes, and the memory the boxes
and the tree took is given back.

test_build.py checks the build operator's messages for the empty and NaN cases; this file runs
every operator through them.
"""

import gc
import math
import time
import weakref

import bpy
import pytest

import scenes

# (operator, keyword arguments) for everything a user can press in the panel.
OPERATORS = [
    ("build_tree", {}),
    ("render_preview", {}),
    ("show_boxes", {}),
    ("clear_boxes", {}),
    ("select_triangle", {"origin": (0.0, -5.0, 0.5), "direction": (0.0, 1.0, 0.0)}),
    ("detect_collisions", {}),
    ("clear_collisions", {}),
    ("write_report", {}),
]


def call(name, kwargs):
    """Runs bpy.ops.kdcast.<name>: returns its result set, or the RuntimeError text Blender raises
    for an operator that reported an error. Any other exception is a bug and propagates."""
    operator = getattr(bpy.ops.kdcast, name)
    try:
        return operator(**kwargs)
    except TypeError as e:
        if "keyword" in str(e) and kwargs:  # an operator without those properties: call it plainly
            return call(name, {})
        raise
    except RuntimeError as e:
        message = str(e)
        assert message.strip(), "an error report without a message"
        assert "Traceback" not in message, "the report is a traceback, not a message:\n" + message
        return message


def only_non_mesh_objects():
    scenes.camera()
    scenes.point_light()
    empty = bpy.data.objects.new("Empty", None)
    scenes.link(empty)
    curve = bpy.data.curves.new("EmptyCurve", "CURVE")   # a curve with no splines: no geometry
    scenes.link(bpy.data.objects.new("EmptyCurve", curve))
    scenes.update()


def nan_mesh():
    broken = scenes.cube("Broken")
    broken.data.vertices[2].co.z = float("nan")
    broken.data.vertices[5].co.x = float("inf")
    scenes.camera()
    scenes.point_light()
    scenes.update()
    return broken


SETUPS = {"empty": lambda: None, "only non-mesh objects": only_non_mesh_objects, "NaN vertices": nan_mesh}


@pytest.mark.parametrize("setup", sorted(SETUPS))
@pytest.mark.parametrize("name, kwargs", OPERATORS, ids=[o[0] for o in OPERATORS])
def test_every_operator_reports_clearly_without_geometry(addon, setup, name, kwargs):
    SETUPS[setup]()
    before = {o.name for o in bpy.data.objects}
    result = call(name, kwargs)
    if isinstance(result, str):
        # The error names what is wrong: no geometry / no camera / no tree / the broken object.
        words = ("triangle", "mesh", "camera", "tree", "build", "object", "active", "non-finite", "nothing",
                 "no ", "select")
        assert any(w in result.lower() for w in words), result
    else:
        assert result in ({"FINISHED"}, {"CANCELLED"}), result
    if setup == "NaN vertices" and name == "build_tree":
        assert isinstance(result, str) and "Broken" in result, result
    assert addon.session.state().tree is None or setup != "empty"
    # Nothing of the user's was touched (the add-on's own collections may appear).
    assert before <= {o.name for o in bpy.data.objects}


def test_nan_mesh_does_not_stop_a_good_scene_after_it_is_fixed(addon):
    broken = nan_mesh()
    assert isinstance(call("build_tree", {}), str)
    broken.data.vertices[2].co.z = 0.5
    broken.data.vertices[5].co.x = 0.5
    broken.data.update()
    scenes.update()
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    assert addon.session.state().stats["triangles"] == 12


def resident_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


BIG_CELLS = 500   # 500 x 500 quads: 500k triangles, the largest scene that keeps this test short


def test_big_scene_builds_draws_and_gives_memory_back_after_clear(addon):
    gc.collect()
    baseline = resident_bytes()
    start = time.monotonic()
    floor = scenes.grid("BigFloor", cells=BIG_CELLS, cell_size=0.02)
    scenes.uv_sphere("Ball", radius=1.0, segments=64, rings=32, location=(0.0, 0.0, 1.0))
    scenes.camera(location=(0.0, -8.0, 5.0), target=(0.0, 0.0, 0.5))
    scenes.point_light()
    scenes.update()

    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    state = addon.session.state()
    triangles = state.stats["triangles"]
    assert triangles >= 2 * BIG_CELLS ** 2
    tree_ref = weakref.ref(state.tree) if _weakrefable(state.tree) else None
    del state  # only the add-on's session may keep the tree alive

    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    boxes = bpy.data.collections.get("kdcast Boxes")
    assert boxes is not None and len(boxes.objects) > 0
    box_meshes = {o.data.name for o in boxes.objects}
    drawn = resident_bytes()
    assert drawn > baseline

    assert bpy.ops.kdcast.clear_boxes() == {"FINISHED"}
    assert bpy.data.collections.get("kdcast Boxes") is None
    assert not box_meshes & {m.name for m in bpy.data.meshes}, "the box meshes outlive Clear"

    # Removing the scene's geometry and rebuilding on nothing drops the big tree.
    bpy.data.batch_remove([floor, floor.data])
    for obj in [o for o in bpy.data.objects if o.type == "MESH"]:
        bpy.data.batch_remove([obj, obj.data])
    scenes.update()
    with pytest.raises(RuntimeError):
        bpy.ops.kdcast.build_tree()
    addon.session.reset()
    gc.collect()
    if tree_ref is not None:
        assert tree_ref() is None, "the big kd-tree is still referenced after the scene was cleared"
    released = resident_bytes()
    grown = drawn - baseline
    assert released - baseline <= 0.5 * grown + (64 << 20), (
        f"memory not given back: baseline {baseline >> 20} MiB, with boxes {drawn >> 20} MiB, "
        f"after Clear {released >> 20} MiB")
    assert time.monotonic() - start < 120, "the big scene took too long"


def _weakrefable(obj):
    try:
        weakref.ref(obj)
        return True
    except TypeError:
        return False
