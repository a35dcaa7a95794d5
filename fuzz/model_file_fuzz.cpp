// libFuzzer target: loading a model file (analysis/model_file.hpp) from arbitrary bytes: a
// model or anemone::Error, nothing else.
#include <cstddef>
#include <cstdint>
#include <string>

#include "anemone/analysis/model_file.hpp"
#include "anemone/schema/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    anemone::analysis::model_file_from_bytes(std::string(reinterpret_cast<const char*>(data), size),
                                             "fuzz.model");
  } catch (const anemone::Error&) {
  }
  return 0;
}
