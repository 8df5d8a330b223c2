#pragma once
// The data-parallel replicas of a run as one process sees them: its rank, and the collectives the
// Trainer calls at the same points on every rank (weights broadcast, statistics and gradient
// averaging, the replicas' fingerprint, the micro-batch seeds, the data shards). Without a process
// group every call is a no-op, so single-process code reads the same.

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "stal3d/data/data_loader.h"
#include "stal3d/trainers/distributed/process_group.h"

namespace stal3d::trainers {

class Replicas {
 public:
  explicit Replicas(std::shared_ptr<dist::ProcessGroup> group) : group_(std::move(group)) {}

  bool distributed() const { return group_ != nullptr; }
  bool is_main() const { return !group_ || group_->is_main(); }
  int64_t world() const { return group_ ? group_->world_size() : 1; }
  int64_t rank() const { return group_ ? group_->rank() : 0; }
  dist::ProcessGroup& group() const { return *group_; }

  // Rank 0's values everywhere (after construction and after loading weights).
  void broadcast(const std::vector<at::Tensor>& tensors) const;
  // Running statistics averaged in place.
  void average(const std::vector<at::Tensor>& tensors) const;
  // Mean gradients of `parameters` and mean logged terms over the ranks, before the optimizer step.
  void average_gradients(const std::vector<at::Tensor>& parameters, std::map<std::string, double>& terms);
  const dist::AllReduceStats& last_allreduce() const { return allreduce_; }
  // The largest gap over the ranks of a fingerprint (sum, sum of squares) of each tensor: 0 when
  // the replicas are identical.
  double divergence(const std::vector<at::Tensor>& parameters) const;
  void barrier() const;
  // This rank's share of a loader's frames.
  void shard(data::LoaderOptions& options) const;

  // The generator of one micro-batch's random draws (the IoU stage's RoI sampling), seeded from
  // (seed, step, the micro-batch's place in the global batch): rank r's micro-batch m of a step is
  // global micro-batch m * ranks + r, so W ranks draw what one process accumulating W
  // micro-batches draws, and a resumed run draws what an uninterrupted one does.
  at::Generator micro_batch_generator(int64_t seed, int64_t step, int64_t micro_index) const;

 private:
  std::shared_ptr<dist::ProcessGroup> group_;
  dist::AllReduceStats allreduce_;  // the last step's gradient all-reduce
};

}  // namespace stal3d::trainers
