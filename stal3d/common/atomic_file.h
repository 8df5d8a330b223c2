#pragma once
#include <cstddef>
#include <string>

namespace stal3d {

// Writes `size` bytes to `path` through a temporary file in the same directory, fsync and rename,
// so readers see either the old file or the complete new one, never a torn write.
void write_file_atomic(const std::string& path, const void* data, std::size_t size);
void write_file_atomic(const std::string& path, const std::string& text);

}  // namespace stal3d
