// Closest-hit traversal of four rays at once (a ray packet, Wald 2004), for coherent rays such as
// neighbouring pixels' primary rays. The four rays walk the tree together: a node is visited when
// any of them needs it, and each lane keeps exactly the interval and the masks the single-ray
// traversal (kdtree.hpp) would have, so the packet returns bit for bit the single-ray hits.
// What it saves is the per-node and per-triangle work, shared by four lanes of one instruction.
//
// Only rays that agree on every direction sign and on the watertight test's axis order can share
// a packet (the near child and the shear's axes are then common); intersect_packet() falls back
// to single rays otherwise.
#pragma once
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "kdcast/kdtree.hpp"
#include "kdcast/simd4.hpp"

namespace kdcast {

#if KDCAST_HAVE_SIMD4

namespace packet_detail {

using simd4::f4;
using simd4::m4;

// The watertight test's per-ray constants, one lane per ray (the axes are common).
struct PacketShear {
    int kx = 0, ky = 1, kz = 2;
    f4 sx, sy, sz, ox, oy, oz;
};

// intersect_watertight (triangle.hpp) on four rays against one triangle: the same operations in
// the same order, lane by lane. Returns the lanes (of `lanes`) that hit inside [tmin, tmax].
inline m4 intersect_watertight4(const PacketShear& s, const TriangleVertices& tri, m4 lanes, f4 tmin, f4 tmax,
                                f4& t_out, f4& u_out, f4& v_out) {
    float c9[9];
    std::memcpy(c9, &tri, sizeof c9);
    const f4 az = simd4::splat(c9[s.kz]) - s.oz, bz = simd4::splat(c9[3 + s.kz]) - s.oz,
             cz = simd4::splat(c9[6 + s.kz]) - s.oz;
    const f4 ax = (simd4::splat(c9[s.kx]) - s.ox) - s.sx * az, ay = (simd4::splat(c9[s.ky]) - s.oy) - s.sy * az;
    const f4 bx = (simd4::splat(c9[3 + s.kx]) - s.ox) - s.sx * bz, by = (simd4::splat(c9[3 + s.ky]) - s.oy) - s.sy * bz;
    const f4 cx = (simd4::splat(c9[6 + s.kx]) - s.ox) - s.sx * cz, cy = (simd4::splat(c9[6 + s.ky]) - s.oy) - s.sy * cz;
    f4 u = cx * by - cy * bx;
    f4 v = ax * cy - ay * cx;
    f4 w = bx * ay - by * ax;
    const f4 zero = simd4::splat(0.0f);
    const auto mixed = [&](f4 a, f4 b, f4 c) {
        return ((a < zero) | (b < zero) | (c < zero)) & ((a > zero) | (b > zero) | (c > zero));
    };
    m4 ok = lanes & ~mixed(u, v, w);
    if (!simd4::any(ok)) return ok;
    // Exact zeros are redone in double, lane by lane, as the single-ray test does.
    const int redo = simd4::bits(ok & ((u == zero) | (v == zero) | (w == zero)));
    if (redo) {
        for (int i = 0; i < 4; ++i) {
            if (!(redo & (1 << i))) continue;
            u[i] = float(double(cx[i]) * double(by[i]) - double(cy[i]) * double(bx[i]));
            v[i] = float(double(ax[i]) * double(cy[i]) - double(ay[i]) * double(cx[i]));
            w[i] = float(double(bx[i]) * double(ay[i]) - double(by[i]) * double(ax[i]));
        }
        ok &= ~mixed(u, v, w);
    }
    const f4 det = u + v + w;
    ok &= det != zero;
    const f4 t_scaled = u * az + v * bz + w * cz;
    const f4 t = t_scaled * (s.sz / det);
    ok &= (t >= tmin) & (t <= tmax) & (simd4::abs(t) < simd4::splat(std::numeric_limits<float>::infinity()));
    if (!simd4::any(ok)) return ok;
    const f4 inv_det = simd4::splat(1.0f) / det;
    t_out = t;
    u_out = v * inv_det;
    v_out = w * inv_det;
    return ok;
}

// Whether the four rays can share a packet: every direction component nonzero, with ray 0's
// signs, and the same axis order for the watertight shear. When they can, `shear` holds their
// shear constants (built once here, used by the traversal).
inline bool packet_shear(const Ray* rays, PacketShear& shear) {
    for (int i = 0; i < 4; ++i) {
        const Vec3f& d = rays[i].direction;
        if (d.x == 0.0f || d.y == 0.0f || d.z == 0.0f) return false;
        if ((d.x > 0.0f) != (rays[0].direction.x > 0.0f) || (d.y > 0.0f) != (rays[0].direction.y > 0.0f) ||
            (d.z > 0.0f) != (rays[0].direction.z > 0.0f))
            return false;
        const RayShear s(rays[i]);
        if (i == 0) {
            shear.kx = s.kx; shear.ky = s.ky; shear.kz = s.kz;
        } else if (s.kx != shear.kx || s.ky != shear.ky || s.kz != shear.kz) {
            return false;
        }
        shear.sx[i] = s.sx; shear.sy[i] = s.sy; shear.sz[i] = s.sz;
        shear.ox[i] = s.ox; shear.oy[i] = s.oy; shear.oz[i] = s.oz;
    }
    return true;
}

// The packet traversal of four compatible rays. Closest hit (AnyHit false): fills hits. Any hit:
// returns the lanes that hit something, and stops once all lanes that entered the tree have.
template <bool AnyHit>
int traverse_packet(const KdTree& tree, const Ray* rays, const PacketShear& shear, Hit* hits) {
    f4 origin[3], inverse[3], error[3], t0, t1, tmin, closest, best_u = simd4::splat(0.0f),
                                                            best_v = simd4::splat(0.0f);
    m4 lanes = simd4::splat_mask(false), found = simd4::splat_mask(false);
    m4 best_triangle = m4{-1, -1, -1, -1};
    for (int i = 0; i < 4; ++i) {
        Vec3f inv_dir, abs_error;
        float enter = 0.0f, exit = 0.0f;
        if (tree.ray_setup(rays[i], inv_dir, abs_error, enter, exit)) lanes[i] = -1;
        for (int a = 0; a < 3; ++a) {
            origin[a][i] = rays[i].origin[a];
            inverse[a][i] = inv_dir[a];
            error[a][i] = abs_error[a];
        }
        t0[i] = enter;
        t1[i] = exit;
        tmin[i] = rays[i].tmin;
        closest[i] = rays[i].tmax;
    }
    if (simd4::any(lanes)) {
        // Which child comes first along each axis: the same for all four rays.
        const bool positive[3] = {rays[0].direction.x > 0.0f, rays[0].direction.y > 0.0f, rays[0].direction.z > 0.0f};
        const f4 relative = simd4::splat(KdTree::relative_slack<float>());
        const KdNode* nodes = tree.nodes().data();
        const std::uint32_t* all_refs = tree.refs().data();
        const Mesh& mesh = tree.mesh();
        const TriangleVertices* corners = mesh.size() ? &mesh.corners(0) : nullptr;
        struct Todo { std::uint32_t node; m4 lanes; f4 t0, t1; };
        Todo todo[KdTree::max_supported_depth + 1];
        int todo_size = 0;
        std::uint32_t node_index = 0;
        const int entered = simd4::bits(lanes);
        for (;;) {
            // A lane whose hit is closer than this node's entry skips it (kdtree.hpp says why);
            // for an any-hit query, a lane that hit anything is done.
            const m4 active = AnyHit ? lanes & ~found : lanes & ~(found & (closest < t0));
            const KdNode node = nodes[node_index];
            if (simd4::any(active)) {
                if (!node.is_leaf()) {
                    const int axis = node.split_axis();
                    const f4 t_plane = (simd4::splat(node.split_position()) - origin[axis]) * inverse[axis];
                    const std::uint32_t below = node_index + 1, above = node.above_child();
                    const std::uint32_t first = positive[axis] ? below : above;
                    const std::uint32_t second = positive[axis] ? above : below;
                    const f4 slack = relative * simd4::abs(t_plane) + error[axis];
                    // The ray reaches the plane after leaving the node: first child only; it
                    // reached the plane before entering the node: second child only.
                    const m4 need_first = active & ~(t_plane < t0 - slack);
                    const m4 need_second = active & ~(t_plane > t1 + slack);
                    if (!simd4::any(need_second)) {
                        node_index = first;
                        lanes = active;
                    } else if (!simd4::any(need_first)) {
                        node_index = second;
                        lanes = active;
                    } else {
                        todo[todo_size++] = {second, need_second, simd4::max(t0, t_plane - slack), t1};
                        node_index = first;
                        lanes = need_first;
                        t1 = simd4::min(t1, t_plane + slack);
                    }
                    continue;
                }
                const std::uint32_t count = node.ref_count();
                const std::uint32_t* refs = all_refs + node.first_ref();
                for (std::uint32_t i = 0; i < count; ++i) {
                    const std::uint32_t tri = refs[i];
                    f4 t, u, v;
                    m4 hit = intersect_watertight4(shear, corners[tri], active, tmin, closest, t, u, v);
                    if (!simd4::any(hit)) continue;
                    if (mesh.sliver(tri)) {
                        for (int k = 0; k < 4; ++k)
                            if (hit[k] && !hit_within_bounds(corners[tri], rays[k].origin, rays[k].direction, t[k]))
                                hit[k] = 0;
                    }
                    if (AnyHit) {
                        found |= hit;
                        if (simd4::bits(found) == entered) return entered;
                        continue;
                    }
                    const m4 index = m4{1, 1, 1, 1} * std::int32_t(tri);
                    const m4 better = hit & (~found | (t < closest) | ((t == closest) & (index < best_triangle)));
                    closest = simd4::select(better, t, closest);
                    best_u = simd4::select(better, u, best_u);
                    best_v = simd4::select(better, v, best_v);
                    best_triangle = simd4::select(better, index, best_triangle);
                    found |= better;
                }
            }
            if (todo_size == 0) break;
            --todo_size;
            node_index = todo[todo_size].node;
            lanes = todo[todo_size].lanes;
            t0 = todo[todo_size].t0;
            t1 = todo[todo_size].t1;
        }
    }
    if (AnyHit) return simd4::bits(found);
    for (int i = 0; i < 4; ++i) {
        if (!found[i]) continue;
        hits[i].t = closest[i];
        hits[i].u = best_u[i];
        hits[i].v = best_v[i];
        hits[i].triangle = best_triangle[i];
    }
    return simd4::bits(found);
}

}  // namespace packet_detail

// Closest hits of four rays with the watertight test; hits[i] is what tree.intersect(rays[i])
// gives. Rays that cannot share a packet (see packet_shear) are traced one by one.
inline void intersect_packet(const KdTree& tree, const Ray* rays, Hit* hits) {
    packet_detail::PacketShear shear;
    if (!packet_detail::packet_shear(rays, shear)) {
        for (int i = 0; i < 4; ++i) tree.intersect(rays[i], hits[i]);
        return;
    }
    packet_detail::traverse_packet<false>(tree, rays, shear, hits);
}

// occluded[i] = tree.occluded(rays[i]) for four rays with the watertight test.
inline void occluded_packet(const KdTree& tree, const Ray* rays, bool* occluded) {
    packet_detail::PacketShear shear;
    if (!packet_detail::packet_shear(rays, shear)) {
        for (int i = 0; i < 4; ++i) occluded[i] = tree.occluded(rays[i]);
        return;
    }
    const int lanes = packet_detail::traverse_packet<true>(tree, rays, shear, nullptr);
    for (int i = 0; i < 4; ++i) occluded[i] = (lanes >> i) & 1;
}

#else

inline void intersect_packet(const KdTree& tree, const Ray* rays, Hit* hits) {
    for (int i = 0; i < 4; ++i) tree.intersect(rays[i], hits[i]);
}
inline void occluded_packet(const KdTree& tree, const Ray* rays, bool* occluded) {
    for (int i = 0; i < 4; ++i) occluded[i] = tree.occluded(rays[i]);
}

#endif

// Closest hits of four rays through any accelerator with any test: a packet where one exists
// (the kd-tree with the watertight test), one ray at a time otherwise. Same hits either way.
template <class Test, class Accel>
inline void intersect_four(const Accel& accel, const RayT<typename Test::Real>* rays, HitT<typename Test::Real>* hits) {
    if constexpr (std::is_same_v<Accel, KdTree> && std::is_same_v<Test, WatertightTest>) {
        intersect_packet(accel, rays, hits);
    } else {
        for (int i = 0; i < 4; ++i) accel.template intersect<Test>(rays[i], hits[i]);
    }
}

// The any-hit twin of intersect_four.
template <class Test, class Accel>
inline void occluded_four(const Accel& accel, const RayT<typename Test::Real>* rays, bool* occluded) {
    if constexpr (std::is_same_v<Accel, KdTree> && std::is_same_v<Test, WatertightTest>) {
        occluded_packet(accel, rays, occluded);
    } else {
        for (int i = 0; i < 4; ++i) occluded[i] = accel.template occluded<Test>(rays[i]);
    }
}

}  // namespace kdcast
