#include "stal3d/eval/detection_counts.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "stal3d/eval/overlaps.h"

namespace stal3d::eval {
namespace {

bool near_enough(const data::KittiObject& o, double max_distance) {
  return std::hypot(o.x, o.z) <= max_distance;  // camera frame: x right, z forward
}

}  // namespace

DetectionCounts count_detections(const std::vector<data::FrameAnnotations>& gt, const Predictions& pred,
                                 const CountOptions& o) {
  DetectionCounts c;
  c.options = o;
  static const std::vector<data::KittiObject> kNone;
  for (const data::FrameAnnotations& frame : gt) {
    ++c.frames;
    const auto it = pred.find(frame.frame_id);
    const std::vector<data::KittiObject>& all_dets = it == pred.end() ? kNone : it->second;
    std::vector<data::KittiObject> dets;
    for (const auto& d : all_dets)
      if (d.type == o.cls && d.score >= o.min_score && near_enough(d, o.max_distance)) dets.push_back(d);
    std::stable_sort(dets.begin(), dets.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
    // Ground truth in range: the class's boxes first, then everything else it may overlap.
    std::vector<data::KittiObject> boxes;
    int64_t own = 0;
    for (const auto& g : frame.objects)
      if (g.type == o.cls && near_enough(g, o.max_distance)) boxes.push_back(g), ++own;
    for (const auto& g : frame.objects)
      if (g.type != o.cls) boxes.push_back(g);
    c.num_gt += own;
    c.detections += static_cast<int64_t>(dets.size());
    if (dets.empty()) continue;
    const FrameOverlaps ov = compute_frame_overlaps(boxes, dets);
    std::vector<bool> taken(boxes.size(), false);
    for (int d = 0; d < ov.num_det; ++d) {
      int best = -1;
      double best_iou = o.bev_iou;
      for (int g = 0; g < own; ++g) {
        const double iou = ov.at(kMetricBev, d, g);
        if (!taken[g] && iou >= best_iou) best = g, best_iou = iou;
      }
      if (best >= 0) {
        taken[best] = true;
        ++c.found_gt;
        continue;
      }
      bool excused = false;
      for (int g = static_cast<int>(own); g < ov.num_gt && !excused; ++g) {
        // DontCare regions have no 3-D box: as in the devkit, half of the detection's image box
        // inside one excuses it.
        excused = boxes[g].type == "DontCare" ? image_box_overlap(dets[d].bbox, boxes[g].bbox, 0) >= 0.5
                                              : ov.at(kMetricBev, d, g) >= o.bev_iou;
      }
      if (!excused) ++c.false_positives;
    }
  }
  return c;
}

nlohmann::json detection_counts_json(const DetectionCounts& c) {
  return {{"class", c.options.cls},         {"min_score", c.options.min_score},
          {"bev_iou", c.options.bev_iou},   {"max_distance", std::isfinite(c.options.max_distance) ? nlohmann::json(c.options.max_distance) : nlohmann::json(nullptr)},
          {"frames", c.frames},             {"num_gt", c.num_gt},
          {"found_gt", c.found_gt},         {"recall", c.recall()},
          {"detections", c.detections},     {"false_positives", c.false_positives},
          {"false_positives_per_frame", c.false_positives_per_frame()}};
}

std::string format_detection_counts(const DetectionCounts& c) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "%s at score >= %.2f, BEV IoU >= %.2f: found %lld of %lld (recall %.2f), %lld detections, "
                "%lld false positives (%.2f per frame, %lld frames)\n",
                c.options.cls.c_str(), c.options.min_score, c.options.bev_iou, static_cast<long long>(c.found_gt),
                static_cast<long long>(c.num_gt), c.recall(), static_cast<long long>(c.detections),
                static_cast<long long>(c.false_positives), c.false_positives_per_frame(),
                static_cast<long long>(c.frames));
  return buf;
}

}  // namespace stal3d::eval
