// TensorBoard event files: CRC-32C against the published vectors, the writer read back by an
// independent Python reader (tags, steps, values, images, both CRCs), the mapping from metrics
// records to scalars, and a rebuilt mirror that holds exactly the records it was given.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "stal3d/common/crc32c.h"
#include "stal3d/trainers/logging/tensorboard_mirror.h"
#include "stal3d/trainers/logging/tensorboard_writer.h"
#include "stal3d/viz/bev_image.h"
#include "support.h"
#include "test_files.h"
#include "trainers/tensorboard_reader.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return fresh_temp_dir("stal3d_tb_" + name); }
std::string read_bytes(const std::string& path) { return read_file_bytes(path); }

TEST(Crc32c, MatchesThePublishedVectors) {
  // RFC 3720 (iSCSI) appendix B.4 and the usual "123456789" check value.
  EXPECT_EQ(crc32c("123456789"), 0xE3069283u);
  EXPECT_EQ(crc32c(std::string(32, '\0')), 0x8A9136AAu);
  EXPECT_EQ(crc32c(std::string(32, '\xff')), 0x62A8AB43u);
  std::string ascending(32, '\0');
  for (int i = 0; i < 32; ++i) ascending[i] = static_cast<char>(i);
  EXPECT_EQ(crc32c(ascending), 0x46DD794Eu);
  // Continuing a CRC over a second piece equals the CRC of the whole.
  EXPECT_EQ(crc32c(ascending.data() + 10, 22, crc32c(ascending.data(), 10)), crc32c(ascending));
  // The fast path equals the byte table at every length and alignment.
  std::string bytes(1000, '\0');
  uint32_t x = 12345;
  for (char& c : bytes) c = static_cast<char>((x = x * 1103515245u + 12345u) >> 24);
  for (size_t begin : {0, 1, 3, 7}) {
    for (size_t n : {0, 1, 7, 8, 9, 63, 64, 65, 990}) {
      EXPECT_EQ(crc32c(bytes.data() + begin, n), crc32c_bytewise(bytes.data() + begin, n)) << begin << " " << n;
    }
  }
  EXPECT_EQ(crc32c_bytewise("123456789", 9), 0xE3069283u);
}

TEST(TensorBoardWriter, AnIndependentReaderSeesTheScalarsAndImages) {
  if (!have_python3()) GTEST_SKIP() << "/usr/bin/python3 is needed for the independent reader";
  const std::string dir = fresh_dir("writer");
  viz::BevView view;
  view.x_min = 0, view.x_max = 4, view.y_min = -3, view.y_max = 3, view.pixels_per_metre = 10;
  viz::BevImage picture(view);
  picture.save_png(dir + "/picture.png");
  const std::string png = read_bytes(dir + "/picture.png");
  std::string path;
  {
    trainers::TensorBoardWriter w(dir, 1.7e9);
    path = w.path();
    for (int64_t step = 1; step <= 5; ++step) {
      w.add_scalar("loss/cls", step, 1.0 / static_cast<double>(step), 1.7e9 + static_cast<double>(step));
      w.add_scalar("ap/Car_3d_moderate_r40", step * 100, 10.0 * static_cast<double>(step));
    }
    w.add_scalar("step/lr", (int64_t{1} << 40), -2.5e-4);  // a large step, a negative value
    w.add_image("eval/bev", 7, png, picture.width(), picture.height());
  }
  EXPECT_NE(fs::path(path).filename().string().find("events.out.tfevents.1700000000."), std::string::npos) << path;
  const std::optional<nlohmann::json> events = read_tfevents(path);
  ASSERT_TRUE(events) << "the reader refused " << path;
  EXPECT_EQ((*events)["file_version"], "brain.Event:2");

  const auto cls = scalar_series(*events, "loss/cls");
  ASSERT_EQ(cls.size(), 5u);
  for (int64_t k = 0; k < 5; ++k) {
    EXPECT_EQ(cls[k].first, k + 1);
    EXPECT_EQ(cls[k].second, static_cast<double>(static_cast<float>(1.0 / static_cast<double>(k + 1))));
  }
  EXPECT_EQ((*events)["scalars"][0]["wall_time"].get<double>(), 1.7e9 + 1);
  const auto ap = scalar_series(*events, "ap/Car_3d_moderate_r40");
  ASSERT_EQ(ap.size(), 5u);
  EXPECT_EQ(ap[4], (std::pair<int64_t, double>{500, 50.0}));
  const auto lr = scalar_series(*events, "step/lr");
  ASSERT_EQ(lr.size(), 1u);
  EXPECT_EQ(lr[0].first, int64_t{1} << 40);
  EXPECT_EQ(lr[0].second, static_cast<double>(-2.5e-4f));

  ASSERT_EQ((*events)["images"].size(), 1u);
  const nlohmann::json& im = (*events)["images"][0];
  EXPECT_EQ(im["tag"], "eval/bev");
  EXPECT_EQ(im["step"], 7);
  EXPECT_EQ(im["width"], picture.width());
  EXPECT_EQ(im["height"], picture.height());
  EXPECT_EQ(im["colorspace"], 3);
  EXPECT_EQ(im["bytes"], static_cast<int64_t>(png.size()));
  EXPECT_TRUE(im["is_png"].get<bool>());

  // The reader checks the CRCs: one changed byte in a record's data is refused.
  std::string bytes = read_bytes(path);
  bytes[bytes.size() / 2] ^= 0x01;
  const std::string broken = dir + "/events.out.tfevents.broken";
  std::ofstream(broken, std::ios::binary) << bytes;
  int status = 0;
  EXPECT_FALSE(read_tfevents(broken, &status));
  EXPECT_NE(status, 0);
}

