#include "stal3d/trainers/pseudo_label/round_file.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <regex>

#include "stal3d/common/atomic_file.h"
#include "stal3d/io/json_reader.h"

namespace stal3d::trainers {
namespace {

constexpr const char* kFormat = "stal3d.pseudo_labels";
constexpr int64_t kVersion = 1;

nlohmann::json frame_to_json(const std::string& id, const PseudoBoxes& p) {
  p.check("write_round_file: frame " + id);
  nlohmann::json boxes = nlohmann::json::array();
  if (!p.empty()) {
    const at::Tensor b = p.boxes.contiguous(), c = p.classes.contiguous(), s = p.scores.contiguous();
    const at::Tensor cs = p.cls_scores.contiguous(), is = p.iou_scores.contiguous(), n = p.counters.contiguous();
    for (int64_t i = 0; i < p.size(); ++i) {
      std::vector<double> box(7);
      for (int k = 0; k < 7; ++k) box[k] = b.data_ptr<float>()[i * 7 + k];
      const double values[] = {s.data_ptr<float>()[i], cs.data_ptr<float>()[i], is.data_ptr<float>()[i]};
      bool finite = true;
      for (double v : box) finite = finite && std::isfinite(v);
      for (double v : values) finite = finite && std::isfinite(v);
      TORCH_CHECK(finite, "write_round_file: frame ", id, " box ", i, " has a non-finite value");
      boxes.push_back({{"box", box},
                       {"class", c.data_ptr<int64_t>()[i]},
                       {"score", values[0]},
                       {"cls_score", values[1]},
                       {"iou_score", values[2]},
                       {"counter", n.data_ptr<int64_t>()[i]}});
    }
  }
  return {{"num_positive", p.num_positive()}, {"num_ignored", p.num_ignored()}, {"boxes", std::move(boxes)}};
}

PseudoBoxes frame_from_json(io::JsonObject& frame, const std::string& where) {
  std::vector<io::JsonObject> rows = frame.objects("boxes");
  const int64_t m = static_cast<int64_t>(rows.size());
  PseudoBoxes p = PseudoBoxes::make_empty();
  p.boxes = at::zeros({m, 7}, at::kFloat);
  p.classes = at::zeros({m}, at::kLong);
  p.scores = at::zeros({m}, at::kFloat);
  p.cls_scores = at::zeros({m}, at::kFloat);
  p.iou_scores = at::zeros({m}, at::kFloat);
  p.counters = at::zeros({m}, at::kLong);
  int64_t positive = 0, ignored = 0;
  for (int64_t i = 0; i < m; ++i) {
    io::JsonObject& r = rows[static_cast<size_t>(i)];
    const std::vector<double> box = r.require<std::vector<double>>("box");
    TORCH_CHECK(box.size() == 7, r.path(), ".box: expected 7 numbers (x, y, z, dx, dy, dz, heading), got ",
                box.size());
    for (int k = 0; k < 7; ++k) p.boxes.data_ptr<float>()[i * 7 + k] = static_cast<float>(box[k]);
    const int64_t cls = r.require<int64_t>("class");
    TORCH_CHECK(cls != 0, r.path(), ".class: expected a non-zero class id (negative = ignored), got 0");
    (cls > 0 ? positive : ignored) += 1;
    p.classes.data_ptr<int64_t>()[i] = cls;
    p.scores.data_ptr<float>()[i] = static_cast<float>(r.require<double>("score"));
    p.cls_scores.data_ptr<float>()[i] = static_cast<float>(r.require<double>("cls_score"));
    p.iou_scores.data_ptr<float>()[i] = static_cast<float>(r.require<double>("iou_score"));
    const int64_t counter = r.require<int64_t>("counter");
    TORCH_CHECK(counter >= 0, r.path(), ".counter: expected a count >= 0, got ", counter);
    p.counters.data_ptr<int64_t>()[i] = counter;
    r.finish();
  }
  const int64_t num_positive = frame.require<int64_t>("num_positive");
  const int64_t num_ignored = frame.require<int64_t>("num_ignored");
  TORCH_CHECK(num_positive == positive && num_ignored == ignored, where, ": num_positive ", num_positive,
              " and num_ignored ", num_ignored, " disagree with the boxes (", positive, " positive, ", ignored,
              " ignored)");
  frame.finish();
  return p;
}

}  // namespace

std::string round_file_path(const std::string& dir, int64_t round) {
  return (std::filesystem::path(dir) / ("round_" + std::to_string(round) + ".json")).string();
}

std::string round_to_text(int64_t round, const PseudoLabelMap& labels, const PseudoLabelThresholds* thresholds) {
  TORCH_CHECK(round >= 0, "round_to_text: round must be >= 0, got ", round);
  nlohmann::json frames = nlohmann::json::object();
  int64_t boxes = 0, positive = 0, ignored = 0;
  for (const auto& [id, p] : labels) {
    frames[id] = frame_to_json(id, p);
    boxes += p.size();
    positive += p.num_positive();
    ignored += p.num_ignored();
  }
  nlohmann::json root = {
      {"format", kFormat},
      {"version", kVersion},
      {"round", round},
      {"totals",
       {{"frames", static_cast<int64_t>(labels.size())}, {"boxes", boxes}, {"positive", positive}, {"ignored", ignored}}},
      {"frames", std::move(frames)}};
  if (thresholds) {
    validate(*thresholds);
    root["thresholds"] = {{"pos", thresholds->pos}, {"neg", thresholds->neg}};
  }
  return root.dump(1) + "\n";
}

void write_round_file(const std::string& path, int64_t round, const PseudoLabelMap& labels,
                      const PseudoLabelThresholds* thresholds) {
  write_file_atomic(path, round_to_text(round, labels, thresholds));
}

RoundFile read_round_file(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open pseudo-label file '", path, "'");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return round_from_text(text, path);
}

RoundFile round_from_text(const std::string& text, const std::string& path) {
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    TORCH_CHECK(false, path, ": invalid JSON at byte ", e.byte, ": ", e.what());
  }
  io::JsonObject root(json, path + ":");
  const std::string format = root.require<std::string>("format");
  TORCH_CHECK(format == kFormat, path, ": format: expected \"", kFormat, "\", got \"", format, "\"");
  const int64_t version = root.require<int64_t>("version");
  TORCH_CHECK(version == kVersion, path, ": version: expected ", kVersion, ", got ", version);
  RoundFile out;
  out.round = root.require<int64_t>("round");
  TORCH_CHECK(out.round >= 0, path, ": round: expected a round >= 0, got ", out.round);
  io::JsonObject totals = root.object("totals");
  const int64_t frames_total = totals.require<int64_t>("frames");
  const int64_t boxes_total = totals.require<int64_t>("boxes");
  const int64_t positive_total = totals.require<int64_t>("positive");
  const int64_t ignored_total = totals.require<int64_t>("ignored");
  totals.finish();
  if (root.has("thresholds")) {
    io::JsonObject t = root.object("thresholds");
    PseudoLabelThresholds th;
    th.pos = t.require<std::vector<double>>("pos");
    th.neg = t.require<std::vector<double>>("neg");
    t.finish();
    try {
      validate(th);
    } catch (const c10::Error& e) {
      TORCH_CHECK(false, t.path(), ": ", e.what_without_backtrace());
    }
    out.thresholds = th;
  }
  io::JsonObject frames = root.object("frames");  // checks it is an object, marks it read
  root.finish();
  int64_t boxes = 0, positive = 0, ignored = 0;
  for (const auto& item : json.at("frames").items()) {
    const std::string where = path + ": frames." + item.key();
    io::JsonObject frame(item.value(), where);
    PseudoBoxes p = frame_from_json(frame, where);
    boxes += p.size();
    positive += p.num_positive();
    ignored += p.num_ignored();
    out.labels.emplace(item.key(), std::move(p));
  }
  (void)frames;
  TORCH_CHECK(frames_total == static_cast<int64_t>(out.labels.size()) && boxes_total == boxes &&
                  positive_total == positive && ignored_total == ignored,
              path, ": totals (", frames_total, " frames, ", boxes_total, " boxes, ", positive_total, " positive, ",
              ignored_total, " ignored) disagree with the frames (", out.labels.size(), ", ", boxes, ", ", positive,
              ", ", ignored, ")");
  return out;
}

std::optional<int64_t> latest_round(const std::string& dir) {
  namespace fs = std::filesystem;
  std::optional<int64_t> best;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return best;
  static const std::regex name("round_([0-9]+)\\.json");
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    std::smatch m;
    const std::string file = entry.path().filename().string();
    if (!entry.is_regular_file() || !std::regex_match(file, m, name)) continue;
    const int64_t k = std::stoll(m[1].str());
    if (!best || k > *best) best = k;
  }
  return best;
}

}  // namespace stal3d::trainers
