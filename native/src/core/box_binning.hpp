// Binned SAH split search for the top level of an InstanceTree (boxes only), the fast path of
// InstanceTree::update(). The sweep (sweep_builder.cpp) gathers and sorts 2N events per axis and
// node; at the top levels of 10,000 instances those sorts are most of an update. Here each axis
// gets `bins` equally spaced candidate planes (plus the two planes that cut off the node's empty
// space exactly, which the empty bonus rewards), and one pass over the references counts, per
// plane, the references that go left and right with the sweep's own classification:
//   left  iff lower < p  (or the box lies in p and the planar side is left)
//   right iff upper > p  (or the box lies in p and the planar side is right)
// so the counts are exactly those classify_and_clip produces, and no box is ever lost: the split
// only changes which planes are tried, never which references a child gets.
//
// Nodes of fewer than binned_min_refs references (most of a top level's nodes: an instance or two
// in a corner of space the empty bonus cuts off) take small_split_axis instead: the sweep's exact
// search, every face a candidate, without its event keys, sort and grouping, whose fixed cost
// per node is most of the work when a node holds two or three boxes.
#pragma once
#include <algorithm>
#include <cstdint>
#include <vector>

#include "kdcast/bbox.hpp"
#include "kdcast/sweep_builder.hpp"

namespace kdcast {

// Nodes of at least this many references take the binned search (below it, the exact search of
// small_split_axis is as cheap).
constexpr std::uint32_t binned_min_refs = 16;

// Reusable per-thread buffers of the binned search.
struct BinScratch {
    std::vector<float> planes;
    std::vector<std::uint32_t> below, above, planar;  // per bucket; see binned_split_axis
};

// The SAH price of planes across one voxel on one axis, as sweep_axis computes it: offer() prices
// plane p with its counts on both planar sides (the planar boxes go to the cheaper one, left on a
// tie) and keeps it in `best` when strictly cheaper than what `best` holds (ties: the earlier plane).
template <class Cost>
struct PlaneCosts {
    const Cost& cost;
    int axis;
    double sa, cross_area, perimeter, lower, upper;

    PlaneCosts(const Cost& cost_model, int split_axis, const BBox3f& voxel, double area)
        : cost(cost_model), axis(split_axis), sa(area), lower(voxel.lower[split_axis]),
          upper(voxel.upper[split_axis]) {
        const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
        const double e1 = double(voxel.upper[a1]) - voxel.lower[a1], e2 = double(voxel.upper[a2]) - voxel.lower[a2];
        cross_area = e1 * e2;
        perimeter = e1 + e2;
    }

