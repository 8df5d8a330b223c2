#include "stal3d/modules/detectors/detector_factory.h"

#include <c10/util/Exception.h>

#include <functional>
#include <memory>
#include <utility>

namespace stal3d::nn {
namespace {

using Builder = std::function<Detector(const SecondIoUOptions&, const PVRCNNPartsOptions&)>;

// One line per detector.
const std::vector<std::pair<std::string, Builder>>& registry() {
  static const std::vector<std::pair<std::string, Builder>> table{
      {"second_iou", [](const SecondIoUOptions& o, const PVRCNNPartsOptions&) { return as_detector(SecondIoU(o)); }},
      {"pv_rcnn",
       [](const SecondIoUOptions& o, const PVRCNNPartsOptions& p) { return as_detector(PVRCNN(PVRCNNOptions(o, p))); }},
  };
  return table;
}

}  // namespace

std::vector<std::string> detector_names() {
  std::vector<std::string> names;
  for (const auto& [name, build] : registry()) names.push_back(name);
  return names;
}

Detector make_detector(const std::string& name, const SecondIoUOptions& options, const PVRCNNPartsOptions& pv_rcnn) {
  for (const auto& [known, build] : registry())
    if (known == name) return build(options, pv_rcnn);
  std::string list;
  for (const std::string& n : detector_names()) list += (list.empty() ? "" : ", ") + n;
  TORCH_CHECK(false, "unknown detector '", name, "' (known: ", list, ")");
}

}  // namespace stal3d::nn
