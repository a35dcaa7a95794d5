// Names are data, never syntax: a mission, stream, channel and sweep named with separators,
// quotes, path parts, markup, SQL, line breaks and non-ASCII text go through the real binary
// (sync, export, train, eval, predict, sweep, report) and come back verbatim; nothing stored is
// lost, no file lands outside the chosen folder, and every report escapes them.
#include <cmath>
#include <filesystem>
#include <set>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "anemone/logger/store.hpp"
#include "anemone/schema/database.hpp"
#include "support.hpp"

using namespace anemone;
using anemone::test::run_anemone;
namespace fs = std::filesystem;

namespace {

const std::string kMission =
    "x'); DROP TABLE missions;--\n<script>alert('m')</script> \xc3\xbc|a,b";
const std::string kControlStream = "ctl|\"a\",b";
const std::string kStateStream = "nav|state/../\xc5\x9b";
const std::string kInput = "tau,x";
const std::string kOutput = "depth \"m\"<script>";
// Also the ends of the preformatted blocks the spec text is shown in.
const std::string kSweep =
    "x'); DROP TABLE sweeps;-- <script>alert(\"s\")</script>\n```\n\\end{verbatim}";

// The list text of one name as --inputs takes it (pipeline.hpp join_option_list).
std::string quoted(const std::string& name) {
  std::string out = "\"";
  for (char c : name) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// A TOML basic string.
std::string toml_string(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out + "\"";
}

// The rows of an RFC 4180 CSV text (quoted fields may hold commas, quotes and line breaks).
std::vector<std::vector<std::string>> csv_rows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> fields(1);
  bool in_quotes = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_quotes) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        fields.back() += '"';
        ++i;
      } else if (c == '"') {
        in_quotes = false;
      } else {
        fields.back() += c;
      }
    } else if (c == '"') {
      in_quotes = true;
    } else if (c == ',') {
      fields.emplace_back();
    } else if (c == '\n') {
      rows.push_back(std::move(fields));
      fields.assign(1, "");
    } else {
      fields.back() += c;
    }
  }
  return rows;
}

std::vector<std::string> csv_header(const std::string& text) { return csv_rows(text).at(0); }

// A mission of 120 s at 10 Hz: a first-order response of the state to the control, with a 3 s
// hole in the state stream (a cut), written through the store into a real database file.
void make_mission(const fs::path& db_path) {
  auto db = schema::Database::open(db_path);
  logger::MissionStore store(db);
  auto m =
      store.create_mission({kMission, "rov <b>\"1\"</b>", "pool/../x", "op'r", "notes <script>"},
                           logger::MissionState::Closed);
  const auto ctl = store.add_stream(
      m.id,
      {kControlStream, "test", false, {{kInput, logger::Role::Control, "N", std::nullopt, false}}});
  const auto nav = store.add_stream(
      m.id,
      {kStateStream, "test", false, {{kOutput, logger::Role::State, "m", std::nullopt, false}}});
  logger::SampleBatch u;
  logger::SampleBatch y;
  u.channels = 1;
  y.channels = 1;
  double state = 0.0;
  for (int k = 0; k < 1200; ++k) {
    const double t = 0.1 * k;
    const double input = std::sin(0.3 * t) + (std::fmod(t, 20.0) < 10.0 ? 0.5 : -0.5);
    const std::int64_t at = std::int64_t{1'000'000'000} + std::int64_t{k} * 100'000'000;
    u.add(at, std::nullopt, k, std::span<const double>(&input, 1));
    if (t < 60.0 || t >= 63.0) y.add(at, std::nullopt, k, std::span<const double>(&state, 1));
    state = 0.9 * state + 0.1 * input;
  }
  schema::Transaction tx(db);
  store.append(ctl, u);
  store.append(nav, y);
  tx.commit();
}

std::int64_t count(schema::Database& db, const std::string& table) {
  auto s = db.prepare("SELECT count(*) FROM " + table);
  REQUIRE(s.step());
  return s.column_int(0);
}

// Every regular file under `dir`, relative to it.
std::set<std::string> files_under(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out.insert(fs::relative(e.path(), dir).string());
  }
  return out;
}

