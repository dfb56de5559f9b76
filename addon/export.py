"""Blender scene -> numpy arrays for kdcast: the only module that walks the depsgraph.

Everything comes from the evaluated depsgraph (modifiers applied, curves and text converted,
collection and geometry-nodes instances expanded through ``depsgraph.object_instances``), in world
space, triangulated by Blender's ``loop_triangles`` and copied with ``foreach_get``: the Python
loop runs once per object instance, never once per triangle.
"""

import time
from dataclasses import dataclass

import bpy
import numpy as np

from . import bulk
from .instanced_arrays import ExportError, InstancedArrays, MeshArrays, is_invertible, world_arrays
from .owned import is_owned
from .scene_arrays import ExportedObject

# Object types Blender can turn into a mesh (curves, surfaces, text and metaballs via to_mesh()).
MESH_LIKE_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}

# Blender's Principled default: specular 0.5 <-> normal-incidence reflectance F0 = 0.04.
_F0_PER_SPECULAR = 0.08
_MAX_SHININESS = 1.0e4


# ----------------------------------------------------------------------------------------------
# Mesh data -> local arrays

def _mesh_arrays(mesh, want_normals, slot_count):
    vertex_count = len(mesh.vertices)
    positions = bulk.read_positions(mesh, np.empty(vertex_count * 3, np.float32))
    if hasattr(mesh, "calc_loop_triangles"):  # a no-op cache check where Blender keeps them
        mesh.calc_loop_triangles()
    loop_triangles = mesh.loop_triangles
    triangle_count = len(loop_triangles)
    triangles = np.empty(triangle_count * 3, np.int32)
    loop_triangles.foreach_get("vertices", triangles)
    polygons = np.empty(triangle_count, np.int32)
    if hasattr(mesh, "loop_triangle_polygons"):  # Blender 4.0+: a plain array, far faster
        mesh.loop_triangle_polygons.foreach_get("value", polygons)
    else:
        loop_triangles.foreach_get("polygon_index", polygons)
    polygon_count = len(mesh.polygons)
    material_slots = _triangle_material_slots(mesh, polygons, slot_count)
    normals = None
    if want_normals:
        # MeshVertex.normal reads Blender's cached vertex normals (faster than vertex_normals).
        normals = np.empty(vertex_count * 3, np.float32)
        mesh.vertices.foreach_get("normal", normals)
        normals = normals.reshape(-1, 3)
    return MeshArrays(positions.reshape(-1, 3), triangles.reshape(-1, 3), polygons,
                       material_slots, normals, polygon_count)


def _triangle_material_slots(mesh, polygons, slot_count):
    """Material slot of each triangle (clamped to the slots that exist, as Blender renders)."""
    if slot_count <= 1:  # one slot or none: every face uses it, no need to read the indices
        return np.zeros(len(polygons), np.int32)
    polygon_material = np.empty(len(mesh.polygons), np.int32)
    attributes = getattr(mesh, "attributes", None)
    attribute = attributes.get("material_index") if attributes is not None else None
    if attribute is not None and attribute.domain == "FACE" and attribute.data_type == "INT":
        attribute.data.foreach_get("value", polygon_material)
    else:
        mesh.polygons.foreach_get("material_index", polygon_material)
    return np.clip(polygon_material[polygons], 0, slot_count - 1)


# ----------------------------------------------------------------------------------------------
# Materials

def _input_value(node, *names):
    """default_value of the first unlinked input called one of ``names``, else None."""
    for name in names:
        socket = node.inputs.get(name)
        if socket is not None and not socket.is_linked:
            return socket.default_value
    return None


