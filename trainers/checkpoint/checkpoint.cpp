#include "stal3d/trainers/checkpoint/checkpoint.h"

#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <c10/util/Exception.h>
#include <torch/serialize/input-archive.h>
#include <torch/serialize/output-archive.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>

#include "stal3d/common/atomic_file.h"
#include "stal3d/common/crc32c.h"

namespace stal3d::trainers {
namespace {

// 2: modules by name ("module/<name>"); 1 had one unnamed extra module ("aux").
constexpr int64_t kFormatVersion = 2;
constexpr int64_t kOldestReadable = 1;

struct StoredState {
  CheckpointState state;
  int64_t format = kFormatVersion;
};

nlohmann::json state_to_json(const CheckpointState& s) {
  return {{"format", kFormatVersion}, {"stage", s.stage},  {"epoch", s.epoch},
          {"global_step", s.global_step}, {"round", s.round}, {"meta", s.meta}};
}

StoredState state_from_json(const std::string& text, const std::string& path) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  TORCH_CHECK(!j.is_discarded() && j.is_object(), path, ": checkpoint state is not valid JSON");
  const int64_t format = j.value("format", int64_t{0});
  TORCH_CHECK(format >= kOldestReadable && format <= kFormatVersion, path, ": checkpoint format ", format,
              ", this build reads formats ", kOldestReadable, " to ", kFormatVersion);
  StoredState stored;
  stored.format = format;
  CheckpointState& s = stored.state;
  s.stage = j.at("stage").get<std::string>();
  s.epoch = j.at("epoch").get<int64_t>();
  s.global_step = j.at("global_step").get<int64_t>();
  s.round = j.at("round").get<int64_t>();
  s.meta = j.at("meta");
  return stored;
}

// The file: this magic line, "<CRC-32C of the archive, 8 hex digits> <archive bytes>\n", then
// LibTorch's archive. LibTorch reads a zip archive without checking its data, so a few changed
// bytes inside a tensor used to load silently; the checksum catches them, and the length catches
// a cut file before the archive reader sees it.
constexpr const char* kMagic = "STAL3D-CHECKPOINT 2\n";

std::string with_checksum(const std::string& archive) {
  char head[64];
  std::snprintf(head, sizeof(head), "%08x %zu\n", crc32c(archive), archive.size());
  return std::string(kMagic) + head + archive;
}

// A checkpoint file in memory and where its archive starts in it, checked.
struct ArchiveBytes {
  std::string file;
  size_t begin = 0;
};

ArchiveBytes checked_archive(const std::string& path) {
  TORCH_CHECK(std::filesystem::exists(path), path, ": checkpoint file does not exist");
  std::ifstream in(path, std::ios::binary);
  TORCH_CHECK(in.good(), path, ": cannot open the checkpoint");
  std::stringstream buf;
  buf << in.rdbuf();
  ArchiveBytes a{buf.str(), 0};
  const std::string& bytes = a.file;
  const std::string magic = kMagic;
  if (bytes.compare(0, 4, "PK\x03\x04") == 0) return a;  // written before checksums (no check possible)
  TORCH_CHECK(bytes.compare(0, magic.size(), magic) == 0, path,
              ": not a stal3d checkpoint (it does not start with 'STAL3D-CHECKPOINT'; ", bytes.size(), " bytes)");
  const size_t eol = bytes.find('\n', magic.size());
  unsigned int crc = 0;
  size_t size = 0;
  TORCH_CHECK(eol != std::string::npos && eol - magic.size() < 40 &&
                  std::sscanf(bytes.c_str() + magic.size(), "%8x %zu", &crc, &size) == 2,
              path, ": the checkpoint's header is damaged");
  a.begin = eol + 1;
  const size_t have = bytes.size() - a.begin;
  TORCH_CHECK(have == size, path, ": the checkpoint is ", have < size ? "truncated" : "longer than written", " (",
              have, " archive bytes, the header says ", size, ")");
  TORCH_CHECK(crc32c(bytes.data() + a.begin, have) == crc, path,
              ": the checkpoint is corrupted (its contents do not match the checksum written with them)");
  return a;
}

void open_archive(torch::serialize::InputArchive& archive, const std::string& path) {
  const ArchiveBytes a = checked_archive(path);
  try {
    archive.load_from(a.file.data() + a.begin, a.file.size() - a.begin);
  } catch (const c10::Error& e) {
    TORCH_CHECK(false, path, ": not a readable stal3d checkpoint (", e.what_without_backtrace(), ")");
  }
}

StoredState read_state(torch::serialize::InputArchive& archive, const std::string& path) {
  c10::IValue v;
  TORCH_CHECK(archive.try_read("state", v) && v.isString(), path, ": checkpoint has no state record");
  return state_from_json(v.toStringRef(), path);
}

void read_module(torch::serialize::InputArchive& archive, const std::string& key, torch::nn::Module& module,
                 const std::string& path) {
  torch::serialize::InputArchive sub;
  TORCH_CHECK(archive.try_read(key, sub), path, ": checkpoint has no '", key, "' part");
  try {
    module.load(sub);
  } catch (const c10::Error& e) {
    TORCH_CHECK(false, path, ": the '", key, "' part does not fit this model (", e.what_without_backtrace(),
                "); was it written with another model config?");
  }
}

}  // namespace

