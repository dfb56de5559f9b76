"""Small generated scenes for the add-on tests (built here with plain bpy, not by the add-on)."""

import bmesh
import bpy
import numpy as np
from mathutils import Vector

from scatter_scene import geometry_nodes_group  # blender_scripts/scatter_scene.py


def link(obj, collection=None):
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def mesh_object(name, vertices, faces, location=(0.0, 0.0, 0.0), collection=None):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(v) for v in vertices], [], [tuple(f) for f in faces])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    return link(obj, collection)


def bmesh_object(name, build, location=(0.0, 0.0, 0.0), collection=None):
    """An object whose mesh ``build(bm)`` fills with bmesh.ops."""
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    build(bm)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    return link(obj, collection)


def cube(name="Cube", size=1.0, location=(0.0, 0.0, 0.0), collection=None):
    return bmesh_object(name, lambda bm: bmesh.ops.create_cube(bm, size=size), location,
                        collection)


def uv_sphere(name="Sphere", radius=0.5, segments=16, rings=8, location=(0.0, 0.0, 0.0)):
    return bmesh_object(name, lambda bm: bmesh.ops.create_uvsphere(
        bm, u_segments=segments, v_segments=rings, radius=radius), location)


def grid(name="Floor", cells=10, cell_size=1.0, location=(0.0, 0.0, 0.0)):
    """A cells x cells grid of quads in z = 0, from -cells/2 to +cells/2 cell sizes."""
    n = cells + 1
    xs = (np.arange(n) - cells / 2.0) * cell_size
    vertices = [(x, y, 0.0) for y in xs for x in xs]
    faces = [(j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i)
             for j in range(cells) for i in range(cells)]
    return mesh_object(name, vertices, faces, location)


def camera(name="Camera", location=(0.0, -6.0, 4.0), target=(0.0, 0.0, 0.0), lens=35.0):
    data = bpy.data.cameras.new(name)
    data.lens = lens
    obj = link(bpy.data.objects.new(name, data))
    obj.location = location
    direction = Vector(target) - Vector(location)
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.camera = obj
    return obj


def point_light(name="Light", location=(3.0, -3.0, 6.0)):
    obj = link(bpy.data.objects.new(name, bpy.data.lights.new(name, "POINT")))
    obj.location = location
    return obj


def principled_material(name, base_color, roughness=0.5, metallic=0.0):
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    node = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    node.inputs["Base Color"].default_value = (*base_color, 1.0)
    node.inputs["Roughness"].default_value = roughness
    node.inputs["Metallic"].default_value = metallic
    return material


def assign(obj, material):
    obj.data.materials.append(material)
    return obj


def update():
    bpy.context.view_layer.update()
    return bpy.context.evaluated_depsgraph_get()


