// Sorting a short list of distinct 64-bit keys without a single data-dependent branch: each key's
// place is the number of keys below it. O(n^2) compares, but eight at a time and branch-free, so
// below ~128 keys it beats std::sort, whose comparisons mispredict about every other time on the
// builder's event lists (docs/design.md, "The builder").
#pragma once
#include <cstddef>
#include <cstdint>

namespace kdcast {

// The most keys rank_sort takes (beyond it, a radix sort is cheaper).
constexpr std::size_t rank_sort_max = 128;

// Writes keys[0, n) in ascending order to out (which may be keys itself), for distinct keys and
// n <= rank_sort_max; `scratch` holds rank_sort_scratch(n) keys.
using RankSort = void (*)(const std::uint64_t* keys, std::size_t n, std::uint64_t* out, std::uint64_t* scratch);
constexpr std::size_t rank_sort_scratch(std::size_t n) { return (n + 7) / 8 * 8; }

// The rank sort for the SIMD level in use (simd.hpp), or null when that level has none (no
// AVX2, or not x86-64): the caller then sorts another way. Asked once per build.
RankSort rank_sort_kernel();

}  // namespace kdcast
