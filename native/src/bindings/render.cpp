// Python bindings of the renderer: kdcast.Scene, kdcast.render and kdcast.Cancelled.
// Everything is validated with the GIL held; tiles render with it released, and the GIL is
// taken back only to call the progress callback from the calling thread.
#include <chrono>
#include <memory>
#include <string>

#include "choices.hpp"
#include "common.hpp"
#include "kdcast/render.hpp"
#include "kdcast/scene.hpp"
#include "kdcast/viridis.hpp"

namespace kdcast::bindings {

namespace {

// Arrays are converted with array_t's constructor, not ensure(): a failed conversion (say, a
// MemoryError copying a huge strided view) then raises instead of handing back a null array.

// Raised as kdcast.Cancelled when the progress callback returns False.
struct RenderCancelled : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// The callback raised: its Python error has been put back on this thread; re-raise it once the
// workers are joined and the GIL is held again.
struct CallbackRaised {};

std::string type_name(const py::handle& obj) { return std::string(py::str(py::type::handle_of(obj).attr("__name__"))); }

long long integer_arg(const py::handle& obj, const char* name) {
    if (PyBool_Check(obj.ptr()) || !PyIndex_Check(obj.ptr()))
        throw py::type_error(std::string(name) + " must be an integer, got " + type_name(obj));
    const auto index = py::reinterpret_steal<py::object>(PyNumber_Index(obj.ptr()));
    if (!index) throw py::error_already_set();
    int overflow = 0;
    const long long value = PyLong_AsLongLongAndOverflow(index.ptr(), &overflow);
    if (overflow != 0) throw py::value_error(std::string(name) + " is out of range");
    return value;
}

Mat4 matrix_arg(const py::handle& obj, const char* name) {
    py::array a = as_array(obj, name);
    require_kind(a, name, "fiu", "floating-point");
    if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
        throw py::value_error(std::string(name) + " must be a 4x4 matrix, got shape " + shape_string(a));
    auto d = py::array_t<double, py::array::c_style | py::array::forcecast>(a);
    Mat4 m;
    for (int i = 0; i < 16; ++i) m.m[std::size_t(i)] = d.data()[i];
    return m;
}

// Optional (rows, 3) colours: finite and >= 0. Empty when None.
std::vector<Vec3f> colour_rows(const py::handle& obj, const char* name) {
    if (obj.is_none()) return {};
    auto d = finite_rows3(obj, name, "O");
    const double* p = d.data();
    for (py::ssize_t i = 0; i < d.shape(0); ++i)
        for (int k = 0; k < 3; ++k)
            if (p[3 * i + k] < 0.0)
                throw py::value_error(std::string(name) + "[" + std::to_string(i) + "] has a negative component");
    return to_vec3f(d);
}

// Optional (rows,) finite values >= 0. Empty when None.
std::vector<float> nonnegative_values(const py::handle& obj, const char* name) {
    if (obj.is_none()) return {};
    py::array a = as_array(obj, name);
    require_kind(a, name, "fiu", "floating-point");
    if (a.ndim() != 1) throw py::value_error(std::string(name) + " must have shape (O,), got " + shape_string(a));
    auto d = py::array_t<double, py::array::c_style | py::array::forcecast>(a);
    std::vector<float> out(std::size_t(d.shape(0)));
    for (std::size_t i = 0; i < out.size(); ++i) {
        const double x = d.data()[i];
        if (!std::isfinite(x) || x < 0.0 || x > double(std::numeric_limits<float>::max()))
            throw py::value_error(std::string(name) + "[" + std::to_string(i) + "] must be a finite value >= 0, got " +
                                  std::to_string(x));
        out[i] = float(x);
    }
    return out;
}

std::shared_ptr<Scene> make_scene(const py::handle& vertices, const py::handle& triangles,
                                  const py::handle& triangle_object, const py::handle& object_diffuse,
                                  const py::handle& object_specular, const py::handle& object_roughness,
                                  const py::handle& vertex_normals) {
    Mesh mesh = mesh_from_arrays(vertices, triangles);
    const std::vector<Vec3f> diffuse = colour_rows(object_diffuse, "object_diffuse");
    const std::vector<Vec3f> specular = colour_rows(object_specular, "object_specular");
    const std::vector<float> roughness = nonnegative_values(object_roughness, "object_roughness");

    // The object count comes from whichever material arrays are given; they must agree.
    long long objects = -1;
    std::string objects_from;
    auto agree = [&](std::size_t rows, bool given, const char* name) {
        if (!given) return;
        if (objects >= 0 && (long long)rows != objects)
            throw py::value_error(std::string(name) + " has " + std::to_string(rows) + " rows but " + objects_from +
                                  " has " + std::to_string(objects) + "; give one row per object");
        objects = (long long)rows;
        objects_from = name;
    };
    agree(diffuse.size(), !object_diffuse.is_none(), "object_diffuse");
    agree(specular.size(), !object_specular.is_none(), "object_specular");
    agree(roughness.size(), !object_roughness.is_none(), "object_roughness");

    std::vector<std::uint32_t> tri_object;
    if (!triangle_object.is_none()) {
        py::array a = as_array(triangle_object, "triangle_object");
        require_kind(a, "triangle_object", "iu", "integer");
        if (a.ndim() != 1 || std::size_t(a.shape(0)) != mesh.size())
            throw py::value_error("triangle_object must have shape (" + std::to_string(mesh.size()) +
                                  ",) (one object index per triangle), got " + shape_string(a));
        auto d = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>(a);
        tri_object.resize(mesh.size());
        std::int64_t largest = -1;
        for (std::size_t i = 0; i < tri_object.size(); ++i) {
            const std::int64_t o = d.data()[i];
            if (o < 0 || (objects >= 0 && o >= objects))
                throw py::value_error("triangle_object[" + std::to_string(i) + "] is " + std::to_string(o) +
                                      ", outside [0, " + (objects >= 0 ? std::to_string(objects) + ") (" + objects_from +
                                                          " has one row per object)"
                                                                   : std::string("inf)")));
            if (o > std::int64_t(std::numeric_limits<std::int32_t>::max()))
                throw py::value_error("triangle_object[" + std::to_string(i) + "] is too large");
            largest = std::max(largest, o);
            tri_object[i] = std::uint32_t(o);
        }
        if (objects < 0) objects = largest + 1;
    }
    if (objects < 1) objects = 1;
    // Without material arrays every object is the same grey: one shared material, however large
    // the object indices are.
    const bool any_material = !diffuse.empty() || !specular.empty() || !roughness.empty();
    std::vector<Material> materials(any_material ? static_cast<std::size_t>(objects) : std::size_t(1));
    for (std::size_t i = 0; i < materials.size(); ++i) {
        if (!diffuse.empty()) materials[i].diffuse = diffuse[i];
        if (!specular.empty()) materials[i].specular = specular[i];
        if (!roughness.empty()) materials[i].shininess = roughness[i];
    }

    std::vector<Vec3f> normals;
    if (!vertex_normals.is_none()) {
        normals = to_vec3f(finite_rows3(vertex_normals, "vertex_normals", "V"));
        if (normals.size() != mesh.vertices().size())
            throw py::value_error("vertex_normals must have one row per vertex: " + std::to_string(normals.size()) +
                                  " rows for " + std::to_string(mesh.vertices().size()) + " vertices");
    }
    return std::make_shared<Scene>(std::move(mesh), std::move(tri_object), std::move(materials), std::move(normals));
}

// cost_range: None (automatic: 0 .. the 99th percentile), a number (0 .. it) or (low, high).
void cost_range_arg(const py::handle& obj, RenderSettings& settings) {
    if (obj.is_none()) return;
    double low = 0.0, high = 0.0;
    const auto number = [](const py::handle& x, const char* what) {
        if (PyBool_Check(x.ptr()) || !(PyFloat_Check(x.ptr()) || PyIndex_Check(x.ptr()) ||
                                       py::isinstance(x, py::module_::import("numpy").attr("number"))))
            throw py::type_error(std::string("cost_range ") + what + " must be a number, got " + type_name(x));
        const double value = PyFloat_AsDouble(x.ptr());
        if (value == -1.0 && PyErr_Occurred()) throw py::error_already_set();
        return value;
    };
    if (py::isinstance<py::sequence>(obj) && !py::isinstance<py::str>(obj)) {
        const auto seq = py::reinterpret_borrow<py::sequence>(obj);
        if (py::len(seq) != 2) throw py::type_error("cost_range must be None, a number (the top) or (low, high)");
        low = number(seq[0], "low");
        high = number(seq[1], "high");
    } else {
        high = number(obj, "high");
    }
    if (!(std::isfinite(low) && std::isfinite(high) && low < high))
        throw py::value_error("cost_range must be finite with low < high, got (" + number_string(low) + ", " +
                              number_string(high) + ")");
    settings.cost_range_automatic = false;
    settings.cost_low = low;
    settings.cost_high = high;
}

// The per-pixel counts of a render with return_counts=True, as numpy arrays, with what the cost
// view made of them.
struct RenderCounts {
    py::array_t<std::uint32_t> nodes, leaves, tests;
    std::string cost;
    double cost_low = 0.0, cost_high = 0.0, traversal_cost = 0.0, intersection_cost = 0.0;
    PixelRegion region;
    py::dict statistics;
};

// Mean, 99th percentile and maximum per pixel of the region, of every measure, and the mean over
// the rays that entered the accelerator (counted anything: the SAH's own population).
py::dict pixel_statistics(const std::vector<RayCounts>& pixels, int width, const PixelRegion& region,
                          const CostWeights& weights) {
    const CostMeasure measures[] = {CostMeasure::nodes, CostMeasure::leaves, CostMeasure::tests, CostMeasure::sah};
    py::dict d;
    std::size_t entered = 0;
    std::vector<CostSummary> all, inside;
    {
        py::gil_scoped_release release;
        for (const CostMeasure measure : measures) {
            std::vector<double> values, entered_values;
            values.reserve(std::size_t(region.pixels()));
            for (int y = region.y0; y < region.y1; ++y)
                for (int x = region.x0; x < region.x1; ++x) {
                    const RayCounts& c = pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)];
                    const double v = cost_value(measure, c, weights);
                    values.push_back(v);
                    if (c.nodes + c.leaves > 0) entered_values.push_back(v);
                }
            entered = entered_values.size();
            all.push_back(summarize(std::move(values)));
            inside.push_back(summarize(std::move(entered_values)));
        }
    }
    d["pixels"] = region.pixels();
    d["entered"] = entered;
    for (std::size_t i = 0; i < all.size(); ++i) {
        py::dict m;
        m["mean"] = all[i].mean;
        m["p99"] = all[i].p99;
        m["max"] = all[i].max;
        m["mean_entered"] = entered ? py::object(py::float_(inside[i].mean)) : py::object(py::none());
        d[name_of(cost_measures, measures[i])] = m;
    }
    return d;
}

