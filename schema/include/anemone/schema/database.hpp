#pragma once
// RAII wrapper over one SQLite connection, its prepared statements and transactions.
//
// Threading: a Database and its Statements belong to one thread at a time (SQLite's
// multi-thread mode). Lifetimes: every Statement must be destroyed before its Database.
// Errors: every SQLite failure is thrown as anemone::Error naming the database file and the
// operation; the constraint kind is kept in Error::code() of DatabaseError.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/schema/error.hpp"

struct sqlite3;       // from sqlite3.h, which no public header includes
struct sqlite3_stmt;  // ditto

namespace anemone::schema {

// An SQLite failure; code() is SQLite's extended result code (e.g. SQLITE_CONSTRAINT_UNIQUE).
class DatabaseError : public Error {
 public:
  DatabaseError(const std::string& message, int code) : Error(message), code_(code) {}
  int code() const { return code_; }
  bool is_constraint() const { return (code_ & 0xff) == 19; }  // SQLITE_CONSTRAINT
  bool is_busy() const { return (code_ & 0xff) == 5 || (code_ & 0xff) == 6; }
  // The storage refuses writes: disk full (SQLITE_FULL), read-only file or file system
  // (SQLITE_READONLY), an I/O error (SQLITE_IOERR_*). Retrying does not help until the user acts.
  bool is_storage() const {
    return (code_ & 0xff) == 13 || (code_ & 0xff) == 8 || (code_ & 0xff) == 10;
  }

 private:
  int code_;
};

class Database;

// A prepared statement. Parameters are 1-based as in SQLite; columns are 0-based.
class Statement {
 public:
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement();

  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  Statement& bind(int index, double value);
  Statement& bind(int index, std::string_view text);
  Statement& bind(int index, const char* text) { return bind(index, std::string_view(text)); }
  Statement& bind(int index, const std::string& text) {
    return bind(index, std::string_view(text));
  }
  Statement& bind_blob(int index, std::span<const std::byte> bytes);
  Statement& bind_null(int index);
  template <typename T>
  Statement& bind(int index, const std::optional<T>& value) {
    return value ? bind(index, *value) : bind_null(index);
  }

  // Steps once: true while a row is available, false when done.
  bool step();
  // Steps to completion, for statements that return no rows.
  void run();
  // Resets for re-execution; bindings are kept until rebound.
  void reset();

  bool is_null(int column) const;
  std::int64_t column_int(int column) const;
  double column_double(int column) const;
  std::string column_text(int column) const;
  std::optional<std::int64_t> column_optional_int(int column) const;
  std::optional<double> column_optional_double(int column) const;
  // The blob's bytes; valid until the next step(), reset() or destruction.
  std::span<const std::byte> column_blob(int column) const;

 private:
  friend class Database;
  Statement(Database& db, sqlite3_stmt* stmt) : db_(&db), stmt_(stmt) {}
  [[noreturn]] void fail(int rc, std::string_view what) const;

  Database* db_;
  sqlite3_stmt* stmt_;
};

struct OpenOptions {
  // Create (and migrate) the file when missing; when false a missing file is an error, as for
  // commands that only read.
  bool create = true;
  // synchronous=FULL (a committed transaction survives a power cut) instead of NORMAL.
  bool full_sync = false;
  // Refuse to write: opens with SQLITE_OPEN_READONLY and applies no migration.
  bool read_only = false;
  int busy_timeout_ms = 5000;
};

class Database {
 public:
  // Opens `path`, sets WAL, foreign keys and the busy timeout, and applies pending migrations in
  // one transaction. Throws Error when the file is missing (and !create), not an SQLite
  // database, or from a newer schema version (left untouched).
  static Database open(const std::filesystem::path& path, const OpenOptions& options = {});
  // A private in-memory database, migrated, for tests.
  static Database open_memory();

  Database(Database&& other) noexcept;
  Database& operator=(Database&& other) noexcept;
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;
  ~Database();

  Statement prepare(std::string_view sql);
  // Runs one or more statements without parameters (no user text, by policy).
  void exec(std::string_view sql);

  std::int64_t last_insert_rowid() const;
  int changes() const;
  int schema_version();
  const std::filesystem::path& path() const { return path_; }

  // Result of PRAGMA integrity_check: empty when the database is sound.
  std::vector<std::string> integrity_problems();

  // Copies this database into `destination` with SQLite's online backup API, in steps, so that
  // other connections may keep writing; the copy is a consistent snapshot.
  void backup_to(const std::filesystem::path& destination);

  sqlite3* handle() { return db_; }

 private:
  Database(sqlite3* db, std::filesystem::path path) : db_(db), path_(std::move(path)) {}
  void migrate();

  sqlite3* db_ = nullptr;
  std::filesystem::path path_;
};

enum class TransactionKind { Deferred, Immediate };

// RAII transaction: rolls back unless commit() was called. Immediate (the default) takes the
// write lock at BEGIN, so a read-then-write cannot fail with SQLITE_BUSY half-way in WAL mode.
class Transaction {
 public:
  explicit Transaction(Database& db, TransactionKind kind = TransactionKind::Immediate);
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  ~Transaction();
  void commit();

 private:
  Database& db_;
  bool done_ = false;
};

}  // namespace anemone::schema
