// Affine maps x -> L x + t in double precision: an instance's object -> world transform and its
// inverse (instance_tree.hpp). Row-major 3 x 4, applied to column vectors (numpy's and mathutils'
// convention); the 4 x 4 matrix's last row, (0, 0, 0, 1), is implied.
#pragma once
#include <array>
#include <cmath>

#include "kdcast/bbox.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

struct Affine3 {
    std::array<double, 12> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};

    double operator()(int row, int col) const { return m[std::size_t(4 * row + col)]; }
    double& operator()(int row, int col) { return m[std::size_t(4 * row + col)]; }

    Vec3d point(const Vec3d& p) const {
        return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
                m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
    }
    // L v: directions. A ray's direction is mapped without renormalising, so its parameter t means
    // the same point on either side of the map.
    Vec3d vector(const Vec3d& v) const {
        return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
                m[8] * v.x + m[9] * v.y + m[10] * v.z};
    }
    // L^T v. Of the inverse map, this is the inverse transpose of L: how normals map.
    Vec3d transposed_vector(const Vec3d& v) const {
        return {m[0] * v.x + m[4] * v.y + m[8] * v.z, m[1] * v.x + m[5] * v.y + m[9] * v.z,
                m[2] * v.x + m[6] * v.y + m[10] * v.z};
    }
    Vec3d column(int c) const { return {m[std::size_t(c)], m[std::size_t(4 + c)], m[std::size_t(8 + c)]}; }
    Vec3d translation() const { return column(3); }

    double determinant() const { return dot(column(0), cross(column(1), column(2))); }

    // |det L| / (|L e_x| |L e_y| |L e_z|): 1 when the object's axes stay perpendicular, 0 when L is
    // singular, whatever the scale of each axis. How far L is from flattening the object.
    double independence() const {
        const double norms = length(column(0)) * length(column(1)) * length(column(2));
        return norms > 0.0 ? std::abs(determinant()) / norms : 0.0;
    }

    // The inverse map (needs determinant() != 0): the adjugate of L over its determinant.
    Affine3 inverse() const {
        const Vec3d c0 = column(0), c1 = column(1), c2 = column(2);
        const Vec3d r0 = cross(c1, c2), r1 = cross(c2, c0), r2 = cross(c0, c1);  // rows of det * L^-1
        const double inv_det = 1.0 / dot(c0, r0);
        Affine3 a;
        const Vec3d rows[3] = {r0 * inv_det, r1 * inv_det, r2 * inv_det};
        const Vec3d t = translation();
        for (int r = 0; r < 3; ++r) {
            a(r, 0) = rows[r].x;
            a(r, 1) = rows[r].y;
            a(r, 2) = rows[r].z;
            a(r, 3) = -dot(rows[r], t);
        }
        return a;
    }

    // The axis-aligned box of the image of `b` (Arvo 1990): the centre mapped, the half-extent
    // through |L|. Exact for the box's eight corners, so it contains the image of whatever `b` does.
    BBox3d box(const BBox3d& b) const {
        const Vec3d c = point(b.center()), h = b.extent() * 0.5;
        Vec3d r;
        for (int row = 0; row < 3; ++row)
            r[row] = std::abs((*this)(row, 0)) * h.x + std::abs((*this)(row, 1)) * h.y + std::abs((*this)(row, 2)) * h.z;
        return {c - r, c + r};
    }
};

}  // namespace kdcast