py::array_t<std::uint32_t> count_image(const std::vector<RayCounts>& pixels, int width, int height,
                                       std::uint32_t RayCounts::*field) {
    py::array_t<std::uint32_t> out({py::ssize_t(height), py::ssize_t(width)});
    std::uint32_t* p = out.mutable_data();
    for (std::size_t i = 0; i < pixels.size(); ++i) p[i] = pixels[i].*field;
    return out;
}

PixelRegion region_arg(const py::handle& obj, int width, int height) {
    if (obj.is_none()) return {0, 0, width, height};
    if (!py::isinstance<py::sequence>(obj) || py::isinstance<py::str>(obj) || py::len(obj) != 4)
        throw py::type_error("region must be None or (x0, y0, x1, y1)");
    const auto seq = py::reinterpret_borrow<py::sequence>(obj);
    long long v[4];
    const char* names[4] = {"region x0", "region y0", "region x1", "region y1"};
    for (int i = 0; i < 4; ++i) v[i] = integer_arg(seq[py::size_t(i)], names[i]);
    if (v[0] < 0 || v[1] < 0 || v[2] > width || v[3] > height || v[0] >= v[2] || v[1] >= v[3])
        throw py::value_error("region (" + std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " +
                              std::to_string(v[2]) + ", " + std::to_string(v[3]) +
                              ") must satisfy 0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height for a " +
                              std::to_string(width) + " x " + std::to_string(height) + " image");
    return {int(v[0]), int(v[1]), int(v[2]), int(v[3])};
}

