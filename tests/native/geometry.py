"""Triangle soups, closed meshes, GOAL-like scenes and ray batches for the native tests and benchmark.

Every generator returns plain numpy arrays: vertices (V, 3) float32 (the precision kdcast stores,
so a float64 reference sees exactly the same coordinates) and triangles (F, 3) int32. Random ones
take a ``numpy.random.Generator`` so hypothesis (or a benchmark seed) fully determines them.
"""
from __future__ import annotations

import math

import numpy as np

Mesh = tuple  # (vertices (V, 3) float32, triangles (F, 3) int32)


def as_mesh(vertices, triangles) -> Mesh:
    return (np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3),
            np.ascontiguousarray(triangles, dtype=np.int32).reshape(-1, 3))


def soup(corners) -> Mesh:
    """(F, 3, 3) corner array -> an unshared-vertex mesh (each triangle owns its 3 vertices)."""
    corners = np.asarray(corners, dtype=np.float32).reshape(-1, 3, 3)
    return as_mesh(corners.reshape(-1, 3), np.arange(3 * len(corners)).reshape(-1, 3))


def combine(*meshes: Mesh) -> Mesh:
    """Concatenates meshes, re-basing each one's indices."""
    vertices, triangles, base = [], [], 0
    for v, t in meshes:
        vertices.append(np.asarray(v, dtype=np.float32).reshape(-1, 3))
        triangles.append(np.asarray(t, dtype=np.int64).reshape(-1, 3) + base)
        base += len(vertices[-1])
    if not vertices:
        return as_mesh(np.zeros((0, 3)), np.zeros((0, 3)))
    return as_mesh(np.concatenate(vertices), np.concatenate(triangles))


def corners_of(mesh: Mesh) -> np.ndarray:
    """(F, 3, 3) float64 corners, the exact float32 values widened."""
    v, t = mesh
    return np.asarray(v, dtype=np.float32).astype(np.float64)[np.asarray(t, dtype=np.int64)]


def transformed(mesh: Mesh, matrix=None, offset=(0.0, 0.0, 0.0), scale=1.0) -> Mesh:
    v, t = mesh
    v = np.asarray(v, dtype=np.float64) * scale
    if matrix is not None:
        v = v @ np.asarray(matrix, dtype=np.float64).T
    return as_mesh(v + np.asarray(offset, dtype=np.float64), t)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


# ----------------------------------------------------------------------------------------------
# Random and adversarial soups, all inside the unit box [0, 1]^3 unless scaled afterwards.

def random_soup(rng: np.random.Generator, n: int, size: float = 0.3) -> Mesh:
    """Triangles with random centres in the unit box and corners up to `size` away."""
    centres = rng.uniform(0.0, 1.0, size=(n, 1, 3))
    return soup(centres + rng.uniform(-size, size, size=(n, 3, 3)))


def grid_soup(rng: np.random.Generator, n: int, cells: int = 4) -> Mesh:
    """Corners snapped to a coarse grid: many triangles share planes, edges, vertices and
    positions with each other, so events collide at one position and ties in t are common."""
    return soup(rng.integers(0, cells + 1, size=(n, 3, 3)) / cells)


def planar_soup(rng: np.random.Generator, n: int, cells: int = 4) -> Mesh:
    """Axis-aligned triangles lying exactly in grid planes x|y|z = k/cells: the candidate planes
    of the sweep, which produce planar events only on that axis."""
    corners = rng.uniform(0.0, 1.0, size=(n, 3, 3))
    axes = rng.integers(0, 3, size=n)
    corners[np.arange(n), :, axes] = (rng.integers(0, cells + 1, size=n) / cells)[:, None]
    return soup(corners)


def duplicated(mesh: Mesh, rng: np.random.Generator, copies: int) -> Mesh:
    """Appends coincident copies of random triangles (same vertices, possibly rotated order)."""
    v, t = mesh
    if len(t) == 0 or copies == 0:
        return mesh
    pick = t[rng.integers(0, len(t), size=copies)]
    pick = np.roll(pick, rng.integers(0, 3), axis=1)
    return as_mesh(v, np.concatenate([t, pick]))


def sliver_soup(rng: np.random.Generator, n: int, width: float = 1e-4) -> Mesh:
    """Long, very thin triangles across the box."""
    a = rng.uniform(0.0, 1.0, size=(n, 3))
    b = rng.uniform(0.0, 1.0, size=(n, 3))
    c = 0.5 * (a + b) + rng.normal(size=(n, 3)) * width
    return soup(np.stack([a, b, c], axis=1))


