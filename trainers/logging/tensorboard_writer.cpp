#include "stal3d/trainers/logging/tensorboard_writer.h"

#include <c10/util/Exception.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "stal3d/common/crc32c.h"

namespace stal3d::trainers {
namespace {

// Protobuf wire types.
constexpr int kVarint = 0, kFixed64 = 1, kBytes = 2, kFixed32 = 5;

void put_varint(std::string& out, uint64_t v) {
  while (v >= 0x80) {
    out += static_cast<char>((v & 0x7f) | 0x80);
    v >>= 7;
  }
  out += static_cast<char>(v);
}

void put_key(std::string& out, int field, int wire_type) {
  put_varint(out, (static_cast<uint64_t>(field) << 3) | static_cast<uint64_t>(wire_type));
}

template <typename T>
void put_little_endian(std::string& out, T bits) {
  for (size_t i = 0; i < sizeof(T); ++i) out += static_cast<char>((bits >> (8 * i)) & 0xff);
}

void put_double(std::string& out, int field, double v) {
  put_key(out, field, kFixed64);
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  put_little_endian(out, bits);
}

void put_float(std::string& out, int field, float v) {
  put_key(out, field, kFixed32);
  uint32_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  put_little_endian(out, bits);
}

void put_int(std::string& out, int field, int64_t v) {
  put_key(out, field, kVarint);
  put_varint(out, static_cast<uint64_t>(v));  // two's complement, as protobuf's int64 / int32
}

void put_bytes(std::string& out, int field, const std::string& bytes) {
  put_key(out, field, kBytes);
  put_varint(out, bytes.size());
  out += bytes;
}

// Event { double wall_time = 1; int64 step = 2; oneof { string file_version = 3; Summary summary = 5; } }
std::string event(double wall_time, int64_t step) {
  std::string e;
  put_double(e, 1, wall_time);
  if (step != 0) put_int(e, 2, step);
  return e;
}

// Summary { repeated Value value = 1; }
// Value { string tag = 1; oneof { float simple_value = 2; Image image = 4; } }
std::string summary_of(const std::string& value) {
  std::string s;
  put_bytes(s, 1, value);
  return s;
}

std::string host_name() {
  std::array<char, 256> name{};
  if (::gethostname(name.data(), name.size() - 1) != 0) return "localhost";
  std::string h(name.data());
  for (char& c : h) {
    if (c == '/' || c == ' ') c = '_';
  }
  return h.empty() ? "localhost" : h;
}

}  // namespace

double wall_time_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string tfrecord_frame(const std::string& data) {
  std::string head;
  put_little_endian(head, static_cast<uint64_t>(data.size()));
  std::string out = head;
  put_little_endian(out, mask_crc32c(crc32c(head)));
  out += data;
  put_little_endian(out, mask_crc32c(crc32c(data)));
  return out;
}

TensorBoardWriter::TensorBoardWriter(const std::string& dir, double wall_time) {
  std::filesystem::create_directories(dir);
  const std::string base = dir + "/events.out.tfevents." + std::to_string(static_cast<int64_t>(wall_time)) + "." +
                           host_name() + "." + std::to_string(::getpid());
  // Two writers of one process in one second (a rebuilt mirror) must not share a file.
  path_ = base + ".stal3d";
  for (int k = 1; std::filesystem::exists(path_); ++k) path_ = base + "." + std::to_string(k) + ".stal3d";
  out_.open(path_, std::ios::binary | std::ios::trunc);
  TORCH_CHECK(out_.good(), "cannot create the TensorBoard event file '", path_, "': ", std::strerror(errno));
  std::string e = event(wall_time, 0);
  put_bytes(e, 3, "brain.Event:2");
  write_event(e);
}

void TensorBoardWriter::add_scalar(const std::string& tag, int64_t step, double value, double wall_time) {
  std::string v;
  put_bytes(v, 1, tag);
  put_float(v, 2, static_cast<float>(value));
  std::string e = event(wall_time, step);
  put_bytes(e, 5, summary_of(v));
  write_event(e);
}

void TensorBoardWriter::add_image(const std::string& tag, int64_t step, const std::string& png, int width,
                                  int height, double wall_time) {
  TORCH_CHECK(width > 0 && height > 0, "TensorBoard image '", tag, "': size ", width, " x ", height);
  // Image { int32 height = 1; int32 width = 2; int32 colorspace = 3 (3 = RGB); bytes encoded_image_string = 4; }
  std::string image;
  put_int(image, 1, height);
  put_int(image, 2, width);
  put_int(image, 3, 3);
  put_bytes(image, 4, png);
  std::string v;
  put_bytes(v, 1, tag);
  put_bytes(v, 4, image);
  std::string e = event(wall_time, step);
  put_bytes(e, 5, summary_of(v));
  write_event(e);
}

void TensorBoardWriter::write_event(const std::string& event) {
  out_ << tfrecord_frame(event) << std::flush;
  TORCH_CHECK(out_.good(), "writing the TensorBoard event file '", path_, "' failed: ", std::strerror(errno));
}

}  // namespace stal3d::trainers
