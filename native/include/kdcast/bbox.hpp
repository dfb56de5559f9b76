// Axis-aligned boxes: node voxels and clipped triangle bounds.
#pragma once
#include <limits>

#include "kdcast/vec.hpp"

namespace kdcast {

template <class T>
struct BBox3 {
    Vec3<T> lower{std::numeric_limits<T>::infinity(), std::numeric_limits<T>::infinity(),
                  std::numeric_limits<T>::infinity()};
    Vec3<T> upper{-std::numeric_limits<T>::infinity(), -std::numeric_limits<T>::infinity(),
                  -std::numeric_limits<T>::infinity()};

    constexpr BBox3() = default;
    constexpr BBox3(const Vec3<T>& lo, const Vec3<T>& hi) : lower(lo), upper(hi) {}

    bool empty() const { return lower.x > upper.x || lower.y > upper.y || lower.z > upper.z; }
    void extend(const Vec3<T>& p) { lower = min(lower, p); upper = max(upper, p); }
    void extend(const BBox3& b) { lower = min(lower, b.lower); upper = max(upper, b.upper); }
    Vec3<T> extent() const { return upper - lower; }
    Vec3<T> center() const { return (lower + upper) * T(0.5); }
    // Surface area; zero-thickness boxes (flat scenes) keep a meaningful area.
    T surface_area() const {
        if (empty()) return T(0);
        Vec3<T> e = extent();
        return T(2) * (e.x * e.y + e.y * e.z + e.z * e.x);
    }
    BBox3 intersection(const BBox3& b) const { return {max(lower, b.lower), min(upper, b.upper)}; }
};

using BBox3f = BBox3<float>;
using BBox3d = BBox3<double>;

// A float box's surface area in double, in one fixed order of operations: the builder's sweep,
// its binned search and the instance tree's refit price planes by it, so they agree to the bit.
// (No empty check: voxels and root cells are never empty.)
inline double area_in_double(const BBox3f& b) {
    const double dx = double(b.upper.x) - b.lower.x, dy = double(b.upper.y) - b.lower.y,
                 dz = double(b.upper.z) - b.lower.z;
    return 2.0 * (dx * dy + dy * dz + dz * dx);
}

}  // namespace kdcast
