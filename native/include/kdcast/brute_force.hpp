// The "no kd-tree" accelerator: every ray tests every triangle. The reference the tree is
// checked against, and the baseline the benchmarks report.
#pragma once
#include "kdcast/mesh.hpp"
#include "kdcast/ray.hpp"
#include "kdcast/ray_counts.hpp"
#include "kdcast/triangle.hpp"

namespace kdcast {

class BruteForce {
public:
    explicit BruteForce(Mesh mesh) : mesh_(std::move(mesh)) {}

    const Mesh& mesh() const { return mesh_; }

    template <class Test = WatertightTest>
    bool intersect(const RayT<typename Test::Real>& ray, HitT<typename Test::Real>& hit) const {
        return closest<Test>(ray, hit, NoCounts{});
    }
    template <class Test = WatertightTest>
    bool occluded(const RayT<typename Test::Real>& ray) const {
        return any_hit<Test>(ray, NoCounts{});
    }
    // The same, adding the ray's work to `counts`. The list counts as one leaf (a kd-tree whose
    // root is a leaf), visited by every ray, box or not; no nodes; one test per triangle up to
    // the answer (all of them for a closest hit). Degenerate triangles are skipped untested.
    template <class Test = WatertightTest>
    bool intersect(const RayT<typename Test::Real>& ray, HitT<typename Test::Real>& hit, RayCounts& counts) const {
        return closest<Test>(ray, hit, CountInto{&counts});
    }
    template <class Test = WatertightTest>
    bool occluded(const RayT<typename Test::Real>& ray, RayCounts& counts) const {
        return any_hit<Test>(ray, CountInto{&counts});
    }

    std::size_t memory_bytes() const { return mesh_.memory_bytes(); }

private:
    template <class Test, class Counter>
    bool closest(const RayT<typename Test::Real>& ray, HitT<typename Test::Real>& hit, const Counter& counter) const {
        using Real = typename Test::Real;
        const Test test(ray);
        Real tmax = ray.tmax;
        bool found = false;
        if (mesh_.size()) counter.leaf();
        for (std::size_t i = 0; i < mesh_.size(); ++i) {
            if (mesh_.degenerate(i)) continue;
            counter.tests(1);
            Real t, u, v;
            if (test(mesh_.corners(i), ray.tmin, tmax, t, u, v) && credible_hit(mesh_, i, ray, t) && (!found || t < hit.t)) {
                hit.t = t; hit.u = u; hit.v = v; hit.triangle = std::int32_t(i);
                tmax = t;
                found = true;
            }
        }
        return found;
    }

    template <class Test, class Counter>
    bool any_hit(const RayT<typename Test::Real>& ray, const Counter& counter) const {
        using Real = typename Test::Real;
        const Test test(ray);
        if (mesh_.size()) counter.leaf();
        for (std::size_t i = 0; i < mesh_.size(); ++i) {
            if (mesh_.degenerate(i)) continue;
            counter.tests(1);
            Real t, u, v;
            if (test(mesh_.corners(i), ray.tmin, ray.tmax, t, u, v) && credible_hit(mesh_, i, ray, t)) return true;
        }
        return false;
    }

    Mesh mesh_;
};

}  // namespace kdcast
