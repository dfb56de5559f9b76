// A batch of rays traced on several threads, in packets, in the order that lets them share
// packets (ray_order.hpp) rather than the order the caller gave them in. What KdTree.intersect /
// occluded run. The packets return bit for bit the single-ray hits, so the order changes the
// speed only: every ray gets the hit it would get alone.
//
// Sorted, a batch is traced in chunks of consecutive rays of the coherent order; each worker
// copies its chunk's rays into a buffer of its own and writes each hit back to the ray's index.
// Where consecutive rays already start near each other (bounce rays made from a camera's hits, in
// its order), each window of sort_window rays is sorted on its own instead: the copy and the
// write-back then stay inside the window, in cache, and the windows sort on every thread.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <new>
#include <type_traits>
#include <vector>

#include "kdcast/kdtree.hpp"
#include "kdcast/packet_traversal.hpp"
#include "kdcast/parallel.hpp"
#include "kdcast/ray_counts.hpp"
#include "kdcast/ray_order.hpp"

namespace kdcast {

// The order a batch is traced in.
enum class RayOrder : std::uint8_t {
    // sorted where packets exist (the kd-tree with the watertight test), the batch can fill
    // several of them and its given order fills few (given_order_is_coherent); given otherwise.
    // Sorted window by window where the given order is local (given_order_is_local).
    automatic = 0,
    // packets of consecutive rays, as given: for callers that already send coherent rays
    given = 1,
    // the coherent order (ray_order.hpp) wherever packets exist
    sorted = 2,
};

inline void add_counts(RayCounts& into, const RayCounts& work) {
    into.nodes += work.nodes;
    into.leaves += work.leaves;
    into.tests += work.tests;
}

// Rays per chunk handed to a worker: large enough to amortise the atomic, small enough to balance.
constexpr std::size_t batch_grain = 1024;
// The smallest batch `automatic` sorts: below it the rays fill too few packets to gain.
constexpr std::size_t automatic_sort_minimum = 2 * packet_size;

// How a batch is traced.
enum class TracePlan : std::uint8_t {
    given,    // in the given order
    windows,  // each window of sort_window consecutive rays in its own coherent order
    whole,    // in the coherent order of the whole batch
};

// Rays a window of TracePlan::windows holds: its rays (256 KB) and hits stay in the second-level
// cache. Each class's first and last packet in a window is partial, and its rare classes fill
// few: the windows cost more instructions than the whole batch's order (8 % more on goal-100k's
// bounce rays) and still run faster, the copies' misses being the larger cost. 4,096 rays gained
// less, 16,384 no more (docs/benchmarks.md, round 7).
constexpr std::size_t sort_window = 8192;

// The plan for a batch of `count` rays through Accel with Test.
template <class Test, class Accel, class Real>
TracePlan trace_plan(RayOrder order, const RayT<Real>* rays, std::size_t count) {
    constexpr bool has_packets = std::is_same_v<Accel, KdTree> && std::is_same_v<Test, WatertightTest>;
    if constexpr (!has_packets || !std::is_same_v<Real, float>) {
        return TracePlan::given;
    } else {
        if (order == RayOrder::given || count > std::numeric_limits<std::uint32_t>::max()) return TracePlan::given;
        if (order == RayOrder::sorted) return TracePlan::whole;
        // Sorting costs a pass over the rays and a copy of each: it pays where the given order
        // leaves most packets unformed.
        if (count < automatic_sort_minimum || given_order_is_coherent(rays, count, packet_size)) return TracePlan::given;
        // Sorting the whole batch scatters every hit's write-back over the caller's arrays;
        // windows keep it local, and cost no packets where the given order is local already.
        return count > sort_window && given_order_is_local(rays, count) ? TracePlan::windows : TracePlan::whole;
    }
}

// Calls chunk(chunk_rays, chunk_count, first, indices) for consecutive chunks of the batch in the
// order it is traced, on `threads` threads: chunk_rays[k] is the batch's ray number indices[k],
// or first + k where indices is null (the given order: no copy).
template <class Real, class Chunk>
void for_each_chunk(const RayT<Real>* rays, std::size_t count, TracePlan plan, int threads, Chunk&& chunk) {
    // Copies the n rays `indices` names (batch indices) into a buffer and hands them to chunk.
    const auto gathered_chunk = [&](const std::uint32_t* indices, std::size_t n, std::size_t first) {
        // Raw storage: an array of rays would first be filled with default ones (32 KB a chunk).
        alignas(RayT<Real>) unsigned char storage[batch_grain * sizeof(RayT<Real>)];
        RayT<Real>* gathered = reinterpret_cast<RayT<Real>*>(storage);
        for (std::size_t k = 0; k < n; ++k) new (gathered + k) RayT<Real>(rays[indices[k]]);
        chunk(std::launder(gathered), n, first, indices);
    };
    std::vector<std::uint32_t> order;
    if constexpr (std::is_same_v<Real, float>) {  // trace_plan sorts only float rays
        if (plan == TracePlan::windows) {
            parallel_for(count, sort_window, threads, [&](std::size_t begin, std::size_t end) {
                std::vector<std::uint32_t> window_order;
                for (std::size_t w = begin; w < end; w += sort_window) {
                    const std::size_t n = std::min(end, w + sort_window) - w;
                    coherent_order(rays + w, n, window_order);
                    for (std::uint32_t& i : window_order) i += std::uint32_t(w);  // window -> batch index
                    for (std::size_t b = 0; b < n; b += batch_grain)
                        gathered_chunk(window_order.data() + b, std::min(n - b, batch_grain), w + b);
                }
            });
            return;
        }
        if (plan == TracePlan::whole) coherent_order(rays, count, order);
    }
    // parallel_for hands a single thread the whole range: cut it into chunks here.
    parallel_for(count, batch_grain, threads, [&](std::size_t begin, std::size_t end) {
        for (std::size_t b = begin; b < end; b += batch_grain) {
            const std::size_t e = std::min(end, b + batch_grain);
            if (order.empty()) chunk(rays + b, e - b, b, nullptr);
            else gathered_chunk(order.data() + b, e - b, b);
        }
    });
}

// Closest hits of a batch: sink(i, hit) receives ray i's hit, once per ray, from any thread
// (each i from one thread only). counts (null: none) gets each ray's work added to counts[i]
// (ray_counts.hpp); a ray's counts do not depend on the order, as its hit does not.
template <class Test, class Accel, class Sink>
void intersect_batch(const Accel& accel, const RayT<typename Test::Real>* rays, std::size_t count, RayOrder order,
                     int threads, RayCounts* counts, Sink&& sink) {
    using Real = typename Test::Real;
    for_each_chunk(rays, count, trace_plan<Test, Accel>(order, rays, count), threads,
                   [&](const RayT<Real>* chunk, std::size_t n, std::size_t first,
                       const std::uint32_t* indices) {
                       HitT<Real> hits[batch_grain];
                       if (counts) {
                           RayCounts chunk_counts[batch_grain] = {};
                           intersect_rays<Test>(accel, chunk, n, hits, chunk_counts);
                           for (std::size_t k = 0; k < n; ++k) add_counts(counts[indices ? indices[k] : first + k], chunk_counts[k]);
                       } else {
                           intersect_rays<Test>(accel, chunk, n, hits);
                       }
                       for (std::size_t k = 0; k < n; ++k) sink(indices ? indices[k] : first + k, hits[k]);
                   });
}

// The any-hit twin: sink(i, occluded).
template <class Test, class Accel, class Sink>
void occluded_batch(const Accel& accel, const RayT<typename Test::Real>* rays, std::size_t count, RayOrder order,
                    int threads, RayCounts* counts, Sink&& sink) {
    using Real = typename Test::Real;
    for_each_chunk(rays, count, trace_plan<Test, Accel>(order, rays, count), threads,
                   [&](const RayT<Real>* chunk, std::size_t n, std::size_t first,
                       const std::uint32_t* indices) {
                       bool occluded[batch_grain];
                       if (counts) {
                           RayCounts chunk_counts[batch_grain] = {};
                           occluded_rays<Test>(accel, chunk, n, occluded, chunk_counts);
                           for (std::size_t k = 0; k < n; ++k) add_counts(counts[indices ? indices[k] : first + k], chunk_counts[k]);
                       } else {
                           occluded_rays<Test>(accel, chunk, n, occluded);
                       }
                       for (std::size_t k = 0; k < n; ++k) sink(indices ? indices[k] : first + k, occluded[k]);
                   });
}

}  // namespace kdcast
