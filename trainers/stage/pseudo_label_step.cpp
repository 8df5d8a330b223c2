#include <c10/util/Exception.h>

#include <chrono>

#include "stal3d/data/shard.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/pseudo_label/round_file.h"
#include "stal3d/trainers/stage/stages.h"

namespace stal3d::trainers {
namespace {

// Data-parallel ranks each label blocks of the target split (the blocks a single process would
// batch), swap their shares through the store, and all merge the same labels into identical
// memory banks; rank 0 writes the round file.
nlohmann::json label_and_merge(TrainingRun& r, int64_t epoch) {
  const data::VoxelGridOptions voxels = config::voxel_grid(r.cfg.model, false);
  if (!r.replicas.distributed()) return r.rounds->generate(r.model, r.target_plain, voxels, epoch, r.tty);
  r.sync_statistics();
  dist::ProcessGroup& pg = r.replicas.group();
  const std::vector<int64_t> mine =
      data::shard_blocks(r.target_plain->size(), PseudoLabelRounds::kPredictBatch, pg.rank(), pg.world_size());
  const PseudoLabelMap labels = r.rounds->predict(r.model, r.target_plain, mine, voxels, epoch, r.tty);
  const int64_t round = r.rounds->current_round() + 1;
  const std::vector<std::string> shares =
      pg.all_gather("pseudo_labels_round_" + std::to_string(round), round_to_text(round, labels));
  PseudoLabelMap all;
  for (size_t k = 0; k < shares.size(); ++k) {
    for (auto& [id, boxes] : round_from_text(shares[k], "rank " + std::to_string(k) + "'s pseudo-labels").labels)
      all.emplace(id, std::move(boxes));
  }
  TORCH_CHECK(static_cast<int64_t>(all.size()) == r.target_plain->size(), "distributed: the ranks labelled ",
              all.size(), " distinct frames of ", r.target_plain->size());
  nlohmann::json stats = r.rounds->merge(std::move(all), r.target_plain, r.is_main());
  pg.barrier();  // the round file exists before anyone goes on
  return stats;
}

}  // namespace

void pseudo_label_round(TrainingRun& r, int64_t epoch) {
  r.set_domain(true);
  const auto start = std::chrono::steady_clock::now();
  const nlohmann::json stats = label_and_merge(r, epoch);
  const int64_t round = r.rounds->current_round();
  for (const auto& m : r.methods) m->on_round(round);
  nlohmann::json line = {{"kind", "round"}, {"round", round}, {"epoch", epoch},
                         {"step", r.run_step + 1}};  // it precedes step run_step + 1: replayed on resume
  for (const char* k : {"positive", "ignored", "fresh_positive", "fresh_ignored", "matched", "added", "removed",
                        "candidates", "kept_positive"})
    line[std::string(kPseudoPrefix) + k] = stats[k];
  if (stats.contains("quality")) {
    const std::string q = kQualityPrefix;
    line[q + "bank_precision"] = stats["quality"]["total"]["precision"];
    line[q + "bank_recall"] = stats["quality"]["total"]["recall"];
    line[q + "fresh_precision"] = stats["fresh_quality"]["total"]["precision"];
    line[q + "fresh_recall"] = stats["fresh_quality"]["total"]["recall"];
  }
  line["thresholds"] = stats["thresholds"];
  line["time/round_s"] = seconds_since(start);
  line["details"] = stats;
  r.append_metrics(line);
  r.say("pseudo-labels round " + std::to_string(round) + " (epoch " + std::to_string(epoch) +
        "): " + stats["summary"].get<std::string>());
}

// Every rank calibrates on the whole split: the same weights give the same boxes, so no exchange
// is needed.
void calibrate_thresholds(TrainingRun& r) {
  const auto start = std::chrono::steady_clock::now();
  const std::shared_ptr<data::Dataset> source_val =
      open_split(r.cfg.source, r.cfg.source.val_split, r.cfg.source.max_val_frames);
  r.set_domain(false);
  const nlohmann::json c = r.rounds->calibrate(r.model, source_val, config::voxel_grid(r.cfg.model, false), r.tty);
  r.model->train();
  nlohmann::json line = {{"kind", "calibration"}, {"step", r.run_step + 1}, {"thresholds", c["thresholds"]},
                         {"frames", c["frames"]}, {"details", c}};
  line["time/calibration_s"] = seconds_since(start);
  r.append_metrics(line);
  r.say("pseudo-label thresholds calibrated on " + r.cfg.source.dataset.name + "/" + r.cfg.source.val_split + " (" +
        std::to_string(source_val->size()) + " frames, precision " + c["pos_precision"].dump() + " / " +
        c["neg_precision"].dump() + "): pos " + c["thresholds"]["pos"].dump() + ", neg " +
        c["thresholds"]["neg"].dump());
}

}  // namespace stal3d::trainers
