#include "anemone/schema/database.hpp"

#include <sqlite3.h>

#include <unistd.h>

#include <filesystem>
#include <utility>

#include "anemone/schema/migrations.hpp"

namespace anemone::schema {
namespace {

// The name SQLite is given for a file path: SQLite reads ":memory:" and (with URIs enabled, as
// Debian's build has them) "file:..." as special names, so a relative path spelled that way
// is passed as "./PATH", the file it names.
std::string sqlite_filename(const std::filesystem::path& path) {
  std::string text = path.string();
  if (path.is_relative() && (text.starts_with(':') || text.starts_with("file:")))
    text.insert(0, "./");
  return text;
}

// What anemone adds to SQLite's message, by primary result code.
constexpr const char* kWriteFailed =
    "a write to the disk failed: a full disk, a file size limit (ulimit -f) or a failing device; "
    "what was committed before is kept";
constexpr std::pair<int, const char*> kHints[] = {
    {SQLITE_READONLY,
     "the database file or its folder is read-only: commands that write need writable storage; "
     "commands that only read still work"},
    {SQLITE_CORRUPT,
     "the database file is damaged: `anemone check` says where; restore it from a copy made by "
     "`anemone backup`"},
    {SQLITE_CANTOPEN, "the folder must exist and the path must name a file, not a folder"},
    {SQLITE_IOERR, kWriteFailed},
    {SQLITE_FULL, kWriteFailed},
    {SQLITE_BUSY,
     "another process held the database's write lock for over the 5 s this one waits: a sync "
     "or import of a long mission writes for a while; run this again when it is done"},
};

std::string describe(sqlite3* db, int rc) {
  std::string message = db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  const int code = (db ? sqlite3_extended_errcode(db) : rc) & 0xff;
  for (const auto& [hint_code, hint] : kHints) {
    if (code == hint_code) message.append(" (").append(hint).append(")");
  }
  return message;
}

// Whether `path` (an existing file) cannot be written, or no file can be created beside it
// (a read-only file system or bind mount, a folder without write permission).
bool on_read_only_storage(const std::filesystem::path& path) {
  const std::filesystem::path folder = path.has_parent_path() ? path.parent_path() : ".";
  return ::access(path.c_str(), W_OK) != 0 || ::access(folder.c_str(), W_OK) != 0;
}

// `path` as an SQLite URI with the given query ("file:" + percent-encoded path).
std::string file_uri(const std::filesystem::path& path, const std::string& query) {
  std::string uri = "file:";
  for (char c : std::filesystem::absolute(path).string()) {
    if (c == '%' || c == '?' || c == '#') {
      static const char* hex = "0123456789ABCDEF";
      uri += '%';
      uri += hex[(static_cast<unsigned char>(c) >> 4) & 0xf];
      uri += hex[static_cast<unsigned char>(c) & 0xf];
    } else {
      uri += c;
    }
  }
  return uri + "?" + query;
}

}  // namespace

int current_schema_version() { return migrations().empty() ? 0 : migrations().back().version; }

// ---- Statement -------------------------------------------------------------------------------

Statement::Statement(Statement&& other) noexcept
    : db_(other.db_), stmt_(std::exchange(other.stmt_, nullptr)) {}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(stmt_);
    db_ = other.db_;
    stmt_ = std::exchange(other.stmt_, nullptr);
  }
  return *this;
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

void Statement::fail(int rc, std::string_view what) const {
  const char* sql = sqlite3_sql(stmt_);
  throw DatabaseError(db_->path().string() + ": " + std::string(what) + ": " +
                          describe(db_->handle(), rc) + " (in: " + (sql ? sql : "?") + ")",
                      sqlite3_extended_errcode(db_->handle()));
}

Statement& Statement::bind(int index, std::int64_t value) {
  if (int rc = sqlite3_bind_int64(stmt_, index, value); rc != SQLITE_OK) fail(rc, "bind");
  return *this;
}

