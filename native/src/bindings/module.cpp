// The Python module kdcast._kdcast: each binding file registers its part.
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace kdcast::bindings {
void bind_core(py::module_& m);
void bind_render(py::module_& m);
void bind_collide(py::module_& m);
void bind_settings(py::module_& m);
}

PYBIND11_MODULE(_kdcast, m) {
    m.doc() = "kdcast native core: SAH kd-tree (Wald & Havran sweep), brute force, queries";
    kdcast::bindings::bind_core(m);
    kdcast::bindings::bind_render(m);
    kdcast::bindings::bind_collide(m);
    kdcast::bindings::bind_settings(m);
}
