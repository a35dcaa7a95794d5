// THE POWER CUT TEST (docs/RELIABILITY.md, "Power cut"), by simulation as SQLite's own crash
// tests do: an sqlite3_vfs shim wraps the default VFS, passes every call through, and keeps for
// each database, WAL and journal file the image it had at its last successful xSync (what a
// disk holds for certain after a power cut). At a random write or sync the power goes: that
// call and every later one fails, the connection is dropped, and each file is put back to its
// last synced image (a file never synced is removed). Reopened with the default VFS, the
// database must pass PRAGMA integrity_check and hold every batch whose commit returned, each
// batch whole, in order, and nothing else but possibly the one batch in flight.
#include <sqlite3.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <random>

#include <catch2/catch.hpp>

#include "anemone/logger/store.hpp"
#include "anemone/schema/database.hpp"
#include "anemone/schema/error.hpp"
#include "support.hpp"

using namespace anemone;

namespace {

// The shim. One instance, registered as the default VFS for its lifetime (so the store's own
// Database::open goes through it); not thread-safe, as the test uses one connection.
class PowerCutVfs {
 public:
  PowerCutVfs() : real_(sqlite3_vfs_find(nullptr)) {
    REQUIRE(real_ != nullptr);
    vfs_ = *real_;
    vfs_.zName = "anemone-power-cut";
    vfs_.pAppData = this;
    vfs_.szOsFile = static_cast<int>(real_offset() + static_cast<std::size_t>(real_->szOsFile));
    vfs_.pNext = nullptr;
    vfs_.xOpen = &PowerCutVfs::open;
    vfs_.xDelete = &PowerCutVfs::remove;
    // The remaining calls are the real VFS's own, called with the real VFS.
    vfs_.xAccess = [](sqlite3_vfs* v, const char* name, int flags, int* out) {
      return self(v)->real_->xAccess(self(v)->real_, name, flags, out);
    };
    vfs_.xFullPathname = [](sqlite3_vfs* v, const char* name, int n, char* out) {
      return self(v)->real_->xFullPathname(self(v)->real_, name, n, out);
    };
    vfs_.xRandomness = [](sqlite3_vfs* v, int n, char* out) {
      return self(v)->real_->xRandomness(self(v)->real_, n, out);
    };
    vfs_.xSleep = [](sqlite3_vfs* v, int us) { return self(v)->real_->xSleep(self(v)->real_, us); };
    vfs_.xCurrentTime = [](sqlite3_vfs* v, double* t) {
      return self(v)->real_->xCurrentTime(self(v)->real_, t);
    };
    vfs_.xGetLastError = [](sqlite3_vfs* v, int n, char* out) {
      return self(v)->real_->xGetLastError(self(v)->real_, n, out);
    };
    vfs_.xCurrentTimeInt64 = [](sqlite3_vfs* v, sqlite3_int64* t) {
      return self(v)->real_->xCurrentTimeInt64(self(v)->real_, t);
    };
    REQUIRE(sqlite3_vfs_register(&vfs_, 1) == SQLITE_OK);
  }
  ~PowerCutVfs() { sqlite3_vfs_unregister(&vfs_); }
  // Takes the shim out (the real VFS is the default again) and puts it back.
  void suspend() { sqlite3_vfs_unregister(&vfs_); }
  void resume() { REQUIRE(sqlite3_vfs_register(&vfs_, 1) == SQLITE_OK); }
  PowerCutVfs(const PowerCutVfs&) = delete;
  PowerCutVfs& operator=(const PowerCutVfs&) = delete;

  // A new run: the power goes at the `cut_at`-th write or sync from now (0: never).
  void arm(std::int64_t cut_at) {
    cut_at_ = cut_at;
    operations_ = 0;
    dead_ = false;
    durable_.clear();
  }
  std::int64_t operations() const { return operations_; }
  bool dead() const { return dead_; }

  // After every connection is closed: each tracked file back to its last synced image.
  void restore_synced_images() const {
    for (const auto& [path, image] : durable_) {
      if (!image) {
        std::filesystem::remove(path);
      } else {
        test::write_file(path, *image);
      }
    }
  }

