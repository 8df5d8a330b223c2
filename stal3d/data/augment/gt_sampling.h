#pragma once
// gt_sampling (database copy-paste, OpenPCDet DataBaseSampler): per class in config order, draw up
// to sample_groups[class] (minus the boxes of that class already in the frame when
// limit_whole_scene) database objects without replacement; keep the candidates whose BEV IoU with
// every existing box and every other candidate is 0; remove the frame's points inside the kept
// boxes and paste the objects' points. Sampled boxes get score 1.

#include <map>
#include <memory>

#include "stal3d/data/augment/augmentation.h"
#include "stal3d/data/augment/gt_database.h"

namespace stal3d::data::augment {

class GtSampling : public Augmentation {
 public:
  GtSampling(std::shared_ptr<const GtDatabase> database, std::map<int64_t, int64_t> sample_groups,
             bool limit_whole_scene)
      : db_(std::move(database)), groups_(std::move(sample_groups)), limit_(limit_whole_scene) {}
  void apply(Frame& frame, std::mt19937_64& rng) const override;
  std::string name() const override { return "gt_sampling"; }

 private:
  std::shared_ptr<const GtDatabase> db_;
  std::map<int64_t, int64_t> groups_;  // class id -> target count
  bool limit_;
};

}  // namespace stal3d::data::augment
