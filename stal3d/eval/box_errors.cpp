#include "stal3d/eval/box_errors.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "stal3d/ops/iou3d.h"

namespace stal3d::eval {
namespace {

// Camera-frame objects as (x, y, z, dx, dy, dz, heading) boxes for the IoU ops: the footprint in
// the camera's x-z plane (length along the heading (cos ry, -sin ry), width across it) and the
// centre height up (KITTI's location is the bottom centre, camera y points down). The BEV IoU reads
// the footprint alone; the 3-D IoU adds the vertical extent.
at::Tensor camera_boxes(const std::vector<const data::KittiObject*>& objects) {
  at::Tensor t = at::zeros({static_cast<int64_t>(objects.size()), 7}, at::kFloat);
  float* out = t.data_ptr<float>();
  for (size_t i = 0; i < objects.size(); ++i) {
    const data::KittiObject& o = *objects[i];
    const double row[7] = {o.x, o.z, o.h / 2 - o.y, o.l, o.w, o.h, -o.ry};
    for (int k = 0; k < 7; ++k) out[i * 7 + k] = static_cast<float>(row[k]);
  }
  return t;
}

struct Sums {
  int64_t num_gt = 0, matched = 0;
  double d[3] = {0, 0, 0}, a[3] = {0, 0, 0}, centre = 0, dz = 0, abs_dz = 0;
  int64_t footprint_07 = 0, vertical_miss = 0;
};

}  // namespace

nlohmann::json matched_box_errors(const std::vector<data::FrameAnnotations>& gt, const Predictions& predictions,
                                  const std::vector<std::string>& classes, double min_bev_iou) {
  TORCH_CHECK(min_bev_iou > 0 && min_bev_iou <= 1, "matched_box_errors: min_bev_iou must be in (0, 1], got ",
              min_bev_iou);
  std::vector<Sums> sums(classes.size());
  for (const data::FrameAnnotations& frame : gt) {
    const auto found = predictions.find(frame.frame_id);
    for (size_t c = 0; c < classes.size(); ++c) {
      std::vector<const data::KittiObject*> g, p;
      for (const auto& o : frame.objects)
        if (o.type == classes[c]) g.push_back(&o);
      if (found != predictions.end())
        for (const auto& o : found->second)
          if (o.type == classes[c]) p.push_back(&o);
      sums[c].num_gt += static_cast<int64_t>(g.size());
      if (g.empty() || p.empty()) continue;
      std::stable_sort(p.begin(), p.end(), [](const auto* a, const auto* b) { return a->score > b->score; });
      const at::Tensor pb = camera_boxes(p), gb = camera_boxes(g);
      const at::Tensor iou = ops::boxes_iou_bev(pb, gb).to(at::kDouble).contiguous();
      const double* v = iou.data_ptr<double>();
      at::Tensor iou3d;  // computed once per frame and class, when a footprint first reaches 0.7
      std::vector<bool> taken(g.size(), false);
      for (size_t i = 0; i < p.size(); ++i) {
        int64_t best = -1;
        double best_iou = min_bev_iou;
        for (size_t j = 0; j < g.size(); ++j) {
          const double x = v[i * g.size() + j];
          if (!taken[j] && x >= best_iou) best = static_cast<int64_t>(j), best_iou = x;
        }
        if (best < 0) continue;
        taken[static_cast<size_t>(best)] = true;
        const data::KittiObject& a = *p[i];
        const data::KittiObject& b = *g[static_cast<size_t>(best)];
        const double diff[3] = {a.l - b.l, a.w - b.w, a.h - b.h};
        Sums& s = sums[c];
        ++s.matched;
        for (int k = 0; k < 3; ++k) s.d[k] += diff[k], s.a[k] += std::abs(diff[k]);
        s.centre += std::hypot(a.x - b.x, a.z - b.z);
        // KITTI's location is the bottom centre in the camera frame (y down): the box centre sits h / 2 above it.
        const double dz = (a.h / 2 - a.y) - (b.h / 2 - b.y);
        s.dz += dz, s.abs_dz += std::abs(dz);
        // A footprint good enough for 3-D IoU 0.7 (BEV IoU >= 0.7) that still misses it in 3-D misses
        // by its vertical extent alone: 3-D IoU = BEV IoU when the heights coincide.
        if (best_iou >= 0.7) {
          ++s.footprint_07;
          if (!iou3d.defined()) iou3d = ops::boxes_iou_3d(pb, gb).to(at::kDouble).contiguous();
          if (iou3d.data_ptr<double>()[i * g.size() + static_cast<size_t>(best)] < 0.7) ++s.vertical_miss;
        }
      }
    }
  }
  nlohmann::json out = nlohmann::json::object();
  for (size_t c = 0; c < classes.size(); ++c) {
    const Sums& s = sums[c];
    nlohmann::json j = {{"num_gt", s.num_gt}, {"matched", s.matched}};
    if (s.matched > 0) {
      const double n = static_cast<double>(s.matched);
      const char* names[3] = {"l", "w", "h"};
      for (int k = 0; k < 3; ++k) {
        j[std::string("d") + names[k]] = s.d[k] / n;
        j[std::string("abs_d") + names[k]] = s.a[k] / n;
      }
      j["centre"] = s.centre / n;
      j["dz"] = s.dz / n;
      j["abs_dz"] = s.abs_dz / n;
      j["footprint_07"] = s.footprint_07;
      j["vertical_miss"] = s.vertical_miss;
      if (s.footprint_07 > 0) j["vertical_miss_share"] = static_cast<double>(s.vertical_miss) / s.footprint_07;
    }
    out[classes[c]] = j;
  }
  return out;
}

}  // namespace stal3d::eval
