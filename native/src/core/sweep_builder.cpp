// The O(N log^2 N) SAH sweep builder (Wald & Havran 2006, section 4.2), one function per step.
//
// The steps follow in the paper's order: gather_events -> sort_events -> group_events ->
// sweep_axis (inside find_best_split) -> should_terminate -> choose_split_plane ->
// classify_and_clip -> clip_reference, driven by SweepBuilder::build / BuildJob::build_node. Each
// step sits between KDCAST_STEP_BEGIN/END markers so kdcast.sweep_steps() can point a reader at
// the exact lines. The events are packed keys (event_key.hpp); the sort's algorithms live in
// event_sort.cpp.
//
// Only two things about the primitives matter, and a Primitives policy below says them: their
// first bounds (root_references) and the bounds a straddling one keeps in a child's voxel
// (classify_and_clip asks it). Triangles (KdTree) clip with Sutherland-Hodgman (clip_reference);
// boxes (BoxTree, the top level of an InstanceTree) keep box ∩ voxel. Gather reads the
// references' boxes; the other steps see events.
//
// The O(N log N) builder (SweepConfig::algorithm = nlogn, section 5) replaces gather + sort below
// the root by splice_events + add_clipped_events (after classify_and_clip); everything else is
// shared, so both build the same tree. See docs/design.md, "The builder".
#include "kdcast/sweep_builder.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>

#include "box_binning.hpp"
#include "event_key.hpp"
#include "event_sort.hpp"
#include "kdcast/parallel.hpp"
#include "kdcast/triangle.hpp"
#include "rank_sort.hpp"

#ifndef KDCAST_SOURCE_PATH
#define KDCAST_SOURCE_PATH __FILE__
#endif

// The markers record line numbers at compile time; nothing is typed in by hand. Each is written
// as a statement, `KDCAST_STEP_BEGIN(gather);`, so tools that read the source without expanding
// macros (ctags, editors) see the step's functions rather than a function named for the marker.
// sweep_step_locations(), at the end of this file, lists the steps once.
#define KDCAST_STEP_BEGIN(name) [[maybe_unused]] constexpr int step_##name##_first = __LINE__
#define KDCAST_STEP_END(name) [[maybe_unused]] constexpr int step_##name##_last = __LINE__

namespace kdcast {
namespace {

// A primitive reference inside one node: the primitive (a triangle, or a box of a BoxTree) and
// its bounds clipped to the node's voxel.
struct Ref {
    std::uint32_t primitive;
    BBox3f box;
};

// References after a split per reference before it.
inline double split_growth(const SplitCandidate& split, std::size_t n) {
    if (!split.valid() || n == 0) return 1.0;
    return double(split.n_left + split.n_planar + split.n_right) / double(n);
}

struct CostModel {
    double traversal, intersection, empty_bonus;
    std::uint32_t leaf_block;  // triangles one leaf test takes together (SweepConfig::leaf_block)

