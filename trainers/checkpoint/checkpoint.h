#pragma once
// Training checkpoints: everything a killed run needs to continue exactly where it stopped
// (model, any number of named modules such as the domain classifier, optimizer moments, the
// position in the schedule, LibTorch's global RNG, extra named tensors such as DSNorm statistics)
// in one file, written atomically (temp file + rename), so a crash mid-write leaves the previous
// checkpoint intact.

#include <ATen/core/Tensor.h>
#include <nlohmann/json.hpp>
#include <torch/nn/module.h>
#include <torch/optim/optimizer.h>

#include <map>
#include <string>

namespace stal3d::trainers {

struct CheckpointState {
  std::string stage;        // "pretrain" or "adapt"
  int64_t epoch = 0;        // epochs of the stage completed
  int64_t global_step = 0;  // optimizer steps of the stage taken
  int64_t round = -1;       // last pseudo-label round (adapt), -1 = none
  nlohmann::json meta;      // anything else (resolved config, metrics of the epoch)
};

struct CheckpointParts {
  torch::nn::Module* model = nullptr;  // required
  // Further modules by name (the adaptation methods'). Files of format 1 held at most one, the
  // adversarial branch, unnamed: it loads into the single module asked for.
  std::map<std::string, torch::nn::Module*> modules{};
  torch::optim::Optimizer* optimizer = nullptr;
  std::map<std::string, at::Tensor>* tensors = nullptr;  // optional named extras (read back in place)
};

void save_checkpoint(const std::string& path, const CheckpointParts& parts, const CheckpointState& state);

// Restores every part given (the RNG too); errors name the file and the missing part.
CheckpointState load_checkpoint(const std::string& path, const CheckpointParts& parts);

// The state alone (for deciding where to resume) without touching any module.
CheckpointState read_checkpoint_state(const std::string& path);

// Model weights only: Stage II starting from Stage-I weights, `stal3d infer`, `stal3d eval`.
CheckpointState load_model_weights(const std::string& path, torch::nn::Module& model);

}  // namespace stal3d::trainers
