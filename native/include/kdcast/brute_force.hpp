// The "no kd-tree" accelerator: every ray tests every triangle. The reference the tree is
// checked against, and the baseline the benchmarks report.
#pragma once
#include "kdcast/mesh.hpp"
#include "kdcast/ray.hpp"
#include "kdcast/triangle.hpp"

namespace kdcast {

class BruteForce {
public:
    explicit BruteForce(Mesh mesh) : mesh_(std::move(mesh)) {}

    const Mesh& mesh() const { return mesh_; }

    template <class Test = WatertightTest>
    bool intersect(const RayT<typename Test::Real>& ray, HitT<typename Test::Real>& hit) const {
        using Real = typename Test::Real;
        const Test test(ray);
        Real tmax = ray.tmax;
        bool found = false;
        for (std::size_t i = 0; i < mesh_.size(); ++i) {
            if (mesh_.degenerate(i)) continue;
            Real t, u, v;
            if (test(mesh_.corners(i), ray.tmin, tmax, t, u, v) && credible_hit(mesh_, i, ray, t) && (!found || t < hit.t)) {
                hit.t = t; hit.u = u; hit.v = v; hit.triangle = std::int32_t(i);
                tmax = t;
                found = true;
            }
        }
        return found;
    }

    template <class Test = WatertightTest>
    bool occluded(const RayT<typename Test::Real>& ray) const {
        using Real = typename Test::Real;
        const Test test(ray);
        for (std::size_t i = 0; i < mesh_.size(); ++i) {
            if (mesh_.degenerate(i)) continue;
            Real t, u, v;
            if (test(mesh_.corners(i), ray.tmin, ray.tmax, t, u, v) && credible_hit(mesh_, i, ray, t)) return true;
        }
        return false;
    }

    std::size_t memory_bytes() const { return mesh_.memory_bytes(); }

private:
    Mesh mesh_;
};

}  // namespace kdcast