    // The tests a leaf of n triangles costs: one per block of leaf_block (n for blocks of 1).
    // (Blocks of 1, the top level's, skip the integer division: it is most of a small node's cost.)
    double tests(std::size_t n) const {
        return leaf_block == 1 ? double(n) : double((std::uint64_t(n) + leaf_block - 1) / leaf_block);
    }
    // C_V(p) for N_L / N_R triangles in children of areas sa_left / sa_right (the parent's is sa).
    double split_cost(double sa, double sa_left, double sa_right, std::uint32_t n_left, std::uint32_t n_right) const {
        const double lambda = (n_left == 0 || n_right == 0) ? empty_bonus : 1.0;
        return lambda * (traversal + intersection * (sa_left / sa * tests(n_left) + sa_right / sa * tests(n_right)));
    }
    double leaf_cost(std::size_t n) const { return intersection * tests(n); }
};

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(gather);
// Step 1. One planar event where the clipped bounds have no extent along `axis`, else a start
// and an end event. The bounds were clipped to this node's voxel when the reference was made.
// Writes at `out` and returns the end; `axis` is a template argument so the loop reads the
// coordinate directly instead of through a run-time index.
template <int axis>
inline EventKey* append_events(const BBox3f& box, std::uint32_t ref, EventKey* out) {
    const float lo = axis == 0 ? box.lower.x : axis == 1 ? box.lower.y : box.lower.z;
    const float hi = axis == 0 ? box.upper.x : axis == 1 ? box.upper.y : box.upper.z;
    if (lo == hi) {
        *out++ = make_key(lo, EventType::planar, ref);
    } else {
        *out++ = make_key(lo, EventType::start, ref);
        *out++ = make_key(hi, EventType::end, ref);
    }
    return out;
}

// The events of refs[i] for each i in `which` (all references when `which` is null), numbered i.
template <int axis>
void gather_axis(const std::vector<Ref>& refs, const std::vector<std::uint32_t>* which, EventList& events) {
    const std::size_t n = which ? which->size() : refs.size();
    events.resize(2 * n);  // the most there can be; no zero fill (EventList)
    EventKey* out = events.data();
    if (which) {
        for (const std::uint32_t i : *which) out = append_events<axis>(refs[i].box, i, out);
    } else {
        for (std::uint32_t i = 0; i < n; ++i) out = append_events<axis>(refs[i].box, i, out);
    }
    events.resize(std::size_t(out - events.data()));
}

void gather_events(const std::vector<Ref>& refs, int axis, EventList& events,
                   const std::vector<std::uint32_t>* which = nullptr) {
    if (axis == 0) gather_axis<0>(refs, which, events);
    else if (axis == 1) gather_axis<1>(refs, which, events);
    else gather_axis<2>(refs, which, events);
}
KDCAST_STEP_END(gather);

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(sort);
// Step 2. By position, then type (end < planar < start): the packed key orders exactly so.
// sort_event_keys (event_sort.cpp) picks the algorithm by length: a branch-free rank sort for the
// short lists that make up most of a build's sorts (where the SIMD level has AVX2), std::sort, or
// for long lists a stable radix sort on the position and type bits, which gather's reference
// order makes a sort of the whole key. `rank`: rank_sort_kernel(), asked once per Scratch.
void sort_events(EventList& events, EventList& scratch, RankSort rank) {
    scratch.resize(events.size());
    sort_event_keys(events.data(), events.size(), scratch.data(), rank);
}
KDCAST_STEP_END(sort);

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(group);
// Step 3. Counts the events at the plane position of events[i]: p- ends, p| planars, p+ starts.
// Returns the index of the first event of the next position.
std::size_t group_events(const EventKey* events, std::size_t n_events, std::size_t i, EventGroup& group) {
    const std::uint32_t plane_bits = std::uint32_t(events[i] >> 32);
    // Counted without branches (starts and ends alternate unpredictably) and in a register (a
    // count array in memory makes each event wait for the previous one's store): one add per
    // event to planars (low half) and starts (high half); the ends are the rest of the group.
    static constexpr std::uint64_t increment[4] = {0, 1, std::uint64_t(1) << 32, 0};  // by EventType
    static_assert(int(EventType::end) == 0 && int(EventType::planar) == 1 && int(EventType::start) == 2);
    const std::size_t first = i;
    std::uint64_t planars_starts = 0;
    do {  // events[i] is at the plane: most planes hold one event, counted before any compare
        planars_starts += increment[int(key_type(events[i]))];
        ++i;
    } while (i < n_events && std::uint32_t(events[i] >> 32) == plane_bits);
    const std::uint32_t planars = std::uint32_t(planars_starts), starts = std::uint32_t(planars_starts >> 32);
    const std::uint32_t ends = std::uint32_t(i - first) - planars - starts;
    group = EventGroup{key_position(events[i - 1]), ends, planars, starts};
    return i;
}
KDCAST_STEP_END(group);

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(sweep);
// Step 4. Sweeps one axis keeping N_L, N_P, N_R incrementally and evaluates every candidate plane
// strictly inside the voxel twice: planar triangles on the left, then on the right. Keeps the
// cheapest in `best` (ties: the earlier candidate, so the result never depends on timing).
void sweep_axis(const EventKey* events, std::size_t n_events, std::size_t n_refs, int axis, const BBox3f& voxel,
                const CostModel& cost, SplitCandidate& best, SweepTrace* trace) {
    const double sa = area_in_double(voxel);
    if (!(sa > 0.0)) return;  // a voxel without area has no plane worth testing
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    const double e1 = double(voxel.upper[a1]) - voxel.lower[a1], e2 = double(voxel.upper[a2]) - voxel.lower[a2];
    const double cross_area = e1 * e2, perimeter = e1 + e2;
    const float lower = voxel.lower[axis], upper = voxel.upper[axis];  // read once, not per group
    const double lo = lower, hi = upper;
    std::uint32_t n_left = 0, n_right = std::uint32_t(n_refs);
    EventGroup g;
    for (std::size_t i = 0; i < n_events;) {
        i = group_events(events, n_events, i, g);
        if (trace) trace->groups[axis].push_back(g);
        const std::uint32_t n_planar = g.planars;
        n_right -= g.planars + g.ends;
        if (g.position > lower && g.position < upper) {
            // Both children share the cross-section perpendicular to `axis`.
            const double wl = double(g.position) - lo, wr = hi - double(g.position);
            const double sa_l = 2.0 * (cross_area + wl * perimeter), sa_r = 2.0 * (cross_area + wr * perimeter);
            const double c_left = cost.split_cost(sa, sa_l, sa_r, n_left + n_planar, n_right);
            // Without planar triangles here the two are the same sum: evaluate it once.
            const double c_right = n_planar == 0 ? c_left : cost.split_cost(sa, sa_l, sa_r, n_left, n_right + n_planar);
            if (trace) trace->candidates.push_back({axis, g.position, n_left, n_planar, n_right, c_left, c_right});
            const bool planar_left = c_left <= c_right;
            const double c = planar_left ? c_left : c_right;
            if (!best.valid() || c < best.cost) {
                best.axis = axis;
                best.position = g.position;
                best.side = planar_left ? PlanarSide::left : PlanarSide::right;
                best.cost = c;
                best.n_left = n_left;
                best.n_planar = n_planar;
                best.n_right = n_right;
            }
        }
        n_left += g.starts + g.planars;
    }
}
KDCAST_STEP_END(sweep);

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(terminate);
// Step 5. Split only when the best plane is cheaper than intersecting every triangle here
// (C_V(best) < K_I * N), never below the depth limit, and never when the references along this
// path would outgrow their triangles more than max_duplication times (`growth`: references per
// original triangle after this split, a product along the path), so degenerate input always ends
// with bounded depth and memory.
// Before any of that, a node of at most `leaf_size` references is a leaf without a sweep (0: off);
// build_node then hands should_terminate no candidate.
bool small_enough_for_leaf(std::size_t refs, std::uint32_t leaf_size) { return leaf_size > 0 && refs <= leaf_size; }

bool should_terminate(const SplitCandidate& best, double leaf_cost, int depth, int max_depth, double growth,
                      double max_duplication) {
    return depth >= max_depth || !best.valid() || !(best.cost < leaf_cost) || growth > max_duplication;
}
KDCAST_STEP_END(terminate);

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(split_plane);
// Step 6. The minimum-cost (axis, position, planar side) over the three axes. Ties go to the
// lower axis, so the choice is the same whether the axes were swept in parallel or not.
SplitCandidate choose_split_plane(const SplitCandidate per_axis[3]) {
    SplitCandidate best;
    for (int axis = 0; axis < 3; ++axis)
        if (per_axis[axis].valid() && (!best.valid() || per_axis[axis].cost < best.cost)) best = per_axis[axis];
    return best;
}
KDCAST_STEP_END(split_plane);

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(classify);
// Where classify_and_clip put each of the parent's references, for the O(N log N) builder: the
// references that went to one side unchanged keep their (sorted) events, renumbered; the clipped
// ones get new bounds and so new events.
struct Destinations {
    static constexpr std::uint32_t clipped = 0xffffffffu;
    static constexpr std::uint32_t right_bit = 0x80000000u;
    std::vector<std::uint32_t> of_ref;           // per parent reference: child index | right_bit, or clipped
    std::vector<std::uint32_t> clipped_refs[2];  // per child (left, right): indices of its clipped references
};

// Step 7. Left, right or both: a triangle ending at the plane goes left, one starting at it goes
// right, one lying in it follows the chosen planar side, and a straddling one is clipped to each
// child (step 8: prims.clip_to) and kept only where some of it remains. Both children keep the
// parent's order.
template <class Primitives>
void classify_and_clip(const Primitives& prims, const std::vector<Ref>& refs, const SplitCandidate& split,
                       const BBox3f& left_voxel, const BBox3f& right_voxel, std::vector<Ref>& left,
                       std::vector<Ref>& right, Destinations* dest = nullptr) {
    const int k = split.axis;
    const float p = split.position;
    left.reserve(split.n_left + split.n_planar);
    right.reserve(split.n_right + split.n_planar);
    if (dest) {
        dest->of_ref.resize(refs.size());
        dest->clipped_refs[0].clear();
        dest->clipped_refs[1].clear();
    }
    for (std::uint32_t i = 0; i < refs.size(); ++i) {
        const Ref& r = refs[i];
        const float lo = r.box.lower[k], hi = r.box.upper[k];
        const bool planar = lo == p && hi == p;
        if (planar || hi <= p || lo >= p) {
            const bool to_right = planar ? split.side == PlanarSide::right : lo >= p;
            std::vector<Ref>& side = to_right ? right : left;
            if (dest) dest->of_ref[i] = std::uint32_t(side.size()) | (to_right ? Destinations::right_bit : 0u);
            side.push_back(r);
        } else {
            const BBox3f lb = prims.clip_to(r.primitive, r.box, left_voxel);
            const BBox3f rb = prims.clip_to(r.primitive, r.box, right_voxel);
            if (dest) {
                dest->of_ref[i] = Destinations::clipped;
                if (!lb.empty()) dest->clipped_refs[0].push_back(std::uint32_t(left.size()));
                if (!rb.empty()) dest->clipped_refs[1].push_back(std::uint32_t(right.size()));
            }
            if (!lb.empty()) left.push_back({r.primitive, lb});
            if (!rb.empty()) right.push_back({r.primitive, rb});
        }
    }
}
KDCAST_STEP_END(classify);

// ---------------------------------------------------------------------------------------------
KDCAST_STEP_BEGIN(clip);
// Step 8. The bounds a straddling primitive keeps in each child: for a triangle clip_reference,
// below; for a box, box ∩ voxel (BoxPrimitives).

// Rounds a double box outward to float so it still contains the exact clipped polygon.
BBox3f round_outward(const BBox3d& b) {
    BBox3f r;
    for (int k = 0; k < 3; ++k) {
        float lo = float(b.lower[k]), hi = float(b.upper[k]);
        if (double(lo) > b.lower[k]) lo = std::nextafter(lo, -INFINITY);
        if (double(hi) < b.upper[k]) hi = std::nextafter(hi, INFINITY);
        r.lower[k] = lo;
        r.upper[k] = hi;
    }
    return r;
}

// The bounds of the part of `tri` inside `voxel` (perfect splits), or with clipping off the
// cheaper box-against-voxel intersection. Empty when nothing of the triangle is inside.
BBox3f clip_reference(const TriangleVertices& tri, const BBox3f& ref_box, const BBox3f& voxel, bool clip) {
    const BBox3f region = ref_box.intersection(voxel);
    if (region.empty() || !clip) return region;
    const BBox3d exact = clip_triangle_to_box(tri, BBox3d(Vec3d(region.lower), Vec3d(region.upper)));
    if (exact.empty()) return BBox3f();
    return round_outward(exact).intersection(region);
}

// The builder's primitives, one policy per kind: how many there are, which can be hit at all, their
// bounds at the root and the bounds a reference keeps inside a voxel.
struct TrianglePrimitives {
    const Mesh& mesh;
    bool clip;  // SweepConfig::clip: perfect splits

