#pragma once
// One frame's picture for the training curves: a bird's-eye view of frame `index` of `dataset`
// with its labels (green) and the model's predictions (red), so an evaluation's numbers come with a
// look at what the detector does (TensorBoard's image tab shows one per evaluation).

#include <memory>
#include <string>

#include "stal3d/data/collate.h"
#include "stal3d/data/dataset.h"
#include "stal3d/modules/detectors/detector.h"
#include "stal3d/viz/bev_image.h"

namespace stal3d::trainers {

// Written atomically as a PNG at `path`; returns the number of predicted boxes drawn.
int64_t write_bev_snapshot(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset, int64_t index,
                           const data::VoxelGridOptions& voxels, const viz::BevView& view, const std::string& path);

}  // namespace stal3d::trainers
