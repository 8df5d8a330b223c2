#include "stal3d/viz/bev_image.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <stb_image_write.h>

#include <algorithm>
#include <cmath>

#include "stal3d/common/atomic_file.h"

namespace stal3d::viz {

BevImage::BevImage(const BevView& view, Rgb background) : view_(view) {
  TORCH_CHECK(view.x_max > view.x_min && view.y_max > view.y_min && view.pixels_per_metre > 0,
              "BevView must have x_max > x_min, y_max > y_min and pixels_per_metre > 0");
  width_ = static_cast<int>(std::ceil((view.y_max - view.y_min) * view.pixels_per_metre));
  height_ = static_cast<int>(std::ceil((view.x_max - view.x_min) * view.pixels_per_metre));
  TORCH_CHECK(width_ > 0 && height_ > 0 && int64_t(width_) * height_ <= (int64_t(1) << 28),
              "BevView gives an image of ", width_, " x ", height_, " pixels");
  pixels_.resize(static_cast<size_t>(width_) * height_ * 3);
  for (size_t i = 0; i < pixels_.size(); i += 3) {
    pixels_[i] = background[0];
    pixels_[i + 1] = background[1];
    pixels_[i + 2] = background[2];
  }
}

bool BevImage::to_pixel(double x, double y, double* col, double* row) const {
  *col = (view_.y_max - y) * view_.pixels_per_metre;
  *row = (view_.x_max - x) * view_.pixels_per_metre;
  return *col >= 0 && *col < width_ && *row >= 0 && *row < height_;
}

void BevImage::put(int col, int row, Rgb colour) {
  if (col < 0 || col >= width_ || row < 0 || row >= height_) return;
  uint8_t* p = &pixels_[(static_cast<size_t>(row) * width_ + col) * 3];
  p[0] = colour[0];
  p[1] = colour[1];
  p[2] = colour[2];
}

void BevImage::draw_points(const at::Tensor& points, double z_lo, double z_hi) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "draw_points: points must be [N, 3+], got ",
              points.sizes());
  const at::Tensor p = points.to(at::kDouble).contiguous();
  const double* d = p.data_ptr<double>();
  const int64_t c = p.size(1);
  for (int64_t i = 0; i < p.size(0); ++i) {
    double col, row;
    if (!to_pixel(d[i * c], d[i * c + 1], &col, &row)) continue;
    const double t = std::clamp((d[i * c + 2] - z_lo) / (z_hi - z_lo), 0.0, 1.0);
    // Low points blue-grey, high points warm: the ground recedes and objects stand out.
    const Rgb colour{static_cast<uint8_t>(90 + 165 * t), static_cast<uint8_t>(110 + 110 * t),
                     static_cast<uint8_t>(160 - 120 * t)};
    put(static_cast<int>(col), static_cast<int>(row), colour);
  }
}

void BevImage::draw_scalar_grid(const at::Tensor& values, double x_min, double x_max, double y_min, double y_max,
                                double alpha) {
  TORCH_CHECK(values.dim() == 2 && values.size(0) > 0 && values.size(1) > 0,
              "draw_scalar_grid: values must be [H, W], got ", values.sizes());
  TORCH_CHECK(x_max > x_min && y_max > y_min, "draw_scalar_grid: empty metric rectangle");
  const at::Tensor v = values.to(at::kDouble).contiguous();
  const int64_t h = v.size(0), w = v.size(1);
  const double* d = v.data_ptr<double>();
  for (int row = 0; row < height_; ++row) {
    for (int col = 0; col < width_; ++col) {
      // The inverse of to_pixel at the pixel centre.
      const double y = view_.y_max - (col + 0.5) / view_.pixels_per_metre;
      const double x = view_.x_max - (row + 0.5) / view_.pixels_per_metre;
      if (x < x_min || x >= x_max || y < y_min || y >= y_max) continue;
      const int64_t j = std::min<int64_t>(w - 1, static_cast<int64_t>((x - x_min) / (x_max - x_min) * w));
      const int64_t i = std::min<int64_t>(h - 1, static_cast<int64_t>((y - y_min) / (y_max - y_min) * h));
      const double t = std::clamp(d[i * w + j], 0.0, 1.0);
      const double ramp[3] = {std::min(1.0, 3 * t), std::clamp(3 * t - 1, 0.0, 1.0), std::clamp(3 * t - 2, 0.0, 1.0)};
      uint8_t* p = &pixels_[(static_cast<size_t>(row) * width_ + col) * 3];
      for (int c = 0; c < 3; ++c) p[c] = static_cast<uint8_t>((1 - alpha) * p[c] + alpha * 255.0 * ramp[c]);
    }
  }
}