// `text` without its preformatted blocks: Markdown fences (a line of N >= 3 backticks up to the
// next line of exactly N) and LaTeX verbatim environments, where a stored string is shown as
// is and cannot act as markup. Fails when a block is not closed (a name broke out of it).
std::string outside_blocks(const std::string& text, bool latex) {
  std::string out;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t open = std::string::npos;
    std::string close;
    if (latex) {
      open = text.find("\\begin{verbatim}", at);
      close = "\n\\end{verbatim}";
    } else {
      for (std::size_t line = at; line < text.size(); line = text.find('\n', line) + 1) {
        const std::size_t ticks = text.find_first_not_of('`', line) - line;
        if (ticks >= 3) {
          open = line;
          close = "\n" + std::string(ticks, '`') + "\n";
          break;
        }
        if (text.find('\n', line) == std::string::npos) break;
      }
    }
    if (open == std::string::npos) break;
    const std::size_t end = text.find(close, open + 1);
    REQUIRE(end != std::string::npos);
    out += text.substr(at, open - at);
    at = end + close.size();
  }
  return out + text.substr(std::min(at, text.size()));
}

void check_escaped(const fs::path& report) {
  const std::string html = test::read_file(report / "report.html");
  CHECK(html.find("<script>") == std::string::npos);
  CHECK(html.find("&lt;script&gt;") != std::string::npos);
  const std::string md = outside_blocks(test::read_file(report / "report.md"), false);
  CHECK(md.find("<script>") == std::string::npos);
  CHECK(md.find("\\<script\\>") != std::string::npos);
  std::string tex = outside_blocks(test::read_file(report / "report.tex"), true);
  for (const auto& f : files_under(report / "tables"))
    tex += test::read_file(report / "tables" / f);
  CHECK(tex.find("<script>") == std::string::npos);
  CHECK(tex.find("\\textless{}script\\textgreater{}") != std::string::npos);
}

}  // namespace

