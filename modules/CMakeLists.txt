# The torch::nn modules: sparse convolution, the SECOND-IoU detector and its parts, the loss
# composer, STAL3D's adversarial parts and ST3D++'s domain-specific BatchNorm statistics.
stal3d_add_layer(stal3d_nn EXPORT_NAME nn
  SOURCES
    sparse/sparse_tensor.cpp
    sparse/sparse_conv.cpp
    sparse/sparse_batch_norm.cpp
    backbones_3d/voxel_backbone8x.cpp
    backbones_3d/mean_vfe.cpp
    backbones_2d/height_compression.cpp
    backbones_2d/base_bev_backbone.cpp
    dense_heads/anchor_generator.cpp
    dense_heads/box_coder.cpp
    dense_heads/anchor_head_single.cpp
    losses/losses.cpp
    losses/loss_terms.cpp
    losses/loss_composer.cpp
    losses/corner_loss.cpp
    dense_heads/target_assigner.cpp
    dense_heads/anchor_head_loss.cpp
    roi_heads/proposal_layer.cpp
    roi_heads/roi_grid_pool.cpp
    roi_heads/roi_sampler.cpp
    roi_heads/fc_layers.cpp
    roi_heads/second_head.cpp
    roi_heads/pvrcnn_head.cpp
    roi_heads/pvrcnn_head_loss.cpp
    detectors/post_processing.cpp
    common/precision.cpp
    common/box_frame.cpp
    detectors/anchor_trunk.cpp
    detectors/second_iou.cpp
    detectors/pv_rcnn.cpp
    detectors/detector_factory.cpp
    adversarial/gradient_reversal.cpp
    adversarial/domain_classifier.cpp
    adversarial/feature_richness.cpp
    adversarial/box_giou.cpp
    adversarial/regressor_alignment.cpp
    adversarial/adversarial_alignment.cpp
    norm/domain_batch_norm.cpp
    pfe/stack_sa_module.cpp
    pfe/keypoints.cpp
    pfe/voxel_set_abstraction.cpp
    pfe/point_head_simple.cpp
  PUBLIC stal3d_ops torch)
