// Python bindings of the collision queries: kdcast.collide, collide_sphere, collide_box.
// Arguments are validated with the GIL held; the queries run with it released.
#include <memory>
#include <string>

#include "common.hpp"
#include "kdcast/collide.hpp"

namespace kdcast::bindings {

namespace {

// Arrays are converted with array_t's constructor, not ensure(): a failed conversion (say, a
// MemoryError copying a huge strided view) then raises instead of handing back a null array.

std::string type_name(const py::handle& obj) { return std::string(py::str(py::type::handle_of(obj).attr("__name__"))); }

// The accelerator behind a KdTree or BruteForce argument; exactly one of the two is set.
struct AccelArg {
    std::shared_ptr<KdTree> tree;
    std::shared_ptr<BruteForce> brute;
    const Mesh& mesh() const { return tree ? tree->mesh() : brute->mesh(); }
};

AccelArg accel_arg(const py::handle& accel) {
    AccelArg a;
    if (py::isinstance<KdTree>(accel)) a.tree = accel.cast<std::shared_ptr<KdTree>>();
    else if (py::isinstance<BruteForce>(accel)) a.brute = accel.cast<std::shared_ptr<BruteForce>>();
    else throw py::type_error("accel must be a kdcast.KdTree or kdcast.BruteForce, got " + type_name(accel));
    return a;
}

// exclude: None or scene-triangle indices in [0, F) -> one skip flag per scene triangle.
std::vector<std::uint8_t> exclude_arg(const py::handle& obj, std::size_t triangles) {
    if (obj.is_none()) return {};
    py::array a = as_array(obj, "exclude");
    std::vector<std::uint8_t> mask(triangles, 0);
    if (a.size() == 0) return mask;  // [] arrives as float64; an empty list excludes nothing
    require_kind(a, "exclude", "iu", "integer");
    if (a.ndim() != 1) throw py::value_error("exclude must be a 1-D array of triangle indices, got shape " + shape_string(a));
    auto d = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>(a);
    for (py::ssize_t i = 0; i < d.shape(0); ++i) {
        const std::int64_t t = d.data()[i];
        if (t < 0 || t >= std::int64_t(triangles))
            throw py::value_error("exclude[" + std::to_string(i) + "] is " + std::to_string(t) + ", outside [0, " +
                                  std::to_string(triangles) + ") (the accelerator's triangles)");
        mask[std::size_t(t)] = 1;
    }
    return mask;
}

// query_vertices (V, 3) real and query_triangles (F, 3) integer -> the corners of each triangle.
std::vector<TriangleVertices> query_arg(const py::handle& vertices, const py::handle& triangles) {
    const std::vector<Vec3f> verts = finite_points(vertices, "query_vertices", "V", max_position);
    py::array t = as_array(triangles, "query_triangles");
    if (t.size() == 0 && t.ndim() == 1) return {};  // [] : no query triangles
    require_kind(t, "query_triangles", "iu", "integer");
    require_rows3(t, "query_triangles", "F");
    auto ti = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>(t);
    const std::int64_t n_verts = std::int64_t(verts.size());
    std::vector<TriangleVertices> out(std::size_t(ti.shape(0)));
    for (std::size_t i = 0; i < out.size(); ++i) {
        std::uint32_t idx[3];
        for (int k = 0; k < 3; ++k) {
            const std::int64_t v = ti.data()[3 * i + std::size_t(k)];
            if (v < 0 || v >= n_verts)
                throw py::value_error("query_triangles[" + std::to_string(i) + "] has index " + std::to_string(v) +
                                      " outside [0, " + std::to_string(n_verts) + ")");
            idx[k] = std::uint32_t(v);
        }
        out[i] = {verts[idx[0]], verts[idx[1]], verts[idx[2]]};
    }
    return out;
}

py::array_t<std::int32_t> to_numpy(const std::vector<std::int32_t>& hits) {
    py::array_t<std::int32_t> out(py::ssize_t(hits.size()));
    std::copy(hits.begin(), hits.end(), out.mutable_data());
    return out;
}

py::array_t<std::int32_t> collide(const py::handle& accel_obj, const py::handle& query_vertices,
                                  const py::handle& query_triangles, const py::handle& exclude, const py::handle& threads) {
    const AccelArg accel = accel_arg(accel_obj);
    const std::vector<TriangleVertices> query = query_arg(query_vertices, query_triangles);
    const std::vector<std::uint8_t> mask = exclude_arg(exclude, accel.mesh().size());
    const int n_threads = threads_arg(threads);
    std::vector<std::int32_t> hits;
    {
        py::gil_scoped_release release;
        hits = accel.tree ? collide_triangles(*accel.tree, query, mask, n_threads)
                          : collide_triangles(*accel.brute, query, mask, n_threads);
    }
    return to_numpy(hits);
}

py::array_t<std::int32_t> sphere(const py::handle& accel_obj, const py::handle& center_obj, const py::handle& radius_obj,
                                 const py::handle& exclude) {
    const AccelArg accel = accel_arg(accel_obj);
    const Vec3d center = point_arg(center_obj, "center");
    if (PyBool_Check(radius_obj.ptr()) || !PyNumber_Check(radius_obj.ptr()))
        throw py::type_error("radius must be a number, got " + type_name(radius_obj));
    const double radius = radius_obj.cast<double>();
    if (!std::isfinite(radius) || radius < 0.0)
        throw py::value_error("radius must be a finite number >= 0, got " + std::string(py::str(radius_obj)));
    const std::vector<std::uint8_t> mask = exclude_arg(exclude, accel.mesh().size());
    std::vector<std::int32_t> hits;
    {
        py::gil_scoped_release release;
        hits = accel.tree ? collide_sphere(*accel.tree, center, radius, mask) : collide_sphere(*accel.brute, center, radius, mask);
    }
    return to_numpy(hits);
}

py::array_t<std::int32_t> box(const py::handle& accel_obj, const py::handle& lower_obj, const py::handle& upper_obj,
                              const py::handle& exclude) {
    const AccelArg accel = accel_arg(accel_obj);
    const BBox3d b(point_arg(lower_obj, "lower"), point_arg(upper_obj, "upper"));
    for (int k = 0; k < 3; ++k)
        if (b.lower[k] > b.upper[k])
            throw py::value_error("lower must be <= upper on every axis; axis " + std::to_string(k) + " has " +
                                  std::to_string(b.lower[k]) + " > " + std::to_string(b.upper[k]));
    const std::vector<std::uint8_t> mask = exclude_arg(exclude, accel.mesh().size());
    std::vector<std::int32_t> hits;
    {
        py::gil_scoped_release release;
        hits = accel.tree ? collide_box(*accel.tree, b, mask) : collide_box(*accel.brute, b, mask);
    }
    return to_numpy(hits);
}

}  // namespace

void bind_collide(py::module_& m) {
    m.def("collide", &collide, py::arg("accel"), py::arg("query_vertices"), py::arg("query_triangles"), py::kw_only(),
          py::arg("exclude") = py::none(), py::arg("threads") = py::none(),
          "Scene triangles whose geometry intersects or touches any query triangle.\n\n"
          "Returns sorted unique int32 indices into the accelerator's triangles. exclude: scene triangle\n"
          "indices to skip (e.g. the query object's own). Zero-area triangles never collide.");
    m.def("collide_sphere", &sphere, py::arg("accel"), py::arg("center"), py::arg("radius"), py::kw_only(),
          py::arg("exclude") = py::none(),
          "Scene triangles touching the solid sphere (sorted unique int32 indices).");
    m.def("collide_box", &box, py::arg("accel"), py::arg("lower"), py::arg("upper"), py::kw_only(),
          py::arg("exclude") = py::none(),
          "Scene triangles touching the solid axis-aligned box [lower, upper] (sorted unique int32 indices).");
}

}  // namespace kdcast::bindings
