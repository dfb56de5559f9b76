// Tiles, threads, progress and the per-pixel shading of the ray-cast preview (see render.hpp).
#include "kdcast/render.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "kdcast/packet_traversal.hpp"
#include "kdcast/parallel.hpp"
#include "kdcast/sweep_builder.hpp"

namespace kdcast {

void check_same_geometry(const Scene& scene, const Mesh& accel_mesh) {
    const Mesh& mesh = scene.mesh();
    if (mesh.size() != accel_mesh.size() || mesh.vertices().size() != accel_mesh.vertices().size())
        throw std::invalid_argument("accel was built from " + std::to_string(accel_mesh.vertices().size()) +
                                    " vertices and " + std::to_string(accel_mesh.size()) +
                                    " triangles, the scene has " + std::to_string(mesh.vertices().size()) +
                                    " and " + std::to_string(mesh.size()) + "; build both from the same arrays");
    // A full comparison would cost more than a small preview frame; a spread of samples catches
    // a tree built from another mesh of the same size.
    const std::size_t n = mesh.size();
    const std::size_t samples = std::min<std::size_t>(n, 257);
    for (std::size_t k = 0; k < samples; ++k) {
        const std::size_t i = samples == 1 ? 0 : k * (n - 1) / (samples - 1);
        const TriangleVertices &a = mesh.corners(i), &b = accel_mesh.corners(i);
        const bool same = a.p0.x == b.p0.x && a.p0.y == b.p0.y && a.p0.z == b.p0.z && a.p1.x == b.p1.x &&
                          a.p1.y == b.p1.y && a.p1.z == b.p1.z && a.p2.x == b.p2.x && a.p2.y == b.p2.y &&
                          a.p2.z == b.p2.z;
        if (!same)
            throw std::invalid_argument("accel and scene differ at triangle " + std::to_string(i) +
                                        "; build both from the same arrays");
    }
}

namespace {

template <class Test>
class PixelShader {
public:
    PixelShader(const Scene& scene, const RenderSettings& settings) : scene_(scene), settings_(settings) {}

    using Real = typename Test::Real;

    // What shading a hit needs, split at the one question the kd-tree answers: is the light
    // visible? The renderer traces the shadow rays of a whole pixel block together (packets).
    struct Surface {
        const Material* material = nullptr;
        Vec3d n, l, v;
        bool wants_shadow_ray = false;  // false: the light's visibility does not change the colour
        RayT<Real> shadow_ray;
    };

    Surface prepare(const RayT<Real>& ray, const HitT<Real>& hit) const {
        Surface s;
        const std::size_t tri = std::size_t(hit.triangle);
        s.material = &scene_.material_of(tri);
        const Vec3d p = scene_.point_on(tri, double(hit.u), double(hit.v));
        const Vec3d to_light = settings_.light_position - p;
        const double light_distance = length(to_light);
        // A light exactly on the surface lights nothing in particular; keep the ambient term.
        s.l = light_distance > 0.0 ? to_light / light_distance : Vec3d(0.0, 0.0, 0.0);
        s.n = settings_.smooth_normals ? scene_.shading_normal(tri, double(hit.u), double(hit.v))
                                       : Vec3d(scene_.geometric_normal(tri));
        if (settings_.shading == ShadingModel::brdf) {
            s.v = -Vec3d(ray.direction);
            if (dot(s.n, s.v) < 0.0) s.n = -s.n;
        }
        // Only a lit surface can be shadowed: under the BRDF, skip the ray when N·L says dark.
        // (The cost view traces the shadow rays simple shading would.)
        const bool may_be_lit = settings_.shading != ShadingModel::brdf || dot(s.n, s.l) > 0.0;
        s.wants_shadow_ray = settings_.shadows && may_be_lit && shadow_ray(tri, p, s.l, light_distance, s.shadow_ray);
        return s;
    }

    Vec3d finish(const Surface& s, bool dark) const {
        if (settings_.shading == ShadingModel::simple) return shade_simple(s.n, s.l, *s.material, dark);
        return shade_brdf(s.n, s.l, s.v, *s.material, settings_.lighting, dark);
    }

private:
    // The occlusion ray from p towards the light, starting just off the surface (see render.hpp):
    // moving along L alone would not clear the surface under grazing light. ShadowOffset::fixed
    // does just that, the course's p + 1e-3 L, so the benchmark can count what it costs.
    // False when there is nothing to trace (the light sits on the surface).
    bool shadow_ray(std::size_t tri, const Vec3d& p, const Vec3d& l, double light_distance, RayT<Real>& ray) const {
        if (!(light_distance > 0.0)) return false;
        if (settings_.shadow_offset == ShadowOffset::fixed)
            return ray_towards_light(p + l * shadow_offset_along_light, shadow_offset_along_light, ray);
        const TriangleVertices& c = scene_.mesh().corners(tri);
        const double magnitude = std::max({max_component(abs(p)), double(max_component(abs(c.p0))),
                                           double(max_component(abs(c.p1))), double(max_component(abs(c.p2)))});
        const double off_surface = shadow_offset_relative * magnitude;
        const double along_light =
            std::max(shadow_offset_along_light * std::min(1.0, scene_.extent()), off_surface);
        const Vec3d ng(scene_.geometric_normal(tri));
        const double side = dot(ng, l) >= 0.0 ? 1.0 : -1.0;
        return ray_towards_light(p + l * along_light + ng * (side * off_surface), along_light, ray);
    }