long long image_side_arg(const py::handle& width_obj, const py::handle& height_obj, long long& height) {
    const long long width = integer_arg(width_obj, "width");
    height = integer_arg(height_obj, "height");
    if (width < 1 || height < 1 || width > max_image_side || height > max_image_side)
        throw py::value_error("width and height must be in [1, " + std::to_string(max_image_side) + "], got " +
                              std::to_string(width) + " x " + std::to_string(height));
    return width;
}

Camera camera_arg(const py::handle& view_inverse, const py::handle& projection_inverse, long long width,
                  long long height) {
    try {
        return Camera(matrix_arg(view_inverse, "view_inverse"), matrix_arg(projection_inverse, "projection_inverse"),
                      int(width), int(height));
    } catch (const std::invalid_argument& e) {
        throw py::value_error(e.what());
    }
}

// The primary rays kdcast.render casts, as float32 (height, width, 3) origins and unit directions.
py::tuple camera_rays(const py::handle& view_inverse, const py::handle& projection_inverse, const py::handle& width_obj,
                      const py::handle& height_obj) {
    long long height = 0;
    const long long width = image_side_arg(width_obj, height_obj, height);
    const Camera camera = camera_arg(view_inverse, projection_inverse, width, height);
    py::array_t<float> origins({py::ssize_t(height), py::ssize_t(width), py::ssize_t(3)});
    py::array_t<float> directions({py::ssize_t(height), py::ssize_t(width), py::ssize_t(3)});
    float* o = origins.mutable_data();
    float* d = directions.mutable_data();
    for (int y = 0; y < int(height); ++y)
        for (int x = 0; x < int(width); ++x) {
            const Ray ray = camera.primary_ray<float>(x, y);
            const std::size_t i = 3 * (std::size_t(y) * std::size_t(width) + std::size_t(x));
            for (int k = 0; k < 3; ++k) {
                o[i + std::size_t(k)] = ray.origin[k];
                d[i + std::size_t(k)] = ray.direction[k];
            }
        }
    return py::make_tuple(origins, directions);
}

