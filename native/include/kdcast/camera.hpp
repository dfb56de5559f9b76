// The course framework's camera: a pixel centre goes to normalised device coordinates, is
// unprojected through ViewInverse · ProjectionInverse at the near plane (Z = -1) and divided by w.
// A perspective ray runs from the eye (ViewInverse · (0,0,0,1)) through that point; an
// orthographic ray starts at the near point and runs parallel to the view axis (towards the
// unprojected far point). Blender's RegionView3D view_matrix / window_matrix and a camera's
// matrix_world / calc_matrix_camera(...) give exactly these matrices (inverted).
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "kdcast/ray.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

// Row-major 4x4 matrix applied to column vectors, the numpy / mathutils convention.
struct Mat4 {
    std::array<double, 16> m{};

    double operator()(int row, int col) const { return m[std::size_t(4 * row + col)]; }
    double& operator()(int row, int col) { return m[std::size_t(4 * row + col)]; }

    Mat4 operator*(const Mat4& o) const {
        Mat4 r;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                double s = 0.0;
                for (int k = 0; k < 4; ++k) s += (*this)(i, k) * o(k, j);
                r(i, j) = s;
            }
        return r;
    }

    std::array<double, 4> apply(double x, double y, double z, double w) const {
        std::array<double, 4> r{};
        for (int i = 0; i < 4; ++i) r[std::size_t(i)] = (*this)(i, 0) * x + (*this)(i, 1) * y + (*this)(i, 2) * z + (*this)(i, 3) * w;
        return r;
    }

    double determinant() const {
        // Laplace expansion over the 2x2 minors of the top and bottom row pairs.
        const auto& a = *this;
        const double s0 = a(0, 0) * a(1, 1) - a(1, 0) * a(0, 1), s1 = a(0, 0) * a(1, 2) - a(1, 0) * a(0, 2);
        const double s2 = a(0, 0) * a(1, 3) - a(1, 0) * a(0, 3), s3 = a(0, 1) * a(1, 2) - a(1, 1) * a(0, 2);
        const double s4 = a(0, 1) * a(1, 3) - a(1, 1) * a(0, 3), s5 = a(0, 2) * a(1, 3) - a(1, 2) * a(0, 3);
        const double c5 = a(2, 2) * a(3, 3) - a(3, 2) * a(2, 3), c4 = a(2, 1) * a(3, 3) - a(3, 1) * a(2, 3);
        const double c3 = a(2, 1) * a(3, 2) - a(3, 1) * a(2, 2), c2 = a(2, 0) * a(3, 3) - a(3, 0) * a(2, 3);
        const double c1 = a(2, 0) * a(3, 2) - a(3, 0) * a(2, 2), c0 = a(2, 0) * a(3, 1) - a(3, 0) * a(2, 1);
        return s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0;
    }

    // |det| after scaling rows and columns to unit max entries (Ruiz equilibration): about 1 for
    // any usable camera matrix, 0 for a singular one. A raw determinant cannot tell a singular
    // matrix from a tiny near plane, and row norms alone mistake a far-away eye for singularity.
    double equilibrated_determinant() const {
        Mat4 a = *this;
        for (int pass = 0; pass < 8; ++pass) {
            for (int i = 0; i < 4; ++i) {
                double big = 0.0;
                for (int j = 0; j < 4; ++j) big = std::max(big, std::abs(a(i, j)));
                if (big > 0.0)
                    for (int j = 0; j < 4; ++j) a(i, j) /= std::sqrt(big);
            }
            for (int j = 0; j < 4; ++j) {
                double big = 0.0;
                for (int i = 0; i < 4; ++i) big = std::max(big, std::abs(a(i, j)));
                if (big > 0.0)
                    for (int i = 0; i < 4; ++i) a(i, j) /= std::sqrt(big);
            }
        }
        return std::abs(a.determinant());
    }
};

