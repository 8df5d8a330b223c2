#pragma once
// The model config's "pv_rcnn" block (detector "pv_rcnn") -> nn::PVRCNNPartsOptions and PV-RCNN's
// loss weights. Keys follow OpenPCDet's PFE / POINT_HEAD / ROI_HEAD blocks in lower case:
//
//   "pv_rcnn": {
//     "num_keypoints": 4096, "num_output_features": 128,
//     "features_source": ["bev", "x_conv3", "x_conv4", "raw_points"],
//     "sa_layer": {"raw_points": {"mlps": [[16, 16], [16, 16]], "pool_radius": [0.4, 0.8], "nsample": [16, 16]},
//                  "x_conv3": {...}, "x_conv4": {...}},
//     "point_head": {"cls_fc": [256, 256], "gt_extra_width": [0.2, 0.2, 0.2]},
//     "roi_head": {"grid_size": 6, "mlps": [[64, 64], [64, 64]], "pool_radius": [0.8, 1.6], "nsample": [16, 16],
//                  "shared_fc": [256, 256], "cls_fc": [256, 256], "reg_fc": [256, 256], "dropout": 0.3,
//                  "cls_bg_thresh": 0.25},
//     "loss": {"point_cls_weight": 1, "rcnn_cls_weight": 1, "rcnn_reg_weight": 1, "rcnn_corner_weight": 1,
//              "rcnn_code_weights": [1, 1, 1, 1, 1, 1, 1]}
//   }
//
// Every key is optional (defaults: ST3D's da-waymo-kitti pvrcnn_old_anchor.yaml). The proposals
// and the RoI sampler stay in the shared "roi_head" block.

#include "stal3d/io/json_reader.h"
#include "stal3d/modules/detectors/pv_rcnn.h"
#include "stal3d/modules/losses/loss_composer.h"

namespace stal3d::config {

// Reads `block` into parts and the PV-RCNN weights of `weights` (rcnn_cls_weight is `iou`).
// Errors name the key and what was expected.
void parse_pv_rcnn(io::JsonObject block, nn::PVRCNNPartsOptions& parts, nn::DetectionLossWeights& weights);

}  // namespace stal3d::config
