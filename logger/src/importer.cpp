#include "anemone/logger/importer.hpp"

#include <fnmatch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "anemone/logger/csv.hpp"
#include "anemone/logger/hash.hpp"
#include "anemone/logger/lock.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::logger {
namespace {

namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool is_digit(char c) { return c >= '0' && c <= '9'; }

std::string seconds_text(std::int64_t ns) {
  return format_fixed(static_cast<double>(ns) * 1e-9, 3);
}

// A file selected by the mapping, read whole once even when several streams use it.
struct SourceFile {
  std::string name;     // relative to the import directory
  std::string display;  // how messages name it: the path as the user can open it
  std::string text;
  std::string sha256;
  std::vector<std::string> streams;  // the streams it feeds, in mapping order
};

// Everything one stream's rows produce before the write transaction.
struct StreamWork {
  const StreamMapping* mapping = nullptr;
  std::vector<std::size_t> files;  // indices into the SourceFile list, in import order
  std::vector<SampleBatch> chunks;
  std::vector<GapRecord> gaps;  // stream_id filled in when written
  StreamReport report;
};

// Parses one stream's files into chunks, gaps and counters. The state carried from row to row
// (and across the stream's files, which are consecutive parts of one recording) is here.
class StreamParser {
 public:
  StreamParser(StreamWork& work, const ImportOptions& options, std::string mapping_name)
      : mapping_name_(std::move(mapping_name)),
        work_(work),
        mapping_(*work.mapping),
        options_(options) {
    row_.resize(mapping_.channels.size());
    start_chunk();
  }

  void parse(const SourceFile& file, FileReport& report) {
    CsvReader reader = CsvReader::borrow(file.text, file.display);
    if (reader.empty()) {
      // A recorder killed while opening its next file leaves an empty one; skip mode keeps going.
      const std::string issue = format_issue(file.display, CsvIssue{1, 0, "", "empty file"});
      if (options_.on_error == OnError::Stop) {
        throw Error(issue +
                    "; nothing was imported (--on-error skip would skip this empty file "
                    "and import the rest)");
      }
      report.reasons.push_back(issue);
      return;
    }
    reader.read_header();
    resolve_columns(reader, file.display);
    report_ = &report;
    while (true) {
      CsvStatus status = reader.next();
      if (status == CsvStatus::End) break;
      const std::int64_t row_index = rows_seen_++;
      if (status == CsvStatus::Bad) {
        bad_row(file.display, reader.issue());
        continue;
      }
      if (!parse_row(reader, row_index)) {
        bad_row(file.display, issue_);
        continue;
      }
      store_row(file, reader.line(), report);
    }
    report_ = nullptr;
  }

  // Closes the last chunk and any pending drop of skipped row-time rows.
  void finish() {
    if (pending_skipped_ > 0 && mapping_.period_ns) {
      const std::int64_t end = mapping_.start_ns + (rows_seen_ - 1) * *mapping_.period_ns;
      add_drop(have_prev_ ? prev_recv_ : end, end, pending_skipped_,
               std::to_string(pending_skipped_) + " skipped row(s) at the end");
    }
    if (!chunk_.empty()) work_.chunks.push_back(std::move(chunk_));
  }

 private:
  std::size_t column(const CsvReader& reader, const std::string& name, const std::string& role,
                     const std::string& file) {
    auto index = reader.column_index(name);
    if (!index) {
      throw Error(file + ": line 1: no column \"" + name + "\" (" + role + " of stream '" +
                  mapping_.name + "' in " + mapping_name_ +
                  "); the header has: " + reader.header_list());
    }
    if (reader.duplicated(name)) {
      throw Error(file + ": line 1: the column \"" + name + "\" (" + role +
                  ") appears more than once in the header");
    }
    return *index;
  }

  void resolve_columns(const CsvReader& reader, const std::string& file) {
    header_ = &reader.header();
    if (mapping_.receive_time) {
      recv_col_ = column(reader, mapping_.receive_time->column, "receive time", file);
    }
    if (mapping_.source_time) {
      src_col_ = column(reader, mapping_.source_time->column, "source time", file);
    }
    if (mapping_.sequence_column) {
      seq_col_ = column(reader, *mapping_.sequence_column, "sequence number", file);
    }
    value_cols_.clear();
    for (const auto& ch : mapping_.channels) {
      value_cols_.push_back(column(reader, ch.column, "channel '" + ch.spec.name + "'", file));
    }
  }

