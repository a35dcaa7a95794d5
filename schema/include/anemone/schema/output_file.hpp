#pragma once
// The one rule for every file a command writes where the user said (--out, --csv,
// --export-predictions, a model, a report's files): an output never replaces data.

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string_view>

namespace anemone::schema {

// Throws Error when writing `path` would destroy something: a folder, an SQLite database (any
// database, not only the one the command opened: an export or a model written over a
// campaign's file would lose every mission in it; `backup` has its own rule), or the rollback
// journal, write-ahead log or shared-memory file beside one. Returns true when `path` is a
// special file (a FIFO, a character device such as /dev/null), which is written in place:
// the usual temporary file renamed over it would put a regular file where the device was.
bool check_output_file(const std::filesystem::path& path);

// Replaces `path` with what `write` writes, so that a crash or a full disk never leaves half a
// file: check_output_file() first (a FIFO or a device is written in place), else a temporary
// file in the same folder, flushed and fsync'ed, renamed over `path`, and the folder fsync'ed
// so that the rename lasts. On any failure (an exception from `write` included) the temporary
// file is removed, `path` is untouched and an Error names `path`. The one atomic writer of
// every file anemone writes: models, checkpoints, exports, report files.
void replace_file(const std::filesystem::path& path,
                  const std::function<void(std::ostream&)>& write);
void replace_file(const std::filesystem::path& path, std::string_view bytes);

// Flushes standard output and throws Error "cannot write standard output: REASON" when what
// was written did not get there (a full disk, a closed descriptor, a broken pipe with SIGPIPE
// ignored). REASON is errno's: set it to 0 before the writes this checks.
void flush_standard_output();

}  // namespace anemone::schema
