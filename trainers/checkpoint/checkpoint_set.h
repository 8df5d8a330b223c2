#pragma once
// The checkpoints of one run folder (ckpt/): the per-epoch files of each stage (the two newest are
// kept, so a crash while writing never leaves none), the stages' final files, latest.txt naming
// the newest, and where a resume starts. Rank 0 writes; every rank returns once a file is complete.

#include <optional>
#include <string>

#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/trainers/distributed/replicas.h"
#include "stal3d/trainers/run/run_folder.h"

namespace stal3d::trainers {

struct ResumePoint {
  CheckpointState state;
  std::string path;
};

class CheckpointSet {
 public:
  CheckpointSet(RunFolder& folder, const Replicas& replicas) : folder_(folder), replicas_(replicas) {}

  std::string path(const std::string& name) const { return folder_.path("ckpt/" + name); }
  bool holds_a_run() const;
  // The checkpoint latest.txt names (full path), or "" before the first one.
  std::string latest() const;
  // For error messages: the latest checkpoint, or "(none yet)".
  std::string last_good() const;

  // The checkpoint latest.txt names when it reads back intact, else the newest epoch checkpoint
  // that does (adapt before pretrain, later epochs first), with a warning; an error when none does.
  ResumePoint find_resume_point() const;
  // A run killed after a stage's last epoch checkpoint but before its final file: the final file
  // is that epoch checkpoint (nothing changes the weights in between).
  void complete_final_file(const std::string& stage, const std::string& from) const;

  void write(const std::string& name, const CheckpointParts& parts, const CheckpointState& state) const;
  // <stage>_epoch_<epoch>.pt, then latest.txt, then the epoch file before the previous one goes.
  void write_epoch(const CheckpointParts& parts, const CheckpointState& state) const;

 private:
  RunFolder& folder_;
  const Replicas& replicas_;
};

}  // namespace stal3d::trainers
