// Ray packets through an InstanceTree: up to 16 coherent rays (a 4x4 block of primary rays, or
// the shadow rays of its hits) walk the top level together, and the rays that enter one instance
// go through its mesh together, as KdTree's ray packets (packet_traversal.hpp) where they can. The
// meshes' packets are where the time goes: the top level has few nodes per ray, so its lanes are
// plain loops.
//
// Each lane sees exactly what the single-ray traversal (InstanceTree::traverse) sees: the same
// ray set-up and slab tests (TopRay), the same node intervals, nodes in the same near-first order
// (the lanes share every direction sign), each instance entered through the same ObjectRay. So
// every lane's hit is the single-ray hit, bit for bit.
#include <cstdint>
#include <limits>

#include "kdcast/instance_tree.hpp"

namespace kdcast {

namespace {

constexpr int max_lanes = 16;
using LaneMask = std::uint32_t;

// Whether `count` rays can share a packet: every direction component nonzero, and of one sign
// per axis across the rays (the near child of every node is then common).
bool coherent(const Ray* rays, int count) {
    for (int a = 0; a < 3; ++a) {
        const float first = rays[0].direction[a];
        if (first == 0.0f) return false;
        for (int i = 1; i < count; ++i) {
            const float d = rays[i].direction[a];
            if (d == 0.0f || (d > 0.0f) != (first > 0.0f)) return false;
        }
    }
    return true;
}

template <class Fn>
void for_each_lane(LaneMask mask, Fn&& fn) {
    while (mask) {
        const int lane = __builtin_ctz(mask);
        mask &= mask - 1;
        fn(lane);
    }
}

}  // namespace

template <bool AnyHit>
void InstanceTree::trace_packet(const Ray* rays, int count, InstanceHit* hits, bool* occluded) const {
    // Per lane: the top-level set-up and the segment inside the root box.
    float lo[max_lanes], hi[max_lanes];
    TopRay top_rays[max_lanes];
    LaneMask alive = 0;
    for (int i = 0; i < count; ++i) {
        top_rays[i] = TopRay(rays[i], top_.bounds());
        float unused;
        if (!AnyHit) {
            hits[i] = InstanceHit();
            hits[i].t = rays[i].tmax;
        } else {
            occluded[i] = false;
        }
        if (top_rays[i].slab(top_.bounds(), rays[i].tmin, rays[i].tmax, lo[i], hi[i], unused))
            alive |= LaneMask(1) << i;
    }
    InstanceHit* best = hits;

    // Instances recently entered, with the lanes that entered them (see traverse()'s mailbox).
    constexpr int mailbox_size = 8;
    std::uint32_t mailbox[mailbox_size];
    LaneMask mailbox_lanes[mailbox_size];
    int mailbox_used = 0, mailbox_next = 0;

    const KdNode* nodes = top_.nodes().data();
    const std::uint32_t* all_refs = top_.refs().data();
    const Record* records = records_.data();
    struct Todo {
        std::uint32_t node;
        LaneMask lanes;
        float lo[max_lanes], hi[max_lanes];
    };
    Todo todo[KdTree::max_supported_depth + 1];
    int todo_size = 0;
    std::uint32_t node_index = 0;
    LaneMask lanes = alive;
    // The signs are common: the first lane's decide the near child for all.
    bool positive[3];
    for (int a = 0; a < 3; ++a) positive[a] = rays[0].direction[a] > 0.0f;

    // Local rays of the lanes entering one instance, and where they come from.
    ObjectRay locals[max_lanes];
    Ray local_rays[max_lanes];
    Hit local_hits[max_lanes];
    bool local_occluded[max_lanes];
    int local_lane[max_lanes];

    for (;;) {
        // A lane with a hit nearer than this node's entry has nothing to gain here (as traverse()).
        if (!AnyHit) {
            for_each_lane(lanes, [&](int i) {
                if (best[i].found() && best[i].t < lo[i]) lanes &= ~(LaneMask(1) << i);
            });
        }
        lanes &= alive;
        const KdNode node = nodes[node_index];
        if (lanes && !node.is_leaf()) {
            const int axis = node.split_axis();
            const float split = node.split_position();
            const std::uint32_t below = node_index + 1, above = node.above_child();
            const std::uint32_t first = positive[axis] ? below : above;
            const std::uint32_t second = positive[axis] ? above : below;
            Todo& far = todo[todo_size];
            LaneMask near_lanes = 0, far_lanes = 0;
            for_each_lane(lanes, [&](int i) {
                const TopRay& r = top_rays[i];
                const float t_plane = (split - r.origin[axis]) * r.inverse[axis];
                const float slack = r.plane_slack(t_plane, axis);
                const LaneMask bit = LaneMask(1) << i;
                if (t_plane > hi[i] + slack) {
                    near_lanes |= bit;
                } else if (t_plane < lo[i] - slack) {
                    far_lanes |= bit;
                    far.lo[i] = lo[i];
                    far.hi[i] = hi[i];
                } else {
                    near_lanes |= bit;
                    far_lanes |= bit;
                    far.lo[i] = std::max(lo[i], t_plane - slack);
                    far.hi[i] = hi[i];
                    hi[i] = std::min(hi[i], t_plane + slack);
                }
            });
            if (far_lanes) {
                far.node = second;
                far.lanes = far_lanes;
                ++todo_size;
            }
            if (near_lanes) {
                node_index = first;
                lanes = near_lanes;
                continue;
            }
        } else if (lanes) {
            const std::uint32_t* refs = all_refs + node.first_ref();
            for (std::uint32_t k = 0; k < node.ref_count() && (lanes & alive); ++k) {
                const std::uint32_t instance = refs[k];
                int slot = -1;
                for (int m = 0; m < mailbox_used; ++m)
                    if (mailbox[m] == instance) slot = m;
                LaneMask enter = lanes & alive;
                if (slot >= 0) {
                    enter &= ~mailbox_lanes[slot];
                    mailbox_lanes[slot] |= enter;
                } else {
                    mailbox[mailbox_next] = instance;
                    mailbox_lanes[mailbox_next] = enter;
                    mailbox_next = (mailbox_next + 1) % mailbox_size;
                    mailbox_used = std::min(mailbox_used + 1, mailbox_size);
                }
                const Record& rec = records[instance];
                int m = 0;
                for_each_lane(enter, [&](int i) {
                    float b0, b1, entry;
                    const float upper = AnyHit ? rays[i].tmax : best[i].t;
                    if (!top_rays[i].slab(rec.world_box, rays[i].tmin, upper, b0, b1, entry)) return;
                    const float base = entry > rays[i].tmin ? entry : rays[i].tmin;
                    locals[m] = ObjectRay(rec.to_object, rays[i], base, upper, AnyHit);
                    if (!(locals[m].ray.tmin <= locals[m].ray.tmax)) return;
                    local_rays[m] = locals[m].ray;
                    local_lane[m++] = i;
                });
                if (m == 0) continue;
                if (AnyHit) {
                    kdcast::occluded_rays<WatertightTest>(*rec.mesh, local_rays, std::size_t(m), local_occluded);
                    for (int j = 0; j < m; ++j) {
                        if (!local_occluded[j]) continue;
                        occluded[local_lane[j]] = true;
                        alive &= ~(LaneMask(1) << local_lane[j]);
                    }
                    continue;
                }
                for (int j = 0; j < m; ++j) local_hits[j] = Hit();
                kdcast::intersect_rays<WatertightTest>(*rec.mesh, local_rays, std::size_t(m), local_hits);
                for (int j = 0; j < m; ++j)
                    if (local_hits[j].found())
                        offer(best[local_lane[j]], locals[j].world_t(local_hits[j].t), std::int32_t(instance),
                              local_hits[j]);
            }
        }
        if (todo_size == 0 || !alive) break;
        const Todo& next = todo[--todo_size];
        node_index = next.node;
        lanes = next.lanes;
        for_each_lane(lanes, [&](int i) {
            lo[i] = next.lo[i];
            hi[i] = next.hi[i];
        });
    }
    if (!AnyHit) {
        // A miss reports t = inf, whatever the ray's t_max.
        for (int i = 0; i < count; ++i)
            if (!hits[i].found()) hits[i] = InstanceHit();
    }
}

void intersect_rays(const InstanceTree& tree, const Ray* rays, std::size_t count, InstanceHit* hits) {
    std::size_t i = 0;
    if (!tree.top_.refs().empty()) {
        for (; i + max_lanes <= count; i += max_lanes) {
            if (coherent(rays + i, max_lanes)) {
                tree.trace_packet<false>(rays + i, max_lanes, hits + i, nullptr);
            } else {
                for (std::size_t j = i; j < i + max_lanes; ++j) {
                    hits[j] = InstanceHit();
                    tree.intersect(rays[j], hits[j]);
                }
            }
        }
        // The renderer's partial blocks at the image's edge.
        if (count - i > 1 && count - i < std::size_t(max_lanes) && coherent(rays + i, int(count - i))) {
            tree.trace_packet<false>(rays + i, int(count - i), hits + i, nullptr);
            return;
        }
    }
    for (; i < count; ++i) {
        hits[i] = InstanceHit();
        tree.intersect(rays[i], hits[i]);
    }
}

void occluded_rays(const InstanceTree& tree, const Ray* rays, std::size_t count, bool* occluded) {
    std::size_t i = 0;
    if (!tree.top_.refs().empty()) {
        for (; i + max_lanes <= count; i += max_lanes) {
            if (coherent(rays + i, max_lanes)) {
                tree.trace_packet<true>(rays + i, max_lanes, nullptr, occluded + i);
            } else {
                for (std::size_t j = i; j < i + max_lanes; ++j) occluded[j] = tree.occluded(rays[j]);
            }
        }
        if (count - i > 1 && count - i < std::size_t(max_lanes) && coherent(rays + i, int(count - i))) {
            tree.trace_packet<true>(rays + i, int(count - i), nullptr, occluded + i);
            return;
        }
    }
    for (; i < count; ++i) occluded[i] = tree.occluded(rays[i]);
}

template void InstanceTree::trace_packet<false>(const Ray*, int, InstanceHit*, bool*) const;
template void InstanceTree::trace_packet<true>(const Ray*, int, InstanceHit*, bool*) const;

}  // namespace kdcast
