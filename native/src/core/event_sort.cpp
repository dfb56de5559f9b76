// The sort of event_sort.hpp. The order is the packed key's (position, then type, then reference),
// whichever algorithm a list's length picks, so the tree never depends on it.
#include "event_sort.hpp"

#include <algorithm>
#include <cstdint>
#include <utility>

namespace kdcast {
namespace {

constexpr int sort_shift = ref_index_bits;  // the key's bits above the reference: position, type

// Counts the `digits` lowest digits of each offset (key >> sort_shift) - lo; the digit count is a
// template argument so the loop over digits unrolls.
template <int width, int digits>
void count_digits(const EventKey* keys, std::size_t n, EventKey lo, std::uint32_t* table) {
    constexpr EventKey mask = (EventKey(1) << width) - 1;
    for (std::size_t i = 0; i < n; ++i) {
        const EventKey v = (keys[i] >> sort_shift) - lo;
        for (int d = 0; d < digits; ++d) ++table[(std::size_t(d) << width) + ((v >> (d * width)) & mask)];
    }
}
template <int width, int... counts>
void count_digits(int digits, const EventKey* keys, std::size_t n, EventKey lo, std::uint32_t* table,
                  std::integer_sequence<int, counts...>) {
    ((digits == counts + 1 ? count_digits<width, counts + 1>(keys, n, lo, table) : void()), ...);
}

// The radix sorts run on (key >> sort_shift) - lo, lo its minimum: the events of a small voxel
// share their high position bits, so the offsets need fewer digits (about 24 bits deep in a tree,
// 3 passes of 8), and one read counts just the digits the largest offset (`range`) has.
template <int width>
void radix_sort(EventKey* keys, std::size_t n, EventKey* tmp, EventKey lo, EventKey range) {
    constexpr EventKey mask = (EventKey(1) << width) - 1;
    constexpr int max_digits = (64 - sort_shift + width - 1) / width;
    int digits = 0;
    for (EventKey r = range; r != 0; r >>= width) ++digits;
    // Digit d takes values up to top(d): the top digit of a narrow range uses few of its buckets.
    const auto top = [&](int d) { return std::min(mask, range >> (d * width)); };
    std::uint32_t table[max_digits << width];
    for (int d = 0; d < digits; ++d) std::fill_n(table + (std::size_t(d) << width), top(d) + 1, 0u);
    count_digits<width>(digits, keys, n, lo, table, std::make_integer_sequence<int, max_digits>());
    EventKey* src = keys;
    EventKey* dst = tmp;
    for (int d = 0; d < digits; ++d) {
        const int shift = d * width;
        std::uint32_t* c = table + (std::size_t(d) << width);
        std::uint32_t sum = 0;
        for (EventKey v = 0, last = top(d); v <= last; ++v) { const std::uint32_t k = c[v]; c[v] = sum; sum += k; }
        for (std::size_t i = 0; i < n; ++i) dst[c[(((src[i] >> sort_shift) - lo) >> shift) & mask]++] = src[i];
        std::swap(src, dst);
    }
    if (src != keys) std::copy(src, src + n, keys);
}

}  // namespace

void sort_event_keys(EventKey* keys, std::size_t n, EventKey* tmp, RankSort rank) {
    if (n <= rank_sort_max && rank) {
        // Keys are distinct (each carries its reference), as the rank sort needs.
        EventKey flipped[rank_sort_scratch(rank_sort_max)];
        rank(keys, n, keys, flipped);
        return;
    }
    if (n < 96) {
        std::sort(keys, keys + n);
        return;
    }
    EventKey lo = ~EventKey(0), hi = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const EventKey v = keys[i] >> sort_shift;
        lo = v < lo ? v : lo;
        hi = v > hi ? v : hi;
    }
    if (lo == hi) return;  // one position and type: already in order (stable)
    if (n < 2048) {
        radix_sort<8>(keys, n, tmp, lo, hi - lo);  // 256-entry tables: cheap to clear and sum for a small node
    } else {
        radix_sort<12>(keys, n, tmp, lo, hi - lo);  // fewer, wider digits for the big lists
    }
}

// From the back, so the keys of `events` move at most once and no buffer is needed.
void merge_sorted(EventKey* events, std::size_t& count, const EventList& extra) {
    std::size_t i = count, j = extra.size();
    count += extra.size();
    for (std::size_t k = count; j > 0;) {
        if (i > 0 && events[i - 1] > extra[j - 1]) events[--k] = events[--i];
        else events[--k] = extra[--j];
    }
}

}  // namespace kdcast
