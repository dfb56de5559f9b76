// Where a ray's traversal spends its work: interior nodes stepped through, leaves visited and
// ray–triangle tests, the two terms the SAH weighs (K_T per node, K_I per test). The counters
// behind the queries' stats=True and the renderer's cost view.
//
// Traversals take the counting policy as a template parameter: NoCounts (every query that asks
// for no stats) has empty members, so that instantiation is the uncounted traversal itself, with
// no counter and no branch on one in its loop; CountInto adds to one ray's RayCounts.
//
// What is counted, whatever the path (single ray, SIMD leaf, packet) or the SIMD level:
// * nodes: interior nodes whose split plane the ray was tested against;
// * leaves: leaves the ray reached, empty ones included;
// * tests: triangles tested in the leaves it reached, in leaf order up to the answer: all of a
//   leaf's for a closest hit, those up to the hit that answers an any-hit query. A SIMD group
//   computes a few lanes more (padding, lanes past an any-hit answer); those are not counted, so
//   the numbers are the algorithm's, the same on every CPU.
// A ray in a packet is charged every node and triangle its packet visited while the ray was
// active there (its interval still overlapped the node and it was not yet done): work shared by
// k active rays counts once for each of them, so a ray's counts equal its single-ray counts and
// the packet's saving shows as time, not as smaller numbers.
//
// uint32 cannot overflow for one ray: a traversal visits each node at most once (fewer than 2^30
// nodes) and tests at most the references of the leaves it visits (fewer than 2^32).
#pragma once
#include <cstdint>

namespace kdcast {

struct RayCounts {
    std::uint32_t nodes = 0, leaves = 0, tests = 0;
};

// The policy of a traversal that counts nothing: the default, compiled away.
struct NoCounts {
    static constexpr bool enabled = false;
    void node() const {}
    void leaf() const {}
    void tests(std::uint32_t) const {}
    RayCounts* target() const { return nullptr; }
};

// The policy of a traversal that adds its ray's work to *counts.
struct CountInto {
    static constexpr bool enabled = true;
    RayCounts* counts;
    void node() const { ++counts->nodes; }
    void leaf() const { ++counts->leaves; }
    void tests(std::uint32_t n) const { counts->tests += n; }
    RayCounts* target() const { return counts; }
};

}  // namespace kdcast
