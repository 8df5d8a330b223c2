#include "stal3d/trainers/logging/tensorboard_mirror.h"

#include <c10/util/Exception.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace stal3d::trainers {
namespace fs = std::filesystem;

std::vector<std::pair<std::string, double>> tensorboard_scalars(const nlohmann::json& record) {
  std::vector<std::pair<std::string, double>> out;
  if (!record.is_object() || !record.contains("step") || !record["step"].is_number()) return out;
  const std::string kind = record.value("kind", "record");
  for (const auto& [key, value] : record.items()) {
    if (key == "step" || key == "epoch" || key == "round" || key == "wall_time") continue;
    double v;
    if (value.is_boolean()) {
      v = value.get<bool>() ? 1.0 : 0.0;
    } else if (value.is_number()) {
      v = value.get<double>();
    } else {
      continue;  // strings, nested tables, and null (a non-finite value: JSON has no NaN)
    }
    out.emplace_back(key.find('/') == std::string::npos ? kind + "/" + key : key, v);
  }
  return out;
}

std::pair<int, int> png_size(const std::string& png, const std::string& what) {
  static const char kSignature[] = "\x89PNG\r\n\x1a\n";
  TORCH_CHECK(png.size() >= 24 && png.compare(0, 8, kSignature, 8) == 0 && png.compare(12, 4, "IHDR") == 0, what,
              ": not a PNG file (no PNG signature and IHDR header)");
  auto be32 = [&](size_t at) {
    return (static_cast<uint32_t>(static_cast<unsigned char>(png[at])) << 24) |
           (static_cast<uint32_t>(static_cast<unsigned char>(png[at + 1])) << 16) |
           (static_cast<uint32_t>(static_cast<unsigned char>(png[at + 2])) << 8) |
           static_cast<uint32_t>(static_cast<unsigned char>(png[at + 3]));
  };
  return {static_cast<int>(be32(16)), static_cast<int>(be32(20))};
}

TensorBoardMirror::TensorBoardMirror(std::string dir, std::string run_dir, const std::vector<nlohmann::json>& records)
    : dir_(std::move(dir)), run_dir_(std::move(run_dir)) {
  rebuild(records);
}

void TensorBoardMirror::add(const nlohmann::json& record) {
  if (!record.is_object() || !record.contains("step") || !record["step"].is_number()) return;
  const std::vector<std::pair<std::string, double>> scalars = tensorboard_scalars(record);
  const int64_t step = record["step"].get<int64_t>();
  const double wall_time = record.contains("wall_time") && record["wall_time"].is_number()
                               ? record["wall_time"].get<double>()
                               : wall_time_now();
  for (const auto& [tag, v] : scalars) writer_->add_scalar(tag, step, v, wall_time);
  if (record.contains(kImageKey) && record[kImageKey].is_string()) add_image(record, step, wall_time);
}

void TensorBoardMirror::add_image(const nlohmann::json& record, int64_t step, double wall_time) {
  const fs::path path = fs::path(run_dir_) / record[kImageKey].get<std::string>();
  std::ifstream in(path, std::ios::binary);
  if (!in) return;  // a picture removed since: the scalars still tell the story
  std::stringstream bytes;
  bytes << in.rdbuf();
  const std::string png = bytes.str();
  const auto [width, height] = png_size(png, path.string());
  writer_->add_image(record.value("kind", "record") + "/" + path.stem().string(), step, png, width, height,
                     wall_time);
}

void TensorBoardMirror::rebuild(const std::vector<nlohmann::json>& records) {
  writer_.reset();
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir_, ec)) {
    if (e.path().filename().string().rfind("events.out.tfevents.", 0) == 0) fs::remove(e.path());
  }
  writer_ = std::make_unique<TensorBoardWriter>(dir_);
  for (const nlohmann::json& r : records) add(r);
}

}  // namespace stal3d::trainers