Statement& Statement::bind(int index, double value) {
  if (int rc = sqlite3_bind_double(stmt_, index, value); rc != SQLITE_OK) fail(rc, "bind");
  return *this;
}

Statement& Statement::bind(int index, std::string_view text) {
  int rc =
      sqlite3_bind_text64(stmt_, index, text.data(), text.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  if (rc != SQLITE_OK) fail(rc, "bind");
  return *this;
}

Statement& Statement::bind_blob(int index, std::span<const std::byte> bytes) {
  // A zero-length blob must still be a blob, not NULL: pass a non-null pointer.
  static const std::byte kEmpty{};
  const void* data = bytes.empty() ? &kEmpty : bytes.data();
  int rc = sqlite3_bind_blob64(stmt_, index, data, bytes.size(), SQLITE_TRANSIENT);
  if (rc != SQLITE_OK) fail(rc, "bind");
  return *this;
}

Statement& Statement::bind_null(int index) {
  if (int rc = sqlite3_bind_null(stmt_, index); rc != SQLITE_OK) fail(rc, "bind");
  return *this;
}

bool Statement::step() {
  int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  fail(rc, "step");
}

void Statement::run() {
  while (step()) {
  }
  reset();
}

void Statement::reset() { sqlite3_reset(stmt_); }

bool Statement::is_null(int column) const {
  return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
}

std::int64_t Statement::column_int(int column) const { return sqlite3_column_int64(stmt_, column); }

double Statement::column_double(int column) const { return sqlite3_column_double(stmt_, column); }

std::string Statement::column_text(int column) const {
  const auto* text = sqlite3_column_text(stmt_, column);
  int size = sqlite3_column_bytes(stmt_, column);
  return text ? std::string(reinterpret_cast<const char*>(text), size) : std::string();
}

std::optional<std::int64_t> Statement::column_optional_int(int column) const {
  if (is_null(column)) return std::nullopt;
  return column_int(column);
}

std::optional<double> Statement::column_optional_double(int column) const {
  if (is_null(column)) return std::nullopt;
  return column_double(column);
}

std::span<const std::byte> Statement::column_blob(int column) const {
  const void* data = sqlite3_column_blob(stmt_, column);
  int size = sqlite3_column_bytes(stmt_, column);
  return {static_cast<const std::byte*>(data), static_cast<std::size_t>(size)};
}

// ---- Database --------------------------------------------------------------------------------

Database Database::open(const std::filesystem::path& path, const OpenOptions& options) {
  std::error_code ec;
  bool exists = std::filesystem::exists(path, ec);
  if (!exists && (!options.create || options.read_only)) {
    throw Error(path.string() + ": no such database (create one with `anemone init`)");
  }
  int flags =
      options.read_only ? SQLITE_OPEN_READONLY : (SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  sqlite3* raw = nullptr;
  int rc = SQLITE_OK;
  // On read-only storage a WAL database cannot create its -shm file, so SQLite cannot open it
  // at all. When no -wal file is left (the last writer closed cleanly or was checkpointed),
  // the main file holds every commit and nothing can change it: open it immutable, read-only,
  // so that what was committed stays readable. Writes then fail with SQLITE_READONLY.
  const bool read_only_storage = exists && on_read_only_storage(path);
  const bool immutable = read_only_storage && !std::filesystem::exists(path.string() + "-wal", ec);
  if (read_only_storage && !immutable) {
    throw Error(path.string() + ": the database is on read-only storage with a write-ahead log (" +
                path.string() + "-wal) not yet merged into it; copy the database with its -wal " +
                "file to writable storage to read it");
  }
  if (immutable) {
    rc = sqlite3_open_v2(file_uri(path, "immutable=1").c_str(), &raw,
                         SQLITE_OPEN_READONLY | SQLITE_OPEN_URI | SQLITE_OPEN_NOMUTEX, nullptr);
  } else {
    rc = sqlite3_open_v2(sqlite_filename(path).c_str(), &raw, flags | SQLITE_OPEN_NOMUTEX, nullptr);
  }
  Database db(raw, path);
  if (rc != SQLITE_OK) {
    throw Error(path.string() + ": cannot open database: " + describe(raw, rc));
  }
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, options.busy_timeout_ms);
  try {
    // Reading the schema version first tells a non-database file apart before any write.
    int version = db.schema_version();
    if (version > current_schema_version()) {
      throw Error(path.string() + ": database has schema version " + std::to_string(version) +
                  ", newer than this anemone's version " +
                  std::to_string(current_schema_version()) +
                  "; it was left untouched (use a newer anemone)");
    }
    db.exec("PRAGMA foreign_keys = ON");
    if (immutable && version < current_schema_version()) {
      throw Error(path.string() + ": database has schema version " + std::to_string(version) +
                  ", older than this anemone's " + std::to_string(current_schema_version()) +
                  ", on read-only storage; copy it to writable storage to upgrade it");
    }
    if (!options.read_only && !immutable) {
      db.exec("PRAGMA journal_mode = WAL");
      db.exec(options.full_sync ? "PRAGMA synchronous = FULL" : "PRAGMA synchronous = NORMAL");
      db.migrate();
    } else if (version < current_schema_version()) {
      throw Error(path.string() + ": database has schema version " + std::to_string(version) +
                  ", older than this anemone's " + std::to_string(current_schema_version()) +
                  "; run any writing command (e.g. `anemone init`) to upgrade it");
    }
  } catch (const DatabaseError& e) {
    if ((e.code() & 0xff) == SQLITE_NOTADB) {
      throw Error(path.string() + ": not an anemone database (file is not SQLite)");
    }
    throw;
  }
  return db;
}

Database Database::open_memory() {
  sqlite3* raw = nullptr;
  int rc = sqlite3_open_v2(":memory:", &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  Database db(raw, ":memory:");
  if (rc != SQLITE_OK) throw Error("cannot open in-memory database: " + describe(raw, rc));
  sqlite3_extended_result_codes(raw, 1);
  db.exec("PRAGMA foreign_keys = ON");
  db.migrate();
  return db;
}

Database::Database(Database&& other) noexcept
    : db_(std::exchange(other.db_, nullptr)), path_(std::move(other.path_)) {}

Database& Database::operator=(Database&& other) noexcept {
  if (this != &other) {
    sqlite3_close_v2(db_);
    db_ = std::exchange(other.db_, nullptr);
    path_ = std::move(other.path_);
  }
  return *this;
}

Database::~Database() { sqlite3_close_v2(db_); }

Statement Database::prepare(std::string_view sql) {
  sqlite3_stmt* stmt = nullptr;
  int rc = sqlite3_prepare_v2(db_, sql.data(), static_cast<int>(sql.size()), &stmt, nullptr);
  if (rc != SQLITE_OK) {
    throw DatabaseError(
        path_.string() + ": prepare: " + describe(db_, rc) + " (in: " + std::string(sql) + ")",
        sqlite3_extended_errcode(db_));
  }
  return Statement(*this, stmt);
}

void Database::exec(std::string_view sql) {
  std::string text(sql);
  char* message = nullptr;
  int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, &message);
  if (rc != SQLITE_OK) {
    std::string reason = message ? message : describe(db_, rc);
    sqlite3_free(message);
    throw DatabaseError(path_.string() + ": " + reason, sqlite3_extended_errcode(db_));
  }
}

std::int64_t Database::last_insert_rowid() const { return sqlite3_last_insert_rowid(db_); }

int Database::changes() const { return sqlite3_changes(db_); }

int Database::schema_version() {
  Statement stmt = prepare("PRAGMA user_version");
  stmt.step();
  return static_cast<int>(stmt.column_int(0));
}

void Database::migrate() {
  int version = schema_version();
  if (version >= current_schema_version()) return;
  Transaction tx(*this);
  // Re-read inside the write lock: another process may have migrated meanwhile.
  version = schema_version();
  for (const Migration& m : migrations()) {
    if (m.version <= version) continue;
    try {
      exec(m.sql);
    } catch (const Error& e) {
      throw Error(std::string("migration ") + std::string(m.name) + " failed: " + e.what());
    }
    exec("PRAGMA user_version = " + std::to_string(m.version));
  }
  tx.commit();
}

std::vector<std::string> Database::integrity_problems() {
  std::vector<std::string> problems;
  Statement stmt = prepare("PRAGMA integrity_check");
  while (stmt.step()) {
    // One row may hold several problems, a line each.
    std::string row = stmt.column_text(0);
    if (row == "ok") continue;
    std::size_t start = 0;
    auto add = [&](const std::string& line) {  // "*** in database main ***" heads the list
      if (!line.empty() && !line.starts_with("*** in database")) problems.push_back(line);
    };
    for (std::size_t end; (end = row.find('\n', start)) != std::string::npos; start = end + 1)
      add(row.substr(start, end - start));
    add(row.substr(start));
  }
  Statement fk = prepare("PRAGMA foreign_key_check");
  while (fk.step()) {
    problems.push_back("foreign key violation in table " + fk.column_text(0) + " row " +
                       std::to_string(fk.column_int(1)));
  }
  return problems;
}

void Database::backup_to(const std::filesystem::path& destination) {
  // A temporary of this process's own (two backups to one destination must not share it),
  // removed with its journal whatever happens: a failed backup leaves nothing behind.
  std::filesystem::path temporary = destination;
  temporary += ".partial." + std::to_string(::getpid());
  const auto remove_temporary = [&] {
    std::error_code ec;
    std::filesystem::remove(temporary, ec);
    std::filesystem::remove(temporary.string() + "-journal", ec);
  };
  remove_temporary();
  sqlite3* target = nullptr;
  int rc = sqlite3_open_v2(sqlite_filename(temporary).c_str(), &target,
                           SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  const auto fail = [&](const std::string& what, int code) {
    const std::string reason = describe(target, code);
    sqlite3_close_v2(target);
    remove_temporary();
    throw Error(destination.string() + ": " + what + ": " + reason);
  };
  if (rc != SQLITE_OK) fail("cannot create backup", rc);
  sqlite3_backup* backup = sqlite3_backup_init(target, "main", db_, "main");
  if (!backup) fail("cannot start backup", SQLITE_ERROR);
  // One step copies everything under a single read transaction: in WAL mode that is a
  // consistent snapshot and does not block writers in other processes.
  do {
    rc = sqlite3_backup_step(backup, -1);
    if (rc == SQLITE_BUSY || rc == SQLITE_LOCKED) sqlite3_sleep(10);
  } while (rc == SQLITE_OK || rc == SQLITE_BUSY || rc == SQLITE_LOCKED);
  sqlite3_backup_finish(backup);
  if (rc != SQLITE_DONE) fail("backup failed", rc);
  // The copy is a plain rollback-journal database, complete in one file.
  sqlite3_exec(target, "PRAGMA journal_mode = DELETE", nullptr, nullptr, nullptr);
  sqlite3_close_v2(target);
  std::error_code ec;
  std::filesystem::rename(temporary, destination, ec);
  if (ec) {
    remove_temporary();
    throw Error(destination.string() + ": cannot move the backup into place: " + ec.message());
  }
}

// ---- Transaction -----------------------------------------------------------------------------

Transaction::Transaction(Database& db, TransactionKind kind) : db_(db) {
  db_.exec(kind == TransactionKind::Immediate ? "BEGIN IMMEDIATE" : "BEGIN");
}

Transaction::~Transaction() {
  if (!done_) sqlite3_exec(db_.handle(), "ROLLBACK", nullptr, nullptr, nullptr);
}

void Transaction::commit() {
  db_.exec("COMMIT");
  done_ = true;
}

}  // namespace anemone::schema