    std::size_t size() const { return mesh.size(); }
    // Zero-area triangles are never hit (Mesh::degenerate): no reference at all.
    bool usable(std::uint32_t i) const { return !mesh.degenerate(i); }
    BBox3f bounds(std::uint32_t i) const { return mesh.triangle_bounds(i); }
    BBox3f clip_to(std::uint32_t i, const BBox3f& ref_box, const BBox3f& voxel) const {
        return clip_reference(mesh.corners(i), ref_box, voxel, clip);
    }
};

// A box clipped to a voxel is the box ∩ voxel: exact, so SweepConfig::clip changes nothing here.
struct BoxPrimitives {
    const std::vector<BBox3f>& boxes;

    std::size_t size() const { return boxes.size(); }
    bool usable(std::uint32_t i) const { return !boxes[i].empty(); }
    BBox3f bounds(std::uint32_t i) const { return boxes[i]; }
    BBox3f clip_to(std::uint32_t, const BBox3f& ref_box, const BBox3f& voxel) const {
        return ref_box.intersection(voxel);
    }
};
KDCAST_STEP_END(clip);

// ---------------------------------------------------------------------------------------------
// The O(N log N) builder's replacement for gather + sort in the children (section 5): the events
// of references that went to one side unchanged are copied in order (renumbered: the children
// keep the parent's reference order, so the keys stay sorted), the few clipped references' events
// are gathered and sorted on their own, and the two sorted lists are merged. Every list ends up
// exactly as gather + sort would have made it for the child.

void splice_events(const EventKey* parent, std::size_t n, const Destinations& dest, EventKey* left,
                   std::size_t& n_left, EventKey* right, std::size_t& n_right) {
    const std::uint32_t* of_ref = dest.of_ref.data();
    std::size_t l = 0, r = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const EventKey e = parent[i];
        const std::uint32_t d = of_ref[key_ref(e)];
        if (d == Destinations::clipped) continue;
        const EventKey renumbered = (e & ~EventKey(ref_index_mask)) | (d & ref_index_mask);
        if (d & Destinations::right_bit) right[r++] = renumbered;
        else left[l++] = renumbered;
    }
    n_left = l;
    n_right = r;
}

void add_clipped_events(const std::vector<Ref>& refs, const std::vector<std::uint32_t>& clipped, int axis,
                        EventBlock& block, EventList& extra, EventList& scratch, RankSort rank) {
    if (clipped.empty()) return;
    gather_events(refs, axis, extra, &clipped);
    sort_events(extra, scratch, rank);  // `clipped` is in reference order, as the radix sort needs
    merge_sorted(block.axis(axis), block.count[axis], extra);
}

// Nodes and leaf references of one (sub)tree, indices relative to its own arrays.
struct TreeOutput {
    std::vector<KdNode> nodes;
    std::vector<std::uint32_t> refs;

