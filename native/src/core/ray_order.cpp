// The coherent order of a ray batch (see ray_order.hpp): one 32-bit key per ray, packed above the
// ray's index into a 64-bit word, then a stable least-significant-digit radix sort of the words
// on their upper half, 11 bits a pass, skipping the digits every key shares.
#include "kdcast/ray_order.hpp"

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstring>
#include <memory>

#include "kdcast/vec.hpp"

namespace kdcast {

namespace {

// 9 bits an axis: 7, which would leave a 26-bit key for two 13-bit passes, cost the packets 4 %
// more instructions on the stadium's bounce rays (docs/benchmarks.md, round 5).
constexpr int origin_bits = 9;      // per axis
constexpr int direction_bits = 13;  // per minor axis
constexpr int class_shift = 27;     // above 3 x 9 origin bits or 2 x 13 direction bits
constexpr int key_bits = 32;

// The low 13 bits of x, spread to every second bit.
std::uint32_t spread_by_2(std::uint32_t x) {
    x &= (1u << direction_bits) - 1;
    x = (x | x << 8) & 0x00ff00ffu;
    x = (x | x << 4) & 0x0f0f0f0fu;
    x = (x | x << 2) & 0x33333333u;
    x = (x | x << 1) & 0x55555555u;
    return x;
}

// A cell coordinate in [0, 2^bits): x truncated and clamped; NaN and everything below 0 go to 0.
template <int Bits>
inline std::uint32_t cell(float x) {
    constexpr float top = float((1u << Bits) - 1);
    return x > 0.0f ? std::uint32_t(std::min(x, top)) : 0u;
}

inline std::uint32_t float_bits(float x) {
    std::uint32_t b;
    std::memcpy(&b, &x, sizeof b);
    return b;
}

// Without branches or calls (max_axis spelled out in 0/1 arithmetic), so that the key loop runs on
// vectors.
inline std::uint32_t class_of(const Vec3f& d) {
    const std::uint32_t x = float_bits(d.x), y = float_bits(d.y), z = float_bits(d.z);
    const std::uint32_t has_zero = std::uint32_t((x << 1) == 0) | std::uint32_t((y << 1) == 0) |
                                   std::uint32_t((z << 1) == 0);  // +0 or -0
    const std::uint32_t octant = (~x >> 31) | (~y >> 31) << 1 | (~z >> 31) << 2;  // bit set: positive
    // The watertight shear's major axis, as RayShear picks it (triangle.hpp, max_axis):
    // x >= y ? (x >= z ? 0 : 2) : (y >= z ? 1 : 2).
    const float ax = std::abs(d.x), ay = std::abs(d.y), az = std::abs(d.z);
    const std::uint32_t x_ge_y = ax >= ay, x_ge_z = ax >= az, y_ge_z = ay >= az;
    const std::uint32_t axis = 2u - 2u * (x_ge_y & x_ge_z) - ((x_ge_y ^ 1u) & y_ge_z);
    const std::uint32_t zero_mask = 0u - has_zero;
    return ((3u * octant + axis) & ~zero_mask) | (no_packet_class & zero_mask);
}

// The low 9 bits of x moved to bits 0, 3, ..., 24, in shifts and masks that vectors have.
inline std::uint32_t spread_by_3(std::uint32_t x) {
    x = (x | x << 16) & 0x030000ffu;
    x = (x | x << 8) & 0x0300f00fu;
    x = (x | x << 4) & 0x030c30c3u;
    x = (x | x << 2) & 0x09249249u;
    return x;
}

// cell<origin_bits> without branches: max, min, and a signed conversion, which vectors have.
inline std::uint32_t origin_cell(float x) {
    constexpr float top = float((1u << origin_bits) - 1);
    const float m = x > 0.0f ? x : 0.0f;  // NaN goes to 0
    return std::uint32_t(std::int32_t(m < top ? m : top));
}

// How a batch's keys are made: the origin box it quantizes over, or direction codes when the box
// is a point.
static_assert(offsetof(Ray, origin) == 0 && offsetof(Ray, direction) == sizeof(Vec3f), "KeyFrame::of reads a ray's first four floats");

struct KeyFrame {
    Vec3f origin_lower, origin_scale;  // origin cell = (origin - lower) * scale, in [0, 512)
    bool by_direction = false;

