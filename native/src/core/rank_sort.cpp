// The rank sort of rank_sort.hpp, compiled for AVX2 only (simd_target.hpp) and reached only when
// the SIMD level in use includes it (simd.cpp).
#include "rank_sort.hpp"

#include "kdcast/simd.hpp"
#include "simd_target.hpp"

#if KDCAST_SIMD_X86
#include <immintrin.h>
#endif

namespace kdcast {

#if KDCAST_SIMD_X86
namespace {

KDCAST_TARGET_BEGIN("avx2")

// AVX2 compares signed 64-bit lanes: flipping the top bit of both sides orders unsigned keys.
constexpr std::uint64_t sign_bit = std::uint64_t(1) << 63;

void rank_sort_avx2(const std::uint64_t* keys, std::size_t n, std::uint64_t* out, std::uint64_t* flipped) {
    const std::size_t padded = rank_sort_scratch(n);
    for (std::size_t i = 0; i < n; ++i) flipped[i] = keys[i] ^ sign_bit;
    // Padding ranks above every key and is never written out.
    for (std::size_t i = n; i < padded; ++i) flipped[i] = ~std::uint64_t(0) ^ sign_bit;
    for (std::size_t block = 0; block < padded; block += 8) {
        // Eight keys at once, in two registers that share each broadcast key.
        const __m256i a0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(flipped + block));
        const __m256i a1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(flipped + block + 4));
        __m256i below0 = _mm256_setzero_si256(), below1 = _mm256_setzero_si256();
        for (std::size_t j = 0; j < n; ++j) {
            const __m256i k = _mm256_set1_epi64x(static_cast<long long>(flipped[j]));
            // A true compare is all ones (-1): subtracting it counts one key below.
            below0 = _mm256_sub_epi64(below0, _mm256_cmpgt_epi64(a0, k));
            below1 = _mm256_sub_epi64(below1, _mm256_cmpgt_epi64(a1, k));
        }
        alignas(32) std::uint64_t rank[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(rank), below0);
        _mm256_store_si256(reinterpret_cast<__m256i*>(rank + 4), below1);
        const std::size_t lanes = n - block < 8 ? n - block : 8;
        for (std::size_t l = 0; l < lanes; ++l) out[rank[l]] = flipped[block + l] ^ sign_bit;
    }
}

KDCAST_TARGET_END

}  // namespace
#endif

RankSort rank_sort_kernel() {
#if KDCAST_SIMD_X86
    if (simd_level_has_avx2()) return rank_sort_avx2;
#endif
    return nullptr;
}

}  // namespace kdcast