  bool fail(const CsvReader& reader, std::size_t col, std::string what) {
    issue_ = CsvIssue{reader.line(), col + 1, (*header_)[col], std::move(what)};
    return false;
  }

  bool parse_time(const CsvReader& reader, std::size_t col, TimeUnit unit, std::int64_t& out) {
    std::string_view field = reader.fields()[col];
    if (auto t = parse_time_ns(field, unit)) {
      out = *t;
      return true;
    }
    return fail(reader, col,
                std::string(trim_blanks(field).empty() ? "empty time field" : "bad time") +
                    ": expected a time in " + std::string(to_string(unit)) +
                    (unit == TimeUnit::Nanoseconds ? " (an integer)" : "") + ", found " +
                    quote_for_message(field));
  }

  // Parses the mapped fields of the current row into recv_/src_/seq_/row_. Nothing is stored
  // until every field parsed, so a bad row leaves no trace.
  bool parse_row(const CsvReader& reader, std::int64_t row_index) {
    if (mapping_.period_ns) {
      std::int64_t offset = 0;
      if (__builtin_mul_overflow(row_index, *mapping_.period_ns, &offset) ||
          __builtin_add_overflow(mapping_.start_ns, offset, &recv_)) {
        // Every later row would be beyond it too: the mapping is wrong, not this row.
        throw Error(reader.file_name() + ": line " + std::to_string(reader.line()) + ": row " +
                    std::to_string(row_index) + " of row_time (start_s + row x period_s) is " +
                    "beyond the nanosecond clock's range (about 292 years either side of 1970)");
      }
    } else if (!parse_time(reader, recv_col_, mapping_.receive_time->unit, recv_)) {
      return false;
    }
    if (mapping_.source_time && !parse_time(reader, src_col_, mapping_.source_time->unit, src_)) {
      return false;
    }
    if (mapping_.sequence_column) {
      std::string_view field = reader.fields()[seq_col_];
      auto s = parse_int(field);
      if (!s) {
        return fail(reader, seq_col_,
                    "expected an integer sequence number, found " + quote_for_message(field));
      }
      seq_ = *s;
    }
    row_no_reading_ = 0;
    row_non_finite_ = 0;
    for (std::size_t i = 0; i < value_cols_.size(); ++i) {
      std::string_view field = reader.fields()[value_cols_[i]];
      if (trim_blanks(field).empty()) {  // no reading of this channel in this row
        row_[i] = kNaN;
        ++row_no_reading_;
        continue;
      }
      auto v = parse_double(field);
      if (!v) {
        return fail(reader, value_cols_[i],
                    "expected a number (or an empty field), found " + quote_for_message(field));
      }
      if (!std::isfinite(*v)) {  // nan/inf text: no reading, never a value
        row_[i] = kNaN;
        ++row_no_reading_;
        ++row_non_finite_;
        continue;
      }
      const ChannelMapping& ch = mapping_.channels[i];
      row_[i] = *v * ch.scale + ch.offset;
    }
    return true;
  }

  void bad_row(const std::string& file, const CsvIssue& issue) {
    if (options_.on_error == OnError::Stop) {
      throw Error(format_issue(file, issue) +
                  "; nothing was imported (--on-error skip would skip this row and every other "
                  "bad row, list them per file, and import the rest)");
    }
    ++report_->skipped;
    if (report_->reasons.size() < options_.max_reasons) {
      report_->reasons.push_back(format_issue(file, issue));
    }
    if (mapping_.period_ns) ++pending_skipped_;
  }

  void add_drop(std::int64_t start, std::int64_t end, std::int64_t lost, std::string note) {
    GapRecord g;
    g.kind = GapKind::Drop;
    g.start_ns = start;
    g.end_ns = end;
    g.lost = lost;
    g.note = std::move(note);
    work_.gaps.push_back(std::move(g));
    ++work_.report.drops;
    work_.report.lost += lost;
  }