 private:
  struct File {
    sqlite3_file base;  // first: SQLite sees a File* as a sqlite3_file*
    PowerCutVfs* vfs;
    std::string* path;  // tracked files only (database, WAL, journal); else nullptr
  };
  static std::size_t real_offset() { return (sizeof(File) + 15) / 16 * 16; }
  static sqlite3_file* real(sqlite3_file* f) {
    return reinterpret_cast<sqlite3_file*>(reinterpret_cast<char*>(f) + real_offset());
  }
  static File* file(sqlite3_file* f) { return reinterpret_cast<File*>(f); }
  static PowerCutVfs* self(sqlite3_vfs* v) { return static_cast<PowerCutVfs*>(v->pAppData); }

  // Counts one write or sync; true when the power is (now) off.
  bool cut_now() {
    if (dead_) return true;
    ++operations_;
    if (cut_at_ > 0 && operations_ >= cut_at_) dead_ = true;
    return dead_;
  }

  // The whole current content of an open file, through the real methods.
  static std::string content(sqlite3_file* r) {
    sqlite3_int64 size = 0;
    REQUIRE(r->pMethods->xFileSize(r, &size) == SQLITE_OK);
    std::string bytes(static_cast<std::size_t>(size), '\0');
    if (size > 0)
      REQUIRE(r->pMethods->xRead(r, bytes.data(), static_cast<int>(size), 0) == SQLITE_OK);
    return bytes;
  }

  static int open(sqlite3_vfs* v, sqlite3_filename name, sqlite3_file* f, int flags, int* out) {
    PowerCutVfs* vfs = self(v);
    File* shim = file(f);
    shim->base.pMethods = nullptr;
    shim->vfs = vfs;
    shim->path = nullptr;
    const bool tracked =
        name != nullptr &&
        (flags & (SQLITE_OPEN_MAIN_DB | SQLITE_OPEN_WAL | SQLITE_OPEN_MAIN_JOURNAL)) != 0;
    if (tracked) {
      auto [it, inserted] = vfs->durable_.try_emplace(name);
      // First seen in this run: what is on disk now is durable (a previous run synced it).
      if (inserted && std::filesystem::exists(name)) it->second = test::read_file(name);
      shim->path = const_cast<std::string*>(&it->first);
    }
    if (vfs->dead_) return SQLITE_IOERR;
    const int rc = vfs->real_->xOpen(vfs->real_, name, real(f), flags, out);
    if (rc != SQLITE_OK) return rc;
    shim->base.pMethods = &kMethods;
    return SQLITE_OK;
  }

  static int remove(sqlite3_vfs* v, const char* name, int sync_dir) {
    PowerCutVfs* vfs = self(v);
    if (vfs->dead_) return SQLITE_IOERR_DELETE;
    const int rc = vfs->real_->xDelete(vfs->real_, name, sync_dir);
    if (rc == SQLITE_OK && vfs->durable_.count(name)) vfs->durable_[name].reset();
    return rc;
  }

  static const sqlite3_io_methods kMethods;

