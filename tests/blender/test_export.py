"""Scene export: what the depsgraph renders, in world space, triangulated like Blender does."""

import bpy
import numpy as np
import pytest

import scenes


def export(addon, smooth_normals=False):
    depsgraph = scenes.update()
    return addon.export.export_scene(depsgraph, smooth_normals=smooth_normals)


def exported_corners(arrays, name):
    index = arrays.triangles_of(name)
    return arrays.vertices[arrays.triangles[index]].astype(np.float64), arrays.triangle_polygon[index]


def test_modifiers_applied_and_triangles_match_the_evaluated_mesh(addon):
    box = scenes.cube("Box", location=(1.0, 2.0, 3.0))
    box.rotation_euler = (0.3, 0.2, 0.1)
    box.scale = (2.0, 1.0, 0.5)
    box.modifiers.new("Subdivision", "SUBSURF").levels = 2
    arrays = export(addon)
    expected, polygons = scenes.evaluated_triangles(box)
    assert len(expected) == 6 * 16 * 2  # 2 subdivision levels: 16 quads per face, 2 triangles each
    assert arrays.triangle_count == len(expected)
    corners, exported_polygons = exported_corners(arrays, "Box")
    np.testing.assert_allclose(corners, expected, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(exported_polygons, polygons)
    assert arrays.triangles.dtype == np.int32 and arrays.vertices.dtype == np.float32


def test_hidden_non_render_and_non_mesh_objects_are_left_out(addon):
    scenes.cube("Shown")
    scenes.cube("NotRendered", location=(3, 0, 0)).hide_render = True
    scenes.cube("HiddenInViewport", location=(6, 0, 0)).hide_viewport = True
    scenes.cube("HiddenInLayer", location=(9, 0, 0)).hide_set(True)
    scenes.camera()
    light = scenes.point_light(location=(1.0, 2.0, 3.0))
    bpy.data.objects.new("Empty", None)
    arrays = export(addon)
    assert [o.name for o in arrays.objects] == ["Shown"]
    assert arrays.triangle_count == 12
    np.testing.assert_allclose(arrays.lights, [tuple(light.location)])


def test_collection_instances_are_expanded_in_world_space(addon):
    source = bpy.data.collections.new("Source")  # not linked to the scene: only instanced
    scenes.cube("Piece", collection=source)
    for i, x in enumerate((0.0, 5.0, 10.0)):
        empty = scenes.link(bpy.data.objects.new("Instancer{}".format(i), None))
        empty.instance_type = "COLLECTION"
        empty.instance_collection = source
        empty.location = (x, 0.0, 1.0)
    arrays = export(addon)
    assert arrays.triangle_count == 3 * 12
    assert sorted(o.instancer for o in arrays.objects) == ["Instancer0", "Instancer1",
                                                           "Instancer2"]
    assert all(o.name == "Piece" and o.is_instance for o in arrays.objects)
    centres = sorted(arrays.vertices[arrays.triangles[list(o.triangle_range)]].mean(axis=(0, 1))[0]
                     for o in arrays.objects)
    np.testing.assert_allclose(centres, [0.0, 5.0, 10.0], atol=1e-5)


def test_vertex_instancing_skips_a_hidden_instancer(addon):
    parent = scenes.mesh_object("Dots", [(0, 0, 0), (4, 0, 0), (0, 4, 0)], [(0, 1, 2)])
    parent.instance_type = "VERTS"
    parent.show_instancer_for_render = False
    child = scenes.cube("Child", size=0.5, location=(0, 0, 10))
    child.parent = parent
    arrays = export(addon)
    # One cube per parent vertex, plus the child itself (Blender draws it too), no parent face.
    assert sorted((o.name, o.instancer or "") for o in arrays.objects) == \
        [("Child", "")] + [("Child", "Dots")] * 3
    assert arrays.triangle_count == 4 * 12


def test_curves_and_text_are_converted(addon):
    curve_data = bpy.data.curves.new("Ring", "CURVE")
    curve_data.dimensions = "3D"
    curve_data.bevel_depth = 0.1
    spline = curve_data.splines.new("POLY")
    spline.points.add(3)
    for point, co in zip(spline.points, [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]):
        point.co = (*co, 1.0)
    spline.use_cyclic_u = True
    ring = scenes.link(bpy.data.objects.new("Ring", curve_data))
    text = scenes.link(bpy.data.objects.new("Label", bpy.data.curves.new("Label", "FONT")))
    text.data.body = "kd"
    text.location = (3, 0, 0)
    arrays = export(addon)
    for obj in (ring, text):
        expected, _ = scenes.evaluated_triangles(obj)
        assert len(expected) > 0
        corners, _ = exported_corners(arrays, obj.name)
        np.testing.assert_allclose(corners, expected, atol=1e-5)


def test_materials_principled_slots_and_object_colour(addon):
    two = scenes.grid("TwoMaterials", cells=2)  # 4 quads
    scenes.assign(two, scenes.principled_material("Blue", (0.1, 0.2, 0.9), roughness=0.25))
    scenes.assign(two, scenes.principled_material("Gold", (1.0, 0.8, 0.2), metallic=1.0))
    two.data.polygons[3].material_index = 1
    plain = scenes.cube("Plain", location=(5, 0, 0))
    plain.color = (0.3, 0.4, 0.5, 1.0)
    arrays = export(addon)
    diffuse = arrays.material_diffuse[arrays.triangle_material]
    specular = arrays.material_specular[arrays.triangle_material]
    index = arrays.triangles_of("TwoMaterials")
    gold = arrays.triangle_polygon[index] == 3
    np.testing.assert_allclose(diffuse[index[~gold]], [[0.1, 0.2, 0.9]] * int((~gold).sum()),
                               atol=1e-6)
    # A metal has no diffuse part and reflects its base colour.
    np.testing.assert_allclose(diffuse[index[gold]], 0.0, atol=1e-6)
    np.testing.assert_allclose(specular[index[gold]], [[1.0, 0.8, 0.2]] * int(gold.sum()),
                               atol=1e-6)
    np.testing.assert_allclose(diffuse[arrays.triangles_of("Plain")], [[0.3, 0.4, 0.5]] * 12,
                               atol=1e-6)
    # Smoother surfaces get a higher shininess exponent.
    blue = arrays.material_names.index("Blue")
    plain_entry = arrays.triangle_material[arrays.triangles_of("Plain")[0]]
    assert arrays.material_roughness[blue] > arrays.material_roughness[plain_entry]


def test_normals_only_for_smooth_shading(addon):
    ball = scenes.uv_sphere("Ball", radius=2.0, location=(1.0, 1.0, 1.0))
    ball.scale = (1.0, 1.0, 3.0)  # non-uniform: normals need the inverse transpose
    assert export(addon).vertex_normals is None
    arrays = export(addon, smooth_normals=True)
    normals = arrays.vertex_normals
    assert normals.shape == arrays.vertices.shape
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    # For an ellipsoid x^2/4 + y^2/4 + z^2/36 = 1 (about its centre) the normal is the gradient.
    p = arrays.vertices.astype(np.float64) - (1.0, 1.0, 1.0)
    gradient = p / np.array([4.0, 4.0, 36.0])
    gradient /= np.linalg.norm(gradient, axis=1, keepdims=True)
    assert np.mean(np.sum(gradient * normals, axis=1)) > 0.99


def test_kdcast_owned_objects_are_not_exported(addon):
    scenes.cube("User")
    owned = scenes.cube("Overlay", location=(4, 0, 0))
    owned[addon.owned.OWNED_KEY] = True
    arrays = export(addon)
    assert [o.name for o in arrays.objects] == ["User"]


def test_nan_vertex_names_the_object(addon):
    broken = scenes.cube("Broken")
    broken.data.vertices[5].co = (float("nan"), 0.0, 0.0)
    with pytest.raises(addon.export.ExportError, match="Broken.*vertex 5"):
        export(addon)


def test_empty_scene_exports_nothing(addon):
    scenes.camera()
    arrays = export(addon)
    assert arrays.triangle_count == 0 and arrays.vertices.shape == (0, 3)


def geometry_nodes_cubes_on_grid(obj, size):
    """Give ``obj`` a geometry-nodes modifier that instances a cube on each vertex of a 2x2 grid."""
    group = bpy.data.node_groups.new("CubesOnGrid", "GeometryNodeTree")
    if hasattr(group, "interface"):  # Blender 4.0+
        group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    else:
        group.outputs.new("NodeSocketGeometry", "Geometry")
    nodes, links = group.nodes, group.links
    grid = nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Vertices X"].default_value = 2
    grid.inputs["Vertices Y"].default_value = 2
    grid.inputs["Size X"].default_value = grid.inputs["Size Y"].default_value = 4.0
    cube = nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (size, size, size)
    instance = nodes.new("GeometryNodeInstanceOnPoints")
    output = nodes.new("NodeGroupOutput")
    links.new(grid.outputs["Mesh"], instance.inputs["Points"])
    links.new(cube.outputs["Mesh"], instance.inputs["Instance"])
    links.new(instance.outputs["Instances"], output.inputs[0])
    obj.modifiers.new("Cubes", "NODES").node_group = group


def test_geometry_nodes_instances_are_exported(addon):
    holder = scenes.mesh_object("Holder", [(0, 0, 0)], [], location=(10.0, 0.0, 0.0))
    geometry_nodes_cubes_on_grid(holder, size=0.5)
    arrays = export(addon)
    assert arrays.triangle_count == 4 * 12
    assert all(o.instancer == "Holder" for o in arrays.objects)
    corners = arrays.vertices[arrays.triangles]
    # Grid points at (+-2, +-2) around the holder; each cube spans 0.5.
    np.testing.assert_allclose(corners[..., 0].min(), 10.0 - 2.25, atol=1e-5)
    np.testing.assert_allclose(corners[..., 0].max(), 10.0 + 2.25, atol=1e-5)
    np.testing.assert_allclose(np.ptp(corners[..., 2]), 0.5, atol=1e-5)


def test_mesh_in_edit_mode_is_exported(addon):
    box = scenes.cube("Editing")
    box.modifiers.new("Subdivision", "SUBSURF").levels = 1
    bpy.context.view_layer.objects.active = box
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        arrays = export(addon)
        expected, _ = scenes.evaluated_triangles(box)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert arrays.triangle_count == len(expected) == 6 * 4 * 2