TEST_CASE("hostile mission, stream, channel and sweep names are stored and shown verbatim",
          "[cli][names][slow]") {
  test::TempDir dir;
  const fs::path db = dir / "m.db";
  make_mission(db);
  const std::string d = db.string();

  auto missions = run_anemone({"--db", d, "missions", "--json"});
  INFO(missions.err);
  REQUIRE(missions.exit_code == 0);
  const auto listed = nlohmann::json::parse(missions.out)["missions"];
  REQUIRE(listed.size() == 1);
  CHECK(listed[0]["name"] == kMission);

  // The synchronizer's cut names the stream whole (it was a key "stream|a|b" parsed back).
  auto sync = run_anemone({"--db", d, "sync", "--mission", kMission, "--rate", "10", "--json"});
  INFO(sync.err);
  REQUIRE(sync.exit_code == 0);
  const auto ds = nlohmann::json::parse(sync.out);
  CHECK(ds["mission"] == kMission);
  REQUIRE(ds["cuts"].size() == 1);
  CHECK(ds["cuts"][0]["stream"] == kStateStream);
  CHECK(ds["cuts"][0]["start_s"].get<double>() == Approx(59.9));
  CHECK(ds["cuts"][0]["end_s"].get<double>() == Approx(63.0));

  // CSV headers quote the names (RFC 4180) and read back verbatim.
  const fs::path csv = dir / "out.csv";
  auto exported = run_anemone(
      {"--db", d, "export", "--mission", kMission, "--format", "csv", "--out", csv.string()});
  INFO(exported.err);
  REQUIRE(exported.exit_code == 0);
  CHECK(csv_header(test::read_file(csv)) ==
        std::vector<std::string>{"segment", "time_s", kInput, kOutput});

  const fs::path model = dir / "a.model";
  auto train = run_anemone({"--db",
                            d,
                            "train",
                            "--mission",
                            kMission,
                            "--rate",
                            "10",
                            "--inputs",
                            quoted(kInput),
                            "--outputs",
                            quoted(kOutput),
                            "--hidden",
                            "4",
                            "--epochs",
                            "3",
                            "--window",
                            "200",
                            "--seed",
                            "5",
                            "--patience",
                            "0",
                            "--out",
                            model.string()});
  INFO(train.err);
  REQUIRE(train.exit_code == 0);
  auto show = run_anemone({"model", "show", model.string(), "--json"});
  REQUIRE(show.exit_code == 0);
  CHECK(show.out.find(nlohmann::json(kInput).dump()) != std::string::npos);

  const fs::path predictions = dir / "pred.csv";
  auto eval = run_anemone({"--db", d, "eval", "--model", model.string(), "--mission", kMission,
                           "--horizon", "5", "--export-predictions", predictions.string()});
  INFO(eval.err);
  REQUIRE(eval.exit_code == 0);
  CHECK(csv_header(test::read_file(predictions)) ==
        std::vector<std::string>{"segment", "time_s", "warmup", kOutput, kOutput + "_model"});

  // The model report: every file inside the chosen folder, every stored string escaped.
  const fs::path model_report = dir / "model_report";
  auto report =
      run_anemone({"--db", d, "report", "--model", model.string(), "--mission", kMission, "--out",
                   model_report.string(), "--horizons", "5", "--format", "html,md,tex,csv"});
  INFO(report.err);
  REQUIRE(report.exit_code == 0);
  check_escaped(model_report);

  // A sweep named like an injection, on the mission, its report.
  const fs::path spec = dir / "hostile.toml";
  test::write_file(spec, "name = " + toml_string(kSweep) + "\n[data]\nmissions = [" +
                             toml_string(kMission) + "]\ninputs = [" + toml_string(kInput) +
                             "]\noutputs = [" + toml_string(kOutput) +
                             "]\nrate = 10\n[train]\nepochs = 3\nwindow = 200\npatience = 0\n"
                             "[grid]\nhidden = [\"4\"]\n[cv]\nscheme = \"blocked_kfold\"\n"
                             "folds = 2\nseeds = [1]\n[eval]\nhorizons = [5]\n");
  auto run = run_anemone({"--db", d, "sweep", "run", spec.string(), "--workers", "1", "--json"});
  INFO(run.err);
  REQUIRE(run.exit_code == 0);
  CHECK(nlohmann::json::parse(run.out)["failed"] == 0);
  auto results = run_anemone({"--db", d, "sweep", "results", "--json"});
  REQUIRE(results.exit_code == 0);
  const auto r = nlohmann::json::parse(results.out);
  CHECK(r["name"] == kSweep);
  for (const auto& t : r["trials"]) CHECK(t["metrics"]["5"].contains(kOutput));
  const fs::path sweep_csv = dir / "trials.csv";
  REQUIRE(run_anemone({"--db", d, "sweep", "results", "--csv", sweep_csv.string()}).exit_code == 0);
  const auto trial_rows = csv_rows(test::read_file(sweep_csv));
  REQUIRE(trial_rows.size() == 3);  // the header, one row per trial (one horizon, one output)
  REQUIRE(trial_rows[0].size() == 14);
  CHECK(trial_rows[0][9] == "output");
  for (std::size_t i = 1; i < trial_rows.size(); ++i) CHECK(trial_rows[i].at(9) == kOutput);
  const fs::path sweep_report = dir / "sweep_report";
  auto rep = run_anemone(
      {"--db", d, "report", "--out", sweep_report.string(), "--format", "html,md,tex,csv"});
  INFO(rep.err);
  REQUIRE(rep.exit_code == 0);
  check_escaped(sweep_report);

  // Nothing left the chosen paths, and every table is still there and whole.
  std::set<std::string> top;
  for (const auto& e : fs::directory_iterator(dir.path())) top.insert(e.path().filename().string());
  CHECK(top == std::set<std::string>{"m.db", "out.csv", "a.model", "a.model.checkpoint", "pred.csv",
                                     "model_report", "hostile.toml", "trials.csv", "sweep_report"});
  auto check_db = schema::Database::open(db);
  auto integrity = check_db.prepare("PRAGMA integrity_check");
  REQUIRE(integrity.step());
  CHECK(integrity.column_text(0) == "ok");
  CHECK(count(check_db, "missions") == 1);
  CHECK(count(check_db, "sweeps") == 1);
  CHECK(count(check_db, "trials") == 2);
}
