#include "stal3d/trainers/evaluation/evaluate_checkpoint.h"

#include "stal3d/config/experiment_config.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/modules/detectors/detector_factory.h"

namespace stal3d::trainers {

EvaluateResult evaluate_checkpoint(const std::string& experiment_config, const std::vector<std::string>& overrides,
                                   const std::string& checkpoint, const std::string& out_dir) {
  const config::ExperimentConfig cfg = config::load_experiment_config(experiment_config, overrides);
  nn::Detector model = nn::make_detector(cfg.model.detector, cfg.model.model, cfg.model.pv_rcnn);
  load_model_weights(checkpoint, *model);
  std::shared_ptr<data::Dataset> val = data::make_dataset(cfg.target.dataset, cfg.target.val_split);
  if (cfg.target.max_val_frames > 0) val->keep_first(cfg.target.max_val_frames);
  EvaluateOptions eo;
  eo.classes = cfg.eval.classes;
  eo.fov_filter = cfg.eval.fov_filter;
  eo.voxels = config::voxel_grid(cfg.model, false);
  eo.out_dir = out_dir;
  return evaluate_model(model, val, eo);
}

}  // namespace stal3d::trainers