py::tuple render(const py::handle& scene_obj, const py::handle& accel, const py::handle& view_inverse,
                 const py::handle& projection_inverse, const py::handle& width_obj, const py::handle& height_obj,
                 const py::handle& light_position, const py::handle& shading, bool shadows, bool smooth_normals,
                 const py::handle& region, const py::handle& threads, const py::handle& progress,
                 const py::handle& intersector, const py::handle& shadow_offset, const py::handle& cost,
                 const py::handle& cost_range, const py::handle& return_counts_obj) {
    if (!py::isinstance<Scene>(scene_obj))
        throw py::type_error("scene must be a kdcast.Scene, got " + type_name(scene_obj));
    const auto scene = scene_obj.cast<std::shared_ptr<Scene>>();
    std::shared_ptr<KdTree> tree;
    std::shared_ptr<BruteForce> brute;
    if (py::isinstance<KdTree>(accel)) tree = accel.cast<std::shared_ptr<KdTree>>();
    else if (py::isinstance<BruteForce>(accel)) brute = accel.cast<std::shared_ptr<BruteForce>>();
    else throw py::type_error("accel must be a kdcast.KdTree or kdcast.BruteForce, got " + type_name(accel));

    long long height = 0;
    const long long width = image_side_arg(width_obj, height_obj, height);

    RenderSettings settings;
    settings.shading = choice_arg(shading_models, shading, "shading",
                                  " (shadows and smooth normals are the shadows= and smooth_normals= flags)");
    settings.triangle_test = choice_arg(triangle_tests, intersector, "intersector");
    settings.shadow_offset = choice_arg(shadow_offsets, shadow_offset, "shadow_offset",
                                        " ('scaled': off the surface by the hit's magnitude, then 1e-3 along L; "
                                        "'fixed': 1e-3 along L only)");
    settings.cost = choice_arg(cost_measures, cost, "cost", " (what shading='cost' shows per pixel)");
    cost_range_arg(cost_range, settings);
    const bool return_counts = flag_arg(return_counts_obj, "return_counts");
    settings.shadows = shadows;
    settings.smooth_normals = smooth_normals;
    if (smooth_normals && !scene->has_vertex_normals())
        throw py::value_error("smooth_normals=True needs a Scene built with vertex_normals");
    settings.light_position = point_arg(light_position, "light_position");
    settings.region = region_arg(region, int(width), int(height));
    settings.threads = threads_arg(threads);
    if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
        throw py::type_error("progress must be a callable taking the finished fraction, or None; got " + type_name(progress));

    const Camera camera = camera_arg(view_inverse, projection_inverse, width, height);
    try {
        check_same_geometry(*scene, tree ? tree->mesh() : brute->mesh());
    } catch (const std::invalid_argument& e) {
        throw py::value_error(e.what());
    }

    py::array_t<float> image({py::ssize_t(height), py::ssize_t(width), py::ssize_t(3)});
    const ImageView view{image.mutable_data(), int(width), int(height)};
    std::vector<RayCounts> pixel_counts(return_counts ? std::size_t(width) * std::size_t(height) : 0);
    PixelCounts counts;
    counts.pixels = pixel_counts.data();

    // Polled even without a callback, so Ctrl-C stops a long frame (say, brute force on a big
    // scene) instead of leaving the interpreter stuck until it ends.
    py::object callback = py::reinterpret_borrow<py::object>(progress);
    const ProgressPoll poll = [&callback](double fraction) {
        py::gil_scoped_acquire gil;
        if (PyErr_CheckSignals() != 0) throw CallbackRaised{};
        if (callback.is_none()) return true;
        PyObject* result = PyObject_CallFunction(callback.ptr(), "d", fraction);
        if (!result) throw CallbackRaised{};
        // None (no answer) keeps going; False (or anything falsy) cancels.
        const int keep = result == Py_None ? 1 : PyObject_IsTrue(result);
        Py_DECREF(result);
        if (keep < 0) throw CallbackRaised{};
        return keep != 0;
    };

    bool completed = false;
    double seconds = 0.0;
    bool callback_raised = false;
    {
        py::gil_scoped_release release;
        const auto start = std::chrono::steady_clock::now();
        try {
            PixelCounts* wanted = return_counts ? &counts : nullptr;
            completed = tree ? render_image(*scene, *tree, camera, settings, view, poll, wanted)
                             : render_image(*scene, *brute, camera, settings, view, poll, wanted);
        } catch (const CallbackRaised&) {
            callback_raised = true;
        }
        seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    if (callback_raised) throw py::error_already_set();
    if (!completed) throw RenderCancelled("render cancelled by the progress callback");
    if (!return_counts) return py::make_tuple(image, seconds);
    RenderCounts out;
    out.nodes = count_image(pixel_counts, int(width), int(height), &RayCounts::nodes);
    out.leaves = count_image(pixel_counts, int(width), int(height), &RayCounts::leaves);
    out.tests = count_image(pixel_counts, int(width), int(height), &RayCounts::tests);
    out.cost = name_of(cost_measures, settings.cost);
    if (settings.shading == ShadingModel::cost) {
        out.cost_low = counts.range.low;
        out.cost_high = counts.range.high;
    } else {  // no colours were mapped: the range the cost view would have used
        std::vector<double> values;
        for (int y = settings.region.y0; y < settings.region.y1; ++y)
            for (int x = settings.region.x0; x < settings.region.x1; ++x)
                values.push_back(cost_value(settings.cost, pixel_counts[std::size_t(y) * std::size_t(width) + std::size_t(x)],
                                            counts.weights));
        const CostRange r = settings.cost_range_automatic ? robust_range(std::move(values))
                                                          : CostRange{settings.cost_low, settings.cost_high};
        out.cost_low = r.low;
        out.cost_high = r.high;
    }
    out.traversal_cost = counts.weights.traversal;
    out.intersection_cost = counts.weights.intersection;
    out.region = settings.region;
    out.statistics = pixel_statistics(pixel_counts, int(width), settings.region, counts.weights);
    return py::make_tuple(image, seconds, std::move(out));
}

}  // namespace

