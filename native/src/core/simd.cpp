// The SIMD level of simd.hpp: the levels this build has code for, which of them the CPU runs,
// the one in use (KDCAST_SIMD at first use, set_simd_level after) and the questions the
// dispatching code asks (packet_traversal.cpp, rank_sort.cpp).
#include "kdcast/simd.hpp"

#include <atomic>
#include <cstdlib>
#include <iterator>
#include <stdexcept>

#include "simd_target.hpp"

namespace kdcast {

namespace {

struct Level {
    SimdLevel level;
    const char* name;
    bool (*supported)();
};

bool always() { return true; }
#if KDCAST_SIMD_X86
bool has_avx2() { return __builtin_cpu_supports("avx2"); }
bool has_avx512() { return __builtin_cpu_supports("avx512f"); }
#endif

// Fastest first (measured: docs/design.md, "SIMD levels"); the last runs everywhere.
const Level levels[] = {
#if KDCAST_SIMD_X86
    {SimdLevel::avx512, "avx512", has_avx512},
    {SimdLevel::avx2, "avx2", has_avx2},
    {SimdLevel::sse, "sse", always},
#elif KDCAST_HAVE_SIMD
    {SimdLevel::generic, "generic", always},
#else
    {SimdLevel::scalar, "scalar", always},
#endif
};

// The level named `name`, or null when there is none (whether this CPU runs it is another question).
const Level* find_level(const std::string& name) {
    for (const Level& l : levels)
        if (name == l.name) return &l;
    return nullptr;
}

SimdLevel initial_level() {
    if (const char* wanted = std::getenv("KDCAST_SIMD")) {
        const Level* l = find_level(wanted);
        if (l && l->supported()) return l->level;
    }
    for (const Level& l : levels)
        if (l.supported()) return l.level;
    return std::end(levels)[-1].level;
}

std::atomic<SimdLevel>& level_in_use() {
    static std::atomic<SimdLevel> level{initial_level()};
    return level;
}

}  // namespace

std::vector<std::string> simd_levels() {
    std::vector<std::string> out;
    for (const Level& l : levels)
        if (l.supported()) out.emplace_back(l.name);
    return out;
}

std::string simd_level() {
    const SimdLevel in_use = current_simd_level();
    for (const Level& l : levels)
        if (l.level == in_use) return l.name;
    return "";  // unreachable: only a level of the table is ever in use
}

SimdLevel current_simd_level() { return level_in_use().load(std::memory_order_relaxed); }

bool simd_level_has_avx2() {
    const SimdLevel in_use = current_simd_level();
    return in_use == SimdLevel::avx2 || in_use == SimdLevel::avx512;
}

void set_simd_level(const std::string& level) {
    const Level* l = find_level(level);
    if (!l) throw std::invalid_argument("unknown SIMD level '" + level + "'");
    if (!l->supported()) throw std::invalid_argument("this CPU cannot run the '" + level + "' kernel");
    level_in_use().store(l->level);
}

}  // namespace kdcast
