// The triangle soup every accelerator and the renderer share: positions and index triples,
// plus the three corners of each triangle stored contiguously so the hot intersection loop
// reads one cache line per triangle instead of chasing indices.
#pragma once
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "kdcast/bbox.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

// Largest |coordinate| of a vertex or ray origin. The watertight test multiplies three
// coordinate differences (u * z); keeping positions within 1e12 keeps that product inside float32
// (whose maximum is 3.4e38), so no hit is lost to overflow. float32 spacing is 2^16 there already.
constexpr double max_position = 1e12;
// Smallest largest-component of a ray direction: 1 / direction must stay finite.
constexpr double min_direction = 1e-30;

struct TriangleVertices {
    Vec3f p0, p1, p2;
    // The nine coordinates as one array (p0.x, p0.y, ..., p2.z), for code that picks a
    // coordinate by a run-time axis; the layout is checked below.
    const float* coordinates() const { return &p0.x; }
};
static_assert(sizeof(TriangleVertices) == 9 * sizeof(float) && offsetof(TriangleVertices, p1) == 3 * sizeof(float) &&
                  offsetof(TriangleVertices, p2) == 6 * sizeof(float) && std::is_standard_layout_v<TriangleVertices>,
              "TriangleVertices must be nine packed floats");

class Mesh {
public:
    Mesh() = default;
    // Indices must already be validated (0 <= i < vertices.size()); the bindings check them.
    Mesh(std::vector<Vec3f> vertices, std::vector<std::array<std::uint32_t, 3>> triangles)
        : vertices_(std::move(vertices)), triangles_(std::move(triangles)) {
        corners_.reserve(triangles_.size());
        shape_.reserve(triangles_.size());
        for (const auto& t : triangles_) {
            corners_.push_back({vertices_[t[0]], vertices_[t[1]], vertices_[t[2]]});
            shape_.push_back(std::uint8_t(classify_shape(corners_.back())));
        }
    }

    std::size_t size() const { return triangles_.size(); }
    const std::vector<Vec3f>& vertices() const { return vertices_; }
    const std::vector<std::array<std::uint32_t, 3>>& triangles() const { return triangles_; }
    const TriangleVertices& corners(std::size_t i) const { return corners_[i]; }
    // Zero-area (collinear or repeated corners) triangles can never be hit; accelerators skip them
    // so rounding in a shear cannot turn one into a spurious hit.
    bool degenerate(std::size_t i) const { return shape_[i] == std::uint8_t(Shape::degenerate); }
    // Long and thin (longest edge over 16 times the height): float rounding in a ray test can
    // place its hits outside it, so hits on slivers are checked against their box.
    bool sliver(std::size_t i) const { return shape_[i] == std::uint8_t(Shape::sliver); }

    enum class Shape : std::uint8_t { regular = 0, degenerate = 1, sliver = 2 };
    static Shape classify_shape(const TriangleVertices& c) {
        // Differences and products of floats are exact in double, so collinear input gives exactly 0.
        const Vec3d a(c.p0), e1 = Vec3d(c.p1) - a, e2 = Vec3d(c.p2) - a, e3 = Vec3d(c.p2) - Vec3d(c.p1);
        const Vec3d n = cross(e1, e2);
        const double twice_area_sq = dot(n, n);
        if (twice_area_sq == 0.0) return Shape::degenerate;
        const double longest_sq = std::max(dot(e1, e1), std::max(dot(e2, e2), dot(e3, e3)));
        // height = 2A / L, so L / h > 16  <=>  L^4 > 256 (2A)^2.
        return longest_sq * longest_sq > 256.0 * twice_area_sq ? Shape::sliver : Shape::regular;
    }

    BBox3f triangle_bounds(std::size_t i) const {
        const TriangleVertices& c = corners_[i];
        BBox3f b(c.p0, c.p0);
        b.extend(c.p1);
        b.extend(c.p2);
        return b;
    }
    BBox3f bounds() const {
        BBox3f b;
        for (const auto& c : corners_) { b.extend(c.p0); b.extend(c.p1); b.extend(c.p2); }
        return b;
    }
    std::size_t memory_bytes() const {
        return vertices_.capacity() * sizeof(Vec3f) + triangles_.capacity() * sizeof(triangles_[0]) +
               corners_.capacity() * sizeof(TriangleVertices) + shape_.capacity();
    }

private:
    std::vector<Vec3f> vertices_;
    std::vector<std::array<std::uint32_t, 3>> triangles_;
    std::vector<TriangleVertices> corners_;
    std::vector<std::uint8_t> shape_;
};

}  // namespace kdcast
