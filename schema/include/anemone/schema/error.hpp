#pragma once
// The project's one exception type for expected failures.
//
// Error policy, every layer: failures a user can cause or fix (a missing file, a malformed line,
// a database from a newer version, a corrupt checkpoint) are thrown as anemone::Error with a
// message that names what was wrong and where (file, line, column, what was expected). Errors
// from SQLite, Boost and Qt are caught where they are called and rethrown as anemone::Error with
// context. Programmer errors are asserts. The CLI prints what() on one line and exits 1.

#include <new>
#include <stdexcept>
#include <string>

namespace anemone {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// What to tell a user about `e`: its message, except where the standard library's says nothing
// to them (std::bad_alloc's "std::bad_alloc").
inline std::string describe(const std::exception& e) {
  if (dynamic_cast<const std::bad_alloc*>(&e)) {
    return "out of memory: the job needs more memory than this machine gives it (less data "
           "at once: fewer or smaller files, a shorter mission, a lower --rate; or a smaller "
           "network: fewer or smaller layers, lower orders)";
  }
  return e.what();
}

}  // namespace anemone
