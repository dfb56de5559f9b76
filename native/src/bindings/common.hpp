// Input validation and numpy conversion shared by every binding file.
// Every check names the argument and the first offending row, so a user can find it.
#pragma once
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "kdcast/mesh.hpp"
#include "kdcast/ray.hpp"
#include "kdcast/vec.hpp"

namespace kdcast::bindings {

namespace py = pybind11;

inline std::string shape_string(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
    return s + (a.ndim() == 1 ? ",)" : ")");
}

// A C-contiguous copy (or view) of `a` as T. array_t's constructor raises when numpy cannot make
// the copy (MemoryError, a failing __array__); ensure() would return a null array instead.
template <class T>
py::array_t<T, py::array::c_style | py::array::forcecast> converted(const py::handle& a) {
    return py::array_t<T, py::array::c_style | py::array::forcecast>(py::reinterpret_borrow<py::object>(a));
}

inline py::array as_array(const py::handle& obj, const char* name) {
    if (obj.is_none()) throw py::type_error(std::string(name) + " must be an array, got None");
    py::array a = py::array::ensure(obj);
    if (!a) {
        if (PyErr_Occurred() && !PyErr_ExceptionMatches(PyExc_TypeError) && !PyErr_ExceptionMatches(PyExc_ValueError))
            throw py::error_already_set();  // MemoryError and the like: keep numpy's own error
        PyErr_Clear();
        throw py::type_error(std::string(name) + " must be array-like");
    }
    return a;
}

inline void require_kind(const py::array& a, const char* name, const char* kinds, const char* what) {
    const char kind = a.dtype().kind();
    if (std::string(kinds).find(kind) == std::string::npos)
        throw py::type_error(std::string(name) + " must have a " + what + " dtype, got " +
                             std::string(py::str(a.dtype())));
}

inline void require_rows3(const py::array& a, const char* name, const char* letter) {
    if (a.ndim() != 2 || a.shape(1) != 3)
        throw py::value_error(std::string(name) + " must have shape (" + letter + ", 3), got " + shape_string(a));
}

constexpr double float32_max = double(std::numeric_limits<float>::max());

// Largest image side kdcast.render accepts: far beyond any preview, small enough that
// width * height * 3 floats fit.
constexpr long long max_image_side = 32768;

// The shortest decimal that reads back as `x`: float32 settings show Python 0.8, not 0.800000011920929
// (which converts back to the same float).
inline double decimal(float x) {
    char buf[32];
    const auto end = std::to_chars(buf, buf + sizeof buf - 1, x).ptr;
    *end = '\0';
    return std::strtod(buf, nullptr);
}

inline std::string number_string(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", x);
    return buf;
}

[[noreturn]] inline void bad_coordinate(const char* name, py::ssize_t row, double x, double limit) {
    const std::string where = std::string(name) + "[" + std::to_string(row) + "]";
    if (std::isnan(x)) throw py::value_error(where + " has a NaN coordinate");
    if (std::isinf(x)) throw py::value_error(where + " has an infinite coordinate");
    if (limit < float32_max)
        throw py::value_error(where + " has a coordinate " + number_string(x) + " beyond +-" + number_string(limit) +
                              ", the largest position kdcast traces without overflow");
    throw py::value_error(where + " is outside the float32 range");
}

// (N, 3) rows of T, checked finite and within +-limit with one compare per value.
template <class T>
std::vector<Vec3f> checked_rows3(const py::array& a, const char* name, double limit = float32_max) {
    auto d = converted<T>(a);
    const T* p = d.data();
    std::vector<Vec3f> out(std::size_t(d.shape(0)));
    for (py::ssize_t i = 0; i < d.shape(0); ++i) {
        const double x = double(p[3 * i]), y = double(p[3 * i + 1]), z = double(p[3 * i + 2]);
        // NaN fails every comparison, so this single test also catches it.
        if (!(std::abs(x) <= limit && std::abs(y) <= limit && std::abs(z) <= limit))
            bad_coordinate(name, i, !(std::abs(x) <= limit) ? x : (!(std::abs(y) <= limit) ? y : z), limit);
        out[std::size_t(i)] = Vec3f(float(x), float(y), float(z));
    }
    return out;
}

// (N, 3) real array-like -> float32 points; NaN, Inf and values beyond +-limit are errors.
inline std::vector<Vec3f> finite_points(const py::handle& obj, const char* name, const char* letter,
                                        double limit = float32_max) {
    py::array a = as_array(obj, name);
    require_kind(a, name, "fiu", "floating-point");
    require_rows3(a, name, letter);
    if (a.dtype().is(py::dtype::of<float>())) return checked_rows3<float>(a, name, limit);
    return checked_rows3<double>(a, name, limit);
}

// The same checks, keeping float64 rows for callers that post-process them (materials, colours).
inline py::array_t<double, py::array::c_style> finite_rows3(const py::handle& obj, const char* name,
                                                             const char* letter) {
    py::array a = as_array(obj, name);
    require_kind(a, name, "fiu", "floating-point");
    require_rows3(a, name, letter);
    auto d = converted<double>(a);
    checked_rows3<double>(d, name);
    return d;
}

inline std::vector<Vec3f> to_vec3f(const py::array_t<double, py::array::c_style>& d) {
    std::vector<Vec3f> out(std::size_t(d.shape(0)));
    const double* p = d.data();
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = Vec3f(float(p[3 * i]), float(p[3 * i + 1]), float(p[3 * i + 2]));
    return out;
}

// One point (3 coordinates, any shape holding 3 values), finite, as double.
inline Vec3d point_arg(const py::handle& obj, const char* name) {
    py::array a = as_array(obj, name);
    require_kind(a, name, "fiu", "floating-point");
    if (a.size() != 3 || a.ndim() > 2)
        throw py::value_error(std::string(name) + " must have 3 coordinates, got shape " + shape_string(a));
    auto d = converted<double>(a);
    const Vec3d p(d.data()[0], d.data()[1], d.data()[2]);
    for (int k = 0; k < 3; ++k) {
        if (std::isnan(p[k])) throw py::value_error(std::string(name) + " has a NaN coordinate");
        if (!std::isfinite(p[k])) throw py::value_error(std::string(name) + " has an infinite coordinate");
    }
    return p;
}

// vertices (V, 3) real, triangles (F, 3) integer with every index in [0, V).
inline Mesh mesh_from_arrays(const py::handle& vertices, const py::handle& triangles) {
    std::vector<Vec3f> verts = finite_points(vertices, "vertices", "V", max_position);
    py::array t = as_array(triangles, "triangles");
    require_kind(t, "triangles", "iu", "integer");
    require_rows3(t, "triangles", "F");
    if (t.shape(0) > py::ssize_t(std::numeric_limits<std::int32_t>::max()))
        throw py::value_error("triangles: at most 2^31 - 1 triangles are supported");
    auto ti = converted<std::int64_t>(t);
    const std::int64_t* p = ti.data();
    const std::int64_t n_verts = std::int64_t(verts.size());
    std::vector<std::array<std::uint32_t, 3>> tris(std::size_t(ti.shape(0)));
    for (std::size_t i = 0; i < tris.size(); ++i) {
        for (int k = 0; k < 3; ++k) {
            const std::int64_t idx = p[3 * i + k];
            if (idx < 0 || idx >= n_verts)
                throw py::value_error("triangles[" + std::to_string(i) + "] has index " + std::to_string(idx) +
                                      " outside [0, " + std::to_string(n_verts) + ")");
            tris[i][std::size_t(k)] = std::uint32_t(idx);
        }
    }
    return Mesh(std::move(verts), std::move(tris));
}

// Per-ray interval bound: a scalar (broadcast) or an (R,) array, read in place (no copy per ray).
// NaN is checked where the rays are filled.
class RayBound {
public:
    RayBound(const py::handle& obj, std::size_t count, const char* name, double fallback) : scalar_(fallback) {
        if (obj.is_none()) return;
        py::array a = as_array(obj, name);
        require_kind(a, name, "fiu", "floating-point");
        values_ = converted<double>(a);
        if (values_.ndim() == 0 || (values_.ndim() == 1 && values_.shape(0) == 1)) {
            scalar_ = values_.data()[0];
        } else if (values_.ndim() == 1 && std::size_t(values_.shape(0)) == count) {
            data_ = values_.data();
        } else {
            throw py::value_error(std::string(name) + " must be a scalar or have shape (" + std::to_string(count) +
                                  ",), got " + shape_string(values_));
        }
    }
    double operator[](std::size_t i) const { return data_ ? data_[i] : scalar_; }
    bool scalar() const { return data_ == nullptr; }

private:
    py::array_t<double, py::array::c_style | py::array::forcecast> values_;
    const double* data_ = nullptr;
    double scalar_;
};

// The checks of one row of origins and directions, in the order their errors are raised: a bad
// coordinate, then a zero or too short direction (judged after the rounding to Real).
template <class T, class Real>
void check_ray_row(const T* oi, const T* di, std::size_t i) {
    const T position_limit = T(max_position), direction_limit = T(float32_max);
    for (int k = 0; k < 6; ++k) {
        const T x = k < 3 ? oi[k] : di[k - 3];
        const T limit = k < 3 ? position_limit : direction_limit;
        if (!(std::abs(x) <= limit))  // NaN fails too
            bad_coordinate(k < 3 ? "origins" : "directions", py::ssize_t(i), double(x), k < 3 ? max_position : float32_max);
    }
    const Vec3<Real> dir{Real(di[0]), Real(di[1]), Real(di[2])};
    if (!(max_component(abs(dir)) >= Real(min_direction))) {
        if (dir.x == Real(0) && dir.y == Real(0) && dir.z == Real(0))
            throw py::value_error("directions[" + std::to_string(i) + "] has zero length");
        throw py::value_error("directions[" + std::to_string(i) + "] is too short to trace (largest component below 1e-30)");
    }
}

// Whether every row passes check_ray_row: loops without branches, which run on vectors (a batch
// is large and this runs per query); only a batch with a bad row is walked row by row.
template <class T, class Real>
bool ray_rows_valid(const T* po, const T* pd, std::size_t count) {
    // The limits in T: rounded to float they are the largest floats within them, so comparing in
    // T accepts exactly the values that the comparison in double accepts.
    const T position_limit = T(max_position), direction_limit = T(float32_max);
    unsigned ok = 1;
    for (std::size_t j = 0; j < 3 * count; ++j)
        ok &= unsigned(std::abs(po[j]) <= position_limit) & unsigned(std::abs(pd[j]) <= direction_limit);
    for (std::size_t i = 0; i < count; ++i) {
        const Real x = std::abs(Real(pd[3 * i])), y = std::abs(Real(pd[3 * i + 1])), z = std::abs(Real(pd[3 * i + 2]));
        const Real m = x > y ? x : y;
        ok &= unsigned((m > z ? m : z) >= Real(min_direction));
    }
    return ok != 0;
}

// origins and directions (R, 3), finite, no zero-length direction; t_min/t_max scalar or (R,),
// straight from the numpy buffers into rays. Errors are raised in a fixed order whatever the
// rays' order: a bad coordinate or direction first, then a NaN t_min, a NaN t_max, a t_min of
// +inf (each at its first row).
template <class T, class Real>
void fill_rays(const py::array& origins, const py::array& directions, const RayBound& lo, const RayBound& hi,
               std::vector<RayT<Real>>& rays) {
    auto o = converted<T>(origins);
    auto d = converted<T>(directions);
    const T* po = o.data();
    const T* pd = d.data();
    const std::size_t count = rays.size();
    // In blocks, so that the rows are read from memory once: checked, then copied from the cache.
    constexpr std::size_t block = 512;
    for (std::size_t first = 0; first < count; first += block) {
        const std::size_t n = std::min(block, count - first);
        const T* pob = po + 3 * first;
        const T* pdb = pd + 3 * first;
        if (!ray_rows_valid<T, Real>(pob, pdb, n))  // the rows before the block are all valid
            for (std::size_t k = 0; k < n; ++k) check_ray_row<T, Real>(pob + 3 * k, pdb + 3 * k, first + k);
        for (std::size_t k = 0; k < n; ++k) {
            const T* oi = pob + 3 * k;
            const T* di = pdb + 3 * k;
            RayT<Real>& r = rays[first + k];
            r.origin = Vec3<Real>(Real(oi[0]), Real(oi[1]), Real(oi[2]));
            r.direction = Vec3<Real>(Real(di[0]), Real(di[1]), Real(di[2]));
            r.tmin = Real(lo[first + k]);
            r.tmax = Real(hi[first + k]);
        }
    }
    constexpr std::size_t none = ~std::size_t(0);
    std::size_t nan_min = none, nan_max = none, inf_min = none;
    // Scalar bounds (the usual case) are row 0's for every row: checked once.
    const std::size_t bound_rows = lo.scalar() && hi.scalar() ? std::min<std::size_t>(count, 1) : count;
    for (std::size_t i = 0; i < bound_rows; ++i) {
        const double t0 = lo[i], t1 = hi[i];
        if (std::isnan(t0) && nan_min == none) nan_min = i;
        if (std::isnan(t1) && nan_max == none) nan_max = i;
        if (t0 == std::numeric_limits<double>::infinity() && inf_min == none) inf_min = i;
    }
    if (nan_min != none) throw py::value_error("t_min[" + std::to_string(nan_min) + "] is NaN");
    if (nan_max != none) throw py::value_error("t_max[" + std::to_string(nan_max) + "] is NaN");
    if (inf_min != none) throw py::value_error("t_min[" + std::to_string(inf_min) + "] is +inf");
}

template <class Real = float>
std::vector<RayT<Real>> rays_from_arrays(const py::handle& origins, const py::handle& directions,
                                         const py::handle& t_min, const py::handle& t_max) {
    py::array o = as_array(origins, "origins"), d = as_array(directions, "directions");
    require_kind(o, "origins", "fiu", "floating-point");
    require_kind(d, "directions", "fiu", "floating-point");
    require_rows3(o, "origins", "R");
    require_rows3(d, "directions", "R");
    if (o.shape(0) != d.shape(0))
        throw py::value_error("origins and directions must have the same number of rows, got " +
                              std::to_string(o.shape(0)) + " and " + std::to_string(d.shape(0)));
    const std::size_t n = std::size_t(o.shape(0));
    const RayBound lo(t_min, n, "t_min", 0.0);
    const RayBound hi(t_max, n, "t_max", std::numeric_limits<double>::infinity());
    std::vector<RayT<Real>> rays(n);
    const bool both_f32 = o.dtype().is(py::dtype::of<float>()) && d.dtype().is(py::dtype::of<float>());
    if (both_f32) fill_rays<float>(o, d, lo, hi, rays);
    else fill_rays<double>(o, d, lo, hi, rays);
    return rays;
}


// A flag that must be True or False (numpy's bool too): anything else is a TypeError, not a
// truthy guess (stats=1 or return_counts="no" would otherwise mean something).
inline bool flag_arg(const py::handle& flag, const char* name) {
    if (PyBool_Check(flag.ptr())) return flag.ptr() == Py_True;
    if (py::isinstance(flag, py::module_::import("numpy").attr("bool_"))) return PyObject_IsTrue(flag.ptr()) == 1;
    throw py::type_error(std::string(name) + " must be True or False, got " +
                         std::string(py::str(py::type::handle_of(flag).attr("__name__"))));
}

// threads: None (every core: the core's 0) or a count in [1, max_threads].
constexpr int max_threads = 4096;

inline int threads_arg(const py::handle& threads) {
    if (threads.is_none()) return 0;
    if (PyBool_Check(threads.ptr()) || !PyIndex_Check(threads.ptr()))
        throw py::type_error("threads must be an int or None, got " + std::string(py::str(py::type::of(threads).attr("__name__"))));
    int overflow = 0;
    const long long n = PyLong_AsLongLongAndOverflow(py::reinterpret_steal<py::object>(PyNumber_Index(threads.ptr())).ptr(), &overflow);
    if (overflow > 0 || n > max_threads)
        throw py::value_error("threads must be at most " + std::to_string(max_threads) + ", got " + std::string(py::str(threads)));
    if (overflow < 0 || n < 1)
        throw py::value_error("threads must be >= 1 (or None for all cores), got " + std::string(py::str(threads)));
    return int(n);
}

}  // namespace kdcast::bindings
