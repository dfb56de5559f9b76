// The kd-tree: 8-byte nodes, a triangle-reference array the leaves index, and front-to-back
// traversal with a fixed-size stack. The tree knows nothing about how it was built
// (see sweep_builder.hpp).
#pragma once
#include <cstdint>
#include <limits>
#include <vector>

#include "kdcast/bbox.hpp"
#include "kdcast/mesh.hpp"
#include "kdcast/ray.hpp"
#include "kdcast/ray_counts.hpp"
#include "kdcast/triangle.hpp"

namespace kdcast {

// pbrt-style compact node. The low two bits of `bits_` say leaf (3) or split axis (0..2); the
// upper 30 bits hold the leaf's reference count or the index of the interior node's above
// (right) child. The below child is always stored right after its parent, so it needs no index.
class KdNode {
public:
    static KdNode leaf(std::uint32_t first_ref, std::uint32_t count) {
        KdNode n;
        n.payload_.first_ref = first_ref;
        n.bits_ = (count << 2) | 3u;
        return n;
    }
    static KdNode interior(int axis, float split, std::uint32_t above_child) {
        KdNode n;
        n.payload_.split = split;
        n.bits_ = (above_child << 2) | std::uint32_t(axis);
        return n;
    }
    bool is_leaf() const { return (bits_ & 3u) == 3u; }
    int split_axis() const { return int(bits_ & 3u); }
    float split_position() const { return payload_.split; }
    std::uint32_t above_child() const { return bits_ >> 2; }
    std::uint32_t ref_count() const { return bits_ >> 2; }
    std::uint32_t first_ref() const { return payload_.first_ref; }
    // Used when subtrees built in parallel are spliced into one array.
    void relocate(std::uint32_t node_offset, std::uint32_t ref_offset) {
        if (is_leaf()) payload_.first_ref += ref_offset;
        else bits_ += node_offset << 2;
    }
    static constexpr std::uint32_t max_index = (1u << 30) - 1;

private:
    union {
        float split;
        std::uint32_t first_ref;
    } payload_{};
    std::uint32_t bits_ = 3u;
};
static_assert(sizeof(KdNode) == 8, "nodes must stay 8 bytes");

struct KdTreeStats {
    std::size_t triangles = 0, nodes = 0, leaves = 0, empty_leaves = 0, references = 0;
    int min_depth = 0, max_depth = 0;  // over leaves
    double sah_cost = 0.0;             // expected cost of a random ray, per the SAH
    // The SAH's expectations for a random ray through the root box, every triangle of each leaf it
    // reaches tested (no early stop): interior nodes and triangle tests, RayCounts' units.
    // sah_cost is K_T * expected_nodes + K_I * (expected blocks of leaf_block triangles): the
    // builder charges a leaf test per block, so with leaf_block > 1 it is below
    // K_T * expected_nodes + K_I * expected_tests, the same prediction per triangle test.
    double expected_nodes = 0.0, expected_tests = 0.0;
    // The SAH's K_T and K_I the tree was built with.
    double traversal_cost = 0.0, intersection_cost = 0.0;
    double build_seconds = 0.0;
    std::size_t memory_bytes = 0;
};

// Calls visit(node_index, box, depth) for every node of a kd-tree, parents before children, in
// depth-first pre-order (a parent, its below subtree, its above subtree): KdTree::for_each_node's
// order, so boxes() of both kinds of tree read the same way.
template <class Visit>
void for_each_kd_node(const std::vector<KdNode>& nodes, const BBox3f& bounds, Visit&& visit) {
    if (nodes.empty()) return;
    struct Item { std::uint32_t node; BBox3f box; int depth; };
    std::vector<Item> stack{{0u, bounds, 0}};
    while (!stack.empty()) {
        const Item it = stack.back();
        stack.pop_back();
        visit(it.node, it.box, it.depth);
        const KdNode& n = nodes[it.node];
        if (n.is_leaf()) continue;
        BBox3f below = it.box, above = it.box;
        below.upper[n.split_axis()] = n.split_position();
        above.lower[n.split_axis()] = n.split_position();
        stack.push_back({n.above_child(), above, it.depth + 1});
        stack.push_back({it.node + 1, below, it.depth + 1});
    }
}

class KdTree {
public:
    // Deepest tree the fixed traversal stack supports; builders clamp max_depth to it.
    static constexpr int max_supported_depth = 64;

