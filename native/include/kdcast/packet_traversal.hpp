// Ray packets for coherent rays: the entry points the batched queries and the renderer use.
// Sixteen rays (a 4x4 block of pixels, or sixteen consecutive rays of a batch) share one walk
// through the kd-tree when they agree on every direction sign and on the watertight test's axis
// order; otherwise each four of them tries a four-ray packet, and what still cannot share one is
// traced alone. Every path returns bit for bit the single-ray hits (src/core/packet_kernel.inl says why).
//
// The kernel is compiled for several instruction sets, and packet_traversal.cpp runs the copy of
// the SIMD level in use (simd.hpp): "avx512" (one group of 16 lanes), "avx2" (two groups of 8) and
// "sse" (four groups of 4) on x86-64, "generic" (the compiler's 4-lane vectors) elsewhere.
#pragma once
#include <cstddef>
#include <string>
#include <type_traits>
#include <vector>

#include "kdcast/kdtree.hpp"
#include "kdcast/ray_counts.hpp"

namespace kdcast {

// Rays per packet.
constexpr int packet_size = 16;

// Closest hits of packet_size rays with the watertight test: hits[i] is what
// tree.intersect(rays[i], hits[i]) gives.
void intersect_packet(const KdTree& tree, const Ray* rays, Hit* hits);
// occluded[i] = tree.occluded(rays[i]) for packet_size rays with the watertight test.
void occluded_packet(const KdTree& tree, const Ray* rays, bool* occluded);
// The same for four rays (one group of four lanes), for what is left over.
void intersect_packet4(const KdTree& tree, const Ray* rays, Hit* hits);
void occluded_packet4(const KdTree& tree, const Ray* rays, bool* occluded);
// One ray, what tree.intersect(ray, hit) / tree.occluded(ray) give with the watertight test: the
// rays that share no packet. A leaf of several triangles is tested several at a time by the
// SIMD level in use.
bool intersect_one(const KdTree& tree, const Ray& ray, Hit& hit);
bool occluded_one(const KdTree& tree, const Ray& ray);

// The counting twins of the above (ray_counts.hpp): the same hits, and each ray's nodes, leaves
// and triangle tests added to counts[i] (a packet's rays: its work while each was active).
void intersect_packet(const KdTree& tree, const Ray* rays, Hit* hits, RayCounts* counts);
void occluded_packet(const KdTree& tree, const Ray* rays, bool* occluded, RayCounts* counts);
void intersect_packet4(const KdTree& tree, const Ray* rays, Hit* hits, RayCounts* counts);
void occluded_packet4(const KdTree& tree, const Ray* rays, bool* occluded, RayCounts* counts);
bool intersect_one(const KdTree& tree, const Ray& ray, Hit& hit, RayCounts& counts);
bool occluded_one(const KdTree& tree, const Ray& ray, RayCounts& counts);

// Closest hits of `count` rays through any accelerator with any test: packets where they exist
// (the kd-tree with the watertight test), one ray at a time otherwise. Same hits either way.
template <class Test, class Accel>
void intersect_rays(const Accel& accel, const RayT<typename Test::Real>* rays, std::size_t count,
                    HitT<typename Test::Real>* hits) {
    std::size_t i = 0;
    if constexpr (std::is_same_v<Accel, KdTree> && std::is_same_v<Test, WatertightTest>) {
        for (; i + packet_size <= count; i += packet_size) intersect_packet(accel, rays + i, hits + i);
        for (; i + 4 <= count; i += 4) intersect_packet4(accel, rays + i, hits + i);
        for (; i < count; ++i) intersect_one(accel, rays[i], hits[i]);
    }
    for (; i < count; ++i) accel.template intersect<Test>(rays[i], hits[i]);
}

// The any-hit twin of intersect_rays.
template <class Test, class Accel>
void occluded_rays(const Accel& accel, const RayT<typename Test::Real>* rays, std::size_t count, bool* occluded) {
    std::size_t i = 0;
    if constexpr (std::is_same_v<Accel, KdTree> && std::is_same_v<Test, WatertightTest>) {
        for (; i + packet_size <= count; i += packet_size) occluded_packet(accel, rays + i, occluded + i);
        for (; i + 4 <= count; i += 4) occluded_packet4(accel, rays + i, occluded + i);
        for (; i < count; ++i) occluded[i] = occluded_one(accel, rays[i]);
    }
    for (; i < count; ++i) occluded[i] = accel.template occluded<Test>(rays[i]);
}

// intersect_rays and occluded_rays adding each ray's work to counts[i] (ray_counts.hpp): the
// same paths, the counting copies of them.
template <class Test, class Accel>
void intersect_rays(const Accel& accel, const RayT<typename Test::Real>* rays, std::size_t count,
                    HitT<typename Test::Real>* hits, RayCounts* counts) {
    std::size_t i = 0;
    if constexpr (std::is_same_v<Accel, KdTree> && std::is_same_v<Test, WatertightTest>) {
        for (; i + packet_size <= count; i += packet_size) intersect_packet(accel, rays + i, hits + i, counts + i);
        for (; i + 4 <= count; i += 4) intersect_packet4(accel, rays + i, hits + i, counts + i);
        for (; i < count; ++i) intersect_one(accel, rays[i], hits[i], counts[i]);
    }
    for (; i < count; ++i) accel.template intersect<Test>(rays[i], hits[i], counts[i]);
}

template <class Test, class Accel>
void occluded_rays(const Accel& accel, const RayT<typename Test::Real>* rays, std::size_t count, bool* occluded,
                   RayCounts* counts) {
    std::size_t i = 0;
    if constexpr (std::is_same_v<Accel, KdTree> && std::is_same_v<Test, WatertightTest>) {
        for (; i + packet_size <= count; i += packet_size) occluded_packet(accel, rays + i, occluded + i, counts + i);
        for (; i + 4 <= count; i += 4) occluded_packet4(accel, rays + i, occluded + i, counts + i);
        for (; i < count; ++i) occluded[i] = occluded_one(accel, rays[i], counts[i]);
    }
    for (; i < count; ++i) occluded[i] = accel.template occluded<Test>(rays[i], counts[i]);
}

}  // namespace kdcast
