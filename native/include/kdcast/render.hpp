// The ray-cast preview: one primary ray per pixel through the accelerator, the course's lighting,
// optional shadow rays, rendered in square tiles on worker threads. The same code runs with the
// kd-tree and with the brute-force list, so their images can be compared pixel for pixel.
#pragma once
#include <cstdint>
#include <functional>

#include "kdcast/brute_force.hpp"
#include "kdcast/camera.hpp"
#include "kdcast/cost_view.hpp"
#include "kdcast/kdtree.hpp"
#include "kdcast/ray_counts.hpp"
#include "kdcast/scene.hpp"
#include "kdcast/shading.hpp"

namespace kdcast {

// simple and brdf light the hits; cost colours each pixel by the work its primary ray did in
// the accelerator (cost_view.hpp), hit or miss.
enum class ShadingModel : std::uint8_t { simple, brdf, cost };

// The ray–triangle test every primary and shadow ray uses (triangle.hpp): watertight (default),
// fast (Möller–Trumbore, may leak through shared edges) or float64 (watertight in double, on
// double rays): the speed / accuracy knob of the renderer.
enum class TriangleTest : std::uint8_t { watertight, fast, float64 };

// Where shadow rays start (see shadow_offset_along_light below): scaled (default) moves off the
// surface by a few ulps of the hit's coordinates and along L by 1e-3 (less in small scenes);
// fixed is the course's plain p + 1e-3 L, kept to measure what the scaled offset buys.
enum class ShadowOffset : std::uint8_t { scaled, fixed };

// Pixels x0 <= x < x1, y0 <= y < y1, with y counted from the bottom row.
struct PixelRegion {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    long long pixels() const { return (long long)(x1 - x0) * (long long)(y1 - y0); }
};

struct RenderSettings {
    ShadingModel shading = ShadingModel::simple;
    bool shadows = false;
    // Interpolate the scene's vertex normals; needs Scene::has_vertex_normals().
    bool smooth_normals = false;
    TriangleTest triangle_test = TriangleTest::watertight;
    ShadowOffset shadow_offset = ShadowOffset::scaled;
    Vec3d light_position{0.0, 0.0, 0.0};
    Lighting lighting;
    // All zeros (the default) means the whole image.
    PixelRegion region;
    // Worker threads (<= 0: all cores). 1 renders on exactly one thread.
    int threads = 0;
    // Square tiles keep neighbouring rays on the same tree nodes and balance uneven work.
    int tile_size = 16;
    // Misses and pixels outside the region.
    float background = 0.25f;
    // shading == cost: the counter the colours show, and their range: [cost_low, cost_high], or,
    // with cost_range_automatic, 0 .. the 99th percentile of the region's pixels (robust_range).
    CostMeasure cost = CostMeasure::nodes;
    bool cost_range_automatic = true;
    double cost_low = 0.0, cost_high = 0.0;
};

// What a render traced, per pixel (ray_counts.hpp): the primary ray's nodes, leaves and
// triangle tests, plus its shadow ray's when settings.shadows (the default cost view traces
// none). Caller-owned, width * height entries in the image's order; pixels outside the region
// count 0. A cost render also writes the range its colours used. The counts do not depend on the
// thread count or the SIMD level.
struct PixelCounts {
    RayCounts* pixels = nullptr;
    CostRange range;        // out: the colour map's range of a cost render
    CostWeights weights;    // out: K_T, K_I of CostMeasure::sah (the tree's, or the defaults)
};

// Writes into caller-owned memory: height rows of width RGB float triples, row 0 at the bottom
// (Blender's image.pixels order without alpha).
struct ImageView {
    float* pixels;
    int width, height;
};

// Called on the calling thread about every 40 ms (and once at the end) with the fraction of
// region pixels done; returning false cancels. Exceptions it throws stop the render and propagate.
using ProgressPoll = std::function<bool(double fraction)>;

// Where a shadow ray starts. Off the surface, on the light's side, by about 8 float32 ulps of the
// hit triangle's coordinates (shadow_offset_relative): the hit point itself is computed in double
// from the corners, so what is left to clear is rounding the origin to float32 and the shadow
// ray's own test against that triangle, both a few ulps of those coordinates; this is what keeps
// surfaces far from the origin free of acne. Along L by the course's ε = 1e-3 in scenes of unit
// size or larger, scaled down with scenes smaller than that (a fixed 1e-3 would jump over every
// blocker of a millimetre-sized scene), and never less than the off-surface offset.
constexpr double shadow_offset_along_light = 1e-3;
constexpr double shadow_offset_relative = 1e-6;

// Throws std::invalid_argument when the accelerator was not built from the scene's triangles
// (a different count, or a sampled triangle whose corners differ).
void check_same_geometry(const Scene& scene, const Mesh& accel_mesh);

// Renders the image (everything outside the region is background). Returns false when the poll
// cancelled it; the image is then partly rendered. Throws std::invalid_argument for bad settings.
// With `counts`, also fills in what each pixel's rays cost (the counting traversal; without it
// the uncounted one runs). A cost render counts whether or not `counts` is given.
bool render_image(const Scene& scene, const KdTree& accel, const Camera& camera, const RenderSettings& settings,
                  ImageView image, const ProgressPoll& poll = {}, PixelCounts* counts = nullptr);
bool render_image(const Scene& scene, const BruteForce& accel, const Camera& camera, const RenderSettings& settings,
                  ImageView image, const ProgressPoll& poll = {}, PixelCounts* counts = nullptr);

}  // namespace kdcast
