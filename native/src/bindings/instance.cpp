// Python bindings of the two-level tree: kdcast.InstanceTree and kdcast.InstanceHits.
// Arguments are validated here with the GIL held; builds and queries run with it released.
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <string>

#include "build_args.hpp"
#include "common.hpp"
#include "instance_handle.hpp"
#include "kdcast/instance_tree.hpp"
#include "kdcast/parallel.hpp"

namespace kdcast::bindings {

namespace {

// The closest-hit results of a batch: KdTree's Hits plus the instance.
struct InstanceHits {
    py::array_t<float> t;
    py::array_t<std::int32_t> triangle, instance;
    py::array_t<float> u, v;
};

// Rays per chunk handed to a worker, as for KdTree's queries.
constexpr std::size_t query_grain = 1024;

std::string type_name(const py::handle& obj) { return std::string(py::str(py::type::handle_of(obj).attr("__name__"))); }

std::vector<InstanceTree::MeshTree> meshes_arg(const py::handle& meshes) {
    if (meshes.is_none() || !py::isinstance<py::iterable>(meshes) || py::isinstance<py::str>(meshes))
        throw py::type_error("meshes must be a sequence of kdcast.KdTree (one per unique mesh), got " + type_name(meshes));
    std::vector<InstanceTree::MeshTree> out;
    for (const py::handle item : meshes) {
        if (!py::isinstance<KdTree>(item))
            throw py::type_error("meshes[" + std::to_string(out.size()) + "] must be a kdcast.KdTree, got " + type_name(item));
        out.push_back(item.cast<std::shared_ptr<KdTree>>());
    }
    return out;
}

std::vector<std::uint32_t> instance_mesh_arg(const py::handle& obj, std::size_t meshes) {
    py::array a = as_array(obj, "instance_mesh");
    if (a.size() == 0 && a.ndim() == 1) return {};
    require_kind(a, "instance_mesh", "iu", "integer");
    if (a.ndim() != 1) throw py::value_error("instance_mesh must have shape (I,), got " + shape_string(a));
    auto d = converted<std::int64_t>(a);
    std::vector<std::uint32_t> out(std::size_t(d.shape(0)));
    for (std::size_t i = 0; i < out.size(); ++i) {
        const std::int64_t k = d.data()[i];
        if (k < 0 || std::uint64_t(k) >= meshes)
            throw py::value_error("instance_mesh[" + std::to_string(i) + "] is " + std::to_string(k) + ", outside [0, " +
                                  std::to_string(meshes) + ") (an index into meshes)");
        out[i] = std::uint32_t(k);
    }
    return out;
}

// (I, 4, 4) object -> world matrices, affine (last row 0, 0, 0, 1), finite; the core refuses the
// singular ones, naming them the same way.
std::vector<Affine3> instance_matrix_arg(const py::handle& obj, std::size_t instances) {
    py::array a = as_array(obj, "instance_matrix");
    if (instances == 0 && a.size() == 0) return {};
    require_kind(a, "instance_matrix", "fiu", "floating-point");
    if (a.ndim() != 3 || a.shape(1) != 4 || a.shape(2) != 4)
        throw py::value_error("instance_matrix must have shape (I, 4, 4) (object -> world, applied to column vectors), got " +
                              shape_string(a));
    if (std::size_t(a.shape(0)) != instances)
        throw py::value_error("instance_matrix has " + std::to_string(a.shape(0)) + " matrices but there are " +
                              std::to_string(instances) + " instances (one per instance_mesh entry)");
    auto d = converted<double>(a);
    const double* p = d.data();
    std::vector<Affine3> out(instances);
    for (std::size_t i = 0; i < instances; ++i, p += 16) {
        const std::string name = "instance_matrix[" + std::to_string(i) + "]";
        for (int k = 0; k < 16; ++k) {
            if (std::isnan(p[k])) throw py::value_error(name + " has a NaN entry");
            if (!std::isfinite(p[k])) throw py::value_error(name + " has an infinite entry");
        }
        // Blender's matrix_world and any product of affine matrices have this row exactly; a
        // projective row would bend straight rays.
        constexpr double tolerance = 1e-6;
        if (!(std::abs(p[12]) <= tolerance && std::abs(p[13]) <= tolerance && std::abs(p[14]) <= tolerance &&
              std::abs(p[15] - 1.0) <= tolerance))
            throw py::value_error(name + " is not affine: its last row must be (0, 0, 0, 1), got (" +
                                  number_string(p[12]) + ", " + number_string(p[13]) + ", " + number_string(p[14]) +
                                  ", " + number_string(p[15]) + ")");
        for (int k = 0; k < 12; ++k) out[i].m[std::size_t(k)] = p[k];
    }
    return out;
}

std::shared_ptr<InstanceTreeHandle> build_instance_tree(const py::handle& meshes_obj, const py::handle& instance_mesh,
                                                        const py::handle& instance_matrix, double traversal_cost,
                                                        double intersection_cost, double empty_bonus,
                                                        std::optional<int> max_depth, const py::handle& threads,
                                                        const py::handle& progress) {
    const SweepConfig config = make_config(traversal_cost, intersection_cost, empty_bonus, max_depth, true, threads);
    check_progress(progress);
    std::vector<InstanceTree::MeshTree> meshes = meshes_arg(meshes_obj);
    std::vector<std::uint32_t> mesh_of = instance_mesh_arg(instance_mesh, meshes.size());
    std::vector<Affine3> to_world = instance_matrix_arg(instance_matrix, mesh_of.size());
    std::shared_ptr<const InstanceTree> tree;
    build_with_progress(progress, "instance tree build cancelled by the progress callback", [&](BuildMonitor* monitor) {
        tree = std::make_shared<const InstanceTree>(std::move(meshes), std::move(mesh_of), std::move(to_world), config,
                                                    monitor);
    });
    return std::make_shared<InstanceTreeHandle>(std::move(tree));
}

void update(InstanceTreeHandle& handle, const py::handle& instance_matrix, const py::handle& progress) {
    check_progress(progress);
    const std::shared_ptr<const InstanceTree> current = handle.get();
    std::vector<Affine3> to_world = instance_matrix_arg(instance_matrix, current->instance_count());
    std::shared_ptr<const InstanceTree> next;
    build_with_progress(progress, "instance tree update cancelled by the progress callback", [&](BuildMonitor* monitor) {
        next = std::make_shared<const InstanceTree>(current->moved(std::move(to_world), monitor));
    });
    handle.set(std::move(next));
}

InstanceHits intersect(const InstanceTreeHandle& handle, const py::handle& origins, const py::handle& directions,
                       const py::handle& t_min, const py::handle& t_max, const py::handle& threads) {
    const int n_threads = threads_arg(threads);
    const std::vector<Ray> rays = rays_from_arrays<float>(origins, directions, t_min, t_max);
    const std::shared_ptr<const InstanceTree> tree = handle.get();
    const py::ssize_t n = py::ssize_t(rays.size());
    InstanceHits out{py::array_t<float>(n), py::array_t<std::int32_t>(n), py::array_t<std::int32_t>(n),
                     py::array_t<float>(n), py::array_t<float>(n)};
    float* t = out.t.mutable_data();
    std::int32_t* tri = out.triangle.mutable_data();
    std::int32_t* inst = out.instance.mutable_data();
    float* u = out.u.mutable_data();
    float* v = out.v.mutable_data();
    {
        py::gil_scoped_release release;
        parallel_for(rays.size(), query_grain, n_threads, [&](std::size_t b, std::size_t e) {
            std::vector<InstanceHit> h(e - b);
            intersect_rays(*tree, &rays[b], e - b, h.data());
            for (std::size_t i = b; i < e; ++i) {
                const InstanceHit& hit = h[i - b];
                t[i] = hit.t; tri[i] = hit.triangle; inst[i] = hit.instance; u[i] = hit.u; v[i] = hit.v;
            }
        });
    }
    return out;
}

py::array_t<bool> occluded(const InstanceTreeHandle& handle, const py::handle& origins, const py::handle& directions,
                           const py::handle& t_max, const py::handle& t_min, const py::handle& threads) {
    if (t_max.is_none()) throw py::type_error("occluded() needs t_max (a scalar or one value per ray)");
    const int n_threads = threads_arg(threads);
    const std::vector<Ray> rays = rays_from_arrays<float>(origins, directions, t_min, t_max);
    const std::shared_ptr<const InstanceTree> tree = handle.get();
    py::array_t<bool> out(py::ssize_t(rays.size()));
    bool* o = out.mutable_data();
    {
        py::gil_scoped_release release;
        parallel_for(rays.size(), query_grain, n_threads,
                     [&](std::size_t b, std::size_t e) { occluded_rays(*tree, &rays[b], e - b, o + b); });
    }
    return out;
}

py::dict stats_dict(const InstanceTree& tree) {
    const InstanceTreeStats& s = tree.stats();
    py::dict d;
    d["instances"] = s.instances;
    d["meshes"] = s.meshes;
    d["unique_triangles"] = s.unique_triangles;
    d["instanced_triangles"] = s.instanced_triangles;
    d["nodes"] = s.top.nodes;
    d["leaves"] = s.top.leaves;
    d["empty_leaves"] = s.top.empty_leaves;
    d["references"] = s.top.references;
    d["min_depth"] = s.top.min_depth;
    d["max_depth"] = s.top.max_depth;
    d["sah_cost"] = s.top.sah_cost;
    d["build_seconds"] = s.build_seconds;
    d["top_level"] = s.top_level;
    d["memory_bytes"] = s.memory_bytes;
    return d;
}

py::tuple boxes(const InstanceTree& tree) {
    const BoxTree& top = tree.top();
    const py::ssize_t n = py::ssize_t(top.nodes().size());
    py::array_t<float> lower({n, py::ssize_t(3)}), upper({n, py::ssize_t(3)});
    py::array_t<std::int32_t> depth(n);
    float* lo = lower.mutable_data();
    float* hi = upper.mutable_data();
    std::int32_t* dp = depth.mutable_data();
    std::size_t i = 0;
    top.for_each_node([&](std::uint32_t, const BBox3f& box, int node_depth) {
        for (int k = 0; k < 3; ++k) { lo[3 * i + k] = box.lower[k]; hi[3 * i + k] = box.upper[k]; }
        dp[i] = node_depth;
        ++i;
    });
    return py::make_tuple(lower, upper, depth);
}

py::list leaf_instances(const InstanceTree& tree) {
    const BoxTree& top = tree.top();
    py::list out;
    top.for_each_node([&](std::uint32_t index, const BBox3f&, int) {
        const KdNode& n = top.nodes()[index];
        if (!n.is_leaf()) {
            out.append(py::none());
            return;
        }
        py::array_t<std::int32_t> ids(py::ssize_t(n.ref_count()));
        for (std::uint32_t k = 0; k < n.ref_count(); ++k) ids.mutable_data()[k] = std::int32_t(top.refs()[n.first_ref() + k]);
        out.append(ids);
    });
    return out;
}

py::tuple world_boxes(const InstanceTree& tree) {
    const py::ssize_t n = py::ssize_t(tree.instance_count());
    py::array_t<float> lower({n, py::ssize_t(3)}), upper({n, py::ssize_t(3)});
    float* lo = lower.mutable_data();
    float* hi = upper.mutable_data();
    for (std::size_t i = 0; i < tree.instance_count(); ++i) {
        const BBox3f& b = tree.world_box(i);
        for (int k = 0; k < 3; ++k) { lo[3 * i + k] = b.lower[k]; hi[3 * i + k] = b.upper[k]; }
    }
    return py::make_tuple(lower, upper);
}

py::array_t<double> instance_matrices(const InstanceTree& tree) {
    const py::ssize_t n = py::ssize_t(tree.instance_count());
    py::array_t<double> out({n, py::ssize_t(4), py::ssize_t(4)});
    double* p = out.mutable_data();
    for (std::size_t i = 0; i < tree.instance_count(); ++i, p += 16) {
        for (int k = 0; k < 12; ++k) p[k] = tree.to_world(i).m[std::size_t(k)];
        p[12] = p[13] = p[14] = 0.0;
        p[15] = 1.0;
    }
    return out;
}

}  // namespace

// The top-level builder on its own, for tests that pin it on hand-made boxes: (node lower, node
// upper, depth, per node the leaf's box indices or None, stats) in pre-order, like InstanceTree's.
py::tuple box_tree(const py::array_t<float, py::array::c_style | py::array::forcecast>& lower,
                   const py::array_t<float, py::array::c_style | py::array::forcecast>& upper, int bins,
                   double traversal_cost, double intersection_cost, double empty_bonus, std::optional<int> max_depth) {
    if (lower.ndim() != 2 || lower.shape(1) != 3 || upper.ndim() != 2 || upper.shape(1) != 3 ||
        lower.shape(0) != upper.shape(0))
        throw py::value_error("lower and upper must be (N, 3) arrays of the same shape");
    if (bins < 0) throw py::value_error("bins must be >= 0");
    SweepConfig config = make_config(traversal_cost, intersection_cost, empty_bonus, max_depth, true, py::int_(1));
    config.leaf_block = 1;
    std::vector<BBox3f> boxes(std::size_t(lower.shape(0)));
    for (std::size_t i = 0; i < boxes.size(); ++i)
        for (int k = 0; k < 3; ++k) {
            boxes[i].lower[k] = lower.data()[3 * i + std::size_t(k)];
            boxes[i].upper[k] = upper.data()[3 * i + std::size_t(k)];
        }
    BoxTree top;
    {
        py::gil_scoped_release release;
        top = SweepBuilder(config).build_binned(boxes, std::uint32_t(bins));
    }
    const py::ssize_t n = py::ssize_t(top.nodes().size());
    py::array_t<float> node_lower({n, py::ssize_t(3)}), node_upper({n, py::ssize_t(3)});
    py::array_t<std::int32_t> depth(n);
    py::list leaves;
    std::size_t i = 0;
    top.for_each_node([&](std::uint32_t index, const BBox3f& box, int node_depth) {
        for (int k = 0; k < 3; ++k) {
            node_lower.mutable_data()[3 * i + std::size_t(k)] = box.lower[k];
            node_upper.mutable_data()[3 * i + std::size_t(k)] = box.upper[k];
        }
        depth.mutable_data()[i++] = node_depth;
        const KdNode& node = top.nodes()[index];
        if (!node.is_leaf()) {
            leaves.append(py::none());
            return;
        }
        py::array_t<std::int32_t> ids(py::ssize_t(node.ref_count()));
        for (std::uint32_t r = 0; r < node.ref_count(); ++r) ids.mutable_data()[r] = std::int32_t(top.refs()[node.first_ref() + r]);
        leaves.append(ids);
    });
    const KdTreeStats& s = top.stats();
    py::dict stats;
    stats["nodes"] = s.nodes;
    stats["leaves"] = s.leaves;
    stats["empty_leaves"] = s.empty_leaves;
    stats["references"] = s.references;
    stats["min_depth"] = s.min_depth;
    stats["max_depth"] = s.max_depth;
    stats["sah_cost"] = s.sah_cost;
    return py::make_tuple(node_lower, node_upper, depth, leaves, stats);
}

void bind_instance(py::module_& m) {
    // The top level's build arguments default to SweepConfig's, as KdTree's (kdcast.DEFAULTS).
    const SweepConfig defaults;
    py::class_<InstanceHits>(m, "InstanceHits",
        "Closest-hit results of a ray batch through an InstanceTree: t (inf on miss), triangle (in that\n"
        "instance's mesh, -1 on miss), instance (-1 on miss), u, v.")
        .def_readonly("t", &InstanceHits::t)
        .def_readonly("triangle", &InstanceHits::triangle)
        .def_readonly("instance", &InstanceHits::instance)
        .def_readonly("u", &InstanceHits::u)
        .def_readonly("v", &InstanceHits::v)
        .def_property_readonly("hit", [](const InstanceHits& h) {
            py::array_t<bool> mask(h.instance.size());
            for (py::ssize_t i = 0; i < h.instance.size(); ++i) mask.mutable_data()[i] = h.instance.data()[i] >= 0;
            return mask;
        }, "bool mask of the rays that hit")
        .def("__len__", [](const InstanceHits& h) { return h.t.size(); })
        .def("__repr__", [](const InstanceHits& h) { return "<kdcast.InstanceHits of " + std::to_string(h.t.size()) + " rays>"; });

    py::class_<InstanceTreeHandle, std::shared_ptr<InstanceTreeHandle>>(m, "InstanceTree",
        "A two-level kd-tree: each unique mesh once (its own KdTree, object space) and an SAH kd-tree over\n"
        "the instances' world boxes, built by the same sweep. Rays enter a mesh through the inverse of its\n"
        "instance's transform; hits are the flattened scene's (same instance and triangle, t within float\n"
        "rounding; ties go to the lower instance, then the lower triangle).")
        .def(py::init(&build_instance_tree), py::arg("meshes"), py::arg("instance_mesh"), py::arg("instance_matrix"),
             py::kw_only(), py::arg("traversal_cost") = decimal(defaults.traversal_cost),
             py::arg("intersection_cost") = decimal(defaults.intersection_cost),
             py::arg("empty_bonus") = decimal(defaults.empty_bonus), py::arg("max_depth") = py::none(),
             py::arg("threads") = py::none(), py::arg("progress") = py::none(),
             "meshes: a sequence of KdTree, one per unique mesh, in object space. instance_mesh (I,) int: each\n"
             "instance's index into meshes. instance_matrix (I, 4, 4) float32 or float64: object -> world,\n"
             "applied to column vectors (Blender's matrix_world), affine. A singular matrix, or one with a NaN\n"
             "or infinite entry, is a ValueError naming the instance. The cost arguments and max_depth (None:\n"
             "round(8 + 1.3 log2 I)) build the top level as KdTree's build a mesh's tree.\n"
             "progress(fraction) -> bool is called from this thread about every 40 ms; returning False stops\n"
             "the build and raises kdcast.Cancelled.")
        .def("intersect", &intersect, py::arg("origins"), py::arg("directions"), py::arg("t_min") = 0.0,
             py::arg("t_max") = py::none(), py::arg("threads") = py::none(),
             "Closest hit of each ray with t in [t_min, t_max] (t: the world ray's parameter, in units of its\n"
             "direction's length), with the watertight test in every instance. Returns InstanceHits.")
        .def("occluded", &occluded, py::arg("origins"), py::arg("directions"), py::arg("t_max"), py::arg("t_min") = 0.0,
             py::arg("threads") = py::none(), "Whether anything is hit with t in [t_min, t_max] (any hit, early exit).")
        .def("update", &update, py::arg("instance_matrix"), py::kw_only(), py::arg("progress") = py::none(),
             "New transforms for the same instances: the meshes' trees are kept, the world boxes are mapped\n"
             "again and the top level keeps its planes, each new box sent to the leaves it overlaps (refit;\n"
             "the root cell grows to hold them), unless the refit's SAH cost (times the root's area) is over\n"
             "1.25 times the last full build's: then the top level is built again. stats['top_level'] says which ('refit' or 'rebuilt';\n"
             "'built' after the constructor). Hits are the flattened scene's either way.")
        .def_property_readonly("stats", [](const InstanceTreeHandle& h) { return stats_dict(*h.get()); },
             "instances, meshes, unique_triangles (each mesh once), instanced_triangles (summed over the\n"
             "instances: what a flattened tree would hold); the top level's nodes, leaves, empty_leaves,\n"
             "references, min_depth, max_depth and sah_cost; build_seconds (world boxes and top level);\n"
             "top_level ('built', 'refit' or 'rebuilt': how the top level was made, see update);\n"
             "memory_bytes (the top level, the instances and every mesh tree, each counted once).")
        .def_property_readonly("instance_count", [](const InstanceTreeHandle& h) { return h.get()->instance_count(); })
        .def_property_readonly("meshes", [](const InstanceTreeHandle& h) {
            const auto tree = h.get();
            py::list out;
            for (std::size_t k = 0; k < tree->mesh_count(); ++k)
                out.append(py::cast(std::const_pointer_cast<KdTree>(tree->mesh_tree(k))));
            return out;
        }, "The KdTree of each mesh, as given.")
        .def_property_readonly("instance_mesh", [](const InstanceTreeHandle& h) {
            const auto tree = h.get();
            py::array_t<std::int32_t> out(py::ssize_t(tree->instance_count()));
            for (std::size_t i = 0; i < tree->instance_count(); ++i) out.mutable_data()[i] = std::int32_t(tree->mesh_of(i));
            return out;
        })
        .def_property_readonly("instance_matrix", [](const InstanceTreeHandle& h) { return instance_matrices(*h.get()); },
             "(I, 4, 4) float64: the current object -> world matrices.")
        .def_property_readonly("bounds", [](const InstanceTreeHandle& h) {
            const BBox3f& b = h.get()->top().bounds();
            return py::make_tuple(py::make_tuple(b.lower.x, b.lower.y, b.lower.z), py::make_tuple(b.upper.x, b.upper.y, b.upper.z));
        }, "The top level's root box.")
        .def("boxes", [](const InstanceTreeHandle& h) { return boxes(*h.get()); },
             "(lower, upper, depth) of every top-level node in depth-first pre-order, like KdTree.boxes().")
        .def("leaf_mask", [](const InstanceTreeHandle& h) {
            const auto tree = h.get();
            py::array_t<bool> mask(py::ssize_t(tree->top().nodes().size()));
            std::size_t i = 0;
            tree->top().for_each_node([&](std::uint32_t index, const BBox3f&, int) {
                mask.mutable_data()[i++] = tree->top().nodes()[index].is_leaf();
            });
            return mask;
        }, "bool per top-level node in boxes() order: True for leaves.")
        .def("leaf_instances", [](const InstanceTreeHandle& h) { return leaf_instances(*h.get()); },
             "Per top-level node in boxes() order: a leaf's instance indices, None for interior nodes.")
        .def("world_boxes", [](const InstanceTreeHandle& h) { return world_boxes(*h.get()); },
             "(lower, upper) (I, 3) float32: each instance's world box (conservative; empty meshes give lower > upper).")
        .def("__repr__", [](const InstanceTreeHandle& h) {
            const auto tree = h.get();
            return "<kdcast.InstanceTree " + std::to_string(tree->instance_count()) + " instances of " +
                   std::to_string(tree->mesh_count()) + " meshes, " + std::to_string(tree->stats().instanced_triangles) +
                   " triangles shown>";
        });
    m.def("_box_tree", &box_tree, py::arg("lower"), py::arg("upper"), py::arg("bins"),
          py::arg("traversal_cost") = defaults.traversal_cost, py::arg("intersection_cost") = defaults.intersection_cost,
          py::arg("empty_bonus") = defaults.empty_bonus, py::arg("max_depth") = py::none(),
          "Tests only: the top-level builder over (N, 3) box bounds, bins = 0 for the exact sweep. Returns\n"
          "(node lower, node upper, depth, per node a leaf's box indices or None, stats).");
}

}  // namespace kdcast::bindings
