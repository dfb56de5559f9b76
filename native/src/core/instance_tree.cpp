// Building the two-level tree (instance_tree.hpp): transforms checked, world boxes from each mesh's
// cover boxes, the top level from the same sweep builder as every KdTree (binned: see top_bins).
#include "kdcast/instance_tree.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_set>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include "kdcast/parallel.hpp"

namespace kdcast {

namespace {

std::string instance_name(std::size_t i) { return "instance_matrix[" + std::to_string(i) + "]"; }

// Why `a` cannot place an instance (nullptr: it can): what cannot be inverted, or not well enough
// for float32 rays. The parallel pass asks only whether; the error names the instance and says why.
const char* transform_problem(const Affine3& a) {
    for (double x : a.m) {
        if (std::isnan(x)) return " has a NaN entry";
        if (!std::isfinite(x)) return " has an infinite entry";
    }
    if (a.determinant() == 0.0)
        return " is singular (its 3x3 part has determinant 0): it flattens the mesh, so no ray can enter it "
               "through the inverse";
    if (!(a.independence() >= InstanceTree::min_independence))
        return " is nearly singular (its 3x3 part's columns are within 1e-9 of dependent): the inverse would lose "
               "every digit of float32";
    return nullptr;
}

// Boxes covering every triangle of `tree`: per node at depth `depth` (or shallower leaf), the union
// of its leaves' triangle boxes clipped to their voxels. Every point of a triangle with area lies in
// a leaf that references it (references are only dropped where the triangle misses the voxel), so
// their union holds all that a ray can hit.
std::vector<BBox3f> cover_boxes(const KdTree& tree, int depth) {
    std::vector<BBox3f> cover;
    const Mesh& mesh = tree.mesh();
    tree.for_each_node([&](std::uint32_t index, const BBox3f& voxel, int node_depth) {
        const KdNode& n = tree.nodes()[index];
        // Pre-order: a cut node comes right before the leaves under it.
        if (node_depth <= depth && (node_depth == depth || n.is_leaf())) cover.emplace_back();
        if (!n.is_leaf()) return;
        BBox3f leaf;
        for (std::uint32_t k = 0; k < n.ref_count(); ++k) leaf.extend(mesh.triangle_bounds(tree.refs()[n.first_ref() + k]));
        leaf = leaf.intersection(voxel);
        if (!leaf.empty()) cover.back().extend(leaf);
    });
    cover.erase(std::remove_if(cover.begin(), cover.end(), [](const BBox3f& b) { return b.empty(); }), cover.end());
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

}  // namespace

InstanceTree::Cover InstanceTree::make_cover(const KdTree& tree) {
    Cover c;
    std::vector<BBox3f> boxes = cover_boxes(tree, cover_depth);
    while (!boxes.empty() && boxes.size() % 4 != 0) boxes.push_back(boxes.front());  // no change to a min or max
    for (const BBox3f& b : boxes) {
        for (int a = 0; a < 3; ++a) {
            // The float centre is rounded; the half-extent, rounded up from the farther face,
            // keeps centre -+ half around the box.
            const float centre = float(0.5 * (double(b.lower[a]) + double(b.upper[a])));
            const float half = round_up(std::max(double(b.upper[a]) - centre, centre - double(b.lower[a])));
            c.centre[a].push_back(centre);
            c.half[a].push_back(half);
            c.reach[a] = std::max(c.reach[a], double(std::abs(centre)) + double(half));
        }
    }
    return c;
}

// The world box of a mesh under `to_world`, from its cover boxes (Arvo 1990 per box: the centre
// mapped, the half-extent through |L|), conservative in float. Row r of a mapped box is
// L_r . centre -+ |L_r| . half + t_r: four boxes at a time in float, keeping the smallest and the
// largest of the first two terms; t_r is added once, in double.
BBox3f InstanceTree::world_box_of(const Cover& cover, const Affine3& to_world) {
    const std::size_t n = cover.size();
    if (n == 0) return BBox3f();
    const float* cx = cover.centre[0].data();
    const float* cy = cover.centre[1].data();
    const float* cz = cover.centre[2].data();
    const float* hx = cover.half[0].data();
    const float* hy = cover.half[1].data();
    const float* hz = cover.half[2].data();
    BBox3f r;
    for (int row = 0; row < 3; ++row) {
        const double t = to_world(row, 3);
        const double size = std::abs(to_world(row, 0)) * cover.reach[0] + std::abs(to_world(row, 1)) * cover.reach[1] +
                            std::abs(to_world(row, 2)) * cover.reach[2];
        if (!(size <= float_terms_limit)) {
            // Terms beyond float's range: the same sums in double (a box this far out is refused
            // by place() unless the mesh's points cancel that size, which double then keeps).
            double lo = std::numeric_limits<double>::infinity(), hi = -lo;
            for (std::size_t k = 0; k < n; ++k) {
                double m = 0.0, e = 0.0;
                for (int c = 0; c < 3; ++c) {
                    m += to_world(row, c) * double(cover.centre[c][k]);
                    e += std::abs(to_world(row, c)) * double(cover.half[c][k]);
                }
                lo = std::min(lo, m - e);
                hi = std::max(hi, m + e);
            }
            const double pad = 1e-14 * (size + std::abs(t));
            r.lower[row] = round_down(lo + t - pad);
            r.upper[row] = round_up(hi + t + pad);
            continue;
        }
        const float a0 = float(to_world(row, 0)), a1 = float(to_world(row, 1)), a2 = float(to_world(row, 2));
        const float b0 = std::abs(a0), b1 = std::abs(a1), b2 = std::abs(a2);
        float lo_lanes[4], hi_lanes[4];
#if defined(__SSE2__)
        const __m128 va0 = _mm_set1_ps(a0), va1 = _mm_set1_ps(a1), va2 = _mm_set1_ps(a2);
        const __m128 vb0 = _mm_set1_ps(b0), vb1 = _mm_set1_ps(b1), vb2 = _mm_set1_ps(b2);
        __m128 lo = _mm_set1_ps(std::numeric_limits<float>::infinity()), hi = _mm_sub_ps(_mm_setzero_ps(), lo);
        for (std::size_t k = 0; k < n; k += 4) {
            const __m128 m = _mm_add_ps(_mm_add_ps(_mm_mul_ps(va0, _mm_loadu_ps(cx + k)), _mm_mul_ps(va1, _mm_loadu_ps(cy + k))),
                                        _mm_mul_ps(va2, _mm_loadu_ps(cz + k)));
            const __m128 e = _mm_add_ps(_mm_add_ps(_mm_mul_ps(vb0, _mm_loadu_ps(hx + k)), _mm_mul_ps(vb1, _mm_loadu_ps(hy + k))),
                                        _mm_mul_ps(vb2, _mm_loadu_ps(hz + k)));
            lo = _mm_min_ps(lo, _mm_sub_ps(m, e));
            hi = _mm_max_ps(hi, _mm_add_ps(m, e));
        }
        _mm_storeu_ps(lo_lanes, lo);
        _mm_storeu_ps(hi_lanes, hi);
#else
        for (int j = 0; j < 4; ++j) {
            lo_lanes[j] = std::numeric_limits<float>::infinity();
            hi_lanes[j] = -lo_lanes[j];
        }
        for (std::size_t k = 0; k < n; k += 4) {
            for (int j = 0; j < 4; ++j) {
                const float m = a0 * cx[k + j] + a1 * cy[k + j] + a2 * cz[k + j];
                const float e = b0 * hx[k + j] + b1 * hy[k + j] + b2 * hz[k + j];
                lo_lanes[j] = std::min(lo_lanes[j], m - e);
                hi_lanes[j] = std::max(hi_lanes[j], m + e);
            }
        }
#endif
        const float lo_f = std::min(std::min(lo_lanes[0], lo_lanes[1]), std::min(lo_lanes[2], lo_lanes[3]));
        const float hi_f = std::max(std::max(hi_lanes[0], hi_lanes[1]), std::max(hi_lanes[2], hi_lanes[3]));
        // The rounding of L_r to float and of the float sums above is within 8 float ulps of
        // |L_r| . reach (what each term is at most), so 1e-6 of it (17 ulps) covers it; 1e-14 of
        // |t_r| covers the double sum, and the last term float's underflow (absolute: 2^-149 per
        // product). They bound the terms, not the result, so cancellation (a far translation
        // bringing the mesh back near the origin) cannot hide rounding from them.
        const double pad = 1e-6 * size + 1e-14 * std::abs(t) +
                           1e-37 * (1.0 + cover.reach[0] + cover.reach[1] + cover.reach[2]);
        r.lower[row] = round_down(double(lo_f) + t - pad);
        r.upper[row] = round_up(double(hi_f) + t + pad);
    }
    return r;
}

namespace {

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
    for (const MeshTree& m : meshes) shared->cover.push_back(make_cover(*m));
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
    t.place(std::move(to_world), monitor, this);
    return t;
}

namespace {

// Calls leaf(node) for every leaf of `nodes` that `box` overlaps, by the builder's rule (box_binning.hpp):
// below when lower < plane, above when upper > plane, and both when the box lies in the plane (the
// builder picks one side by cost; either is exact, both needs no cost). No box is lost: a box in a
// node reaches at least one child.
template <class Leaf>
void for_each_leaf_of(const KdNode* nodes, const BBox3f& box, Leaf&& leaf) {
    std::uint32_t stack[KdTree::max_supported_depth + 2];
    int size = 0;
    std::uint32_t index = 0;
    for (;;) {
        const KdNode n = nodes[index];
        if (n.is_leaf()) {
            leaf(index);
            if (size == 0) return;
            index = stack[--size];
            continue;
        }
        const int axis = n.split_axis();
        const float p = n.split_position(), lo = box.lower[axis], hi = box.upper[axis];
        const bool in_plane = lo == p && hi == p;
        const bool below = lo < p || in_plane, above = hi > p || in_plane;
        if (below && above) stack[size++] = n.above_child();
        index = below ? index + 1 : n.above_child();
    }
}

}  // namespace

bool InstanceTree::refit_top(const InstanceTree& previous, const std::vector<BBox3f>& boxes) {
    const BoxTree& old = previous.top_;
    if (old.refs().empty() || old.nodes().empty()) return false;
    // The root cell must hold every box: the traversal clips rays to it. Growing it is exact (every
    // plane stays inside it, and boxes are sent down by the planes alone), by the builder's sliver
    // (root_voxel) on the sides that grow, so a box in the new face still lies inside.
    BBox3f root = old.bounds();
    if (!world_bounds_.empty()) {
        const float pad = 1e-5f * max_component(world_bounds_.upper - world_bounds_.lower);
        constexpr float inf = std::numeric_limits<float>::infinity();
        for (int a = 0; a < 3; ++a) {
            const float lo = world_bounds_.lower[a], hi = world_bounds_.upper[a];
            if (!(lo > root.lower[a])) root.lower[a] = std::min(lo - pad, std::nextafter(lo, -inf));
            if (!(hi < root.upper[a])) root.upper[a] = std::max(hi + pad, std::nextafter(hi, inf));
        }
    }
    // Count pass, prefix sum over the leaves in node order, fill pass (boxes in order, so each
    // leaf's references ascend, as the builder's): one array for all leaves, none per node.
    const KdNode* nodes = old.nodes().data();
    const std::size_t node_count = old.nodes().size();
    std::vector<std::uint32_t> start(node_count + 1, 0);
    for (std::size_t i = 0; i < boxes.size(); ++i)
        if (!boxes[i].empty()) for_each_leaf_of(nodes, boxes[i], [&](std::uint32_t leaf) { ++start[leaf + 1]; });
    for (std::size_t k = 0; k < node_count; ++k) start[k + 1] += start[k];
    if (start[node_count] > std::numeric_limits<std::uint32_t>::max() / 2) return false;
    std::vector<std::uint32_t> refs(start[node_count]);
    std::vector<KdNode> new_nodes(old.nodes());
    for (std::size_t k = 0; k < node_count; ++k) {
        if (!nodes[k].is_leaf()) continue;
        const std::uint32_t count = start[k + 1] - start[k];
        if (count > KdNode::max_index) return false;
        new_nodes[k] = KdNode::leaf(start[k], count);
    }
    for (std::size_t i = 0; i < boxes.size(); ++i)
        if (!boxes[i].empty())
            for_each_leaf_of(nodes, boxes[i], [&](std::uint32_t leaf) { refs[start[leaf]++] = std::uint32_t(i); });
    top_ = BoxTree(boxes.size(), root, std::move(new_nodes), std::move(refs));
    SweepBuilder(config_).refresh_stats(top_);
    return true;
}

void InstanceTree::place(std::vector<Affine3> to_world, BuildMonitor* monitor, const InstanceTree* previous) {
    const auto start = std::chrono::steady_clock::now();
    const Shared& s = *shared_;
    const std::size_t n = s.instance_mesh.size();
    records_.resize(n);
    std::vector<BBox3f> boxes(n);
    // Checked in parallel with the mapping; only when some transform fails does the check run
    // again in order, so the message names the first bad instance, as a serial loop would.
    std::atomic<bool> bad{false};
    parallel_for(n, 1024, config_.threads, [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) {
            if (transform_problem(to_world[i])) {
                bad.store(true, std::memory_order_relaxed);
                continue;
            }
            const std::uint32_t k = s.instance_mesh[i];
            boxes[i] = world_box_of(s.cover[k], to_world[i]);
            records_[i] = Record{to_world[i].inverse(), boxes[i], s.meshes[k].get()};
        }
    });
    if (bad.load())
        for (std::size_t i = 0; i < n; ++i)
            if (const char* problem = transform_problem(to_world[i]))
                throw std::invalid_argument(instance_name(i) + problem);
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
    const char* how = "built";
    if (previous) {
        if (monitor && monitor->cancelled()) throw BuildCancelled();
        how = "rebuilt";
        if (refit_top(*previous, boxes) &&
            top_.stats().sah_cost * area_in_double(top_.bounds()) <= refit_margin * previous->built_sah_cost_) {
            how = "refit";
            built_sah_cost_ = previous->built_sah_cost_;
            if (monitor) monitor->add(1.0);
        }
    }
    if (how != std::string_view("refit")) {
        top_ = SweepBuilder(config_).build_binned(boxes, top_bins, monitor);
        built_sah_cost_ = top_.stats().sah_cost * area_in_double(top_.bounds());
    }

    stats_ = InstanceTreeStats();
    stats_.top_level = how;
    stats_.instances = n;
    stats_.meshes = s.meshes.size();
    stats_.top = top_.stats();
    for (std::uint32_t k : s.instance_mesh) stats_.instanced_triangles += s.meshes[k]->mesh().size();
    std::size_t bytes = top_.memory_bytes() + records_.capacity() * sizeof(Record) +
                        to_world_.capacity() * sizeof(Affine3) + s.instance_mesh.capacity() * sizeof(std::uint32_t);
    std::unordered_set<const KdTree*> counted;
    for (std::size_t k = 0; k < s.meshes.size(); ++k) {
        bytes += s.cover[k].memory_bytes();
        if (!counted.insert(s.meshes[k].get()).second) continue;  // the same tree given twice
        stats_.unique_triangles += s.meshes[k]->mesh().size();
        bytes += s.meshes[k]->memory_bytes();
    }
    stats_.memory_bytes = bytes;
    stats_.build_seconds = seconds_since(start);
}

}  // namespace kdcast