  void store_row(const SourceFile& file, std::size_t line, FileReport& report) {
    StreamReport& sr = work_.report;
    report.no_reading += row_no_reading_;
    report.non_finite += row_non_finite_;
    sr.no_reading += row_no_reading_;
    if (have_prev_) {
      if (recv_ < prev_recv_) {
        ++report.out_of_order;
        ++sr.out_of_order;
      } else if (recv_ == prev_recv_) {
        ++report.duplicate_times;
        ++sr.duplicate_times;
      }
      // Holes are measured from the latest time seen, so one late row does not fake a hole.
      if (!mapping_.period_ns && recv_ - max_recv_ > mapping_.max_hole_ns) {
        GapRecord g;
        g.kind = GapKind::Hole;
        g.start_ns = max_recv_;
        g.end_ns = recv_;
        g.note = "no receive time for " + seconds_text(recv_ - max_recv_) + " s before " +
                 file.name + " line " + std::to_string(line);
        work_.gaps.push_back(std::move(g));
        ++sr.holes;
        sr.longest_hole_ns = std::max(sr.longest_hole_ns, recv_ - max_recv_);
      }
      if (pending_skipped_ > 0) {
        add_drop(prev_recv_, recv_, pending_skipped_,
                 std::to_string(pending_skipped_) + " skipped row(s) before " + file.name +
                     " line " + std::to_string(line));
      }
      max_recv_ = std::max(max_recv_, recv_);
      sr.first_ns = std::min(sr.first_ns, recv_);
      sr.last_ns = std::max(sr.last_ns, recv_);
    } else {
      if (pending_skipped_ > 0) {
        add_drop(mapping_.start_ns, recv_, pending_skipped_,
                 std::to_string(pending_skipped_) + " skipped row(s) at the start");
      }
      max_recv_ = recv_;
      sr.first_ns = recv_;
      sr.last_ns = recv_;
    }
    pending_skipped_ = 0;
    if (mapping_.sequence_column) {
      if (have_prev_seq_) {
        if (seq_ > prev_seq_ + 1) {
          add_drop(prev_recv_, recv_, seq_ - prev_seq_ - 1,
                   "sequence jumps from " + std::to_string(prev_seq_) + " to " +
                       std::to_string(seq_) + " at " + file.name + " line " + std::to_string(line));
        } else if (seq_ <= prev_seq_) {
          ++sr.sequence_repeats;
        }
      }
      prev_seq_ = seq_;
      have_prev_seq_ = true;
    }
    prev_recv_ = recv_;
    have_prev_ = true;

    chunk_.recv_ns.push_back(recv_);
    if (mapping_.source_time) chunk_.src_ns.push_back(src_);
    if (mapping_.sequence_column) chunk_.seq.push_back(seq_);
    chunk_.values.insert(chunk_.values.end(), row_.begin(), row_.end());
    ++report.rows;
    ++sr.samples;
    if (chunk_.size() >= options_.chunk_rows) {
      work_.chunks.push_back(std::move(chunk_));
      start_chunk();
    }
  }

  void start_chunk() {
    chunk_ = SampleBatch{};
    chunk_.channels = mapping_.channels.size();
    chunk_.recv_ns.reserve(options_.chunk_rows);
    if (mapping_.source_time) chunk_.src_ns.reserve(options_.chunk_rows);
    if (mapping_.sequence_column) chunk_.seq.reserve(options_.chunk_rows);
    chunk_.values.reserve(options_.chunk_rows * chunk_.channels);
  }