    void offer(float p, std::uint32_t n_left, std::uint32_t n_planar, std::uint32_t n_right,
               SplitCandidate& best) const {
        const double wl = double(p) - lower, wr = upper - double(p);
        const double sa_l = 2.0 * (cross_area + wl * perimeter), sa_r = 2.0 * (cross_area + wr * perimeter);
        const double c_left = cost.split_cost(sa, sa_l, sa_r, n_left + n_planar, n_right);
        const double c_right = n_planar == 0 ? c_left : cost.split_cost(sa, sa_l, sa_r, n_left, n_right + n_planar);
        const bool planar_left = c_left <= c_right;
        const double c = planar_left ? c_left : c_right;
        if (!best.valid() || c < best.cost) {
            best.axis = axis;
            best.position = p;
            best.side = planar_left ? PlanarSide::left : PlanarSide::right;
            best.cost = c;
            best.n_left = n_left;
            best.n_planar = n_planar;
            best.n_right = n_right;
        }
    }
};

// The distinct float planes strictly inside (lower, upper): `bins` - 1 equally spaced ones and the
// references' tight bounds `lo_min`, `hi_max` along the axis; sorted ascending. Returns whether
// lo_min was added (it lies at or below every face, so it shifts every face's plane index by one).
inline bool candidate_planes(float lower, float upper, std::uint32_t bins, float lo_min, float hi_max,
                             std::vector<float>& planes) {
    planes.clear();
    const double extent = double(upper) - double(lower);
    // Rounding a rising sequence to float keeps it sorted (ties at worst): no sort needed.
    for (std::uint32_t j = 1; j < bins; ++j) {
        const float p = float(double(lower) + extent * j / bins);
        if (p > lower && p < upper && (planes.empty() || p > planes.back())) planes.push_back(p);
    }
    bool added_lo = false;
    for (const float p : {lo_min, hi_max}) {
        if (!(p > lower && p < upper)) continue;
        const auto at = std::lower_bound(planes.begin(), planes.end(), p);
        if (at == planes.end() || *at != p) {
            planes.insert(at, p);
            added_lo = added_lo || p == lo_min;
        }
    }
    return added_lo;
}

// Index of the first plane > v (planes sorted): the guess from equal spacing (`offset`: planes
// known to lie below v besides the equally spaced ones), fixed by comparing with the actual float
// planes, so the count is exact whatever the rounding; a good guess makes the fix-up branches
// predictable.
inline std::uint32_t planes_at_or_below(const std::vector<float>& planes, float v, float lower, double scale,
                                        double offset) {
    const std::uint32_t m = std::uint32_t(planes.size());
    double guess = (double(v) - double(lower)) * scale + offset;
    std::uint32_t s = guess <= 0.0 ? 0u : guess >= double(m) ? m : std::uint32_t(guess);
    while (s < m && planes[s] <= v) ++s;
    while (s > 0 && planes[s - 1] > v) --s;
    return s;
}

// The cheapest plane on `axis` for refs (anything with a `.box`: the references clipped to the
// voxel), in `best` if cheaper than what it holds; evaluated as sweep_axis does (both planar
// sides, ties to the earlier plane).
template <class Refs, class Cost>
void binned_split_axis(const Refs& refs, int axis, const BBox3f& voxel, std::uint32_t bins, const Cost& cost,
                       BinScratch& s, SplitCandidate& best) {
    const double sa = area_in_double(voxel);
    if (!(sa > 0.0) || refs.empty()) return;
    const float lower = voxel.lower[axis], upper = voxel.upper[axis];
    float lo_min = upper, hi_max = lower;
    for (const auto& r : refs) {
        lo_min = std::min(lo_min, r.box.lower[axis]);
        hi_max = std::max(hi_max, r.box.upper[axis]);
    }
    // lo_min lies at or below every face: when it is a plane of its own, every count is one more.
    const double offset = candidate_planes(lower, upper, bins, lo_min, hi_max, s.planes) ? 1.0 : 0.0;
    const std::uint32_t m = std::uint32_t(s.planes.size());
    if (m == 0) return;
    // below[k]: references whose lower bound has exactly k planes at or below it (lower < planes[j]
    // for j >= k); above[k]: references whose upper bound has exactly k planes below it
    // (upper > planes[j] for j < k); planar[j]: references lying in planes[j].
    s.below.assign(m + 1, 0);
    s.above.assign(m + 1, 0);
    s.planar.assign(m, 0);
    const double scale = double(bins) / (double(upper) - double(lower));
    for (const auto& r : refs) {
        const float lo = r.box.lower[axis], hi = r.box.upper[axis];
        const std::uint32_t k = planes_at_or_below(s.planes, lo, lower, scale, offset);
        ++s.below[k];
        if (lo == hi) {
            if (k > 0 && s.planes[k - 1] == lo) ++s.planar[k - 1];
            // planes strictly below hi: those at or below it, less one lying at it
            ++s.above[k > 0 && s.planes[k - 1] == hi ? k - 1 : k];
        } else {
            std::uint32_t t = planes_at_or_below(s.planes, hi, lower, scale, offset);
            if (t > 0 && s.planes[t - 1] == hi) --t;
            ++s.above[t];
        }
    }
    const PlaneCosts<Cost> price(cost, axis, voxel, sa);
    // n_right for plane j: above[k] for k > j; start from all and peel off as j grows.
    std::uint32_t n_left = 0, n_right = 0;
    for (std::uint32_t k = 1; k <= m; ++k) n_right += s.above[k];
    for (std::uint32_t j = 0; j < m; ++j) {
        n_left += s.below[j];  // lower bound below planes[j]: k <= j
        // A box lying in planes[j] is in neither count (its k > j, its t <= j): planar only.
        price.offer(s.planes[j], n_left, s.planar[j], n_right, best);
        n_right -= s.above[j + 1];  // upper bound above planes[j] but not above planes[j + 1]
    }
}

// Sorts a few floats ascending (a small node's faces) into `out`. Two, the common case, without a
// branch; more by insertion.
inline void sort_few(const float* in, std::uint32_t n, float* out) {
    if (n == 2) {
        out[0] = std::min(in[0], in[1]);
        out[1] = std::max(in[0], in[1]);
        return;
    }
    for (std::uint32_t i = 0; i < n; ++i) {
        const float x = in[i];
        std::uint32_t j = i;
        for (; j > 0 && out[j - 1] > x; --j) out[j] = out[j - 1];
        out[j] = x;
    }
}

// The cheapest plane on `axis` for a small node (refs.size() < binned_min_refs), in `best` if cheaper
// than what it holds: what sweep_axis finds from the node's events, the same candidates (every
// distinct face strictly inside the voxel, -0 and +0 one plane), counts (left: lower face below
// the plane; right: upper face above it; planar: a box lying in it), costs in the same arithmetic
// and the same tie-break (the lower plane), so the tree is the sweep's, node for node. The faces
// are sorted per side and walked together instead of being packed into sorted events; `axis` is a
// template argument so they are read without a run-time index (as gather_axis).
template <int axis, class Refs, class Cost>
void small_split_axis(const Refs& refs, const BBox3f& voxel, const Cost& cost, SplitCandidate& best) {
    const std::uint32_t n = std::uint32_t(refs.size());
    const double sa = area_in_double(voxel);
    if (!(sa > 0.0) || n == 0 || n >= binned_min_refs) return;  // find_best_split sends no bigger node
    const PlaneCosts<Cost> price(cost, axis, voxel, sa);
    const float lower = voxel.lower[axis], upper = voxel.upper[axis];
    // The sweep's candidates: planes strictly inside the voxel.
    auto offer = [&](float p, std::uint32_t n_left, std::uint32_t n_planar, std::uint32_t n_right) {
        if (p > lower && p < upper) price.offer(p, n_left, n_planar, n_right, best);
    };
    if (n == 1) {  // a third of a top level's nodes: one box, its two faces (one if it is flat)
        const float l = refs[0].box.lower[axis] + 0.0f, h = refs[0].box.upper[axis] + 0.0f;
        if (l == h) {
            offer(l, 0, 1, 0);
        } else {
            offer(l, 0, 0, 1);
            offer(h, 1, 0, 0);
        }
        return;
    }
    float faces[3][binned_min_refs], lo[binned_min_refs], hi[binned_min_refs], planar[binned_min_refs];
    std::uint32_t n_planars = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
        faces[0][i] = refs[i].box.lower[axis] + 0.0f;  // + 0: -0 becomes +0, as the sweep's keys
        faces[1][i] = refs[i].box.upper[axis] + 0.0f;
        faces[2][n_planars] = faces[0][i];
        n_planars += faces[0][i] == faces[1][i];
    }
    sort_few(faces[0], n, lo);
    sort_few(faces[1], n, hi);
    sort_few(faces[2], n_planars, planar);
    // i: lower faces below p (n_left); j: upper faces below p; q: planar boxes below p.
    std::uint32_t i = 0, j = 0, q = 0;
    while (i < n || j < n) {
        const float p = j >= n || (i < n && lo[i] < hi[j]) ? lo[i] : hi[j];
        std::uint32_t j_end = j;
        while (j_end < n && hi[j_end] == p) ++j_end;
        std::uint32_t q_end = q;
        while (q_end < n_planars && planar[q_end] == p) ++q_end;
        offer(p, i, q_end - q, n - j_end);
        while (i < n && lo[i] == p) ++i;
        j = j_end;
        q = q_end;
    }
}

}  // namespace kdcast
