#pragma once
// The one rule for every file a command writes where the user said (--out, --csv,
// --export-predictions, a model, a report's files): an output never replaces data.

#include <filesystem>

namespace anemone::schema {

// Throws Error when writing `path` would destroy something: a folder, an SQLite database (any
// database, not only the one the command opened: an export or a model written over a
// campaign's file would lose every mission in it; `backup` has its own rule), or the rollback
// journal, write-ahead log or shared-memory file beside one. Returns true when `path` is a
// special file (a FIFO, a character device such as /dev/null), which is written in place:
// the usual temporary file renamed over it would put a regular file where the device was.
bool check_output_file(const std::filesystem::path& path);

}  // namespace anemone::schema
