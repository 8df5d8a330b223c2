#include "stal3d/config/model_config.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <filesystem>

#include "stal3d/config/pv_rcnn_config.h"
#include "stal3d/io/json_reader.h"
#include "stal3d/modules/detectors/detector_factory.h"

namespace stal3d::config {
namespace {

nn::ProposalOptions proposals(io::JsonObject o, const nn::ProposalOptions& d) {
  nn::ProposalOptions p;
  p.pre_max_size = o.get<int64_t>("pre_max_size", d.pre_max_size);
  p.post_max_size = o.get<int64_t>("post_max_size", d.post_max_size);
  p.nms_threshold = o.get<double>("nms_threshold", d.nms_threshold);
  o.finish();
  TORCH_CHECK(p.post_max_size > 0, o.path(), ".post_max_size: must be positive");
  return p;
}

}  // namespace

nn::CodeWeights read_code_weights(io::JsonObject& o, const std::string& key, const nn::CodeWeights& fallback) {
  if (!o.has(key)) return fallback;
  const std::vector<double> v = o.require<std::vector<double>>(key);
  TORCH_CHECK(v.size() == 7, o.where(key), ": expected 7 weights (x, y, z, dx, dy, dz, heading), got ", v.size());
  nn::CodeWeights w{};
  std::copy(v.begin(), v.end(), w.begin());
  return w;
}

ModelConfig parse_model_config(const nlohmann::json& json, const std::string& source) {
  io::JsonObject root(json, source + ":");
  ModelConfig c{root.get<std::string>("name", std::filesystem::path(source).stem().string()),
                root.get<std::string>("detector", "second_iou"),
                nn::SecondIoUOptions(root.require<int64_t>("point_features"), root.require<std::vector<double>>("voxel_size"),
                                     root.require<std::vector<double>>("point_cloud_range"), {}),
                {},
                {},
                {}};
  const std::vector<std::string> known = nn::detector_names();
  if (std::find(known.begin(), known.end(), c.detector) == known.end()) {
    std::string list;
    for (const std::string& n : known) list += (list.empty() ? "" : ", ") + n;
    TORCH_CHECK(false, source, ": detector: unknown detector '", c.detector, "', expected one of: ", list);
  }
  TORCH_CHECK(c.model.voxel_size().size() == 3, source, ": voxel_size needs 3 values");
  TORCH_CHECK(c.model.point_cloud_range().size() == 6, source, ": point_cloud_range needs 6 values");
  if (root.has("voxelization")) {
    io::JsonObject v = root.object("voxelization");
    c.voxelization.max_points_per_voxel = v.get<int64_t>("max_points_per_voxel", 5);
    c.voxelization.max_voxels_train = v.get<int64_t>("max_voxels_train", 16000);
    c.voxelization.max_voxels_test = v.get<int64_t>("max_voxels_test", 40000);
    v.finish();
  }
  if (root.has("backbone_3d")) {
    io::JsonObject b = root.object("backbone_3d");
    c.model.backbone_channels(b.get<std::vector<int64_t>>("channels", c.model.backbone_channels()));
    c.model.backbone_out_channels(b.get<int64_t>("out_channels", c.model.backbone_out_channels()));
    b.finish();
  }
  if (root.has("backbone_2d")) {
    io::JsonObject b = root.object("backbone_2d");
    c.model.bev_layer_nums(b.get<std::vector<int64_t>>("layer_nums", c.model.bev_layer_nums()));
    c.model.bev_layer_strides(b.get<std::vector<int64_t>>("layer_strides", c.model.bev_layer_strides()));
    c.model.bev_num_filters(b.get<std::vector<int64_t>>("num_filters", c.model.bev_num_filters()));
    c.model.bev_upsample_strides(b.get<std::vector<double>>("upsample_strides", c.model.bev_upsample_strides()));
    c.model.bev_num_upsample_filters(
        b.get<std::vector<int64_t>>("num_upsample_filters", c.model.bev_num_upsample_filters()));
    b.finish();
  }
  {
    io::JsonObject h = root.object("dense_head");
    std::vector<nn::AnchorClassConfig> classes;
    for (io::JsonObject k : h.objects("classes")) {
      nn::AnchorClassConfig a;
      a.name = k.require<std::string>("name");
      a.sizes = k.require<std::vector<std::vector<double>>>("sizes");
      for (const auto& s : a.sizes) TORCH_CHECK(s.size() == 3, k.path(), ".sizes: each size is [dx, dy, dz]");
      a.rotations = k.get<std::vector<double>>("rotations", a.rotations);
      a.bottom_heights = k.get<std::vector<double>>("bottom_heights", a.bottom_heights);
      a.matched_threshold = k.require<double>("matched_threshold");
      a.unmatched_threshold = k.require<double>("unmatched_threshold");
      TORCH_CHECK(a.unmatched_threshold <= a.matched_threshold, k.path(),
                  ": unmatched_threshold must not exceed matched_threshold");
      k.finish();
      classes.push_back(a);
    }
    TORCH_CHECK(!classes.empty(), h.path(), ".classes: at least one class");
    c.model.classes(classes);
    if (h.has("loss")) {
      io::JsonObject l = h.object("loss");
      nn::AnchorHeadLossOptions lo;
      nn::DetectionLossWeights& w = c.loss_weights;
      w.cls = l.get<double>("cls_weight", w.cls);
      w.loc = l.get<double>("loc_weight", w.loc);
      w.dir = l.get<double>("dir_weight", w.dir);
      lo.focal_alpha = l.get<double>("focal_alpha", lo.focal_alpha);
      lo.focal_gamma = l.get<double>("focal_gamma", lo.focal_gamma);
      w.code = read_code_weights(l, "code_weights", w.code);
      l.finish();
      c.model.loss(lo);
    }
    h.finish();
  }
  if (root.has("roi_head")) {
    io::JsonObject r = root.object("roi_head");
    c.model.roi_shared_fc(r.get<std::vector<int64_t>>("shared_fc", c.model.roi_shared_fc()));
    c.model.roi_iou_fc(r.get<std::vector<int64_t>>("iou_fc", c.model.roi_iou_fc()));
    c.model.roi_grid_size(r.get<int64_t>("grid_size", c.model.roi_grid_size()));
    c.loss_weights.iou = r.get<double>("iou_loss_weight", c.loss_weights.iou);
    if (r.has("train_proposals")) c.model.train_proposals(proposals(r.object("train_proposals"), c.model.train_proposals()));
    if (r.has("test_proposals")) c.model.test_proposals(proposals(r.object("test_proposals"), c.model.test_proposals()));
    if (r.has("sampler")) {
      io::JsonObject s = r.object("sampler");
      nn::RoiSamplerOptions so;
      so.roi_per_image = s.get<int64_t>("roi_per_image", so.roi_per_image);
      so.fg_ratio = s.get<double>("fg_ratio", so.fg_ratio);
      so.reg_fg_thresh = s.get<double>("reg_fg_thresh", so.reg_fg_thresh);
      so.cls_fg_thresh = s.get<double>("cls_fg_thresh", so.cls_fg_thresh);
      so.cls_bg_thresh_lo = s.get<double>("cls_bg_thresh_lo", so.cls_bg_thresh_lo);
      so.hard_bg_ratio = s.get<double>("hard_bg_ratio", so.hard_bg_ratio);
      s.finish();
      c.model.roi_sampler(so);
    }
    r.finish();
  }
  if (root.has("post_processing")) {
    io::JsonObject p = root.object("post_processing");
    nn::PostProcessingOptions po;
    po.score_type = p.get<std::string>("score_type", po.score_type);
    po.iou_score_weight = p.get<double>("iou_score_weight", po.iou_score_weight);
    po.cls_score_weight = p.get<double>("cls_score_weight", po.cls_score_weight);
    po.score_thresh = p.get<double>("score_thresh", po.score_thresh);
    po.nms_thresh = p.get<double>("nms_thresh", po.nms_thresh);
    po.nms_pre_max_size = p.get<int64_t>("nms_pre_max_size", po.nms_pre_max_size);
    po.nms_post_max_size = p.get<int64_t>("nms_post_max_size", po.nms_post_max_size);
    p.finish();
    try {
      nn::validate(po);
    } catch (const c10::Error& e) {
      TORCH_CHECK(false, p.path(), ": ", e.what_without_backtrace());
    }
    c.model.post_processing(po);
  }
  if (root.has("pv_rcnn")) {
    TORCH_CHECK(c.detector == "pv_rcnn", root.where("pv_rcnn"),
                ": only a \"pv_rcnn\" detector reads this block (detector is '", c.detector, "')");
    parse_pv_rcnn(root.object("pv_rcnn"), c.pv_rcnn, c.loss_weights);
  }
  try {
    nn::validate(c.loss_weights);
  } catch (const c10::Error& e) {
    TORCH_CHECK(false, source, ": ", e.what_without_backtrace());
  }
  root.finish();
  return c;
}

data::VoxelGridOptions voxel_grid(const ModelConfig& model, bool train) {
  return {model.model.voxel_size(), model.model.point_cloud_range(), model.voxelization.max_points_per_voxel,
          train ? model.voxelization.max_voxels_train : model.voxelization.max_voxels_test};
}

ModelConfig load_model_config(const std::string& path) { return parse_model_config(io::load_json_file(path), path); }

}  // namespace stal3d::config