    KdTree() = default;
    KdTree(Mesh mesh, BBox3f bounds, std::vector<KdNode> nodes, std::vector<std::uint32_t> refs)
        : mesh_(std::move(mesh)), bounds_(bounds), nodes_(std::move(nodes)), refs_(std::move(refs)),
          empty_children_(empty_children_of(nodes_)) {}

    const Mesh& mesh() const { return mesh_; }
    const BBox3f& bounds() const { return bounds_; }
    const std::vector<KdNode>& nodes() const { return nodes_; }
    const std::vector<std::uint32_t>& refs() const { return refs_; }
    // Per node: bit 0 set when an interior node's below child is an empty leaf, bit 1 when its
    // above child is. A traversal skips such a child without loading it.
    const std::vector<std::uint8_t>& empty_children() const { return empty_children_; }
    static std::vector<std::uint8_t> empty_children_of(const std::vector<KdNode>& nodes) {
        std::vector<std::uint8_t> flags(nodes.size(), 0);
        const auto empty_leaf = [&](std::uint32_t i) { return nodes[i].is_leaf() && nodes[i].ref_count() == 0; };
        for (std::size_t i = 0; i < nodes.size(); ++i)
            if (!nodes[i].is_leaf())
                flags[i] = std::uint8_t((empty_leaf(std::uint32_t(i) + 1) ? 1 : 0) | (empty_leaf(nodes[i].above_child()) ? 2 : 0));
        return flags;
    }
    KdTreeStats& stats() { return stats_; }
    const KdTreeStats& stats() const { return stats_; }

    // Closest hit / any hit. `Test` picks the ray–triangle test (triangle.hpp); its Real type
    // decides the precision of the ray and of the hit.
    template <class Test = WatertightTest>
    bool intersect(const RayT<typename Test::Real>& ray, HitT<typename Test::Real>& hit) const {
        return traverse<false, Test>(ray, &hit, LeafOneByOne{});
    }
    template <class Test = WatertightTest>
    bool occluded(const RayT<typename Test::Real>& ray) const {
        return traverse<true, Test>(ray, nullptr, LeafOneByOne{});
    }
    // The same, adding the ray's work to `counts` (ray_counts.hpp).
    template <class Test = WatertightTest>
    bool intersect(const RayT<typename Test::Real>& ray, HitT<typename Test::Real>& hit, RayCounts& counts) const {
        return traverse<false, Test>(ray, &hit, LeafOneByOne{}, CountInto{&counts});
    }
    template <class Test = WatertightTest>
    bool occluded(const RayT<typename Test::Real>& ray, RayCounts& counts) const {
        return traverse<true, Test>(ray, nullptr, LeafOneByOne{}, CountInto{&counts});
    }

    // What a leaf test gets and keeps: the ray's best hit so far. `closest` starts at the ray's
    // t_max and is the upper end of the interval every triangle test uses.
    template <class Real>
    struct BestHit {
        Real closest, u = 0, v = 0;
        std::int32_t triangle = -1;
        // The tie rule of every path (and of BruteForce's first-lowest-index): the nearer hit,
        // and of equally near ones the lower triangle index.
        void offer(Real t, Real hit_u, Real hit_v, std::int32_t tri) {
            if (triangle < 0 || t < closest || (t == closest && tri < triangle)) {
                closest = t; u = hit_u; v = hit_v; triangle = tri;
            }
        }
    };

    // The leaf test of intersect / occluded: the leaf's triangles one at a time, in order.
    // Returns true when an any-hit query is answered. `counter` gets the triangles tested.
    struct LeafOneByOne {
        template <bool AnyHit, class Test, class Counter = NoCounts>
        bool visit(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count, const Test& test,
                   const RayT<typename Test::Real>& ray, BestHit<typename Test::Real>& best,
                   const Counter& counter = {}) const {
            using Real = typename Test::Real;
            const TriangleVertices* corners = &tree.mesh_.corners(0);
            for (std::uint32_t i = 0; i < count; ++i) {
                const std::uint32_t tri = refs[i];
                Real t, u, v;
                if (test(corners[tri], ray.tmin, best.closest, t, u, v) && credible_hit(tree.mesh_, tri, ray, t)) {
                    if (AnyHit) {
                        counter.tests(i + 1);
                        return true;
                    }
                    best.offer(t, u, v, std::int32_t(tri));
                }
            }
            counter.tests(count);
            return false;
        }
    };

