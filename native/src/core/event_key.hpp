// The sweep builder's events as packed 64-bit keys, and the buffers a node's event lists live in.
//
// A key holds the event's position (as order-preserving bits), then its type, then the index of
// the reference it belongs to. One integer compare replaces a three-field comparison, and the
// order is total, so the build is deterministic whatever the thread count.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <utility>

#include "kdcast/sweep_builder.hpp"

namespace kdcast {

using EventKey = std::uint64_t;
constexpr std::uint32_t ref_index_bits = 30;
constexpr std::uint32_t ref_index_mask = (1u << ref_index_bits) - 1;

inline std::uint32_t order_bits(float f) {
    f += 0.0f;  // -0 and +0 are one plane: map -0 to +0 so their events group together
    std::uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    // Negative: flip every bit; positive: set the sign bit (a mask, not a branch).
    return u ^ (std::uint32_t(std::int32_t(u) >> 31) | 0x80000000u);
}
inline float from_order_bits(std::uint32_t u) {
    u = (u & 0x80000000u) ? (u & 0x7fffffffu) : ~u;
    float f;
    std::memcpy(&f, &u, sizeof f);
    return f;
}
inline EventKey make_key(float position, EventType type, std::uint32_t ref) {
    return (EventKey(order_bits(position)) << 32) | (EventKey(type) << ref_index_bits) | ref;
}

inline float key_position(EventKey k) { return from_order_bits(std::uint32_t(k >> 32)); }
inline EventType key_type(EventKey k) { return EventType((std::uint32_t(k) >> ref_index_bits) & 3u); }
inline std::uint32_t key_ref(EventKey k) { return std::uint32_t(k) & ref_index_mask; }

// Event lists are refilled for every node: a buffer whose resize leaves new keys uninitialised
// (gather sizes it for the most events there can be, writes through a pointer, then trims it)
// and never shrinks its storage. std::vector would zero the keys, or with an allocator that
// default-initialises, still walk them one by one.
class EventList {
public:
    EventKey* data() { return keys_.get(); }
    const EventKey* data() const { return keys_.get(); }
    std::size_t size() const { return size_; }
    EventKey* begin() { return data(); }
    EventKey* end() { return data() + size_; }
    const EventKey& operator[](std::size_t i) const { return keys_[i]; }
    void resize(std::size_t n) {
        if (n > capacity_) {
            const std::size_t grown = std::max(n, 2 * capacity_);
            std::unique_ptr<EventKey[]> keys(new EventKey[grown]);  // uninitialised
            std::copy(data(), data() + size_, keys.get());
            keys_ = std::move(keys);
            capacity_ = grown;
        }
        size_ = n;
    }

private:
    std::unique_ptr<EventKey[]> keys_;
    std::size_t size_ = 0, capacity_ = 0;
};

// The O(N log N) builder's sorted events of one node, all three axes in one block (one allocation
// per node): axis a's count[a] events start at a * stride, stride = 2 * references, room for the
// most there can be.
struct EventBlock {
    std::unique_ptr<EventKey[]> keys;
    std::size_t stride = 0, count[3] = {0, 0, 0};

    void allocate(std::size_t n_refs) {
        stride = 2 * n_refs;
        keys.reset(new EventKey[3 * stride]);  // uninitialised: every key is written before it is read
        count[0] = count[1] = count[2] = 0;
    }
    EventKey* axis(int a) { return keys.get() + std::size_t(a) * stride; }
    const EventKey* axis(int a) const { return keys.get() + std::size_t(a) * stride; }
};

}  // namespace kdcast
