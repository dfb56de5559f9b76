// Which vector instruction set kdcast's hand-vectorised code uses: the ray-packet kernels
// (packet_traversal.cpp) and the sweep builder's sort of short event lists (rank_sort.cpp). One
// choice for both, made at run time from what the CPU reports, and owned by simd.cpp.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace kdcast {

// The levels this CPU can run, fastest first ("avx512", "avx2", "sse" on x86-64; "generic"
// elsewhere); the one in use; and a way to pick another (benchmarks, tests that compare every
// level). set_simd_level throws std::invalid_argument for a name that is unknown or that this CPU
// cannot run. The environment variable KDCAST_SIMD, read once at first use, picks the starting
// level the same way.
std::vector<std::string> simd_levels();
std::string simd_level();
void set_simd_level(const std::string& level);

// The level in use as a value, for the code that dispatches on it: cheap enough to ask per call.
// "scalar" is a build without vector extensions (neither GCC nor Clang).
enum class SimdLevel : std::uint8_t { scalar, generic, sse, avx2, avx512 };
SimdLevel current_simd_level();

// Whether the level in use includes AVX2 (false off x86-64).
bool simd_level_has_avx2();

}  // namespace kdcast
