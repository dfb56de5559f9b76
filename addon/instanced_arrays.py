"""The exported scene as unique meshes and instances (no bpy): what a kdcast.InstanceTree needs.

export.py fills it from the depsgraph: each unique evaluated mesh once, in object space, and one
4 x 4 object -> world matrix per instance (a plain object is an instance of its own mesh). It can
also be flattened into the world-space SceneArrays of today's single-level tree, in the same order
as that export, so a flattened render or pick is the reference for an instanced one.

kdcast.InstanceScene gives each instance one material; a mesh whose triangles use several
material slots is therefore split into one part per slot, and an instance of it into one native
instance per part (``native``): the pick and the report map them back.
"""

from dataclasses import dataclass, field

import numpy as np

from .scene_arrays import SceneArrays


class ExportError(ValueError):
    """The scene cannot be exported as it is (the message says which object and why)."""


@dataclass
class MeshArrays:
    """One evaluated mesh, triangulated, in object space."""
    positions: np.ndarray        # (V, 3) float32
    triangles: np.ndarray        # (F, 3) int32
    polygons: np.ndarray         # (F,) int32 polygon of each triangle
    material_slots: np.ndarray   # (F,) int32 material slot index
    normals: "np.ndarray | None"  # (V, 3) float32 vertex normals, only for smooth shading
    polygon_count: int


def world_arrays(positions, normals, matrix):
    """``positions`` and ``normals`` (or None) mapped by the 4 x 4 ``matrix``, float32; normals
    through the inverse transpose, normalised (a singular matrix leaves them unscaled)."""
    m = np.asarray(matrix, np.float64)
    linear, translation = m[:3, :3], m[:3, 3]
    world = (positions.astype(np.float64) @ linear.T + translation).astype(np.float32)
    if normals is None:
        return world, None
    try:
        normal_matrix = np.linalg.inv(linear)
    except np.linalg.LinAlgError:
        normal_matrix = linear.T
    n = normals.astype(np.float64) @ normal_matrix
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    return world, n.astype(np.float32)


def is_invertible(matrices):
    """Whether each 4 x 4 of ``matrices`` (one, or a stack) has a safely invertible 3 x 3 part
    (kdcast.InstanceTree refuses one whose columns are within 1e-9 of dependent: such an
    instance is exported flattened)."""
    linear = np.asarray(matrices, np.float64)[..., :3, :3]
    scale = np.prod(np.linalg.norm(linear, axis=-2), axis=-1)
    return (scale > 0) & (np.abs(np.linalg.det(linear)) > 1e-6 * scale)


@dataclass
class NativeInstances:
    """The InstanceTree's view: mesh parts (one material slot each) and one instance per part of
    every exported instance."""
    part_mesh: np.ndarray        # (P,) int32 the unique mesh a part comes from
    part_triangles: list         # (P,) arrays: the mesh's triangles in each part (None: all)
    instance_part: np.ndarray    # (N,) int32 into the parts
    instance_source: np.ndarray  # (N,) int32 into InstancedArrays' instances
    instance_material: np.ndarray  # (N,) int32 into the material arrays


