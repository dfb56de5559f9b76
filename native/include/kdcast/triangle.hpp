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

#include "kdcast/bbox.hpp"
#include "kdcast/mesh.hpp"
#include "kdcast/ray.hpp"

namespace kdcast {

// Per-ray constants of the watertight test, computed once per ray, used for every triangle.
struct RayShear {
    Vec3f origin;
    int kx = 0, ky = 1, kz = 2;
    float sx = 0, sy = 0, sz = 1;

    explicit RayShear(const Ray& ray) : origin(ray.origin) {
        Vec3f ad = abs(ray.direction);
        kz = max_axis(ad);
        kx = kz == 2 ? 0 : kz + 1;
        ky = kx == 2 ? 0 : kx + 1;
        // Keep the winding: a negative major component mirrors the projection.
        if (ray.direction[kz] < 0.0f) std::swap(kx, ky);
        sx = ray.direction[kx] / ray.direction[kz];
        sy = ray.direction[ky] / ray.direction[kz];
        sz = 1.0f / ray.direction[kz];
    }
};

// On a hit inside [tmin, tmax] (closed interval) writes t, u, v and returns true.
// Degenerate (zero-area) triangles never hit: their determinant is exactly zero.
inline bool intersect_watertight(const RayShear& rs, const TriangleVertices& tri, float tmin, float tmax,
                                 float& t_out, float& u_out, float& v_out) {
    const Vec3f a = tri.p0 - rs.origin, b = tri.p1 - rs.origin, c = tri.p2 - rs.origin;
    const float ax = a[rs.kx] - rs.sx * a[rs.kz], ay = a[rs.ky] - rs.sy * a[rs.kz];
    const float bx = b[rs.kx] - rs.sx * b[rs.kz], by = b[rs.ky] - rs.sy * b[rs.kz];
    const float cx = c[rs.kx] - rs.sx * c[rs.kz], cy = c[rs.ky] - rs.sy * c[rs.kz];
    float u = cx * by - cy * bx;
    float v = ax * cy - ay * cx;
    float w = bx * ay - by * ax;
    // An exact zero means the ray passes through an edge: float rounding could give the two
    // triangles sharing it opposite signs, so redo the edge functions in double.
    if (u == 0.0f || v == 0.0f || w == 0.0f) {
        u = float(double(cx) * double(by) - double(cy) * double(bx));
        v = float(double(ax) * double(cy) - double(ay) * double(cx));
        w = float(double(bx) * double(ay) - double(by) * double(ax));
    }
    if ((u < 0.0f || v < 0.0f || w < 0.0f) && (u > 0.0f || v > 0.0f || w > 0.0f)) return false;
    const float det = u + v + w;
    if (det == 0.0f) return false;
    const float az = rs.sz * a[rs.kz], bz = rs.sz * b[rs.kz], cz = rs.sz * c[rs.kz];
    const float t_scaled = u * az + v * bz + w * cz;
    const float inv_det = 1.0f / det;
    const float t = t_scaled * inv_det;
    if (!(t >= tmin && t <= tmax)) return false;
    t_out = t;
    u_out = v * inv_det;  // weight of p1
    v_out = w * inv_det;  // weight of p2
    return true;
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
