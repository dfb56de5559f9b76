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

    bool intersect(const Ray& ray, Hit& hit) const {
        const RayShear rs(ray);
        float tmax = ray.tmax;
        bool found = false;
        for (std::size_t i = 0; i < mesh_.size(); ++i) {
            if (mesh_.degenerate(i)) continue;
            float t, u, v;
            if (intersect_watertight(rs, mesh_.corners(i), ray.tmin, tmax, t, u, v) && (!found || t < hit.t)) {
                hit.t = t; hit.u = u; hit.v = v; hit.triangle = std::int32_t(i);
                tmax = t;
                found = true;
            }
        }
        return found;
    }

    bool occluded(const Ray& ray) const {
        const RayShear rs(ray);
        for (std::size_t i = 0; i < mesh_.size(); ++i) {
            if (mesh_.degenerate(i)) continue;
            float t, u, v;
            if (intersect_watertight(rs, mesh_.corners(i), ray.tmin, ray.tmax, t, u, v)) return true;
        }
        return false;
    }

    std::size_t memory_bytes() const { return mesh_.memory_bytes(); }

private:
    Mesh mesh_;
};

}  // namespace kdcast
