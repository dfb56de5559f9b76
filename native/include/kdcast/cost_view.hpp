// The renderer's cost view: each pixel's traversal counters (ray_counts.hpp) as one number, and
// that number through the viridis colour map (viridis.hpp) over a range the caller gives or a
// robust one (0 .. the 99th percentile, so a few pathological rays do not wash out the picture).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "kdcast/ray_counts.hpp"

namespace kdcast {

// What the cost view shows: interior nodes, leaves, triangle tests, or the SAH's own measure
// K_T * nodes + K_I * tests, the quantity the builder minimised.
enum class CostMeasure : std::uint8_t { nodes, leaves, tests, sah };

struct CostWeights {
    double traversal = 0.0, intersection = 0.0;  // K_T, K_I (used by CostMeasure::sah only)
};

inline double cost_value(CostMeasure measure, const RayCounts& c, const CostWeights& w) {
    switch (measure) {
        case CostMeasure::nodes: return double(c.nodes);
        case CostMeasure::leaves: return double(c.leaves);
        case CostMeasure::tests: return double(c.tests);
        default: return w.traversal * double(c.nodes) + w.intersection * double(c.tests);
    }
}

// The q-th percentile of `values` (0 <= q <= 100) with linear interpolation between the two
// nearest ranks, as numpy.percentile's default computes it; 0 for no values. Reorders `values`.
double percentile(std::vector<double>& values, double q);

// Mean, 99th percentile and maximum of a set of per-pixel values.
struct CostSummary {
    std::size_t count = 0;
    double mean = 0.0, p99 = 0.0, max = 0.0;
};
CostSummary summarize(std::vector<double> values);

// The colour map's range: [low, high]. automatic: low 0 and high the 99th percentile of the
// values (their maximum when that is 0, and 1 when every value is 0, so the range never collapses).
struct CostRange {
    double low = 0.0, high = 0.0;
};
CostRange robust_range(std::vector<double> values);

// RGB in [0, 1] (sRGB-encoded, display-ready) of `value` on [range.low, range.high]: values past
// either end take the end's colour.
void cost_colour(double value, const CostRange& range, float* rgb);

}  // namespace kdcast
