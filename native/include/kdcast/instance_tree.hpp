// A two-level kd-tree: each unique mesh is stored once, with its own KdTree in object space (the
// bottom level), and each instance costs a transform and a box. The top level is an SAH kd-tree
// over the instances' world boxes (a BoxTree, built by the same sweep as the meshes' trees). A
// ray enters an instance's mesh through the inverse transform; t stays the world ray's parameter.
//
// Answers are those of the flattened scene (every instance's triangles moved to world space in
// one KdTree), up to float rounding: the same instance and triangle, t within rounding. Ties in t
// go to the lower instance, then the lower triangle, as the flattened scene's lower index.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "kdcast/affine.hpp"
#include "kdcast/box_tree.hpp"
#include "kdcast/kdtree.hpp"
#include "kdcast/packet_traversal.hpp"
#include "kdcast/sweep_builder.hpp"

namespace kdcast {

struct InstanceHit {
    float t = std::numeric_limits<float>::infinity();  // world ray parameter
    std::int32_t triangle = -1;  // in the instance's mesh; -1: no hit
    std::int32_t instance = -1;
    float u = 0.0f, v = 0.0f;    // barycentrics, as Hit's
    bool found() const { return instance >= 0; }
};

// The traversal's counter hooks, here counting nothing. A type with the same members that counts
// (per-ray cost counters) can be passed to InstanceTree::intersect / occluded instead.
struct NoTraversalCounters {
    void top_node() {}        // a top-level node was visited
    void instance_entered() {}  // an instance's box was hit and its mesh traversed
};

// Per-ray constants of the top level's traversal, as KdTree's ray set-up: 1 / direction and the
// rounding bound of a plane distance per axis (see KdTree::ray_setup), and the slab test of a box.
// The single-ray and the packet traversal share it, so both visit the same nodes and boxes.
struct TopRay {
    float origin[3], direction[3], inverse[3], error[3];
    float max_error;

    TopRay() = default;
    TopRay(const Ray& ray, const BBox3f& bounds) {
        const float extent = std::max(max_component(abs(bounds.lower)), max_component(abs(bounds.upper)));
        for (int a = 0; a < 3; ++a) {
            origin[a] = ray.origin[a];
            direction[a] = ray.direction[a];
            inverse[a] = 1.0f / direction[a];
            error[a] = direction[a] == 0.0f ? 0.0f : slack * (extent + std::abs(origin[a])) * std::abs(inverse[a]);
        }
        max_error = std::max(error[0], std::max(error[1], error[2]));
    }

    // The ray's segment inside `box`, widened by the slab test's rounding, clipped to [lo, hi];
    // false when empty. `entry` is the unwidened entry, where an instance's ray starts.
    bool slab(const BBox3f& box, float lo, float hi, float& t0, float& t1, float& entry) const {
        t0 = -std::numeric_limits<float>::infinity();
        t1 = std::numeric_limits<float>::infinity();
        for (int a = 0; a < 3; ++a) {
            float tn = (box.lower[a] - origin[a]) * inverse[a];
            float tf = (box.upper[a] - origin[a]) * inverse[a];
            if (tn > tf) std::swap(tn, tf);
            // NaN from 0 * inf (origin on a slab face of an axis-parallel ray) keeps the old value.
            if (tn > t0) t0 = tn;
            if (tf < t1) t1 = tf;
        }
        entry = t0;
        const float widen = slack * std::max(std::abs(t0), std::abs(t1)) + max_error;
        t0 = std::max(lo, t0 - widen);
        t1 = std::min(hi, t1 + widen);
        return t0 <= t1;
    }

    // The rounding allowance of a plane distance t_plane along the ray (as KdTree's traversal).
    float plane_slack(float t_plane, int axis) const { return slack * std::abs(t_plane) + error[axis]; }

    static constexpr float slack = KdTree::relative_slack<float>();
};

struct InstanceTreeStats {
    std::size_t instances = 0, meshes = 0;
    std::size_t unique_triangles = 0;     // over the meshes, each counted once
    std::size_t instanced_triangles = 0;  // over the instances: what a flattened scene would hold
    KdTreeStats top;                      // the top level (top.triangles: instances with a box)
    double build_seconds = 0.0;           // world boxes + top-level build (not the meshes' trees)
    // How the top level was made: "built" (the constructor), "refit" (moved() kept the previous
    // tree's planes) or "rebuilt" (moved() built it again: see InstanceTree::moved).
    const char* top_level = "built";
    std::size_t memory_bytes = 0;         // top level, instances, and every mesh tree once
};

class InstanceTree {
public:
    using MeshTree = std::shared_ptr<const KdTree>;

