#include "stal3d/viz/line_plot.h"

#include <c10/util/Exception.h>
#include <stb_image_write.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "stal3d/common/atomic_file.h"
#include "stal3d/viz/bitmap_font.h"

namespace stal3d::viz {
namespace {

constexpr Rgb kInk{30, 30, 30};
constexpr Rgb kGrid{225, 225, 225};
// Distinguishable on white (a colour-blind friendly palette, then darker repeats).
constexpr Rgb kPalette[] = {{0, 114, 178},  {213, 94, 0},  {0, 158, 115}, {204, 121, 167},
                            {230, 159, 0},  {86, 180, 233}, {120, 120, 120}, {160, 40, 40}};

constexpr size_t kPaletteSize = sizeof kPalette / sizeof kPalette[0];

// Past the palette, its colours again at 60 % of their brightness for each round through it.
Rgb series_colour(size_t k) {
  const double f = std::pow(0.6, static_cast<double>(k / kPaletteSize));
  const Rgb& c = kPalette[k % kPaletteSize];
  return {static_cast<uint8_t>(c[0] * f), static_cast<uint8_t>(c[1] * f), static_cast<uint8_t>(c[2] * f)};
}

class Canvas {
 public:
  explicit Canvas(RgbImage& img) : img_(img) {}
  void put(int c, int r, Rgb colour) {
    if (c < 0 || r < 0 || c >= img_.width || r >= img_.height) return;
    uint8_t* p = &img_.pixels[(static_cast<size_t>(r) * img_.width + c) * 3];
    p[0] = colour[0];
    p[1] = colour[1];
    p[2] = colour[2];
  }
  void rect(int c0, int r0, int c1, int r1, Rgb colour) {
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) put(c, r, colour);
  }
  void text(const std::string& s, int c, int r, int scale, Rgb colour) {
    for (size_t i = 0; i < s.size(); ++i) {
      const auto rows = glyph(s[i]);
      const int gc = c + static_cast<int>(i) * kGlyphAdvance * scale;
      for (int y = 0; y < kGlyphHeight; ++y)
        for (int x = 0; x < kGlyphWidth; ++x)
          if (rows[y] & (1u << (kGlyphWidth - 1 - x))) rect(gc + x * scale, r + y * scale, gc + (x + 1) * scale - 1,
                                                            r + (y + 1) * scale - 1, colour);
    }
  }
  // Text rotated by 90 degrees counter-clockwise (reads bottom to top), top-left corner at (c, r).
  void text_up(const std::string& s, int c, int r, int scale, Rgb colour) {
    const int len = text_width(s, scale);
    for (size_t i = 0; i < s.size(); ++i) {
      const auto rows = glyph(s[i]);
      for (int y = 0; y < kGlyphHeight; ++y)
        for (int x = 0; x < kGlyphWidth; ++x) {
          if (!(rows[y] & (1u << (kGlyphWidth - 1 - x)))) continue;
          const int along = static_cast<int>(i) * kGlyphAdvance * scale + x * scale;  // along the text
          const int across = y * scale;
          rect(c + across, r + len - along - scale, c + across + scale - 1, r + len - along - 1, colour);
        }
    }
  }
  // Clipped to [c_lo, c_hi] x [r_lo, r_hi].
  void line(double c0, double r0, double c1, double r1, Rgb colour, int thickness, int c_lo, int r_lo, int c_hi,
            int r_hi) {
    const int steps = static_cast<int>(std::ceil(std::max(std::fabs(c1 - c0), std::fabs(r1 - r0)))) + 1;
    const int lo = -(thickness - 1) / 2, hi = thickness / 2;
    for (int s = 0; s <= steps; ++s) {
      const double t = static_cast<double>(s) / steps;
      const int c = static_cast<int>(std::lround(c0 + t * (c1 - c0)));
      const int r = static_cast<int>(std::lround(r0 + t * (r1 - r0)));
      for (int dr = lo; dr <= hi; ++dr)
        for (int dc = lo; dc <= hi; ++dc)
          if (c + dc >= c_lo && c + dc <= c_hi && r + dr >= r_lo && r + dr <= r_hi) put(c + dc, r + dr, colour);
    }
  }