 private:
  std::string mapping_name_;
  StreamWork& work_;
  const StreamMapping& mapping_;
  const ImportOptions& options_;
  FileReport* report_ = nullptr;
  const std::vector<std::string>* header_ = nullptr;
  std::size_t recv_col_ = 0, src_col_ = 0, seq_col_ = 0;
  std::vector<std::size_t> value_cols_;
  CsvIssue issue_;
  SampleBatch chunk_;
  std::vector<double> row_;
  std::int64_t recv_ = 0, src_ = 0, seq_ = 0;
  std::int64_t row_no_reading_ = 0, row_non_finite_ = 0;
  std::int64_t rows_seen_ = 0;  // data rows of the stream so far, bad ones included
  std::int64_t pending_skipped_ = 0;
  bool have_prev_ = false, have_prev_seq_ = false;
  std::int64_t prev_recv_ = 0, max_recv_ = 0, prev_seq_ = 0;
};

std::string describe_channels(const StreamSpec& spec) {
  std::string out;
  for (const auto& ch : spec.channels) {
    if (!out.empty()) out += ", ";
    out += ch.name + " [" + ch.unit + "] " + std::string(to_string(ch.role));
    if (ch.resolution) out += " resolution " + format_double(*ch.resolution);
    if (ch.is_angle) out += " angle";
  }
  return out + (spec.has_source_time ? "; with source time" : "; receive time only");
}

bool same_stream(const StreamSpec& a, const StreamSpec& b) {
  if (a.has_source_time != b.has_source_time || a.channels.size() != b.channels.size()) {
    return false;
  }
  for (std::size_t i = 0; i < a.channels.size(); ++i) {
    const ChannelSpec& x = a.channels[i];
    const ChannelSpec& y = b.channels[i];
    if (x.name != y.name || x.role != y.role || x.unit != y.unit || x.is_angle != y.is_angle ||
        x.resolution != y.resolution) {
      return false;
    }
  }
  return true;
}

// Refusals that depend on what the mission already holds. Run before parsing (to fail fast)
// and again inside the write transaction (authoritative).
void check_against_mission(MissionStore& store, const MissionInfo& mission, const Mapping& mapping,
                           const std::vector<SourceFile>& files) {
  if (mission.state == MissionState::Recording && !store.database().path().empty()) {
    if (auto pid = MissionLock::holder(store.database().path(), mission.id)) {
      throw Error("mission '" + mission.meta.name + "' is being recorded (pid " +
                  std::to_string(*pid) + "); import into it after the recording ends");
    }
  }
  for (const SourceFile& f : files) {
    if (!store.has_import(mission.id, f.sha256)) continue;
    // The first file already imported ends the check: the mission's imports are read only then.
    std::string as;
    for (const auto& r : store.imports(mission.id)) {
      if (r.sha256 == f.sha256) as = r.file_name;
    }
    throw Error(f.display + " is already imported into mission '" + mission.meta.name + "' (as " +
                as + ", same content SHA-256 " + f.sha256.substr(0, 12) +
                "...); nothing was imported. The same file may go into a different mission.");
  }
  for (const StreamMapping& s : mapping.streams) {
    auto existing = store.find_stream(mission.id, s.name);
    if (!existing) continue;
    StreamSpec wanted = s.spec();
    if (!same_stream(existing->spec, wanted)) {
      throw Error(mapping.path.string() + ": stream '" + s.name + "' does not match stream '" +
                  s.name + "' of mission '" + mission.meta.name + "': the mission has " +
                  describe_channels(existing->spec) + "; the mapping declares " +
                  describe_channels(wanted) + " (import into a new mission instead)");
    }
  }
}

}  // namespace

OnError parse_on_error(std::string_view text) {
  if (text == "stop") return OnError::Stop;
  if (text == "skip") return OnError::Skip;
  throw Error("unknown --on-error policy '" + std::string(text) + "' (expected stop or skip)");
}

bool natural_less(std::string_view a, std::string_view b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (is_digit(a[i]) && is_digit(b[j])) {
      std::size_t ie = i, je = j;
      while (ie < a.size() && is_digit(a[ie])) ++ie;
      while (je < b.size() && is_digit(b[je])) ++je;
      std::string_view x = a.substr(i, ie - i), y = b.substr(j, je - j);
      while (x.size() > 1 && x.front() == '0') x.remove_prefix(1);
      while (y.size() > 1 && y.front() == '0') y.remove_prefix(1);
      if (x.size() != y.size()) return x.size() < y.size();
      if (x != y) return x < y;
      i = ie;
      j = je;
      continue;
    }
    if (a[i] != b[j]) {
      return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
    }
    ++i;
    ++j;
  }
  if (i < a.size() || j < b.size()) return i == a.size() && j < b.size();
  return a < b;  // equal but for leading zeros
}