    void append(const TreeOutput& sub) {
        const std::uint32_t node_offset = std::uint32_t(nodes.size()), ref_offset = std::uint32_t(refs.size());
        for (KdNode n : sub.nodes) {
            n.relocate(node_offset, ref_offset);
            nodes.push_back(n);
        }
        refs.insert(refs.end(), sub.refs.begin(), sub.refs.end());
    }
};

// Event buffers one thread reuses from node to node (one set per axis, for parallel sweeps).
struct Scratch {
    EventList events[3];
    EventList sort_buffer[3];
    Destinations destinations;
    BinScratch bins[3];  // the binned search (build_binned), one per axis
    RankSort rank_sort = rank_sort_kernel();  // asked once, not per sort
};

// What one node owns while it waits to be built.
struct NodeRefs {
    std::vector<Ref> refs;
    EventBlock events;  // O(N log N) builder only: each axis' events of `refs`, sorted

    void release() {
        std::vector<Ref>().swap(refs);
        events = EventBlock();
    }
};

// Recursion state shared by every node of one build.
template <class Primitives>
class BuildJob {
public:
    // `bins` > 0: nodes of at least binned_min_refs references try that many binned planes per axis
    // (box_binning.hpp) instead of sweeping every event.
    BuildJob(const Primitives& prims, const SweepConfig& config, int max_depth, BuildMonitor* monitor = nullptr,
             std::uint32_t bins = 0)
        : prims_(prims), config_(config), max_depth_(max_depth), monitor_(monitor), bins_(bins),
          cost_{config.traversal_cost, config.intersection_cost, config.empty_bonus, config.leaf_block},
          presorted_(config.algorithm == BuildAlgorithm::nlogn),
          spare_threads_(resolve_threads(config.threads) - 1) {}

