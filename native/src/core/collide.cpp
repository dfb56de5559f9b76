// Overlap tests and the collision queries over the kd-tree and the brute-force list (collide.hpp).
#include "kdcast/collide.hpp"

#include <algorithm>
#include <atomic>
#include <memory>

#include "kdcast/parallel.hpp"

namespace kdcast {

namespace {

struct Tri {
    Vec3d p, q, r;
    explicit Tri(const TriangleVertices& t) : p(t.p0), q(t.p1), r(t.p2) {}
};

// Six times the signed volume of the tetrahedron (a, b, c, d): which side of plane abc d is
// on, and (as a Plücker product) on which side the line ab passes the directed edge cd.
double orient3d(const Vec3d& a, const Vec3d& b, const Vec3d& c, const Vec3d& d) {
    return dot(a - d, cross(b - d, c - d));
}

struct P2 {
    double x, y;
};

double orient2d(const P2& a, const P2& b, const P2& c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }

bool same_side_or_on(double s1, double s2, double s3) {
    return (s1 >= 0.0 && s2 >= 0.0 && s3 >= 0.0) || (s1 <= 0.0 && s2 <= 0.0 && s3 <= 0.0);
}

bool strictly_one_side(double s1, double s2, double s3) {
    return (s1 > 0.0 && s2 > 0.0 && s3 > 0.0) || (s1 < 0.0 && s2 < 0.0 && s3 < 0.0);
}

// x on the closed segment cd, given that the three are collinear.
bool within_segment(const P2& c, const P2& d, const P2& x) {
    return std::min(c.x, d.x) <= x.x && x.x <= std::max(c.x, d.x) && std::min(c.y, d.y) <= x.y &&
           x.y <= std::max(c.y, d.y);
}

bool segments_intersect_2d(const P2& a, const P2& b, const P2& c, const P2& d) {
    const double d1 = orient2d(c, d, a), d2 = orient2d(c, d, b);
    const double d3 = orient2d(a, b, c), d4 = orient2d(a, b, d);
    if (((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)))
        return true;
    // Touching and collinear overlaps: an endpoint lies on the other segment.
    return (d1 == 0.0 && within_segment(c, d, a)) || (d2 == 0.0 && within_segment(c, d, b)) ||
           (d3 == 0.0 && within_segment(a, b, c)) || (d4 == 0.0 && within_segment(a, b, d));
}

// Segment ab lying in the plane of t: drop the axis the normal is largest along (an affine,
// one-to-one map of the plane) and test in 2D.
bool coplanar_segment_intersects_triangle(const Vec3d& a, const Vec3d& b, const Tri& t) {
    const int drop = max_axis(abs(cross(t.q - t.p, t.r - t.p)));
    const int i = drop == 0 ? 1 : 0, j = drop == 2 ? 1 : 2;
    auto flat = [&](const Vec3d& v) { return P2{v[i], v[j]}; };
    const P2 a2 = flat(a), b2 = flat(b), p2 = flat(t.p), q2 = flat(t.q), r2 = flat(t.r);
    auto inside = [&](const P2& x) {
        return same_side_or_on(orient2d(p2, q2, x), orient2d(q2, r2, x), orient2d(r2, p2, x));
    };
    return inside(a2) || inside(b2) || segments_intersect_2d(a2, b2, p2, q2) ||
           segments_intersect_2d(a2, b2, q2, r2) || segments_intersect_2d(a2, b2, r2, p2);
}

// Closed segment against a non-degenerate closed triangle.
bool segment_intersects_triangle(const Vec3d& a, const Vec3d& b, const Tri& t) {
    const double da = orient3d(t.p, t.q, t.r, a), db = orient3d(t.p, t.q, t.r, b);
    if ((da > 0.0 && db > 0.0) || (da < 0.0 && db < 0.0)) return false;
    if (da == 0.0 && db == 0.0) return coplanar_segment_intersects_triangle(a, b, t);
    // The segment crosses the plane at one point (a zero means an endpoint lies on it). That
    // point is inside the triangle when line ab passes every directed edge on the same side;
    // a zero means it runs through that edge.
    return same_side_or_on(orient3d(a, b, t.p, t.q), orient3d(a, b, t.q, t.r), orient3d(a, b, t.r, t.p));
}

// All three corners of `t` strictly on one side of the plane of `plane`.
bool separated_by_plane(const Tri& plane, const Tri& t) {
    return strictly_one_side(orient3d(plane.p, plane.q, plane.r, t.p), orient3d(plane.p, plane.q, plane.r, t.q),
                             orient3d(plane.p, plane.q, plane.r, t.r));
}

BBox3d bounds_of(const TriangleVertices& t) {
    BBox3d b(Vec3d(t.p0), Vec3d(t.p0));
    b.extend(Vec3d(t.p1));
    b.extend(Vec3d(t.p2));
    return b;
}

bool boxes_overlap(const BBox3d& a, const BBox3d& b) {
    return a.lower.x <= b.upper.x && b.lower.x <= a.upper.x && a.lower.y <= b.upper.y && b.lower.y <= a.upper.y &&
           a.lower.z <= b.upper.z && b.lower.z <= a.upper.z;
}

// A few float ulps of slack: node boxes and split planes are float, the query is double, and
// only the exact test afterwards decides; a slightly larger candidate set costs nothing wrong.
BBox3d widened(const BBox3d& b) {
    const double scale = std::max(max_component(abs(b.lower)), max_component(abs(b.upper)));
    const double eps = 1e-6 * scale + 1e-30;
    return {b.lower - Vec3d(eps, eps, eps), b.upper + Vec3d(eps, eps, eps)};
}

// Scratch reused by one worker across its queries.
struct QueryScratch {
    std::vector<std::uint32_t> stack;
    std::vector<std::uint32_t> candidates;
};

// Every triangle referenced by a leaf whose closed box overlaps `query` (with repeats: a
// triangle may sit in several leaves).
template <class Visit>
void for_each_candidate(const KdTree& tree, const BBox3d& query, QueryScratch& scratch, Visit&& visit) {
    if (tree.nodes().empty()) return;
    const BBox3f& root = tree.bounds();
    if (!boxes_overlap(query, BBox3d(Vec3d(root.lower), Vec3d(root.upper)))) return;
    const std::vector<KdNode>& nodes = tree.nodes();
    const std::uint32_t* refs = tree.refs().data();
    std::vector<std::uint32_t>& stack = scratch.stack;
    stack.clear();
    stack.push_back(0u);
    while (!stack.empty()) {
        const std::uint32_t index = stack.back();
        stack.pop_back();
        const KdNode& node = nodes[index];
        if (node.is_leaf()) {
            const std::uint32_t* leaf = refs + node.first_ref();
            for (std::uint32_t i = 0; i < node.ref_count(); ++i) visit(leaf[i]);
            continue;
        }
        const int axis = node.split_axis();
        const double split = node.split_position();
        if (query.upper[axis] >= split) stack.push_back(node.above_child());
        if (query.lower[axis] <= split) stack.push_back(index + 1);
    }
}

template <class Visit>
void for_each_candidate(const BruteForce& brute, const BBox3d& query, QueryScratch&, Visit&& visit) {
    const Mesh& mesh = brute.mesh();
    for (std::size_t i = 0; i < mesh.size(); ++i)
        if (boxes_overlap(query, bounds_of(mesh.corners(i)))) visit(std::uint32_t(i));
}

bool excluded(const std::vector<std::uint8_t>& exclude, std::uint32_t i) { return !exclude.empty() && exclude[i]; }

// Candidates from the accelerator, deduplicated, each given to the exact test once.
template <class Accel, class Exact>
std::vector<std::int32_t> collide_one(const Accel& accel, const BBox3d& query,
                                      const std::vector<std::uint8_t>& exclude, Exact&& exact) {
    QueryScratch scratch;
    for_each_candidate(accel, widened(query), scratch, [&](std::uint32_t i) {
        if (!excluded(exclude, i)) scratch.candidates.push_back(i);
    });
    std::sort(scratch.candidates.begin(), scratch.candidates.end());
    scratch.candidates.erase(std::unique(scratch.candidates.begin(), scratch.candidates.end()), scratch.candidates.end());
    std::vector<std::int32_t> hits;
    const Mesh& mesh = accel.mesh();
    for (std::uint32_t i : scratch.candidates)
        if (!is_degenerate(mesh.corners(i)) && exact(mesh.corners(i))) hits.push_back(std::int32_t(i));
    return hits;
}

template <class Accel>
std::vector<std::int32_t> collide_many(const Accel& accel, const std::vector<TriangleVertices>& query,
                                       const std::vector<std::uint8_t>& exclude, int threads) {
    const Mesh& mesh = accel.mesh();
    const std::size_t n = mesh.size();
    // One flag per scene triangle: set once found, so later query triangles skip it.
    std::unique_ptr<std::atomic<std::uint8_t>[]> found(new std::atomic<std::uint8_t>[n]());
    parallel_for(query.size(), 16, threads, [&](std::size_t begin, std::size_t end) {
        QueryScratch scratch;
        for (std::size_t q = begin; q < end; ++q) {
            const TriangleVertices& qt = query[q];
            if (is_degenerate(qt)) continue;
            scratch.candidates.clear();
            for_each_candidate(accel, widened(bounds_of(qt)), scratch, [&](std::uint32_t i) {
                if (!excluded(exclude, i) && !found[i].load(std::memory_order_relaxed)) scratch.candidates.push_back(i);
            });
            std::sort(scratch.candidates.begin(), scratch.candidates.end());
            scratch.candidates.erase(std::unique(scratch.candidates.begin(), scratch.candidates.end()),
                                     scratch.candidates.end());
            for (std::uint32_t i : scratch.candidates)
                if (!found[i].load(std::memory_order_relaxed) && triangles_intersect(mesh.corners(i), qt))
                    found[i].store(1, std::memory_order_relaxed);
        }
    });
    std::vector<std::int32_t> hits;
    for (std::size_t i = 0; i < n; ++i)
        if (found[i].load(std::memory_order_relaxed)) hits.push_back(std::int32_t(i));
    return hits;
}

}  // namespace

bool is_degenerate(const TriangleVertices& t) { return Mesh::classify_shape(t) == Mesh::Shape::degenerate; }

bool triangles_intersect(const TriangleVertices& a, const TriangleVertices& b) {
    if (is_degenerate(a) || is_degenerate(b)) return false;
    if (!boxes_overlap(bounds_of(a), bounds_of(b))) return false;
    const Tri ta(a), tb(b);
    if (separated_by_plane(ta, tb) || separated_by_plane(tb, ta)) return false;
    return segment_intersects_triangle(ta.p, ta.q, tb) || segment_intersects_triangle(ta.q, ta.r, tb) ||
           segment_intersects_triangle(ta.r, ta.p, tb) || segment_intersects_triangle(tb.p, tb.q, ta) ||
           segment_intersects_triangle(tb.q, tb.r, ta) || segment_intersects_triangle(tb.r, tb.p, ta);
}

bool triangle_intersects_box(const TriangleVertices& t, const BBox3d& box) {
    const Vec3d c = box.center();
    const Vec3d h = box.extent() * 0.5;
    const Vec3d v[3] = {Vec3d(t.p0) - c, Vec3d(t.p1) - c, Vec3d(t.p2) - c};
    // The box's own axes: the triangle's bounds against the box.
    for (int k = 0; k < 3; ++k) {
        const double lo = std::min({v[0][k], v[1][k], v[2][k]}), hi = std::max({v[0][k], v[1][k], v[2][k]});
        if (lo > h[k] || hi < -h[k]) return false;
    }
    // The triangle's plane against the box's extreme corners along its normal.
    const Vec3d edges[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};
    const Vec3d n = cross(edges[0], edges[1]);
    if (std::abs(dot(n, v[0])) > dot(h, abs(n))) return false;
    // Box axis x triangle edge: the nine remaining candidate separating axes.
    for (int k = 0; k < 3; ++k) {
        Vec3d e(0.0, 0.0, 0.0);
        e[k] = 1.0;
        for (const Vec3d& f : edges) {
            const Vec3d axis = cross(e, f);
            const double p0 = dot(v[0], axis), p1 = dot(v[1], axis), p2 = dot(v[2], axis);
            const double r = dot(h, abs(axis));
            if (std::min({p0, p1, p2}) > r || std::max({p0, p1, p2}) < -r) return false;
        }
    }
    return true;
}

bool triangle_intersects_sphere(const TriangleVertices& t, const Vec3d& center, double radius) {
    // Closest point by Voronoi region: a corner, an edge, or the face. Every distance is compared
    // multiplied out (no division), so a sphere exactly tangent to a triangle with simple
    // coordinates is decided exactly.
    const Vec3d a(t.p0), b(t.p1), c(t.p2);
    const double r2 = radius * radius;
    auto corner_within = [&](const Vec3d& v) {
        const Vec3d d = center - v;
        return dot(d, d) <= r2;
    };
    // Distance to the line through v along e, for a centre whose projection falls inside the edge.
    auto edge_within = [&](const Vec3d& v, const Vec3d& e) {
        const Vec3d d = center - v;
        const double along = dot(d, e), ee = dot(e, e);
        return dot(d, d) * ee - along * along <= r2 * ee;
    };
    const Vec3d ab = b - a, ac = c - a, ap = center - a;
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) return corner_within(a);
    const Vec3d bp = center - b;
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) return corner_within(b);
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return edge_within(a, ab);
    const Vec3d cp = center - c;
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) return corner_within(c);
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return edge_within(a, ac);
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) return edge_within(b, c - b);
    // Over the face: the distance to its plane.
    const Vec3d n = cross(ab, ac);
    const double height = dot(n, ap);
    return height * height <= r2 * dot(n, n);
}

