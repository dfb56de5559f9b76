// A coherent order for a batch of rays (ray sorting: Pharr et al. 1997, Garanzha & Loop 2010).
// The packets of packet_traversal.hpp need rays that agree on every direction sign and on the
// watertight test's axis order, and they pay when the rays also start near each other and point
// the same way: then the walk from the root to the rays' region is shared. A batch in any order
// (ambient-occlusion rays from scattered hit points, shadow rays of a script) is brought into
// such an order by sorting it on one 32-bit key per ray:
//
//   bits 31..27  the packet class: direction signs and major axis (24 classes; 24: a direction
//                with a zero component, which never shares a packet)
//   bits 26..0   the Morton code of the origin, 9 bits per axis over the batch's origin box; or,
//                when every ray starts at one point (a camera), the Morton code of the direction
//                in its class (d_minor / |d_major|, 13 bits each)
//
// Rays from nearby points share the descent to their region, which is most of an incoherent
// ray's walk; a camera's rays, ordered by direction, go from a row-major image to square tiles.
// Rays with equal keys keep their given order.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "kdcast/ray.hpp"

namespace kdcast {

// The packet class of a direction: rays of one class share a packet's near children and
// shear axes. 0..23 for directions without a zero component, no_packet_class otherwise.
constexpr std::uint32_t no_packet_class = 24;
std::uint32_t packet_class(const Vec3f& direction);

// Whether the batch's own order already fills packets: at least half of up to
// coherence_samples windows of `window` consecutive rays, spread evenly over the batch, share one
// packet class. A camera grid and shadow rays toward one light do; ambient-occlusion or bounce
// rays from scattered hit points do not, and only those gain from being sorted.
constexpr std::size_t coherence_samples = 64;
bool given_order_is_coherent(const Ray* rays, std::size_t count, std::size_t window);

// Whether consecutive rays of the batch mostly start near each other: at least half of the
// neighbouring pairs in up to coherence_samples stretches of local_stretch rays, spread evenly
// over the batch, start within 1/64 of the sampled origins' extent (on every axis). Bounce rays
// made from a camera's hits in its order do; the same rays shuffled, and rays that all start at
// one point (the sort keys on their directions then), do not. Such a batch sorts window by window
// (ray_batch.hpp) as well as whole.
constexpr std::size_t local_stretch = 16;
bool given_order_is_local(const Ray* rays, std::size_t count);

// order[k] = the index of the ray that comes k-th in the coherent order: ascending keys, rays of
// equal keys in their given order. Resizes `order` to `count` (at most 2^32 rays).
void coherent_order(const Ray* rays, std::size_t count, std::vector<std::uint32_t>& order);

}  // namespace kdcast