def _surface_principled(material):
    """The Principled BSDF feeding the material output, or any Principled node, or None."""
    # Blender 5 always uses the node tree (and deprecates use_nodes).
    if material.node_tree is None or (bpy.app.version < (5, 0, 0) and not material.use_nodes):
        return None
    tree = material.node_tree
    output = tree.get_output_node("ALL") if hasattr(tree, "get_output_node") else None
    if output is not None:
        surface = output.inputs.get("Surface")
        if surface is not None and surface.is_linked:
            node = surface.links[0].from_node
            if node.type == "BSDF_PRINCIPLED":
                return node
    return next((n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"), None)


def _shininess(roughness):
    # Blinn-Phong exponent matching a GGX roughness r (alpha = r^2): 2 / alpha^2 - 2.
    r = max(float(roughness), 1e-3)
    return float(np.clip(2.0 / r ** 4 - 2.0, 1.0, _MAX_SHININESS))


def material_parameters(material, object_color):
    """(diffuse RGB, specular RGB, shininess) of a material; the object colour when None."""
    if material is None:
        return tuple(object_color[:3]), (0.04, 0.04, 0.04), _shininess(0.5)
    node = _surface_principled(material)
    if node is not None:
        base = _input_value(node, "Base Color")
        base = tuple(base[:3]) if base is not None else tuple(material.diffuse_color[:3])
        metallic = _input_value(node, "Metallic") or 0.0
        roughness = _input_value(node, "Roughness")
        roughness = 0.5 if roughness is None else roughness
        level = _input_value(node, "Specular IOR Level")  # Blender 4.0+
        if level is not None:
            ior = _input_value(node, "IOR") or 1.5
            f0 = ((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level
        else:                                              # Blender 3.x "Specular"
            specular = _input_value(node, "Specular")
            f0 = _F0_PER_SPECULAR * (0.5 if specular is None else specular)
    else:
        base = tuple(material.diffuse_color[:3])
        metallic = material.metallic
        roughness = material.roughness
        f0 = _F0_PER_SPECULAR * material.specular_intensity
    base = np.asarray(base, np.float64)
    # Metals reflect their base colour and have no diffuse part (Principled's behaviour).
    specular = (1.0 - metallic) * np.full(3, f0) + metallic * base
    diffuse = (1.0 - metallic) * base
    return tuple(diffuse), tuple(specular), _shininess(roughness)


def _slot_materials(obj, mesh):
    slots = [slot.material for slot in obj.material_slots]
    if not slots and mesh is not None:
        slots = list(mesh.materials)
    return slots or [None]


class _MaterialTable:
    def __init__(self):
        self.index = {}
        self.names, self.diffuse, self.specular, self.shininess = [], [], [], []

    def entry(self, material, obj):
        color = tuple(obj.color[:3])
        key = ("material", material.name_full) if material is not None else ("object", color)
        if key not in self.index:
            diffuse, specular, shininess = material_parameters(material, color)
            self.index[key] = len(self.names)
            self.names.append(material.name_full if material is not None else obj.name)
            self.diffuse.append(diffuse)
            self.specular.append(specular)
            self.shininess.append(shininess)
        return self.index[key]

    def arrays(self):
        if not self.names:
            return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros(0, np.float32)
        return (np.asarray(self.diffuse, np.float32).reshape(-1, 3),
                np.asarray(self.specular, np.float32).reshape(-1, 3),
                np.asarray(self.shininess, np.float32))


# ----------------------------------------------------------------------------------------------
# Visibility

def _visible(obj, view_layer):
    try:
        return obj.visible_get(view_layer=view_layer)
    except (TypeError, RuntimeError):
        return obj.visible_get()


def updated_objects(depsgraph):
    """Original names of the user objects (not kdcast's own) whose transform or geometry a
    depsgraph update changed (selection and other flag changes do not count)."""
    names = set()
    for update in depsgraph.updates:
        if isinstance(update.id, bpy.types.Object) and (update.is_updated_transform
                                                        or update.is_updated_geometry):
            original = update.id.original
            if not is_owned(original):
                names.add(original.name)
    return names


def rendered_objects(view_layer):
    """Names of the user objects a render of ``view_layer`` shows: what the export starts from
    (objects added, deleted, hidden or shown change it; selection does not)."""
    return frozenset(obj.name for obj in view_layer.objects if _renders(obj, view_layer))


def _renders(obj, view_layer):
    """A plain (non-instanced) object that a render of this view layer would show."""
    return not obj.hide_render and not is_owned(obj) and _visible(obj, view_layer)


def _instance_renders(instance, view_layer):
    obj = instance.object.original
    if instance.is_instance:
        parent = instance.parent.original if instance.parent is not None else None
        if parent is not None and not _renders(parent, view_layer):
            return False
        return not obj.hide_render
    if not _renders(obj, view_layer):
        return False
    # Vertex/face instancers are not drawn themselves unless asked to.
    if obj.is_instancer and not obj.show_instancer_for_render:
        return False
    return True


# ----------------------------------------------------------------------------------------------
# The walk

def export_scene(depsgraph, *, smooth_normals=False):
    """Every rendered mesh-like object of ``depsgraph`` as world-space SceneArrays (vertex
    normals only with ``smooth_normals``): the single-level tree's input."""
    return export_instanced(depsgraph, smooth_normals=smooth_normals).flatten()


def export_instanced(depsgraph, *, smooth_normals=False):
    """Every rendered mesh-like object of ``depsgraph`` as InstancedArrays: each evaluated mesh
    once in object space, one matrix per object instance.

    Two instances share a mesh when Blender evaluated them to the same Mesh datablock (linked
    duplicates without their own modifiers, collection instances, the instances of one
    geometry-nodes Instance on Points, particle and vertex/face instancing); measured the same in
    Blender 3.4, 4.5, 5.0, 5.2 and 5.3. An instance whose matrix cannot be inverted (a scale of
    zero) is exported as its own world-space mesh.
    """
    start = time.perf_counter()
    view_layer = depsgraph.view_layer
    materials = _MaterialTable()
    known = {}  # (evaluated mesh pointer, slot count) -> index in meshes
    slot_arrays = {}  # material indices of a slot list -> one shared array
    meshes, instance_mesh, matrices, slots, objects, lights = [], [], [], [], [], []
    triangle_offset = 0
    for instance in depsgraph.object_instances:  # Python runs once per instance: keep it lean
        obj = instance.object
        if obj.type == "LIGHT":
            if _instance_renders(instance, view_layer):
                lights.append(tuple(instance.matrix_world.translation))
            continue
        if obj.type not in MESH_LIKE_TYPES or not _instance_renders(instance, view_layer):
            continue
        name = obj.original.name
        key, mesh, slot_materials = _instance_mesh(obj, known, meshes, smooth_normals)
        if mesh is None or len(mesh.triangles) == 0:
            continue
        if key is not None and key in known:
            index = known[key]
        else:
            _check_finite(mesh, name)
            index = len(meshes)
            meshes.append(mesh)
            if key is not None:
                known[key] = index
        instancer = None
        if instance.is_instance:
            instancer = instance.parent.original.name if instance.parent is not None else name
        instance_mesh.append(index)
        matrices.append([v for row in instance.matrix_world for v in row])  # 3x numpy.array's speed
        entries = tuple(materials.entry(m, obj) for m in slot_materials)
        if entries not in slot_arrays:
            slot_arrays[entries] = np.array(entries, np.int32)
        slots.append(slot_arrays[entries])
        count = len(mesh.triangles)
        objects.append(ExportedObject(name, instancer, triangle_offset, count, mesh.polygon_count))
        triangle_offset += count
    instance_mesh = np.asarray(instance_mesh, np.int32)
    matrices = np.asarray(matrices, np.float64).reshape(-1, 4, 4)
    meshes, instance_mesh, matrices = _flatten_singular(meshes, instance_mesh, matrices, objects)
    diffuse, specular, shininess = materials.arrays()
    return InstancedArrays(
        meshes=meshes, instance_mesh=instance_mesh, instance_matrix=matrices, instance_slots=slots,
        objects=objects, material_diffuse=diffuse, material_specular=specular,
        material_roughness=shininess, material_names=list(materials.names),
        lights=np.asarray(lights, np.float32).reshape(-1, 3), smooth_normals=smooth_normals,
        seconds=time.perf_counter() - start)


def _flatten_singular(meshes, instance_mesh, matrices, objects):
    """Refuse non-finite transforms (naming the object); give each instance whose matrix cannot
    be inverted (flattened to a plane or a line) its own world-space mesh and the identity, and
    drop meshes no instance uses any more."""
    finite = np.isfinite(matrices).all(axis=(1, 2))
    if not finite.all():
        raise ExportError("Object '{}' has a non-finite (NaN or infinite) transform: fix or hide "
                          "the object".format(objects[int(np.flatnonzero(~finite)[0])].name))
    singular = np.flatnonzero(~is_invertible(matrices)) if len(matrices) else []
    if len(singular) == 0:
        return meshes, instance_mesh, matrices
    meshes, instance_mesh, matrices = list(meshes), instance_mesh.copy(), matrices.copy()
    for i in singular:
        mesh = meshes[instance_mesh[i]]
        world, normals = world_arrays(mesh.positions, mesh.normals, matrices[i])
        instance_mesh[i] = len(meshes)
        meshes.append(MeshArrays(world, mesh.triangles, mesh.polygons, mesh.material_slots,
                                 normals, mesh.polygon_count))
        matrices[i] = np.eye(4)
    used, instance_mesh = np.unique(instance_mesh, return_inverse=True)
    return [meshes[m] for m in used], instance_mesh.astype(np.int32), matrices


def _check_finite(mesh, name):
    finite = np.isfinite(mesh.positions).all(axis=1)
    if not finite.all():
        raise ExportError("Object '{}' has a non-finite (NaN or infinite) coordinate at vertex "
                          "{}: fix or hide the object".format(name, int(np.flatnonzero(~finite)[0])))


@dataclass
class SceneCounts:
    """What an export would hold, counted without copying any geometry (the memory guard asks
    before the export allocates anything)."""
    mesh_triangles: list   # per unique evaluated mesh (the way export_instanced shares them)
    mesh_vertices: list
    instance_mesh: list    # per instance: index into the lists above

    @property
    def instances(self):
        return len(self.instance_mesh)

    @property
    def triangles(self):
        """Triangles shown: what the flattened export holds."""
        return int(sum(self.mesh_triangles[m] for m in self.instance_mesh))

    @property
    def vertices(self):
        return int(sum(self.mesh_vertices[m] for m in self.instance_mesh))

    @property
    def repeats(self):
        return self.instances > len(self.mesh_triangles)


def count_scene(depsgraph):
    """(triangles, vertices) that export_scene would export (see count_instances)."""
    counts = count_instances(depsgraph)
    return counts.triangles, counts.vertices


def count_instances(depsgraph):
    """SceneCounts of the meshes export_instanced would export and the instances of them."""
    view_layer = depsgraph.view_layer
    known = {}  # an evaluated mesh shared by several instances is counted once
    counts = SceneCounts([], [], [])
    for instance in depsgraph.object_instances:
        obj = instance.object
        if obj.type not in MESH_LIKE_TYPES or not _instance_renders(instance, view_layer):
            continue
        key = None
        if obj.type == "MESH" and obj.data is not None and obj.original.mode != "EDIT":
            key = obj.data.as_pointer()
            if key in known:
                counts.instance_mesh.append(known[key])
                continue
            count = _mesh_counts(obj.data)
        else:
            try:
                mesh = obj.to_mesh()
            except RuntimeError:
                continue
            try:
                count = _mesh_counts(mesh) if mesh is not None else (0, 0)
            finally:
                obj.to_mesh_clear()
        if not count[0]:
            continue
        if key is not None:
            known[key] = len(counts.mesh_triangles)
        counts.instance_mesh.append(len(counts.mesh_triangles))
        counts.mesh_triangles.append(count[0])
        counts.mesh_vertices.append(count[1])
    return counts


def _mesh_counts(mesh):
    if hasattr(mesh, "calc_loop_triangles"):
        mesh.calc_loop_triangles()
    return len(mesh.loop_triangles), len(mesh.vertices)


def _instance_mesh(obj, known, meshes, want_normals):
    """(sharing key or None, local MeshArrays, slot materials) of an evaluated object; a mesh
    already in ``known`` ({key: index in meshes}) is not read again."""
    # In edit mode the evaluated mesh wraps the edit-mesh and reads as empty: convert it instead.
    if obj.type == "MESH" and obj.data is not None and obj.original.mode != "EDIT":
        slots = _slot_materials(obj, obj.data)
        key = (obj.data.as_pointer(), len(slots))
        if key in known:
            return key, meshes[known[key]], slots
        return key, _mesh_arrays(obj.data, want_normals, len(slots)), slots
    # Curves, surfaces, text, metaballs, edit-mode meshes: a temporary mesh, freed right after.
    try:
        mesh = obj.to_mesh()
    except RuntimeError:
        return None, None, None
    try:
        if mesh is None:
            return None, None, None
        slots = _slot_materials(obj, mesh)
        return None, _mesh_arrays(mesh, want_normals, len(slots)), slots
    finally:
        obj.to_mesh_clear()
