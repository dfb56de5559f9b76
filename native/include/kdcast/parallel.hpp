// How kdcast runs work on several threads: parallel loops for build, queries and render, a
// fork/join of two tasks for the builder's subtrees, a budget of spare threads for nested
// parallelism, and polling a UI callback while work runs. No pool: threads are started where
// the work is and joined before the call returns. threads == 1 runs inline on the calling thread.
#pragma once
#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace kdcast {

inline int hardware_threads() {
    unsigned n = std::thread::hardware_concurrency();
    return n == 0 ? 1 : int(n);
}

// threads <= 0 means "all cores".
inline int resolve_threads(int threads) { return threads <= 0 ? hardware_threads() : threads; }

// Calls fn() and returns what it threw, null when nothing: how a worker thread hands its
// exception to the thread that joins it.
template <class Fn>
std::exception_ptr call_catching(Fn&& fn) {
    try {
        fn();
    } catch (...) {
        return std::current_exception();
    }
    return nullptr;
}

// Calls body(begin, end) over [0, n) in chunks of `grain`, on `threads` threads (the caller
// is one of them). Chunks are handed out from an atomic counter, so uneven work (rays that hit
// early next to rays that traverse deep) still balances. The first exception thrown by any chunk
// is rethrown on the caller.
template <class Body>
void parallel_for(std::size_t n, std::size_t grain, int threads, Body&& body) {
    if (n == 0) return;
    grain = std::max<std::size_t>(grain, 1);
    std::size_t chunks = (n + grain - 1) / grain;
    int workers = int(std::min<std::size_t>(std::size_t(resolve_threads(threads)), chunks));
    if (workers <= 1) {
        body(std::size_t(0), n);
        return;
    }
    std::atomic<std::size_t> next{0};
    std::exception_ptr error;
    std::mutex error_mutex;
    auto run = [&] {
        for (;;) {
            std::size_t c = next.fetch_add(1, std::memory_order_relaxed);
            if (c >= chunks) return;
            try {
                body(c * grain, std::min(n, (c + 1) * grain));
            } catch (...) {
                std::lock_guard<std::mutex> lock(error_mutex);
                if (!error) error = std::current_exception();
                next.store(chunks);
            }
        }
    };
    std::vector<std::thread> pool;
    pool.reserve(std::size_t(workers - 1));
    for (int i = 1; i < workers; ++i) pool.emplace_back(run);
    run();
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

// Runs `forked` on a new thread while the calling thread runs `here`, and returns when both have
// finished. An exception from either is rethrown on the caller; when both throw, here's wins.
template <class Forked, class Here>
void fork_join(Forked&& forked, Here&& here) {
    std::exception_ptr error;
    std::thread worker([&] { error = call_catching(forked); });
    try {
        here();
    } catch (...) {
        worker.join();
        throw;
    }
    worker.join();
    if (error) std::rethrow_exception(error);
}

// The threads a recursive job may still start beyond its own: a task that finds one spare forks,
// and gives it back when it has joined, so nested forks never run more threads than the budget.
class SpareThreads {
public:
    explicit SpareThreads(int spare) : spare_(spare) {}

    // Takes up to `wanted` threads and returns how many it got (0 when none is spare).
    int take(int wanted) {
        int avail = spare_.load();
        while (avail > 0) {
            const int n = std::min(avail, wanted);
            if (spare_.compare_exchange_weak(avail, avail - n)) return n;
        }
        return 0;
    }
    void give(int n) { spare_.fetch_add(n); }

private:
    std::atomic<int> spare_;
};

// Runs `work` on a worker thread while the calling thread calls `poll()` about every
// `interval`, so a UI callback (which may need a lock such as Python's GIL) never runs inside
// the work itself. poll() returning false asks the work to stop through whatever flag the
// caller shares with it; run_polled still waits for the work to return. Rethrows the work's
// exception on the calling thread.
template <class Work, class Poll>
void run_polled(Work&& work, Poll&& poll, std::chrono::milliseconds interval = std::chrono::milliseconds(40)) {
    std::mutex mutex;
    std::condition_variable done_cv;
    bool done = false;
    std::exception_ptr error;
    std::thread worker([&] {
        error = call_catching(work);
        std::lock_guard<std::mutex> lock(mutex);
        done = true;
        done_cv.notify_one();
    });
    bool polling = true;
    for (;;) {
        {
            std::unique_lock<std::mutex> lock(mutex);
            if (done_cv.wait_for(lock, interval, [&] { return done; })) break;
        }
        if (polling) {
            try {
                polling = poll();
            } catch (...) {
                polling = false;
                worker.join();
                throw;
            }
        }
    }
    worker.join();
    if (error) std::rethrow_exception(error);
}

}  // namespace kdcast
