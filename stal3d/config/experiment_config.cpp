#include "stal3d/config/experiment_config.h"

#include <c10/util/Exception.h>

#include <filesystem>
#include <limits>

#include "stal3d/config/config_loader.h"
#include "stal3d/io/json_reader.h"

namespace stal3d::config {
namespace {

OptimizerConfig optimizer(io::JsonObject o, OptimizerConfig d) {
  d.lr_max = o.get<double>("lr", d.lr_max);
  d.div_factor = o.get<double>("div_factor", d.div_factor);
  d.pct_start = o.get<double>("pct_start", d.pct_start);
  if (o.has("moms")) {
    const auto m = o.require<std::vector<double>>("moms");
    TORCH_CHECK(m.size() == 2, o.path(), ".moms: expected 2 values, got ", m.size());
    d.moms = {m[0], m[1]};
  }
  d.beta2 = o.get<double>("beta2", d.beta2);
  d.weight_decay = o.get<double>("weight_decay", d.weight_decay);
  d.grad_norm_clip = o.get<double>("grad_norm_clip", d.grad_norm_clip);
  o.finish();
  TORCH_CHECK(d.lr_max > 0, o.path(), ".lr: must be positive, got ", d.lr_max);
  TORCH_CHECK(d.pct_start > 0 && d.pct_start < 1, o.path(), ".pct_start: must be in (0, 1), got ", d.pct_start);
  TORCH_CHECK(d.div_factor >= 1, o.path(), ".div_factor: must be >= 1, got ", d.div_factor);
  return d;
}

DomainLossConfig domain_loss(io::JsonObject o, DomainLossConfig d) {
  d.use = o.get<bool>("use", d.use);
  nn::DomainLossWeights& w = d.weights;
  w.weight = o.get<double>("weight", w.weight);
  if (o.has("sep_loss_weights")) {
    const auto sep = o.require<std::vector<double>>("sep_loss_weights");
    TORCH_CHECK(sep.size() == 3, o.path(), ".sep_loss_weights: expected [cls, box, iou], got ", sep.size(), " values");
    w.cls = sep[0], w.box = sep[1], w.iou = sep[2];
  }
  o.finish();
  TORCH_CHECK(w.weight >= 0 && w.cls >= 0 && w.box >= 0 && w.iou >= 0, o.path(), ": loss weights must be >= 0");
  return d;
}

PseudoLabelConfig pseudo_label(io::JsonObject o) {
  PseudoLabelConfig p;
  p.enabled = o.get<bool>("enabled", p.enabled);
  p.pos_thresh = o.get<std::vector<double>>("pos_thresh", p.pos_thresh);
  p.neg_thresh = o.get<std::vector<double>>("neg_thresh", p.neg_thresh);
  if (o.has("threshold_rule")) {
    const std::string rule = o.require<std::string>("threshold_rule");
    TORCH_CHECK(rule == "fixed" || rule == "quantile" || rule == "source_precision", o.path(),
                ".threshold_rule: expected fixed, quantile or source_precision, got '", rule, "'");
    p.threshold_rule = rule == "fixed"      ? ThresholdRule::kFixed
                       : rule == "quantile" ? ThresholdRule::kQuantile
                                            : ThresholdRule::kSourcePrecision;
  }
  p.pos_precision = o.get<std::vector<double>>("pos_precision", p.pos_precision);
  p.neg_precision = o.get<std::vector<double>>("neg_precision", p.neg_precision);
  p.calibration_iou = o.get<std::vector<double>>("calibration_iou", p.calibration_iou);
  p.pos_quantile = o.get<std::vector<double>>("pos_quantile", p.pos_quantile);
  p.neg_quantile = o.get<std::vector<double>>("neg_quantile", p.neg_quantile);
  if (o.has("quantile_from")) {
    const std::string from = o.require<std::string>("quantile_from");
    TORCH_CHECK(from == "each_round" || from == "first_round", o.path(),
                ".quantile_from: expected each_round or first_round, got '", from, "'");
    p.quantile_each_round = from == "each_round";
  }
  p.update_epochs = o.get<std::vector<int64_t>>("update_epochs", p.update_epochs);
  p.interval = o.get<int64_t>("interval", p.interval);
  if (o.has("memory")) {
    io::JsonObject m = o.object("memory");
    p.memory_ensemble = m.get<bool>("ensemble", p.memory_ensemble);
    p.memory_iou_thresh = m.get<double>("iou_thresh", p.memory_iou_thresh);
    p.memory_voting = m.get<bool>("voting", p.memory_voting);
    p.ignore_after = m.get<int64_t>("ignore_after", p.ignore_after);
    p.remove_after = m.get<int64_t>("remove_after", p.remove_after);
    m.finish();
    TORCH_CHECK(p.ignore_after >= 1 && p.remove_after >= p.ignore_after, m.path(),
                ": need 1 <= ignore_after <= remove_after, got ", p.ignore_after, " and ", p.remove_after);
  }
  o.finish();
  TORCH_CHECK(!p.pos_thresh.empty() && p.pos_thresh.size() == p.neg_thresh.size(), o.path(),
              ": pos_thresh and neg_thresh need the same number (>= 1) of values");
  for (size_t i = 0; i < p.pos_thresh.size(); ++i)
    TORCH_CHECK(0 <= p.neg_thresh[i] && p.neg_thresh[i] <= p.pos_thresh[i] && p.pos_thresh[i] <= 1, o.path(),
                ": need 0 <= neg_thresh <= pos_thresh <= 1, got ", p.neg_thresh[i], " and ", p.pos_thresh[i]);
  TORCH_CHECK(!p.pos_quantile.empty() && p.pos_quantile.size() == p.neg_quantile.size(), o.path(),
              ": pos_quantile and neg_quantile need the same number (>= 1) of values");
  for (size_t i = 0; i < p.pos_quantile.size(); ++i)
    TORCH_CHECK(0 <= p.neg_quantile[i] && p.neg_quantile[i] <= p.pos_quantile[i] && p.pos_quantile[i] <= 1, o.path(),
                ": need 0 <= neg_quantile <= pos_quantile <= 1, got ", p.neg_quantile[i], " and ", p.pos_quantile[i]);
  TORCH_CHECK(!p.pos_precision.empty() && p.pos_precision.size() == p.neg_precision.size(), o.path(),
              ": pos_precision and neg_precision need the same number (>= 1) of values");
  for (size_t i = 0; i < p.pos_precision.size(); ++i)
    TORCH_CHECK(0 < p.neg_precision[i] && p.neg_precision[i] <= p.pos_precision[i] && p.pos_precision[i] <= 1,
                o.path(), ": need 0 < neg_precision <= pos_precision <= 1, got ", p.neg_precision[i], " and ",
                p.pos_precision[i]);
  for (double v : p.calibration_iou)
    TORCH_CHECK(0 < v && v <= 1, o.path(), ".calibration_iou: values must be in (0, 1], got ", v);
  TORCH_CHECK(p.interval > 0, o.path(), ".interval: must be positive, got ", p.interval);
  return p;
}

}  // namespace

ExperimentConfig parse_experiment_config(const nlohmann::json& json, const std::string& source) {
  TORCH_CHECK(json.is_object(), source, ": expected a JSON object");
  io::JsonObject root(json, source + ":");
  const std::string model_path = root.require<std::string>("model");
  TORCH_CHECK(std::filesystem::exists(model_path), source, ": model: file ", model_path,
              " does not exist (paths are relative to the working directory ",
              std::filesystem::current_path().string(), ")");
  ExperimentConfig c(load_model_config(model_path));
  c.model_path = model_path;
  c.resolved = json;
  c.name = root.get<std::string>("name", std::filesystem::path(source).stem().string());
  c.tag = root.get<std::string>("tag", c.tag);
  c.description = root.get<std::string>("description", "");
  c.seed = static_cast<uint64_t>(root.get<int64_t>("seed", 0));
  if (root.has("data_seed"))
    c.data_seed = static_cast<uint64_t>(root.integer_in("data_seed", 0, 0, std::numeric_limits<int64_t>::max()));
  c.num_workers = root.get<int64_t>("num_workers", c.num_workers);
  c.log_every = root.get<int64_t>("log_every", c.log_every);
  // The run's arithmetic for training, evaluation and pseudo-labelling; the model file stays
  // precision-free so that its checkpoints evaluate in either.
  const std::string precision_field = source + ": precision";
  c.model.model.precision(nn::parse_precision(root.get<std::string>("precision", "fp32"), precision_field));
  try {
    nn::check_precision_supported(c.model.model.precision());
  } catch (const c10::Error& e) {
    TORCH_CHECK(false, precision_field, ": ", e.what_without_backtrace());
  }
  TORCH_CHECK(c.num_workers >= 1, source, ": num_workers must be >= 1");
  TORCH_CHECK(c.log_every >= 1, source, ": log_every must be >= 1");


  for (auto [key, setup] : {std::pair<const char*, DomainSetup*>{"source", &c.source}, {"target", &c.target}}) {
    io::JsonObject o = root.object(key);
    setup->dataset_path = o.require<std::string>("dataset");
    TORCH_CHECK(std::filesystem::exists(setup->dataset_path), o.path(), ".dataset: file ", setup->dataset_path,
                " does not exist (paths are relative to the working directory ",
                std::filesystem::current_path().string(), ")");
    nlohmann::json dataset_json = load_layered_json(setup->dataset_path);
    if (o.has("set")) {
      const io::JsonObject set = o.object("set");  // type check: an object
      merge_json(dataset_json, json[key]["set"]);
    }
    setup->dataset = data::parse_dataset_config(dataset_json, setup->dataset_path);
    setup->train_split = o.get<std::string>("train_split", setup->dataset.train_split);
    setup->val_split = o.get<std::string>("val_split", setup->dataset.val_split);
    setup->max_train_frames = o.get<int64_t>("max_train_frames", 0);
    setup->max_val_frames = o.get<int64_t>("max_val_frames", 0);
    TORCH_CHECK(setup->max_train_frames >= 0 && setup->max_val_frames >= 0, o.path(),
                ": max_train_frames / max_val_frames must be >= 0");
    o.finish();
  }

  const OptimizerConfig pretrain_optim = [] {
    OptimizerConfig o;
    o.lr_max = 0.003;  // ST3D's pre-training peak LR
    return o;
  }();
  if (root.has("pretrain")) {
    io::JsonObject p = root.object("pretrain");
    c.pretrain.epochs = p.get<int64_t>("epochs", c.pretrain.epochs);
    c.pretrain.batch_size = p.get<int64_t>("batch_size", c.pretrain.batch_size);
    c.pretrain.accumulate_steps = p.get<int64_t>("accumulate_steps", c.pretrain.accumulate_steps);
    c.pretrain.eval_every = p.get<int64_t>("eval_every", c.pretrain.eval_every);
    c.pretrain.optim = p.has("optimizer") ? optimizer(p.object("optimizer"), pretrain_optim) : pretrain_optim;
    p.finish();
    TORCH_CHECK(c.pretrain.epochs >= 0, p.path(), ".epochs: must be >= 0");
    TORCH_CHECK(c.pretrain.batch_size >= 1, p.path(), ".batch_size: must be >= 1");
    TORCH_CHECK(c.pretrain.accumulate_steps >= 1, p.path(), ".accumulate_steps: must be >= 1, got ",
                c.pretrain.accumulate_steps);
    TORCH_CHECK(c.pretrain.eval_every >= 0, p.path(), ".eval_every: must be >= 0");
  } else {
    c.pretrain.optim = pretrain_optim;
  }

  OptimizerConfig adapt_optim;
  adapt_optim.lr_max = 0.0015;  // ST3D's and the paper's self-training peak LR
  c.adapt.optim = adapt_optim;
  if (root.has("adapt")) {
    io::JsonObject a = root.object("adapt");
    c.adapt.enabled = a.get<bool>("enabled", true);
    c.adapt.epochs = a.get<int64_t>("epochs", c.adapt.epochs);
    c.adapt.batch_size = a.get<int64_t>("batch_size", c.adapt.batch_size);
    c.adapt.accumulate_steps = a.get<int64_t>("accumulate_steps", c.adapt.accumulate_steps);
    if (a.has("optimizer")) c.adapt.optim = optimizer(a.object("optimizer"), adapt_optim);
    c.adapt.init_checkpoint = a.get<std::string>("init_checkpoint", "");
    if (a.has("pseudo_label")) c.adapt.pseudo_label = pseudo_label(a.object("pseudo_label"));
    c.adapt.eval_every = a.get<int64_t>("eval_every", c.adapt.eval_every);
    if (a.has("source")) c.adapt.source = domain_loss(a.object("source"), c.adapt.source);
    if (a.has("target")) c.adapt.target = domain_loss(a.object("target"), c.adapt.target);
    c.adapt.target_augment = a.get<bool>("target_augment", c.adapt.target_augment);
    c.adapt.dsnorm = a.get<bool>("dsnorm", c.adapt.dsnorm);
    if (a.has("adversarial")) {
      const nn::SecondIoUOptions& m = c.model.model;
      c.adapt.adversarial = parse_adversarial_config(
          a.object("adversarial"), nn::bev_output_channels(m.bev_num_filters(), m.bev_num_upsample_filters()),
          nn::anchors_per_location(m.classes()));
    }
    if (a.has("sfm")) c.adapt.sfm = parse_sfm_config(a.object("sfm"));
    a.finish();
    TORCH_CHECK(c.adapt.epochs >= 1, a.path(), ".epochs: must be >= 1");
    TORCH_CHECK(c.adapt.batch_size >= 1, a.path(), ".batch_size: must be >= 1");
    TORCH_CHECK(c.adapt.eval_every >= 0, a.path(), ".eval_every: must be >= 0, got ", c.adapt.eval_every);
    TORCH_CHECK(c.adapt.accumulate_steps >= 1, a.path(), ".accumulate_steps: must be >= 1, got ",
                c.adapt.accumulate_steps);
    TORCH_CHECK(c.adapt.source.use || c.adapt.target.use, a.path(), ": source.use and target.use are both false");
  }

  for (const auto& cls : c.model.model.classes()) c.eval.classes.push_back(cls.name);
  if (root.has("eval")) {
    io::JsonObject e = root.object("eval");
    c.eval.classes = e.get<std::vector<std::string>>("classes", c.eval.classes);
    c.eval.fov_filter = e.get<bool>("fov_filter", c.eval.fov_filter);
    e.finish();
  }
  root.finish();
  TORCH_CHECK(c.pretrain.epochs > 0 || c.adapt.enabled, source,
              ": nothing to train (pretrain.epochs is 0 and there is no enabled adapt block)");
  return c;
}

ExperimentConfig load_experiment_config(const std::string& path, const std::vector<std::string>& overrides,
                                        const std::vector<std::string>& overlays) {
  nlohmann::json json = load_layered_json(path);
  for (const std::string& overlay : overlays) merge_json(json, load_layered_json(overlay));
  apply_overrides(json, overrides);
  return parse_experiment_config(json, path);
}

}  // namespace stal3d::config
