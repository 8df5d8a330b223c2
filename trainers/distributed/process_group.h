#pragma once
// The collectives data-parallel training needs, on PyTorch's own c10d engine (a rendezvous store: c10d's
// FileStore for the ranks of one machine, the authenticated auth_store.h across machines;
// ProcessGroupGloo). LibTorch's C++ frontend has no DistributedDataParallel, so this is the recipe
// DDP runs, made explicit: identical replicas (broadcast from rank 0), local forward / backward,
// gradients all-reduced in a few flat buckets and averaged, then the same optimizer step
// everywhere. Every rank must call the same methods in the same order with the same shapes; a
// mismatch, or a rank that died, ends in an error within the timeout instead of a hang.
//
//   auto pg = std::make_shared<ProcessGroup>(dist_options_from_env());
//   pg->broadcast(params_and_buffers);
//   ... loss.backward(); pg->average_gradients(params); optimizer.step();

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stal3d/trainers/distributed/dist_options.h"

namespace stal3d::trainers::dist {

struct AllReduceStats {
  int64_t bytes = 0;     // payload all-reduced (per rank)
  int64_t buckets = 0;
  double seconds = 0;    // wall time of the collectives (including waiting for slower ranks)
};

class ProcessGroup {
 public:
  // Rendezvous: blocks until every rank has joined (or the timeout passes, with an error naming the
  // master address and port).
  explicit ProcessGroup(const DistOptions& options);
  ~ProcessGroup();
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;

  int rank() const { return options_.rank; }
  int world_size() const { return options_.world_size; }
  bool is_main() const { return options_.rank == 0; }
  const DistOptions& options() const { return options_; }

  // Overwrites every tensor (in place) with rank 0's values; tensors of any dtype.
  void broadcast(const std::vector<at::Tensor>& tensors);

  // Replaces each parameter's gradient by its mean over the ranks. A gradient that is undefined on
  // this rank counts as zero; one undefined on every rank stays undefined (as in a one-process run,
  // where the optimizer skips it).
  AllReduceStats average_gradients(const std::vector<at::Tensor>& parameters);

  // In-place mean over the ranks of floating tensors (BatchNorm statistics); others are left alone.
  void average(const std::vector<at::Tensor>& tensors);

  // Element-wise reductions of small double vectors (logged loss terms, replica fingerprints).
  std::vector<double> sum(const std::vector<double>& values);
  std::vector<double> max(const std::vector<double>& values);
  std::vector<double> min(const std::vector<double>& values);

  void barrier();

  // Every rank contributes one string under `key`; all ranks receive all of them, in rank order.
  // Carried by the store (no shared file system needed); `key` must be new for each exchange. Each
  // share is sealed with the job's secret (job_secret.h): one that was changed or not written by
  // that rank of this job throws, naming the rank, instead of being returned.
  std::vector<std::string> all_gather(const std::string& key, const std::string& mine);

 private:
  struct Impl;
  DistOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stal3d::trainers::dist
