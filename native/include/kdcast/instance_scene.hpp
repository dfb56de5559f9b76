// What the renderer needs of an instanced scene beyond its InstanceTree: each unique mesh's
// triangles (for hit points and normals, in object space), optional vertex normals, and each
// instance's object, whose material it is drawn with. The transforms come from the InstanceTree
// when rendering, so one scene serves every update() of the tree.
#pragma once
#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "kdcast/mesh.hpp"
#include "kdcast/scene.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

class InstanceScene {
public:
    // Arrays must already be validated; the bindings check them. vertex_normals[k] is empty (mesh k
    // shades flat) or holds one normal per vertex of meshes[k], in object space. instance_object may
    // be empty (every instance belongs to object 0); materials holds one material per object, or a
    // single one every object shares.
    InstanceScene(std::vector<Mesh> meshes, std::vector<std::vector<Vec3f>> vertex_normals,
                  std::vector<std::uint32_t> instance_object, std::vector<Material> materials)
        : instance_object_(std::move(instance_object)), materials_(std::move(materials)) {
        if (vertex_normals.size() != meshes.size()) throw std::invalid_argument("vertex_normals needs one entry per mesh");
        if (materials_.empty()) materials_.push_back(Material{});
        std::size_t objects = materials_.size();
        for (std::uint32_t o : instance_object_) {
            if (materials_.size() > 1 && o >= materials_.size())
                throw std::invalid_argument("instance_object index outside the materials");
            objects = std::max<std::size_t>(objects, std::size_t(o) + 1);
        }
        object_count_ = objects;
        meshes_.reserve(meshes.size());
        for (std::size_t k = 0; k < meshes.size(); ++k) {
            Shading s{std::move(meshes[k]), {}, std::move(vertex_normals[k])};
            if (!s.vertex_normals.empty() && s.vertex_normals.size() != s.mesh.vertices().size())
                throw std::invalid_argument("vertex_normals[" + std::to_string(k) + "] needs one normal per vertex");
            has_vertex_normals_ |= !s.vertex_normals.empty();
            s.normals.reserve(s.mesh.size());
            for (std::size_t i = 0; i < s.mesh.size(); ++i) {
                // As Scene's: the course's orientation, in double so slivers keep a clean direction.
                const TriangleVertices& c = s.mesh.corners(i);
                const Vec3d p0(c.p0), p1(c.p1), p2(c.p2);
                s.normals.push_back(Vec3f(normalize(cross(p2 - p0, p1 - p0))));
            }
            meshes_.push_back(std::move(s));
        }
    }

    std::size_t mesh_count() const { return meshes_.size(); }
    const Mesh& mesh(std::size_t k) const { return meshes_[k].mesh; }
    // Instances the scene describes: instance_object's length (0 when it was not given: any count).
    std::size_t instance_count() const { return instance_object_.size(); }
    std::size_t object_count() const { return object_count_; }
    // Whether any mesh has vertex normals (the others shade flat under smooth_normals).
    bool has_vertex_normals() const { return has_vertex_normals_; }

    std::uint32_t object_of(std::size_t instance) const {
        return instance_object_.empty() ? 0u : instance_object_[instance];
    }
    const Material& material_of(std::size_t instance) const {
        return materials_.size() == 1 ? materials_[0] : materials_[object_of(instance)];
    }

    // Object space, as Scene's in world space: the unit normal normalize(cross(P2 - P0, P1 - P0)).
    const Vec3f& geometric_normal(std::size_t mesh, std::size_t triangle) const {
        return meshes_[mesh].normals[triangle];
    }
    // The vertex normals interpolated with the hit's barycentrics, in object space and not
    // normalised (normals map through the inverse transpose, which is linear, then normalise);
    // zero when the mesh has none.
    Vec3d interpolated_normal(std::size_t mesh, std::size_t triangle, double u, double v) const {
        const Shading& s = meshes_[mesh];
        if (s.vertex_normals.empty()) return Vec3d(0.0, 0.0, 0.0);
        const auto& t = s.mesh.triangles()[triangle];
        return Vec3d(s.vertex_normals[t[0]]) * (1.0 - u - v) + Vec3d(s.vertex_normals[t[1]]) * u +
               Vec3d(s.vertex_normals[t[2]]) * v;
    }
    Vec3d point_on(std::size_t mesh, std::size_t triangle, double u, double v) const {
        const TriangleVertices& c = meshes_[mesh].mesh.corners(triangle);
        const Vec3d p0(c.p0);
        return p0 + (Vec3d(c.p1) - p0) * u + (Vec3d(c.p2) - p0) * v;
    }

private:
    struct Shading {
        Mesh mesh;
        std::vector<Vec3f> normals;
        std::vector<Vec3f> vertex_normals;
    };
    std::vector<Shading> meshes_;
    std::vector<std::uint32_t> instance_object_;
    std::vector<Material> materials_;
    std::size_t object_count_ = 1;
    bool has_vertex_normals_ = false;
};

}  // namespace kdcast
