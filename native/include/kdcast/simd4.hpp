// Four-lane float and mask vectors for ray packets, on the compiler's vector extensions (GCC and
// Clang): SSE on x86-64, NEON on ARM, without writing either instruction set by hand. Every
// operation is the IEEE operation of the scalar code lane by lane, so a lane of a packet computes
// bit for bit what the single-ray code computes (the build disables FMA contraction).
#pragma once
#include <cstdint>
#include <cstring>

#if defined(__GNUC__) || defined(__clang__)
#define KDCAST_HAVE_SIMD4 1
#if defined(__SSE__)
#include <xmmintrin.h>
#endif

namespace kdcast::simd4 {

using f4 = float __attribute__((vector_size(16)));
using m4 = std::int32_t __attribute__((vector_size(16)));  // lanes all ones (true) or zero

inline f4 splat(float s) { return f4{s, s, s, s}; }
inline m4 splat_mask(bool b) { const std::int32_t v = b ? -1 : 0; return m4{v, v, v, v}; }

// (m ? a : b) lane by lane, as bit operations (portable across the two compilers).
inline f4 select(m4 m, f4 a, f4 b) {
    m4 ai, bi;
    std::memcpy(&ai, &a, sizeof ai);
    std::memcpy(&bi, &b, sizeof bi);
    const m4 r = (ai & m) | (bi & ~m);
    f4 out;
    std::memcpy(&out, &r, sizeof out);
    return out;
}
inline m4 select(m4 m, m4 a, m4 b) { return (a & m) | (b & ~m); }

// The same argument order and tie behaviour as std::min / std::max.
inline f4 min(f4 a, f4 b) { return select(b < a, b, a); }
inline f4 max(f4 a, f4 b) { return select(a < b, b, a); }
inline f4 abs(f4 a) {
    m4 bits;
    std::memcpy(&bits, &a, sizeof bits);
    bits &= 0x7fffffff;
    std::memcpy(&a, &bits, sizeof a);
    return a;
}

// One bit per lane, lane 0 in bit 0.
inline int bits(m4 m) {
#if defined(__SSE__)
    __m128 f;
    std::memcpy(&f, &m, sizeof f);
    return _mm_movemask_ps(f);
#else
    return (m[0] ? 1 : 0) | (m[1] ? 2 : 0) | (m[2] ? 4 : 0) | (m[3] ? 8 : 0);
#endif
}
inline bool any(m4 m) { return bits(m) != 0; }

}  // namespace kdcast::simd4

#endif
