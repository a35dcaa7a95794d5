// libFuzzer target: the three TOML loaders on the same bytes: an import mapping, a vehicle
// config and a sweep spec. Each must accept or throw anemone::Error, nothing else.
#include <cstddef>
#include <cstdint>
#include <string>

#include "anemone/logger/mapping.hpp"
#include "anemone/logger/vehicle_config.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/sweeps/spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    anemone::logger::parse_mapping(text, "fuzz.toml");
  } catch (const anemone::Error&) {
  }
  try {
    anemone::logger::parse_vehicle_config(text, "fuzz.toml");
  } catch (const anemone::Error&) {
  }
  try {
    anemone::sweeps::parse_sweep_spec(text, "fuzz.toml", "/nonexistent");
  } catch (const anemone::Error&) {
  }
  return 0;
}
