// Sorting a node's event keys (event_key.hpp), the machinery behind the sweep builder's sort step:
// short lists go to the branch-free rank sort (rank_sort.hpp) where the SIMD level has one, else
// std::sort; longer lists to a stable LSD radix sort on the position and type bits only. And the
// merge of two sorted lists that the O(N log N) builder does instead of a sort below the root.
#pragma once
#include <cstddef>

#include "event_key.hpp"
#include "rank_sort.hpp"

namespace kdcast {

// Sorts keys[0, n) ascending, with tmp[0, n) to work in. The keys must be in reference order
// (as gather emits them): the radix sort leaves the reference bits out and relies on its
// stability for them. `rank`: rank_sort_kernel(), asked once by the caller; null where the SIMD
// level in use has no rank sort.
void sort_event_keys(EventKey* keys, std::size_t n, EventKey* tmp, RankSort rank);

// Merges the sorted `extra` into the sorted events[0, count) in place, growing `count`; events has
// room for count + extra.size() keys. The O(N log N) builder's merge of a child's spliced events
// with its clipped references' new ones.
void merge_sorted(EventKey* events, std::size_t& count, const EventList& extra);

}  // namespace kdcast