std::optional<std::int64_t> parse_time_ns(std::string_view field, TimeUnit unit) {
  std::string_view s = trim_blanks(field);
  if (s.empty()) return std::nullopt;
  const std::int64_t factor = ns_per_unit(unit);
  std::size_t i = 0;
  bool negative = false;
  if (s[i] == '+' || s[i] == '-') {
    negative = s[i] == '-';
    ++i;
  }
  constexpr std::uint64_t kMax =
      static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  std::uint64_t whole = 0;
  std::size_t digits = 0;
  for (; i < s.size() && is_digit(s[i]); ++i, ++digits) {
    if (whole > (kMax - 9) / 10) return std::nullopt;
    whole = whole * 10 + static_cast<std::uint64_t>(s[i] - '0');
  }
  std::uint64_t frac9 = 0;  // the first nine fraction digits, as nanoseconds of one unit
  if (i < s.size() && s[i] == '.') {
    ++i;
    std::uint64_t place = 100'000'000;
    for (; i < s.size() && is_digit(s[i]); ++i, ++digits) {
      frac9 += static_cast<std::uint64_t>(s[i] - '0') * place;
      place /= 10;  // digits beyond the ninth are truncated (below 1 ns for unit s)
    }
  }
  if (i != s.size()) {
    // Exponent forms and other spellings: through double (exact enough for their precision).
    auto v = parse_double(s);
    if (!v || !std::isfinite(*v)) return std::nullopt;
    const double ns = *v * static_cast<double>(factor);
    if (std::fabs(ns) >= 9.2e18) return std::nullopt;
    return static_cast<std::int64_t>(std::llround(ns));
  }
  if (digits == 0) return std::nullopt;
  const auto f = static_cast<std::uint64_t>(factor);
  if (whole > kMax / f) return std::nullopt;
  std::uint64_t total = whole * f + frac9 * f / 1'000'000'000;
  if (total > kMax) return std::nullopt;
  auto value = static_cast<std::int64_t>(total);
  return negative ? -value : value;
}

std::vector<std::string> resolve_files(const fs::path& dir, const StreamMapping& stream,
                                       const std::string& mapping) {
  std::vector<std::string> out;
  for (const std::string& pattern : stream.files) {
    const auto slash = pattern.rfind('/');
    const std::string sub = slash == std::string::npos ? "" : pattern.substr(0, slash);
    const std::string name_pattern =
        slash == std::string::npos ? pattern : pattern.substr(slash + 1);
    const fs::path folder = sub.empty() ? dir : dir / sub;
    std::vector<std::string> matches;
    std::error_code ec;
    if (fs::is_directory(folder, ec)) {
      for (const auto& entry : fs::directory_iterator(folder, ec)) {
        if (!entry.is_regular_file(ec)) continue;
        const std::string name = entry.path().filename().string();
        if (::fnmatch(name_pattern.c_str(), name.c_str(), FNM_PERIOD) == 0) {
          std::string match = sub;
          if (!match.empty()) match += '/';
          matches.push_back(match + name);
        }
      }
    }
    if (matches.empty()) {
      // NOLINTBEGIN(performance-inefficient-string-concatenation): error message, built once
      throw Error(mapping + ": stream '" + stream.name + "': no file in " + folder.string() +
                  " matches \"" + name_pattern + "\"" +
                  (fs::is_directory(folder, ec) ? "" : " (no such directory)"));
      // NOLINTEND(performance-inefficient-string-concatenation)
    }
    std::sort(matches.begin(), matches.end(),
              [](const std::string& a, const std::string& b) { return natural_less(a, b); });
    for (auto& m : matches) {
      if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(std::move(m));
    }
  }
  return out;
}