TEST(TensorBoardWriter, FramingIsLengthCrcDataCrc) {
  const std::string framed = trainers::tfrecord_frame("abc");
  ASSERT_EQ(framed.size(), 8u + 4 + 3 + 4);
  EXPECT_EQ(framed.substr(0, 8), std::string("\x03\0\0\0\0\0\0\0", 8));
  auto u32 = [&](size_t at) {
    uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(framed[at + i]);
    return v;
  };
  EXPECT_EQ(u32(8), mask_crc32c(crc32c(framed.substr(0, 8))));
  EXPECT_EQ(framed.substr(12, 3), "abc");
  EXPECT_EQ(u32(15), mask_crc32c(crc32c("abc")));
  EXPECT_NE(mask_crc32c(0x12345678u), 0x12345678u);
}

TEST(TensorBoardMirror, RecordsBecomeScalarsUnderTheirNames) {
  const nlohmann::json step = {{"kind", "step"}, {"step", 12},          {"epoch", 1},          {"stage", "adapt"},
                               {"lr", 0.001},    {"clipped", true},     {"loss/src/cls", 0.5}, {"wall_time", 1.0},
                               {"loss/nan", nullptr}, {"ap", {{"Car", 1}}}};
  const auto scalars = trainers::tensorboard_scalars(step);
  const std::vector<std::pair<std::string, double>> expected = {
      {"step/clipped", 1.0}, {"loss/src/cls", 0.5}, {"step/lr", 0.001}};
  auto sorted = scalars;
  std::sort(sorted.begin(), sorted.end());
  auto want = expected;
  std::sort(want.begin(), want.end());
  EXPECT_EQ(sorted, want);
  EXPECT_TRUE(trainers::tensorboard_scalars({{"kind", "eval"}, {"ap/x", 1.0}}).empty()) << "no step, no scalars";
  const auto round = trainers::tensorboard_scalars({{"kind", "round"}, {"step", 3}, {"round", 1}, {"pseudo/positive", 9}});
  EXPECT_EQ(round, (std::vector<std::pair<std::string, double>>{{"pseudo/positive", 9.0}}));
}

TEST(TensorBoardMirror, PngSizeComesFromTheHeaderAndRefusesOtherFiles) {
  const std::string dir = fresh_dir("png");
  viz::BevView view;
  view.x_min = 0, view.x_max = 2, view.y_min = -1.5, view.y_max = 1.5, view.pixels_per_metre = 10;
  viz::BevImage picture(view);
  picture.save_png(dir + "/p.png");
  EXPECT_EQ(trainers::png_size(read_bytes(dir + "/p.png"), "p.png"),
            (std::pair<int, int>{picture.width(), picture.height()}));
  STAL3D_EXPECT_THROWS_WITH(trainers::png_size("GIF89a and more bytes here.", "x.gif"), "x.gif: not a PNG file");
}

TEST(TensorBoardMirror, RebuildKeepsExactlyTheGivenRecords) {
  if (!have_python3()) GTEST_SKIP() << "/usr/bin/python3 is needed for the independent reader";
  const std::string run = fresh_dir("mirror");
  viz::BevView view;
  view.x_min = 0, view.x_max = 2, view.y_min = -1, view.y_max = 1, view.pixels_per_metre = 10;
  viz::BevImage(view).save_png(run + "/bev.png");
  std::vector<nlohmann::json> records;
  for (int64_t s = 1; s <= 6; ++s) records.push_back({{"kind", "step"}, {"step", s}, {"loss/total", 10.0 - s}});
  records.push_back({{"kind", "eval"}, {"step", 6}, {"ap/Car_3d_moderate_r40", 42.0}, {"image", "bev.png"}});

  trainers::TensorBoardMirror mirror(run + "/tensorboard", run);
  for (const nlohmann::json& r : records) mirror.add(r);
  // A resume to step 3: the later records go, and the event files hold steps 1..3 once each.
  mirror.rebuild({records.begin(), records.begin() + 3});
  mirror.add({{"kind", "step"}, {"step", 4}, {"loss/total", 100.0}});
  const std::vector<std::string> files = event_files(run + "/tensorboard");
  ASSERT_EQ(files.size(), 1u) << "the rebuilt mirror replaces the old file";
  const std::optional<nlohmann::json> events = read_tfevents(files[0]);
  ASSERT_TRUE(events);
  EXPECT_EQ(scalar_series(*events, "loss/total"),
            (std::vector<std::pair<int64_t, double>>{{1, 9.0}, {2, 8.0}, {3, 7.0}, {4, 100.0}}));
  EXPECT_TRUE((*events)["images"].empty());

  mirror.rebuild(records);
  const std::optional<nlohmann::json> all = read_tfevents(event_files(run + "/tensorboard").at(0));
  ASSERT_TRUE(all);
  ASSERT_EQ((*all)["images"].size(), 1u);
  EXPECT_EQ((*all)["images"][0]["tag"], "eval/bev");
  EXPECT_EQ(scalar_series(*all, "ap/Car_3d_moderate_r40"), (std::vector<std::pair<int64_t, double>>{{6, 42.0}}));
}

}  // namespace
}  // namespace stal3d::test
