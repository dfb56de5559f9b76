// What the renderer needs beyond the accelerator: per-object materials, the triangle -> object
// map, the course's geometric normals and (optionally) vertex normals for smooth shading.
#pragma once
#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "kdcast/mesh.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

struct Material {
    Vec3f diffuse{0.8f, 0.8f, 0.8f};     // Kd, RGB
    Vec3f specular{0.04f, 0.04f, 0.04f};  // Ks, RGB: reflectance at normal incidence (F0)
    float shininess = 32.0f;              // α of the normalised Blinn-Phong lobe; larger is glossier
};

class Scene {
public:
    // Arrays must already be validated (indices in range, finite values); the bindings check them.
    // triangle_object may be empty (every triangle belongs to object 0). materials holds one
    // material per object, or a single one every object shares (so a large object index needs
    // no table). vertex_normals may be empty (no smooth shading) or hold one normal per vertex.
    Scene(Mesh mesh, std::vector<std::uint32_t> triangle_object, std::vector<Material> materials,
          std::vector<Vec3f> vertex_normals)
        : mesh_(std::move(mesh)), triangle_object_(std::move(triangle_object)), materials_(std::move(materials)),
          vertex_normals_(std::move(vertex_normals)) {
        if (materials_.empty()) materials_.push_back(Material{});
        if (triangle_object_.empty()) triangle_object_.assign(mesh_.size(), 0u);
        if (triangle_object_.size() != mesh_.size()) throw std::invalid_argument("triangle_object needs one entry per triangle");
        std::size_t objects = materials_.size();
        for (std::uint32_t o : triangle_object_) {
            if (materials_.size() > 1 && o >= materials_.size())
                throw std::invalid_argument("triangle_object index outside the materials");
            objects = std::max<std::size_t>(objects, std::size_t(o) + 1);
        }
        object_count_ = objects;
        if (!vertex_normals_.empty() && vertex_normals_.size() != mesh_.vertices().size())
            throw std::invalid_argument("vertex_normals needs one normal per vertex");
        const BBox3f b = mesh_.bounds();
        extent_ = b.empty() ? 0.0 : double(max_component(b.extent()));
        normals_.reserve(mesh_.size());
        for (std::size_t i = 0; i < mesh_.size(); ++i) {
            // The course's orientation, in double so slivers keep a clean direction.
            const TriangleVertices& c = mesh_.corners(i);
            const Vec3d p0(c.p0), p1(c.p1), p2(c.p2);
            normals_.push_back(Vec3f(normalize(cross(p2 - p0, p1 - p0))));
        }
    }

    const Mesh& mesh() const { return mesh_; }
    std::size_t triangle_count() const { return mesh_.size(); }
    std::size_t object_count() const { return object_count_; }
    bool has_vertex_normals() const { return !vertex_normals_.empty(); }
    // The largest side of the scene's bounding box: the scale offsets are measured against.
    double extent() const { return extent_; }

    std::uint32_t object_of(std::size_t triangle) const { return triangle_object_[triangle]; }
    const Material& material_of(std::size_t triangle) const {
        return materials_.size() == 1 ? materials_[0] : materials_[triangle_object_[triangle]];
    }

    // normalize(cross(P2 - P0, P1 - P0)); zero for degenerate triangles (which never get hit).
    const Vec3f& geometric_normal(std::size_t triangle) const { return normals_[triangle]; }

    // The vertex normals interpolated with the hit's barycentrics (u weighs P1, v weighs P2),
    // normalised; the geometric normal where they cancel out or are missing.
    Vec3d shading_normal(std::size_t triangle, double u, double v) const {
        if (vertex_normals_.empty()) return Vec3d(normals_[triangle]);
        const auto& t = mesh_.triangles()[triangle];
        const Vec3d n = Vec3d(vertex_normals_[t[0]]) * (1.0 - u - v) + Vec3d(vertex_normals_[t[1]]) * u +
                        Vec3d(vertex_normals_[t[2]]) * v;
        const double len = length(n);
        return len > 1e-12 ? n / len : Vec3d(normals_[triangle]);
    }

    // The surface point at barycentrics (u, v), in double: closer to the true surface than
    // origin + t * direction when the camera is far from the hit.
    Vec3d point_on(std::size_t triangle, double u, double v) const {
        const TriangleVertices& c = mesh_.corners(triangle);
        const Vec3d p0(c.p0);
        return p0 + (Vec3d(c.p1) - p0) * u + (Vec3d(c.p2) - p0) * v;
    }

private:
    Mesh mesh_;
    std::vector<std::uint32_t> triangle_object_;
    std::vector<Material> materials_;
    std::vector<Vec3f> vertex_normals_;
    std::vector<Vec3f> normals_;
    double extent_ = 0.0;
    std::size_t object_count_ = 1;
};

}  // namespace kdcast
