#pragma once
// Frame-id lists (ImageSets/<split>.txt and the like).

#include <string>
#include <vector>

namespace stal3d::data {

// One frame id per line (blank lines skipped); errors name the file and the line.
std::vector<std::string> read_frame_ids(const std::string& path);

}  // namespace stal3d::data