    // The root's events for the O(N log N) builder: the only full gather and sort of the build.
    void sort_root_events(NodeRefs& root, Scratch& scratch) {
        root.events.allocate(root.refs.size());
        for_each_axis(root.refs.size(), [&](int axis) {
            EventList& events = scratch.events[axis];
            gather_events(root.refs, axis, events);
            sort_events(events, scratch.sort_buffer[axis], scratch.rank_sort);
            std::copy(events.begin(), events.end(), root.events.axis(axis));
            root.events.count[axis] = events.size();
        });
    }

    // `share`: this node's part of the whole build, for progress (see BuildMonitor).
    // `growth`: references per original primitive along the path to this node (1 at the root).
    void build_node(NodeRefs& node, const BBox3f& voxel, int depth, double share, double growth,
                    TreeOutput& out, Scratch& scratch) {
        if (monitor_ && monitor_->cancelled()) throw BuildCancelled();
        const std::vector<Ref>& refs = node.refs;
        // A small node skips the sweep; its invalid candidate then makes it a leaf below. So does
        // an empty one (about a quarter of all nodes): without events it has no candidate anyway.
        const SplitCandidate best = refs.empty() || small_enough_for_leaf(refs.size(), config_.leaf_size)
                                        ? SplitCandidate()
                                        : find_best_split(node, voxel, scratch);
        // Clipping can only drop references, so the counts before it bound the children's.
        const double child_growth = growth * split_growth(best, refs.size());
        if (should_terminate(best, cost_.leaf_cost(refs.size()), depth, max_depth_, child_growth,
                             config_.max_duplication)) {
            make_leaf(refs, out);
            if (monitor_) monitor_->add(share);
            return;
        }
        BBox3f left_voxel = voxel, right_voxel = voxel;
        left_voxel.upper[best.axis] = best.position;
        right_voxel.lower[best.axis] = best.position;
        NodeRefs left, right;
        split_node(node, best, left_voxel, right_voxel, left, right, scratch);
        node.release();  // the parent's lists are no longer needed: free them now
        const double children = double(std::max<std::size_t>(left.refs.size() + right.refs.size(), 1));
        const double left_share = share * double(left.refs.size()) / children;
        const double right_share = share - left_share;

        const std::size_t self = out.nodes.size();
        if (self >= KdNode::max_index) throw std::length_error("kd-tree: more than 2^30 nodes");
        out.nodes.push_back(KdNode());
        // Big subtrees go to another thread while one is free; the result is spliced in after
        // the below child, so the node order (and the tree) is the same as a sequential build.
        if (right.refs.size() >= parallel_grain && spare_threads_.take(1) == 1) {
            TreeOutput above;
            fork_join(
                [&] {
                    Scratch worker_scratch;
                    build_node(right, right_voxel, depth + 1, right_share, child_growth, above, worker_scratch);
                },
                [&] { build_node(left, left_voxel, depth + 1, left_share, child_growth, out, scratch); });
            spare_threads_.give(1);
            out.nodes[self] = KdNode::interior(best.axis, best.position, std::uint32_t(out.nodes.size()));
            out.append(above);
        } else {
            build_node(left, left_voxel, depth + 1, left_share, child_growth, out, scratch);
            out.nodes[self] = KdNode::interior(best.axis, best.position, std::uint32_t(out.nodes.size()));
            build_node(right, right_voxel, depth + 1, right_share, child_growth, out, scratch);
        }
    }

