"""Instanced scenes for the InstanceTree tests: unique meshes, transforms (random and adversarial),
the flattened soup they stand for, and rays aimed at it.

Everything is numpy. Transforms are (I, 4, 4) float64, object -> world, applied to column vectors.
The flattened soup is computed in float64 (exactly M v, not rounded to float32), so it is the scene
the instances describe, not a float32 approximation of it.
"""
from __future__ import annotations

import numpy as np

import geometry

# Transform kinds the generators mix. "exact" ones are exact in float32 (so the flattened float32
# soup is the same scene); the others round.
TRANSFORM_KINDS = ("identity", "translation", "permutation", "rotation", "non_uniform", "mirror", "shear",
                   "tiny", "huge")


def transform(rng: np.random.Generator, kind: str, spread: float = 4.0) -> np.ndarray:
    """One object -> world matrix of the given kind, translated within +-spread."""
    m = np.eye(4)
    if kind == "translation":
        m[:3, 3] = rng.integers(-4, 5, 3) * spread / 4
        return m
    if kind == "identity":
        return m
    if kind == "permutation":
        # Axis permutations with sign flips: exact in float32, determinant +-1.
        p = np.eye(3)[rng.permutation(3)] * rng.choice([-1.0, 1.0], 3)
        m[:3, :3] = p
    elif kind == "rotation":
        m[:3, :3] = geometry.random_rotation(rng)
    elif kind == "non_uniform":
        m[:3, :3] = geometry.random_rotation(rng) @ np.diag(rng.uniform(0.2, 3.0, 3))
    elif kind == "mirror":
        m[:3, :3] = geometry.random_rotation(rng) @ np.diag(rng.uniform(0.5, 2.0, 3) * (-1.0, 1.0, 1.0))
    elif kind == "shear":
        s = np.eye(3)
        s[0, 1], s[1, 2] = rng.uniform(-2.0, 2.0, 2)
        m[:3, :3] = geometry.random_rotation(rng) @ s
    elif kind == "tiny":
        m[:3, :3] = geometry.random_rotation(rng) * 1e-3
    elif kind == "huge":
        m[:3, :3] = geometry.random_rotation(rng) * 1e3
    else:
        raise ValueError(kind)
    m[:3, 3] = rng.uniform(-spread, spread, 3)
    return m


def world_corners(meshes, instance_mesh, matrices):
    """(F, 3, 3) float64 corners of every instance's triangles in world space (instance by instance,
    each in its mesh's triangle order: the flattened scene's triangle order), and the index of each
    instance's first triangle in it."""
    corners, first = [], [0]
    for i, k in enumerate(instance_mesh):
        v, t = meshes[k]
        w = np.asarray(v, np.float64) @ matrices[i, :3, :3].T + matrices[i, :3, 3]
        corners.append(w[np.asarray(t, np.int64)].reshape(-1, 3, 3))
        first.append(first[-1] + len(t))
    if not corners:
        return np.zeros((0, 3, 3)), np.array(first)
    return np.concatenate(corners), np.array(first)


def flattened_index(first, instance, triangle):
    """The flattened scene's triangle index of each (instance, triangle) hit, -1 for misses."""
    instance, triangle = np.asarray(instance), np.asarray(triangle)
    return np.where(instance >= 0, first[np.maximum(instance, 0)] + triangle, -1)


def aimed_rays(rng: np.random.Generator, corners: np.ndarray, n: int, centre, reach: float):
    """Rays in world space (float32 origins and directions), a mix of: aimed from outside at points
    on random triangles, random in the scene's box, starting on triangles, and axis-parallel.

    The rays are made in coordinates relative to `centre` (float64), then the origins are rounded
    to float32 in world space and each direction is aimed from the rounded origin, so a scene far
    from the world origin still gets rays that hit it. Returns (origins, directions, local_origins):
    local_origins = origins - centre, exact in float64."""
    centre = np.asarray(centre, np.float64)
    local = corners - centre
    kinds = rng.integers(0, 4, n)
    f = len(local)
    origins = np.zeros((n, 3))
    targets = np.zeros((n, 3))
    if f:
        pick = rng.integers(0, f, n)
        w = rng.dirichlet((1.0, 1.0, 1.0), n)
        on_tri = np.einsum("nk,nkd->nd", w, local[pick])
    else:
        on_tri = np.zeros((n, 3))
    lo, hi = (local.reshape(-1, 3).min(0), local.reshape(-1, 3).max(0)) if f else (-np.ones(3), np.ones(3))
    far = geometry.random_directions(rng, n).astype(np.float64) * reach
    box_points = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), (n, 3))
    # 0: from outside at a triangle point; 1: random in the box; 2: from a triangle point outward;
    # 3: axis-parallel through a triangle point.
    origins = np.where((kinds == 0)[:, None], on_tri + far, box_points)
    origins = np.where((kinds == 2)[:, None], on_tri, origins)
    axis = rng.integers(0, 3, n)
    axis_dir = np.eye(3)[axis] * rng.choice([-1.0, 1.0], (n, 1))
    origins = np.where((kinds == 3)[:, None], on_tri - axis_dir * reach, origins)
    targets = np.where((kinds == 0)[:, None] | (kinds == 3)[:, None], on_tri, box_points + far)
    world_origins = (origins + centre).astype(np.float32)
    exact_local = world_origins.astype(np.float64) - centre
    directions = targets - exact_local
    directions = np.where((kinds == 3)[:, None], axis_dir, directions)
    directions = np.where((kinds == 2)[:, None], geometry.random_directions(rng, n), directions)
    directions = directions.astype(np.float32)
    directions[np.all(directions == 0, axis=1)] = (0.0, 0.0, 1.0)
    return world_origins, directions, exact_local


def random_scene(rng: np.random.Generator, meshes, instances: int, kinds=TRANSFORM_KINDS, spread: float = 4.0,
                 centre=(0.0, 0.0, 0.0), duplicates: int = 0):
    """instance_mesh (I,) int32 and matrices (I, 4, 4) float64 translated by `centre`; `duplicates`
    of them repeat an earlier instance exactly (same mesh, same matrix: coincident triangles)."""
    instance_mesh = rng.integers(0, len(meshes), instances).astype(np.int32) if meshes else np.zeros(0, np.int32)
    matrices = np.array([transform(rng, kinds[rng.integers(0, len(kinds))], spread) for _ in range(instances)])
    matrices = matrices.reshape(-1, 4, 4)
    matrices[:, :3, 3] += np.asarray(centre, np.float64)
    for _ in range(min(duplicates, max(0, instances - 1))):
        a, b = sorted(rng.choice(instances, 2, replace=False))
        instance_mesh[b], matrices[b] = instance_mesh[a], matrices[a]
    return instance_mesh, matrices