    std::size_t memory_bytes() const {
        return mesh_.memory_bytes() + nodes_.capacity() * sizeof(KdNode) + refs_.capacity() * sizeof(std::uint32_t) +
               empty_children_.capacity();
    }

    // Calls visit(node_index, box, depth) for every node, parents before children.
    template <class Visit>
    void for_each_node(Visit&& visit) const { for_each_kd_node(nodes_, bounds_, visit); }

    // Interval widening that covers the rounding of one ray–plane distance in Real.
    template <class Real>
    static constexpr Real relative_slack() { return sizeof(Real) == sizeof(float) ? Real(1e-6) : Real(1e-12); }

    // Per-ray set-up every traversal shares: 1 / direction, the absolute rounding bound of a plane
    // distance per axis, and the segment [t0, t1] of the ray inside the root box (false: misses it).
    template <class Real>
    KDCAST_ALWAYS_INLINE bool ray_setup(const RayT<Real>& ray, Vec3<Real>& inv_dir, Vec3<Real>& abs_error, Real& t0,
                                        Real& t1) const {
        if (nodes_.empty()) return false;
        inv_dir = Vec3<Real>(Real(1) / ray.direction.x, Real(1) / ray.direction.y, Real(1) / ray.direction.z);
        // A plane distance (split - o) / d rounds by about eps (|split| + |o|) / |d|, an absolute
        // error that matters near t = 0 (rays starting on a surface, negative t_min), where the
        // relative slack alone vanishes. Bounded per axis with the tree's largest coordinate.
        const Real extent = Real(std::max(max_component(abs(bounds_.lower)), max_component(abs(bounds_.upper))));
        for (int a = 0; a < 3; ++a)
            abs_error[a] = ray.direction[a] == Real(0)  // that axis never bounds t (see the slab test)
                               ? Real(0)
                               : relative_slack<Real>() * (extent + std::abs(ray.origin[a])) * std::abs(inv_dir[a]);
        return clip_to_bounds(ray, inv_dir, abs_error, t0, t1);
    }

private:
    // Slab test against the root box: the segment [t0, t1] of the ray inside it.
    template <class Real>
    KDCAST_ALWAYS_INLINE bool clip_to_bounds(const RayT<Real>& ray, const Vec3<Real>& inv_dir,
                                             const Vec3<Real>& abs_error, Real& t0, Real& t1) const {
        t0 = ray.tmin;
        t1 = ray.tmax;
        for (int a = 0; a < 3; ++a) {
            Real tn = (Real(bounds_.lower[a]) - ray.origin[a]) * inv_dir[a];
            Real tf = (Real(bounds_.upper[a]) - ray.origin[a]) * inv_dir[a];
            if (tn > tf) std::swap(tn, tf);
            // NaN from 0 * inf (origin on a slab face of an axis-parallel ray) keeps the old value.
            if (tn > t0) t0 = tn;
            if (tf < t1) t1 = tf;
        }
        // A ray parallel to a slab and outside it gets an infinite bound there: it misses, and no
        // slack may widen that (the relative one would be infinite too).
        constexpr Real inf = std::numeric_limits<Real>::infinity();
        if (t0 == inf || t1 == -inf) return false;
        // Widen a little: the slab test rounds, and a hit on the root box's face must survive.
        const Real slack = relative_slack<Real>() * std::max(std::abs(t0), std::abs(t1)) + max_component(abs_error);
        t0 = std::max(ray.tmin, t0 - slack);
        t1 = std::min(ray.tmax, t1 + slack);
        return t0 <= t1;
    }

public:
    // Closest hit (AnyHit false) or any hit with a leaf test of the caller's (Leaf: the visit of
    // LeafOneByOne): the packet kernels' copies test a leaf's triangles several at a time. Every
    // leaf test must return the nearest hit by BestHit's rule, so every path gives the same hit.
    // Counter (ray_counts.hpp) sees every node, leaf and test; NoCounts compiles to nothing.
    template <bool AnyHit, class Test, class Leaf, class Counter = NoCounts>
    bool traverse(const RayT<typename Test::Real>& ray, HitT<typename Test::Real>* hit, const Leaf& leaf,
                  const Counter& counter = {}) const {
        using Real = typename Test::Real;
        Vec3<Real> inv_dir, abs_error;
        Real t_enter, t_exit;
        if (!ray_setup(ray, inv_dir, abs_error, t_enter, t_exit)) return false;
        const Test test(ray);
        // Per-axis ray constants as plain arrays: the hot loop indexes them by the node's axis.
        const Real origin[3] = {ray.origin.x, ray.origin.y, ray.origin.z};
        const Real direction[3] = {ray.direction.x, ray.direction.y, ray.direction.z};
        const Real inverse[3] = {inv_dir.x, inv_dir.y, inv_dir.z};
        const Real error[3] = {abs_error.x, abs_error.y, abs_error.z};
        // Raw pointers and a local best hit: stores to *hit could otherwise alias the vectors'
        // internals and force the compiler to reload them after every hit.
        const KdNode* nodes = nodes_.data();
        const std::uint32_t* all_refs = refs_.data();
        struct Todo { std::uint32_t node; Real t0, t1; };
        Todo todo[max_supported_depth + 1];
        int todo_size = 0;
        BestHit<Real> best{ray.tmax};
        std::uint32_t node_index = 0;
        Real t0 = t_enter, t1 = t_exit;
        for (;;) {
            const KdNode node = nodes[node_index];
            if (!node.is_leaf()) {
                counter.node();
                const int axis = node.split_axis();
                const Real split = node.split_position();
                const Real o = origin[axis];
                const Real dir = direction[axis];
                const std::uint32_t below = node_index + 1, above = node.above_child();
                if (dir == Real(0)) {
                    // Parallel to the plane: the ray stays on its origin's side, or runs inside the
                    // plane, where triangles touching it may sit on either side.
                    if (o < split) node_index = below;
                    else if (o > split) node_index = above;
                    else {
                        todo[todo_size++] = {above, t0, t1};
                        node_index = below;
                    }
                    continue;
                }
                // `first` is the child the ray is in just before it reaches the plane. Deciding by
                // direction, not by the origin's side, keeps negative t_min correct.
                const Real t_plane = (split - o) * inverse[axis];
                const std::uint32_t first = dir > Real(0) ? below : above;
                const std::uint32_t second = dir > Real(0) ? above : below;
                // t_plane is rounded; widening both sides by a relative sliver keeps a hit that
                // lies exactly on the plane inside both children's intervals.
                const Real slack = relative_slack<Real>() * std::abs(t_plane) + error[axis];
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
            counter.leaf();
            if (node.ref_count() &&
                leaf.template visit<AnyHit>(*this, all_refs + node.first_ref(), node.ref_count(), test, ray, best,
                                            counter))
                return true;
            // A hit closer than a node's entry makes the node useless. Skip such nodes without
            // loading them, rather than stop: a ray lying in a split plane pushes both children
            // with the same interval, so the stack is not always ordered by entry distance.
            bool resume = false;
            while (!resume && todo_size > 0) {
                --todo_size;
                node_index = todo[todo_size].node;
                t0 = todo[todo_size].t0;
                t1 = todo[todo_size].t1;
                resume = AnyHit || best.triangle < 0 || !(best.closest < t0);
            }
            if (!resume) break;
        }
        if (best.triangle < 0) return false;
        hit->t = best.closest; hit->u = best.u; hit->v = best.v; hit->triangle = best.triangle;
        return true;
    }

private:
    Mesh mesh_;
    BBox3f bounds_;
    std::vector<KdNode> nodes_;
    std::vector<std::uint32_t> refs_;
    std::vector<std::uint8_t> empty_children_;
    KdTreeStats stats_;
};

}  // namespace kdcast