    // Gather, sort and sweep each axis (the O(N log N) builder has its events sorted already);
    // big nodes sweep their three axes on spare threads.
    SplitCandidate find_best_split(const NodeRefs& node, const BBox3f& voxel, Scratch& scratch,
                                   SweepTrace* trace = nullptr) {
        const std::vector<Ref>& refs = node.refs;
        SplitCandidate per_axis[3];
        if (bins_ > 0 && !trace && !presorted_ && refs.size() >= binned_min_refs) {
            for_each_axis(refs.size(), [&](int axis) {
                binned_split_axis(refs, axis, voxel, bins_, cost_, scratch.bins[axis], per_axis[axis]);
            });
            return choose_split_plane(per_axis);
        }
        // Below that, the binned build's small nodes get the sweep's own answer without events.
        if (bins_ > 0 && !trace && !presorted_) {
            small_split_axis<0>(refs, voxel, cost_, per_axis[0]);
            small_split_axis<1>(refs, voxel, cost_, per_axis[1]);
            small_split_axis<2>(refs, voxel, cost_, per_axis[2]);
            return choose_split_plane(per_axis);
        }
        auto run_axis = [&](int axis) {
            const EventKey* events = node.events.axis(axis);
            std::size_t n_events = node.events.count[axis];
            if (!presorted_) {
                gather_events(refs, axis, scratch.events[axis]);
                sort_events(scratch.events[axis], scratch.sort_buffer[axis], scratch.rank_sort);
                events = scratch.events[axis].data();
                n_events = scratch.events[axis].size();
            }
            sweep_axis(events, n_events, refs.size(), axis, voxel, cost_, per_axis[axis], trace);
            if (trace) {
                for (std::size_t i = 0; i < n_events; ++i)
                    trace->events[axis].push_back(
                        {key_position(events[i]), refs[key_ref(events[i])].primitive, key_type(events[i])});
            }
        };
        if (trace) {
            for (int axis = 0; axis < 3; ++axis) run_axis(axis);
        } else {
            for_each_axis(refs.size(), run_axis);
        }
        return choose_split_plane(per_axis);
    }

    // Classify and clip into the children; the O(N log N) builder also hands each child its sorted
    // events: the parent's spliced, merged with the clipped references' new ones.
    void split_node(const NodeRefs& node, const SplitCandidate& split, const BBox3f& left_voxel,
                    const BBox3f& right_voxel, NodeRefs& left, NodeRefs& right, Scratch& scratch) {
        if (!presorted_) {
            classify_and_clip(prims_, node.refs, split, left_voxel, right_voxel, left.refs, right.refs);
            return;
        }
        Destinations& dest = scratch.destinations;
        classify_and_clip(prims_, node.refs, split, left_voxel, right_voxel, left.refs, right.refs, &dest);
        left.events.allocate(left.refs.size());
        right.events.allocate(right.refs.size());
        for_each_axis(node.refs.size(), [&](int axis) {
            splice_events(node.events.axis(axis), node.events.count[axis], dest, left.events.axis(axis),
                          left.events.count[axis], right.events.axis(axis), right.events.count[axis]);
            add_clipped_events(left.refs, dest.clipped_refs[0], axis, left.events, scratch.events[axis],
                               scratch.sort_buffer[axis], scratch.rank_sort);
            add_clipped_events(right.refs, dest.clipped_refs[1], axis, right.events, scratch.events[axis],
                               scratch.sort_buffer[axis], scratch.rank_sort);
        });
    }

    const CostModel& cost() const { return cost_; }

private:
    static constexpr std::size_t parallel_grain = 4096;

    // Runs fn(axis) for the three axes, on spare threads when the node is big enough.
    template <class Fn>
    void for_each_axis(std::size_t n_refs, Fn&& fn) {
        const int helpers = n_refs >= parallel_grain ? spare_threads_.take(2) : 0;
        if (helpers > 0) {
            parallel_for(3, 1, helpers + 1, [&](std::size_t b, std::size_t e) {
                for (std::size_t a = b; a < e; ++a) fn(int(a));
            });
            spare_threads_.give(helpers);
        } else {
            for (int axis = 0; axis < 3; ++axis) fn(axis);
        }
    }

    void make_leaf(const std::vector<Ref>& refs, TreeOutput& out) {
        if (out.nodes.size() >= KdNode::max_index) throw std::length_error("kd-tree: more than 2^30 nodes");
        const std::uint32_t first = std::uint32_t(out.refs.size());
        for (const Ref& r : refs) out.refs.push_back(r.primitive);
        out.nodes.push_back(KdNode::leaf(first, std::uint32_t(refs.size())));
    }