void BevImage::draw_line(double x0, double y0, double x1, double y1, Rgb colour, int thickness) {
  double c0, r0, c1, r1;
  to_pixel(x0, y0, &c0, &r0);
  to_pixel(x1, y1, &c1, &r1);
  const int steps = static_cast<int>(std::ceil(std::max(std::fabs(c1 - c0), std::fabs(r1 - r0)))) + 1;
  const int half = thickness / 2;
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    const int c = static_cast<int>(std::lround(c0 + t * (c1 - c0)));
    const int r = static_cast<int>(std::lround(r0 + t * (r1 - r0)));
    for (int dr = -half; dr <= half; ++dr)
      for (int dc = -half; dc <= half; ++dc) put(c + dc, r + dr, colour);
  }
}

void BevImage::draw_boxes(const at::Tensor& boxes, Rgb colour, int thickness) {
  TORCH_CHECK(boxes.dim() == 2 && boxes.size(1) >= 7, "draw_boxes: boxes must be [M, 7+], got ",
              boxes.sizes());
  const at::Tensor b = boxes.to(at::kDouble).contiguous();
  const double* d = b.data_ptr<double>();
  const int64_t stride = b.size(1);
  for (int64_t m = 0; m < b.size(0); ++m) {
    const double* box = d + m * stride;
    const double c = std::cos(box[6]), s = std::sin(box[6]);
    const double hx = box[3] / 2, hy = box[4] / 2;
    double px[4], py[4];
    const double ux[4] = {hx, -hx, -hx, hx}, uy[4] = {hy, hy, -hy, -hy};
    for (int k = 0; k < 4; ++k) {
      px[k] = box[0] + ux[k] * c - uy[k] * s;
      py[k] = box[1] + ux[k] * s + uy[k] * c;
    }
    for (int k = 0; k < 4; ++k) draw_line(px[k], py[k], px[(k + 1) % 4], py[(k + 1) % 4], colour, thickness);
    draw_line(box[0], box[1], box[0] + hx * c, box[1] + hx * s, colour, thickness);
  }
}

namespace {

void write_rgb_png(const std::string& path, int width, int height, const uint8_t* rgb) {
  std::string encoded;
  auto sink = [](void* context, void* data, int size) {
    static_cast<std::string*>(context)->append(static_cast<const char*>(data), size);
  };
  const int ok = stbi_write_png_to_func(sink, &encoded, width, height, 3, rgb, width * 3);
  TORCH_CHECK(ok != 0, "PNG encoding failed for '", path, "'");
  write_file_atomic(path, encoded);
}

}  // namespace

void BevImage::save_png(const std::string& path) const { write_rgb_png(path, width_, height_, pixels_.data()); }

void BevImage::save_side_by_side(const std::vector<const BevImage*>& images, const std::string& path, int gap) {
  TORCH_CHECK(!images.empty(), "save_side_by_side: no images for '", path, "'");
  int width = 0, height = 0;
  for (const BevImage* im : images) {
    width += im->width_ + (width > 0 ? gap : 0);
    height = std::max(height, im->height_);
  }
  std::vector<uint8_t> canvas(static_cast<size_t>(width) * height * 3, 255);
  int x0 = 0;
  for (const BevImage* im : images) {
    for (int row = 0; row < im->height_; ++row) {
      std::copy_n(&im->pixels_[static_cast<size_t>(row) * im->width_ * 3], im->width_ * 3,
                  &canvas[(static_cast<size_t>(row) * width + x0) * 3]);
    }
    x0 += im->width_ + gap;
  }
  write_rgb_png(path, width, height, canvas.data());
}

}  // namespace stal3d::viz
