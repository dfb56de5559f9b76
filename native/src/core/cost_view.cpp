// Percentiles, summaries and the colour mapping of the cost view (see cost_view.hpp).
#include "kdcast/cost_view.hpp"

#include <algorithm>
#include <cmath>

#include "kdcast/viridis.hpp"

namespace kdcast {

double percentile(std::vector<double>& values, double q) {
    if (values.empty()) return 0.0;
    const double rank = q / 100.0 * double(values.size() - 1);
    const std::size_t below = std::min(std::size_t(std::floor(rank)), values.size() - 1);
    std::nth_element(values.begin(), values.begin() + std::ptrdiff_t(below), values.end());
    const double low = values[below];
    if (below + 1 >= values.size()) return low;
    // The next rank is the smallest value of the upper part nth_element left behind.
    const double high = *std::min_element(values.begin() + std::ptrdiff_t(below) + 1, values.end());
    const double fraction = rank - double(below);
    // numpy's lerp form, exact at both ends.
    return fraction >= 0.5 ? high - (high - low) * (1.0 - fraction) : low + (high - low) * fraction;
}

CostSummary summarize(std::vector<double> values) {
    CostSummary s;
    s.count = values.size();
    if (values.empty()) return s;
    double sum = 0.0;
    for (double v : values) {
        sum += v;
        s.max = std::max(s.max, v);
    }
    s.mean = sum / double(values.size());
    s.p99 = percentile(values, 99.0);
    return s;
}

CostRange robust_range(std::vector<double> values) {
    CostRange r;
    double largest = 0.0;
    for (double v : values) largest = std::max(largest, v);
    r.high = percentile(values, 99.0);
    if (!(r.high > r.low)) r.high = largest;
    if (!(r.high > r.low)) r.high = r.low + 1.0;
    return r;
}

void cost_colour(double value, const CostRange& range, float* rgb) {
    const std::array<float, 3>& c = viridis((value - range.low) / (range.high - range.low));
    rgb[0] = c[0];
    rgb[1] = c[1];
    rgb[2] = c[2];
}

}  // namespace kdcast