    const Primitives& prims_;
    const SweepConfig& config_;
    const int max_depth_;
    BuildMonitor* monitor_;
    const std::uint32_t bins_;
    const CostModel cost_;
    const bool presorted_;  // the O(N log N) builder: nodes arrive with their events sorted
    SpareThreads spare_threads_;  // beyond the calling thread, for subtrees and axes
};

// Root references: every primitive that can be hit (a triangle with area, a non-empty box),
// bounded by its own box.
template <class Primitives>
std::vector<Ref> root_references(const Primitives& prims) {
    std::vector<Ref> refs;
    refs.reserve(prims.size());
    for (std::uint32_t i = 0; i < prims.size(); ++i)
        if (prims.usable(i)) refs.push_back({i, prims.bounds(i)});
    return refs;
}

// The root voxel: the triangles' box grown by a sliver on every side. Geometry lying in a face of
// that box (a ground plane, the walls of a room) then lies strictly inside the voxel, where its
// planar events are split candidates, and the SAH can cut off the empty space above a floor
// instead of carrying the floor's triangles in every tall leaf over it.
BBox3f root_voxel(const std::vector<Ref>& refs) {
    BBox3f b;
    for (const Ref& r : refs) b.extend(r.box);
    const float pad = 1e-5f * max_component(b.upper - b.lower);
    for (int a = 0; a < 3; ++a) {
        // At least one float step, so the growth survives rounding far from the origin.
        b.lower[a] = std::min(b.lower[a] - pad, std::nextafter(b.lower[a], -std::numeric_limits<float>::infinity()));
        b.upper[a] = std::max(b.upper[a] + pad, std::nextafter(b.upper[a], std::numeric_limits<float>::infinity()));
    }
    return b;
}

// KdTree and BoxTree alike; `primitives`: the triangles or boxes it was built over.
template <class Tree>
void compute_stats(Tree& tree, std::size_t primitives, const CostModel& cost) {
    KdTreeStats& s = tree.stats();
    s.triangles = primitives;
    s.nodes = tree.nodes().size();
    s.references = tree.refs().size();
    s.leaves = s.empty_leaves = 0;
    s.min_depth = s.max_depth = 0;
    s.sah_cost = s.expected_nodes = s.expected_tests = 0.0;
    s.traversal_cost = cost.traversal;
    s.intersection_cost = cost.intersection;
    const double root_area = area_in_double(tree.bounds());
    bool first_leaf = true;
    tree.for_each_node([&](std::uint32_t index, const BBox3f& box, int depth) {
        const KdNode& n = tree.nodes()[index];
        const double p = root_area > 0.0 ? area_in_double(box) / root_area : 1.0;
        if (n.is_leaf()) {
            ++s.leaves;
            if (n.ref_count() == 0) ++s.empty_leaves;
            s.min_depth = first_leaf ? depth : std::min(s.min_depth, depth);
            s.max_depth = first_leaf ? depth : std::max(s.max_depth, depth);
            first_leaf = false;
            s.sah_cost += p * cost.leaf_cost(n.ref_count());
            s.expected_tests += p * double(n.ref_count());
        } else {
            s.sah_cost += p * cost.traversal;
            s.expected_nodes += p;
        }
    });
    s.memory_bytes = tree.memory_bytes();
}

void check_config(const SweepConfig& c) {
    using L = SweepLimits;
    auto within = [](float x, float lo, float hi) { return x >= lo && x <= hi; };  // NaN fails
    if (!within(c.traversal_cost, L::min_cost, L::max_cost))
        throw std::invalid_argument("traversal_cost must be a positive finite number");
    if (!within(c.intersection_cost, L::min_cost, L::max_cost))
        throw std::invalid_argument("intersection_cost must be a positive finite number");
    if (!within(c.empty_bonus, L::min_empty_bonus, L::max_empty_bonus))
        throw std::invalid_argument("empty_bonus must be in (0, 1]");
    if (!(c.max_duplication >= L::min_max_duplication))
        throw std::invalid_argument("max_duplication must be >= 1 (inf for no bound)");
    if (c.leaf_size > L::max_leaf_size) throw std::invalid_argument("leaf_size must be at most 2^30");
    if (c.leaf_block < L::min_leaf_block || c.leaf_block > L::max_leaf_block)
        throw std::invalid_argument("leaf_block must be in [1, 2^30]");
}

}  // namespace

int SweepBuilder::default_max_depth(std::size_t triangles) {
    const double n = double(std::max<std::size_t>(triangles, 1));
    return std::min(KdTree::max_supported_depth, int(std::lround(8.0 + 1.3 * std::log2(n))));
}

