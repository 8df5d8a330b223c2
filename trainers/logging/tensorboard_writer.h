#pragma once
// TensorBoard event files without TensorFlow or protobuf: the few messages TensorBoard reads for
// scalars and images (Event, Summary, Summary.Value, Summary.Image) encoded by hand in protobuf's
// wire format, framed as TFRecords (length, masked CRC-32C of the length, data, masked CRC-32C of
// the data). A writer appends to one new file `events.out.tfevents.<unix s>.<host>.<pid>.stal3d`
// and flushes every record, so `tensorboard --logdir` follows a live run.

#include <cstdint>
#include <fstream>
#include <string>

namespace stal3d::trainers {

// Seconds since the Unix epoch, as TensorBoard's wall_time.
double wall_time_now();

class TensorBoardWriter {
 public:
  // Creates `dir` and a fresh event file in it (its first record names the file version).
  explicit TensorBoardWriter(const std::string& dir, double wall_time = wall_time_now());

  void add_scalar(const std::string& tag, int64_t step, double value, double wall_time = wall_time_now());
  // `png`: the bytes of a PNG file of `width` x `height` RGB pixels.
  void add_image(const std::string& tag, int64_t step, const std::string& png, int width, int height,
                 double wall_time = wall_time_now());

  const std::string& path() const { return path_; }

 private:
  void write_event(const std::string& event);

  std::string path_;
  std::ofstream out_;
};

// The TFRecord framing of one record (exposed for tests).
std::string tfrecord_frame(const std::string& data);

}  // namespace stal3d::trainers
