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

py::tuple render(const py::handle& scene_obj, const py::handle& accel, const py::handle& view_inverse,
                 const py::handle& projection_inverse, const py::handle& width_obj, const py::handle& height_obj,
                 const py::handle& light_position, const py::handle& shading, bool shadows, bool smooth_normals,
                 const py::handle& region, const py::handle& threads, const py::handle& progress,
                 const py::handle& intersector, const py::handle& shadow_offset) {
    if (!py::isinstance<Scene>(scene_obj))
        throw py::type_error("scene must be a kdcast.Scene, got " + type_name(scene_obj));
    const auto scene = scene_obj.cast<std::shared_ptr<Scene>>();
    std::shared_ptr<KdTree> tree;
    std::shared_ptr<BruteForce> brute;
    if (py::isinstance<KdTree>(accel)) tree = accel.cast<std::shared_ptr<KdTree>>();
    else if (py::isinstance<BruteForce>(accel)) brute = accel.cast<std::shared_ptr<BruteForce>>();
    else throw py::type_error("accel must be a kdcast.KdTree or kdcast.BruteForce, got " + type_name(accel));

    const long long width = integer_arg(width_obj, "width"), height = integer_arg(height_obj, "height");
    if (width < 1 || height < 1 || width > max_image_side || height > max_image_side)
        throw py::value_error("width and height must be in [1, " + std::to_string(max_image_side) + "], got " +
                              std::to_string(width) + " x " + std::to_string(height));

    RenderSettings settings;
    settings.shading = choice_arg(shading_models, shading, "shading",
                                  " (shadows and smooth normals are the shadows= and smooth_normals= flags)");
    settings.triangle_test = choice_arg(triangle_tests, intersector, "intersector");
    settings.shadow_offset = choice_arg(shadow_offsets, shadow_offset, "shadow_offset",
                                        " ('scaled': off the surface by the hit's magnitude, then 1e-3 along L; "
                                        "'fixed': 1e-3 along L only)");
    settings.shadows = shadows;
    settings.smooth_normals = smooth_normals;
    if (smooth_normals && !scene->has_vertex_normals())
        throw py::value_error("smooth_normals=True needs a Scene built with vertex_normals");
    settings.light_position = point_arg(light_position, "light_position");
    settings.region = region_arg(region, int(width), int(height));
    settings.threads = threads_arg(threads);
    if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
        throw py::type_error("progress must be a callable taking the finished fraction, or None; got " + type_name(progress));

    Camera camera = [&] {
        try {
            return Camera(matrix_arg(view_inverse, "view_inverse"), matrix_arg(projection_inverse, "projection_inverse"),
                          int(width), int(height));
        } catch (const std::invalid_argument& e) {
            throw py::value_error(e.what());
        }
    }();
    try {
        check_same_geometry(*scene, tree ? tree->mesh() : brute->mesh());
    } catch (const std::invalid_argument& e) {
        throw py::value_error(e.what());
    }

    py::array_t<float> image({py::ssize_t(height), py::ssize_t(width), py::ssize_t(3)});
    const ImageView view{image.mutable_data(), int(width), int(height)};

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
            completed = tree ? render_image(*scene, *tree, camera, settings, view, poll)
                             : render_image(*scene, *brute, camera, settings, view, poll);
        } catch (const CallbackRaised&) {
            callback_raised = true;
        }
        seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    if (callback_raised) throw py::error_already_set();
    if (!completed) throw RenderCancelled("render cancelled by the progress callback");
    return py::make_tuple(image, seconds);
}

}  // namespace

void bind_render(py::module_& m) {
    // Every render argument's default is RenderSettings' (kdcast.DEFAULTS shows the same values).
    const RenderSettings defaults;
    py::register_exception<RenderCancelled>(m, "Cancelled");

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

    m.def("render", &render, py::arg("scene"), py::arg("accel"), py::arg("view_inverse"), py::arg("projection_inverse"),
          py::arg("width"), py::arg("height"), py::arg("light_position"), py::kw_only(),
          py::arg("shading") = name_of(shading_models, defaults.shading), py::arg("shadows") = defaults.shadows,
          py::arg("smooth_normals") = defaults.smooth_normals, py::arg("region") = py::none(),
          py::arg("threads") = py::none(), py::arg("progress") = py::none(),
          py::arg("intersector") = name_of(triangle_tests, defaults.triangle_test),
          py::arg("shadow_offset") = name_of(shadow_offsets, defaults.shadow_offset),
          "Ray-cast an image: returns (image, seconds), image float32 (height, width, 3) with row 0 at the bottom.\n\n"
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
          "coordinates, then 1e-3 along L) or 'fixed' (the course's hit point + 1e-3 along L).");
}

}  // namespace kdcast::bindings
