// The model configs in configs/models parse into the detector they describe, and bad configs fail
// with the path of the offending key.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/utils.h>

#include "stal3d/io/json_reader.h"
#include "stal3d/config/model_config.h"
#include "stal3d/modules/detectors/detector_factory.h"
#include "support.h"

namespace stal3d::test {
namespace {

std::string config_path(const std::string& name) { return std::string(STAL3D_SOURCE_DIR) + "/configs/models/" + name; }

TEST(ModelConfig, DaKittiAndLiteConfigsBuildTheirDetectors) {
  const auto da = config::load_model_config(config_path("second_iou_da.json"));
  nn::SecondIoU da_model(da.model);
  EXPECT_EQ(da_model->grid_size(), (std::vector<int64_t>{1504, 1504, 40}));
  EXPECT_EQ(da_model->dense_head->anchors.size(0), 70688);
  EXPECT_EQ(da_model->backbone_2d->output_channels(), 512);
  EXPECT_EQ(da.voxelization.max_voxels_test, 90000);
  const auto kitti = config::load_model_config(config_path("second_iou_kitti.json"));
  nn::SecondIoU kitti_model(kitti.model);
  EXPECT_EQ(kitti_model->dense_head->anchors.size(0), 200 * 176 * 6);
  EXPECT_EQ(kitti.model.classes()[2].name, "Cyclist");
  const auto lite = config::load_model_config(config_path("second_iou_lite.json"));
  nn::SecondIoU lite_model(lite.model);
  EXPECT_EQ(lite_model->backbone_3d->output_shape(), (std::vector<int64_t>{1, 32, 32}));
  EXPECT_EQ(lite_model->roi_head->options.sampler().roi_per_image, 32);
  // The lite model runs a forward pass on a tiny frame.
  nn::Batch b;
  b.voxels = at::rand({50, 5, 3}) * 10;
  b.num_points = at::full({50}, 5, at::kInt);
  const at::Tensor lin = at::randperm(25 * 256 * 256, at::kLong).narrow(0, 0, 50);
  b.coords = at::stack({at::zeros_like(lin), lin.div(256 * 256, "floor"), lin.div(256, "floor") % 256, lin % 256}, 1)
                 .to(at::kInt);
  lite_model->eval();
  torch::NoGradGuard no_grad;
  const auto out = lite_model->forward(b);
  EXPECT_EQ(out.predictions.size(), 1u);
  EXPECT_EQ(out.spatial_features_2d.sizes(), (at::IntArrayRef{1, 128, 32, 32}));
}

// The variant pilot's finer-height model (scripts/variant_pilot.sh) must differ from the benchmark
// model in the voxel height alone, or its pilot would compare more than one change.
TEST(ModelConfig, TheFinerHeightBenchModelDiffersInTheVoxelHeightAlone) {
  auto bench = io::load_json_file(config_path("second_iou_bench.json"));
  auto z01 = io::load_json_file(config_path("second_iou_bench_z01.json"));
  EXPECT_EQ(bench["voxel_size"], nlohmann::json::parse("[0.1, 0.1, 0.2]"));
  EXPECT_EQ(z01["voxel_size"], nlohmann::json::parse("[0.1, 0.1, 0.1]"));
  for (const char* key : {"name", "_comment", "voxel_size"}) {
    bench.erase(key);
    z01.erase(key);
  }
  EXPECT_EQ(bench, z01);

  nn::SecondIoU coarse(config::load_model_config(config_path("second_iou_bench.json")).model);
  nn::SecondIoU fine(config::load_model_config(config_path("second_iou_bench_z01.json")).model);
  // 4.8 m of height: 24 cells against 48. The sparse shape has one more; the strided convs take
  // 25 -> 13 -> 7 -> 3 -> 1 and 49 -> 25 -> 13 -> 6 -> 2 (conv4 pads no height, conv_out k 3 s 2).
  EXPECT_EQ(coarse->grid_size(), (std::vector<int64_t>{512, 512, 24}));
  EXPECT_EQ(fine->grid_size(), (std::vector<int64_t>{512, 512, 48}));
  EXPECT_EQ(coarse->backbone_3d->output_shape(), (std::vector<int64_t>{1, 64, 64}));
  EXPECT_EQ(fine->backbone_3d->output_shape(), (std::vector<int64_t>{2, 64, 64}));
  // Height compression stacks the remaining cells into channels: 32 x 1 against 32 x 2.
  EXPECT_EQ(coarse->map_to_bev->output_channels(), 32);
  EXPECT_EQ(fine->map_to_bev->output_channels(), 64);
  EXPECT_EQ(fine->dense_head->anchors.size(0), coarse->dense_head->anchors.size(0));
}

nlohmann::json minimal() {
  return nlohmann::json::parse(R"({
    "point_features": 3, "voxel_size": [0.2, 0.2, 0.2], "point_cloud_range": [0, -25.6, -2, 51.2, 25.6, 2.8],
    "dense_head": {"classes": [{"name": "Car", "sizes": [[4, 2, 1.5]], "matched_threshold": 0.6,
                                "unmatched_threshold": 0.45}]}
  })");
}

TEST(ModelConfig, ErrorsNameTheKeyAndWhatWasExpected) {
  EXPECT_NO_THROW(config::parse_model_config(minimal(), "m.json"));
  auto j = minimal();
  j["dense_head"]["clases"] = nlohmann::json::array();
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"), "m.json: dense_head.clases: unknown key");
  j = minimal();
  j["point_features"] = "3";
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"),
                            "m.json: point_features: expected an integer, got string");
  j = minimal();
  j["dense_head"]["classes"][0]["sizes"] = nlohmann::json::parse("[[4, 2]]");
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"), "dense_head.classes[0].sizes: each size is");
  j = minimal();
  j["dense_head"]["classes"][0]["sizes"] = nlohmann::json::parse("[[4, \"x\", 1]]");
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"), "dense_head.classes[0].sizes[0][1]: expected a number");
  j = minimal();
  j.erase("voxel_size");
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"), "m.json: voxel_size: missing required key");
  j = minimal();
  j["post_processing"] = nlohmann::json::parse(R"({"score_type": "best"})");
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"), "m.json: post_processing: post_processing.score_type");
  j = minimal();
  j["_comment"] = "comments are allowed";
  EXPECT_NO_THROW(config::parse_model_config(j, "m.json"));
  STAL3D_EXPECT_THROWS_WITH(config::load_model_config("/nonexistent/model.json"), "cannot open config file");
}