    // Depth of a mesh tree's nodes whose boxes bound an instance: up to 2^depth boxes per mesh,
    // each mapped to world space, make a world box much tighter than the mapped mesh box when
    // the instance is rotated.
    static constexpr int cover_depth = 6;
    // A transform whose columns are this close to dependent (Affine3::independence) is refused as
    // singular: its inverse would carry more rounding than float32 coordinates hold.
    static constexpr double min_independence = 1e-9;

    InstanceTree() = default;
    // meshes: the bottom level, object space. instance_mesh[i] picks instance i's mesh and
    // to_world[i] is its object -> world map. Throws std::invalid_argument, naming the instance,
    // for a mesh index out of range, a null mesh, or a transform that is singular, not finite or
    // that moves the mesh beyond max_position. `config` builds the top level (its max_depth < 0:
    // SweepBuilder::default_max_depth of the instance count); `monitor` watches that build.
    InstanceTree(std::vector<MeshTree> meshes, std::vector<std::uint32_t> instance_mesh, std::vector<Affine3> to_world,
                 const SweepConfig& config, BuildMonitor* monitor = nullptr);

    // The same meshes and instances with new transforms: the meshes' trees are kept and the world
    // boxes mapped again. The top level keeps this tree's nodes (planes and structure) and sends
    // each new world box to every leaf it overlaps (refit; the root cell grows to hold the boxes),
    // unless the refit's SAH cost (times the root's area) exceeds the last full build's by more
    // than refit_margin: then it is built again, as a fresh InstanceTree's. Either way the hits
    // are the flattened scene's, as a fresh InstanceTree's are; only the tree (and so the trace
    // speed) may differ. stats().top_level says which.
    InstanceTree moved(std::vector<Affine3> to_world, BuildMonitor* monitor = nullptr) const;

    // A refit whose SAH cost is more than this factor over the last full build's is rebuilt. The
    // builder puts planes on box faces (cutting off empty space), so any move sends some boxes
    // across them: on 10,000 randomly turned rings a jitter of 0.1 % of a ring's size already costs
    // 11 %, a new random rotation of every ring 16 %. 25 % keeps those refits (half the update's
    // time) while bounding how much more traversal work (what the SAH cost predicts) an update may
    // leave; crowding or spreading the instances costs more and rebuilds.
    static constexpr double refit_margin = 1.25;

    // Closest hit in [ray.tmin, ray.tmax] / whether there is any hit there, with the watertight
    // test in every mesh.
    template <class Counters = NoTraversalCounters>
    bool intersect(const Ray& ray, InstanceHit& hit, Counters&& counters = {}) const {
        return traverse<false>(ray, &hit, counters);
    }
    template <class Counters = NoTraversalCounters>
    bool occluded(const Ray& ray, Counters&& counters = {}) const {
        return traverse<true>(ray, nullptr, counters);
    }

    std::size_t instance_count() const { return records_.size(); }
    std::size_t mesh_count() const { return shared_ ? shared_->meshes.size() : 0; }
    const KdTree& mesh(std::size_t k) const { return *shared_->meshes[k]; }
    const MeshTree& mesh_tree(std::size_t k) const { return shared_->meshes[k]; }
    std::uint32_t mesh_of(std::size_t instance) const { return shared_->instance_mesh[instance]; }
    const Affine3& to_world(std::size_t instance) const { return to_world_[instance]; }
    const Affine3& to_object(std::size_t instance) const { return records_[instance].to_object; }
    // The instance's box in world space (empty for an empty mesh), conservative: it contains every
    // point of its triangles.
    const BBox3f& world_box(std::size_t instance) const { return records_[instance].world_box; }
    // The union of the instances' world boxes.
    const BBox3f& world_bounds() const { return world_bounds_; }
    const BoxTree& top() const { return top_; }
    const SweepConfig& config() const { return config_; }
    const InstanceTreeStats& stats() const { return stats_; }

private:
    // Boxes covering all of one mesh's triangles (see cover_depth), as float centres and
    // half-extents in separate arrays (each box widened to contain its original exactly), padded
    // with copies of the first box to a multiple of four, so mapping them to world space is one
    // loop of four-lane float operations per row of the transform (world_box_of).
    struct Cover {
        std::vector<float> centre[3], half[3];
        // Per object axis, the largest |centre| + half over the boxes: bounds the size of the
        // terms of a mapped coordinate, and so its rounding.
        Vec3d reach{0.0, 0.0, 0.0};