namespace {

// The build both kinds of tree share: root references and voxel, then the recursion. Fills `out`
// and `bounds`, and returns the cost model the stats are computed with.
template <class Primitives>
CostModel build_nodes(const Primitives& prims, const SweepConfig& config, BuildMonitor* monitor, TreeOutput& out,
                      BBox3f& bounds, std::uint32_t bins = 0) {
    check_config(config);
    if (prims.size() > ref_index_mask) throw std::length_error("kd-tree: at most 2^30 - 1 triangles or instances are supported");
    int max_depth = config.max_depth < 0 ? SweepBuilder::default_max_depth(prims.size()) : config.max_depth;
    max_depth = std::min(max_depth, KdTree::max_supported_depth);

    NodeRefs root;
    root.refs = root_references(prims);
    bounds = root.refs.empty() ? BBox3f(Vec3f(0, 0, 0), Vec3f(0, 0, 0)) : root_voxel(root.refs);
    BuildJob<Primitives> job(prims, config, max_depth, monitor, bins);
    Scratch scratch;
    if (config.algorithm == BuildAlgorithm::nlogn) job.sort_root_events(root, scratch);
    job.build_node(root, bounds, 0, 1.0, 1.0, out, scratch);
    out.nodes.shrink_to_fit();
    out.refs.shrink_to_fit();
    return job.cost();
}

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

KdTree SweepBuilder::build(Mesh mesh, BuildMonitor* monitor) const {
    const auto start = std::chrono::steady_clock::now();
    TreeOutput out;
    BBox3f bounds;
    const CostModel cost = build_nodes(TrianglePrimitives{mesh, config_.clip}, config_, monitor, out, bounds);
    const std::size_t triangles = mesh.size();
    KdTree tree(std::move(mesh), bounds, std::move(out.nodes), std::move(out.refs));
    compute_stats(tree, triangles, cost);
    tree.stats().build_seconds = seconds_since(start);
    return tree;
}

BoxTree SweepBuilder::build(const std::vector<BBox3f>& boxes, BuildMonitor* monitor) const {
    return build_binned(boxes, 0, monitor);
}

BoxTree SweepBuilder::build_binned(const std::vector<BBox3f>& boxes, std::uint32_t bins, BuildMonitor* monitor) const {
    const auto start = std::chrono::steady_clock::now();
    TreeOutput out;
    BBox3f bounds;
    // The binned search gathers no events, so the O(N log N) splice has nothing to hand on; both
    // algorithms build the same tree, so the plain one is used.
    SweepConfig config = config_;
    if (bins > 0) config.algorithm = BuildAlgorithm::nlog2n;
    const CostModel cost = build_nodes(BoxPrimitives{boxes}, config, monitor, out, bounds, bins);
    BoxTree tree(boxes.size(), bounds, std::move(out.nodes), std::move(out.refs));
    compute_stats(tree, boxes.size(), cost);
    tree.stats().build_seconds = seconds_since(start);
    return tree;
}

void SweepBuilder::refresh_stats(BoxTree& tree) const {
    check_config(config_);
    const double seconds = tree.stats().build_seconds;
    compute_stats(tree, tree.size(),
                  CostModel{config_.traversal_cost, config_.intersection_cost, config_.empty_bonus, config_.leaf_block});
    tree.stats().build_seconds = seconds;
}

SweepTrace SweepBuilder::trace(const Mesh& mesh, const BBox3f& voxel) const {
    check_config(config_);
    SweepTrace trace;
    NodeRefs node;
    std::vector<Ref>& refs = node.refs;
    for (std::uint32_t i = 0; i < mesh.size(); ++i) {
        if (mesh.degenerate(i)) continue;
        const BBox3f b = clip_reference(mesh.corners(i), mesh.triangle_bounds(i), voxel, config_.clip);
        if (!b.empty()) refs.push_back({i, b});
    }
    const TrianglePrimitives prims{mesh, config_.clip};
    BuildJob<TrianglePrimitives> job(prims, config_, KdTree::max_supported_depth);
    Scratch scratch;
    if (config_.algorithm == BuildAlgorithm::nlogn) job.sort_root_events(node, scratch);
    trace.best = job.find_best_split(node, voxel, scratch, &trace);
    trace.leaf_cost = job.cost().leaf_cost(refs.size());
    trace.split = !should_terminate(trace.best, trace.leaf_cost, 0, KdTree::max_supported_depth,
                                    split_growth(trace.best, refs.size()), config_.max_duplication);
    return trace;
}

// The steps, in the paper's order: the one list of their names (kdcast.SWEEP_STEPS is read from it).
std::vector<std::tuple<std::string, std::string, int, int>> sweep_step_locations() {
    const std::string file = KDCAST_SOURCE_PATH;
#define KDCAST_STEP(name) {#name, file, step_##name##_first, step_##name##_last}
    return {KDCAST_STEP(gather), KDCAST_STEP(sort), KDCAST_STEP(group), KDCAST_STEP(sweep),
            KDCAST_STEP(terminate), KDCAST_STEP(split_plane), KDCAST_STEP(classify), KDCAST_STEP(clip)};
#undef KDCAST_STEP
}

}  // namespace kdcast
