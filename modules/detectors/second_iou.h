#pragma once
// SECOND-IoU: MeanVFE -> VoxelBackBone8x -> HeightCompression -> BaseBEVBackbone -> AnchorHeadSingle
// -> SECONDHead (IoU rescoring of the NMS'd proposals) -> post-processing, as an nn::Detector.

#include <torch/nn/pimpl.h>

#include <vector>

#include "stal3d/modules/detectors/anchor_trunk.h"
#include "stal3d/modules/detectors/second_iou_options.h"
#include "stal3d/modules/roi_heads/second_head.h"

namespace stal3d::nn {

//   SecondIoU model(SecondIoUOptions(3, {0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, {car}));
class SecondIoUImpl : public AnchorTrunkDetectorImpl {
 public:
  explicit SecondIoUImpl(SecondIoUOptions options)
      : AnchorTrunkDetectorImpl("SecondIoU"), options(std::move(options)) {
    reset();
  }
  DetectorOutput forward(const Batch& batch) override;

  // (x, y, z) voxel grid size; sparse shape is (z + 1, y, x).
  std::vector<int64_t> grid_size() const;

  SecondIoUOptions options;
  SECONDHead roi_head{nullptr};

 private:
  void reset();
};
TORCH_MODULE(SecondIoU);

}  // namespace stal3d::nn