def degenerate_soup(rng: np.random.Generator, n: int) -> Mesh:
    """Zero-area triangles: a repeated corner, three collinear corners, or a single point."""
    a = rng.uniform(0.0, 1.0, size=(n, 3))
    b = rng.uniform(0.0, 1.0, size=(n, 3))
    kind = rng.integers(0, 3, size=n)
    # Collinear corners at parameters that are exact in float32 (0, 1/2, 1 along an axis-free line
    # from a grid point) so float32 rounding cannot make them a tiny real triangle.
    a_grid = np.round(a * 8) / 8
    b_grid = np.round(b * 8) / 8
    mid = 0.5 * (a_grid + b_grid)
    repeated = np.stack([a, a, b], axis=1)
    collinear = np.stack([a_grid, mid, b_grid], axis=1)
    point = np.stack([a, a, a], axis=1)
    corners = np.where(kind[:, None, None] == 0, repeated, np.where(kind[:, None, None] == 1, collinear, point))
    return soup(corners)


def spanning_soup(rng: np.random.Generator, n: int) -> Mesh:
    """Triangles spanning the whole unit box (each corner near a different box corner), so
    they overlap every voxel of the tree."""
    box_corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64)
    picks = np.stack([rng.permutation(8)[:3] for _ in range(n)]) if n else np.zeros((0, 3), dtype=int)
    corners = box_corners[picks] + rng.uniform(-0.02, 0.02, size=(n, 3, 3))
    return soup(corners)


ADVERSARIAL_KINDS = ("random", "grid", "planar", "sliver", "degenerate", "spanning")


def adversarial_soup(rng: np.random.Generator, counts: dict, duplicates: int = 0) -> Mesh:
    """A mixture: counts maps a kind of ADVERSARIAL_KINDS to how many triangles of it."""
    makers = {"random": random_soup, "grid": grid_soup, "planar": planar_soup, "sliver": sliver_soup,
              "degenerate": degenerate_soup, "spanning": spanning_soup}
    parts = [makers[kind](rng, n) for kind, n in counts.items() if n > 0]
    mesh = combine(*parts)
    mesh = duplicated(mesh, rng, duplicates)
    # Shuffle so the kinds are interleaved in index order (ties pick the lower index).
    v, t = mesh
    return as_mesh(v, t[rng.permutation(len(t))])


# ----------------------------------------------------------------------------------------------
# Closed meshes with shared vertices (for watertightness) and simple shapes for scenes.

