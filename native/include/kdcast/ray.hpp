// A ray segment [tmin, tmax] and the closest-hit record the queries fill in.
#pragma once
#include <cstdint>
#include <limits>

#include "kdcast/vec.hpp"

namespace kdcast {

struct Ray {
    Vec3f origin;
    Vec3f direction;  // need not be normalised; t is measured in units of |direction|
    float tmin = 0.0f;
    float tmax = std::numeric_limits<float>::infinity();
};

struct Hit {
    float t = std::numeric_limits<float>::infinity();
    std::int32_t triangle = -1;  // -1: no hit
    float u = 0.0f, v = 0.0f;    // barycentrics: P = (1-u-v)*P0 + u*P1 + v*P2
    bool found() const { return triangle >= 0; }
};

}  // namespace kdcast
