#pragma once
// Shared by the fuzz targets: files of the source tree (configs and mappings they decode with).
#include <filesystem>
#include <string>

namespace anemone::fuzz {

inline std::filesystem::path source_file(const std::string& relative) {
  return std::filesystem::path(ANEMONE_SOURCE_DIR) / relative;
}

}  // namespace anemone::fuzz
