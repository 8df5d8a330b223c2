// Checkpoint files: a round trip restores every part; a changed, cut, empty or foreign file is
// refused with an error naming the file and what is wrong (LibTorch alone loads a zip archive with a
// few changed bytes inside a tensor without a word); a checkpoint written before checksums (a bare
// LibTorch archive) still loads.

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/nn/modules/linear.h>
#include <torch/optim/adam.h>
#include <torch/serialize/output-archive.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "stal3d/io/json_reader.h"
#include "stal3d/config/model_config.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/trainers/checkpoint/checkpoint_model.h"
#include "support.h"
#include "test_files.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;
const std::string& scratch_root() {
  static const std::string root = fresh_temp_dir("stal3d_ckpt");
  return root;
}
std::string scratch(const std::string& name) { return scratch_root() + "/" + name; }
std::string read_bytes(const std::string& path) { return read_file_bytes(path); }

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

trainers::CheckpointState state() {
  trainers::CheckpointState s;
  s.stage = "adapt";
  s.epoch = 3;
  s.global_step = 120;
  s.round = 1;
  s.meta = {{"run_step", 170}};
  return s;
}

TEST(Checkpoint, RoundTripRestoresEveryPart) {
  at::manual_seed(1);
  torch::nn::Linear model(16, 8), aux(8, 2), other(8, 3);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-3));
  model(at::randn({4, 16})).sum().backward();
  opt.step();
  std::map<std::string, at::Tensor> extras = {{"stats", at::arange(6, at::kFloat)}};
  const std::string path = scratch("round_trip.pt");
  trainers::save_checkpoint(path, {model.get(), {{"adversarial", aux.get()}, {"other", other.get()}}, &opt, &extras},
                            state());

  at::manual_seed(2);
  torch::nn::Linear model2(16, 8), aux2(8, 2), other2(8, 3);
  torch::optim::Adam opt2(model2->parameters(), torch::optim::AdamOptions(1e-3));
  std::map<std::string, at::Tensor> extras2 = {{"stats", at::zeros(6)}};
  const trainers::CheckpointState got = trainers::load_checkpoint(
      path, {model2.get(), {{"adversarial", aux2.get()}, {"other", other2.get()}}, &opt2, &extras2});
  EXPECT_EQ(got.stage, "adapt");
  EXPECT_EQ(got.epoch, 3);
  EXPECT_EQ(got.global_step, 120);
  EXPECT_EQ(got.round, 1);
  EXPECT_EQ(got.meta["run_step"], 170);
  EXPECT_TRUE(at::equal(model->weight, model2->weight));
  EXPECT_TRUE(at::equal(aux->bias, aux2->bias));
  EXPECT_TRUE(at::equal(other->weight, other2->weight)) << "every named module comes back, not only one";
  EXPECT_TRUE(at::equal(extras2["stats"], at::arange(6, at::kFloat)));
  EXPECT_EQ(read_bytes(path).rfind("STAL3D-CHECKPOINT 2\n", 0), 0u);
  // A module the file does not hold is named in the error.
  torch::nn::Linear missing(8, 2);
  STAL3D_EXPECT_THROWS_WITH(trainers::load_checkpoint(path, {model2.get(), {{"dsnorm", missing.get()}}}),
                            "no 'module/dsnorm' part");
}

// Files of format 1 (before modules had names) held the adversarial branch as "aux": it loads into
// the one module asked for; asking for two is refused.
TEST(Checkpoint, FormatOneFilesLoadTheirSingleExtraModule) {
  at::manual_seed(5);
  torch::nn::Linear model(16, 8), aux(8, 2);
  torch::serialize::OutputArchive archive, m, a;
  archive.write("state", c10::IValue(nlohmann::json{{"format", 1}, {"stage", "adapt"}, {"epoch", 2},
                                                    {"global_step", 8}, {"round", 0}, {"meta", {{"run_step", 12}}}}
                                         .dump()));
  model->save(m);
  aux->save(a);
  archive.write("model", m);
  archive.write("aux", a);
  const std::string path = scratch("format1.pt");
  archive.save_to(path);  // a bare archive: files written before the checksum header look like this

  torch::nn::Linear model2(16, 8), aux2(8, 2), other(8, 2);
  const trainers::CheckpointState got = trainers::load_checkpoint(path, {model2.get(), {{"adversarial", aux2.get()}}});
  EXPECT_EQ(got.epoch, 2);
  EXPECT_TRUE(at::equal(model->weight, model2->weight));
  EXPECT_TRUE(at::equal(aux->weight, aux2->weight));
  STAL3D_EXPECT_THROWS_WITH(
      trainers::load_checkpoint(path, {model2.get(), {{"adversarial", aux2.get()}, {"other", other.get()}}}),
      "a format-1 checkpoint holds one extra module");
  // A format this build does not know is named with the ones it reads.
  torch::serialize::OutputArchive future;
  future.write("state", c10::IValue(nlohmann::json{{"format", 9}, {"stage", "adapt"}, {"epoch", 0},
                                                   {"global_step", 0}, {"round", -1}, {"meta", {}}}
                                        .dump()));
  future.write("model", m);
  future.save_to(scratch("format9.pt"));
  STAL3D_EXPECT_THROWS_WITH(trainers::read_checkpoint_state(scratch("format9.pt")), "checkpoint format 9, this build reads formats 1 to 2");
}