TEST(ModelConfig, TheDetectorNameAndTheLossWeightsAreRead) {
  auto j = minimal();
  const config::ModelConfig d = config::parse_model_config(j, "m.json");
  EXPECT_EQ(d.detector, "second_iou") << "the default detector";
  EXPECT_EQ(d.loss_weights.loc, 2.0);
  j["detector"] = "second_iou";
  j["dense_head"]["loss"] = nlohmann::json::parse(R"({"cls_weight": 0.5, "dir_weight": 0.1, "code_weights": [1, 1, 1, 2, 2, 2, 1]})");
  j["roi_head"] = nlohmann::json::parse(R"({"iou_loss_weight": 3.0})");
  const config::ModelConfig c = config::parse_model_config(j, "m.json");
  EXPECT_EQ(c.loss_weights.cls, 0.5);
  EXPECT_EQ(c.loss_weights.dir, 0.1);
  EXPECT_EQ(c.loss_weights.iou, 3.0);
  EXPECT_EQ(c.loss_weights.code, (nn::CodeWeights{1, 1, 1, 2, 2, 2, 1}));
  j["detector"] = "pv_rcnn_typo";
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"),
                            "m.json: detector: unknown detector 'pv_rcnn_typo', expected one of: second_iou, pv_rcnn");
  j["detector"] = "second_iou";
  j["dense_head"]["loss"]["loc_weight"] = -1.0;
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(j, "m.json"), "m.json: loss weights: loc_weight must be");
}