def icosphere(subdivisions: int, radius: float = 1.0, centre=(0.0, 0.0, 0.0)) -> Mesh:
    """A closed, consistently wound icosphere: 20 * 4**subdivisions triangles, every edge
    shared by exactly two triangles and every vertex stored once."""
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [(-1, phi, 0), (1, phi, 0), (-1, -phi, 0), (1, -phi, 0), (0, -1, phi), (0, 1, phi),
             (0, -1, -phi), (0, 1, -phi), (phi, 0, -1), (phi, 0, 1), (-phi, 0, -1), (-phi, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(v, dtype=np.float64) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        midpoint_index = {}

        def midpoint(i, j):
            key = (min(i, j), max(i, j))
            if key not in midpoint_index:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                midpoint_index[key] = len(verts) - 1
            return midpoint_index[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    v = np.array(verts) * radius + np.asarray(centre, dtype=np.float64)
    return as_mesh(v, np.array(faces))


def grid_patch(n: int, origin, edge_u, edge_v) -> Mesh:
    """An n x n quad grid (2 n^2 triangles) spanning origin + [0,1] edge_u + [0,1] edge_v."""
    s = np.linspace(0.0, 1.0, n + 1)
    uu, vv = np.meshgrid(s, s, indexing="ij")
    v = (np.asarray(origin, dtype=np.float64) + uu[..., None] * np.asarray(edge_u, dtype=np.float64)
         + vv[..., None] * np.asarray(edge_v, dtype=np.float64)).reshape(-1, 3)
    idx = np.arange((n + 1) * (n + 1)).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return as_mesh(v, tris)


def subdivided_cube(n: int = 1, lower=(0.0, 0.0, 0.0), upper=(1.0, 1.0, 1.0)) -> Mesh:
    """A closed box whose six faces are n x n grids; vertices on shared edges are welded so
    every edge (including the cube's own edges) is shared by exactly two triangles."""
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    size = hi - lo
    faces = []
    ex, ey, ez = np.diag(size)
    faces.append(grid_patch(n, lo, ey, ex))              # z = lower
    faces.append(grid_patch(n, lo + ez, ex, ey))         # z = upper
    faces.append(grid_patch(n, lo, ex, ez))              # y = lower
    faces.append(grid_patch(n, lo + ey, ez, ex))         # y = upper
    faces.append(grid_patch(n, lo, ez, ey))              # x = lower
    faces.append(grid_patch(n, lo + ex, ey, ez))         # x = upper
    return welded(combine(*faces))


def welded(mesh: Mesh) -> Mesh:
    """Merges vertices with identical float32 coordinates."""
    v, t = mesh
    unique, inverse = np.unique(v, axis=0, return_inverse=True)
    return as_mesh(unique, inverse.reshape(-1)[t])


def fan(n: int, hub=(0.0, 0.0, 0.0), radius: float = 1.0, height: float = 0.0) -> Mesh:
    """n triangles around one shared hub vertex, closing the loop (a disc, or a cone if height)."""
    angles = np.arange(n) * (2.0 * math.pi / n)
    rim = np.stack([np.cos(angles) * radius, np.sin(angles) * radius, np.full(n, -height)], axis=1)
    v = np.concatenate([np.zeros((1, 3)), rim]) + np.asarray(hub, dtype=np.float64)
    i = np.arange(n)
    return as_mesh(v, np.stack([np.zeros(n, dtype=int), 1 + i, 1 + (i + 1) % n], axis=1))


def uv_sphere(segments: int, rings: int, radius: float = 1.0, centre=(0.0, 0.0, 0.0)) -> Mesh:
    """A closed latitude/longitude sphere: 2 * segments * (rings - 1) triangles."""
    theta = np.linspace(0.0, math.pi, rings + 1)[1:-1]
    phi = np.arange(segments) * (2.0 * math.pi / segments)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring_pts = np.stack([st * np.cos(phi), st * np.sin(phi), np.broadcast_to(ct, (len(theta), segments))], -1)
    v = np.concatenate([[[0, 0, 1]], ring_pts.reshape(-1, 3), [[0, 0, -1]]]) * radius + np.asarray(centre, dtype=np.float64)
    north, south = 0, len(v) - 1
    ring = lambda r, s: 1 + r * segments + (s % segments)  # noqa: E731
    tris = []
    s = np.arange(segments)
    tris.append(np.stack([np.full(segments, north), ring(0, s), ring(0, s + 1)], 1))
    for r in range(rings - 2):
        a, b, c, d = ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1)
        tris.append(np.stack([a, b, c], 1))
        tris.append(np.stack([a, c, d], 1))
    tris.append(np.stack([np.full(segments, south), ring(rings - 2, s + 1), ring(rings - 2, s)], 1))
    return as_mesh(v, np.concatenate(tris))


def torus(major_segments: int, minor_segments: int, major_radius: float = 1.0, minor_radius: float = 0.3,
          centre=(0.0, 0.0, 0.0)) -> Mesh:
    """A closed torus around z: 2 * major_segments * minor_segments triangles."""
    a = np.arange(major_segments) * (2.0 * math.pi / major_segments)
    b = np.arange(minor_segments) * (2.0 * math.pi / minor_segments)
    aa, bb = np.meshgrid(a, b, indexing="ij")
    r = major_radius + minor_radius * np.cos(bb)
    v = np.stack([r * np.cos(aa), r * np.sin(aa), minor_radius * np.sin(bb)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(major_segments), np.arange(minor_segments), indexing="ij")
    idx = lambda i, j: (i % major_segments) * minor_segments + (j % minor_segments)  # noqa: E731
    p, q, r_, s = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
    tris = np.concatenate([np.stack([p, q, r_], -1).reshape(-1, 3), np.stack([p, r_, s], -1).reshape(-1, 3)])
    return as_mesh(v + np.asarray(centre, dtype=np.float64), tris)


def _sphere_with(triangles: int, radius: float, centre) -> Mesh:
    # 2 * s * (r - 1) triangles with s = 2 r: about 4 r^2.
    rings = max(3, int(round(math.sqrt(max(triangles, 1) / 4.0))))
    return uv_sphere(2 * rings, rings, radius, centre)


def goal_scene(triangles: int) -> Mesh:
    """A GOAL-like scene of about `triangles` triangles: a floor, three spheres, a torus, and a
    small dense sphere inside a large sparse one (the case a median split gets wrong)."""
    share = lambda f: max(8, int(triangles * f))  # noqa: E731
    floor_cells = max(1, int(round(math.sqrt(share(0.05) / 2))))
    floor = grid_patch(floor_cells, (-6.0, -6.0, 0.0), (12.0, 0.0, 0.0), (0.0, 12.0, 0.0))
    spheres = [_sphere_with(share(0.2), 1.0, (-2.5, 0.0, 1.0)),
               _sphere_with(share(0.1), 0.6, (0.0, -2.5, 0.6)),
               _sphere_with(share(0.1), 0.8, (2.5, 2.0, 0.8))]
    tor_m = max(6, int(round(math.sqrt(share(0.15) / 2 * 3))))
    ring = torus(tor_m, max(3, share(0.15) // (2 * tor_m)), 1.0, 0.25, (0.0, 2.5, 0.5))
    sparse = _sphere_with(share(0.0) if triangles < 2000 else 200, 1.5, (2.5, -2.0, 1.6))
    dense = _sphere_with(share(0.4), 0.3, (2.5, -2.0, 1.6))
    return combine(floor, *spheres, ring, sparse, dense)


def teapot_in_stadium(triangles: int) -> Mesh:
    """Nearly all triangles in a tiny dense object at the centre of a huge, sparse shell."""
    stadium = combine(grid_patch(8, (-500.0, -500.0, 0.0), (1000.0, 0.0, 0.0), (0.0, 1000.0, 0.0)),
                      _sphere_with(512, 500.0, (0.0, 0.0, 0.0)))
    teapot = _sphere_with(max(8, triangles - len(stadium[1])), 1.0, (0.0, 0.0, 1.0))
    return combine(stadium, teapot)


# ----------------------------------------------------------------------------------------------
# Rays.

def random_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d.astype(np.float32)


def random_rays(rng: np.random.Generator, n: int, lower, upper, margin: float = 0.25):
    """Origins uniform in the box grown by `margin` of its size, directions uniform on the sphere."""
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    pad = margin * np.maximum(upper - lower, 1e-3)
    origins = rng.uniform(lower - pad, upper + pad, size=(n, 3)).astype(np.float32)
    return origins, random_directions(rng, n)


def rays_at_triangles(rng: np.random.Generator, mesh: Mesh, n: int, lower, upper, margin: float = 0.25):
    """Rays from random origins aimed at random points of random triangles (most of them hit),
    with unnormalised directions of varying length (t is measured in units of |direction|)."""
    origins, _ = random_rays(rng, n, lower, upper, margin)
    corners = corners_of(mesh)
    if len(corners) == 0:
        return origins, random_directions(rng, n)
    pick = corners[rng.integers(0, len(corners), size=n)]
    w = rng.dirichlet(np.ones(3), size=n)
    targets = np.einsum("nk,nkd->nd", w, pick)
    d = (targets - origins) * rng.uniform(0.3, 3.0, size=(n, 1))
    d[np.all(d == 0, axis=1)] = (0.0, 0.0, 1.0)
    return origins, d.astype(np.float32)


def rays_from_triangles(rng: np.random.Generator, mesh: Mesh, n: int):
    """Rays starting on random points of random triangles (hit at t = 0 when t_min = 0 allows it),
    in random directions."""
    corners = corners_of(mesh)
    if len(corners) == 0:
        return rng.uniform(0, 1, size=(n, 3)).astype(np.float32), random_directions(rng, n)
    pick = corners[rng.integers(0, len(corners), size=n)]
    w = rng.dirichlet(np.ones(3), size=n)
    w[rng.random(n) < 0.2] = (1.0, 0.0, 0.0)  # some start exactly on a vertex
    return np.einsum("nk,nkd->nd", w, pick).astype(np.float32), random_directions(rng, n)


def axis_parallel_rays(rng: np.random.Generator, n: int, cells: int = 4, margin: float = 0.5):
    """Rays along +-x, +-y or +-z (the other components exactly 0 or -0) starting on grid
    coordinates, so they run inside candidate planes and through grid edges and vertices."""
    axis = rng.integers(0, 3, size=n)
    sign = rng.choice([-1.0, 1.0], size=n)
    d = np.zeros((n, 3), dtype=np.float32)
    d[np.arange(n), axis] = sign
    # Some perpendicular components are negative zero: the traversal must treat them alike.
    neg_zero = rng.random((n, 3)) < 0.5
    d = np.where((d == 0) & neg_zero, np.float32(-0.0), d)
    o = rng.integers(0, cells + 1, size=(n, 3)) / cells
    jitter = rng.random((n, 3)) < 0.3
    o = np.where(jitter, rng.uniform(0, 1, size=(n, 3)), o)
    o[np.arange(n), axis] = np.where(sign > 0, -margin, 1.0 + margin)
    return o.astype(np.float32), d


def camera_rays(eye, target, width: int, height: int, fov_degrees: float = 50.0, up=(0.0, 0.0, 1.0)):
    """Coherent primary rays of a pinhole camera, one per pixel centre, row-major."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    half = math.tan(math.radians(fov_degrees) / 2.0)
    aspect = width / height
    x = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * half * aspect
    y = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * half
    xx, yy = np.meshgrid(x, y)
    d = forward + xx[..., None] * right + yy[..., None] * true_up
    d = d.reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(eye, d.shape)
    return np.ascontiguousarray(o, dtype=np.float32), np.ascontiguousarray(d, dtype=np.float32)


def bounds(mesh: Mesh):
    v = np.asarray(mesh[0], dtype=np.float64)
    if len(v) == 0:
        return np.zeros(3), np.ones(3)
    return v.min(axis=0), v.max(axis=0)
