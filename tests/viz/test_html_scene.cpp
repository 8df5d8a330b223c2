// The 3-D HTML page of a frame: base64 against RFC 4648's vectors; the page is self-contained
// (three.js and its licence inline, no outside reference) and carries exactly the scene it was
// given (decoded here with a separate base64 decoder); and, in a real headless Chromium, the page
// of a real KITTI frame renders: the script ran, the counts it shows match the files, the canvas
// is not blank and shows the boxes' colour. The screenshot is kept in artifacts/.

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <stb_image.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/viz/html_scene.h"
#include "support.h"
#include "test_files.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return fresh_temp_dir("stal3d_html_" + name); }

std::vector<uint8_t> unbase64(const std::string& text) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::vector<uint8_t> out;
  uint32_t acc = 0;
  int bits = 0;
  for (char c : text) {
    const int v = value(c);
    if (v < 0) continue;  // '=' padding
    acc = (acc << 6) | static_cast<uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<uint8_t>((acc >> bits) & 0xff));
    }
  }
  return out;
}

nlohmann::json scene_of(const std::string& page) {
  const std::string open = "window.STAL3D_SCENE = ";
  const size_t a = page.find(open);
  EXPECT_NE(a, std::string::npos);
  const size_t b = page.find(";\n</script>", a);
  return nlohmann::json::parse(page.substr(a + open.size(), b - a - open.size()));
}

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(HtmlScene, Base64MatchesRfc4648) {
  const std::vector<std::pair<std::string, std::string>> vectors = {
      {"", ""}, {"f", "Zg=="}, {"fo", "Zm8="}, {"foo", "Zm9v"}, {"foob", "Zm9vYg=="}, {"fooba", "Zm9vYmE="},
      {"foobar", "Zm9vYmFy"}};
  for (const auto& [plain, coded] : vectors) EXPECT_EQ(viz::base64(plain.data(), plain.size()), coded) << plain;
}

TEST(HtmlScene, ThePageIsSelfContainedAndCarriesTheScene) {
  viz::HtmlScene scene;
  scene.title = "frame </script><b>7";
  scene.points = at::tensor({1.234f, -2.0f, -1.6f, 0.5f,    //
                             40.0f, 10.5f, 0.25f, 1.0f,     //
                             500.0f, 0.0f, 0.0f, 0.2f,      // beyond the int16 centimetre range
                             -3.006f, 7.0f, 1.5f, 0.0f},
                            at::kFloat)
                     .reshape({4, 4});
  viz::HtmlBoxLayer gt;
  gt.name = "ground truth";
  gt.boxes = at::tensor({10.0f, 1.0f, -0.8f, 4.0f, 1.8f, 1.5f, 0.3f}, at::kFloat).reshape({1, 7});
  gt.classes = {"Car"};
  gt.colour = {60, 220, 60};
  viz::HtmlBoxLayer pred;
  pred.name = "predictions";
  pred.boxes = at::tensor({10.2f, 1.1f, -0.8f, 4.1f, 1.7f, 1.5f, 0.25f, 20.0f, 5.0f, -0.9f, 0.8f, 0.6f, 1.7f, -1.0f},
                          at::kFloat)
                   .reshape({2, 7});
  pred.classes = {"Car", "Pedestrian"};
  pred.scores = {0.91, 0.42};
  scene.layers = {gt, pred};
  viz::HtmlOverlay overlay;
  overlay.values = at::tensor({0.0f, 0.5f, 1.0f, 0.25f, 2.0f, -1.0f}, at::kFloat).reshape({2, 3});
  overlay.x_min = 0, overlay.x_max = 30, overlay.y_min = -10, overlay.y_max = 10;
  scene.overlay = overlay;

  const std::string page = viz::html_scene(scene);
  // Self-contained: every script inline, nothing fetched, the licence in the page.
  EXPECT_EQ(count(page, "<script"), 3u);
  EXPECT_EQ(count(page, "</script>"), 3u) << "the title must not close a script";
  EXPECT_EQ(count(page, "<script src"), 0u);
  EXPECT_EQ(count(page, "<link"), 0u);
  EXPECT_NE(page.find("Copyright \xc2\xa9 2010-2022 three.js authors"), std::string::npos);
  EXPECT_NE(page.find("REVISION"), std::string::npos) << "three.js itself";
  EXPECT_NE(page.find("frame &lt;/script&gt;&lt;b&gt;7"), std::string::npos) << "the title, escaped, in the panel";

  const nlohmann::json s = scene_of(page);
  EXPECT_EQ(s["title"], scene.title);
  EXPECT_EQ(s["points"]["count"], 3);
  EXPECT_EQ(s["points"]["dropped"], 1);
  const std::vector<uint8_t> xyz = unbase64(s["points"]["xyz_cm"]);
  ASSERT_EQ(xyz.size(), 3u * 3 * 2);
  auto cm = [&](size_t k) { return static_cast<int16_t>(xyz[2 * k] | (xyz[2 * k + 1] << 8)); };
  const std::vector<int> want = {123, -200, -160, 4000, 1050, 25, -301, 700, 150};
  for (size_t k = 0; k < want.size(); ++k) EXPECT_EQ(cm(k), want[k]) << k;
  // KITTI-style intensities in [0, 1] map to 0..255.
  EXPECT_EQ(unbase64(s["points"]["intensity"]), (std::vector<uint8_t>{127, 255, 0}));

  ASSERT_EQ(s["boxes"].size(), 2u);
  EXPECT_EQ(s["boxes"][0]["name"], "ground truth");
  EXPECT_EQ(s["boxes"][0]["colour"], nlohmann::json({60, 220, 60}));
  EXPECT_EQ(s["boxes"][1]["classes"], nlohmann::json({"Car", "Pedestrian"}));
  EXPECT_EQ(s["boxes"][1]["scores"], nlohmann::json({0.91, 0.42}));
  ASSERT_EQ(s["boxes"][1]["boxes"].size(), 2u);
  for (int k = 0; k < 7; ++k)
    EXPECT_NEAR(s["boxes"][1]["boxes"][1][k].get<double>(), pred.boxes[1][k].item<double>(), 1e-4) << k;
  EXPECT_NE(page.find("<td>Pedestrian</td><td>0.420</td>"), std::string::npos) << "the box table";

  EXPECT_EQ(s["overlay"]["width"], 3);
  EXPECT_EQ(s["overlay"]["height"], 2);
  EXPECT_EQ(unbase64(s["overlay"]["values"]), (std::vector<uint8_t>{0, 128, 255, 64, 255, 0}));  // clamped to [0, 1]
  // The view looks at the boxes.
  EXPECT_NEAR(s["target"][0].get<double>(), (10.0 + 10.2 + 20) / 3, 1e-3);

  STAL3D_EXPECT_THROWS_WITH(viz::html_scene(viz::HtmlScene{"x", at::zeros({3, 2}), {}, {}}),
                            "points must be [N, 3+]");
  viz::HtmlScene bad = scene;
  bad.layers[1].scores = {0.5};
  STAL3D_EXPECT_THROWS_WITH(viz::html_scene(bad), "layer 'predictions': 1 scores for 2 boxes");
}

