// Which scene triangles touch a query shape: triangle–triangle, triangle–box and triangle–sphere
// overlap tests (closed sets: touching counts), and the queries that run them over every
// triangle (BruteForce) or only over the kd-tree leaves the query's bounds reach (KdTree).
// Zero-area triangles, on either side, never collide, as they are never hit by rays.
#pragma once
#include <cstdint>
#include <vector>

#include "kdcast/bbox.hpp"
#include "kdcast/brute_force.hpp"
#include "kdcast/kdtree.hpp"
#include "kdcast/mesh.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

// True when the three corners are collinear (exactly, in double): no area, no collision.
bool is_degenerate(const TriangleVertices& t);

// Closed triangle–triangle overlap, in double. Two triangles intersect exactly when an edge of
// one meets the other (their intersection is convex, so its boundary lies on an edge), which
// turns the test into six segment–triangle tests built on orientation predicates; coplanar
// pairs fall back to the same tests in 2D.
bool triangles_intersect(const TriangleVertices& a, const TriangleVertices& b);

// Closed triangle–box overlap: the separating-axis test of Akenine-Möller 2001 (box normals,
// triangle normal, the nine edge cross products), in double.
bool triangle_intersects_box(const TriangleVertices& t, const BBox3d& box);

// Closed triangle–solid-sphere overlap: the closest point of the triangle to the centre
// (Ericson, Real-Time Collision Detection 5.1.5) lies within the radius.
bool triangle_intersects_sphere(const TriangleVertices& t, const Vec3d& center, double radius);

// exclude: empty, or one flag per scene triangle (non-zero: skip it).
// Results are sorted scene-triangle indices without duplicates.
std::vector<std::int32_t> collide_triangles(const KdTree& accel, const std::vector<TriangleVertices>& query,
                                            const std::vector<std::uint8_t>& exclude, int threads);
std::vector<std::int32_t> collide_triangles(const BruteForce& accel, const std::vector<TriangleVertices>& query,
                                            const std::vector<std::uint8_t>& exclude, int threads);

std::vector<std::int32_t> collide_sphere(const KdTree& accel, const Vec3d& center, double radius,
                                         const std::vector<std::uint8_t>& exclude);
std::vector<std::int32_t> collide_sphere(const BruteForce& accel, const Vec3d& center, double radius,
                                         const std::vector<std::uint8_t>& exclude);

std::vector<std::int32_t> collide_box(const KdTree& accel, const BBox3d& box, const std::vector<std::uint8_t>& exclude);
std::vector<std::int32_t> collide_box(const BruteForce& accel, const BBox3d& box,
                                      const std::vector<std::uint8_t>& exclude);

}  // namespace kdcast