ImportSummary import_files(MissionStore& store, const Mapping& mapping,
                           const ImportOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  const std::string mapping_name = mapping.path.string();
  if (options.chunk_rows == 0) throw Error("chunk_rows must be at least 1");

  // 1. Files: resolve, read whole, hash; each file once even when several streams use it.
  std::vector<SourceFile> files;
  std::vector<StreamWork> work(mapping.streams.size());
  for (std::size_t s = 0; s < mapping.streams.size(); ++s) {
    work[s].mapping = &mapping.streams[s];
    work[s].report.name = mapping.streams[s].name;
    for (const std::string& name : resolve_files(options.dir, mapping.streams[s], mapping_name)) {
      auto it = std::find_if(files.begin(), files.end(),
                             [&](const SourceFile& f) { return f.name == name; });
      if (it == files.end()) {
        SourceFile f;
        f.name = name;
        f.display = (options.dir / name).string();
        f.text = read_text_file(options.dir / name, f.display);
        f.sha256 = sha256_hex(f.text);
        for (const SourceFile& other : files) {
          if (other.sha256 == f.sha256) {
            throw Error(f.display + " has the same content as " + other.display + " (SHA-256 " +
                        f.sha256.substr(0, 12) +
                        "...); a file's content is imported once per mission");
          }
        }
        files.push_back(std::move(f));
        it = files.end() - 1;
      }
      it->streams.push_back(mapping.streams[s].name);
      work[s].files.push_back(static_cast<std::size_t>(it - files.begin()));
    }
  }
  if (auto existing = store.find_mission(options.mission)) {
    check_against_mission(store, *existing, mapping, files);
  }

  // 2. Parse every stream's files (outside the write transaction: it stays short).
  ImportSummary summary;
  summary.mission = options.mission;
  for (StreamWork& w : work) {
    StreamParser parser(w, options, mapping_name);
    for (std::size_t index : w.files) {
      FileReport report;
      report.stream = w.mapping->name;
      report.name = files[index].name;
      report.sha256 = files[index].sha256;
      parser.parse(files[index], report);
      summary.rows += report.rows;
      summary.skipped += report.skipped;
      summary.files.push_back(std::move(report));
    }
    parser.finish();
    w.report.files = static_cast<std::int64_t>(w.files.size());
  }

  // 3. One transaction for everything; the destructor rolls back on any exception.
  schema::Transaction tx(store.database());
  std::int64_t mission_id = 0;
  if (auto existing = store.find_mission(options.mission)) {
    check_against_mission(store, *existing, mapping, files);
    mission_id = existing->id;
  } else {
    MissionMeta meta = mapping.meta;
    meta.name = options.mission;
    mission_id = store.create_mission(meta, MissionState::Closed).id;
    store.set_state(mission_id, MissionState::Closed);  // also stamps closed_at
    summary.created = true;
  }
  for (StreamWork& w : work) {
    std::int64_t stream_id = 0;
    if (auto existing = store.find_stream(mission_id, w.mapping->name)) {
      stream_id = existing->id;
    } else {
      stream_id = store.add_stream(mission_id, w.mapping->spec());
    }
    for (const SampleBatch& chunk : w.chunks) store.append(stream_id, chunk);
    for (GapRecord& g : w.gaps) {
      g.stream_id = stream_id;
      store.add_gap(mission_id, g);
      summary.gaps.push_back(g);
    }
    summary.streams.push_back(w.report);
  }
  for (const SourceFile& f : files) {
    ImportRecord record;
    for (const auto& s : f.streams) {
      record.stream_name += (record.stream_name.empty() ? "" : ",") + s;
    }
    record.file_name = f.name;
    record.sha256 = f.sha256;
    for (const FileReport& r : summary.files) {
      if (r.name != f.name) continue;
      record.rows = std::max(record.rows, r.rows);
      record.skipped = std::max(record.skipped, r.skipped);
    }
    store.add_import(mission_id, record);
  }
  std::string message =
      "imported " + std::to_string(files.size()) + " file(s) with mapping " + mapping_name + ":";
  for (const StreamReport& r : summary.streams) {
    message += " " + r.name + " " + std::to_string(r.samples) + " rows;";
  }
  message += " " + std::to_string(summary.skipped) + " skipped";
  store.add_event(mission_id, "import", message);
  tx.commit();

  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return summary;
}

}  // namespace anemone::logger
