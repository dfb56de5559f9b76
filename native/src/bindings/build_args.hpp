// What every tree build's binding shares (KdTree, InstanceTree): the SweepConfig from Python's
// keyword arguments, and running a build with the GIL released while a progress callback is polled.
#pragma once
#include <optional>
#include <string>

#include "common.hpp"
#include "kdcast/parallel.hpp"
#include "kdcast/sweep_builder.hpp"

namespace kdcast::bindings {

inline SweepConfig make_config(double traversal_cost, double intersection_cost, double empty_bonus,
                               const std::optional<int>& max_depth, bool clip, const py::handle& threads,
                               double max_duplication = SweepConfig().max_duplication,
                               long long leaf_size = SweepConfig().leaf_size,
                               long long leaf_block = SweepConfig().leaf_block) {
    SweepConfig c;
    if (leaf_size < 0 || leaf_size > (long long)SweepLimits::max_leaf_size)
        throw py::value_error("leaf_size must be in [0, 2^30] (0: the SAH decides every leaf), got " +
                              std::to_string(leaf_size));
    c.leaf_size = std::uint32_t(leaf_size);
    if (leaf_block < (long long)SweepLimits::min_leaf_block || leaf_block > (long long)SweepLimits::max_leaf_block)
        throw py::value_error("leaf_block must be in [1, 2^30] (1: one test per triangle, Wald & Havran's cost), got " +
                              std::to_string(leaf_block));
    c.leaf_block = std::uint32_t(leaf_block);
    c.max_duplication = float(max_duplication);
    c.traversal_cost = float(traversal_cost);
    c.intersection_cost = float(intersection_cost);
    c.empty_bonus = float(empty_bonus);
    if (max_depth) {
        if (*max_depth < 0 || *max_depth > KdTree::max_supported_depth)
            throw py::value_error("max_depth must be in [0, " + std::to_string(KdTree::max_supported_depth) +
                                  "], got " + std::to_string(*max_depth));
        c.max_depth = *max_depth;
    }
    c.clip = clip;
    c.threads = threads_arg(threads);
    return c;
}

[[noreturn]] inline void raise_cancelled(const char* what) {
    // kdcast.Cancelled is registered by the renderer's bindings; look it up at call time so the
    // registration order of the binding files does not matter.
    py::object cancelled = py::module_::import("kdcast._kdcast").attr("Cancelled");
    PyErr_SetString(cancelled.ptr(), what);
    throw py::error_already_set();
}

inline void check_progress(const py::handle& progress) {
    if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
        throw py::type_error("progress must be a callable taking the finished fraction, or None");
}

// Runs build(monitor) with the GIL released. With a progress callback, the build runs on a worker
// thread and this thread calls progress(fraction) about every 40 ms; False (or an exception) stops
// the build, which raises kdcast.Cancelled (or that exception). progress(1.0) ends a finished build.
template <class Build>
void build_with_progress(const py::handle& progress, const char* cancelled_message, Build&& build) {
    if (progress.is_none()) {
        py::gil_scoped_release release;
        build(static_cast<BuildMonitor*>(nullptr));
        return;
    }
    BuildMonitor monitor;
    try {
        py::gil_scoped_release release;
        run_polled([&] { build(&monitor); },
                   [&] {
                       py::gil_scoped_acquire acquire;
                       try {
                           if (!py::bool_(progress(monitor.fraction()))) monitor.cancel();
                       } catch (...) {
                           monitor.cancel();
                           throw;
                       }
                       return !monitor.cancelled();
                   });
    } catch (const BuildCancelled&) {
        raise_cancelled(cancelled_message);
    }
    py::bool_(progress(1.0));
}

}  // namespace kdcast::bindings
