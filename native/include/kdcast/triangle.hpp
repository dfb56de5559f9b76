// Ray–triangle intersection and triangle–box clipping.
//
// intersect_watertight follows Woop, Benthin & Wald 2013 ("Watertight Ray/Triangle
// Intersection"): the ray is turned into a shear that maps its direction onto +z, the 2D edge
// functions U, V, W are evaluated with the same arithmetic for an edge seen from either of its
// triangles, and exact zeros are recomputed in double. A ray through a shared edge or vertex of a
// closed mesh therefore always sees at least one of the triangles around it.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "kdcast/bbox.hpp"
#include "kdcast/mesh.hpp"
#include "kdcast/ray.hpp"

namespace kdcast {

// Per-ray constants of the watertight test, computed once per ray, used for every triangle.
// The axes are kept as offsets into a triangle's nine floats and the origin is stored already
// permuted, so the per-triangle code indexes plain arrays instead of branching on the axis.
template <class Real>
struct RayShearT {
    Vec3<Real> origin;
    int kx = 0, ky = 1, kz = 2;
    Real sx = 0, sy = 0, sz = 1;
    Real ox = 0, oy = 0, oz = 0;  // origin[kx], origin[ky], origin[kz]

    KDCAST_ALWAYS_INLINE explicit RayShearT(const RayT<Real>& ray) : origin(ray.origin) {
        Vec3<Real> ad = abs(ray.direction);
        kz = max_axis(ad);
        kx = kz == 2 ? 0 : kz + 1;
        ky = kx == 2 ? 0 : kx + 1;
        // Keep the winding: a negative major component mirrors the projection.
        if (ray.direction[kz] < Real(0)) std::swap(kx, ky);
        sx = ray.direction[kx] / ray.direction[kz];
        sy = ray.direction[ky] / ray.direction[kz];
        sz = Real(1) / ray.direction[kz];
        ox = origin[kx]; oy = origin[ky]; oz = origin[kz];
    }
};
using RayShear = RayShearT<float>;

// On a hit inside [tmin, tmax] (closed interval) writes t, u, v and returns true.
// Degenerate (zero-area) triangles never hit: their determinant is exactly zero.
template <class Real>
inline bool intersect_watertight(const RayShearT<Real>& rs, const TriangleVertices& tri, Real tmin, Real tmax,
                                 Real& t_out, Real& u_out, Real& v_out) {
    // The nine corner coordinates as an array (a copy the compiler turns into plain loads).
    static_assert(sizeof(TriangleVertices) == 9 * sizeof(float), "corners must be nine packed floats");
    float c9[9];
    std::memcpy(c9, &tri, sizeof c9);
    const Real az = Real(c9[rs.kz]) - rs.oz, bz = Real(c9[3 + rs.kz]) - rs.oz, cz = Real(c9[6 + rs.kz]) - rs.oz;
    const Real ax = (Real(c9[rs.kx]) - rs.ox) - rs.sx * az, ay = (Real(c9[rs.ky]) - rs.oy) - rs.sy * az;
    const Real bx = (Real(c9[3 + rs.kx]) - rs.ox) - rs.sx * bz, by = (Real(c9[3 + rs.ky]) - rs.oy) - rs.sy * bz;
    const Real cx = (Real(c9[6 + rs.kx]) - rs.ox) - rs.sx * cz, cy = (Real(c9[6 + rs.ky]) - rs.oy) - rs.sy * cz;
    Real u = cx * by - cy * bx;
    Real v = ax * cy - ay * cx;
    Real w = bx * ay - by * ax;
    // Edge functions of mixed sign: the ray passes outside the triangle. Tested first because it
    // is the common case; a nonzero float value always has the sign of the exact value (rounding
    // is monotonic and the difference of two distinct floats never rounds to zero), so redoing
    // the zeros below cannot turn a mixed triple into an unmixed one.
    const auto mixed = [](Real a, Real b, Real c) {
        return std::min(a, std::min(b, c)) < Real(0) && std::max(a, std::max(b, c)) > Real(0);
    };
    if (mixed(u, v, w)) return false;
    // An exact zero means the ray passes through an edge: float rounding could give the two
    // triangles sharing it opposite signs, so redo the edge functions in double.
    if (sizeof(Real) < sizeof(double) && (u == Real(0) || v == Real(0) || w == Real(0))) {
        u = Real(double(cx) * double(by) - double(cy) * double(bx));
        v = Real(double(ax) * double(cy) - double(ay) * double(cx));
        w = Real(double(bx) * double(ay) - double(by) * double(ax));
        if (mixed(u, v, w)) return false;
    }
    const Real det = u + v + w;
    if (det == Real(0)) return false;
    // t = (u az + v bz + w cz) sz / det, the sum taken before scaling by sz: it then stays within
    // float32 for any direction length as long as positions stay within max_position (mesh.hpp).
    // Folding sz into the reciprocal keeps the dependency chain as short as the paper's version.
    const Real t_scaled = u * az + v * bz + w * cz;
    const Real t = t_scaled * (rs.sz / det);
    // t beyond the float range is no hit at "infinity": it is a hit too far away to represent.
    if (!(t >= tmin && t <= tmax) || !std::isfinite(t)) return false;
    const Real inv_det = Real(1) / det;
    t_out = t;
    u_out = v * inv_det;  // weight of p1
    v_out = w * inv_det;  // weight of p2
    return true;
}

// A hit must lie in the triangle's bounding box, up to the rounding of its own computation.
// Each test rounds; for an ill-conditioned sliver (see Mesh::sliver) the rounding can report a
// "hit" well away from the triangle. The kd-tree would never test the triangle there
// (its leaves only cover the triangle's box), so without this check BruteForce and KdTree could
// disagree; with it, both report only hits inside the box.
template <class Real>
inline bool hit_within_bounds(const TriangleVertices& tri, const Vec3<Real>& origin, const Vec3<Real>& direction,
                              Real t) {
    const Vec3<Real> p = origin + direction * t;
    const Vec3<Real> p0(tri.p0), p1(tri.p1), p2(tri.p2);
    const Vec3<Real> lo = min(p0, min(p1, p2)), hi = max(p0, max(p1, p2));
    const Real scale = std::max(max_component(abs(origin)), std::max(max_component(abs(p)),
                                                                     std::max(max_component(abs(lo)), max_component(abs(hi)))));
    const Real tolerance = Real(16) * std::numeric_limits<Real>::epsilon() * scale;
    for (int k = 0; k < 3; ++k)
        if (p[k] < lo[k] - tolerance || p[k] > hi[k] + tolerance) return false;
    return true;
}

// The three ray–triangle tests a query can use. Each is a small policy: constructed once per ray,
// then called for every candidate triangle.
//
// Watertight: the default (Woop et al. 2013 in float, exact zeros redone in double).
struct WatertightTest {
    using Real = float;
    RayShearT<float> shear;
    explicit WatertightTest(const Ray& ray) : shear(ray) {}
    bool operator()(const TriangleVertices& tri, float tmin, float tmax, float& t, float& u, float& v) const {
        return intersect_watertight(shear, tri, tmin, tmax, t, u, v);
    }
};

// Fast: Möller–Trumbore 1997 in float. Fewer operations, but a ray through a shared edge can
// slip between the two triangles (each rejects it by rounding): not watertight.
struct MollerTrumboreTest {
    using Real = float;
    Vec3f origin, direction;
    explicit MollerTrumboreTest(const Ray& ray) : origin(ray.origin), direction(ray.direction) {}
    bool operator()(const TriangleVertices& tri, float tmin, float tmax, float& t_out, float& u_out,
                    float& v_out) const {
        const Vec3f e1 = tri.p1 - tri.p0, e2 = tri.p2 - tri.p0;
        const Vec3f pvec = cross(direction, e2);
        const float det = dot(e1, pvec);
        if (det == 0.0f) return false;
        const float inv_det = 1.0f / det;
        const Vec3f tvec = origin - tri.p0;
        const float u = dot(tvec, pvec) * inv_det;
        if (!(u >= 0.0f && u <= 1.0f)) return false;
        const Vec3f qvec = cross(tvec, e1);
        const float v = dot(direction, qvec) * inv_det;
        if (!(v >= 0.0f && u + v <= 1.0f)) return false;
        const float t = dot(e2, qvec) * inv_det;
        if (!(t >= tmin && t <= tmax) || !std::isfinite(t)) return false;
        t_out = t; u_out = u; v_out = v;
        return true;
    }
};

// Exact: the watertight test in double precision on float64 rays. Float vertices are exact in
// double, so only the shear and the products round, at 2^-53 instead of 2^-24.
struct Float64Test {
    using Real = double;
    RayShearT<double> shear;
    explicit Float64Test(const Ray64& ray) : shear(ray) {}
    bool operator()(const TriangleVertices& tri, double tmin, double tmax, double& t, double& u, double& v) const {
        return intersect_watertight(shear, tri, tmin, tmax, t, u, v);
    }
};

// What both accelerators apply to a hit a test reported: a sliver's hit must lie in its box
// (hit_within_bounds); a well-shaped triangle's rounding stays far inside that tolerance, so it
// is not checked and the hot loop pays one byte load per reported hit.
template <class Real>
inline bool credible_hit(const Mesh& mesh, std::size_t tri, const RayT<Real>& ray, Real t) {
    return !mesh.sliver(tri) || hit_within_bounds(mesh.corners(tri), ray.origin, ray.direction, t);
}

// Sutherland–Hodgman clip of a triangle against an axis-aligned box, in double precision.
// Returns the bounds of the clipped polygon; an empty box when nothing of the triangle is inside.
inline BBox3d clip_triangle_to_box(const TriangleVertices& tri, const BBox3d& box) {
    // 3 corners + at most one new vertex per clipping plane.
    std::array<Vec3d, 9> poly_a, poly_b;
    Vec3d* in = poly_a.data();
    Vec3d* out = poly_b.data();
    int n = 3;
    in[0] = Vec3d(tri.p0); in[1] = Vec3d(tri.p1); in[2] = Vec3d(tri.p2);
    for (int axis = 0; axis < 3 && n > 0; ++axis) {
        for (int side = 0; side < 2 && n > 0; ++side) {
            const double plane = side == 0 ? box.lower[axis] : box.upper[axis];
            // inside(p): p[axis] >= plane for the lower face, <= plane for the upper one.
            auto dist = [&](const Vec3d& p) { return side == 0 ? p[axis] - plane : plane - p[axis]; };
            // A polygon wholly inside this plane comes out of the pass unchanged (every vertex
            // kept, in order, none added): skip the pass. Most planes of a node's box are so.
            bool all_inside = true;
            for (int i = 0; i < n && all_inside; ++i) all_inside = dist(in[i]) >= 0.0;
            if (all_inside) continue;
            int m = 0;
            for (int i = 0; i < n; ++i) {
                const Vec3d& p = in[i];
                const Vec3d& q = in[(i + 1) % n];
                const double dp = dist(p), dq = dist(q);
                if (dp >= 0.0) out[m++] = p;
                if ((dp >= 0.0) != (dq >= 0.0)) {
                    const double s = dp / (dp - dq);
                    Vec3d r = p + (q - p) * s;
                    r[axis] = plane;  // land exactly on the plane, not one rounding off it
                    out[m++] = r;
                }
            }
            n = m;
            std::swap(in, out);
        }
    }
    BBox3d result;
    for (int i = 0; i < n; ++i) result.extend(in[i]);
    return result.intersection(box);
}

}  // namespace kdcast
