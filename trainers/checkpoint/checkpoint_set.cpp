#include "stal3d/trainers/checkpoint/checkpoint_set.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include "stal3d/common/atomic_file.h"

namespace stal3d::trainers {
namespace fs = std::filesystem;

bool CheckpointSet::holds_a_run() const { return fs::exists(path("latest.txt")); }

std::string CheckpointSet::latest() const {
  std::ifstream in(path("latest.txt"));
  std::string name;
  std::getline(in, name);
  return name.empty() ? "" : path(name);
}

std::string CheckpointSet::last_good() const {
  const std::string p = latest();
  return p.empty() ? "(none yet)" : p;
}

ResumePoint CheckpointSet::find_resume_point() const {
  const std::string named = latest();
  std::string why;
  try {
    return {read_checkpoint_state(named), named};
  } catch (const c10::Error& e) {
    why = e.what_without_backtrace();
  }
  std::vector<std::pair<std::pair<int, int64_t>, std::string>> candidates;
  for (const auto& e : fs::directory_iterator(path(""))) {
    const std::string f = e.path().filename().string();
    for (const auto& [stage, order] : {std::pair<std::string, int>{"adapt", 1}, {"pretrain", 0}}) {
      const std::string head = stage + "_epoch_";
      if (f.rfind(head, 0) != 0 || e.path().extension() != ".pt" || e.path().string() == named) continue;
      const std::string digits = f.substr(head.size(), f.size() - head.size() - 3);
      if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) continue;
      candidates.push_back({{order, std::stoll(digits)}, e.path().string()});
    }
  }
  std::sort(candidates.rbegin(), candidates.rend());
  for (const auto& [key, candidate] : candidates) {
    try {
      ResumePoint r{read_checkpoint_state(candidate), candidate};
      folder_.say("warning: resume: " + why + "; resuming from the newest intact checkpoint, " + candidate);
      return r;
    } catch (const c10::Error&) {
    }
  }
  TORCH_CHECK(false, "resume: ", why, ", and no other checkpoint in ", folder_.dir(), "/ckpt reads back intact");
}

void CheckpointSet::complete_final_file(const std::string& stage, const std::string& from) const {
  const std::string final_path = path(stage + "_final.pt");
  if (!replicas_.is_main() || fs::exists(final_path)) return;
  std::ifstream in(from, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  write_file_atomic(final_path, bytes.str());
  folder_.say("resume: " + final_path + " was missing; written from " + from);
}

void CheckpointSet::write(const std::string& name, const CheckpointParts& parts, const CheckpointState& state) const {
  if (replicas_.is_main()) save_checkpoint(path(name), parts, state);
  replicas_.barrier();
}

void CheckpointSet::write_epoch(const CheckpointParts& parts, const CheckpointState& state) const {
  const std::string name = state.stage + "_epoch_" + std::to_string(state.epoch) + ".pt";
  write(name, parts, state);
  if (!replicas_.is_main()) return;
  write_file_atomic(path("latest.txt"), name + "\n");
  const std::string stale = path(state.stage + "_epoch_" + std::to_string(state.epoch - 2) + ".pt");
  if (state.epoch >= 2 && fs::exists(stale)) fs::remove(stale);
}

}  // namespace stal3d::trainers
