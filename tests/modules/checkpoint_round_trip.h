#pragma once
// The detector tests' checkpoint round trip: a model with non-trivial BatchNorm statistics is
// saved, loaded into a fresh model of the same options (other random weights), and both must give
// identical eval predictions.

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/serialize.h>
#include <torch/utils.h>

#include <filesystem>
#include <string>

#include "stal3d/modules/detectors/detector.h"

namespace stal3d::test {

// `make()` builds a fresh model holder (nn::SecondIoU, nn::PVRCNN, ...).
template <typename Make>
void expect_checkpoint_round_trip(Make make, const nn::Batch& batch, const std::string& file_name) {
  at::manual_seed(1);
  auto a = make();
  {
    torch::NoGradGuard no_grad;
    a->train();
    a->forward(batch);
  }
  const std::string path = (std::filesystem::temp_directory_path() / file_name).string();
  torch::save(a, path);
  at::manual_seed(2);
  auto b = make();
  torch::load(b, path);
  std::filesystem::remove(path);
  a->eval();
  b->eval();
  torch::NoGradGuard no_grad;
  const nn::DetectorOutput pa = a->forward(batch), pb = b->forward(batch);
  ASSERT_EQ(pa.predictions.size(), 1u);
  ASSERT_EQ(pb.predictions.size(), 1u);
  EXPECT_TRUE(at::equal(pa.spatial_features_2d, pb.spatial_features_2d));
  EXPECT_TRUE(at::equal(pa.predictions[0].boxes, pb.predictions[0].boxes));
  EXPECT_TRUE(at::equal(pa.predictions[0].scores, pb.predictions[0].scores));
}

}  // namespace stal3d::test
