#pragma once
// Process-wide runtime settings that LibTorch programs on this class of machine need at start-up.

#include <cstddef>
#include <string>

namespace stal3d {

struct RuntimeOptions {
  // Intra-op threads for LibTorch and our OpenMP loops; 0 = the number of online cores.
  // LibTorch as packaged by Debian starts with 1 thread, so this is always set explicitly.
  int num_threads = 0;
  // Keep freed memory in the heap instead of returning it to the kernel. Big activations
  // (36 MB BEV maps) are otherwise mmapped and unmapped on every iteration, and a first touch of
  // fresh memory costs ~20 us per 4 KiB page in a VM: 2.6x on the BEV backbone.
  bool tune_allocator = true;
  std::size_t trim_threshold_bytes = std::size_t(64) << 30;
};

// Applies the options; safe to call more than once (later calls win).
void init_runtime(const RuntimeOptions& options = {});

// Reads STAL3D_NUM_THREADS and STAL3D_TUNE_MALLOC (0/1) over the given defaults.
RuntimeOptions runtime_options_from_env(RuntimeOptions defaults = {});

// "threads=2 allocator=tuned" for logs.
std::string describe_runtime();

}  // namespace stal3d
