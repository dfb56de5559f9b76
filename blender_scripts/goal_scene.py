"""The built-in default scene: a few coloured objects on a floor, with GOAL setting the tessellation.

Like the course framework, GOAL asks for "about this many triangles": the scene gets about
round(1.2 * GOAL) + 14 of them, shared out between the objects below (whole segment counts round it:
GOAL=100 -> 134, 1000 -> 1,210, 10k -> 12,014, 1M -> 1,200,196). It deliberately mixes densities, the case a kd-tree is for: a small, dense
"Core" sphere (half of all triangles) sits in the hole of a large, sparse "Ring" torus, next to a
medium "Ball", a "Pillar" ellipsoid, a 12-triangle "Crate" and a 2-triangle "Floor".

`build_goal_scene(goal)` works in `blender -b` and with the bpy wheels; meshes are generated with
numpy and handed to Blender with foreach_set, so even GOAL=1M takes about two seconds.
"""

import math

import bpy  # first: the bpy wheel puts mathutils on the path
import numpy as np
from mathutils import Vector

# Triangles that do not depend on GOAL: the floor (one quad) and the crate (a cube).
FIXED_TRIANGLES = 2 + 12
# Share of the GOAL-dependent triangles per object; the dense Core takes what is left.
SHARES = {"Ring": 0.15, "Ball": 0.20, "Pillar": 0.15}
# Smallest tessellations that still look like the shape.
MIN_SPHERE = (6, 3)      # (u segments, v rings): 24 triangles
MIN_TORUS = (6, 3)       # (major, minor segments): 36 triangles

# name: (diffuse RGB, specular RGB, roughness in [0, 1]); distinct hues so a render shows the objects.
MATERIALS = {
    "Floor": ((0.55, 0.55, 0.55), (0.04, 0.04, 0.04), 0.9),
    "Crate": ((0.80, 0.15, 0.10), (0.10, 0.10, 0.10), 0.6),
    "Ring": ((0.15, 0.35, 0.85), (0.30, 0.30, 0.30), 0.3),
    "Core": ((0.95, 0.70, 0.15), (0.90, 0.75, 0.35), 0.2),
    "Ball": ((0.20, 0.75, 0.30), (0.20, 0.20, 0.20), 0.4),
    "Pillar": ((0.60, 0.30, 0.80), (0.25, 0.25, 0.25), 0.5),
}

CAMERA_LOCATION = (0.0, -11.5, 6.5)
CAMERA_TARGET = (0.0, 0.0, 0.7)
LIGHT_LOCATION = (4.0, -5.0, 9.0)


def target_triangles(goal):
    """The triangle count GOAL asks for (the course framework's ~134 for GOAL=100)."""
    return int(round(1.2 * goal)) + FIXED_TRIANGLES


def sphere_segments(triangles):
    """(u, v) for a UV sphere of about `triangles` triangles (it has 2u(v-1)), v close to u/2."""
    best = MIN_SPHERE
    best_error = abs(2 * best[0] * (best[1] - 1) - triangles)
    u_guess = max(MIN_SPHERE[0], int(math.sqrt(max(triangles, 1))))
    for u in range(max(MIN_SPHERE[0], u_guess - 3), u_guess + 4):
        v = max(MIN_SPHERE[1], int(round(triangles / (2 * u) + 1)))
        error = abs(2 * u * (v - 1) - triangles)
        if error < best_error:
            best, best_error = (u, v), error
    return best


def torus_segments(triangles, aspect=6):
    """(major, minor) for a torus of about `triangles` triangles (it has 2 * major * minor)."""
    minor = max(MIN_TORUS[1], int(round(math.sqrt(triangles / (2 * aspect)))))
    major = max(MIN_TORUS[0], int(round(triangles / (2 * minor))))
    return major, minor


def sphere_triangles(segments):
    u, v = segments
    return 2 * u * (v - 1)


def torus_triangles(segments):
    major, minor = segments
    return 2 * major * minor


def plan_tessellation(goal):
    """Segments per object for GOAL; pure arithmetic, so tests can check it without Blender."""
    if isinstance(goal, bool) or not isinstance(goal, int) or goal < 1:
        raise ValueError(f"goal must be a positive integer, got {goal!r}")
    spread = target_triangles(goal) - FIXED_TRIANGLES
    plan = {
        "Ring": torus_segments(spread * SHARES["Ring"]),
        "Ball": sphere_segments(spread * SHARES["Ball"]),
        "Pillar": sphere_segments(spread * SHARES["Pillar"]),
    }
    used = torus_triangles(plan["Ring"]) + sphere_triangles(plan["Ball"]) + sphere_triangles(plan["Pillar"])
    plan["Core"] = sphere_segments(max(spread - used, sphere_triangles(MIN_SPHERE)))
    return plan


