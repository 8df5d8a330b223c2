#pragma once
// LSD radix sort of 64-bit keys on their low `bits` bits, 11 bits per pass (a 2048-bucket histogram
// stays in L1). For the ~100k tuples of a strided rulebook this is ~10x faster than std::sort.

#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

namespace stal3d::sparse {

// Sorts `keys` (stable) by their low `bits` bits, the higher bits riding along, using `scratch` as
// the second buffer; both end up sized keys.size().
inline void radix_sort_u64(std::vector<uint64_t>& keys, std::vector<uint64_t>& scratch, int bits) {
  constexpr int kDigit = 11;
  constexpr size_t kBuckets = size_t(1) << kDigit;
  const size_t n = keys.size();
  scratch.resize(n);
  uint64_t* src = keys.data();
  uint64_t* dst = scratch.data();
  size_t count[kBuckets];
  int passes = 0;
  for (int shift = 0; shift < bits; shift += kDigit, ++passes) {
    // The last digit is cut at `bits`: whatever the keys carry above them must not take part.
    const uint64_t mask = bits - shift >= kDigit ? kBuckets - 1 : (uint64_t(1) << (bits - shift)) - 1;
    std::memset(count, 0, sizeof(count));
    for (size_t i = 0; i < n; ++i) ++count[(src[i] >> shift) & mask];
    size_t sum = 0;
    for (size_t b = 0; b < kBuckets; ++b) {
      const size_t c = count[b];
      count[b] = sum;
      sum += c;
    }
    for (size_t i = 0; i < n; ++i) dst[count[(src[i] >> shift) & mask]++] = src[i];
    std::swap(src, dst);
  }
  if (passes % 2 == 1) keys.swap(scratch);
}

inline int bits_for(uint64_t max_value) {
  int b = 0;
  while (b < 64 && (max_value >> b) != 0) ++b;
  return b;
}

}  // namespace stal3d::sparse
