#pragma once
// A small RGB raster for bird's-eye-view pictures of LiDAR frames: points, rotated boxes, grids.

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace stal3d::viz {

using Rgb = std::array<uint8_t, 3>;

struct BevView {
  double x_min = 0, x_max = 70.4, y_min = -40, y_max = 40;  // metres, LiDAR frame
  double pixels_per_metre = 10;
};

class BevImage {
 public:
  // The image shows +x upwards and +y to the left, as seen from above with the car facing up.
  explicit BevImage(const BevView& view, Rgb background = {16, 16, 16});

  int width() const { return width_; }
  int height() const { return height_; }

  // Points [N, 3+]; colour by height between z_lo and z_hi.
  void draw_points(const at::Tensor& points, double z_lo = -2.5, double z_hi = 1.0);
  // Boxes [M, 7]: outline plus a heading tick.
  void draw_boxes(const at::Tensor& boxes, Rgb colour, int thickness = 1);
  void draw_line(double x0, double y0, double x1, double y1, Rgb colour, int thickness = 1);
  // A per-cell scalar map in [0, 1] over the metric rectangle [x_min, x_max] x [y_min, y_max]
  // (values [H, W]: row i spans y, column j spans x, as a BEV feature map [H = y cells, W = x cells]),
  // blended over the image with `alpha` in a black-red-yellow-white ramp.
  void draw_scalar_grid(const at::Tensor& values, double x_min, double x_max, double y_min, double y_max,
                        double alpha = 1.0);

  // Written atomically (temp file + rename).
  void save_png(const std::string& path) const;
  // Several images left to right in one PNG (heights may differ; the rest is background), with a
  // `gap` pixel separator.
  static void save_side_by_side(const std::vector<const BevImage*>& images, const std::string& path, int gap = 4);

 private:
  bool to_pixel(double x, double y, double* col, double* row) const;
  void put(int col, int row, Rgb colour);

  BevView view_;
  int width_ = 0, height_ = 0;
  std::vector<uint8_t> pixels_;
};

}  // namespace stal3d::viz
