// kdcast._settings(): every setting's default and the values the bindings and the core accept,
// read from the same structs and constants they use. kdcast.DEFAULTS is built from it.
#include "choices.hpp"
#include "common.hpp"
#include "kdcast/kdtree.hpp"

namespace kdcast::bindings {

namespace {

py::dict number(const py::object& fallback, const py::object& minimum, const py::object& maximum) {
    py::dict d;
    d["default"] = fallback;
    d["minimum"] = minimum;
    d["maximum"] = maximum;
    return d;
}

template <class E, std::size_t N>
py::dict choice(const std::array<Named<E>, N>& table, E fallback) {
    py::list names;
    for (const Named<E>& entry : table) names.append(entry.name);
    py::dict d;
    d["default"] = name_of(table, fallback);
    d["choices"] = py::tuple(names);
    return d;
}

py::dict flag(bool fallback) {
    py::dict d;
    d["default"] = fallback;
    return d;
}

// float32 values as Python floats (their shortest decimal), integers as ints.
py::object real(float x) { return py::float_(decimal(x)); }
py::object integer(long long x) { return py::int_(x); }

py::dict settings() {
    const SweepConfig build;
    const RenderSettings render;
    using L = SweepLimits;
    const py::object none = py::none();
    constexpr float inf = std::numeric_limits<float>::infinity();
    py::dict d;
    // KdTree
    d["traversal_cost"] = number(real(build.traversal_cost), real(L::min_cost), real(L::max_cost));
    d["intersection_cost"] = number(real(build.intersection_cost), real(L::min_cost), real(L::max_cost));
    d["empty_bonus"] = number(real(build.empty_bonus), real(L::min_empty_bonus), real(L::max_empty_bonus));
    d["max_depth"] = number(none, integer(0), integer(KdTree::max_supported_depth));  // None: automatic
    d["clip"] = flag(build.clip);
    d["leaf_size"] = number(integer(build.leaf_size), integer(0), integer(L::max_leaf_size));
    d["max_duplication"] = number(real(build.max_duplication), real(L::min_max_duplication), real(inf));
    d["algorithm"] = choice(build_algorithms, build.algorithm);
    // Queries, kdcast.render and kdcast.collide
    d["threads"] = number(none, integer(1), integer(max_threads));  // None: all cores
    d["intersector"] = choice(triangle_tests, default_triangle_test);
    // kdcast.render
    d["shading"] = choice(shading_models, render.shading);
    d["shadows"] = flag(render.shadows);
    d["smooth_normals"] = flag(render.smooth_normals);
    d["shadow_offset"] = choice(shadow_offsets, render.shadow_offset);
    d["cost"] = choice(cost_measures, render.cost);
    d["width"] = number(none, integer(1), integer(max_image_side));  // required: no default
    d["height"] = number(none, integer(1), integer(max_image_side));
    return d;
}

}  // namespace

void bind_settings(py::module_& m) {
    m.def("_settings", &settings,
          "{name: {'default', and 'minimum' and 'maximum' (inclusive) or 'choices'}}: what kdcast.DEFAULTS is built from.");
}

}  // namespace kdcast::bindings
