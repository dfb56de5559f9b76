// The packet kernel (packet_kernel.inl) compiled once per instruction set, and the run-time choice
// between the copies. Each copy lives in its own namespace and is compiled under its own target
// pragma, so the AVX2 and AVX-512 code is only ever reached through the dispatch below, on a CPU
// that reports those instruction sets. simd.cpp owns the choice of level; this file only runs it.
#include "kdcast/packet_traversal.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <utility>

#include "kdcast/kdtree.hpp"
#include "kdcast/simd.hpp"
#include "simd_target.hpp"

#if KDCAST_HAVE_SIMD
#define KDCAST_SIMD_INLINE inline __attribute__((always_inline))
#endif
#if KDCAST_SIMD_X86
#include <immintrin.h>
#endif

#if KDCAST_HAVE_SIMD
// The baseline copy: SSE2 on x86-64 (part of the architecture), the compiler's 4-lane vectors
// (NEON, ...) elsewhere.
#if KDCAST_SIMD_X86
#define KDCAST_PACKET_X86_WIDTH 4
#endif
#define KDCAST_PACKET_ISA packet_base
#define KDCAST_PACKET_LANES 4
#define KDCAST_PACKET_GROUPS 4
#include "packet_kernel.inl"
#endif

#if KDCAST_SIMD_X86
KDCAST_TARGET_BEGIN("avx2")
#define KDCAST_PACKET_X86_WIDTH 8
#define KDCAST_PACKET_ISA packet_avx2
#define KDCAST_PACKET_LANES 8
#define KDCAST_PACKET_GROUPS 2
#include "packet_kernel.inl"
KDCAST_TARGET_END

KDCAST_TARGET_BEGIN("avx512f")
#define KDCAST_PACKET_X86_WIDTH 16
#define KDCAST_PACKET_ISA packet_avx512
#define KDCAST_PACKET_LANES 16
#define KDCAST_PACKET_GROUPS 1
#include "packet_kernel.inl"
KDCAST_TARGET_END
#endif

