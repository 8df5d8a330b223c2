#pragma once
// PNG line charts for training curves: several named series on shared axes with "nice" ticks, tick
// labels, title, axis labels and a legend, drawn with the built-in 5x7 font (stal3d/viz/bitmap_font.h).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace stal3d::viz {

using Rgb = std::array<uint8_t, 3>;

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;  // same length; non-finite points are skipped (the line breaks there)
};

struct LinePlotOptions {
  int width = 960, height = 540;
  std::string title, x_label, y_label;
  int text_scale = 2;          // font pixels per glyph pixel
  int line_thickness = 2;
  int max_marked_points = 60;  // series with at most this many points also get point markers
};

struct RgbImage {
  int width = 0, height = 0;
  std::vector<uint8_t> pixels;  // row-major RGB
  Rgb at(int col, int row) const;
  // Written atomically (temp file + rename).
  void save_png(const std::string& path) const;
};

struct LinePlot {
  RgbImage image;
  int left = 0, top = 0, right = 0, bottom = 0;  // plot area in pixels (right, bottom inclusive)
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  std::vector<Rgb> colours;  // per series
  // Pixel of a data point (col, row); may lie outside the plot area for points outside the ranges.
  std::array<double, 2> to_pixel(double x, double y) const;
};

constexpr Rgb kPlotBackground{255, 255, 255};

// Throws for mismatched x / y lengths or a canvas too small for the margins.
LinePlot render_line_plot(const std::vector<PlotSeries>& series, const LinePlotOptions& options = {});
void write_line_plot(const std::string& path, const std::vector<PlotSeries>& series,
                     const LinePlotOptions& options = {});

// Tick positions: multiples of 1, 2 or 5 x 10^k covering [lo, hi] with about `target` ticks.
std::vector<double> nice_ticks(double lo, double hi, int target = 6);


}  // namespace stal3d::viz
