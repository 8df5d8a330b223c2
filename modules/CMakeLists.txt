# The torch::nn modules are part of libstal3d.so.
target_sources(stal3d PRIVATE
  sparse/sparse_tensor.cpp
  sparse/sparse_conv.cpp
  sparse/sparse_batch_norm.cpp
  backbones_3d/voxel_backbone8x.cpp
  backbones_3d/mean_vfe.cpp)
target_sources(stal3d PRIVATE
  backbones_2d/height_compression.cpp
  backbones_2d/base_bev_backbone.cpp
  dense_heads/anchor_generator.cpp
  dense_heads/box_coder.cpp
  dense_heads/anchor_head_single.cpp)
target_sources(stal3d PRIVATE
  losses/losses.cpp
  dense_heads/target_assigner.cpp
  dense_heads/anchor_head_loss.cpp)
target_sources(stal3d PRIVATE
  roi_heads/proposal_layer.cpp
  roi_heads/roi_grid_pool.cpp
  roi_heads/roi_sampler.cpp
  roi_heads/second_head.cpp
  detectors/post_processing.cpp)
target_sources(stal3d PRIVATE common/precision.cpp detectors/second_iou.cpp)
# STAL3D's adversarial parts and ST3D++'s domain-specific BatchNorm statistics.
target_sources(stal3d PRIVATE
  adversarial/gradient_reversal.cpp
  adversarial/domain_classifier.cpp
  adversarial/feature_richness.cpp
  adversarial/box_giou.cpp
  adversarial/regressor_alignment.cpp
  adversarial/adversarial_alignment.cpp
  norm/domain_batch_norm.cpp)
