#pragma once
// The process's resident set, as the kernel counts it (/proc/self/statm): what the trainer logs per
// step (`mem/rss_mb`) and the memory benchmarks compare between warm-up and the end of a run.

namespace stal3d {

// Megabytes (2^20 bytes); 0 where /proc is not readable.
double resident_memory_mb();

}  // namespace stal3d