namespace kdcast {

namespace {

// A single ray's leaf test, several triangles at a time (leaf_lanes in packet_kernel.inl), and
// the same adding the triangles tested to a RayCounts.
using LeafKernel = bool (*)(const KdTree&, const std::uint32_t*, std::uint32_t, const Ray&, const RayShear&,
                            KdTree::BestHit<float>&);
using CountedLeafKernel = bool (*)(const KdTree&, const std::uint32_t*, std::uint32_t, const Ray&, const RayShear&,
                                   KdTree::BestHit<float>&, RayCounts*);

// One copy's entry points.
struct Kernel {
    // packet_size rays; false when they cannot share a packet (nothing written then)
    bool (*closest)(const KdTree&, const Ray*, Hit*);
    bool (*any_hit)(const KdTree&, const Ray*, bool*);
    // one ray's leaf (nullptr: one triangle at a time)
    LeafKernel leaf_closest, leaf_any_hit;
};

// Their counting twins (ray_counts.hpp), used only when a query asks for stats; kept apart so
// the uncounted queries pick their kernel exactly as before.
struct CountedKernel {
    bool (*closest)(const KdTree&, const Ray*, Hit*, RayCounts*);
    bool (*any_hit)(const KdTree&, const Ray*, bool*, RayCounts*);
    CountedLeafKernel leaf_closest, leaf_any_hit;
};

#if KDCAST_HAVE_SIMD
// Four rays as one group of four lanes: what each four of a packet that cannot share one tries.
bool closest4(const KdTree& tree, const Ray* rays, Hit* hits) {
    return packet_base::trace_packet<4, 1, false>(tree, rays, hits, nullptr);
}
bool any_hit4(const KdTree& tree, const Ray* rays, bool* occluded) {
    return packet_base::trace_packet<4, 1, true>(tree, rays, nullptr, occluded);
}
bool closest4(const KdTree& tree, const Ray* rays, Hit* hits, RayCounts* counts) {
    return packet_base::trace_packet<4, 1, false, true>(tree, rays, hits, nullptr, counts);
}
bool any_hit4(const KdTree& tree, const Ray* rays, bool* occluded, RayCounts* counts) {
    return packet_base::trace_packet<4, 1, true, true>(tree, rays, nullptr, occluded, counts);
}
#endif

// The copy for the SIMD level in use; simd.cpp only ever picks a level this build has code for.
Kernel kernel() {
    switch (current_simd_level()) {
#if KDCAST_SIMD_X86
    case SimdLevel::avx512:
        return {packet_avx512::closest, packet_avx512::any_hit, packet_avx512::leaf_closest,
                packet_avx512::leaf_any_hit};
    case SimdLevel::avx2:
        return {packet_avx2::closest, packet_avx2::any_hit, packet_avx2::leaf_closest, packet_avx2::leaf_any_hit};
#endif
#if KDCAST_HAVE_SIMD
    default:  // "sse" or "generic"
        return {packet_base::closest, packet_base::any_hit, packet_base::leaf_closest, packet_base::leaf_any_hit};
#else
    default: return {[](const KdTree&, const Ray*, Hit*) { return false; },
                     [](const KdTree&, const Ray*, bool*) { return false; }, nullptr, nullptr};  // "scalar"
#endif
    }
}

CountedKernel counted_kernel() {
    switch (current_simd_level()) {
#if KDCAST_SIMD_X86
    case SimdLevel::avx512:
        return {packet_avx512::closest_counted, packet_avx512::any_hit_counted,
                packet_avx512::leaf_closest_counted, packet_avx512::leaf_any_hit_counted};
    case SimdLevel::avx2:
        return {packet_avx2::closest_counted, packet_avx2::any_hit_counted, packet_avx2::leaf_closest_counted,
                packet_avx2::leaf_any_hit_counted};
#endif
#if KDCAST_HAVE_SIMD
    default:
        return {packet_base::closest_counted, packet_base::any_hit_counted, packet_base::leaf_closest_counted,
                packet_base::leaf_any_hit_counted};
#else
    default: return {[](const KdTree&, const Ray*, Hit*, RayCounts*) { return false; },
                     [](const KdTree&, const Ray*, bool*, RayCounts*) { return false; }, nullptr, nullptr};
#endif
    }
}

// The single-ray traversal's leaf test: leaves of at least `min_count` triangles go to the
// kernel's leaf_lanes, shorter ones one by one (gathering a group costs about two scalar tests).
// Compiled here, for the baseline instruction set: only the kernel behind the pointer is wider.
struct LeafThroughKernel {
    LeafKernel wide;
    CountedLeafKernel wide_counted;  // the kernel a counting traversal calls
    static constexpr std::uint32_t min_count = 3;
    template <bool AnyHit, class Counter>
    bool visit(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count, const WatertightTest& test,
               const Ray& ray, KdTree::BestHit<float>& best, const Counter& counter) const {
        if (wide == nullptr || count < min_count)
            return KdTree::LeafOneByOne{}.visit<AnyHit>(tree, refs, count, test, ray, best, counter);
        if constexpr (Counter::enabled) return wide_counted(tree, refs, count, ray, test.shear, best, counter.target());
        return wide(tree, refs, count, ray, test.shear, best);
    }
};

}  // namespace

bool intersect_one(const KdTree& tree, const Ray& ray, Hit& hit) {
    return tree.traverse<false, WatertightTest>(ray, &hit, LeafThroughKernel{kernel().leaf_closest, nullptr});
}

bool occluded_one(const KdTree& tree, const Ray& ray) {
    return tree.traverse<true, WatertightTest>(ray, nullptr, LeafThroughKernel{kernel().leaf_any_hit, nullptr});
}

bool intersect_one(const KdTree& tree, const Ray& ray, Hit& hit, RayCounts& counts) {
    return tree.traverse<false, WatertightTest>(
        ray, &hit, LeafThroughKernel{kernel().leaf_closest, counted_kernel().leaf_closest}, CountInto{&counts});
}

bool occluded_one(const KdTree& tree, const Ray& ray, RayCounts& counts) {
    return tree.traverse<true, WatertightTest>(
        ray, nullptr, LeafThroughKernel{kernel().leaf_any_hit, counted_kernel().leaf_any_hit}, CountInto{&counts});
}

void intersect_packet4(const KdTree& tree, const Ray* rays, Hit* hits) {
#if KDCAST_HAVE_SIMD
    if (closest4(tree, rays, hits)) return;
#endif
    for (int j = 0; j < 4; ++j) intersect_one(tree, rays[j], hits[j]);
}

void occluded_packet4(const KdTree& tree, const Ray* rays, bool* occluded) {
#if KDCAST_HAVE_SIMD
    if (any_hit4(tree, rays, occluded)) return;
#endif
    for (int j = 0; j < 4; ++j) occluded[j] = occluded_one(tree, rays[j]);
}

void intersect_packet(const KdTree& tree, const Ray* rays, Hit* hits) {
    if (kernel().closest(tree, rays, hits)) return;
    for (int i = 0; i < packet_size; i += 4) intersect_packet4(tree, rays + i, hits + i);
}

void occluded_packet(const KdTree& tree, const Ray* rays, bool* occluded) {
    if (kernel().any_hit(tree, rays, occluded)) return;
    for (int i = 0; i < packet_size; i += 4) occluded_packet4(tree, rays + i, occluded + i);
}

void intersect_packet4(const KdTree& tree, const Ray* rays, Hit* hits, RayCounts* counts) {
#if KDCAST_HAVE_SIMD
    if (closest4(tree, rays, hits, counts)) return;
#endif
    for (int j = 0; j < 4; ++j) intersect_one(tree, rays[j], hits[j], counts[j]);
}

void occluded_packet4(const KdTree& tree, const Ray* rays, bool* occluded, RayCounts* counts) {
#if KDCAST_HAVE_SIMD
    if (any_hit4(tree, rays, occluded, counts)) return;
#endif
    for (int j = 0; j < 4; ++j) occluded[j] = occluded_one(tree, rays[j], counts[j]);
}

void intersect_packet(const KdTree& tree, const Ray* rays, Hit* hits, RayCounts* counts) {
    if (counted_kernel().closest(tree, rays, hits, counts)) return;
    for (int i = 0; i < packet_size; i += 4) intersect_packet4(tree, rays + i, hits + i, counts + i);
}

void occluded_packet(const KdTree& tree, const Ray* rays, bool* occluded, RayCounts* counts) {
    if (counted_kernel().any_hit(tree, rays, occluded, counts)) return;
    for (int i = 0; i < packet_size; i += 4) occluded_packet4(tree, rays + i, occluded + i, counts + i);
}

}  // namespace kdcast