std::string run(const std::string& cmd) {
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (pipe == nullptr) return "";
  std::string text;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) text.append(buf, n);
  ::pclose(pipe);
  return text;
}

TEST(HtmlScene, ARealKittiFrameRendersInHeadlessChromium) {
  const std::string chromium = "/usr/bin/chromium";
  if (!fs::exists(chromium)) GTEST_SKIP() << "needs Debian's chromium (scripts/test.sh installs it)";
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  const std::string root = real_data("kitti_object/training/");
  const at::Tensor points = io::load_points_bin(root + "velodyne/000001.bin", 4);
  const data::KittiCalib calib = data::load_kitti_calib(root + "calib/000001.txt");
  std::vector<float> flat;
  std::vector<std::string> classes;
  for (const data::KittiObject& o : data::load_kitti_objects(root + "label_2/000001.txt")) {
    if (o.type == "DontCare") continue;
    for (double v : data::camera_box_to_lidar(o.camera_box(), calib)) flat.push_back(static_cast<float>(v));
    classes.push_back(o.type);
  }
  ASSERT_FALSE(classes.empty());
  viz::HtmlScene scene;
  scene.title = "KITTI 000001";
  scene.points = points;
  viz::HtmlBoxLayer gt;
  gt.name = "ground truth";
  gt.boxes = at::tensor(flat, at::kFloat).reshape({-1, 7});
  gt.classes = classes;
  gt.colour = {60, 220, 60};
  scene.layers = {gt};
  const std::string dir = fresh_dir("chromium");
  const std::string page = dir + "/frame.html";
  viz::write_html_scene(scene, page);
  EXPECT_LT(fs::file_size(page), 5u << 20) << "a full KITTI frame stays under 5 MB";

  // Root needs --no-sandbox; SwiftShader gives WebGL without a GPU; the virtual time budget lets
  // the page's scripts finish before the DOM is dumped or the screenshot taken.
  const std::string flags = " --headless --no-sandbox --disable-dev-shm-usage --enable-unsafe-swiftshader "
                            "--use-angle=swiftshader --virtual-time-budget=15000 --user-data-dir='" + dir +
                            "/profile' ";
  const std::string dom = run(chromium + flags + "--dump-dom 'file://" + page + "' 2>/dev/null");
  ASSERT_NE(dom.find("data-ready=\"1\""), std::string::npos) << "the viewer did not finish: " << dom.substr(0, 2000);
  EXPECT_NE(dom.find("id=\"count-points\">" + std::to_string(points.size(0)) + "<"), std::string::npos);
  EXPECT_NE(dom.find("id=\"count-boxes-0\">" + std::to_string(classes.size()) + "<"), std::string::npos);

  fs::create_directories("artifacts");
  const std::string shot = fs::absolute("artifacts/html_viewer_kitti_000001.png").string();
  fs::remove(shot);
  run(chromium + flags + "--window-size=1280,800 --screenshot='" + shot + "' 'file://" + page + "' 2>/dev/null");
  ASSERT_TRUE(fs::exists(shot)) << "no screenshot";
  int w = 0, h = 0, c = 0;
  unsigned char* px = stbi_load(shot.c_str(), &w, &h, &c, 3);
  ASSERT_NE(px, nullptr);
  // Outside the panel (top left), count lit pixels and pixels of the boxes' green.
  int64_t lit = 0, green = 0, total = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (x < 420 && y < 300) continue;
      const unsigned char* p = px + 3 * (static_cast<size_t>(y) * w + x);
      ++total;
      lit += p[0] + p[1] + p[2] > 120;
      green += p[1] > 150 && p[0] < 120 && p[2] < 120;
    }
  }
  stbi_image_free(px);
  EXPECT_GT(static_cast<double>(lit) / static_cast<double>(total), 0.01) << "the canvas looks blank";
  EXPECT_GT(green, 30) << "no box outline on the canvas";
}

}  // namespace
}  // namespace stal3d::test
