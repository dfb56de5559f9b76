// The course's two lighting models, as pure functions of unit vectors and a material.
// All vectors point away from the surface point: n the normal, l towards the light, v towards
// the eye. Evaluated in double so the numpy re-implementations in the tests match closely.
#pragma once
#include <algorithm>
#include <cmath>

#include "kdcast/scene.hpp"
#include "kdcast/vec.hpp"

namespace kdcast {

struct Lighting {
    Vec3d ambient{0.5, 0.5, 0.5};    // Ia
    Vec3d intensity{3.0, 3.0, 3.0};  // Ii of the point light
};

constexpr double pi = 3.14159265358979323846;

// color = (0.5 + |N·L|) · Kd: both faces lit; in shadow only the ambient 0.5 · Kd remains.
inline Vec3d shade_simple(const Vec3d& n, const Vec3d& l, const Material& m, bool in_shadow) {
    const double lit = in_shadow ? 0.0 : std::abs(dot(n, l));
    return Vec3d(m.diffuse) * (0.5 + lit);
}

// I = Ia·Kd + Ii·(N·L)₊·(Kd/π + D·F / (4 (L·H)₊²)) with
// D = (α+2)/(2π)·(H·N)₊^α and F = Ks + (1-Ks)(1-(L·H)₊)^5 (Schlick). The geometry term is the
// course's approximation G ≈ (N·L)(N·V)/(L·H)², which cancels the microfacet denominator's
// 4 (N·L)(N·V) and leaves the 4 (L·H)² above. n must already face the eye (the caller flips it).
inline Vec3d shade_brdf(const Vec3d& n, const Vec3d& l, const Vec3d& v, const Material& m, const Lighting& light,
                        bool in_shadow) {
    const Vec3d kd(m.diffuse);
    Vec3d color = light.ambient * kd;
    const double nl = std::max(0.0, dot(n, l));
    if (in_shadow || nl <= 0.0) return color;
    Vec3d brdf = kd * (1.0 / pi);
    const Vec3d half_sum = l + v;
    const double half_len = length(half_sum);
    // L = -V has no half vector; that configuration only arises for a light behind the eye's
    // line of sight through the surface, where N·L or N·V is already zero.
    if (half_len > 0.0) {
        const Vec3d h = half_sum / half_len;
        const double lh = std::max(0.0, dot(l, h));
        const double hn = std::max(0.0, dot(h, n));
        if (lh > 0.0) {
            const double d = (m.shininess + 2.0) / (2.0 * pi) * std::pow(hn, double(m.shininess));
            const double schlick = std::pow(1.0 - lh, 5.0);
            const Vec3d ks(m.specular);
            const Vec3d f = ks + (Vec3d(1.0, 1.0, 1.0) - ks) * schlick;
            brdf += f * (d / (4.0 * lh * lh));
        }
    }
    color += light.intensity * brdf * nl;
    return color;
}

}  // namespace kdcast