class Camera {
public:
    // Throws std::invalid_argument (with the matrix's name) for singular or non-finite matrices
    // and for projections that send an image corner to infinity.
    Camera(const Mat4& view_inverse, const Mat4& projection_inverse, int width, int height)
        : width_(width), height_(height) {
        if (width < 1 || height < 1)
            throw std::invalid_argument("width and height must be >= 1, got " + std::to_string(width) + " x " +
                                        std::to_string(height));
        check_matrix(view_inverse, "view_inverse");
        check_matrix(projection_inverse, "projection_inverse");
        unproject_ = view_inverse * projection_inverse;
        // An orthographic projection is affine: its inverse's bottom row is (0, 0, 0, w).
        const double w = std::abs(projection_inverse(3, 3));
        orthographic_ = std::abs(projection_inverse(3, 0)) <= 1e-12 * w && std::abs(projection_inverse(3, 1)) <= 1e-12 * w &&
                        std::abs(projection_inverse(3, 2)) <= 1e-12 * w;
        const auto e = view_inverse.apply(0.0, 0.0, 0.0, 1.0);
        if (!(std::abs(e[3]) > 0.0)) throw std::invalid_argument("view_inverse maps the eye to infinity (w = 0)");
        eye_ = Vec3d(e[0] / e[3], e[1] / e[3], e[2] / e[3]);
        // The corners bound every pixel's NDC: if they unproject cleanly, every pixel does.
        for (double x : {-1.0, 1.0})
            for (double y : {-1.0, 1.0}) {
                Vec3d origin, direction;
                if (!ray_through_ndc(x, y, origin, direction))
                    throw std::invalid_argument(
                        "projection_inverse sends an image corner to infinity or gives a zero-length ray; "
                        "is it the inverse of a perspective or orthographic projection?");
            }
    }

    int width() const { return width_; }
    int height() const { return height_; }
    bool orthographic() const { return orthographic_; }
    const Vec3d& eye() const { return eye_; }

    // The ray through the centre of pixel (x, y); x counts from the left, y from the bottom row.
    // Its direction has unit length. Real picks the precision the ray is handed over in.
    template <class Real = float>
    RayT<Real> primary_ray(int x, int y) const {
        const double ndc_x = 2.0 * (x + 0.5) / width_ - 1.0;
        const double ndc_y = 2.0 * (y + 0.5) / height_ - 1.0;
        Vec3d origin, direction;
        ray_through_ndc(ndc_x, ndc_y, origin, direction);
        RayT<Real> ray;
        ray.origin = Vec3<Real>(origin);
        ray.direction = Vec3<Real>(direction);
        return ray;
    }

    // Returns false when the point cannot be unprojected (w = 0) or the ray has no direction.
    bool ray_through_ndc(double ndc_x, double ndc_y, Vec3d& origin, Vec3d& direction) const {
        Vec3d near_point;
        if (!unproject(ndc_x, ndc_y, -1.0, near_point)) return false;
        if (orthographic_) {
            Vec3d far_point;
            if (!unproject(ndc_x, ndc_y, 1.0, far_point)) return false;
            origin = near_point;
            direction = far_point - near_point;
        } else {
            origin = eye_;
            direction = near_point - eye_;
        }
        const double len = length(direction);
        if (!(len > 0.0) || !std::isfinite(len)) return false;
        direction = direction / len;
        return std::isfinite(origin.x) && std::isfinite(origin.y) && std::isfinite(origin.z);
    }

private:
    static void check_matrix(const Mat4& m, const char* name) {
        for (double x : m.m)
            if (!std::isfinite(x)) throw std::invalid_argument(std::string(name) + " has a NaN or infinite entry");
        if (!(m.equilibrated_determinant() > 1e-12)) throw std::invalid_argument(std::string(name) + " is singular");
    }

    bool unproject(double x, double y, double z, Vec3d& out) const {
        const auto h = unproject_.apply(x, y, z, 1.0);
        if (!(std::abs(h[3]) > 0.0)) return false;
        out = Vec3d(h[0] / h[3], h[1] / h[3], h[2] / h[3]);
        return std::isfinite(out.x) && std::isfinite(out.y) && std::isfinite(out.z);
    }

    int width_, height_;
    Mat4 unproject_;
    Vec3d eye_;
    bool orthographic_ = false;
};

}  // namespace kdcast
