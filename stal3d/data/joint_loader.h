#pragma once
// Source and target loaders drawn in lockstep for joint (self-training / adversarial) epochs, as
// ST3D's train_one_epoch_st: one epoch is one pass over the target loader, each step takes one
// target and one source batch, and the source loader starts a further pass (another order, other
// augmentations; deterministic) whenever it runs out.
//
//   JointLoader joint(source_loader, target_loader);
//   joint.set_epoch(e);
//   while (auto step = joint.next()) train(step->source, step->target);

#include <cstdint>
#include <optional>

#include "stal3d/data/data_loader.h"

namespace stal3d::data {

struct JointBatch {
  nn::Batch source;
  nn::Batch target;
};

class JointLoader {
 public:
  // Both loaders must outlive the JointLoader; they are driven only through it.
  JointLoader(DataLoader& source, DataLoader& target);
  void set_epoch(int64_t epoch);
  int64_t num_batches() const { return target_.num_batches(); }
  std::optional<JointBatch> next();
  // Source passes started in the current epoch (1 after set_epoch).
  int64_t source_passes() const { return source_pass_ + 1; }

 private:
  DataLoader& source_;
  DataLoader& target_;
  int64_t epoch_ = 0;
  int64_t source_pass_ = 0;
};

}  // namespace stal3d::data