@dataclass
class InstancedArrays:
    """The exported scene as unique meshes (object space) and instances of them."""
    meshes: list                    # MeshArrays, each unique evaluated mesh once
    instance_mesh: np.ndarray       # (I,) int32 into meshes
    instance_matrix: np.ndarray     # (I, 4, 4) float64 object -> world
    instance_slots: list            # (I,) arrays: material slot -> material index, per instance
    objects: list                   # (I,) scene_arrays.ExportedObject, first_triangle flattened
    material_diffuse: np.ndarray
    material_specular: np.ndarray
    material_roughness: np.ndarray
    material_names: list = field(default_factory=list)
    lights: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    smooth_normals: bool = False
    seconds: float = 0.0
    _native: "NativeInstances | None" = field(default=None, repr=False, compare=False)

    # -- counts -------------------------------------------------------------------------------
    @property
    def instance_count(self):
        return len(self.instance_mesh)

    @property
    def mesh_count(self):
        return len(self.meshes)

    @property
    def unique_triangles(self):
        return int(sum(len(m.triangles) for m in self.meshes))

    @property
    def triangle_count(self):
        """Triangles shown: every instance's, as the flattened scene has them."""
        per_mesh = np.array([len(m.triangles) for m in self.meshes], np.int64)
        return int(per_mesh[self.instance_mesh].sum()) if self.instance_count else 0

    @property
    def repeats(self):
        """True when some geometry is shown more than once (then a two-level tree pays)."""
        return self.instance_count > self.mesh_count

    def counts(self):
        """The report's numbers about the instancing."""
        return {"instances": self.instance_count, "meshes": self.mesh_count,
                "unique_triangles": self.unique_triangles, "shown_triangles": self.triangle_count}

    # -- the flattened scene --------------------------------------------------------------------
    def flatten(self):
        """The world-space SceneArrays of the same scene, in the single-level export's order."""
        chunks, vertex_offset = [], 0
        for i, mesh_index in enumerate(self.instance_mesh):
            mesh = self.meshes[mesh_index]
            world, normals = world_arrays(mesh.positions, mesh.normals, self.instance_matrix[i])
            if not np.isfinite(world).all():
                bad = int(np.flatnonzero(~np.isfinite(world).all(axis=1))[0])
                raise ExportError("Object '{}' has a non-finite (NaN or infinite) coordinate at "
                                  "vertex {}: fix or hide the object".format(self.objects[i].name, bad))
            chunks.append((world, mesh.triangles + vertex_offset, mesh.polygons,
                           self.instance_slots[i][mesh.material_slots], normals))
            vertex_offset += len(world)
        return self._assemble(chunks)

    def _assemble(self, chunks):
        if chunks:
            vertices = np.concatenate([c[0] for c in chunks])
            triangles = np.concatenate([c[1] for c in chunks])
            polygons = np.concatenate([c[2] for c in chunks])
            triangle_material = np.concatenate([c[3] for c in chunks])
            normals = np.concatenate([c[4] for c in chunks]) if self.smooth_normals else None
            counts = np.array([o.triangle_count for o in self.objects])
            triangle_object = np.repeat(np.arange(len(self.objects), dtype=np.int32), counts)
        else:
            vertices = np.zeros((0, 3), np.float32)
            triangles = np.zeros((0, 3), np.int32)
            polygons = triangle_material = triangle_object = np.zeros(0, np.int32)
            normals = np.zeros((0, 3), np.float32) if self.smooth_normals else None
        return SceneArrays(
            vertices=vertices, triangles=triangles, triangle_object=triangle_object,
            triangle_polygon=polygons, triangle_material=triangle_material.astype(np.int32),
            material_diffuse=self.material_diffuse, material_specular=self.material_specular,
            material_roughness=self.material_roughness, vertex_normals=normals,
            objects=list(self.objects), material_names=list(self.material_names),
            lights=self.lights, seconds=self.seconds)

    # -- what kdcast.InstanceTree and kdcast.InstanceScene take ----------------------------------
    @property
    def native(self):
        if self._native is None:
            self._native = self._split_by_material()
        return self._native

    def _split_by_material(self):
        part_mesh, part_triangles, part_slot, parts_of_mesh = [], [], [], []
        for m, mesh in enumerate(self.meshes):
            slots = np.unique(mesh.material_slots)
            first = len(part_mesh)
            for slot in slots:
                part_mesh.append(m)
                part_slot.append(int(slot))
                part_triangles.append(None if len(slots) == 1
                                      else np.flatnonzero(mesh.material_slots == slot).astype(np.int32))
            parts_of_mesh.append(range(first, len(part_mesh)))
        instance_part, instance_source, instance_material = [], [], []
        for i, m in enumerate(self.instance_mesh):
            for p in parts_of_mesh[m]:
                instance_part.append(p)
                instance_source.append(i)
                instance_material.append(int(self.instance_slots[i][part_slot[p]]))
        return NativeInstances(np.asarray(part_mesh, np.int32), part_triangles,
                               np.asarray(instance_part, np.int32),
                               np.asarray(instance_source, np.int32),
                               np.asarray(instance_material, np.int32))

    def part_arrays(self):
        """(vertices, triangles, vertex normals or None) of every part, object space."""
        native = self.native
        out = []
        for m, subset in zip(native.part_mesh, native.part_triangles):
            mesh = self.meshes[m]
            triangles = mesh.triangles if subset is None else mesh.triangles[subset]
            out.append((mesh.positions, np.ascontiguousarray(triangles), mesh.normals))
        return out

    def native_matrices(self):
        """(N, 4, 4) float64: each native instance's object -> world matrix."""
        return np.ascontiguousarray(self.instance_matrix[self.native.instance_source])

    def instance_scene_arguments(self):
        """Arguments of kdcast.InstanceScene(meshes, **keywords)."""
        meshes = []
        for vertices, triangles, normals in self.part_arrays():
            entry = dict(vertices=vertices, triangles=triangles)
            if self.smooth_normals and normals is not None:
                entry["vertex_normals"] = normals
            meshes.append(entry)
        return meshes, dict(instance_object=self.native.instance_material,
                            object_diffuse=self.material_diffuse,
                            object_specular=self.material_specular,
                            object_roughness=self.material_roughness)

    def locate(self, native_instance, triangle):
        """(ExportedObject, polygon index, triangle in the mesh, instance) of an InstanceTree hit."""
        native = self.native
        part = int(native.instance_part[native_instance])
        source = int(native.instance_source[native_instance])
        subset = native.part_triangles[part]
        mesh_triangle = int(triangle if subset is None else subset[triangle])
        mesh = self.meshes[int(native.part_mesh[part])]
        return self.objects[source], int(mesh.polygons[mesh_triangle]), mesh_triangle, source

    def world_triangles(self, source, mesh_triangles):
        """World-space corners (T, 3, 3) float32 of triangles of instance ``source``'s mesh."""
        mesh = self.meshes[int(self.instance_mesh[source])]
        corners = mesh.positions[mesh.triangles[np.asarray(mesh_triangles, np.int64)]].reshape(-1, 3)
        world, _ = world_arrays(corners, None, self.instance_matrix[source])
        return world.reshape(-1, 3, 3)

    # -- staleness -------------------------------------------------------------------------------
    def same_meshes(self, other):
        """True when ``other`` has the same unique meshes and which instance shows which."""
        if not isinstance(other, InstancedArrays) or len(self.meshes) != len(other.meshes) \
                or not np.array_equal(self.instance_mesh, other.instance_mesh):
            return False
        return all(a.positions.shape == b.positions.shape and a.triangles.shape == b.triangles.shape
                   and np.array_equal(a.material_slots, b.material_slots)
                   and np.array_equal(a.triangles, b.triangles)
                   and np.array_equal(a.positions, b.positions)
                   for a, b in zip(self.meshes, other.meshes))

    def same_geometry(self, other):
        """True when ``other`` shows identical geometry (a tree built over it stays valid)."""
        return self.same_meshes(other) and np.array_equal(self.instance_matrix, other.instance_matrix)

    def only_moved(self, other):
        """True when ``other`` has the same meshes and instances, and only transforms differ."""
        return self.same_meshes(other) and not np.array_equal(self.instance_matrix,
                                                              other.instance_matrix)