void save_checkpoint(const std::string& path, const CheckpointParts& parts, const CheckpointState& state) {
  TORCH_CHECK(parts.model != nullptr, "save_checkpoint: a model is required");
  torch::serialize::OutputArchive archive;
  archive.write("state", c10::IValue(state_to_json(state).dump()));
  torch::serialize::OutputArchive model;
  parts.model->save(model);
  archive.write("model", model);
  for (const auto& [name, module] : parts.modules) {
    torch::serialize::OutputArchive sub;
    module->save(sub);
    archive.write("module/" + name, sub);
  }
  if (parts.optimizer) {
    torch::serialize::OutputArchive opt;
    parts.optimizer->save(opt);
    archive.write("optimizer", opt);
  }
  if (parts.tensors) {
    torch::serialize::OutputArchive extras;
    for (const auto& [name, t] : *parts.tensors) extras.write(name, t, /*is_buffer=*/true);
    archive.write("tensors", extras);
  }
  archive.write("rng", at::detail::getDefaultCPUGenerator().get_state(), /*is_buffer=*/true);
  std::ostringstream bytes;
  archive.save_to(bytes);
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  write_file_atomic(path, with_checksum(bytes.str()));
}

CheckpointState load_checkpoint(const std::string& path, const CheckpointParts& parts) {
  TORCH_CHECK(parts.model != nullptr, "load_checkpoint: a model is required");
  torch::serialize::InputArchive archive;
  open_archive(archive, path);
  const StoredState stored = read_state(archive, path);
  read_module(archive, "model", *parts.model, path);
  if (stored.format == 1) {
    TORCH_CHECK(parts.modules.size() <= 1, path, ": a format-1 checkpoint holds one extra module, ",
                parts.modules.size(), " were asked for");
    for (const auto& [name, module] : parts.modules) read_module(archive, "aux", *module, path);
  } else {
    for (const auto& [name, module] : parts.modules) read_module(archive, "module/" + name, *module, path);
  }
  if (parts.optimizer) {
    torch::serialize::InputArchive opt;
    TORCH_CHECK(archive.try_read("optimizer", opt), path, ": checkpoint has no optimizer state");
    parts.optimizer->load(opt);
  }
  if (parts.tensors) {
    torch::serialize::InputArchive extras;
    TORCH_CHECK(archive.try_read("tensors", extras), path, ": checkpoint has no extra tensors");
    for (auto& [name, t] : *parts.tensors) {
      at::Tensor stored;
      TORCH_CHECK(extras.try_read(name, stored, /*is_buffer=*/true), path, ": checkpoint has no tensor '", name, "'");
      TORCH_CHECK(stored.sizes() == t.sizes(), path, ": tensor '", name, "' has shape ", stored.sizes(),
                  ", expected ", t.sizes());
      at::NoGradGuard no_grad;
      t.copy_(stored);
    }
  }
  at::Tensor rng;
  if (archive.try_read("rng", rng, /*is_buffer=*/true)) {
    at::Generator generator = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(generator.mutex());
    generator.set_state(rng);
  }
  return stored.state;
}

CheckpointState read_checkpoint_state(const std::string& path) {
  torch::serialize::InputArchive archive;
  open_archive(archive, path);
  return read_state(archive, path).state;
}

CheckpointState load_model_weights(const std::string& path, torch::nn::Module& model) {
  torch::serialize::InputArchive archive;
  open_archive(archive, path);
  const CheckpointState state = read_state(archive, path).state;
  read_module(archive, "model", model, path);
  return state;
}

}  // namespace stal3d::trainers
