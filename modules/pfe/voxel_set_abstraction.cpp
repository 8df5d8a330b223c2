#include "stal3d/modules/pfe/voxel_set_abstraction.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/linear.h>

#include "stal3d/modules/pfe/keypoints.h"

namespace stal3d::nn {
namespace {

StackSAModuleOptions sa(int64_t in, std::vector<double> radii, std::vector<int64_t> nsamples, int64_t width) {
  return StackSAModuleOptions().in_channels(in).radii(std::move(radii)).nsamples(std::move(nsamples)).mlps(
      {{width, width}, {width, width}});
}

// Stacked-frame counts of rows whose first column is the batch index (rows are grouped by frame).
at::Tensor frame_counts(const at::Tensor& batch_index, int64_t batch_size) {
  return at::bincount(batch_index.to(at::kLong), {}, batch_size);
}

}  // namespace

std::vector<VsaVoxelSource> VoxelSetAbstractionOptions::default_voxel_sources() {
  return {{1, 1, sa(16, {0.4, 0.8}, {16, 16}, 16)},
          {2, 2, sa(32, {0.8, 1.2}, {16, 32}, 32)},
          {3, 4, sa(64, {1.2, 2.4}, {16, 32}, 64)},
          {4, 8, sa(64, {2.4, 4.8}, {16, 32}, 64)}};
}

void validate(const VoxelSetAbstractionOptions& o) {
  TORCH_CHECK(o.voxel_size().size() == 3, "VoxelSetAbstractionOptions: voxel_size needs 3 values, got ",
              o.voxel_size().size());
  TORCH_CHECK(o.point_cloud_range().size() == 6, "VoxelSetAbstractionOptions: point_cloud_range needs 6 values, got ",
              o.point_cloud_range().size());
  TORCH_CHECK(o.num_keypoints() > 0, "VoxelSetAbstractionOptions: num_keypoints must be positive, got ",
              o.num_keypoints());
  TORCH_CHECK(o.num_output_features() > 0, "VoxelSetAbstractionOptions: num_output_features must be positive, got ",
              o.num_output_features());
  TORCH_CHECK(o.bev_channels() >= 0 && o.bev_stride() > 0, "VoxelSetAbstractionOptions: bev_channels must be >= 0 "
              "and bev_stride positive, got ", o.bev_channels(), " and ", o.bev_stride());
  for (size_t i = 0; i < o.voxel_sources().size(); ++i) {
    const auto& s = o.voxel_sources()[i];
    TORCH_CHECK(s.stage >= 1 && s.stage <= 4, "VoxelSetAbstractionOptions: voxel_sources[", i,
                "].stage must be 1..4 (x_conv1..x_conv4), got ", s.stage);
    TORCH_CHECK(s.downsample > 0, "VoxelSetAbstractionOptions: voxel_sources[", i,
                "].downsample must be positive, got ", s.downsample);
  }
  TORCH_CHECK(o.bev_channels() > 0 || o.use_raw_points() || !o.voxel_sources().empty(),
              "VoxelSetAbstractionOptions: no feature source (bev, raw points or voxel stages) is read");
}

int64_t VoxelSetAbstractionImpl::fused_input_channels() const {
  int64_t c = options.bev_channels();
  if (options.use_raw_points()) c += output_channels(options.raw_points());
  for (const auto& s : options.voxel_sources()) c += output_channels(s.sa);
  return c;
}

void VoxelSetAbstractionImpl::reset() {
  validate(options);
  SA_layers = register_module("SA_layers", torch::nn::ModuleList());
  for (const auto& s : options.voxel_sources()) SA_layers->push_back(StackSAModule(s.sa));
  if (options.use_raw_points()) SA_rawpoints = register_module("SA_rawpoints", StackSAModule(options.raw_points()));
  vsa_point_feature_fusion = register_module(
      "vsa_point_feature_fusion",
      torch::nn::Sequential(
          torch::nn::Linear(torch::nn::LinearOptions(fused_input_channels(), options.num_output_features()).bias(false)),
          torch::nn::BatchNorm1d(options.num_output_features()), torch::nn::ReLU()));
}

VsaOutput VoxelSetAbstractionImpl::forward(const VsaInput& in) {
  const int64_t b = in.batch_size, k = options.num_keypoints();
  TORCH_CHECK(b > 0, "VoxelSetAbstraction: batch_size must be positive, got ", b);
  VsaOutput out;
  out.point_coords = sample_keypoints(in.points, b, k);
  const at::Tensor keypoints = out.point_coords.narrow(1, 1, 3).contiguous();
  const at::Tensor keypoint_cnt = at::full({b}, k, at::kLong);
  const auto& range = options.point_cloud_range();
  const auto& vs = options.voxel_size();
  std::vector<at::Tensor> parts;
  if (options.bev_channels() > 0) {
    TORCH_CHECK(in.bev.defined() && in.bev.dim() == 4 && in.bev.size(0) == b && in.bev.size(1) == options.bev_channels(),
                "VoxelSetAbstraction: bev must be [", b, ", ", options.bev_channels(), ", H, W], got ",
                in.bev.defined() ? in.bev.sizes() : at::IntArrayRef{});
    // Cell coordinates without a half-cell shift, as OpenPCDet computes them.
    const double sx = vs[0] * options.bev_stride(), sy = vs[1] * options.bev_stride();
    std::vector<at::Tensor> frames;
    for (int64_t f = 0; f < b; ++f) {
      const at::Tensor kp = keypoints.narrow(0, f * k, k);
      frames.push_back(bilinear_interpolate(in.bev[f].permute({1, 2, 0}), (kp.select(1, 0) - range[0]) / sx,
                                            (kp.select(1, 1) - range[1]) / sy));
    }
    parts.push_back(at::cat(frames));
  }
  if (options.use_raw_points()) {
    const at::Tensor order = std::get<1>(in.points.select(1, 0).sort(/*stable=*/true, 0, false));
    const at::Tensor pts = in.points.index_select(0, order);
    const int64_t c = options.raw_points().in_channels();
    TORCH_CHECK(pts.size(1) >= 4 + c, "VoxelSetAbstraction: raw_points reads ", c,
                " point features beyond x, y, z but the points have ", pts.size(1) - 4);
    const at::Tensor features = c > 0 ? pts.narrow(1, 4, c).contiguous() : at::Tensor();
    parts.push_back(SA_rawpoints->forward(pts.narrow(1, 1, 3).contiguous(), frame_counts(pts.select(1, 0), b),
                                          keypoints, keypoint_cnt, features));
  }
  for (size_t i = 0; i < options.voxel_sources().size(); ++i) {
    const auto& s = options.voxel_sources()[i];
    TORCH_CHECK(in.voxels != nullptr, "VoxelSetAbstraction: voxel_sources need the backbone's stage outputs");
    const SparseTensor* stages[] = {&in.voxels->x_conv1, &in.voxels->x_conv2, &in.voxels->x_conv3, &in.voxels->x_conv4};
    const SparseTensor& st = *stages[s.stage - 1];
    // SparseTensor sites are sorted by (b, z, y, x), so each frame's voxels are one block of rows.
    const at::Tensor centres = voxel_centers(st.indices, s.downsample, vs, range).to(keypoints.scalar_type());
    parts.push_back(SA_layers->ptr<StackSAModuleImpl>(i)->forward(
        centres, frame_counts(st.indices.select(1, 0), b), keypoints, keypoint_cnt, st.features));
  }
  out.point_features_before_fusion = parts.size() == 1 ? parts[0] : at::cat(parts, 1);
  out.point_features = vsa_point_feature_fusion->forward(out.point_features_before_fusion);
  return out;
}

}  // namespace stal3d::nn
