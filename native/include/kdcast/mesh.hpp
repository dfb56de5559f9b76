// The triangle soup every accelerator and the renderer share: positions and index triples,
// plus the three corners of each triangle stored contiguously so the hot intersection loop
// reads one cache line per triangle instead of chasing indices.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "kdcast/bbox.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

struct TriangleVertices {
    Vec3f p0, p1, p2;
};

class Mesh {
public:
    Mesh() = default;
    // Indices must already be validated (0 <= i < vertices.size()); the bindings check them.
    Mesh(std::vector<Vec3f> vertices, std::vector<std::array<std::uint32_t, 3>> triangles)
        : vertices_(std::move(vertices)), triangles_(std::move(triangles)) {
        corners_.reserve(triangles_.size());
        degenerate_.reserve(triangles_.size());
        for (const auto& t : triangles_) {
            corners_.push_back({vertices_[t[0]], vertices_[t[1]], vertices_[t[2]]});
            degenerate_.push_back(is_zero_area(corners_.back()));
        }
    }

    std::size_t size() const { return triangles_.size(); }
    const std::vector<Vec3f>& vertices() const { return vertices_; }
    const std::vector<std::array<std::uint32_t, 3>>& triangles() const { return triangles_; }
    const TriangleVertices& corners(std::size_t i) const { return corners_[i]; }
    // Zero-area (collinear or repeated corners) triangles can never be hit; accelerators skip them
    // so rounding in a shear cannot turn one into a spurious hit.
    bool degenerate(std::size_t i) const { return degenerate_[i] != 0; }

    static bool is_zero_area(const TriangleVertices& c) {
        // Differences and products of floats are exact in double, so collinear input gives exactly 0.
        const Vec3d a(c.p0), e1 = Vec3d(c.p1) - a, e2 = Vec3d(c.p2) - a;
        const Vec3d n = cross(e1, e2);
        return n.x == 0.0 && n.y == 0.0 && n.z == 0.0;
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
               corners_.capacity() * sizeof(TriangleVertices) + degenerate_.capacity();
    }

private:
    std::vector<Vec3f> vertices_;
    std::vector<std::array<std::uint32_t, 3>> triangles_;
    std::vector<TriangleVertices> corners_;
    std::vector<std::uint8_t> degenerate_;
};

}  // namespace kdcast