void bind_render(py::module_& m) {
    // Every render argument's default is RenderSettings' (kdcast.DEFAULTS shows the same values).
    const RenderSettings defaults;
    py::register_exception<RenderCancelled>(m, "Cancelled");

    py::class_<RenderCounts>(m, "RenderCounts",
        "What each pixel's rays cost, from kdcast.render(..., return_counts=True): nodes, leaves and\n"
        "tests, uint32 arrays (height, width) in the image's order (row 0 at the bottom): the primary\n"
        "ray's interior nodes visited, leaves visited and ray-triangle tests, plus its shadow ray's when\n"
        "shadows=True (see kdcast.RayCounts for what is counted). Pixels outside the region count 0.\n"
        "cost: the measure shading='cost' maps; cost_range: (low, high) the colour map spans (the one a\n"
        "cost render used); traversal_cost, intersection_cost: the K_T, K_I of 'sah' (the tree's; for\n"
        "BruteForce the build defaults); statistics: per measure ('nodes', 'leaves', 'tests', 'sah') the\n"
        "mean, p99 (numpy.percentile's 99th) and max over the region's pixels and mean_entered, the mean\n"
        "over the rays that entered the accelerator ('entered' of them, out of 'pixels').")
        .def_readonly("nodes", &RenderCounts::nodes)
        .def_readonly("leaves", &RenderCounts::leaves)
        .def_readonly("tests", &RenderCounts::tests)
        .def_readonly("cost", &RenderCounts::cost)
        .def_property_readonly("cost_range", [](const RenderCounts& c) { return py::make_tuple(c.cost_low, c.cost_high); })
        .def_readonly("traversal_cost", &RenderCounts::traversal_cost)
        .def_readonly("intersection_cost", &RenderCounts::intersection_cost)
        .def_property_readonly("region", [](const RenderCounts& c) {
            return py::make_tuple(c.region.x0, c.region.y0, c.region.x1, c.region.y1);
        }, "(x0, y0, x1, y1) of the rendered pixels")
        .def_readonly("statistics", &RenderCounts::statistics)
        .def("values", [](const RenderCounts& c, const py::handle& measure_obj) {
            const CostMeasure measure = measure_obj.is_none() ? choice_arg(cost_measures, c.cost, "measure")
                                                              : choice_arg(cost_measures, measure_obj, "measure");
            const py::ssize_t h = c.nodes.shape(0), w = c.nodes.shape(1);
            py::array_t<double> out({h, w});
            const CostWeights weights{c.traversal_cost, c.intersection_cost};
            for (py::ssize_t i = 0; i < h * w; ++i)
                out.mutable_data()[i] = cost_value(measure, RayCounts{c.nodes.data()[i], c.leaves.data()[i], c.tests.data()[i]},
                                                   weights);
            return out;
        }, py::arg("measure") = py::none(),
        "float64 (height, width): one measure per pixel ('nodes', 'leaves', 'tests' or 'sah' =\n"
        "K_T * nodes + K_I * tests; default: cost), the numbers the cost view's colours stand for.")
        .def("__repr__", [](const RenderCounts& c) {
            return "<kdcast.RenderCounts " + std::to_string(c.nodes.shape(1)) + " x " + std::to_string(c.nodes.shape(0)) +
                   ", " + c.cost + " in [" + number_string(c.cost_low) + ", " + number_string(c.cost_high) + "]>";
        });

    py::class_<Scene, std::shared_ptr<Scene>>(m, "Scene",
        "Triangles with per-object materials for kdcast.render.\n\n"
        "Scene(vertices, triangles, triangle_object=None, object_diffuse=None, object_specular=None,\n"
        "      object_roughness=None, vertex_normals=None)\n\n"
        "triangle_object (F,) int: each triangle's object; object_diffuse (O,3) Kd and object_specular (O,3) Ks\n"
        "RGB >= 0; object_roughness (O,) the BRDF shininess alpha >= 0; vertex_normals (V,3) for smooth_normals.\n"
        "Missing materials default to grey Kd 0.8, Ks 0.04, alpha 32; without triangle_object every triangle\n"
        "belongs to object 0.")
        .def(py::init(&make_scene), py::arg("vertices"), py::arg("triangles"), py::arg("triangle_object") = py::none(),
             py::arg("object_diffuse") = py::none(), py::arg("object_specular") = py::none(),
             py::arg("object_roughness") = py::none(), py::arg("vertex_normals") = py::none())
        .def_property_readonly("triangle_count", &Scene::triangle_count)
        .def_property_readonly("object_count", &Scene::object_count)
        .def_property_readonly("has_vertex_normals", &Scene::has_vertex_normals)
        .def("__repr__", [](const Scene& s) {
            return "<kdcast.Scene " + std::to_string(s.triangle_count()) + " triangles, " +
                   std::to_string(s.object_count()) + " objects" + (s.has_vertex_normals() ? ", vertex normals>" : ">");
        });

    m.def("cost_colour_map", [] {
        py::array_t<float> table({py::ssize_t(viridis_table.size()), py::ssize_t(3)});
        for (std::size_t i = 0; i < viridis_table.size(); ++i)
            for (int k = 0; k < 3; ++k) table.mutable_data()[3 * i + std::size_t(k)] = viridis_table[i][std::size_t(k)];
        return table;
    }, "The cost view's colour map: viridis, float32 (256, 3) sRGB in [0, 1]. A value v of the range\n"
       "(low, high) gets entry min(floor(256 (v - low) / (high - low)), 255), clamped to [0, 255]\n"
       "(as matplotlib's 'viridis' picks it): draw a legend or re-colour the counts with it.");

    m.def("camera_rays", &camera_rays, py::arg("view_inverse"), py::arg("projection_inverse"), py::arg("width"),
          py::arg("height"),
          "(origins, directions): the primary rays kdcast.render casts for this camera, float32 (height, width, 3)\n"
          "with row 0 at the bottom, directions of unit length. Trace them with KdTree.intersect(..., stats=True)\n"
          "to get the numbers of a cost render ray by ray.");

    m.def("render", &render, py::arg("scene"), py::arg("accel"), py::arg("view_inverse"), py::arg("projection_inverse"),
          py::arg("width"), py::arg("height"), py::arg("light_position"), py::kw_only(),
          py::arg("shading") = name_of(shading_models, defaults.shading), py::arg("shadows") = defaults.shadows,
          py::arg("smooth_normals") = defaults.smooth_normals, py::arg("region") = py::none(),
          py::arg("threads") = py::none(), py::arg("progress") = py::none(),
          py::arg("intersector") = name_of(triangle_tests, defaults.triangle_test),
          py::arg("shadow_offset") = name_of(shadow_offsets, defaults.shadow_offset),
          py::arg("cost") = name_of(cost_measures, defaults.cost), py::arg("cost_range") = py::none(),
          py::arg("return_counts") = false,
          "Ray-cast an image: returns (image, seconds), image float32 (height, width, 3) with row 0 at the bottom;\n"
          "with return_counts=True (image, seconds, kdcast.RenderCounts).\n\n"
          "accel: a KdTree or BruteForce built from the scene's vertices and triangles. view_inverse and\n"
          "projection_inverse: 4x4 (Blender: view_matrix.inverted(), window_matrix.inverted()).\n"
          "shading 'simple' ((0.5 + |N.L|) Kd) or 'brdf' (Blinn-Phong microfacet with Schlick Fresnel);\n"
          "shadows: occlusion rays towards the light; smooth_normals: interpolate the scene's vertex normals.\n"
          "region (x0, y0, x1, y1): render only x0 <= x < x1, y0 <= y < y1 (rows from the bottom); the rest\n"
          "and every miss are 0.25 grey. progress(fraction) is called from this thread about every 40 ms and\n"
          "once with 1.0 at the end (that answer is ignored); returning False cancels and raises kdcast.Cancelled.\n"
          "intersector: the ray-triangle test of every ray, as in KdTree.intersect: 'watertight' (default),\n"
          "'fast' (Moller-Trumbore) or 'float64' (watertight in double precision).\n"
          "shadow_offset: where shadow rays start: 'scaled' (default: off the surface by ~1e-6 of the hit's\n"
          "coordinates, then 1e-3 along L) or 'fixed' (the course's hit point + 1e-3 along L).\n"
          "shading 'cost': each pixel is the work its primary ray did in the accelerator, through the\n"
          "viridis colour map (sRGB values): cost 'nodes' (interior nodes visited, default), 'leaves',\n"
          "'tests' (ray-triangle tests) or 'sah' (K_T * nodes + K_I * tests with the tree's own K_T, K_I,\n"
          "the cost the builder minimised). Shadow rays do not count unless shadows=True (then each\n"
          "pixel's shadow ray, as simple shading traces it, is added). cost_range: None (0 .. the 99th\n"
          "percentile of the region's pixels), a number (0 .. it) or (low, high); values past the range\n"
          "take its end colours. return_counts=True also returns the per-pixel counts, the range used\n"
          "and per-pixel statistics (kdcast.RenderCounts), with any shading.");
}

}  // namespace kdcast::bindings
