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
