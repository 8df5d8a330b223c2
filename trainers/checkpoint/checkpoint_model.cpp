#include "stal3d/trainers/checkpoint/checkpoint_model.h"

#include <c10/util/Exception.h>

#include "stal3d/trainers/checkpoint/checkpoint.h"

namespace stal3d::trainers {

CheckpointModel load_checkpoint_model(const std::string& path) {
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
  m.model = nn::SecondIoU(m.config.model);
  load_model_weights(path, *m.model);
  m.model->eval();
  return m;
}

}  // namespace stal3d::trainers
