// libFuzzer target: the UDP recorder's line protocol (logger/line_protocol.hpp) on arbitrary
// bytes, split into lines as the UDP source and --stdin do, decoded for the sample ROV config.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "anemone/logger/line_protocol.hpp"
#include "anemone/logger/vehicle_config.hpp"
#include "fuzz_support.hpp"

namespace {

struct NullSink : anemone::logger::SampleSink {
  void on_sample(const anemone::logger::Sample&) override {}
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto config = anemone::logger::load_vehicle_config(
      anemone::fuzz::source_file("sample_missions/vehicles/rov.toml"));
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  anemone::logger::LineDecoder decoder(config);
  NullSink sink;
  decoder.decode_lines(bytes, 1'000'000'000, sink);
  anemone::logger::LineSplitter splitter;
  auto on_line = [&](std::string_view line) { decoder.decode_line(line, 1'000'000'000, sink); };
  splitter.feed(bytes, on_line, [] {});
  splitter.finish(on_line);
  return 0;
}