TEST(ModelConfig, PvRcnnConfigsReadTheirBlockAndBuildTheDetector) {
  const auto da = config::load_model_config(config_path("pv_rcnn_da.json"));
  EXPECT_EQ(da.detector, "pv_rcnn");
  EXPECT_EQ(da.pv_rcnn.num_keypoints, 4096);
  ASSERT_EQ(da.pv_rcnn.voxel_sources.size(), 2u);
  EXPECT_EQ(da.pv_rcnn.voxel_sources[1].stage, 4);
  EXPECT_EQ(da.pv_rcnn.voxel_sources[1].radii, (std::vector<double>{2.4, 4.8}));
  EXPECT_EQ(da.pv_rcnn.roi_head.grid_size(), 6);
  EXPECT_EQ(da.model.post_processing().nms_thresh, 0.1);
  const nn::Detector da_model = nn::make_detector(da.detector, da.model, da.pv_rcnn);
  const auto* pv = dynamic_cast<const nn::PVRCNNImpl*>(da_model.get());
  ASSERT_NE(pv, nullptr);
  EXPECT_EQ(pv->pfe->fused_input_channels(), 544);
  const auto lite = config::load_model_config(config_path("pv_rcnn_lite.json"));
  const nn::Detector lite_model = nn::make_detector(lite.detector, lite.model, lite.pv_rcnn);
  EXPECT_EQ(lite_model->class_names(), (std::vector<std::string>{"Car", "Pedestrian", "Cyclist"}));

  auto j = minimal();
  j["detector"] = "pv_rcnn";
  j["pv_rcnn"] = nlohmann::json::parse(R"({"num_keypoints": 256, "features_source": ["x_conv2", "raw_points"],
      "sa_layer": {"x_conv2": {"nsample": [8, 8]}, "x_conv4": {"nsample": [4, 4]}},
      "loss": {"point_cls_weight": 0.5, "rcnn_cls_weight": 2.0, "rcnn_code_weights": [1, 1, 1, 0, 0, 0, 1]}})");
  const config::ModelConfig c = config::parse_model_config(j, "m.json");
  EXPECT_FALSE(c.pv_rcnn.use_bev);
  ASSERT_EQ(c.pv_rcnn.voxel_sources.size(), 1u);
  EXPECT_EQ(c.pv_rcnn.voxel_sources[0].stage, 2);
  EXPECT_EQ(c.pv_rcnn.voxel_sources[0].nsamples, (std::vector<int64_t>{8, 8}));
  EXPECT_EQ(c.pv_rcnn.voxel_sources[0].radii, (std::vector<double>{0.8, 1.2})) << "pv_rcnn.yaml's x_conv2 default";
  EXPECT_EQ(c.loss_weights.point_cls, 0.5);
  EXPECT_EQ(c.loss_weights.iou, 2.0) << "rcnn_cls_weight weighs the refinement confidence";
  EXPECT_EQ(c.loss_weights.refine_code, (nn::CodeWeights{1, 1, 1, 0, 0, 0, 1}));

  auto bad = j;
  bad["pv_rcnn"]["features_source"] = nlohmann::json::parse(R"(["bev", "x_conv9"])");
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(bad, "m.json"),
                            "m.json: pv_rcnn.features_source: unknown source 'x_conv9'");
  bad = j;
  bad["pv_rcnn"]["sa_layer"]["x_conv2"]["pool_radius"] = nlohmann::json::parse("[0.5]");
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(bad, "m.json"),
                            "pv_rcnn.sa_layer.x_conv2: mlps, pool_radius and nsample need one entry per scale");
  bad = j;
  bad["pv_rcnn"]["roi_head"] = nlohmann::json::parse(R"({"gird_size": 6})");
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(bad, "m.json"), "pv_rcnn.roi_head.gird_size: unknown key");
  bad = j;
  bad["detector"] = "second_iou";
  STAL3D_EXPECT_THROWS_WITH(config::parse_model_config(bad, "m.json"),
                            "m.json: pv_rcnn: only a \"pv_rcnn\" detector reads this block");
}

}  // namespace
}  // namespace stal3d::test
