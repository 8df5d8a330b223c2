// Reading and writing around the evaluator: result folders, the printed table and JSON, the export
// of LiDAR predictions to KITTI lines, and the closed-gap figure.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "eval_test_utils.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/eval/box_errors.h"
#include "stal3d/eval/closed_gap.h"
#include "stal3d/eval/eval_io.h"
#include "stal3d/eval/eval_table.h"
#include "stal3d/eval/kitti_eval.h"
#include "stal3d/eval/overlaps.h"
#include "stal3d/eval/prediction_export.h"
#include "support.h"

namespace stal3d::test {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("stal3d_test_eval_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

TEST(EvalIo, LoadsFoldersAndRejectsBadInput) {
  const fs::path root = fresh_dir("io");
  fs::create_directories(root / "training" / "label_2");
  fs::create_directories(root / "ImageSets");
  fs::create_directories(root / "pred");
  write(root / "ImageSets" / "val.txt", "000001\n\n000002\n");
  write(root / "training" / "label_2" / "000001.txt",
        "Car 0.00 0 1.85 387.63 181.54 423.81 203.12 1.67 1.87 3.69 -16.53 2.39 58.49 1.57\n");
  write(root / "training" / "label_2" / "000002.txt", "");
  write(root / "pred" / "000001.txt",
        "Car -1 -1 1.85 387.63 181.54 423.81 203.12 1.67 1.87 3.69 -16.53 2.39 58.49 1.57 0.9\n");
  write(root / "pred" / "notes.md", "not a result file");

  const auto ids = eval::split_frame_ids(root.string(), "val");
  EXPECT_EQ(ids, (std::vector<std::string>{"000001", "000002"}));
  EXPECT_EQ(eval::resolve_label_dir(root.string()), (root / "training" / "label_2").string());
  const auto gt = eval::load_ground_truth(eval::resolve_label_dir(root.string()), ids);
  ASSERT_EQ(gt.size(), 2u);
  EXPECT_EQ(gt[0].objects.size(), 1u);
  EXPECT_TRUE(gt[1].objects.empty());
  const auto pred = eval::load_predictions((root / "pred").string());
  ASSERT_EQ(pred.size(), 1u);
  EXPECT_DOUBLE_EQ(pred.at("000001")[0].score, 0.9);

  STAL3D_EXPECT_THROWS_WITH(eval::split_frame_ids(root.string(), "test"), "ImageSets/test.txt");
  STAL3D_EXPECT_THROWS_WITH(
      eval::load_ground_truth(root.string() + "/training/label_2", {"000003"}),
      "ground truth of frame '000003' not found");
  write(root / "pred" / "000002.txt",
        "Car -1 -1 1.85 387.63 181.54 423.81 203.12 1.67 1.87 3.69 -16.53 2.39 58.49 1.57\n");
  STAL3D_EXPECT_THROWS_WITH(eval::load_predictions((root / "pred").string()), "has no score");
  fs::remove(root / "pred" / "000002.txt");
  write(root / "pred" / "000009.txt", "");
  STAL3D_EXPECT_THROWS_WITH(
      eval::evaluate_kitti(gt, eval::load_predictions((root / "pred").string())), "frame '000009'");
}

TEST(EvalTable, PrintsOpenPcdetRowsAndJsonHoldsEveryNumber) {
  const auto gt = three_class_frames(80);
  auto pred = perfect_predictions(gt);
  for (auto& [id, d] : pred) d.erase(d.begin() + 1);  // no pedestrians detected
  const auto r = eval::evaluate_kitti(gt, pred);
  const std::string table = eval::format_eval_table(r);
  EXPECT_NE(
      table.find("Car AP_R40@0.70, 0.70, 0.70:\nbbox AP:100.0000, 100.0000, 100.0000\n"
                 "bev  AP:100.0000, 100.0000, 100.0000\n3d   AP:100.0000, 100.0000, 100.0000\n"
                 "aos  AP:100.00, 100.00, 100.00\n"),
      std::string::npos)
      << table;
  EXPECT_NE(table.find("Car AP@0.70, 0.50, 0.50:"), std::string::npos);
  EXPECT_NE(table.find("Pedestrian AP_R40@0.50, 0.25, 0.25:\nbbox AP:0.0000, 0.0000, 0.0000"),
            std::string::npos);
  EXPECT_NE(table.find("Mean (Car, Pedestrian, Cyclist) AP_R40@strict:\nbbox AP:66.6667"),
            std::string::npos)
      << table;

  const fs::path dir = fresh_dir("json");
  const std::string path = (dir / "eval.json").string();
  eval::write_eval_json(path, r);
  std::ifstream in(path);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["num_frames"], 80);
  EXPECT_DOUBLE_EQ(j["results"]["Car"]["strict"]["AP_R40"]["3d"]["moderate"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(j["results"]["Pedestrian"]["loose"]["AP_R11"]["bev"]["hard"].get<double>(), 0.0);
  EXPECT_EQ(j["results"]["Cyclist"]["strict"]["num_gt"]["easy"], 80);
  EXPECT_EQ(j["results"]["Car"]["strict"]["precision"]["aos"]["easy"].size(), 41u);
  EXPECT_NEAR(j["mean"]["strict"]["AP_R40"]["bbox"]["easy"].get<double>(), 200.0 / 3, 1e-9);
  EXPECT_DOUBLE_EQ(j["flat"]["Car_3d/moderate_R40"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(j["flat"]["Pedestrian_bev/easy_R11_loose"].get<double>(), 0.0);
}

TEST(PredictionExport, LidarBoxesBecomeTheKittiLinesTheyCameFrom) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  // Real labels -> LiDAR boxes with KITTI's SHIFT_COOR (+1.6 m z) -> export: the camera box comes
  // back, the 2-D box encloses the projected centre and lies inside the image.
  const std::string root = real_data("kitti_object/training/");
  const data::ImageSize image{1242, 375};
  for (const char* frame : {"000000", "000001", "000002"}) {
    const auto calib = data::load_kitti_calib(root + "calib/" + frame + ".txt");
    std::vector<data::KittiObject> labels;
    std::vector<eval::LidarPrediction> preds;
    for (const auto& o : data::load_kitti_objects(root + "label_2/" + frame + ".txt")) {
      if (o.type == "DontCare") continue;
      auto box = data::camera_box_to_lidar(o.camera_box(), calib);
      box[2] += 1.6;
      preds.push_back({box, 0.5, o.type});
      labels.push_back(o);
    }
    eval::ExportOptions opt;
    opt.shift_coor = {0, 0, 1.6};
    const auto out = eval::predictions_to_kitti(preds, calib, image, opt);
    ASSERT_EQ(out.size(), labels.size());
    for (size_t i = 0; i < out.size(); ++i) {
      const auto& o = out[i];
      const auto& l = labels[i];
      EXPECT_EQ(o.type, l.type);
      EXPECT_NEAR(o.x, l.x, 1e-4);
      EXPECT_NEAR(o.y, l.y, 1e-4);
      EXPECT_NEAR(o.z, l.z, 1e-4);
      EXPECT_NEAR(o.l, l.l, 1e-9);
      EXPECT_NEAR(o.h, l.h, 1e-9);
      EXPECT_NEAR(o.w, l.w, 1e-9);
      EXPECT_NEAR(std::remainder(o.ry - l.ry, 2 * M_PI), 0.0, 1e-9);
      // alpha = ry minus the viewing ray angle; the label's alpha uses the camera's ray, ours the
      // LiDAR's (0.27 m apart): within 0.05 rad at these ranges.
      EXPECT_NEAR(std::remainder(o.alpha - l.alpha, 2 * M_PI), 0.0, 0.05) << frame << " " << l.type;
      EXPECT_DOUBLE_EQ(o.score, 0.5);
      double depth = 0;
      const auto uv = calib.rect_to_image({l.x, l.y - l.h / 2, l.z}, &depth);
      EXPECT_GE(o.bbox[0], 0.0);
      EXPECT_LE(o.bbox[2], image.width - 1.0);
      EXPECT_GE(o.bbox[1], 0.0);
      EXPECT_LE(o.bbox[3], image.height - 1.0);
      EXPECT_LT(o.bbox[0], uv.x());
      EXPECT_GT(o.bbox[2], uv.x());
      EXPECT_LT(o.bbox[1], uv.y());
      EXPECT_GT(o.bbox[3], uv.y());
      // The projected box is close to the annotated one (annotators draw tight boxes).
      EXPECT_GT(eval::image_box_overlap(o.bbox, l.bbox), 0.6) << frame << " " << l.type;
    }
    // A written result file reads back as the predictions of its frame.
    const fs::path dir = fresh_dir(std::string("export_") + frame);
    eval::write_kitti_result_file((dir / (std::string(frame) + ".txt")).string(), out);
    const auto read = eval::load_predictions(dir.string()).at(frame);
    ASSERT_EQ(read.size(), out.size());
    for (size_t i = 0; i < out.size(); ++i) {
      EXPECT_EQ(read[i].type, out[i].type);
      EXPECT_NEAR(read[i].z, out[i].z, 1e-4);
      EXPECT_NEAR(read[i].alpha, out[i].alpha, 1e-4);
      EXPECT_NEAR(read[i].score, 0.5, 1e-4);
    }
    // The line round-trips through the label parser.
    const auto back = data::parse_kitti_object(eval::format_kitti_result_line(out[0]), "line", 1);
    EXPECT_TRUE(back.has_score);
    EXPECT_NEAR(back.x, out[0].x, 1e-4);
    EXPECT_NEAR(back.bbox[2], out[0].bbox[2], 1e-4);
  }
}

TEST(PredictionExport, FovFilterKeepsCentresInsideTheImagePlusMargin) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  const auto calib = data::load_kitti_calib(real_data("kitti_object/training/calib/000001.txt"));
  const data::ImageSize image{1242, 375};
  // Find LiDAR points whose projection lies 4 px and 6 px right of the image at 20 m depth.
  auto lidar_at_pixel = [&](double u, double v, double depth) {
    const Eigen::Matrix3d K = calib.P2.leftCols<3>();
    const Eigen::Vector3d rect = K.inverse() * (Eigen::Vector3d(u, v, 1) * depth - calib.P2.col(3));
    return calib.rect_to_lidar(rect);
  };
  std::vector<eval::LidarPrediction> preds;
  const double us[] = {image.width + 4.0, image.width + 6.0, -4.0, -6.0, 600.0};
  for (double u : us) {
    const auto p = lidar_at_pixel(u, 180.0, 20.0);
    preds.push_back({{p.x(), p.y(), p.z(), 4, 1.6, 1.5, 0}, 0.5, "Car"});
  }
  // Behind the camera.
  preds.push_back({{-20, 0, -1, 4, 1.6, 1.5, 0}, 0.5, "Car"});
  EXPECT_TRUE(
      data::in_camera_view({preds[0].box[0], preds[0].box[1], preds[0].box[2]}, calib, image, 5));
  eval::ExportOptions opt;
  EXPECT_EQ(eval::predictions_to_kitti(preds, calib, image, opt).size(), 6u);
  opt.fov_filter = true;
  const auto kept = eval::predictions_to_kitti(preds, calib, image, opt);
  ASSERT_EQ(kept.size(), 3u);  // +4 px, -4 px and the centre one
  // A box running off the right edge is clipped to width - 1.
  EXPECT_DOUBLE_EQ(kept[0].bbox[2], image.width - 1.0);
  EXPECT_DOUBLE_EQ(kept[1].bbox[0], 0.0);
}

TEST(ClosedGap, IsTheShareOfTheSourceToOracleGap) {
  // ST3D-style numbers: source only 30, oracle 80, model 70 -> 80 % of the gap closed.
  EXPECT_NEAR(eval::closed_gap(70.0, 30.0, 80.0), 80.0, 1e-12);
  EXPECT_NEAR(eval::closed_gap(30.0, 30.0, 80.0), 0.0, 1e-12);
  EXPECT_NEAR(eval::closed_gap(80.0, 30.0, 80.0), 100.0, 1e-12);
  EXPECT_NEAR(eval::closed_gap(20.0, 30.0, 80.0), -20.0, 1e-12);
  STAL3D_EXPECT_THROWS_WITH(eval::closed_gap(50.0, 40.0, 40.0), "no gap to close");
  STAL3D_EXPECT_THROWS_WITH(eval::closed_gap(NAN, 40.0, 60.0), "must be finite");
}

data::KittiObject camera_object(const std::string& type, double x, double z, double l, double w, double h,
                                 double ry, double score) {
  data::KittiObject o;
  o.type = type;
  o.x = x, o.y = 1.6, o.z = z;
  o.l = l, o.w = w, o.h = h;
  o.ry = ry;
  o.score = score;
  return o;
}

TEST(MatchedBoxErrors, GreedyByScoreOnBevIouWithHandComputedErrors) {
  data::FrameAnnotations f;
  f.frame_id = "000001";
  f.objects = {camera_object("Car", 0, 10, 4.0, 1.6, 1.5, 0, 1), camera_object("Car", 8, 30, 3.8, 1.6, 1.5, 0.5, 1),
               camera_object("Pedestrian", 2, 6, 0.8, 0.6, 1.7, 0, 1)};
  eval::Predictions p;
  // The best-scoring detection overlaps the first car (BEV IoU 6.4 / 7.92 = 0.81): it is the match.
  // A lower-scoring duplicate finds that car taken; one far detection matches nothing; the second car
  // is rotated by 90 degrees in its detection (BEV IoU 1.6 * 1.6 / (2 * 6.08 - 2.56) < 0.5): no match.
  p["000001"] = {camera_object("Car", 0.2, 10, 4.4, 1.8, 1.6, 0, 0.9), camera_object("Car", 0, 10.1, 4.0, 1.6, 1.5, 0, 0.5),
                 camera_object("Car", -20, 40, 4.0, 1.6, 1.5, 0, 0.8),
                 camera_object("Car", 8, 30, 3.8, 1.6, 1.5, 0.5 + M_PI / 2, 0.7)};
  const nlohmann::json e = eval::matched_box_errors({f}, p, {"Car", "Pedestrian"});
  EXPECT_EQ(e["Car"]["num_gt"], 2);
  EXPECT_EQ(e["Car"]["matched"], 1);
  EXPECT_NEAR(e["Car"]["dl"].get<double>(), 0.4, 1e-9);
  EXPECT_NEAR(e["Car"]["dw"].get<double>(), 0.2, 1e-9);
  EXPECT_NEAR(e["Car"]["dh"].get<double>(), 0.1, 1e-9);
  EXPECT_NEAR(e["Car"]["abs_dl"].get<double>(), 0.4, 1e-9);
  EXPECT_NEAR(e["Car"]["centre"].get<double>(), 0.2, 1e-9);
  EXPECT_NEAR(e["Car"]["dz"].get<double>(), 0.05, 1e-9) << "on the same ground, 0.1 m taller: centre 0.05 m higher";
  EXPECT_EQ(e["Pedestrian"]["num_gt"], 1);
  EXPECT_EQ(e["Pedestrian"]["matched"], 0);
  EXPECT_FALSE(e["Pedestrian"].contains("dl"));
  // With a looser match the duplicate stays unmatched (its car is taken) but the rotated one counts.
  const nlohmann::json loose = eval::matched_box_errors({f}, p, {"Car"}, 0.2);
  EXPECT_EQ(loose["Car"]["matched"], 2);
  EXPECT_NEAR(loose["Car"]["dl"].get<double>(), 0.2, 1e-9) << "mean of 0.4 and 0";
  STAL3D_EXPECT_THROWS_WITH(eval::matched_box_errors({f}, p, {"Car"}, 0.0), "min_bev_iou must be in (0, 1]");
}

TEST(MatchedBoxErrors, CentreHeightIsUpPositiveInTheCameraFrame) {
  data::FrameAnnotations f;
  f.frame_id = "000002";
  f.objects = {camera_object("Car", 0, 10, 4.0, 1.6, 1.5, 0, 1), camera_object("Car", 6, 20, 4.0, 1.6, 1.5, 0, 1)};
  eval::Predictions p;
  // Camera y points down: a bottom at y 1.3 instead of 1.6 lifts the first box by 0.3 m; the second
  // sits 0.3 m low. Their signed errors cancel, their sizes are exact.
  p["000002"] = {camera_object("Car", 0, 10, 4.0, 1.6, 1.5, 0, 0.9), camera_object("Car", 6, 20, 4.0, 1.6, 1.5, 0, 0.8)};
  p["000002"][0].y = 1.3;
  p["000002"][1].y = 1.9;
  const nlohmann::json e = eval::matched_box_errors({f}, p, {"Car"});
  ASSERT_EQ(e["Car"]["matched"], 2) << "the footprints are exact: the height does not take part in the match";
  EXPECT_NEAR(e["Car"]["dz"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(e["Car"]["abs_dz"].get<double>(), 0.3, 1e-9);
  EXPECT_NEAR(e["Car"]["dh"].get<double>(), 0.0, 1e-9);
  // Exact footprints (BEV IoU 1), 0.3 m off a 1.5 m box: 3-D IoU 1.2 / 1.8 = 0.67, both miss 0.7.
  EXPECT_EQ(e["Car"]["footprint_07"], 2);
  EXPECT_EQ(e["Car"]["vertical_miss"], 2);
  // 0.1 m off: 1.4 / 1.6 = 0.875, a hit.
  p["000002"][0].y = 1.5;
  const nlohmann::json one_miss = eval::matched_box_errors({f}, p, {"Car"});
  EXPECT_EQ(one_miss["Car"]["vertical_miss"], 1);
  EXPECT_NEAR(one_miss["Car"]["vertical_miss_share"].get<double>(), 0.5, 1e-12);
  p["000002"][0].y = 1.3;
  p["000002"].pop_back();
  EXPECT_NEAR(eval::matched_box_errors({f}, p, {"Car"})["Car"]["dz"].get<double>(), 0.3, 1e-9) << "lifted: positive";
}

}  // namespace
}  // namespace stal3d::test
