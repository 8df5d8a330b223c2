#include "stal3d/data/joint_loader.h"

#include <c10/util/Exception.h>

namespace stal3d::data {

JointLoader::JointLoader(DataLoader& source, DataLoader& target) : source_(source), target_(target) {
  TORCH_CHECK(source_.num_batches() > 0, "JointLoader: the source loader has no batch");
  set_epoch(0);
}

void JointLoader::set_epoch(int64_t epoch) {
  epoch_ = epoch;
  source_pass_ = 0;
  source_.set_epoch(epoch, 0);
  target_.set_epoch(epoch);
}

std::optional<JointBatch> JointLoader::next() {
  auto target = target_.next();
  if (!target) return std::nullopt;
  auto source = source_.next();
  if (!source) {
    source_.set_epoch(epoch_, ++source_pass_);
    source = source_.next();
    TORCH_CHECK(source.has_value(), "JointLoader: the source loader has no batch");
  }
  return JointBatch{std::move(*source), std::move(*target)};
}

}  // namespace stal3d::data
