// A kd-tree over axis-aligned boxes: the top level of an InstanceTree (instance_tree.hpp), whose
// boxes are the instances' world boxes. The same 8-byte nodes as KdTree, built by the same sweep
// (SweepBuilder::build over boxes, where a box clipped to a voxel is box ∩ voxel); its leaves hold
// box indices, and what a box stands for is its owner's business.
#pragma once
#include <cstdint>
#include <vector>

#include "kdcast/bbox.hpp"
#include "kdcast/kdtree.hpp"

namespace kdcast {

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

class BoxTree {
public:
    BoxTree() = default;
    BoxTree(std::size_t boxes, BBox3f bounds, std::vector<KdNode> nodes, std::vector<std::uint32_t> refs)
        : boxes_(boxes), bounds_(bounds), nodes_(std::move(nodes)), refs_(std::move(refs)) {}

    // How many boxes it was built over (KdTreeStats::triangles counts them).
    std::size_t size() const { return boxes_; }
    // The root voxel: the boxes' union grown by a sliver (as KdTree's); (0, 0) when there are none.
    const BBox3f& bounds() const { return bounds_; }
    const std::vector<KdNode>& nodes() const { return nodes_; }
    const std::vector<std::uint32_t>& refs() const { return refs_; }
    KdTreeStats& stats() { return stats_; }
    const KdTreeStats& stats() const { return stats_; }

    std::size_t memory_bytes() const {
        return nodes_.capacity() * sizeof(KdNode) + refs_.capacity() * sizeof(std::uint32_t);
    }

    template <class Visit>
    void for_each_node(Visit&& visit) const {
        for_each_kd_node(nodes_, bounds_, visit);
    }

private:
    std::size_t boxes_ = 0;
    BBox3f bounds_;
    std::vector<KdNode> nodes_;
    std::vector<std::uint32_t> refs_;
    KdTreeStats stats_;
};

}  // namespace kdcast