std::vector<std::int32_t> collide_triangles(const KdTree& accel, const std::vector<TriangleVertices>& query,
                                            const std::vector<std::uint8_t>& exclude, int threads) {
    return collide_many(accel, query, exclude, threads);
}
std::vector<std::int32_t> collide_triangles(const BruteForce& accel, const std::vector<TriangleVertices>& query,
                                            const std::vector<std::uint8_t>& exclude, int threads) {
    return collide_many(accel, query, exclude, threads);
}

std::vector<std::int32_t> collide_sphere(const KdTree& accel, const Vec3d& center, double radius,
                                         const std::vector<std::uint8_t>& exclude) {
    const Vec3d r(radius, radius, radius);
    return collide_one(accel, BBox3d(center - r, center + r), exclude,
                       [&](const TriangleVertices& t) { return triangle_intersects_sphere(t, center, radius); });
}
std::vector<std::int32_t> collide_sphere(const BruteForce& accel, const Vec3d& center, double radius,
                                         const std::vector<std::uint8_t>& exclude) {
    const Vec3d r(radius, radius, radius);
    return collide_one(accel, BBox3d(center - r, center + r), exclude,
                       [&](const TriangleVertices& t) { return triangle_intersects_sphere(t, center, radius); });
}

std::vector<std::int32_t> collide_box(const KdTree& accel, const BBox3d& box, const std::vector<std::uint8_t>& exclude) {
    return collide_one(accel, box, exclude, [&](const TriangleVertices& t) { return triangle_intersects_box(t, box); });
}
std::vector<std::int32_t> collide_box(const BruteForce& accel, const BBox3d& box,
                                      const std::vector<std::uint8_t>& exclude) {
    return collide_one(accel, box, exclude, [&](const TriangleVertices& t) { return triangle_intersects_box(t, box); });
}

}  // namespace kdcast
