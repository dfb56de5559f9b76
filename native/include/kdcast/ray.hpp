// A ray segment [tmin, tmax] and the closest-hit record the queries fill in.
#pragma once
#include <cstdint>
#include <limits>

#include "kdcast/vec.hpp"

// The per-ray set-up every traversal starts with (the root-box clip, the watertight shear) is
// part of its hot path: always inlined. GCC otherwise stops inlining it once a module holds
// enough traversals (the counting copies doubled them), and each ray then pays for the calls.
#if defined(__GNUC__) || defined(__clang__)
#define KDCAST_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define KDCAST_ALWAYS_INLINE inline
#endif

namespace kdcast {

template <class Real>
struct RayT {
    Vec3<Real> origin;
    Vec3<Real> direction;  // need not be normalised; t is measured in units of |direction|
    Real tmin = Real(0);
    Real tmax = std::numeric_limits<Real>::infinity();
};
using Ray = RayT<float>;
// The exact path keeps the caller's float64 rays: a ray far from the origin loses whole units
// when rounded to float32.
using Ray64 = RayT<double>;

template <class Real>
struct HitT {
    Real t = std::numeric_limits<Real>::infinity();
    std::int32_t triangle = -1;  // -1: no hit
    Real u = Real(0), v = Real(0);  // barycentrics: P = (1-u-v)*P0 + u*P1 + v*P2
    bool found() const { return triangle >= 0; }
};
using Hit = HitT<float>;
using Hit64 = HitT<double>;

}  // namespace kdcast