    // The segment from `origin` towards the light, stopping `eps` short of it so a light sitting
    // on a surface does not shadow itself. False when that leaves nothing.
    bool ray_towards_light(const Vec3d& origin, double eps, RayT<Real>& ray) const {
        ray.origin = Vec3<Real>(origin);
        const Vec3d to_light = settings_.light_position - Vec3d(ray.origin);
        const double distance = length(to_light);
        const double reach = distance - eps;
        if (!(reach > 0.0)) return false;
        ray.direction = Vec3<Real>(to_light / distance);
        ray.tmin = Real(0);
        ray.tmax = Real(reach);
        return true;
    }

    const Scene& scene_;
    const RenderSettings& settings_;
};

void fill_background(ImageView image, const PixelRegion& region, float value) {
    auto fill_row_span = [&](int y, int x0, int x1) {
        float* row = image.pixels + std::size_t(y) * std::size_t(image.width) * 3;
        std::fill(row + 3 * std::size_t(x0), row + 3 * std::size_t(x1), value);
    };
    for (int y = 0; y < image.height; ++y) {
        if (y < region.y0 || y >= region.y1) {
            fill_row_span(y, 0, image.width);
        } else {
            fill_row_span(y, 0, region.x0);
            fill_row_span(y, region.x1, image.width);
        }
    }
}

PixelRegion resolve_region(const RenderSettings& settings, const Camera& camera) {
    PixelRegion r = settings.region;
    if (r.x0 == 0 && r.y0 == 0 && r.x1 == 0 && r.y1 == 0) return {0, 0, camera.width(), camera.height()};
    if (r.x0 < 0 || r.y0 < 0 || r.x1 > camera.width() || r.y1 > camera.height() || r.x0 >= r.x1 || r.y0 >= r.y1)
        throw std::invalid_argument("region (" + std::to_string(r.x0) + ", " + std::to_string(r.y0) + ", " +
                                    std::to_string(r.x1) + ", " + std::to_string(r.y1) +
                                    ") must satisfy 0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height for a " +
                                    std::to_string(camera.width()) + " x " + std::to_string(camera.height()) +
                                    " image");
    return r;
}

// K_T and K_I of the cost view's "sah": the tree's own; the linear list has no tree, so the
// builder's defaults (its one leaf costs K_I per triangle either way).
CostWeights cost_weights(const KdTree& tree) {
    return {tree.stats().traversal_cost, tree.stats().intersection_cost};
}
CostWeights cost_weights(const BruteForce&) {
    const SweepConfig defaults;
    return {double(defaults.traversal_cost), double(defaults.intersection_cost)};
}

// The cost view's colours, once every pixel is counted: the region's values through the colour
// map (the range needs all of them: the automatic one is a percentile).
void colour_by_cost(const RenderSettings& settings, const PixelRegion& region, ImageView image, PixelCounts& counts) {
    std::vector<double> values;
    values.reserve(std::size_t(region.pixels()));
    for (int y = region.y0; y < region.y1; ++y)
        for (int x = region.x0; x < region.x1; ++x)
            values.push_back(cost_value(settings.cost, counts.pixels[std::size_t(y) * std::size_t(image.width) + std::size_t(x)],
                                        counts.weights));
    counts.range = settings.cost_range_automatic ? robust_range(values) : CostRange{settings.cost_low, settings.cost_high};
    std::size_t k = 0;
    for (int y = region.y0; y < region.y1; ++y)
        for (int x = region.x0; x < region.x1; ++x)
            cost_colour(values[k++], counts.range,
                        image.pixels + (std::size_t(y) * std::size_t(image.width) + std::size_t(x)) * 3);
}

// Counting: whether the rays are traced by the counting traversal into counts->pixels (a
// separate instantiation, so the plain render runs the uncounted code).
template <class Accel, class Test, bool Counting>
bool render_tiles(const Scene& scene, const Accel& accel, const Camera& camera, const RenderSettings& settings,
                  ImageView image, const ProgressPoll& poll, PixelCounts* counts) {
    using Real = typename Test::Real;
    if (image.width != camera.width() || image.height != camera.height())
        throw std::invalid_argument("image and camera sizes differ");
    if (settings.smooth_normals && !scene.has_vertex_normals())
        throw std::invalid_argument("smooth_normals needs a Scene with vertex_normals");
    if (settings.tile_size < 1) throw std::invalid_argument("tile_size must be >= 1");
    for (int k = 0; k < 3; ++k)
        if (!std::isfinite(settings.light_position[k]))
            throw std::invalid_argument("light_position has a NaN or infinite coordinate");
    check_same_geometry(scene, accel.mesh());

    const PixelRegion region = resolve_region(settings, camera);
    fill_background(image, region, settings.background);
    [[maybe_unused]] const bool cost_view = settings.shading == ShadingModel::cost;
    if constexpr (Counting) {
        std::fill(counts->pixels, counts->pixels + std::size_t(image.width) * std::size_t(image.height), RayCounts{});
        counts->weights = cost_weights(accel);
    }

    const int tile = settings.tile_size;
    const std::size_t tiles_x = std::size_t((region.x1 - region.x0 + tile - 1) / tile);
    const std::size_t tiles_y = std::size_t((region.y1 - region.y0 + tile - 1) / tile);
    const std::size_t tile_count = tiles_x * tiles_y;
    const double total_pixels = double(region.pixels());

    using Shader = PixelShader<Test>;
    const Shader shader(scene, settings);
    std::atomic<long long> pixels_done{0};
    std::atomic<bool> cancelled{false};

    // One block of at most 4 x 4 pixels at (bx, by): its primary rays as one packet, then the
    // shadow rays of its hits as another (rays from neighbouring points to one light are as
    // coherent as the primary rays), then the colours.
    static_assert(packet_size == 16, "a block of 4 x 4 pixels is one packet");
    auto render_block = [&](int bx, int by, int bw, int bh) {
        const int n = bw * bh;
        RayT<Real> rays[packet_size];
        HitT<Real> hits[packet_size];
        RayCounts ray_counts[Counting ? packet_size : 1];
        for (int j = 0; j < bh; ++j)
            for (int i = 0; i < bw; ++i) rays[j * bw + i] = camera.primary_ray<Real>(bx + i, by + j);
        if constexpr (Counting) intersect_rays<Test>(accel, rays, std::size_t(n), hits, ray_counts);
        else intersect_rays<Test>(accel, rays, std::size_t(n), hits);
        const auto store_counts = [&] {
            if constexpr (Counting)
                for (int k = 0; k < n; ++k)
                    counts->pixels[std::size_t(by + k / bw) * std::size_t(image.width) + std::size_t(bx + k % bw)] =
                        ray_counts[k];
        };
        // The cost view colours the pixels once all are counted (colour_by_cost); the shadow
        // rays of its hits are traced, and counted, only when asked for.
        if constexpr (Counting) {
            if (cost_view && !settings.shadows) {
                store_counts();
                return;
            }
        }

        typename Shader::Surface surfaces[packet_size];
        RayT<Real> shadow_rays[packet_size];
        int shadow_pixel[packet_size];
        bool dark[packet_size] = {};
        int shadow_count = 0;
        for (int k = 0; k < n; ++k) {
            if (!hits[k].found()) continue;
            surfaces[k] = shader.prepare(rays[k], hits[k]);
            if (!surfaces[k].wants_shadow_ray) continue;
            shadow_pixel[shadow_count] = k;
            shadow_rays[shadow_count++] = surfaces[k].shadow_ray;
        }
        if (shadow_count > 0) {
            bool occluded[packet_size];
            if constexpr (Counting) {
                RayCounts shadow_counts[packet_size];
                occluded_rays<Test>(accel, shadow_rays, std::size_t(shadow_count), occluded, shadow_counts);
                for (int i = 0; i < shadow_count; ++i) {
                    RayCounts& c = ray_counts[shadow_pixel[i]];
                    c.nodes += shadow_counts[i].nodes;
                    c.leaves += shadow_counts[i].leaves;
                    c.tests += shadow_counts[i].tests;
                }
            } else {
                occluded_rays<Test>(accel, shadow_rays, std::size_t(shadow_count), occluded);
            }
            for (int i = 0; i < shadow_count; ++i) dark[shadow_pixel[i]] = occluded[i];
        }
        if constexpr (Counting) {
            store_counts();
            if (cost_view) return;
        }

        for (int k = 0; k < n; ++k) {
            const std::size_t x = std::size_t(bx + k % bw), y = std::size_t(by + k / bw);
            float* px = image.pixels + (y * std::size_t(image.width) + x) * 3;
            if (hits[k].found()) {
                const Vec3d c = shader.finish(surfaces[k], dark[k]);
                px[0] = float(c.x); px[1] = float(c.y); px[2] = float(c.z);
            } else {
                px[0] = px[1] = px[2] = settings.background;
            }
        }
    };

    auto render_tile_range = [&](std::size_t begin, std::size_t end) {
        for (std::size_t t = begin; t < end; ++t) {
            if (cancelled.load(std::memory_order_relaxed)) return;
            const int x0 = region.x0 + int(t % tiles_x) * tile, y0 = region.y0 + int(t / tiles_x) * tile;
            const int x1 = std::min(x0 + tile, region.x1), y1 = std::min(y0 + tile, region.y1);
            for (int by = y0; by < y1; by += 4)
                for (int bx = x0; bx < x1; bx += 4) render_block(bx, by, std::min(4, x1 - bx), std::min(4, y1 - by));
            pixels_done.fetch_add((long long)(x1 - x0) * (y1 - y0), std::memory_order_relaxed);
        }
    };

    if (!poll) {
        parallel_for(tile_count, 1, settings.threads, render_tile_range);
        if constexpr (Counting)
            if (cost_view) colour_by_cost(settings, region, image, *counts);
        return true;
    }

    // Workers render on their own threads; this thread only polls (run_polled), so a UI callback
    // (which may need a lock such as Python's GIL) never runs inside the hot loop.
    run_polled([&] { parallel_for(tile_count, 1, settings.threads, render_tile_range); },
               [&] {
                   const long long done = pixels_done.load(std::memory_order_relaxed);
                   // All pixels written but the workers not yet joined: leave 1.0 to the final call.
                   if (done >= region.pixels()) return true;
                   bool keep_going = false;
                   try {
                       keep_going = poll(double(done) / total_pixels);
                   } catch (...) {
                       cancelled.store(true);  // stop the workers before the error propagates
                       throw;
                   }
                   if (!keep_going) cancelled.store(true);
                   return keep_going;
               });
    if (cancelled.load()) return false;
    if constexpr (Counting)
        if (cost_view) colour_by_cost(settings, region, image, *counts);
    // The last call reports completion; the image is done, so its answer cannot cancel anything.
    poll(1.0);
    return true;
}

template <class Accel, class Test>
bool render_counted_or_not(const Scene& scene, const Accel& accel, const Camera& camera, const RenderSettings& settings,
                           ImageView image, const ProgressPoll& poll, PixelCounts* counts) {
    if (counts == nullptr && settings.shading != ShadingModel::cost)
        return render_tiles<Accel, Test, false>(scene, accel, camera, settings, image, poll, nullptr);
    if (counts != nullptr) return render_tiles<Accel, Test, true>(scene, accel, camera, settings, image, poll, counts);
    // A cost render nobody asked the counts of still needs them for its colours.
    std::vector<RayCounts> pixels(std::size_t(image.width) * std::size_t(image.height));
    PixelCounts own;
    own.pixels = pixels.data();
    return render_tiles<Accel, Test, true>(scene, accel, camera, settings, image, poll, &own);
}

template <class Accel>
bool render_with_test(const Scene& scene, const Accel& accel, const Camera& camera, const RenderSettings& settings,
                      ImageView image, const ProgressPoll& poll, PixelCounts* counts) {
    if (settings.shading == ShadingModel::cost && !settings.cost_range_automatic &&
        !(std::isfinite(settings.cost_low) && std::isfinite(settings.cost_high) && settings.cost_low < settings.cost_high))
        throw std::invalid_argument("cost range must be finite with low < high");
    switch (settings.triangle_test) {
        case TriangleTest::fast:
            return render_counted_or_not<Accel, MollerTrumboreTest>(scene, accel, camera, settings, image, poll, counts);
        case TriangleTest::float64:
            return render_counted_or_not<Accel, Float64Test>(scene, accel, camera, settings, image, poll, counts);
        default: return render_counted_or_not<Accel, WatertightTest>(scene, accel, camera, settings, image, poll, counts);
    }
}

}  // namespace

bool render_image(const Scene& scene, const KdTree& accel, const Camera& camera, const RenderSettings& settings,
                  ImageView image, const ProgressPoll& poll, PixelCounts* counts) {
    return render_with_test(scene, accel, camera, settings, image, poll, counts);
}

bool render_image(const Scene& scene, const BruteForce& accel, const Camera& camera, const RenderSettings& settings,
                  ImageView image, const ProgressPoll& poll, PixelCounts* counts) {
    return render_with_test(scene, accel, camera, settings, image, poll, counts);
}

}  // namespace kdcast
