// Building the two-level tree (instance_tree.hpp): transforms checked, world boxes from each mesh's
// cover boxes, the top level from the same sweep builder as every KdTree (binned: see top_bins).
#include "kdcast/instance_tree.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <unordered_set>

#include "kdcast/parallel.hpp"

namespace kdcast {

namespace {

std::string instance_name(std::size_t i) { return "instance_matrix[" + std::to_string(i) + "]"; }

// Refuses what cannot be inverted, or not well enough for float32 rays.
void check_transform(std::size_t i, const Affine3& a) {
    for (double x : a.m) {
        if (std::isnan(x)) throw std::invalid_argument(instance_name(i) + " has a NaN entry");
        if (!std::isfinite(x)) throw std::invalid_argument(instance_name(i) + " has an infinite entry");
    }
    if (a.determinant() == 0.0)
        throw std::invalid_argument(instance_name(i) + " is singular (its 3x3 part has determinant 0): it flattens "
                                                       "the mesh, so no ray can enter it through the inverse");
    if (!(a.independence() >= InstanceTree::min_independence))
        throw std::invalid_argument(instance_name(i) + " is nearly singular (its 3x3 part's columns are within 1e-9 of "
                                                       "dependent): the inverse would lose every digit of float32");
}

// Boxes covering every triangle of `tree`: per node at depth `depth` (or shallower leaf), the union
// of its leaves' triangle boxes clipped to their voxels. Every point of a triangle with area lies in
// a leaf that references it (references are only dropped where the triangle misses the voxel), so
// their union holds all that a ray can hit.
std::vector<BBox3d> cover_boxes(const KdTree& tree, int depth) {
    std::vector<BBox3d> cover;
    const Mesh& mesh = tree.mesh();
    tree.for_each_node([&](std::uint32_t index, const BBox3f& voxel, int node_depth) {
        const KdNode& n = tree.nodes()[index];
        // Pre-order: a cut node comes right before the leaves under it.
        if (node_depth <= depth && (node_depth == depth || n.is_leaf())) cover.emplace_back();
        if (!n.is_leaf()) return;
        BBox3f leaf;
        for (std::uint32_t k = 0; k < n.ref_count(); ++k) leaf.extend(mesh.triangle_bounds(tree.refs()[n.first_ref() + k]));
        leaf = leaf.intersection(voxel);
        if (!leaf.empty()) cover.back().extend(BBox3d(Vec3d(leaf.lower), Vec3d(leaf.upper)));
    });
    cover.erase(std::remove_if(cover.begin(), cover.end(), [](const BBox3d& b) { return b.empty(); }), cover.end());
    return cover;
}

float round_down(double x) {
    float f = float(x);
    return double(f) > x ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float round_up(double x) {
    float f = float(x);
    return double(f) < x ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}

// The world box of a mesh under `to_world`, from its cover boxes; conservative in float.
BBox3f mapped_box(const std::vector<BBox3d>& cover, const Affine3& to_world) {
    BBox3d b;
    for (const BBox3d& c : cover) b.extend(to_world.box(c));
    if (b.empty()) return BBox3f();
    // The map rounds a few double ulps; cover that before rounding outward to float.
    const double pad = 1e-14 * std::max(max_component(abs(b.lower)), max_component(abs(b.upper)));
    BBox3f r;
    for (int k = 0; k < 3; ++k) {
        r.lower[k] = round_down(b.lower[k] - pad);
        r.upper[k] = round_up(b.upper[k] + pad);
    }
    return r;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

ObjectRay::ObjectRay(const Affine3& to_object, const Ray& world, float base_t, float t_upper, bool any_hit)
    : base(base_t) {
    Vec3d d = to_object.vector(Vec3d(world.direction));
    const Vec3d o = to_object.point(Vec3d(world.origin)) + d * base;
    // A direction far from unit size (a tiny or huge instance scale) is scaled back by a power of
    // two, which every float operation of the traversal and the triangle test carries exactly.
    int exponent = 0;
    std::frexp(max_component(abs(d)), &exponent);
    if (exponent > 60 || exponent < -60) {
        scale = std::ldexp(1.0, 1 - exponent);  // largest component in [1, 2); t_local = t' * scale
        d = d * scale;
    }
    ray.origin = Vec3f(o);
    ray.direction = Vec3f(d);
    ray.tmin = round_up((double(world.tmin) - base) / scale);
    const double upper = (double(t_upper) - base) / scale;
    ray.tmax = any_hit ? round_down(upper) : round_up(upper);
}

InstanceTree::InstanceTree(std::vector<MeshTree> meshes, std::vector<std::uint32_t> instance_mesh,
                           std::vector<Affine3> to_world, const SweepConfig& config, BuildMonitor* monitor)
    : config_(config) {
    // A top-level leaf tests its instances one at a time (each is a mesh traversal), never in the
    // SIMD blocks leaf_block prices for triangles.
    config_.leaf_block = 1;
    if (to_world.size() != instance_mesh.size())
        throw std::invalid_argument("instance_mesh and instance_matrix must have one row per instance, got " +
                                    std::to_string(instance_mesh.size()) + " and " + std::to_string(to_world.size()));
    for (std::size_t k = 0; k < meshes.size(); ++k)
        if (!meshes[k]) throw std::invalid_argument("meshes[" + std::to_string(k) + "] is not a KdTree");
    for (std::size_t i = 0; i < instance_mesh.size(); ++i)
        if (instance_mesh[i] >= meshes.size())
            throw std::invalid_argument("instance_mesh[" + std::to_string(i) + "] is " + std::to_string(instance_mesh[i]) +
                                        ", outside [0, " + std::to_string(meshes.size()) + ") (one KdTree per mesh)");
    auto shared = std::make_shared<Shared>();
    shared->cover.reserve(meshes.size());
    for (const MeshTree& m : meshes) shared->cover.push_back(cover_boxes(*m, cover_depth));
    shared->meshes = std::move(meshes);
    shared->instance_mesh = std::move(instance_mesh);
    shared_ = std::move(shared);
    place(std::move(to_world), monitor);
}

InstanceTree InstanceTree::moved(std::vector<Affine3> to_world, BuildMonitor* monitor) const {
    if (to_world.size() != instance_count())
        throw std::invalid_argument("instance_matrix must keep one row per instance: " + std::to_string(instance_count()) +
                                    " instances, got " + std::to_string(to_world.size()) +
                                    " (build a new InstanceTree to add or remove instances)");
    InstanceTree t;
    t.shared_ = shared_;
    t.config_ = config_;
    t.place(std::move(to_world), monitor);
    return t;
}

void InstanceTree::place(std::vector<Affine3> to_world, BuildMonitor* monitor) {
    const auto start = std::chrono::steady_clock::now();
    const Shared& s = *shared_;
    const std::size_t n = s.instance_mesh.size();
    for (std::size_t i = 0; i < n; ++i) check_transform(i, to_world[i]);

    records_.resize(n);
    std::vector<BBox3f> boxes(n);
    parallel_for(n, 1024, config_.threads, [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) {
            const std::uint32_t k = s.instance_mesh[i];
            boxes[i] = mapped_box(s.cover[k], to_world[i]);
            records_[i] = Record{to_world[i].inverse(), boxes[i], s.meshes[k].get()};
        }
    });
    world_bounds_ = BBox3f();
    for (std::size_t i = 0; i < n; ++i) {
        const BBox3f& b = boxes[i];
        if (b.empty()) continue;
        if (!(std::max(max_component(abs(b.lower)), max_component(abs(b.upper))) <= float(max_position)))
            throw std::invalid_argument(instance_name(i) + " moves mesh " + std::to_string(s.instance_mesh[i]) +
                                        " beyond +-1e12, the largest position kdcast traces without overflow");
        world_bounds_.extend(b);
    }
    to_world_ = std::move(to_world);
    top_ = SweepBuilder(config_).build_binned(boxes, top_bins, monitor);

    stats_ = InstanceTreeStats();
    stats_.instances = n;
    stats_.meshes = s.meshes.size();
    stats_.top = top_.stats();
    for (std::uint32_t k : s.instance_mesh) stats_.instanced_triangles += s.meshes[k]->mesh().size();
    std::size_t bytes = top_.memory_bytes() + records_.capacity() * sizeof(Record) +
                        to_world_.capacity() * sizeof(Affine3) + s.instance_mesh.capacity() * sizeof(std::uint32_t);
    std::unordered_set<const KdTree*> counted;
    for (std::size_t k = 0; k < s.meshes.size(); ++k) {
        bytes += s.cover[k].capacity() * sizeof(BBox3d);
        if (!counted.insert(s.meshes[k].get()).second) continue;  // the same tree given twice
        stats_.unique_triangles += s.meshes[k]->mesh().size();
        bytes += s.meshes[k]->memory_bytes();
    }
    stats_.memory_bytes = bytes;
    stats_.build_seconds = seconds_since(start);
}

}  // namespace kdcast
