"""The memory guard: refuse a build that would not fit in memory, before starting it.

A build that outgrows the memory gets Blender killed by the system, and the artist loses unsaved
work; a refusal with the numbers and the remedy costs nothing. The estimate is
``kdcast.estimate_build_memory`` (measured bytes per triangle, vertex and reference) plus the
exported arrays themselves. No bpy here: callers count the scene's triangles and vertices.
"""

# Bytes of the exported arrays (addon/scene_arrays.py) per triangle: the index triple (12), its
# polygon, material and object (4 each); per vertex: the position (12) and, for smooth shading, a
# normal (12). Counted twice: numpy's arrays and the native Scene's own copy.
EXPORT_BYTES_PER_TRIANGLE = 2 * (12 + 4 + 4 + 4)
EXPORT_BYTES_PER_VERTEX = 2 * 12
EXPORT_BYTES_PER_NORMAL = 2 * 12

REMEDY = ("render fewer objects (hide some from render, or use fewer or smaller instances), lower "
          "the meshes' resolution (Decimate, fewer subdivision levels), set Instancing to Auto "
          "(Build Settings: each repeated mesh is stored once), choose the Draft preset (a "
          "coarser tree), or close other programs")


def size_text(n_bytes):
    """Bytes for a person: GB with one decimal, MB below 0.1 GB (where GB would read 0.0)."""
    if n_bytes >= 1e8:
        return "{:.1f} GB".format(n_bytes / 1e9)
    return "{:.1f} MB".format(n_bytes / 1e6)


class MemoryGuardError(Exception):
    """A build that would need more memory than is available (the message has the numbers)."""


def available_memory_bytes(meminfo="/proc/meminfo"):
    """The memory the system can give a process without swapping (Linux MemAvailable), in bytes;
    None where it is unknown (other systems): the guard then lets every build through."""
    try:
        with open(meminfo, encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def build_memory_bytes(kdcast, triangles, vertices, *, smooth_normals=False, threads=None):
    """Peak bytes of exporting and building a flattened scene of these counts."""
    export = (EXPORT_BYTES_PER_TRIANGLE * triangles + EXPORT_BYTES_PER_VERTEX * vertices
              + (EXPORT_BYTES_PER_NORMAL * vertices if smooth_normals else 0))
    return export + kdcast.estimate_build_memory(triangles, vertices, threads=threads)


# An instanced export keeps each unique mesh once (as above) and, per instance, its matrix, its
# material slots and its object record in Python (measured about 1 kB) and the native copy.
EXPORT_BYTES_PER_INSTANCE = 1500


def instanced_memory_bytes(kdcast, mesh_triangles, mesh_vertices, instances, *,
                           smooth_normals=False, threads=None):
    """Peak bytes of exporting and building a two-level tree (kdcast.InstanceTree) of these
    unique meshes and instances."""
    triangles, vertices = sum(mesh_triangles), sum(mesh_vertices)
    export = (EXPORT_BYTES_PER_TRIANGLE * triangles + EXPORT_BYTES_PER_VERTEX * vertices
              + (EXPORT_BYTES_PER_NORMAL * vertices if smooth_normals else 0)
              + EXPORT_BYTES_PER_INSTANCE * instances)
    return export + kdcast.estimate_build_memory(list(mesh_triangles), list(mesh_vertices),
                                                 instances=instances, threads=threads)


def check(kdcast, triangles, vertices, *, smooth_normals=False, threads=None, available=None,
          available_means="is free", needed=None):
    """Raise MemoryGuardError when the build's estimate exceeds ``available`` bytes (None: the
    system's available memory; unknown: no check). ``available_means`` says what the limit is in
    the message; ``needed`` (bytes) replaces the flattened build's estimate, e.g. an instanced
    one (instanced_memory_bytes). Returns (needed, available) bytes."""
    if needed is None:
        needed = build_memory_bytes(kdcast, triangles, vertices, smooth_normals=smooth_normals,
                                    threads=threads)
    if available is None:
        available = available_memory_bytes()
    if available is not None and needed > available:
        raise MemoryGuardError(
            "the build of {:,} triangles would need about {} of memory, but only {} {}; nothing "
            "was built. To fit: {}".format(triangles, size_text(needed), size_text(available), available_means,
                                           REMEDY))
    return needed, available
