"""The three kinds of rays the trace benchmarks time, made from one camera view of a mesh.

- camera: one primary ray per pixel of a pinhole camera (closest hit), row-major;
- shadow: one ray per camera hit toward a point light (any hit). Origin: the hit point moved back
  along the primary ray by 1e-4 of its t; direction: light - origin, unnormalised; t_max = 1, so
  the ray is blocked when anything lies between the point and the light;
- incoherent: one cosine-weighted direction per camera hit, around the hit triangle's geometric
  normal turned toward the camera, from the same origin as the shadow ray, with t_max = 1/4 of the
  scene's diagonal (closest hit). What an ambient-occlusion or bounce ray of a script sends.

The hits the shadow and incoherent rays start from are kdcast's closest hits of the camera rays.
numpy only besides kdcast; seeded, so every run and every peer gets the same rays.
"""
from __future__ import annotations

import numpy as np

KINDS = ("camera", "shadow", "incoherent")


def light_for(eye, target, up):
    """A point light above and to the right of the point half-way from the camera to its target."""
    eye, target, up = (np.asarray(x, dtype=np.float64) for x in (eye, target, up))
    back = eye - target
    dist = np.linalg.norm(back)
    right = np.cross(-back, up)
    right /= np.linalg.norm(right)
    return target + 0.5 * back + up * 0.5 * dist + right * 0.3 * dist


def cosine_directions(rng, normals):
    """One cosine-weighted unit direction per row of `normals` (unit, float64), in its hemisphere."""
    n = len(normals)
    r1, r2 = rng.random(n), rng.random(n)
    radius, phi = np.sqrt(r1), 2.0 * np.pi * r2
    local = np.stack([radius * np.cos(phi), radius * np.sin(phi), np.sqrt(np.maximum(0.0, 1.0 - r1))], axis=1)
    # An orthonormal basis around each normal (Duff et al. 2017, branch-free).
    sign = np.where(normals[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + normals[:, 2])
    b = normals[:, 0] * normals[:, 1] * a
    tangent = np.stack([1.0 + sign * normals[:, 0] ** 2 * a, sign * b, -sign * normals[:, 0]], axis=1)
    bitangent = np.stack([b, sign + normals[:, 1] ** 2 * a, -normals[:, 1]], axis=1)
    return local[:, :1] * tangent + local[:, 1:2] * bitangent + local[:, 2:] * normals


def make_rays(kdcast, vertices, triangles, camera_origins, camera_directions, light, seed=17):
    """{kind: (origins float32, directions float32, t_max float)} for the three kinds, and the
    fraction of camera rays that hit."""
    hits = kdcast.KdTree(vertices, triangles).intersect(camera_origins, camera_directions)
    hit = np.asarray(hits.triangle) >= 0
    t = np.asarray(hits.t, dtype=np.float64)[hit]
    d = camera_directions[hit].astype(np.float64)
    points = camera_origins[hit].astype(np.float64) + d * (t * (1.0 - 1e-4))[:, None]
    v = np.asarray(vertices, dtype=np.float64)
    corners = v[np.asarray(triangles, dtype=np.int64)[np.asarray(hits.triangle)[hit]]]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    normals *= np.where(np.sum(normals * d, axis=1) > 0.0, -1.0, 1.0)[:, None]  # toward the camera
    diagonal = float(np.linalg.norm(np.ptp(v, axis=0))) if len(v) else 1.0
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    rays = {
        "camera": (f32(camera_origins), f32(camera_directions), float("inf")),
        "shadow": (f32(points), f32(np.asarray(light, dtype=np.float64) - points), 1.0),
        "incoherent": (f32(points), f32(cosine_directions(np.random.default_rng(seed), normals)), 0.25 * diagonal),
    }
    return rays, float(hit.mean())
