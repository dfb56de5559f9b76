"""A geometry-nodes scatter scene: COUNT instances of one mesh on a floor, saved as a .blend.

    blender -b --factory-startup --python-exit-code 1 -P blender_scripts/scatter_scene.py -- \\
        --out scene.blend [--count 100] [--mesh bunny|horse|cat|asteroid|ico] [--seed 0]

An "Instance on Points" of the mesh (one of glmark2's scans through bench/real_meshes.py, or an
ico sphere) on a jittered square grid, each instance turned about Z and scaled at random by the
node tree, plus a floor, a camera that sees them all and a point light: the scene of the
instancing measurements (kdcast_run.py on it, docs/benchmarks.md) and of tests/headless.
"""

import argparse
import math
import os
import sys

import bpy
import numpy as np
from mathutils import Vector

SCRIPTS = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(SCRIPTS), "bench"))
sys.path.insert(0, SCRIPTS)

import headless  # noqa: E402
import real_meshes  # noqa: E402


def parse_arguments(argv):
    parser = argparse.ArgumentParser(prog="scatter_scene.py", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the .blend file to write")
    parser.add_argument("--count", type=headless.positive_int, default=100)
    parser.add_argument("--mesh", choices=tuple(real_meshes.REAL_MESHES) + ("ico",), default="bunny")
    parser.add_argument("--seed", type=int, default=0)
    return parser.parse_args(argv)


def mesh_data(name, vertices, triangles):
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", np.ascontiguousarray(vertices, np.float32).ravel())
    mesh.loops.add(3 * len(triangles))
    mesh.loops.foreach_set("vertex_index", np.ascontiguousarray(triangles, np.int32).ravel())
    mesh.polygons.add(len(triangles))
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(triangles), 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(triangles), 3, np.int32))
    mesh.update()
    return mesh


def source_mesh(kind):
    """The instanced mesh, about one unit across, resting on z = 0."""
    if kind == "ico":
        import bmesh
        mesh = bpy.data.meshes.new("Ico")
        bm = bmesh.new()
        bmesh.ops.create_icosphere(bm, subdivisions=3, **{"radius" if bpy.app.version >= (3, 0, 0)
                                                          else "diameter": 0.5})
        bm.to_mesh(mesh)
        bm.free()
        mesh.transform(__import__("mathutils").Matrix.Translation((0, 0, 0.5)))
        return mesh
    vertices, triangles = real_meshes.load_real_mesh(kind)
    vertices = vertices.astype(np.float64)
    vertices -= (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    vertices /= np.ptp(vertices, axis=0).max()
    if kind == "bunny":  # the OBJ scan is Y-up: make it Z-up (the 3DS ones are Z-up already)
        vertices = vertices[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    vertices[:, 2] -= vertices[:, 2].min()  # standing on the floor
    return mesh_data(kind.capitalize(), vertices, triangles)


def geometry_nodes_group(name):
    """An empty geometry-nodes group with a Geometry input and output (4.0 moved them to
    tree.interface)."""
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    if hasattr(tree, "interface"):  # Blender 4.0+
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    else:
        tree.inputs.new("NodeSocketGeometry", "Geometry")
        tree.outputs.new("NodeSocketGeometry", "Geometry")
    return tree


def scatter_tree(instanced, seed):
    tree = geometry_nodes_group("Scatter")
    nodes, links = tree.nodes, tree.links
    group_in, group_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    points = nodes.new("GeometryNodeMeshToPoints")
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = instanced
    turn = nodes.new("FunctionNodeRandomValue")
    turn.data_type = "FLOAT_VECTOR"
    turn.inputs["Min"].default_value = (0.0, 0.0, 0.0)
    turn.inputs["Max"].default_value = (0.0, 0.0, 2 * math.pi)
    turn.inputs["Seed"].default_value = seed
    size = nodes.new("FunctionNodeRandomValue")
    size.data_type = "FLOAT"
    float_min = next(s for s in size.inputs if s.name == "Min" and s.type == "VALUE")
    float_max = next(s for s in size.inputs if s.name == "Max" and s.type == "VALUE")
    float_min.default_value, float_max.default_value = 0.7, 1.2
    size.inputs["Seed"].default_value = seed + 1
    links.new(group_in.outputs[0], points.inputs[0])
    links.new(points.outputs[0], on_points.inputs["Points"])
    links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    links.new(next(s for s in turn.outputs if s.type == "VECTOR"), on_points.inputs["Rotation"])
    links.new(next(s for s in size.outputs if s.type == "VALUE"), on_points.inputs["Scale"])
    links.new(on_points.outputs[0], group_out.inputs[0])
    return tree


def build(count, kind, seed):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    source = bpy.data.objects.new("Source", source_mesh(kind))
    scene.collection.objects.link(source)
    source.hide_render = True
    source.location = (0.0, 0.0, -10.0)
    side = math.ceil(math.sqrt(count))
    spacing = 1.3
    rng = np.random.default_rng(seed)
    cells = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:count]
    xy = (cells - (side - 1) / 2) * spacing + rng.uniform(-0.2, 0.2, (count, 2))
    points = np.column_stack([xy, np.zeros(count)])
    carrier_mesh = bpy.data.meshes.new("Points")
    carrier_mesh.vertices.add(count)
    carrier_mesh.vertices.foreach_set("co", points.astype(np.float32).ravel())
    carrier_mesh.update()
    carrier = bpy.data.objects.new("Scatter", carrier_mesh)
    scene.collection.objects.link(carrier)
    carrier.modifiers.new("Scatter", "NODES").node_group = scatter_tree(source, seed)
    half = side * spacing / 2 + 1.0
    floor = mesh_data("Floor", [(-half, -half, 0), (half, -half, 0), (half, half, 0), (-half, half, 0)],
                      [(0, 1, 2), (0, 2, 3)])
    scene.collection.objects.link(bpy.data.objects.new("Floor", floor))
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location = (0.0, -1.6 * half, 1.2 * half)
    camera.rotation_euler = (Vector((0, 0, 0)) - camera.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera
    light = bpy.data.objects.new("Light", bpy.data.lights.new("Light", "POINT"))
    scene.collection.objects.link(light)
    light.location = (0.4 * half, -0.8 * half, 2.0 * half)
    return scene


def main():
    args = parse_arguments(headless.script_arguments())
    build(args.count, args.mesh, args.seed)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.out), check_existing=False)
    print("scatter_scene: {} instances of the {} in {}".format(args.count, args.mesh, args.out))


if __name__ == "__main__":
    main()