    static KeyFrame of(const Ray* rays, std::size_t count) {
        KeyFrame f;
        // The box over a ray's first four floats (its origin and direction.x, which is not
        // used): one vector min and one max a ray.
        float lo4[4], hi4[4];
        std::memcpy(lo4, &rays[0], sizeof lo4);
        std::memcpy(hi4, &rays[0], sizeof hi4);
#if defined(__GNUC__) && !defined(__clang__)
        // GCC's vector ?: is minps / maxps (the bit-operation select of packet_kernel.inl, which
        // Clang needs too, costs more than the scalar loop saves)
        typedef float Float4 __attribute__((vector_size(16)));
        Float4 lo_v, hi_v;
        std::memcpy(&lo_v, lo4, sizeof lo_v);
        hi_v = lo_v;
        for (std::size_t i = 1; i < count; ++i) {
            Float4 o;
            std::memcpy(&o, &rays[i], sizeof o);
            lo_v = o < lo_v ? o : lo_v;
            hi_v = o > hi_v ? o : hi_v;
        }
        std::memcpy(lo4, &lo_v, sizeof lo4);
        std::memcpy(hi4, &hi_v, sizeof hi4);
#else
        for (std::size_t i = 1; i < count; ++i) {
            float o[4];
            std::memcpy(o, &rays[i], sizeof o);
            for (int a = 0; a < 4; ++a) {
                lo4[a] = o[a] < lo4[a] ? o[a] : lo4[a];
                hi4[a] = o[a] > hi4[a] ? o[a] : hi4[a];
            }
        }
#endif
        const Vec3f lo(lo4[0], lo4[1], lo4[2]), hi(hi4[0], hi4[1], hi4[2]);
        f.origin_lower = lo;
        const float cells = float(1u << origin_bits);
        for (int a = 0; a < 3; ++a) {
            const float extent = hi[a] - lo[a];
            // A flat batch (origins in a plane) gives that axis no bits.
            f.origin_scale[a] = extent > 0.0f ? cells / extent : 0.0f;
        }
        f.by_direction = !(hi.x > lo.x || hi.y > lo.y || hi.z > lo.z);
        return f;
    }

    std::uint32_t origin_key(const Ray& ray) const {
        const Vec3f c = (ray.origin - origin_lower) * origin_scale;
        return class_of(ray.direction) << class_shift | spread_by_3(origin_cell(c.x)) |
               spread_by_3(origin_cell(c.y)) << 1 | spread_by_3(origin_cell(c.z)) << 2;
    }

    void origin_keys(const Ray* rays, std::size_t n, std::uint32_t* keys) const {
        for (std::size_t k = 0; k < n; ++k) keys[k] = origin_key(rays[k]);
    }

