// Python bindings of the core: KdTree, BruteForce, batched queries, sweep inspection.
// Arguments are validated here with the GIL held; the work itself runs with the GIL released.
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <string>

#include "build_args.hpp"
#include "choices.hpp"
#include "common.hpp"
#include "kdcast/brute_force.hpp"
#include "kdcast/kdtree.hpp"
#include "kdcast/packet_traversal.hpp"
#include "kdcast/parallel.hpp"
#include "kdcast/ray_batch.hpp"
#include "kdcast/simd.hpp"
#include "kdcast/sweep_builder.hpp"

namespace kdcast::bindings {

namespace {

// The closest-hit results of a batch, as numpy arrays.
struct Hits {
    py::array_t<float> t;
    py::array_t<std::int32_t> triangle;
    py::array_t<float> u, v;
};

// Per-ray work of a batch asked for with stats=True (ray_counts.hpp), as numpy arrays.
struct Counts {
    py::array_t<std::uint32_t> nodes, leaves, tests;
    explicit Counts(py::ssize_t n) : nodes(n), leaves(n), tests(n) {}
};

// Fills `counts` from one RayCounts per ray.
void store_counts(const std::vector<RayCounts>& per_ray, Counts& counts) {
    std::uint32_t* n = counts.nodes.mutable_data();
    std::uint32_t* l = counts.leaves.mutable_data();
    std::uint32_t* t = counts.tests.mutable_data();
    for (std::size_t i = 0; i < per_ray.size(); ++i) {
        n[i] = per_ray[i].nodes; l[i] = per_ray[i].leaves; t[i] = per_ray[i].tests;
    }
}

std::uint64_t total(const py::array_t<std::uint32_t>& a) {
    std::uint64_t sum = 0;
    for (py::ssize_t i = 0; i < a.size(); ++i) sum += a.data()[i];
    return sum;
}

template <class Test, class Accel>
py::object intersect_with(const Accel& accel, const py::handle& origins, const py::handle& directions,
                          const py::handle& t_min, const py::handle& t_max, int n_threads, RayOrder order, bool stats) {
    using Real = typename Test::Real;
    const std::vector<RayT<Real>> rays = rays_from_arrays<Real>(origins, directions, t_min, t_max);
    const py::ssize_t n = py::ssize_t(rays.size());
    Hits out{py::array_t<float>(n), py::array_t<std::int32_t>(n), py::array_t<float>(n), py::array_t<float>(n)};
    float* t = out.t.mutable_data();
    std::int32_t* tri = out.triangle.mutable_data();
    float* u = out.u.mutable_data();
    float* v = out.v.mutable_data();
    std::vector<RayCounts> per_ray(stats ? rays.size() : 0);
    {
        py::gil_scoped_release release;
        intersect_batch<Test>(accel, rays.data(), rays.size(), order, n_threads, stats ? per_ray.data() : nullptr,
                              [&](std::size_t i, const HitT<Real>& hit) {
                                  t[i] = float(hit.t); tri[i] = hit.triangle; u[i] = float(hit.u); v[i] = float(hit.v);
                              });
    }
    if (!stats) return py::cast(std::move(out));
    Counts counts(n);
    store_counts(per_ray, counts);
    return py::make_tuple(std::move(out), std::move(counts));
}

template <class Accel>
py::object intersect_query(const Accel& accel, const py::handle& origins, const py::handle& directions,
                           const py::handle& t_min, const py::handle& t_max, const py::handle& threads,
                           const std::string& intersector, const py::handle& stats_obj, const std::string& ray_order) {
    const int n_threads = threads_arg(threads);
    const bool stats = flag_arg(stats_obj, "stats");
    const RayOrder order = choice_arg(ray_orders, ray_order, "ray_order");
    // Which ray–triangle test a query uses (triangle.hpp): the speed / accuracy knob of a query.
    switch (choice_arg(triangle_tests, intersector, "intersector")) {
        case TriangleTest::fast: return intersect_with<MollerTrumboreTest>(accel, origins, directions, t_min, t_max, n_threads, order, stats);
        case TriangleTest::float64: return intersect_with<Float64Test>(accel, origins, directions, t_min, t_max, n_threads, order, stats);
        default: return intersect_with<WatertightTest>(accel, origins, directions, t_min, t_max, n_threads, order, stats);
    }
}

template <class Test, class Accel>
py::object occluded_with(const Accel& accel, const py::handle& origins, const py::handle& directions,
                         const py::handle& t_max, const py::handle& t_min, int n_threads, RayOrder order, bool stats) {
    using Real = typename Test::Real;
    const std::vector<RayT<Real>> rays = rays_from_arrays<Real>(origins, directions, t_min, t_max);
    py::array_t<bool> out(py::ssize_t(rays.size()));
    bool* o = out.mutable_data();
    std::vector<RayCounts> per_ray(stats ? rays.size() : 0);
    {
        py::gil_scoped_release release;
        occluded_batch<Test>(accel, rays.data(), rays.size(), order, n_threads, stats ? per_ray.data() : nullptr,
                             [&](std::size_t i, bool hit) { o[i] = hit; });
    }
    if (!stats) return std::move(out);
    Counts counts(py::ssize_t(rays.size()));
    store_counts(per_ray, counts);
    return py::make_tuple(std::move(out), std::move(counts));
}

template <class Accel>
py::object occluded_query(const Accel& accel, const py::handle& origins, const py::handle& directions,
                          const py::handle& t_max, const py::handle& t_min, const py::handle& threads,
                          const std::string& intersector, const py::handle& stats_obj, const std::string& ray_order) {
    if (t_max.is_none()) throw py::type_error("occluded() needs t_max (a scalar or one value per ray)");
    const int n_threads = threads_arg(threads);
    const bool stats = flag_arg(stats_obj, "stats");
    const RayOrder order = choice_arg(ray_orders, ray_order, "ray_order");
    switch (choice_arg(triangle_tests, intersector, "intersector")) {
        case TriangleTest::fast: return occluded_with<MollerTrumboreTest>(accel, origins, directions, t_max, t_min, n_threads, order, stats);
        case TriangleTest::float64: return occluded_with<Float64Test>(accel, origins, directions, t_max, t_min, n_threads, order, stats);
        default: return occluded_with<WatertightTest>(accel, origins, directions, t_max, t_min, n_threads, order, stats);
    }
}

std::shared_ptr<KdTree> build_tree(const py::handle& vertices, const py::handle& triangles, double traversal_cost,
                                   double intersection_cost, double empty_bonus, std::optional<int> max_depth,
                                   bool clip, const py::handle& threads, const py::handle& progress,
                                   double max_duplication, long long leaf_size, long long leaf_block,
                                   const std::string& algorithm) {
    SweepConfig config = make_config(traversal_cost, intersection_cost, empty_bonus, max_depth, clip, threads,
                                     max_duplication, leaf_size, leaf_block);
    config.algorithm = choice_arg(build_algorithms, algorithm, "algorithm");
    const SweepBuilder builder(config);
    check_progress(progress);
    Mesh mesh = mesh_from_arrays(vertices, triangles);
    std::shared_ptr<KdTree> tree;
    build_with_progress(progress, "kd-tree build cancelled by the progress callback", [&](BuildMonitor* monitor) {
        tree = std::make_shared<KdTree>(builder.build(std::move(mesh), monitor));
    });
    return tree;
}

py::dict stats_dict(const KdTreeStats& s) {
    py::dict d;
    d["triangles"] = s.triangles;
    d["nodes"] = s.nodes;
    d["leaves"] = s.leaves;
    d["empty_leaves"] = s.empty_leaves;
    d["min_depth"] = s.min_depth;
    d["max_depth"] = s.max_depth;
    d["references"] = s.references;
    d["sah_cost"] = s.sah_cost;
    d["expected_nodes"] = s.expected_nodes;
    d["expected_tests"] = s.expected_tests;
    d["traversal_cost"] = decimal(float(s.traversal_cost));
    d["intersection_cost"] = decimal(float(s.intersection_cost));
    d["build_seconds"] = s.build_seconds;
    d["memory_bytes"] = s.memory_bytes;
    return d;
}

py::tuple boxes(const KdTree& tree) {
    const py::ssize_t n = py::ssize_t(tree.nodes().size());
    py::array_t<float> lower({n, py::ssize_t(3)}), upper({n, py::ssize_t(3)});
    py::array_t<std::int32_t> depth(n);
    float* lo = lower.mutable_data();
    float* hi = upper.mutable_data();
    std::int32_t* d = depth.mutable_data();
    std::size_t i = 0;
    tree.for_each_node([&](std::uint32_t, const BBox3f& box, int node_depth) {
        for (int k = 0; k < 3; ++k) { lo[3 * i + k] = box.lower[k]; hi[3 * i + k] = box.upper[k]; }
        d[i] = node_depth;
        ++i;
    });
    return py::make_tuple(lower, upper, depth);
}

// The node layout in boxes() order, for code that walks the tree itself (a re-traversal in a
// test, a visualisation): axis (0..2 for interior nodes, -1 for leaves), split position (NaN for
// leaves), the below and above children's indices (in this order; -1 for leaves) and each
// leaf's triangle count (0 for interior nodes); leaf_triangles() lists the triangles.
py::dict node_layout(const KdTree& tree) {
    const std::vector<KdNode>& nodes = tree.nodes();
    const py::ssize_t n = py::ssize_t(nodes.size());
    py::array_t<std::int8_t> axis(n);
    py::array_t<float> split(n);
    py::array_t<std::int32_t> below(n), above(n), count(n);
    // boxes() order is a pre-order walk; the storage order may differ (parallel subtrees are
    // spliced), so map storage indices to walk positions first.
    std::vector<std::int32_t> position(nodes.size(), -1);
    std::vector<std::uint32_t> order;
    order.reserve(nodes.size());
    tree.for_each_node([&](std::uint32_t index, const BBox3f&, int) {
        position[index] = std::int32_t(order.size());
        order.push_back(index);
    });
    for (std::size_t i = 0; i < order.size(); ++i) {
        const KdNode& node = nodes[order[i]];
        const bool leaf = node.is_leaf();
        axis.mutable_data()[i] = leaf ? std::int8_t(-1) : std::int8_t(node.split_axis());
        split.mutable_data()[i] = leaf ? std::numeric_limits<float>::quiet_NaN() : node.split_position();
        below.mutable_data()[i] = leaf ? -1 : position[order[i] + 1];
        above.mutable_data()[i] = leaf ? -1 : position[node.above_child()];
        count.mutable_data()[i] = leaf ? std::int32_t(node.ref_count()) : 0;
    }
    py::dict d;
    d["axis"] = axis;
    d["split"] = split;
    d["below"] = below;
    d["above"] = above;
    d["triangle_count"] = count;
    return d;
}

// Per node in boxes() order: whether it is a leaf.
py::array_t<bool> leaf_mask(const KdTree& tree) {
    py::array_t<bool> mask(py::ssize_t(tree.nodes().size()));
    bool* m = mask.mutable_data();
    std::size_t i = 0;
    tree.for_each_node([&](std::uint32_t index, const BBox3f&, int) { m[i++] = tree.nodes()[index].is_leaf(); });
    return mask;
}

// One entry per node in boxes() order: the leaf's triangle indices, or None for interior nodes.
py::list leaf_triangles(const KdTree& tree) {
    py::list out;
    tree.for_each_node([&](std::uint32_t index, const BBox3f&, int) {
        const KdNode& n = tree.nodes()[index];
        if (!n.is_leaf()) {
            out.append(py::none());
            return;
        }
        py::array_t<std::int32_t> tris(py::ssize_t(n.ref_count()));
        for (std::uint32_t k = 0; k < n.ref_count(); ++k) tris.mutable_data()[k] = std::int32_t(tree.refs()[n.first_ref() + k]);
        out.append(tris);
    });
    return out;
}

const char* event_type_name(EventType t) {
    switch (t) {
        case EventType::end: return "end";
        case EventType::planar: return "planar";
        case EventType::start: return "start";
    }
    return "?";
}

BBox3f voxel_arg(const py::handle& lower, const py::handle& upper) {
    const Vec3d lo = point_arg(lower, "voxel_lower"), hi = point_arg(upper, "voxel_upper");
    if (max_component(abs(lo)) > max_position || max_component(abs(hi)) > max_position)
        throw py::value_error("voxel_lower and voxel_upper must lie within +-1e12");
    const BBox3f box{Vec3f(lo), Vec3f(hi)};
    if (box.empty()) throw py::value_error("voxel_lower must not exceed voxel_upper on any axis");
    return box;
}

py::dict sweep_trace(const py::handle& vertices, const py::handle& triangles, const py::handle& voxel_lower,
                     const py::handle& voxel_upper, double traversal_cost, double intersection_cost,
                     double empty_bonus, bool clip, long long leaf_block) {
    const Mesh mesh = mesh_from_arrays(vertices, triangles);
    const BBox3f voxel = voxel_arg(voxel_lower, voxel_upper);
    const SweepBuilder builder(make_config(traversal_cost, intersection_cost, empty_bonus, std::nullopt, clip, py::int_(1),
                                           SweepConfig().max_duplication, SweepConfig().leaf_size, leaf_block));
    const SweepTrace tr = builder.trace(mesh, voxel);
    py::list events, groups, candidates;
    for (int axis = 0; axis < 3; ++axis) {
        py::list ev, gr;
        for (const SweepEvent& e : tr.events[axis]) ev.append(py::make_tuple(e.position, event_type_name(e.type), e.ref));
        for (const EventGroup& g : tr.groups[axis]) gr.append(py::make_tuple(g.position, g.ends, g.planars, g.starts));
        events.append(ev);
        groups.append(gr);
    }
    for (const SweepCandidate& c : tr.candidates)
        candidates.append(py::make_tuple(c.axis, c.position, c.n_left, c.n_planar, c.n_right, c.cost_planar_left,
                                         c.cost_planar_right));
    py::dict d;
    d["events"] = events;
    d["groups"] = groups;
    d["candidates"] = candidates;
    if (tr.best.valid()) {
        py::dict b;
        b["axis"] = tr.best.axis;
        b["position"] = tr.best.position;
        b["side"] = tr.best.side == PlanarSide::left ? "left" : "right";
        b["cost"] = tr.best.cost;
        b["n_left"] = tr.best.n_left;
        b["n_planar"] = tr.best.n_planar;
        b["n_right"] = tr.best.n_right;
        d["best"] = b;
    } else {
        d["best"] = py::none();
    }
    d["leaf_cost"] = tr.leaf_cost;
    d["split"] = tr.split;
    return d;
}

}  // namespace

void bind_core(py::module_& m) {
    // Every build argument's default is SweepConfig's (kdcast.DEFAULTS shows the same values).
    const SweepConfig defaults;
    py::class_<Hits>(m, "Hits", "Closest-hit results of a ray batch: t (inf on miss), triangle (-1 on miss), u, v.")
        .def_readonly("t", &Hits::t)
        .def_readonly("triangle", &Hits::triangle)
        .def_readonly("u", &Hits::u)
        .def_readonly("v", &Hits::v)
        .def_property_readonly("hit", [](const Hits& h) {
            py::array_t<bool> mask(h.triangle.size());
            for (py::ssize_t i = 0; i < h.triangle.size(); ++i) mask.mutable_data()[i] = h.triangle.data()[i] >= 0;
            return mask;
        }, "bool mask of the rays that hit")
        .def("__len__", [](const Hits& h) { return h.t.size(); })
        .def("__repr__", [](const Hits& h) { return "<kdcast.Hits of " + std::to_string(h.t.size()) + " rays>"; });

    py::class_<Counts>(m, "RayCounts",
        "What each ray of a query with stats=True cost: nodes (interior nodes visited), leaves (leaves\n"
        "visited, empty ones too) and tests (ray-triangle tests), uint32 arrays, one value per ray\n"
        "(uint32 cannot overflow: a ray visits each node once and tests at most the references of the\n"
        "leaves it visits). A ray that misses the tree's root box counts 0. Rays traced as a packet are\n"
        "charged everything their packet did while they were active, so each ray's counts equal its\n"
        "single-ray counts. BruteForce: no nodes, one leaf (the list), one test per triangle up to the\n"
        "answer. totals: the sums (Python ints) and the ray count.")
        .def_readonly("nodes", &Counts::nodes)
        .def_readonly("leaves", &Counts::leaves)
        .def_readonly("tests", &Counts::tests)
        .def_property_readonly("totals", [](const Counts& c) {
            py::dict d;
            d["rays"] = c.nodes.size();
            d["nodes"] = total(c.nodes);
            d["leaves"] = total(c.leaves);
            d["tests"] = total(c.tests);
            return d;
        }, "{'rays', 'nodes', 'leaves', 'tests'}: the ray count and the sums over the rays")
        .def("cost", [](const Counts& c, double traversal_cost, double intersection_cost) {
            py::array_t<double> out(c.nodes.size());
            for (py::ssize_t i = 0; i < c.nodes.size(); ++i)
                out.mutable_data()[i] = traversal_cost * c.nodes.data()[i] + intersection_cost * c.tests.data()[i];
            return out;
        }, py::arg("traversal_cost"), py::arg("intersection_cost"),
        "K_T * nodes + K_I * tests per ray (float64): the SAH's cost of each ray; compare its mean\n"
        "over the rays that entered the tree with K_T * tree.stats['expected_nodes'] + K_I *\n"
        "tree.stats['expected_tests'], the builder's prediction in the same units (K_T, K_I =\n"
        "stats['traversal_cost'], stats['intersection_cost']). stats['sah_cost'], the cost the\n"
        "builder minimised, charges K_I per block of leaf_block triangles, so it runs lower.")
        .def("__len__", [](const Counts& c) { return c.nodes.size(); })
        .def("__repr__", [](const Counts& c) {
            return "<kdcast.RayCounts of " + std::to_string(c.nodes.size()) + " rays: " + std::to_string(total(c.nodes)) +
                   " nodes, " + std::to_string(total(c.leaves)) + " leaves, " + std::to_string(total(c.tests)) + " tests>";
        });

    py::class_<KdTree, std::shared_ptr<KdTree>>(m, "KdTree",
        "SAH kd-tree over a triangle mesh, built with the sweep of Wald & Havran 2006 (O(N log^2 N), or\n"
        "O(N log N) with algorithm='nlogn': the same tree).")
        .def(py::init(&build_tree), py::arg("vertices"), py::arg("triangles"), py::kw_only(),
             py::arg("traversal_cost") = decimal(defaults.traversal_cost), py::arg("intersection_cost") = decimal(defaults.intersection_cost),
             py::arg("empty_bonus") = decimal(defaults.empty_bonus), py::arg("max_depth") = py::none(),
             py::arg("clip") = defaults.clip, py::arg("threads") = py::none(), py::arg("progress") = py::none(),
             py::arg("max_duplication") = decimal(defaults.max_duplication), py::arg("leaf_size") = defaults.leaf_size,
             py::arg("leaf_block") = defaults.leaf_block, py::arg("algorithm") = name_of(build_algorithms, defaults.algorithm),
             "Builds the tree. max_duplication bounds the references at that many per triangle.\n"
             "leaf_size: nodes with at most this many triangles become leaves without a sweep (0: SAH only).\n"
             "leaf_block: the SAH charges intersection_cost per block of this many triangles of a leaf\n"
             "(a leaf test takes several at once); 1 charges it per triangle, Wald & Havran's model.\n"
             "algorithm: 'nlog2n' (sort every node's events) or 'nlogn' (sort once at the root, then\n"
             "splice and merge); both build the identical tree.\n"
             "progress(fraction) -> bool is called from this thread about every 40 ms;\n"
             "returning False stops the build and raises kdcast.Cancelled.")
        .def_property_readonly("stats", [](const KdTree& t) { return stats_dict(t.stats()); })
        .def_property_readonly("bounds", [](const KdTree& t) {
            const BBox3f& b = t.bounds();
            return py::make_tuple(py::make_tuple(b.lower.x, b.lower.y, b.lower.z), py::make_tuple(b.upper.x, b.upper.y, b.upper.z));
        })
        .def("intersect", &intersect_query<KdTree>, py::arg("origins"), py::arg("directions"),
             py::arg("t_min") = 0.0, py::arg("t_max") = py::none(), py::arg("threads") = py::none(),
             py::arg("intersector") = name_of(triangle_tests, default_triangle_test), py::arg("stats") = false,
             py::arg("ray_order") = name_of(ray_orders, default_ray_order),
             "Closest hit of each ray with t in [t_min, t_max]. intersector: 'watertight' (default),\n"
             "'fast' (Moller-Trumbore, not watertight) or 'float64' (watertight in double on float64 rays).\n"
             "stats=True returns (hits, kdcast.RayCounts): each ray's nodes, leaves and triangle tests.\n"
             "ray_order: 'auto' (default: a batch whose order fills few packets is traced sorted into a\n"
             "coherent one, window by window where consecutive rays start near each other), 'given' or\n"
             "'sorted' (the whole batch); the hits and counts are the same either way.")
        .def("occluded", &occluded_query<KdTree>, py::arg("origins"), py::arg("directions"), py::arg("t_max"),
             py::arg("t_min") = 0.0, py::arg("threads") = py::none(),
             py::arg("intersector") = name_of(triangle_tests, default_triangle_test), py::arg("stats") = false,
             py::arg("ray_order") = name_of(ray_orders, default_ray_order),
             "Whether anything is hit with t in [t_min, t_max] (any hit, early exit).\n"
             "stats=True returns (occluded, kdcast.RayCounts); tests stop at the answering hit.\n"
             "ray_order: as in intersect().")
        .def("_trace_plan",
             [](const KdTree& tree, const py::handle& origins, const py::handle& directions, const std::string& ray_order) {
                 const std::vector<Ray> rays = rays_from_arrays<float>(origins, directions, py::float_(0.0), py::none());
                 switch (trace_plan<WatertightTest, KdTree>(choice_arg(ray_orders, ray_order, "ray_order"), rays.data(), rays.size())) {
                     case TracePlan::windows: return "windows";
                     case TracePlan::whole: return "whole";
                     default: return "given";
                 }
             },
             py::arg("origins"), py::arg("directions"), py::arg("ray_order") = name_of(ray_orders, default_ray_order),
             "How intersect() / occluded() would trace these rays (ray_batch.hpp): 'given' (in their\n"
             "order), 'windows' (each window of consecutive rays sorted on its own) or 'whole' (the\n"
             "whole batch sorted). For tests and benchmarks; the hits never depend on it.")
        .def("boxes", &boxes,
             "(lower, upper, depth) of every node in depth-first pre-order: a parent, then its whole\n"
             "below subtree, then its above subtree.")
        .def("leaf_mask", &leaf_mask, "bool per node in boxes() order: True for leaves.")
        .def("nodes", &node_layout,
             "The node layout in boxes() order: {'axis' int8 (0, 1, 2; -1 for leaves), 'split' float32\n"
             "(NaN for leaves), 'below', 'above' int32 (the children's indices in boxes() order; -1 for\n"
             "leaves), 'triangle_count' int32 (a leaf's references)}. The below child holds the side\n"
             "x[axis] <= split.")
        .def("leaf_triangles", &leaf_triangles, "Per node in boxes() order: a leaf's triangle indices, None for interior nodes.")
        .def_static("default_max_depth", &SweepBuilder::default_max_depth, py::arg("triangles"),
                    "round(8 + 1.3 log2 N): the depth limit used when max_depth is None.")
        .def("__repr__", [](const KdTree& t) {
            return "<kdcast.KdTree " + std::to_string(t.stats().triangles) + " triangles, " +
                   std::to_string(t.stats().nodes) + " nodes>";
        });

    py::class_<BruteForce, std::shared_ptr<BruteForce>>(m, "BruteForce",
        "The linear list: every ray tests every triangle. Same queries as KdTree.")
        .def(py::init([](const py::handle& vertices, const py::handle& triangles) {
                 return std::make_shared<BruteForce>(mesh_from_arrays(vertices, triangles));
             }),
             py::arg("vertices"), py::arg("triangles"))
        .def_property_readonly("stats", [](const BruteForce& b) {
            py::dict d;
            d["triangles"] = b.mesh().size();
            d["memory_bytes"] = b.memory_bytes();
            return d;
        })
        .def("intersect", &intersect_query<BruteForce>, py::arg("origins"), py::arg("directions"),
             py::arg("t_min") = 0.0, py::arg("t_max") = py::none(), py::arg("threads") = py::none(),
             py::arg("intersector") = name_of(triangle_tests, default_triangle_test), py::arg("stats") = false,
             py::arg("ray_order") = name_of(ray_orders, default_ray_order),
             "As KdTree.intersect. With stats=True every ray counts 0 nodes, 1 leaf (the list) and one\n"
             "test per non-degenerate triangle. ray_order is accepted and changes nothing (no packets).")
        .def("occluded", &occluded_query<BruteForce>, py::arg("origins"), py::arg("directions"), py::arg("t_max"),
             py::arg("t_min") = 0.0, py::arg("threads") = py::none(),
             py::arg("intersector") = name_of(triangle_tests, default_triangle_test), py::arg("stats") = false,
             py::arg("ray_order") = name_of(ray_orders, default_ray_order),
             "As KdTree.occluded; with stats=True the tests stop at the first hit in triangle order.")
        .def("__repr__", [](const BruteForce& b) { return "<kdcast.BruteForce " + std::to_string(b.mesh().size()) + " triangles>"; });

    m.def("sweep_trace", &sweep_trace, py::arg("vertices"), py::arg("triangles"), py::arg("voxel_lower"),
          py::arg("voxel_upper"), py::kw_only(), py::arg("traversal_cost") = decimal(defaults.traversal_cost),
          py::arg("intersection_cost") = decimal(defaults.intersection_cost), py::arg("empty_bonus") = decimal(defaults.empty_bonus),
          py::arg("clip") = defaults.clip, py::arg("leaf_block") = defaults.leaf_block,
          "Runs gather / sort / group / sweep / terminate / split-plane at one node and returns what each saw.");

    m.def("_sweep_step_locations", [] {
        py::dict d;
        for (const auto& [name, file, first, last] : sweep_step_locations()) d[py::str(name)] = py::make_tuple(file, first, last);
        return d;
    });
    m.def("hardware_threads", &hardware_threads, "Threads used when threads=None.");
    m.def("simd_levels", &simd_levels,
          "The SIMD levels this CPU can run, fastest first ('avx512', 'avx2', 'sse', ...): which copy of "
          "the ray-packet kernels runs, and whether the builder sorts short event lists with AVX2.");
    m.def("simd_level", &simd_level, "The SIMD level in use.");
    m.def(
        "set_simd_level",
        [](const std::string& level) {
            try {
                set_simd_level(level);
            } catch (const std::invalid_argument& e) {
                throw py::value_error(std::string(e.what()) + "; this CPU runs: " + [] {
                    std::string names;
                    for (const std::string& n : simd_levels()) names += (names.empty() ? "" : ", ") + n;
                    return names;
                }());
            }
        },
        py::arg("level"),
        "Picks the SIMD level (for benchmarks and tests); every level returns the same hits and builds "
        "the same trees.");
}

}  // namespace kdcast::bindings
