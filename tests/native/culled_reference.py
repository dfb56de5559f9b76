"""reference.py's float64 answers for many rays, made affordable by culling.

reference.Reference costs about a microsecond per (ray, triangle) pair, too much for the tens of
thousands of rays the extreme-scale tests need. Here each group of rays is first matched against
triangles' bounding spheres (grown by a generous margin, so no triangle a ray can touch is ever
dropped), and reference.Reference runs on that group and its candidate triangles only. The
answers are exactly reference.py's, mapped back to the full mesh's triangle indices.
"""
from __future__ import annotations

import numpy as np

import reference

# Groups of rays share one candidate list; coherent rays (a camera's) share most candidates.
GROUP = 24
# Sphere cull slack, relative to the scene's extent: far above any float32 rounding.
CULL_SLACK = 1e-3


class CulledReference:
    """For each ray: sure_t, sure_t_tol, sure_triangle, sure_hit, possible_hit (as in
    reference.Reference) and exact_t, exact_triangle (reference.intersect: plain float64, no
    tolerance, ties to the lower index).

    Given `reported` (the triangle index per ray that kdcast answered, -1 for a miss), also the
    reference's view of that pair: reported_t, reported_margin, reported_margin_tol,
    reported_t_tol, reported_cosine (|cos| between ray and triangle normal) (NaN where the ray
    missed)."""

    def __init__(self, vertices, triangles, origins, directions, t_min=0.0, t_max=None, reported=None):
        v = np.asarray(vertices, dtype=np.float32).astype(np.float64).reshape(-1, 3)
        tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        o = np.asarray(origins, dtype=np.float32).astype(np.float64).reshape(-1, 3)
        d = np.asarray(directions, dtype=np.float32).astype(np.float64).reshape(-1, 3)
        n = len(o)
        t_min = np.broadcast_to(np.asarray(t_min, dtype=np.float32).astype(np.float64), (n,))
        t_max = np.broadcast_to(np.asarray(np.inf if t_max is None else t_max, dtype=np.float32).astype(np.float64), (n,))
        reported = np.full(n, -1, dtype=np.int64) if reported is None else np.asarray(reported, dtype=np.int64)
        self.t_min, self.t_max = t_min, t_max
        self.sure_t = np.full(n, np.inf)
        self.sure_t_tol = np.zeros(n)
        self.sure_triangle = np.full(n, -1, dtype=np.int64)
        self.sure_hit = np.zeros(n, dtype=bool)
        self.possible_hit = np.zeros(n, dtype=bool)
        self.exact_t = np.full(n, np.inf)
        self.exact_triangle = np.full(n, -1, dtype=np.int64)
        self.reported_t, self.reported_margin, self.reported_margin_tol, self.reported_t_tol = (
            np.full(n, np.nan) for _ in range(4))
        self.reported_cosine = np.full(n, np.nan)
        if len(tris) == 0 or n == 0:
            return

        corners = v[tris]
        # Centre everything on the scene so the culling arithmetic does not cancel at large offsets.
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        sphere_c = corners.mean(axis=1) - centre
        sphere_r = np.linalg.norm(corners - corners.mean(axis=1, keepdims=True), axis=2).max(axis=1)
        extent = float(np.max(v.max(axis=0) - v.min(axis=0)))
        slack = CULL_SLACK * max(extent, float(np.finfo(np.float32).tiny))
        sphere_r = sphere_r * (1 + 1e-6) + slack
        unit = d / np.linalg.norm(d, axis=1, keepdims=True)
        rel = o - centre

        # Rays grouped by the triangle kdcast reported share candidates: fewer pairs per group.
        # (The order only affects speed; every ray still gets all of its own candidates.)
        order = np.lexsort((np.argmax(np.abs(d), axis=1), reported))
        for start in range(0, n, GROUP):
            rows = order[start:start + GROUP]
            co = sphere_c[None, :, :] - rel[rows, None, :]
            along = np.einsum("rfk,rk->rf", co, unit[rows])
            dist2 = np.einsum("rfk,rfk->rf", co, co) - along ** 2
            near = dist2 <= sphere_r[None, :] ** 2
            # Along the ray the sphere must reach the interval [t_min, t_max] (t in |d| units).
            dl = np.linalg.norm(d[rows], axis=1)[:, None]
            with np.errstate(invalid="ignore"):
                lo = t_min[rows, None] * dl
                hi = t_max[rows, None] * dl
                near &= (along + sphere_r[None, :] >= lo - slack) & (along - sphere_r[None, :] <= hi + slack)
            mine = reported[rows]
            # Sorted, so argmin's first minimum is the lowest triangle index, as in reference.py.
            union = np.union1d(np.flatnonzero(near.any(axis=0)), mine[mine >= 0])
            if len(union) == 0:
                continue
            # Extra triangles in the union are harmless: each ray is answered over a superset of
            # its candidates, with exactly reference.py's per-pair geometry and criteria.
            g = reference.PairGeometry(corners[union], o[rows], d[rows])
            lo, hi = t_min[rows, None], t_max[rows, None]
            sure = (g.margin > g.margin_tol) & (g.t > lo + g.t_tol) & (g.t < hi - g.t_tol)
            possible = (g.margin >= -g.margin_tol) & (g.t >= lo - g.t_tol) & (g.t <= hi + g.t_tol)
            exact = (g.margin >= 0) & (g.t >= lo) & (g.t <= hi)
            k = np.arange(len(rows))
            t_sure = np.where(sure, g.t, np.inf)
            best = np.argmin(t_sure, axis=1)
            found = sure[k, best]
            self.sure_t[rows] = t_sure[k, best]
            self.sure_t_tol[rows] = np.where(found, g.t_tol[k, best], 0.0)
            self.sure_triangle[rows] = np.where(found, union[best], -1)
            self.sure_hit[rows] = found
            self.possible_hit[rows] = possible.any(axis=1)
            t_exact = np.where(exact, g.t, np.inf)
            best = np.argmin(t_exact, axis=1)
            found = exact[k, best]
            self.exact_t[rows] = t_exact[k, best]
            self.exact_triangle[rows] = np.where(found, union[best], -1)
            hit = mine >= 0
            if hit.any():
                k = np.flatnonzero(hit)
                col = np.searchsorted(union, mine[k])
                r = rows[k]
                self.reported_t[r] = g.t[k, col]
                self.reported_margin[r] = g.margin[k, col]
                self.reported_margin_tol[r] = g.margin_tol[k, col]
                self.reported_t_tol[r] = g.t_tol[k, col]
                normal = np.cross(corners[mine[k], 1] - corners[mine[k], 0], corners[mine[k], 2] - corners[mine[k], 0])
                with np.errstate(invalid="ignore", divide="ignore"):
                    self.reported_cosine[r] = np.abs(np.einsum("pk,pk->p", normal, d[r])) / (
                        np.linalg.norm(normal, axis=1) * np.linalg.norm(d[r], axis=1))

    def violations(self, t, triangle) -> list:
        """reference.Reference.closest_hit_violations' checks (without barycentrics) for the
        answers given as `reported` to the constructor."""
        t = np.asarray(t, dtype=np.float64)
        triangle = np.asarray(triangle, dtype=np.int64)
        hit = triangle >= 0
        problems = [f"ray {i}: missed, but triangle {self.sure_triangle[i]} is surely hit at t={self.sure_t[i]!r}"
                    for i in np.flatnonzero(self.sure_hit & ~hit)]
        with np.errstate(invalid="ignore"):
            bad_pair = hit & ((self.reported_margin < -self.reported_margin_tol) |
                              (np.abs(self.reported_t - t) > self.reported_t_tol) |
                              (t < self.t_min - self.reported_t_tol) | (t > self.t_max + self.reported_t_tol))
            too_far = hit & ~bad_pair & (t > self.sure_t + self.sure_t_tol + self.reported_t_tol)
        for i in np.flatnonzero(bad_pair):
            problems.append(f"ray {i}: triangle {triangle[i]} at t={t[i]!r}, reference t={self.reported_t[i]!r} "
                            f"(tol {self.reported_t_tol[i]:.3g}), edge margin {self.reported_margin[i]:.3g} "
                            f"(tol {self.reported_margin_tol[i]:.3g})")
        for i in np.flatnonzero(too_far):
            problems.append(f"ray {i}: t={t[i]!r} (triangle {triangle[i]}) but triangle {self.sure_triangle[i]} "
                            f"is surely hit nearer, at t={self.sure_t[i]!r}")
        return problems