 private:
  RgbImage& img_;
};

// Tick label with as many decimals as the tick step needs.
std::string tick_label(double v, double step) {
  char buf[32];
  const double a = std::max(std::fabs(v), std::fabs(step));
  if (a >= 1e6 || step < 1e-4) {
    std::snprintf(buf, sizeof buf, "%.2g", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(buf, sizeof buf, "%.*f", decimals, std::fabs(v) < step * 1e-9 ? 0.0 : v);
  }
  return buf;
}

void range_of(const std::vector<PlotSeries>& series, bool use_x, double* lo, double* hi) {
  *lo = std::numeric_limits<double>::infinity();
  *hi = -std::numeric_limits<double>::infinity();
  for (const PlotSeries& s : series)
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      const double v = use_x ? s.x[i] : s.y[i];
      *lo = std::min(*lo, v);
      *hi = std::max(*hi, v);
    }
  if (!std::isfinite(*lo)) {
    *lo = 0;
    *hi = 1;
  } else if (*hi - *lo <= std::fabs(*hi) * 1e-12) {
    const double pad = std::max(0.5, std::fabs(*hi) * 0.1);
    *lo -= pad;
    *hi += pad;
  } else if (!use_x) {
    const double pad = (*hi - *lo) * 0.05;
    *lo -= pad;
    *hi += pad;
  }
}

}  // namespace

Rgb RgbImage::at(int col, int row) const {
  TORCH_CHECK(col >= 0 && row >= 0 && col < width && row < height, "RgbImage::at: (", col, ", ", row,
              ") outside the ", width, " x ", height, " image");
  const uint8_t* p = &pixels[(static_cast<size_t>(row) * width + col) * 3];
  return {p[0], p[1], p[2]};
}

void RgbImage::save_png(const std::string& path) const {
  std::string encoded;
  auto sink = [](void* context, void* data, int size) {
    static_cast<std::string*>(context)->append(static_cast<const char*>(data), size);
  };
  const int ok = stbi_write_png_to_func(sink, &encoded, width, height, 3, pixels.data(), width * 3);
  TORCH_CHECK(ok != 0, "PNG encoding failed for '", path, "'");
  write_file_atomic(path, encoded);
}

std::array<double, 2> LinePlot::to_pixel(double x, double y) const {
  return {left + (x - x_min) / (x_max - x_min) * (right - left), bottom - (y - y_min) / (y_max - y_min) * (bottom - top)};
}

std::vector<double> nice_ticks(double lo, double hi, int target) {
  TORCH_CHECK(std::isfinite(lo) && std::isfinite(hi) && hi > lo && target >= 2, "nice_ticks: expected finite lo < hi, got ",
              lo, " and ", hi);
  const double raw = (hi - lo) / (target - 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> ticks;
  for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + step * 1e-9; k += 1) ticks.push_back(k * step);
  return ticks;
}

