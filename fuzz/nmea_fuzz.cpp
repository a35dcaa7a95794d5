// libFuzzer target: the NMEA 0183 sentence parser (logger/nmea.hpp) on arbitrary bytes.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "anemone/logger/nmea.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  anemone::logger::NmeaSentence sentence;
  anemone::logger::parse_nmea(std::string_view(reinterpret_cast<const char*>(data), size),
                              sentence);
  return 0;
}
