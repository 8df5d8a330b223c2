#pragma once
// Builders for hand-made KITTI evaluation scenes: objects in front of the camera with chosen image
// boxes, detections as scored copies.

#include <array>
#include <string>
#include <vector>

#include "stal3d/data/kitti_label.h"
#include "stal3d/eval/kitti_eval.h"

namespace stal3d::test {

// A ground-truth object, unoccluded and untruncated (valid for Easy if the box is >40 px high):
// bottom centre (x, 1.5, z) in the camera frame, yaw 0.
inline data::KittiObject gt_object(const std::string& type, double x, double z,
                                   std::array<double, 4> bbox, double l = 4.0, double h = 1.5,
                                   double w = 1.6) {
  data::KittiObject o;
  o.type = type;
  o.truncated = 0;
  o.occluded = 0;
  o.alpha = 0.3;
  o.bbox = bbox;
  o.l = l;
  o.h = h;
  o.w = w;
  o.x = x;
  o.y = 1.5;
  o.z = z;
  o.ry = 0;
  return o;
}

inline data::KittiObject detection(data::KittiObject o, double score) {
  o.truncated = -1;
  o.occluded = -1;
  o.score = score;
  o.has_score = true;
  return o;
}

inline data::KittiObject dontcare(std::array<double, 4> bbox) {
  data::KittiObject o;
  o.type = "DontCare";
  o.truncated = -1;
  o.occluded = -1;
  o.alpha = -10;
  o.bbox = bbox;
  o.h = o.w = o.l = -1;
  o.x = o.y = o.z = -1000;
  o.ry = -10;
  return o;
}

inline std::string frame_name(int i) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%06d", i);
  return buf;
}

// n frames holding one Car (left), one Pedestrian (centre) and one Cyclist (right), all valid
// for Easy, far apart in the image and in 3-D.
inline std::vector<data::FrameAnnotations> three_class_frames(int n) {
  std::vector<data::FrameAnnotations> frames;
  for (int i = 0; i < n; ++i) {
    frames.push_back({frame_name(i),
                      {gt_object("Car", -10, 20, {100, 100, 200, 150}),
                       gt_object("Pedestrian", 0, 20, {400, 100, 450, 150}, 0.8, 1.8, 0.6),
                       gt_object("Cyclist", 10, 20, {700, 100, 780, 150}, 1.8, 1.7, 0.6)}});
  }
  return frames;
}

// Detections equal to the ground truth (DontCare excluded), frame i scored 0.5 + i / 1000.
inline eval::Predictions perfect_predictions(const std::vector<data::FrameAnnotations>& gt) {
  eval::Predictions pred;
  for (size_t i = 0; i < gt.size(); ++i) {
    auto& dets = pred[gt[i].frame_id];
    for (const auto& o : gt[i].objects)
      if (o.type != "DontCare") dets.push_back(detection(o, 0.5 + 0.001 * i));
  }
  return pred;
}

}  // namespace stal3d::test