LinePlot render_line_plot(const std::vector<PlotSeries>& series, const LinePlotOptions& o) {
  for (const PlotSeries& s : series)
    TORCH_CHECK(s.x.size() == s.y.size(), "render_line_plot: series '", s.name, "' has ", s.x.size(), " x and ",
                s.y.size(), " y values");
  TORCH_CHECK(o.text_scale >= 1 && o.line_thickness >= 1, "render_line_plot: text_scale and line_thickness must be >= 1");
  LinePlot p;
  range_of(series, true, &p.x_min, &p.x_max);
  range_of(series, false, &p.y_min, &p.y_max);
  const std::vector<double> xt = nice_ticks(p.x_min, p.x_max), yt = nice_ticks(p.y_min, p.y_max);
  const double x_step = xt.size() > 1 ? xt[1] - xt[0] : 1, y_step = yt.size() > 1 ? yt[1] - yt[0] : 1;

  const int s = o.text_scale, th = text_height(s), pad = 4 * s;
  int y_label_w = 0, legend_w = 0;
  for (double v : yt) y_label_w = std::max(y_label_w, text_width(tick_label(v, y_step), s));
  for (const PlotSeries& ser : series) legend_w = std::max(legend_w, text_width(ser.name, s));
  const int swatch = 6 * s;
  p.left = pad + (o.y_label.empty() ? 0 : th + pad) + y_label_w + pad;
  p.top = pad + (o.title.empty() ? 0 : text_height(s + 1) + pad) + th / 2;
  p.right = o.width - 1 - pad - (series.empty() ? 0 : swatch + pad + legend_w + pad);
  p.bottom = o.height - 1 - pad - (o.x_label.empty() ? 0 : th + pad) - th - pad;
  TORCH_CHECK(p.right - p.left >= 20 && p.bottom - p.top >= 20, "render_line_plot: a ", o.width, " x ", o.height,
              " canvas leaves no room for the plot area (", p.right - p.left, " x ", p.bottom - p.top, ")");

  p.image.width = o.width;
  p.image.height = o.height;
  p.image.pixels.assign(static_cast<size_t>(o.width) * o.height * 3, 0);
  Canvas cv(p.image);
  cv.rect(0, 0, o.width - 1, o.height - 1, kPlotBackground);

  // Grid and tick labels, then the axes on top.
  for (double v : xt) {
    const int c = static_cast<int>(std::lround(p.to_pixel(v, p.y_min)[0]));
    cv.rect(c, p.top, c, p.bottom, kGrid);
    const std::string label = tick_label(v, x_step);
    cv.text(label, c - text_width(label, s) / 2, p.bottom + pad, s, kInk);
  }
  for (double v : yt) {
    const int r = static_cast<int>(std::lround(p.to_pixel(p.x_min, v)[1]));
    cv.rect(p.left, r, p.right, r, kGrid);
    const std::string label = tick_label(v, y_step);
    cv.text(label, p.left - pad - text_width(label, s), r - th / 2, s, kInk);
  }
  cv.rect(p.left, p.top, p.left, p.bottom, kInk);
  cv.rect(p.left, p.bottom, p.right, p.bottom, kInk);
  if (!o.title.empty()) cv.text(o.title, (o.width - text_width(o.title, s + 1)) / 2, pad, s + 1, kInk);
  if (!o.x_label.empty())
    cv.text(o.x_label, (p.left + p.right - text_width(o.x_label, s)) / 2, o.height - pad - th, s, kInk);
  if (!o.y_label.empty())
    cv.text_up(o.y_label, pad, (p.top + p.bottom - text_width(o.y_label, s)) / 2, s, kInk);

  // Series: line segments between consecutive finite points, markers when there are few points.
  const int marker = std::max(2, o.line_thickness + 1);
  for (size_t k = 0; k < series.size(); ++k) {
    const Rgb colour = series_colour(k);
    p.colours.push_back(colour);
    const PlotSeries& ser = series[k];
    bool have_prev = false;
    std::array<double, 2> prev{};
    const bool mark = static_cast<int>(ser.x.size()) <= o.max_marked_points;
    for (size_t i = 0; i < ser.x.size(); ++i) {
      if (!std::isfinite(ser.x[i]) || !std::isfinite(ser.y[i])) {
        have_prev = false;
        continue;
      }
      const auto px = p.to_pixel(ser.x[i], ser.y[i]);
      if (have_prev)
        cv.line(prev[0], prev[1], px[0], px[1], colour, o.line_thickness, p.left + 1, p.top, p.right, p.bottom - 1);
      if (mark) {
        const int c = static_cast<int>(std::lround(px[0])), r = static_cast<int>(std::lround(px[1]));
        cv.rect(std::max(c - marker, p.left + 1), std::max(r - marker, p.top), std::min(c + marker, p.right),
                std::min(r + marker, p.bottom - 1), colour);
      }
      prev = px;
      have_prev = true;
    }
    // Legend entry: a swatch and the name, right of the plot area.
    const int lr = p.top + static_cast<int>(k) * (th + pad);
    const int lc = p.right + pad;
    cv.rect(lc, lr + th / 2 - s, lc + swatch - 1, lr + th / 2 + s - 1, colour);
    cv.text(ser.name, lc + swatch + pad, lr, s, kInk);
  }
  return p;
}

void write_line_plot(const std::string& path, const std::vector<PlotSeries>& series, const LinePlotOptions& options) {
  render_line_plot(series, options).image.save_png(path);
}

}  // namespace stal3d::viz
