// Parallel loops for build, queries and render. Work is handed out in chunks from an atomic
// counter so uneven rays (some hit early, some traverse deep) still balance across threads.
// threads == 1 runs inline on the calling thread: no thread is created at all.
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

// Calls body(begin, end) over [0, n) in chunks of `grain`, on `threads` threads (the caller
// is one of them). The first exception thrown by any chunk is rethrown on the caller.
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

}  // namespace kdcast

namespace kdcast {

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
        try {
            work();
        } catch (...) {
            error = std::current_exception();
        }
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
