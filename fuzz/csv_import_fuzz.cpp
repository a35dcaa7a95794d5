// libFuzzer target: the CSV importer with the sample ROV mapping (logger/importer.hpp): the
// input is written as the mapping's control.csv (state.csv stays a valid file) and imported
// into an in-memory database: an import or anemone::Error, nothing else.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "anemone/logger/importer.hpp"
#include "anemone/logger/mapping.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/schema/database.hpp"
#include "anemone/schema/error.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace fs = std::filesystem;
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("anemone-fuzz-csv-" + std::to_string(::getpid()));
    fs::create_directories(d);
    std::ofstream(d / "state.csv") << "seq,t_ms,recv_us,depth,heading\n0,1000,1000000,0.5,10\n";
    return d;
  }();
  static const auto mapping = anemone::logger::load_mapping(
      anemone::fuzz::source_file("sample_missions/mappings/sample_rov.toml"));
  {
    std::ofstream out(dir / "control.csv", std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  auto db = anemone::schema::Database::open_memory();
  anemone::logger::MissionStore store(db);
  anemone::logger::ImportOptions options;
  options.dir = dir;
  options.mission = "fuzz";
  try {
    anemone::logger::import_files(store, mapping, options);
  } catch (const anemone::Error&) {
  }
  return 0;
}
