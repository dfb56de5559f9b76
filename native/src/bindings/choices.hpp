// The names Python uses for each enum argument, one table per enum. Parsing, the error messages,
// the arguments' defaults and kdcast.DEFAULTS all read these tables.
#pragma once
#include <array>
#include <string>

#include "common.hpp"
#include "kdcast/render.hpp"
#include "kdcast/sweep_builder.hpp"

namespace kdcast::bindings {

template <class E>
struct Named {
    const char* name;
    E value;
};

inline constexpr std::array<Named<TriangleTest>, 3> triangle_tests{
    {{"watertight", TriangleTest::watertight}, {"fast", TriangleTest::fast}, {"float64", TriangleTest::float64}}};
inline constexpr std::array<Named<ShadowOffset>, 2> shadow_offsets{
    {{"scaled", ShadowOffset::scaled}, {"fixed", ShadowOffset::fixed}}};
inline constexpr std::array<Named<ShadingModel>, 3> shading_models{
    {{"simple", ShadingModel::simple}, {"brdf", ShadingModel::brdf}, {"cost", ShadingModel::cost}}};
inline constexpr std::array<Named<CostMeasure>, 4> cost_measures{
    {{"nodes", CostMeasure::nodes}, {"leaves", CostMeasure::leaves}, {"tests", CostMeasure::tests},
     {"sah", CostMeasure::sah}}};
inline constexpr std::array<Named<BuildAlgorithm>, 2> build_algorithms{
    {{"nlog2n", BuildAlgorithm::nlog2n}, {"nlogn", BuildAlgorithm::nlogn}}};

// Queries have no settings struct: they default to the renderer's ray-triangle test.
inline constexpr TriangleTest default_triangle_test = RenderSettings{}.triangle_test;

template <class E, std::size_t N>
const char* name_of(const std::array<Named<E>, N>& table, E value) {
    for (const Named<E>& entry : table)
        if (entry.value == value) return entry.name;
    return "?";
}

// "'a', 'b' or 'c'"
template <class E, std::size_t N>
std::string name_list(const std::array<Named<E>, N>& table) {
    std::string out;
    for (std::size_t i = 0; i < N; ++i)
        out += std::string(i == 0 ? "" : (i + 1 == N ? " or " : ", ")) + "'" + table[i].name + "'";
    return out;
}

// The value named `given`; anything else is a ValueError listing the names, then `note`.
template <class E, std::size_t N>
E choice_arg(const std::array<Named<E>, N>& table, const std::string& given, const char* argument,
             const std::string& note = "") {
    for (const Named<E>& entry : table)
        if (given == entry.name) return entry.value;
    throw py::value_error(std::string(argument) + " must be " + name_list(table) + ", got '" + given + "'" + note);
}

// The same for an argument that may not even be a string.
template <class E, std::size_t N>
E choice_arg(const std::array<Named<E>, N>& table, const py::handle& given, const char* argument,
             const std::string& note = "") {
    if (!py::isinstance<py::str>(given))
        throw py::type_error(std::string(argument) + " must be " + name_list(table) + ", got " +
                             std::string(py::str(py::type::handle_of(given).attr("__name__"))));
    return choice_arg(table, given.cast<std::string>(), argument, note);
}

}  // namespace kdcast::bindings