def evaluated_triangles(obj):
    """(world vertices of the triangles (F, 3, 3), polygon index (F,)) of an object, via to_mesh."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        matrix = evaluated.matrix_world
        corners = np.array([[tuple(matrix @ mesh.vertices[i].co) for i in tri.vertices]
                            for tri in mesh.loop_triangles], np.float64).reshape(-1, 3, 3)
        polygons = np.array([tri.polygon_index for tri in mesh.loop_triangles], np.int64)
    finally:
        evaluated.to_mesh_clear()
    return corners, polygons


def snapshot(obj):
    """Vertex positions and face selection of a mesh object (to check nothing else changed)."""
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    return co, len(mesh.polygons), len(mesh.vertices)


def the_scene():
    """A floor, a red cube, a green sphere, a camera and a point light."""
    floor = grid("Floor", cells=6)
    assign(floor, principled_material("Grey", (0.6, 0.6, 0.6)))
    box = cube("Box", size=1.5, location=(-0.8, 0.2, 0.75))
    assign(box, principled_material("Red", (0.8, 0.1, 0.1), roughness=0.3))
    ball = uv_sphere("Ball", radius=0.7, location=(1.0, -0.3, 0.7))
    assign(ball, principled_material("Green", (0.1, 0.7, 0.2), roughness=0.6))
    cam = camera(location=(0.0, -7.0, 4.0), target=(0.0, 0.0, 0.5))
    light = point_light(location=(2.0, -3.0, 5.0))
    update()
    return dict(floor=floor, box=box, ball=ball, camera=cam, light=light)



# ----------------------------------------------------------------------------------------------
# Instanced scenes (repeated geometry)

def gn_scatter(name, instanced, points, scale=0.5, location=(0.0, 0.0, 0.0),
               rotation=(0.0, 0.0, 0.0), object_scale=(1.0, 1.0, 1.0)):
    """An object whose geometry nodes put an instance of ``instanced`` (Object Info) on each of
    ``points`` (its own vertices), scaled by ``scale``; the object's own transform moves them
    all (rotated, non-uniformly scaled)."""
    carrier = mesh_object(name, points, [], location)
    carrier.rotation_euler = rotation
    carrier.scale = object_scale
    tree = geometry_nodes_group(name + " Scatter")
    nodes, links = tree.nodes, tree.links
    group_in, group_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    to_points = nodes.new("GeometryNodeMeshToPoints")
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = instanced
    info.transform_space = "ORIGINAL"
    links.new(group_in.outputs[0], to_points.inputs[0])
    links.new(to_points.outputs[0], on_points.inputs["Points"])
    links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    on_points.inputs["Scale"].default_value = (scale, scale, scale)
    links.new(on_points.outputs[0], group_out.inputs[0])
    carrier.modifiers.new("Scatter", "NODES").node_group = tree
    return carrier


def source_collection(name, *objects):
    """A collection holding ``objects``, excluded from the view layer (only its instances show)."""
    collection = bpy.data.collections.new(name)
    bpy.context.scene.collection.children.link(collection)
    for obj in objects:
        for user in list(obj.users_collection):
            user.objects.unlink(obj)
        collection.objects.link(obj)
    bpy.context.view_layer.layer_collection.children[name].exclude = True
    return collection


def collection_instance(name, collection, location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0),
                        scale=(1.0, 1.0, 1.0)):
    empty = link(bpy.data.objects.new(name, None))
    empty.instance_type = "COLLECTION"
    empty.instance_collection = collection
    empty.location, empty.rotation_euler, empty.scale = location, rotation, scale
    return empty


def linked_duplicate(obj, name, location, rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)):
    """Alt+D: a new object sharing ``obj``'s mesh (and so its materials)."""
    copy = link(bpy.data.objects.new(name, obj.data))
    copy.location, copy.rotation_euler, copy.scale = location, rotation, scale
    return copy


def floor_camera_light():
    """A grey floor, a camera looking down at it from the front and a point light: the stage of
    the instanced scenes."""
    floor = grid("Floor", cells=12)
    assign(floor, principled_material("Grey", (0.6, 0.6, 0.6)))
    camera(location=(0.5, -9.0, 6.0), target=(0.0, 0.0, 0.3))
    point_light(location=(2.0, -3.0, 6.0))


def pebble_scatter(rows=4, columns=5):
    """A geometry-nodes Instance on Points of one pebble (rows x columns instances) on a rotated,
    squashed carrier, on floor_camera_light()'s stage: an instanced scene."""
    pebble = uv_sphere("Pebble", radius=0.5, segments=12, rings=6, location=(0.0, 0.0, 20.0))
    assign(pebble, principled_material("Green", (0.1, 0.7, 0.2)))
    pebble.hide_render = True  # only its instances show
    pebble.hide_set(True)
    points = [(x, y, 0.3) for x in np.linspace(-3, 3, columns) for y in np.linspace(-2, 2, rows)]
    gn_scatter("Scatter", pebble, points, scale=0.6, rotation=(0.1, 0.0, 0.5),
               object_scale=(1.0, 1.3, 0.8))
    floor_camera_light()
