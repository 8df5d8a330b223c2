#pragma once
// One LiDAR frame as a self-contained HTML page with a 3-D view (three.js, embedded, so the page
// opens offline): the points coloured by height or intensity, box layers (ground truth,
// predictions) with their classes and scores, an optional ground overlay (the FRS map), orbit /
// pan / zoom, and a toggle per layer.

#include <ATen/core/Tensor.h>

#include <optional>
#include <string>
#include <vector>

#include "stal3d/viz/bev_image.h"

namespace stal3d::viz {

struct HtmlBoxLayer {
  std::string name;                  // "ground truth", "predictions"
  at::Tensor boxes;                  // [M, 7] x y z dx dy dz heading, LiDAR frame
  std::vector<std::string> classes;  // per box, or empty
  std::vector<double> scores;        // per box, or empty
  Rgb colour = {240, 70, 60};
};

// A scalar map in [0, 1] laid on the ground: values [H, W], row i spans y, column j spans x.
struct HtmlOverlay {
  std::string name = "FRS map";
  at::Tensor values;
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0, z = -1.7;
};

struct HtmlScene {
  std::string title;
  at::Tensor points;  // [N, 3+]; column 3 is the intensity when present
  std::vector<HtmlBoxLayer> layers;
  std::optional<HtmlOverlay> overlay;
};

// The page. Points travel as little-endian int16 centimetres (within +-327 m; farther points are
// dropped and counted in the page) and uint8 intensity, base64-encoded.
std::string html_scene(const HtmlScene& scene);
// Written atomically.
void write_html_scene(const HtmlScene& scene, const std::string& path);

// Standard base64 (RFC 4648, with padding).
std::string base64(const void* data, size_t size);

}  // namespace stal3d::viz