        std::size_t size() const { return centre[0].size(); }
        std::size_t memory_bytes() const { return 6 * centre[0].capacity() * sizeof(float); }
    };
    // What every InstanceTree made from one another by moved() shares.
    struct Shared {
        std::vector<MeshTree> meshes;
        std::vector<std::uint32_t> instance_mesh;
        std::vector<Cover> cover;  // per mesh
    };
    // What the traversal reads per instance, together in one record.
    struct Record {
        Affine3 to_object;
        BBox3f world_box;
        const KdTree* mesh;
    };

    // Planes per axis the top level tries at nodes of many instances (SweepBuilder::build_binned),
    // in the first build and in a moved() that rebuilds alike, so that rebuild is the tree a fresh
    // build gives, and is mostly the world boxes rather than event sorts.
    static constexpr std::uint32_t top_bins = 32;

    // world_box_of maps cover boxes in float while the terms |L_r| . reach stay below this (far
    // from float's overflow), in double beyond.
    static constexpr double float_terms_limit = 1e30;
    static Cover make_cover(const KdTree& tree);
    static BBox3f world_box_of(const Cover& cover, const Affine3& to_world);
    // Maps the transforms to world boxes and makes the top level: a refit of `previous`'s when it
    // is given and the refit is kept (see moved()), else a full build.
    void place(std::vector<Affine3> to_world, BuildMonitor* monitor, const InstanceTree* previous = nullptr);
    // The top level of `previous` with `boxes` (bounded by world_bounds_) redistributed through its
    // nodes into top_, or false (top_ untouched) when it cannot be.
    bool refit_top(const InstanceTree& previous, const std::vector<BBox3f>& boxes);

    template <bool AnyHit, class Counters>
    bool traverse(const Ray& ray, InstanceHit* hit, Counters& counters) const;
    // Up to 16 rays whose directions share every sign (none zero) through the top level together;
    // each lane gets what traverse() gives it (instance_packet.cpp).
    template <bool AnyHit>
    void trace_packet(const Ray* rays, int count, InstanceHit* hits, bool* occluded) const;
    friend void intersect_rays(const InstanceTree&, const Ray*, std::size_t, InstanceHit*);
    friend void occluded_rays(const InstanceTree&, const Ray*, std::size_t, bool*);

    std::shared_ptr<const Shared> shared_;
    SweepConfig config_;
    std::vector<Affine3> to_world_;
    std::vector<Record> records_;
    BBox3f world_bounds_;
    BoxTree top_;
    // The SAH cost of the last full build of the top level times its root cell's area (sah_cost is
    // per ray through the root, and a refit may grow the root), which refits are measured against:
    // not the previous refit's, so a chain of refits cannot drift by refit_margin each time.
    double built_sah_cost_ = 0.0;
    InstanceTreeStats stats_;
};

// The ray of a world ray inside one instance: origin and direction through the inverse transform,
// the origin moved along the ray to where it enters the instance's box (float32 then keeps the
// precision of coordinates near the mesh, however far the ray starts), and the direction scaled by
// a power of two when its size leaves the range float32 traces well. Both keep t's meaning up to
// a shift and an exact scale: t_world = base + t_local * scale.
struct ObjectRay {
    Ray ray;
    double base = 0.0, scale = 1.0;

    ObjectRay() = default;
    // t_upper: the world interval's end (the closest hit so far); rounded outward for the closest
    // hit (a hit just past it is then discarded by the caller, who compares in world units) and
    // inward for any hit. The start is rounded inward, so no hit before ray.tmin is reported.
    ObjectRay(const Affine3& to_object, const Ray& world, float base_t, float t_upper, bool any_hit);

