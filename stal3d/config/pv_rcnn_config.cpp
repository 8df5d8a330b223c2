#include "stal3d/config/pv_rcnn_config.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <string>
#include <vector>

#include "stal3d/config/model_config.h"

namespace stal3d::config {
namespace {

struct SetAbstraction {
  std::vector<std::vector<int64_t>> mlps;
  std::vector<double> radii;
  std::vector<int64_t> nsamples;
};

SetAbstraction set_abstraction(io::JsonObject o, SetAbstraction d) {
  d.mlps = o.get<std::vector<std::vector<int64_t>>>("mlps", d.mlps);
  d.radii = o.get<std::vector<double>>("pool_radius", d.radii);
  d.nsamples = o.get<std::vector<int64_t>>("nsample", d.nsamples);
  o.finish();
  TORCH_CHECK(!d.radii.empty() && d.radii.size() == d.nsamples.size() && d.radii.size() == d.mlps.size(), o.path(),
              ": mlps, pool_radius and nsample need one entry per scale (got ", d.mlps.size(), ", ", d.radii.size(),
              ", ", d.nsamples.size(), ")");
  return d;
}

int64_t voxel_stage(const std::string& name) {
  for (int64_t s = 1; s <= 4; ++s)
    if (name == "x_conv" + std::to_string(s)) return s;
  return 0;
}

}  // namespace

void parse_pv_rcnn(io::JsonObject b, nn::PVRCNNPartsOptions& p, nn::DetectionLossWeights& w) {
  p.num_keypoints = b.integer_in("num_keypoints", p.num_keypoints, 1, 1 << 20);
  p.num_output_features = b.integer_in("num_output_features", p.num_output_features, 1, 1 << 16);
  // The sources: "bev", "raw_points", "x_conv1".."x_conv4"; a voxel stage's set abstraction
  // defaults to OpenPCDet's pv_rcnn.yaml values for that stage.
  const std::vector<nn::PVRCNNVoxelSource> defaults{{1, {0.4, 0.8}, {16, 16}, {{16, 16}, {16, 16}}},
                                                    {2, {0.8, 1.2}, {16, 32}, {{32, 32}, {32, 32}}},
                                                    {3, {1.2, 2.4}, {16, 32}, {{64, 64}, {64, 64}}},
                                                    {4, {2.4, 4.8}, {16, 32}, {{64, 64}, {64, 64}}}};
  if (b.has("features_source")) {
    const std::vector<std::string> sources = b.require<std::vector<std::string>>("features_source");
    TORCH_CHECK(!sources.empty(), b.where("features_source"), ": at least one source");
    p.use_bev = std::find(sources.begin(), sources.end(), "bev") != sources.end();
    p.use_raw_points = std::find(sources.begin(), sources.end(), "raw_points") != sources.end();
    p.voxel_sources.clear();
    for (const std::string& s : sources) {
      const int64_t stage = voxel_stage(s);
      TORCH_CHECK(stage > 0 || s == "bev" || s == "raw_points", b.where("features_source"), ": unknown source '", s,
                  "', expected bev, raw_points or x_conv1..x_conv4");
      if (stage > 0) p.voxel_sources.push_back(defaults[stage - 1]);
    }
  }
  if (b.has("sa_layer")) {
    io::JsonObject layers = b.object("sa_layer");
    for (const std::string& name : layers.keys()) {
      const int64_t stage = voxel_stage(name);
      if (name == "raw_points") {
        const SetAbstraction sa = set_abstraction(layers.object(name), {p.raw_mlps, p.raw_radii, p.raw_nsamples});
        p.raw_mlps = sa.mlps;
        p.raw_radii = sa.radii;
        p.raw_nsamples = sa.nsamples;
        continue;
      }
      TORCH_CHECK(stage > 0, layers.where(name), ": unknown layer, expected raw_points or x_conv1..x_conv4");
      auto it = std::find_if(p.voxel_sources.begin(), p.voxel_sources.end(),
                             [stage](const nn::PVRCNNVoxelSource& v) { return v.stage == stage; });
      // A layer for a stage no source reads is OpenPCDet's habit (its yaml lists all four): read, unused.
      nn::PVRCNNVoxelSource unused = defaults[stage - 1];
      nn::PVRCNNVoxelSource& v = it == p.voxel_sources.end() ? unused : *it;
      const SetAbstraction sa = set_abstraction(layers.object(name), {v.mlps, v.radii, v.nsamples});
      v.mlps = sa.mlps;
      v.radii = sa.radii;
      v.nsamples = sa.nsamples;
    }
    layers.finish();
  }
  if (b.has("point_head")) {
    io::JsonObject h = b.object("point_head");
    p.point_cls_fc = h.get<std::vector<int64_t>>("cls_fc", p.point_cls_fc);
    p.gt_extra_width = h.get<std::vector<double>>("gt_extra_width", p.gt_extra_width);
    h.finish();
    TORCH_CHECK(p.gt_extra_width.size() == 3, h.where("gt_extra_width"), ": expected 3 values (x, y, z)");
  }
  if (b.has("roi_head")) {
    io::JsonObject r = b.object("roi_head");
    nn::PVRCNNHeadOptions& o = p.roi_head;
    o.grid_size(r.integer_in("grid_size", o.grid_size(), 1, 64));
    o.pool_mlps(r.get<std::vector<std::vector<int64_t>>>("mlps", o.pool_mlps()));
    o.pool_radii(r.get<std::vector<double>>("pool_radius", o.pool_radii()));
    o.pool_nsamples(r.get<std::vector<int64_t>>("nsample", o.pool_nsamples()));
    o.shared_fc(r.get<std::vector<int64_t>>("shared_fc", o.shared_fc()));
    o.cls_fc(r.get<std::vector<int64_t>>("cls_fc", o.cls_fc()));
    o.reg_fc(r.get<std::vector<int64_t>>("reg_fc", o.reg_fc()));
    o.dropout(r.number_in("dropout", o.dropout(), 0.0, 1.0));
    p.cls_bg_thresh = r.number_in("cls_bg_thresh", p.cls_bg_thresh, 0.0, 1.0);
    r.finish();
    try {
      nn::validate(o);
    } catch (const c10::Error& e) {
      TORCH_CHECK(false, r.path(), ": ", e.what_without_backtrace());
    }
  }
  if (b.has("loss")) {
    io::JsonObject l = b.object("loss");
    w.point_cls = l.get<double>("point_cls_weight", w.point_cls);
    w.iou = l.get<double>("rcnn_cls_weight", w.iou);
    w.refine_reg = l.get<double>("rcnn_reg_weight", w.refine_reg);
    w.refine_corner = l.get<double>("rcnn_corner_weight", w.refine_corner);
    w.refine_code = read_code_weights(l, "rcnn_code_weights", w.refine_code);
    l.finish();
  }
  b.finish();
}

}  // namespace stal3d::config
