// PNG line charts: ticks, the font, series pixels (checked in the decoded PNG) and plot_metrics.
#include <gtest/gtest.h>
#include <stb_image.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/logging/metrics_plots.h"
#include "stal3d/viz/bitmap_font.h"
#include "stal3d/viz/line_plot.h"
#include "support.h"

namespace stal3d::test {
namespace {

namespace fs = std::filesystem;
using viz::PlotSeries;
using viz::Rgb;

struct Decoded {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
  Rgb at(int c, int r) const {
    const uint8_t* p = &rgb[(static_cast<size_t>(r) * width + c) * 3];
    return {p[0], p[1], p[2]};
  }
};

Decoded decode_png(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  const std::string bytes = s.str();
  Decoded d;
  int channels = 0;
  unsigned char* data = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(bytes.data()),
                                              static_cast<int>(bytes.size()), &d.width, &d.height, &channels, 3);
  EXPECT_NE(data, nullptr) << "cannot decode " << path;
  if (data) {
    d.rgb.assign(data, data + static_cast<size_t>(d.width) * d.height * 3);
    stbi_image_free(data);
  }
  return d;
}

// Whether `colour` appears within `radius` pixels of (c, r).
bool near_colour(const Decoded& d, double c, double r, Rgb colour, int radius = 1) {
  const int c0 = static_cast<int>(std::lround(c)), r0 = static_cast<int>(std::lround(r));
  for (int dr = -radius; dr <= radius; ++dr)
    for (int dc = -radius; dc <= radius; ++dc)
      if (c0 + dc >= 0 && r0 + dr >= 0 && c0 + dc < d.width && r0 + dr < d.height && d.at(c0 + dc, r0 + dr) == colour)
        return true;
  return false;
}

std::string temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("stal3d_plot_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

TEST(LinePlot, NiceTicks) {
  const auto unit = viz::nice_ticks(0, 1);
  ASSERT_EQ(unit.size(), 6u);
  for (size_t i = 0; i < unit.size(); ++i) EXPECT_NEAR(unit[i], 0.2 * i, 1e-12);
  for (auto [lo, hi] : {std::pair{3.0, 97.0}, {-0.013, 0.021}, {1e4, 3.3e5}, {0.5, 0.51}}) {
    const auto t = viz::nice_ticks(lo, hi);
    ASSERT_GE(t.size(), 3u) << lo << " " << hi;
    ASSERT_LE(t.size(), 11u) << lo << " " << hi;
    const double step = t[1] - t[0];
    const double mant = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
    EXPECT_TRUE(std::fabs(mant - 1) < 1e-6 || std::fabs(mant - 2) < 1e-6 || std::fabs(mant - 5) < 1e-6) << step;
    EXPECT_GE(t.front(), lo - 1e-9 * step);
    EXPECT_LE(t.back(), hi + 1e-9 * step);
    EXPECT_LT(t.front() - step, lo);  // no tick left out at either end
    EXPECT_GT(t.back() + step, hi);
  }
}

TEST(LinePlot, FontCoversDigitsLettersAndSigns) {
  const std::string chars = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ.-/_%";
  std::set<std::array<uint8_t, 7>> seen;
  for (char c : chars) {
    const auto g = viz::glyph(c);
    int ink = 0;
    for (uint8_t row : g) ink += __builtin_popcount(row);
    EXPECT_GT(ink, 0) << c;
    EXPECT_NE(g, viz::glyph('\x01')) << c << " is drawn as the unknown box";
    seen.insert(g);
  }
  EXPECT_EQ(seen.size(), chars.size()) << "two characters share a glyph";
  EXPECT_EQ(viz::glyph('a'), viz::glyph('A'));
  EXPECT_EQ(viz::text_width("ab", 2), 22);
}

TEST(LinePlot, SeriesAreDrawnWhereTheirPointsAre) {
  const std::string dir = temp_dir("series");
  const std::vector<PlotSeries> series = {{"loss/cls", {0, 10, 20, 30}, {1.0, 0.5, 0.25, 0.2}},
                                          {"loss/loc", {0, 10, 20, 30}, {2.0, 1.5, 1.0, 0.75}}};
  viz::LinePlotOptions o;
  o.width = 640;
  o.height = 400;
  o.title = "Loss terms";
  o.x_label = "step";
  o.y_label = "loss";
  const viz::LinePlot plot = viz::render_line_plot(series, o);
  ASSERT_EQ(plot.colours.size(), 2u);
  EXPECT_NE(plot.colours[0], plot.colours[1]);
  EXPECT_LE(plot.y_min, 0.2);
  EXPECT_GE(plot.y_max, 2.0);
  const std::string path = dir + "/loss.png";
  viz::write_line_plot(path, series, o);
  const Decoded d = decode_png(path);
  ASSERT_EQ(d.width, 640);
  ASSERT_EQ(d.height, 400);
  EXPECT_EQ(d.rgb, plot.image.pixels);  // the PNG holds exactly the rendered buffer
  EXPECT_EQ(d.at(0, 0), viz::kPlotBackground);
  for (size_t k = 0; k < series.size(); ++k) {
    const auto& s = series[k];
    for (size_t i = 0; i + 1 < s.x.size(); ++i) {
      // The middle of every segment carries the series colour.
      const auto a = plot.to_pixel(s.x[i], s.y[i]), b = plot.to_pixel(s.x[i + 1], s.y[i + 1]);
      EXPECT_TRUE(near_colour(d, (a[0] + b[0]) / 2, (a[1] + b[1]) / 2, plot.colours[k])) << s.name << " segment " << i;
    }
  }
  // Far from any line (inside the plot area, at the value 1.75 and x = 25) only grid or background.
  const auto empty = plot.to_pixel(25, 1.75);
  EXPECT_FALSE(near_colour(d, empty[0], empty[1], plot.colours[0], 3));
  EXPECT_FALSE(near_colour(d, empty[0], empty[1], plot.colours[1], 3));
  // Text is there: the title row has dark pixels in the middle of the image's top.
  int dark = 0;
  for (int r = 0; r < plot.top; ++r)
    for (int c = 0; c < d.width; ++c) dark += d.at(c, r)[0] < 100;
  EXPECT_GT(dark, 50);
  STAL3D_EXPECT_THROWS_WITH(viz::render_line_plot({{"bad", {1, 2}, {1}}}), "has 2 x and 1 y values");
  o.width = 60;
  STAL3D_EXPECT_THROWS_WITH(viz::render_line_plot(series, o), "leaves no room");
  fs::remove_all(dir);
}

// Twenty series (a grid of pilot runs beside a benchmark's seeds) get twenty colours: past the
// palette's eight, its colours come back darker, each series' own, and its line is drawn in it.
TEST(LinePlot, ManySeriesKeepDistinctColours) {
  std::vector<PlotSeries> series;
  for (int k = 0; k < 20; ++k) series.push_back({"run" + std::to_string(k), {0, 1}, {double(k), double(k)}});
  const viz::LinePlot plot = viz::render_line_plot(series);
  ASSERT_EQ(plot.colours.size(), 20u);
  for (size_t a = 0; a < 20; ++a)
    for (size_t b = a + 1; b < 20; ++b) EXPECT_NE(plot.colours[a], plot.colours[b]) << a << " and " << b;
  // The ninth is the first one's colour, darker.
  for (int c = 0; c < 3; ++c) EXPECT_LE(plot.colours[8][c], plot.colours[0][c]);
  const auto mid = plot.to_pixel(0.5, 9.0);
  EXPECT_EQ(plot.image.at(static_cast<int>(std::lround(mid[0])), static_cast<int>(std::lround(mid[1]))), plot.colours[9]);
}

TEST(LinePlot, PlotMetricsWritesOnePngPerCurveWithData) {
  const std::string dir = temp_dir("metrics");
  {
    trainers::MetricsLog log(dir + "/metrics.jsonl");
    for (int64_t step = 1; step <= 40; ++step)
      log.append({{"kind", "step"}, {"step", step}, {"epoch", step / 10}, {"lr", 0.001}, {"loss/cls", 1.0 / step},
                  {"loss/loc", 2.0 / std::sqrt(step)}});
    for (int64_t round = 0; round < 3; ++round)
      log.append({{"kind", "round"}, {"round", round}, {"pseudo/positive", 100 + 10 * round},
                  {"pseudo/ignored", 30 - 5 * round}});
    // No eval records: ap.png is skipped.
  }
  const auto written = trainers::plot_metrics(dir + "/metrics.jsonl", dir + "/plots");
  ASSERT_EQ(written.size(), 2u);
  EXPECT_EQ(fs::path(written[0]).filename(), "loss.png");
  EXPECT_EQ(fs::path(written[1]).filename(), "pseudo_labels.png");
  EXPECT_FALSE(fs::exists(dir + "/plots/ap.png"));
  for (const auto& p : written) {
    const Decoded d = decode_png(p);
    EXPECT_EQ(d.width, 960);
    EXPECT_EQ(d.height, 540);
  }
  fs::remove_all(dir);
}

TEST(LinePlot, PlotMetricsDrawsTheVerticalFitApartFromTheSizes) {
  const std::string dir = temp_dir("metrics_centre");
  {
    trainers::MetricsLog log(dir + "/metrics.jsonl");
    for (int64_t epoch = 2; epoch <= 6; epoch += 2)
      log.append({{"kind", "eval"}, {"epoch", epoch}, {"step", 10 * epoch}, {"round", epoch / 2},
                  {"centre/Car_abs_dz", 0.2 - 0.01 * epoch}, {"centre/Car_vertical_miss_share", 0.5 - 0.02 * epoch}});
  }
  const auto written = trainers::plot_metrics(dir + "/metrics.jsonl", dir + "/plots");
  ASSERT_EQ(written.size(), 1u) << "only the vertical fit has data (no ap/ or size/ values)";
  EXPECT_EQ(fs::path(written[0]).filename(), "centre_error.png");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace stal3d::test
