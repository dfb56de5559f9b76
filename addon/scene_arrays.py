"""The exported scene as numpy arrays, ready for kdcast.KdTree / kdcast.Scene (no bpy).

export.py fills it from the depsgraph; the session keeps the one its tree was built from and
compares a fresh export with it to know whether the tree is still valid.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ExportedObject:
    """One exported object instance and the contiguous triangle range it owns."""
    name: str                 # the original object's name (for instances: the instanced object)
    instancer: "str | None"   # the object that created the instance, None for a plain object
    first_triangle: int
    triangle_count: int
    polygon_count: int        # polygons of the evaluated mesh the triangles index into

    @property
    def is_instance(self):
        return self.instancer is not None

    @property
    def triangle_range(self):
        return range(self.first_triangle, self.first_triangle + self.triangle_count)


@dataclass
class SceneArrays:
    """The exported scene, ready for kdcast.KdTree / kdcast.Scene."""
    vertices: np.ndarray            # (V, 3) float32, world space
    triangles: np.ndarray           # (F, 3) int32 into vertices
    triangle_object: np.ndarray     # (F,) int32 into objects
    triangle_polygon: np.ndarray    # (F,) int32 polygon index in that object's evaluated mesh
    triangle_material: np.ndarray   # (F,) int32 into the material_* arrays
    material_diffuse: np.ndarray    # (M, 3) float32 RGB Kd
    material_specular: np.ndarray   # (M, 3) float32 RGB Ks
    material_roughness: np.ndarray  # (M,) float32 shininess alpha of the BRDF
    vertex_normals: "np.ndarray | None"  # (V, 3) float32 unit normals, only for smooth shading
    objects: list = field(default_factory=list)
    material_names: list = field(default_factory=list)
    lights: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    seconds: float = 0.0

    @property
    def triangle_count(self):
        return int(self.triangles.shape[0])

    def scene_kwargs(self):
        """Keyword arguments for kdcast.Scene(...)."""
        return dict(vertices=self.vertices, triangles=self.triangles,
                    triangle_object=self.triangle_material, object_diffuse=self.material_diffuse,
                    object_specular=self.material_specular,
                    object_roughness=self.material_roughness, vertex_normals=self.vertex_normals)

    def triangles_of(self, name):
        """Indices of the triangles of the plain (non-instance) object called ``name``."""
        ranges = [np.arange(o.first_triangle, o.first_triangle + o.triangle_count, dtype=np.int32)
                  for o in self.objects if o.name == name and not o.is_instance]
        return np.concatenate(ranges) if ranges else np.zeros(0, np.int32)

    def same_geometry(self, other):
        """True when ``other`` has identical vertices and triangles (a built tree stays valid)."""
        return (isinstance(other, SceneArrays) and self.vertices.shape == other.vertices.shape
                and self.triangles.shape == other.triangles.shape
                and np.array_equal(self.triangles, other.triangles)
                and np.array_equal(self.vertices, other.vertices))

    def same_geometry_except(self, other, name):
        """True when only the plain object ``name`` differs from ``other`` (same layout).

        Collision detection excludes that object's own triangles, so a tree built over ``other``
        still answers correctly for everything else.
        """
        if not isinstance(other, SceneArrays) or self.vertices.shape != other.vertices.shape \
                or self.triangles.shape != other.triangles.shape \
                or len(self.objects) != len(other.objects):
            return False
        layout = [(o.name, o.instancer, o.first_triangle, o.triangle_count) for o in self.objects]
        if layout != [(o.name, o.instancer, o.first_triangle, o.triangle_count)
                      for o in other.objects]:
            return False
        keep = np.ones(self.triangle_count, bool)
        keep[self.triangles_of(name)] = False
        if not np.array_equal(self.triangles[keep], other.triangles[keep]):
            return False
        used = np.unique(self.triangles[keep])
        return np.array_equal(self.vertices[used], other.vertices[used])

    def locate(self, triangle):
        """(ExportedObject, polygon index) of a scene triangle."""
        return self.objects[int(self.triangle_object[triangle])], int(self.triangle_polygon[triangle])
