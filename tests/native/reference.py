"""A float64 brute-force ray–triangle reference in numpy, vectorised over rays x triangles.

kdcast works in float32; this reference sees the same float32 inputs widened to float64, so any
disagreement comes from kdcast's arithmetic, not from different data. Where float32 may
legitimately decide either way (a ray within rounding distance of an edge, a hit within rounding
distance of t_min/t_max), the reference says "possible" instead of "sure":

* margin: the signed distance between the ray's line and the nearest edge line of the triangle,
  positive inside. It is the quantity the watertight test's edge functions measure, and unlike
  barycentrics it does not shrink for rays that graze the triangle's plane.
* t tolerance: float32 error of the plane distance, which grows as the ray grazes the plane.
"""
from __future__ import annotations

import numpy as np

FLOAT32_EPS = 2.0 ** -23
# Rounding allowances, in units of float32 epsilon of the coordinates' magnitude. Generous: they
# only decide which pairs are "sure"; a real bug moves hits by whole triangles, not ulps.
MARGIN_ULPS = 256.0
T_ULPS = 256.0


def _float32_exact(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32).astype(np.float64)


class PairGeometry:
    """Everything about every (ray, triangle) pair of one chunk of rays, in float64."""

    def __init__(self, corners: np.ndarray, origins: np.ndarray, directions: np.ndarray):
        # corners (F, 3, 3); origins, directions (R, 3) -> arrays of shape (R, F).
        a, b, c = (corners[None, :, k, :] for k in range(3))
        o = origins[:, None, :]
        d = directions[:, None, :]
        ao, bo, co = a - o, b - o, c - o
        # Edge functions: the ray direction against the plane through the origin and each edge.
        # Their sum is d . ((b - a) x (c - a)), so all three share the determinant's sign on a hit.
        s_ab = np.einsum("rfk,rfk->rf", np.broadcast_to(d, ao.shape), np.cross(ao, bo))
        s_bc = np.einsum("rfk,rfk->rf", np.broadcast_to(d, ao.shape), np.cross(bo, co))
        s_ca = np.einsum("rfk,rfk->rf", np.broadcast_to(d, ao.shape), np.cross(co, ao))
        normal = np.cross(b - a, c - a)                         # (1, F, 3)
        det = np.einsum("rfk,rfk->rf", np.broadcast_to(d, ao.shape), np.broadcast_to(normal, ao.shape))
        sign = np.sign(det)

        def line_distance(s, p, q):
            # |s| / |(q - p) x d| is the distance between the ray's line and the edge's line.
            denom = np.linalg.norm(np.cross(np.broadcast_to(q - p, ao.shape), d), axis=-1)
            with np.errstate(divide="ignore", invalid="ignore"):
                dist = np.where(denom > 0, sign * s / np.where(denom > 0, denom, 1.0), 0.0)
            return dist

        self.margin = np.minimum(np.minimum(line_distance(s_ab, a, b), line_distance(s_bc, b, c)),
                                 line_distance(s_ca, c, a))
        self.margin = np.where(det != 0, self.margin, -np.inf)  # parallel or degenerate: no hit
        with np.errstate(divide="ignore", invalid="ignore"):
            safe_det = np.where(det != 0, det, 1.0)
            self.t = np.where(det != 0, np.einsum("rfk,rfk->rf", np.broadcast_to(normal, ao.shape), ao) / safe_det,
                              np.inf)
            # Barycentric weights of b and c (kdcast's u and v): the edge function opposite each.
            self.u = np.where(det != 0, s_ca / safe_det, 0.0)
            self.v = np.where(det != 0, s_ab / safe_det, 0.0)
        magnitude = np.maximum(np.max(np.abs(corners), axis=(1, 2))[None, :],
                               np.max(np.abs(origins), axis=1)[:, None])
        magnitude = np.maximum(magnitude, np.max(np.abs(corners[:, 1:] - corners[:, :1]), axis=(1, 2))[None, :])
        dir_len = np.linalg.norm(directions, axis=1)[:, None]
        normal_len = np.linalg.norm(normal, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            cosine = np.abs(det) / np.maximum(dir_len * normal_len, 1e-300)
        self.margin_tol = MARGIN_ULPS * FLOAT32_EPS * magnitude
        finite_t = np.abs(np.where(np.isfinite(self.t), self.t, 0.0))
        self.t_tol = T_ULPS * FLOAT32_EPS * (magnitude / (dir_len * np.maximum(cosine, 1e-12)) + finite_t)
        # The watertight test divides by u + v + w, edge functions of the corners projected along
        # the ray. Rounding the projected corners (error ~ eps * distance) perturbs that sum by
        # ~ eps * (2 L (|a_p| + |b_p| + |c_p|) + |a_p||b_p| + ...), which is no longer small next
        # to the sum itself for slivers seen edge-on: their t is legitimately ill-conditioned.
        unit = directions[:, None, :] / dir_len[..., None]
        perp = [p - np.einsum("rfk,rfk->rf", p, np.broadcast_to(unit, p.shape))[..., None] * unit for p in (ao, bo, co)]
        pa, pb, pc = (np.linalg.norm(p, axis=-1) for p in perp)
        reach = np.maximum(np.maximum(np.linalg.norm(ao, axis=-1), np.linalg.norm(bo, axis=-1)),
                           np.linalg.norm(co, axis=-1))
        det_perp = np.abs(det) / dir_len
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = (2.0 * reach * (pa + pb + pc) + pa * pb + pb * pc + pc * pa) / det_perp
        # Barycentrics are ratios of those edge functions: their error grows as the projected
        # area (area x cosine) shrinks, i.e. for thin triangles and grazing rays.
        longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            self.bary_tol = 1e-6 + 64.0 * FLOAT32_EPS * reach * longest / np.maximum(normal_len * cosine, 1e-300)
        kappa = np.where(det_perp > 0, kappa, 0.0)  # det == 0 pairs are never hits (margin -inf)
        # t is that sum's weighted corner depths over the sum: its error scales with the corners'
        # reach along the ray (t units), not with t, which cancels to ~0 for a ray starting on it.
        self.t_tol = self.t_tol + 8.0 * FLOAT32_EPS * kappa * (finite_t + reach / dir_len)


class Reference:
    """Closest-hit and any-hit answers for a batch of rays, with "sure" and "possible" hits.

    For each ray:
      sure_t        closest t among pairs that float32 must report (inf when none)
      sure_t_tol    the t tolerance of that pair
      sure_triangle that pair's triangle (-1 when none)
      possible_hit  whether any pair could be reported
      possible_t    the nearest t (less its tolerance) of a pair that could be reported (inf: none);
                    below sure_t - sure_t_tol, float32 may report another triangle than sure_triangle
    """

    def __init__(self, vertices, triangles, origins, directions, t_min=0.0, t_max=None, chunk_pairs=1 << 16,
                 float64=False):
        # float64: take vertices and origins as given instead of rounding them to float32 first, for
        # a scene kdcast never sees in these coordinates: an InstanceTree's instances flattened in
        # float64, and rays moved (exactly, in float64) into coordinates near the geometry.
        exact = (lambda a: np.asarray(a, dtype=np.float64)) if float64 else _float32_exact
        self.vertices = exact(vertices).reshape(-1, 3)
        self.triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        self.corners = self.vertices[self.triangles]
        self.origins = exact(origins).reshape(-1, 3)
        self.directions = _float32_exact(directions).reshape(-1, 3)
        n = len(self.origins)
        self.t_min = np.broadcast_to(_float32_exact(t_min), (n,)).copy()
        self.t_max = np.broadcast_to(_float32_exact(np.inf if t_max is None else t_max), (n,)).copy()
        self.sure_t = np.full(n, np.inf)
        self.sure_t_tol = np.zeros(n)
        self.sure_triangle = np.full(n, -1, dtype=np.int64)
        self.sure_hit = np.zeros(n, dtype=bool)
        self.possible_hit = np.zeros(n, dtype=bool)
        self.possible_t = np.full(n, np.inf)
        if len(self.corners) == 0 or n == 0:
            return
        step = max(1, chunk_pairs // len(self.corners))
        for start in range(0, n, step):
            rows = slice(start, min(n, start + step))
            g = PairGeometry(self.corners, self.origins[rows], self.directions[rows])
            lo, hi = self.t_min[rows, None], self.t_max[rows, None]
            sure = (g.margin > g.margin_tol) & (g.t > lo + g.t_tol) & (g.t < hi - g.t_tol)
            possible = (g.margin >= -g.margin_tol) & (g.t >= lo - g.t_tol) & (g.t <= hi + g.t_tol)
            t_sure = np.where(sure, g.t, np.inf)
            best = np.argmin(t_sure, axis=1)
            r = np.arange(len(best))
            self.sure_t[rows] = t_sure[r, best]
            self.sure_t_tol[rows] = np.where(sure[r, best], g.t_tol[r, best], 0.0)
            self.sure_triangle[rows] = np.where(sure[r, best], best, -1)
            self.sure_hit[rows] = sure.any(axis=1)
            self.possible_hit[rows] = possible.any(axis=1)
            self.possible_t[rows] = np.where(possible, g.t - g.t_tol, np.inf).min(axis=1)

    def pair(self, rays: np.ndarray, triangles: np.ndarray) -> PairGeometry:
        """The geometry of one given triangle per ray (for checking what kdcast reported)."""
        rays = np.asarray(rays, dtype=np.int64)
        tris = np.asarray(triangles, dtype=np.int64)
        g = PairGeometry(self.corners[tris], self.origins[rays], self.directions[rays])
        # Keep the diagonal: ray i against its own triangle i.
        idx = np.arange(len(rays))
        for name in ("margin", "t", "u", "v", "margin_tol", "t_tol", "bary_tol"):
            setattr(g, name, getattr(g, name)[idx, idx])
        return g

    def closest_hit_violations(self, t, triangle, u=None, v=None) -> list:
        """Rays where a closest-hit answer (kdcast's t, triangle[, u, v]) contradicts the
        reference, as human-readable strings (empty when everything agrees)."""
        t = np.asarray(t, dtype=np.float64)
        triangle = np.asarray(triangle, dtype=np.int64)
        problems = []
        hit = triangle >= 0
        for i in np.flatnonzero(self.sure_hit & ~hit):
            problems.append(f"ray {i}: missed, but triangle {self.sure_triangle[i]} is surely hit at t={self.sure_t[i]!r}")
        for i in np.flatnonzero(hit & ~np.isfinite(t)):
            problems.append(f"ray {i}: triangle {triangle[i]} reported with t={t[i]!r}")
        rays = np.flatnonzero(hit & np.isfinite(t))
        if len(rays):
            g = self.pair(rays, triangle[rays])
            bad_pair = (g.margin < -g.margin_tol) | (np.abs(g.t - t[rays]) > g.t_tol) | \
                       (t[rays] < self.t_min[rays] - g.t_tol) | (t[rays] > self.t_max[rays] + g.t_tol)
            too_far = t[rays] > self.sure_t[rays] + self.sure_t_tol[rays] + g.t_tol
            for k in np.flatnonzero(bad_pair):
                i = rays[k]
                problems.append(f"ray {i}: reported triangle {triangle[i]} at t={t[i]!r}, but the reference has "
                                f"t={g.t[k]!r} (tol {g.t_tol[k]:.3g}), edge margin {g.margin[k]:.3g} "
                                f"(tol {g.margin_tol[k]:.3g}), interval [{self.t_min[i]}, {self.t_max[i]}]")
            for k in np.flatnonzero(too_far & ~bad_pair):
                i = rays[k]
                problems.append(f"ray {i}: reported t={t[i]!r} (triangle {triangle[i]}) but triangle "
                                f"{self.sure_triangle[i]} is surely hit nearer, at t={self.sure_t[i]!r}")
            if u is not None and v is not None:
                u_k, v_k = np.asarray(u, dtype=np.float64)[rays], np.asarray(v, dtype=np.float64)[rays]
                # Barycentrics are checked where the hit is clearly inside the triangle.
                clear = (g.margin > g.margin_tol) & ~bad_pair
                bary_bad = clear & ((np.abs(u_k - g.u) > g.bary_tol) | (np.abs(v_k - g.v) > g.bary_tol))
                for k in np.flatnonzero(bary_bad):
                    i = rays[k]
                    problems.append(f"ray {i}: barycentrics (u, v) = ({u_k[k]}, {v_k[k]}) but the reference has "
                                    f"({g.u[k]}, {g.v[k]}) on triangle {triangle[i]}")
        return problems

    def occluded_violations(self, occluded) -> list:
        occluded = np.asarray(occluded, dtype=bool)
        problems = [f"ray {i}: not occluded, but triangle {self.sure_triangle[i]} is surely hit at t={self.sure_t[i]!r}"
                    for i in np.flatnonzero(self.sure_hit & ~occluded)]
        problems += [f"ray {i}: occluded, but no triangle can be hit in [{self.t_min[i]}, {self.t_max[i]}]"
                     for i in np.flatnonzero(occluded & ~self.possible_hit)]
        return problems


def intersect(vertices, triangles, origins, directions, t_min=0.0, t_max=None, float64=False):
    """Plain float64 closest hit (no tolerance): t (inf on miss), triangle (-1), u, v.
    Pairs with t inside the closed [t_min, t_max] and the ray inside or on the triangle count;
    ties in t go to the lower triangle index. float64: as Reference's."""
    ref = Reference(vertices, triangles, origins, directions, t_min, t_max, float64=float64)
    n = len(ref.origins)
    t_out = np.full(n, np.inf)
    tri_out = np.full(n, -1, dtype=np.int64)
    u_out = np.zeros(n)
    v_out = np.zeros(n)
    if len(ref.corners) == 0 or n == 0:
        return t_out, tri_out, u_out, v_out
    step = max(1, (1 << 16) // len(ref.corners))
    for start in range(0, n, step):
        rows = slice(start, min(n, start + step))
        g = PairGeometry(ref.corners, ref.origins[rows], ref.directions[rows])
        ok = (g.margin >= 0) & (g.t >= ref.t_min[rows, None]) & (g.t <= ref.t_max[rows, None])
        tt = np.where(ok, g.t, np.inf)
        best = np.argmin(tt, axis=1)
        r = np.arange(len(best))
        found = ok[r, best]
        t_out[rows] = tt[r, best]
        tri_out[rows] = np.where(found, best, -1)
        u_out[rows] = np.where(found, g.u[r, best], 0.0)
        v_out[rows] = np.where(found, g.v[r, best], 0.0)
    return t_out, tri_out, u_out, v_out
