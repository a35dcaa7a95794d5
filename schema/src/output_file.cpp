#include "anemone/schema/output_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <ostream>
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

namespace {

// "cannot write PATH: REASON", the reason errno's when the stream set one.
Error write_error(const std::filesystem::path& path, int error) {
  return Error("cannot write " + path.string() + ": " +
               (error != 0 ? std::strerror(error) : "write failed (disk full?)"));
}

void write_stream(const std::filesystem::path& path, std::ios::openmode mode,
                  const std::filesystem::path& named,
                  const std::function<void(std::ostream&)>& write) {
  errno = 0;
  std::ofstream file(path, std::ios::binary | mode);
  if (!file) throw write_error(named, errno);
  errno = 0;  // what a failing write below sets (ENOSPC, EFBIG) is the reason given
  write(file);
  file.flush();
  if (!file) throw write_error(named, errno);
  file.close();
  if (!file) throw write_error(named, errno);
}

}  // namespace

void replace_file(const std::filesystem::path& path,
                  const std::function<void(std::ostream&)>& write) {
  if (check_output_file(path)) {  // a FIFO or a device: written in place
    write_stream(path, std::ios::out, path, write);
    return;
  }
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const std::filesystem::path tmp =
      dir / ("." + path.filename().string() + ".tmp." + std::to_string(::getpid()));
  try {
    write_stream(tmp, std::ios::out | std::ios::trunc, path, write);
    const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || ::fsync(fd) != 0) {
      const int error = errno;
      if (fd >= 0) ::close(fd);
      throw Error("cannot flush " + tmp.string() + " to disk: " + std::strerror(error));
    }
    ::close(fd);
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
      throw Error("cannot rename " + tmp.string() + " to " + path.string() + ": " +
                  std::strerror(errno));
    }
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  // Make the rename itself durable.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void flush_standard_output() {
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout)) {
    throw Error(std::string("cannot write standard output: ") +
                (errno != 0 ? std::strerror(errno) : "write failed"));
  }
}

void replace_file(const std::filesystem::path& path, std::string_view bytes) {
  replace_file(path, [&](std::ostream& out) {
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  });
}

}  // namespace anemone::schema
