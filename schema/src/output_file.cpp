#include "anemone/schema/output_file.hpp"

#include <array>
#include <fstream>
#include <string>
#include <string_view>

#include "anemone/schema/error.hpp"

namespace anemone::schema {
namespace {

// Every SQLite 3 database file starts with these 16 bytes (sqlite.org/fileformat.html).
bool is_sqlite_database(const std::filesystem::path& path) {
  constexpr std::string_view kMagic("SQLite format 3\0", 16);
  std::array<char, 16> head{};
  std::ifstream in(path, std::ios::binary);
  return in.read(head.data(), head.size()) && std::string_view(head.data(), head.size()) == kMagic;
}

}  // namespace

bool check_output_file(const std::filesystem::path& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (std::filesystem::is_directory(status))
    throw Error(path.string() + " is a folder: give a file name");
  const std::string name = path.string();
  for (std::string_view suffix : {"-wal", "-shm", "-journal"}) {
    if (name.size() > suffix.size() && name.ends_with(suffix) &&
        is_sqlite_database(name.substr(0, name.size() - suffix.size()))) {
      throw Error(name + " belongs to the database " + name.substr(0, name.size() - suffix.size()) +
                  ": not written (give another file name)");
    }
  }
  if (std::filesystem::is_regular_file(status) && is_sqlite_database(path)) {
    throw Error(name +
                " is an SQLite database: not replaced by this output (give another file name; "
                "`anemone backup --out` copies a database)");
  }
  return std::filesystem::exists(status) && !std::filesystem::is_regular_file(status);
}

}  // namespace anemone::schema
