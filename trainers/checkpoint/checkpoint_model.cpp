#include "stal3d/trainers/checkpoint/checkpoint_model.h"

#include <c10/util/Exception.h>

#include <filesystem>

#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/modules/detectors/detector_factory.h"

namespace stal3d::trainers {

CheckpointModel load_checkpoint_model(const std::string& path, nn::Precision precision) {
  const CheckpointState state = read_checkpoint_state(path);
  TORCH_CHECK(state.meta.contains("model_config") && state.meta["model_config"].is_object(), path,
              ": the checkpoint carries no model config (written by an older stal3d?)");
  CheckpointModel m{config::parse_model_config(state.meta["model_config"], path + " (model_config)"),
                    nullptr,
                    {0, 0, 0},
                    state.meta};
  if (state.meta.contains("target_shift_coor")) {
    const auto s = state.meta["target_shift_coor"].get<std::vector<double>>();
    TORCH_CHECK(s.size() == 3, path, ": target_shift_coor needs 3 values");
    m.target_shift_coor = {s[0], s[1], s[2]};
  }
  m.config.model.precision(precision);
  m.model = nn::make_detector(m.config.detector, m.config.model, m.config.pv_rcnn);
  load_model_weights(path, *m.model);
  m.model->eval();
  return m;
}

nlohmann::json export_model_weights(const std::string& in, const std::string& out) {
  TORCH_CHECK(std::filesystem::absolute(in).lexically_normal() != std::filesystem::absolute(out).lexically_normal(),
              "export: ", out, " is the checkpoint being read; give another output file");
  CheckpointModel m = load_checkpoint_model(in);
  CheckpointState state = read_checkpoint_state(in);
  state.meta["exported_from"] = in;
  state.meta["weights_only"] = true;
  CheckpointParts parts;
  parts.model = m.model.get();
  const std::filesystem::path dir = std::filesystem::path(out).parent_path();
  if (!dir.empty()) std::filesystem::create_directories(dir);
  save_checkpoint(out, parts, state);
  return state.meta;
}

}  // namespace stal3d::trainers