  sqlite3_vfs* real_;
  sqlite3_vfs vfs_{};
  std::int64_t cut_at_ = 0;
  std::int64_t operations_ = 0;
  bool dead_ = false;
  // Path -> the content at its last sync; nullopt: the file does not exist durably.
  std::map<std::string, std::optional<std::string>> durable_;
};

const sqlite3_io_methods PowerCutVfs::kMethods = {
    3,
    /* xClose */
    [](sqlite3_file* f) {
      sqlite3_file* r = real(f);
      return r->pMethods ? r->pMethods->xClose(r) : SQLITE_OK;
    },
    /* xRead */
    [](sqlite3_file* f, void* buffer, int n, sqlite3_int64 offset) {
      if (file(f)->vfs->dead_) return SQLITE_IOERR_READ;
      return real(f)->pMethods->xRead(real(f), buffer, n, offset);
    },
    /* xWrite */
    [](sqlite3_file* f, const void* buffer, int n, sqlite3_int64 offset) {
      if (file(f)->vfs->cut_now()) return SQLITE_IOERR_WRITE;
      return real(f)->pMethods->xWrite(real(f), buffer, n, offset);
    },
    /* xTruncate */
    [](sqlite3_file* f, sqlite3_int64 size) {
      if (file(f)->vfs->dead_) return SQLITE_IOERR_TRUNCATE;
      return real(f)->pMethods->xTruncate(real(f), size);
    },
    /* xSync */
    [](sqlite3_file* f, int flags) {
      File* shim = file(f);
      if (shim->vfs->cut_now()) return SQLITE_IOERR_FSYNC;
      const int rc = real(f)->pMethods->xSync(real(f), flags);
      if (rc == SQLITE_OK && shim->path) shim->vfs->durable_[*shim->path] = content(real(f));
      return rc;
    },
    /* xFileSize */
    [](sqlite3_file* f, sqlite3_int64* size) {
      if (file(f)->vfs->dead_) return SQLITE_IOERR_FSTAT;
      return real(f)->pMethods->xFileSize(real(f), size);
    },
    /* xLock */ [](sqlite3_file* f, int level) { return real(f)->pMethods->xLock(real(f), level); },
    /* xUnlock */
    [](sqlite3_file* f, int level) { return real(f)->pMethods->xUnlock(real(f), level); },
    /* xCheckReservedLock */
    [](sqlite3_file* f, int* out) { return real(f)->pMethods->xCheckReservedLock(real(f), out); },
    /* xFileControl */
    [](sqlite3_file* f, int op, void* arg) {
      return real(f)->pMethods->xFileControl(real(f), op, arg);
    },
    /* xSectorSize */ [](sqlite3_file* f) { return real(f)->pMethods->xSectorSize(real(f)); },
    /* xDeviceCharacteristics */
    [](sqlite3_file* f) { return real(f)->pMethods->xDeviceCharacteristics(real(f)); },
    /* xShmMap */
    [](sqlite3_file* f, int page, int size, int extend, void volatile** out) {
      return real(f)->pMethods->xShmMap(real(f), page, size, extend, out);
    },
    /* xShmLock */
    [](sqlite3_file* f, int offset, int n, int flags) {
      return real(f)->pMethods->xShmLock(real(f), offset, n, flags);
    },
    /* xShmBarrier */ [](sqlite3_file* f) { real(f)->pMethods->xShmBarrier(real(f)); },
    /* xShmUnmap */
    [](sqlite3_file* f, int remove) { return real(f)->pMethods->xShmUnmap(real(f), remove); },
    /* xFetch: no memory-mapped I/O, so that every write goes through xWrite */
    [](sqlite3_file*, sqlite3_int64, int, void** out) {
      *out = nullptr;
      return SQLITE_OK;
    },
    /* xUnfetch */ [](sqlite3_file*, sqlite3_int64, void*) { return SQLITE_OK; },
};

constexpr int kBatches = 12;
constexpr int kRowsPerBatch = 40;

// The recorder's commit, as logger/src/recorder.cpp does it: the stream created with its first
// batch, each batch appended in one transaction. Returns how many commits returned before the
// power went (every later call fails).
int record(const std::filesystem::path& db_path) {
  int committed = 0;
  try {
    schema::OpenOptions options;
    options.full_sync = true;
    auto db = schema::Database::open(db_path, options);
    logger::MissionStore store(db);
    const auto mission = store.create_mission({"power", "rov", "", "", ""});
    std::optional<std::int64_t> stream;
    for (int b = 0; b < kBatches; ++b) {
      logger::SampleBatch batch;
      batch.channels = 2;
      for (int i = 0; i < kRowsPerBatch; ++i) {
        const std::int64_t seq = b * kRowsPerBatch + i;
        const double values[2] = {static_cast<double>(seq), 0.5 * static_cast<double>(b)};
        batch.add(std::int64_t{1'000'000'000} + seq * 1'000'000, std::nullopt, seq, values);
      }
      schema::Transaction tx(db);
      const bool created = !stream;
      if (created) {
        stream = store.add_stream(mission.id,
                                  {"control",
                                   "test",
                                   false,
                                   {{"tau_x", logger::Role::Control, "N", std::nullopt, false},
                                    {"tau_z", logger::Role::Control, "N", std::nullopt, false}}});
      }
      store.append(*stream, batch);
      try {
        tx.commit();
      } catch (...) {
        if (created) stream.reset();
        throw;
      }
      ++committed;
    }
  } catch (const std::exception&) {
    // The power went: what the caller was told is `committed`.
  }
  return committed;
}

}  // namespace

TEST_CASE("a power cut at a random write or sync keeps every committed batch (synchronous=FULL)",
          "[logger][power]") {
  const int cuts = test::env_count("ANEMONE_SOAK_POWER_CUTS", 100);
  const auto seed = static_cast<std::uint32_t>(
      test::env_count("ANEMONE_SOAK_SEED", static_cast<int>(std::random_device{}() >> 1)));
  std::mt19937 rng(seed);
  INFO("ANEMONE_SOAK_SEED=" << seed);
  PowerCutVfs vfs;

  // A run without a cut tells how many writes and syncs a whole recording makes.
  test::TempDir dir;
  vfs.arm(0);
  REQUIRE(record(dir / "full.db") == kBatches);
  const std::int64_t total = vfs.operations();
  REQUIRE(total > kBatches);  // at least a write and a sync per commit

  int in_flight_kept = 0;  // batches whose commit failed but whose WAL frames were synced
  for (int c = 0; c < cuts; ++c) {
    const auto cut_at = std::uniform_int_distribution<std::int64_t>(1, total)(rng);
    INFO("power cut at write/sync " << cut_at << " of " << total);
    const auto db_path = dir / ("cut" + std::to_string(c) + ".db");
    vfs.arm(cut_at);
    const int committed = record(db_path);
    REQUIRE(vfs.dead());  // (a cut after the last commit lands in the checkpoint at close)
    vfs.restore_synced_images();

    // Reopened without the shim: the real VFS reads what the disk kept.
    vfs.suspend();
    auto reopen = [&]() -> std::int64_t {
      if (!std::filesystem::exists(db_path)) return 0;  // the power went before the first sync
      auto db = schema::Database::open(db_path);
      const auto problems = db.integrity_problems();
      INFO("integrity: " << (problems.empty() ? "ok" : problems.front()));
      REQUIRE(problems.empty());
      logger::MissionStore store(db);
      std::optional<logger::MissionInfo> mission;
      for (const auto& m : store.list_missions()) {
        if (m.meta.name == "power") mission = m;
      }
      if (!mission) return 0;
      const auto stream = store.find_stream(mission->id, "control");
      if (!stream) return 0;
      const auto batch = store.read(stream->id);
      // Whole batches, in order, each row as written.
      REQUIRE(batch.size() % kRowsPerBatch == 0);
      for (std::size_t r = 0; r < batch.size(); ++r) {
        REQUIRE(batch.seq[r] == static_cast<std::int64_t>(r));
        REQUIRE(batch.value(r, 0) == static_cast<double>(r));
        REQUIRE(batch.value(r, 1) == 0.5 * static_cast<double>(r / kRowsPerBatch));
      }
      return static_cast<std::int64_t>(batch.size()) / kRowsPerBatch;
    };
    const std::int64_t present = reopen();
    vfs.resume();
    INFO("committed " << committed << ", present " << present);
    CHECK(present >= committed);      // every batch reported committed survived
    CHECK(present <= committed + 1);  // and at most the one whose commit was cut short
    in_flight_kept += present > committed ? 1 : 0;
  }
  std::printf(
      "power cut: %d cuts over %lld writes and syncs of a %d-batch recording, seed %u: every "
      "committed batch present after each; %d in-flight batches also survived\n",
      cuts, static_cast<long long>(total), kBatches, seed, in_flight_kept);
  std::fflush(stdout);
}
