#pragma once
// Work sharing for the CPU kernels: each thread owns a contiguous share of the work, cut into
// chunks, and a thread that has finished its own takes chunks from the back of another's. The two
// cores of a VM are not equally fast (one ran 12-17 % slower over a whole training step here), so
// an even split leaves the faster one waiting; handing every chunk out dynamically instead loses
// the locality of contiguous shares and was slower whenever the cores were even.

#include <array>
#include <atomic>
#include <cstdint>
#include <utility>
#include <vector>

#include <ATen/Parallel.h>

namespace stal3d::ops::detail {

// Chunks [0, n) of one share: the owner takes them from the front, others from the back. Both ends
// live in one word, so a claim is one CAS.
class ChunkRange {
 public:
  void reset(uint32_t n) { ends_.store(uint64_t(n), std::memory_order_relaxed); }
  // The next chunk, or -1 when none is left.
  int64_t take(bool from_front) {
    uint64_t ends = ends_.load(std::memory_order_relaxed);
    for (;;) {
      const uint32_t front = static_cast<uint32_t>(ends >> 32), back = static_cast<uint32_t>(ends);
      if (front >= back) return -1;
      const uint64_t claimed = from_front ? ends + (uint64_t(1) << 32) : ends - 1;
      if (ends_.compare_exchange_weak(ends, claimed, std::memory_order_relaxed)) return from_front ? front : back - 1;
    }
  }

 private:
  alignas(64) std::atomic<uint64_t> ends_{0};  // front << 32 | back; a line of its own
};

// Calls body(begin, end) on disjoint ranges covering [0, n), on `threads` threads: thread t's share
// is [n t / threads, n (t + 1) / threads) in chunks_per_thread chunks, then it helps the others.
template <typename Body>
void parallel_with_stealing(int64_t n, int64_t threads, int64_t chunks_per_thread, const Body& body) {
  if (threads <= 1 || n <= 1) {
    if (n > 0) body(int64_t(0), n);
    return;
  }
  // Up to 8 threads the shares live on the stack: the voxelizer calls this twice per frame, and
  // an op should not allocate per call for its bookkeeping.
  constexpr int64_t kLocalShares = 8;
  std::array<ChunkRange, kLocalShares> local;
  std::vector<ChunkRange> heap(threads > kLocalShares ? threads : 0);
  ChunkRange* shares = threads > kLocalShares ? heap.data() : local.data();
  for (int64_t t = 0; t < threads; ++t) shares[t].reset(static_cast<uint32_t>(chunks_per_thread));
  const int64_t chunks = threads * chunks_per_thread;
  const auto run = [&](int64_t t, int64_t c) {
    const int64_t g = t * chunks_per_thread + c;
    const int64_t begin = n * g / chunks, end = n * (g + 1) / chunks;
    if (begin < end) body(begin, end);
  };
  at::parallel_for(0, threads, 1, [&](int64_t b, int64_t e) {
    for (int64_t t = b; t < e; ++t) {
      for (int64_t c = shares[t].take(true); c >= 0; c = shares[t].take(true)) run(t, c);
      for (int64_t o = 1; o < threads; ++o) {
        const int64_t victim = (t + o) % threads;
        for (int64_t c = shares[victim].take(false); c >= 0; c = shares[victim].take(false)) run(victim, c);
      }
    }
  });
}

}  // namespace stal3d::ops::detail