TEST(Checkpoint, DamagedFilesAreRefusedNamingTheFile) {
  torch::nn::Linear model(64, 64);
  const std::string path = scratch("good.pt");
  trainers::save_checkpoint(path, {model.get()}, state());
  const std::string good = read_bytes(path);
  torch::nn::Linear into(64, 64);

  // 8 bytes overwritten at a third of the file: inside the weights.
  std::string changed = good;
  for (size_t i = 0; i < 8; ++i) changed[good.size() / 3 + i] ^= 0x5a;
  const std::string bad = scratch("changed.pt");
  write_bytes(bad, changed);
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(bad, *into), bad + ": the checkpoint is corrupted");
  STAL3D_EXPECT_THROWS_WITH(trainers::read_checkpoint_state(bad), "the checkpoint is corrupted");
  // One flipped bit is enough.
  std::string flipped = good;
  flipped[good.size() / 2] ^= 0x01;
  write_bytes(bad, flipped);
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(bad, *into), "the checkpoint is corrupted");

  write_bytes(bad, good.substr(0, good.size() - 100));
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(bad, *into), "the checkpoint is truncated");
  write_bytes(bad, good + "extra");
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(bad, *into), "longer than written");
  write_bytes(bad, "");
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(bad, *into), bad + ": not a stal3d checkpoint");
  write_bytes(bad, std::string(4096, '\x7f'));
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(bad, *into), "not a stal3d checkpoint");
  std::string header = good;
  header.replace(20, 8, "zzzzzzzz");  // the CRC field of the header line
  write_bytes(bad, header);
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(bad, *into), "header is damaged");
  STAL3D_EXPECT_THROWS_WITH(trainers::load_model_weights(scratch("none.pt"), *into), "does not exist");

  // The intact file still loads.
  EXPECT_NO_THROW(trainers::load_model_weights(path, *into));
  EXPECT_TRUE(at::equal(into->weight, model->weight));
}

TEST(Checkpoint, FilesFromBeforeChecksumsStillLoad) {
  // A bare LibTorch archive with the state and model records, as checkpoints were written before.
  torch::nn::Linear model(4, 3);
  torch::serialize::OutputArchive archive, part;
  archive.write("state", c10::IValue(std::string(R"({"format": 1, "stage": "pretrain", "epoch": 2, )"
                                                 R"("global_step": 9, "round": -1, "meta": {}})")));
  model->save(part);
  archive.write("model", part);
  const std::string path = scratch("legacy.pt");
  archive.save_to(path);
  ASSERT_EQ(read_bytes(path).rfind("PK", 0), 0u) << "LibTorch writes a zip archive";
  torch::nn::Linear into(4, 3);
  const trainers::CheckpointState s = trainers::load_model_weights(path, *into);
  EXPECT_EQ(s.stage, "pretrain");
  EXPECT_EQ(s.epoch, 2);
  EXPECT_TRUE(at::equal(into->weight, model->weight));
}

// The model zoo's files: `stal3d export` keeps the detector's weights, buffers and metadata and
// drops the optimizer moments and the adversarial branch; the result rebuilds the same detector.
TEST(Checkpoint, ExportKeepsTheDetectorAndDropsWhatOnlyTrainingNeeds) {
  const std::string model_path = std::string(STAL3D_SOURCE_DIR) + "/configs/models/second_iou_lite.json";
  const nlohmann::json model_json = io::load_json_file(model_path);
  at::manual_seed(4);
  nn::SecondIoU model(config::load_model_config(model_path).model);
  torch::nn::Linear aux(8, 2);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-3));
  for (auto& p : model->parameters()) p.mutable_grad() = at::randn_like(p);
  opt.step();  // Adam now holds two moments per parameter
  trainers::CheckpointState st = state();
  st.meta["model_config"] = model_json;
  st.meta["target_shift_coor"] = {0.0, 0.0, 1.6};
  const std::string full = scratch("zoo_full.pt"), slim = scratch("zoo/slim.pt");
  trainers::save_checkpoint(full, {model.get(), {{"adversarial", aux.get()}}, &opt}, st);

  const nlohmann::json meta = trainers::export_model_weights(full, slim);
  EXPECT_EQ(meta["exported_from"], full);
  EXPECT_LT(fs::file_size(slim) * 2, fs::file_size(full)) << "the moments were twice the weights";
  trainers::CheckpointModel a = trainers::load_checkpoint_model(full), b = trainers::load_checkpoint_model(slim);
  const auto pa = a.model->named_parameters(), pb = b.model->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (const auto& p : pa) EXPECT_TRUE(at::equal(p.value(), pb[p.key()])) << p.key();
  const auto ba = a.model->named_buffers(), bb = b.model->named_buffers();
  ASSERT_EQ(ba.size(), bb.size());
  for (const auto& x : ba) EXPECT_TRUE(at::equal(x.value(), bb[x.key()])) << x.key();
  EXPECT_EQ(b.target_shift_coor[2], 1.6);
  const trainers::CheckpointState s = trainers::read_checkpoint_state(slim);
  EXPECT_EQ(s.stage, "adapt");
  EXPECT_EQ(s.meta["model_config"], model_json);
  EXPECT_EQ(s.meta["weights_only"], true);

  // Not a run to resume: the optimizer is not there, and the error says which part.
  torch::optim::Adam opt2(b.model->parameters(), torch::optim::AdamOptions(1e-3));
  trainers::CheckpointParts resume_parts;
  resume_parts.model = b.model.get();
  resume_parts.optimizer = &opt2;
  STAL3D_EXPECT_THROWS_WITH(trainers::load_checkpoint(slim, resume_parts), "checkpoint has no optimizer state");
  STAL3D_EXPECT_THROWS_WITH(trainers::export_model_weights(slim, slim), "is the checkpoint being read");
  torch::nn::Linear plain(4, 3);
  const std::string no_config = scratch("no_config.pt");
  trainers::save_checkpoint(no_config, {plain.get()}, state());
  STAL3D_EXPECT_THROWS_WITH(trainers::export_model_weights(no_config, scratch("x.pt")), "carries no model config");
}

}  // namespace
}  // namespace stal3d::test