    float world_t(float t_local) const { return float(base + double(t_local) * scale); }
};

// Keeps the nearer of `best` and a mesh hit at world t: ties go to the lower instance, then the
// lower triangle (the flattened scene's lower index). A hit past best.t (the outward rounding of
// ObjectRay's end) is no better.
inline void offer(InstanceHit& best, float t, std::int32_t instance, const Hit& h) {
    const bool better = !best.found() || t < best.t ||
                        (t == best.t && (instance < best.instance || (instance == best.instance && h.triangle < best.triangle)));
    if (t <= best.t && better) {
        best.t = t;
        best.triangle = h.triangle;
        best.instance = instance;
        best.u = h.u;
        best.v = h.v;
    }
}

// Batches the renderer and the bindings trace: 16 coherent rays at a time through the top level as
// one packet, the rays entering one instance through its mesh as KdTree's ray packets
// (intersect_rays); what cannot share a packet one ray at a time. Same hits either way.
void intersect_rays(const InstanceTree& tree, const Ray* rays, std::size_t count, InstanceHit* hits);
void occluded_rays(const InstanceTree& tree, const Ray* rays, std::size_t count, bool* occluded);

// ---------------------------------------------------------------------------------------------

template <bool AnyHit, class Counters>
bool InstanceTree::traverse(const Ray& ray, InstanceHit* hit, Counters& counters) const {
    if (top_.refs().empty()) return false;
    const TopRay r(ray, top_.bounds());
    float t_enter, t_exit, unused;
    if (!r.slab(top_.bounds(), ray.tmin, ray.tmax, t_enter, t_exit, unused)) return false;

    // Instances recently entered: one straddling several leaves is traversed once per ray. Safe for
    // the closest hit too: its first traversal already searched up to a t_max no smaller than now.
    constexpr int mailbox_size = 8;
    std::uint32_t mailbox[mailbox_size];
    int mailbox_used = 0, mailbox_next = 0;

    const KdNode* nodes = top_.nodes().data();
    const std::uint32_t* all_refs = top_.refs().data();
    const Record* records = records_.data();
    struct Todo { std::uint32_t node; float t0, t1; };
    Todo todo[KdTree::max_supported_depth + 1];
    int todo_size = 0;
    InstanceHit best;
    best.t = ray.tmax;
    std::uint32_t node_index = 0;
    float t0 = t_enter, t1 = t_exit;
    for (;;) {
        const bool skip = !AnyHit && best.found() && best.t < t0;
        const KdNode node = nodes[node_index];
        counters.top_node();
        if (!skip && !node.is_leaf()) {
            // As KdTree's traversal: the near child first, both when the plane is inside [t0, t1].
            const int axis = node.split_axis();
            const float split = node.split_position();
            const float o = r.origin[axis], dir = r.direction[axis];
            const std::uint32_t below = node_index + 1, above = node.above_child();
            if (dir == 0.0f) {
                if (o < split) node_index = below;
                else if (o > split) node_index = above;
                else {
                    todo[todo_size++] = {above, t0, t1};
                    node_index = below;
                }
                continue;
            }
            const float t_plane = (split - o) * r.inverse[axis];
            const std::uint32_t first = dir > 0.0f ? below : above;
            const std::uint32_t second = dir > 0.0f ? above : below;
            const float slack = r.plane_slack(t_plane, axis);
            if (t_plane > t1 + slack) {
                node_index = first;
            } else if (t_plane < t0 - slack) {
                node_index = second;
            } else {
                todo[todo_size++] = {second, std::max(t0, t_plane - slack), t1};
                node_index = first;
                t1 = std::min(t1, t_plane + slack);
            }
            continue;
        }
        const std::uint32_t count = skip ? 0u : node.ref_count();
        const std::uint32_t* refs = all_refs + node.first_ref();
        for (std::uint32_t k = 0; k < count; ++k) {
            const std::uint32_t instance = refs[k];
            bool seen = false;
            for (int m = 0; m < mailbox_used; ++m) seen |= mailbox[m] == instance;
            if (seen) continue;
            mailbox[mailbox_next] = instance;
            mailbox_next = (mailbox_next + 1) % mailbox_size;
            mailbox_used = std::min(mailbox_used + 1, mailbox_size);

            const Record& rec = records[instance];
            float b0, b1, entry;
            if (!r.slab(rec.world_box, ray.tmin, best.t, b0, b1, entry)) continue;
            counters.instance_entered();
            // Where the ray enters the box, or its own start when that is later.
            const float base = entry > ray.tmin ? entry : ray.tmin;
            const ObjectRay local(rec.to_object, ray, base, best.t, AnyHit);
            if (!(local.ray.tmin <= local.ray.tmax)) continue;
            if (AnyHit) {
                bool occluded = false;
                kdcast::occluded_rays<WatertightTest>(*rec.mesh, &local.ray, 1, &occluded);
                if (occluded) return true;
                continue;
            }
            Hit h;
            kdcast::intersect_rays<WatertightTest>(*rec.mesh, &local.ray, 1, &h);
            if (!h.found()) continue;
            const float t = local.world_t(h.t);
            offer(best, t, std::int32_t(instance), h);
        }
        if (todo_size == 0) break;
        --todo_size;
        node_index = todo[todo_size].node;
        t0 = todo[todo_size].t0;
        t1 = todo[todo_size].t1;
    }
    if (AnyHit || !best.found()) return false;
    *hit = best;
    return true;
}

}  // namespace kdcast