    // The direction as the shear sees it: the two minor components over the major one, in [0, 1].
    static std::uint32_t direction_key(const Ray& ray) {
        const Vec3f ad = abs(ray.direction);
        const int kz = max_axis(ad), kx = kz == 2 ? 0 : kz + 1, ky = kx == 2 ? 0 : kx + 1;
        const float scale = float(1u << direction_bits) / ad[kz];  // 0 / 0 (a zero direction) gives cell 0
        return class_of(ray.direction) << class_shift | spread_by_2(cell<direction_bits>(ad[kx] * scale)) |
               spread_by_2(cell<direction_bits>(ad[ky] * scale)) << 1;
    }
};

// Small batches: a comparison sort costs less than the radix sort's histograms.
constexpr std::size_t radix_sort_minimum = 256;

// The radix sort's digits: three of 11 bits cover a 32-bit key (one pass fewer than bytes), and
// a digit's 2048 counts (8 KB) stay in the first-level cache.
constexpr int digit_bits = 11;
constexpr int digits = (key_bits + digit_bits - 1) / digit_bits;
constexpr std::uint32_t digit_values = 1u << digit_bits;
using DigitCounts = std::array<std::array<std::uint32_t, digit_values>, digits>;

inline std::uint32_t digit(std::uint32_t key, int d) { return (key >> (digit_bits * d)) & (digit_values - 1); }

// words[i] = key(ray i) << 32 | i, and the digit histograms of the keys.
template <class Keys>
void make_words(const Ray* rays, std::size_t count, const Keys& keys_of, std::uint64_t* words, DigitCounts& counts) {
    constexpr std::size_t block = 256;
    std::uint32_t keys[block];
    for (std::size_t first = 0; first < count; first += block) {
        const std::size_t n = std::min(block, count - first);
        keys_of(rays + first, n, keys);  // apart from the histograms' increments: on vectors
        for (std::size_t k = 0; k < n; ++k) {
            words[first + k] = std::uint64_t(keys[k]) << 32 | (first + k);
            for (int d = 0; d < digits; ++d) ++counts[d][digit(keys[k], d)];
        }
    }
}

// Writes the ray indices of `words` in the order of their upper 32 bits, stably, to order: a
// least-significant-digit radix sort, one pass per digit that not every key shares, the last pass
// writing the indices straight out. `swap` is scratch of n words.
void sort_by_upper_half(std::uint64_t* words, std::uint64_t* swap, std::size_t n, const DigitCounts& counts,
                        std::uint32_t* order) {
    if (n < radix_sort_minimum) {
        std::stable_sort(words, words + n, [](std::uint64_t a, std::uint64_t b) { return (a >> 32) < (b >> 32); });
        for (std::size_t i = 0; i < n; ++i) order[i] = std::uint32_t(words[i]);
        return;
    }
    int passes[digits], pass_count = 0;
    for (int d = 0; d < digits; ++d)
        if (*std::max_element(counts[d].begin(), counts[d].end()) != n) passes[pass_count++] = d;  // else all share it
    std::uint64_t* from = words;
    std::uint64_t* to = swap;
    std::array<std::uint32_t, digit_values> start;
    for (int p = 0; p < pass_count; ++p) {
        const int d = passes[p];
        std::uint32_t sum = 0;
        for (std::uint32_t b = 0; b < digit_values; ++b) {
            start[b] = sum;
            sum += counts[d][b];
        }
        const int shift = 32 + digit_bits * d;
        if (p + 1 == pass_count) {
            for (std::size_t i = 0; i < n; ++i)
                order[start[(from[i] >> shift) & (digit_values - 1)]++] = std::uint32_t(from[i]);
            return;
        }
        for (std::size_t i = 0; i < n; ++i) to[start[(from[i] >> shift) & (digit_values - 1)]++] = from[i];
        std::swap(from, to);
    }
    for (std::size_t i = 0; i < n; ++i) order[i] = std::uint32_t(from[i]);  // every key equal
}

}  // namespace

std::uint32_t packet_class(const Vec3f& direction) { return class_of(direction); }

bool given_order_is_coherent(const Ray* rays, std::size_t count, std::size_t window) {
    if (window == 0 || count < window) return true;
    const std::size_t windows = count / window, samples = std::min(windows, coherence_samples);
    std::size_t coherent = 0;
    for (std::size_t s = 0; s < samples; ++s) {
        const Ray* w = rays + (s * windows / samples) * window;
        const std::uint32_t cls = class_of(w[0].direction);
        bool same = cls != no_packet_class;
        for (std::size_t k = 1; same && k < window; ++k) same = class_of(w[k].direction) == cls;
        coherent += same ? 1 : 0;
    }
    return 2 * coherent >= samples;
}

bool given_order_is_local(const Ray* rays, std::size_t count) {
    if (count < local_stretch) return false;
    const std::size_t stretches = count / local_stretch, samples = std::min(stretches, coherence_samples);
    const auto stretch = [&](std::size_t s) { return rays + (s * stretches / samples) * local_stretch; };
    Vec3f lo = rays[0].origin, hi = lo;
    for (std::size_t s = 0; s < samples; ++s)
        for (std::size_t k = 0; k < local_stretch; ++k) {
            lo = min(lo, stretch(s)[k].origin);
            hi = max(hi, stretch(s)[k].origin);
        }
    const float reach = max_component(hi - lo) / 64.0f;
    if (!(reach > 0.0f)) return false;  // one origin
    std::size_t near = 0;
    for (std::size_t s = 0; s < samples; ++s)
        for (std::size_t k = 1; k < local_stretch; ++k)
            near += max_component(abs(stretch(s)[k].origin - stretch(s)[k - 1].origin)) <= reach ? 1 : 0;
    return 2 * near >= samples * (local_stretch - 1);
}

void coherent_order(const Ray* rays, std::size_t count, std::vector<std::uint32_t>& order) {
    order.resize(count);
    if (count == 0) return;
    const KeyFrame frame = KeyFrame::of(rays, count);
    std::unique_ptr<std::uint64_t[]> words(new std::uint64_t[2 * count]);  // the sort's two buffers
    const std::unique_ptr<DigitCounts> counts(new DigitCounts{});
    if (frame.by_direction) {
        make_words(rays, count, [](const Ray* r, std::size_t n, std::uint32_t* keys) {
            for (std::size_t k = 0; k < n; ++k) keys[k] = KeyFrame::direction_key(r[k]);
        }, words.get(), *counts);
    } else {
        make_words(rays, count, [&](const Ray* r, std::size_t n, std::uint32_t* keys) { frame.origin_keys(r, n, keys); },
                   words.get(), *counts);
    }
    sort_by_upper_half(words.get(), words.get() + count, count, *counts, order.data());
}

}  // namespace kdcast
