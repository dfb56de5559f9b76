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
        for (const auto& t : triangles_) corners_.push_back({vertices_[t[0]], vertices_[t[1]], vertices_[t[2]]});
    }

    std::size_t size() const { return triangles_.size(); }
    const std::vector<Vec3f>& vertices() const { return vertices_; }
    const std::vector<std::array<std::uint32_t, 3>>& triangles() const { return triangles_; }
    const TriangleVertices& corners(std::size_t i) const { return corners_[i]; }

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
               corners_.capacity() * sizeof(TriangleVertices);
    }

private:
    std::vector<Vec3f> vertices_;
    std::vector<std::array<std::uint32_t, 3>> triangles_;
    std::vector<TriangleVertices> corners_;
};

}  // namespace kdcast