def clear_scene(scene):
    """Remove the scene's objects and the data only they used (e.g. the factory-startup cube)."""
    objects = list(scene.objects)
    data = [obj.data for obj in objects if obj.data is not None]
    bpy.data.batch_remove(objects)
    bpy.data.batch_remove([block for block in data if block.users == 0])
    stale = [m for m in bpy.data.materials if m.name.startswith("GOAL ") and m.users == 0]
    bpy.data.batch_remove(stale)


def make_material(name):
    diffuse, specular, roughness = MATERIALS[name]
    material = bpy.data.materials.new("GOAL " + name)
    material.diffuse_color = (*diffuse, 1.0)
    material.specular_color = specular
    material.specular_intensity = max(specular)
    material.roughness = roughness
    # Renderers and exporters read the Principled BSDF first; keep it in step with the viewport colour.
    # (Blender 5 always has the node tree and deprecates use_nodes; 3.x/4.x need it switched on.)
    if material.node_tree is None:
        material.use_nodes = True
    principled = next((n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
    if principled is not None:
        principled.inputs["Base Color"].default_value = (*diffuse, 1.0)
        principled.inputs["Roughness"].default_value = roughness
    return material


def mesh_from_arrays(name, vertices, triangles):
    """A mesh from numpy arrays via foreach_set: linear time, unlike bmesh's spin-based primitives."""
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", np.ascontiguousarray(vertices, dtype=np.float32).ravel())
    mesh.loops.add(triangles.size)
    mesh.loops.foreach_set("vertex_index", np.ascontiguousarray(triangles, dtype=np.int32).ravel())
    mesh.polygons.add(len(triangles))
    mesh.polygons.foreach_set("loop_start", np.arange(0, triangles.size, 3, dtype=np.int32))
    # Blender 3.x stores each polygon's size; 4.x derives it from the next loop_start.
    if not bpy.types.MeshPolygon.bl_rna.properties["loop_total"].is_readonly:
        mesh.polygons.foreach_set("loop_total", np.full(len(triangles), 3, dtype=np.int32))
    mesh.update(calc_edges=True)
    return mesh


def link_mesh_object(scene, name, geometry, location, smooth):
    vertices, triangles = geometry
    mesh = mesh_from_arrays("GOAL " + name, vertices, triangles)
    if smooth:
        mesh.polygons.foreach_set("use_smooth", np.ones(len(mesh.polygons), dtype=bool))
    mesh.materials.append(make_material(name))
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    obj.color = (*MATERIALS[name][0], 1.0)
    scene.collection.objects.link(obj)
    return obj


def floor_geometry(half_size):
    h = half_size
    vertices = np.array([(-h, -h, 0.0), (h, -h, 0.0), (h, h, 0.0), (-h, h, 0.0)])
    return vertices, np.array([(0, 1, 2), (0, 2, 3)])


def cube_geometry(size):
    """8 corners (bit 0 = x, 1 = y, 2 = z) and 12 triangles, wound so normals point outward."""
    corners = np.array([[(i >> axis) & 1 for axis in range(3)] for i in range(8)], dtype=np.float64)
    vertices = (corners - 0.5) * size
    quads = [(0, 4, 6, 2), (1, 3, 7, 5), (0, 1, 5, 4), (2, 6, 7, 3), (0, 2, 3, 1), (4, 5, 7, 6)]
    triangles = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    return vertices, triangles


def sphere_geometry(segments, radius, scale=(1.0, 1.0, 1.0)):
    """A UV sphere: u segments around Z, v bands pole to pole; 2u(v-1) triangles, outward winding."""
    u, v = segments
    theta = np.pi * np.arange(1, v) / v                  # the v-1 rings between the poles
    phi = 2.0 * np.pi * np.arange(u) / u
    ring = np.stack([np.outer(np.sin(theta), np.cos(phi)), np.outer(np.sin(theta), np.sin(phi)),
                     np.repeat(np.cos(theta)[:, None], u, axis=1)], axis=-1).reshape(-1, 3)
    vertices = np.vstack([(0.0, 0.0, 1.0), ring, (0.0, 0.0, -1.0)]) * radius * np.asarray(scale)
    north, south = 0, len(vertices) - 1
    j = np.arange(u)
    j_next = (j + 1) % u
    ring_index = lambda k, jj: 1 + k * u + jj            # noqa: E731  (k = ring, 0 at the north pole)
    fans = [np.stack([np.full(u, north), ring_index(0, j), ring_index(0, j_next)], axis=1),
            np.stack([np.full(u, south), ring_index(v - 2, j_next), ring_index(v - 2, j)], axis=1)]
    k = np.repeat(np.arange(v - 2), u)
    jj, jn = np.tile(j, v - 2), np.tile(j_next, v - 2)
    a, b, c, d = ring_index(k, jj), ring_index(k, jn), ring_index(k + 1, jn), ring_index(k + 1, jj)
    bands = [np.stack([a, d, c], axis=1), np.stack([a, c, b], axis=1)]
    return vertices, np.vstack(fans + bands)


def torus_geometry(segments, major_radius, minor_radius):
    """A torus around Z: `major` steps around the axis, `minor` around the tube; 2*major*minor triangles."""
    major, minor = segments
    phi = 2.0 * np.pi * np.arange(major) / major
    theta = 2.0 * np.pi * np.arange(minor) / minor
    distance = major_radius + minor_radius * np.cos(theta)
    vertices = np.stack([np.outer(np.cos(phi), distance), np.outer(np.sin(phi), distance),
                         np.tile(minor_radius * np.sin(theta), (major, 1))], axis=-1).reshape(-1, 3)
    i = np.repeat(np.arange(major), minor)
    j = np.tile(np.arange(minor), major)
    index = lambda ii, jj: (ii % major) * minor + (jj % minor)   # noqa: E731
    a, b, c, d = index(i, j), index(i + 1, j), index(i + 1, j + 1), index(i, j + 1)
    return vertices, np.vstack([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])


def add_camera(scene):
    camera_data = bpy.data.cameras.new("GOAL Camera")
    camera_data.lens = 35.0
    camera = bpy.data.objects.new("Camera", camera_data)
    camera.location = CAMERA_LOCATION
    direction = Vector(CAMERA_TARGET) - Vector(CAMERA_LOCATION)
    camera.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(camera)
    scene.camera = camera
    return camera


def add_point_light(scene):
    light_data = bpy.data.lights.new("GOAL Light", type="POINT")
    light_data.energy = 1500.0
    light = bpy.data.objects.new("Light", light_data)
    light.location = LIGHT_LOCATION
    scene.collection.objects.link(light)
    return light


def triangle_count(obj):
    mesh = obj.data
    mesh.calc_loop_triangles()
    return len(mesh.loop_triangles)


def build_goal_scene(goal, scene=None):
    """Replace the scene's content by the GOAL scene; returns what was built (names, counts, layout).

    The returned dict: goal, target_triangles, triangles, objects {name: triangles},
    segments {name: (u, v) or (major, minor)}, camera, light, dense_object, sparse_object.
    """
    plan = plan_tessellation(goal)
    scene = scene or bpy.context.scene
    clear_scene(scene)

    ring_major, ring_minor = 3.0, 0.55
    objects = [
        link_mesh_object(scene, "Floor", floor_geometry(8.0), (0.0, 0.0, 0.0), smooth=False),
        link_mesh_object(scene, "Crate", cube_geometry(1.2), (3.6, 3.2, 0.6), smooth=False),
        link_mesh_object(scene, "Ring", torus_geometry(plan["Ring"], ring_major, ring_minor),
                         (0.0, 0.0, ring_minor), smooth=True),
        # The dense Core sits inside the Ring's hole: a teapot in a stadium.
        link_mesh_object(scene, "Core", sphere_geometry(plan["Core"], 0.45), (0.0, 0.0, 0.55), smooth=True),
        link_mesh_object(scene, "Ball", sphere_geometry(plan["Ball"], 1.1), (-4.4, 2.0, 1.1), smooth=True),
        link_mesh_object(scene, "Pillar", sphere_geometry(plan["Pillar"], 0.6, scale=(1.0, 1.0, 2.5)),
                         (4.6, -0.8, 1.5), smooth=True),
    ]
    camera = add_camera(scene)
    light = add_point_light(scene)
    bpy.context.view_layer.update()

    counts = {obj.name: triangle_count(obj) for obj in objects}
    return {
        "goal": goal,
        "target_triangles": target_triangles(goal),
        "triangles": sum(counts.values()),
        "objects": counts,
        "segments": {name: tuple(segments) for name, segments in plan.items()},
        "camera": camera.name,
        "light": light.name,
        "dense_object": "Core",
        "sparse_object": "Ring",
    }
