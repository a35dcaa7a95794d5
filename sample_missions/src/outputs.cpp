// The simulator's outputs: the mission store, CSV files with their import mapping, JSON lines.
#include <algorithm>
#include <cmath>
#include <fstream>

#include "anemone/sample_missions/simulator.hpp"
#include "anemone/schema/database.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::sample_missions {

namespace {

// The rows [begin, end) of a batch as a batch of their own.
logger::SampleBatch slice(const logger::SampleBatch& b, std::size_t begin, std::size_t end) {
  logger::SampleBatch out;
  out.channels = b.channels;
  out.recv_ns.assign(b.recv_ns.begin() + begin, b.recv_ns.begin() + end);
  if (!b.src_ns.empty()) out.src_ns.assign(b.src_ns.begin() + begin, b.src_ns.begin() + end);
  if (!b.seq.empty()) out.seq.assign(b.seq.begin() + begin, b.seq.begin() + end);
  out.values.assign(b.values.begin() + begin * b.channels, b.values.begin() + end * b.channels);
  return out;
}

void append_chunked(logger::MissionStore& store, std::int64_t stream_id,
                    const logger::SampleBatch& batch, std::size_t rows) {
  for (std::size_t i = 0; i < batch.size(); i += rows) {
    store.append(stream_id, slice(batch, i, std::min(batch.size(), i + rows)));
  }
}

// A value for the files: empty for "no reading".
std::string field(double v) { return std::isfinite(v) ? format_double(v) : std::string(); }

void write_text(const std::filesystem::path& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
  f.flush();
  if (!f) throw Error("cannot write " + path.string());
}

// Source times are whole milliseconds and receive times whole microseconds (simulate() makes
// them so), which lets the files hold integers that convert to nanoseconds exactly.
std::string csv_of(const logger::SampleBatch& b, const std::vector<std::string>& names) {
  std::string out = "seq,t_ms,recv_us";
  for (const auto& n : names) out += "," + n;
  out += '\n';
  out.reserve(b.size() * (12 + 8 * b.channels));
  for (std::size_t i = 0; i < b.size(); ++i) {
    out += format_int(b.seq[i]);
    out += ',';
    out += format_int(b.src_ns[i] / 1'000'000);
    out += ',';
    out += format_int(b.recv_ns[i] / 1'000);
    for (std::size_t c = 0; c < b.channels; ++c) {
      out += ',';
      out += field(b.value(i, c));
    }
    out += '\n';
  }
  return out;
}

std::string channel_toml(const logger::ChannelSpec& c) {
  std::string out = "\n[[stream.channel]]\nname = \"" + c.name + "\"\ncolumn = \"" + c.name +
                    "\"\nunit = \"" + c.unit + "\"\nrole = \"" +
                    std::string(logger::to_string(c.role)) + "\"\n";
  if (c.resolution) out += "resolution = " + format_double(*c.resolution) + "\n";
  if (c.is_angle) out += "angle = true\n";
  return out;
}

std::string stream_toml(const logger::StreamSpec& s) {
  std::string out = "\n[[stream]]\nname = \"" + s.name + "\"\nfiles = [\"" + s.name +
                    ".csv\"]\n"
                    "receive_time = { column = \"recv_us\", unit = \"us\" }\n"
                    "source_time = { column = \"t_ms\", unit = \"ms\" }\n"
                    "sequence = { column = \"seq\" }\n";
  for (const auto& c : s.channels) out += channel_toml(c);
  return out;
}

void check_whole_units(const logger::SampleBatch& b, const char* stream) {
  for (std::size_t i = 0; i < b.size(); ++i) {
    if (b.src_ns[i] % 1'000'000 != 0 || b.recv_ns[i] % 1'000 != 0) {
      throw Error(std::string("stream '") + stream +
                  "': CSV output needs source times in whole ms and receive times in whole us");
    }
  }
}

}  // namespace

logger::MissionInfo write_mission(logger::MissionStore& store, const logger::MissionMeta& meta,
                                  const SimulatedMission& mission, std::size_t rows_per_chunk) {
  if (rows_per_chunk == 0) rows_per_chunk = 1;
  schema::Transaction tx(store.database());
  logger::MissionInfo info = store.create_mission(meta, logger::MissionState::Recording);
  const std::int64_t control = store.add_stream(info.id, control_stream_spec());
  const std::int64_t state = store.add_stream(info.id, state_stream_spec());
  append_chunked(store, control, mission.control, rows_per_chunk);
  append_chunked(store, state, mission.state, rows_per_chunk);
  store.set_axis_control(info.id, mission.axis_control);
  store.add_event(info.id, "simulated",
                  "plan " + mission.plan + ", seed " + std::to_string(mission.seed) + ", " +
                      format_fixed(mission.duration_s, 2) + " s");
  store.set_state(info.id, logger::MissionState::Closed);
  tx.commit();
  return store.get_mission(meta.name);
}

std::string mapping_toml() {
  std::string out =
      "# Import mapping for the simulated sample missions (sample_missions/transit/, approach/,\n"
      "# sysid/, or any folder written by `anemone simulate --csv DIR`):\n"
      "#   anemone import --mission NAME --mapping sample_missions/mappings/sample_rov.toml \\\n"
      "#     --dir sample_missions/transit\n"
      "# Times are integers: t_ms = the vehicle's clock [ms since the Unix epoch], recv_us =\n"
      "# when the topside received the sample [us since the Unix epoch]. An empty depth field\n"
      "# is \"no reading\" (depth is sampled at 10 Hz, heading at 20 Hz). The files do not say\n"
      "# how each axis was commanded (autopilot or open loop): an imported mission's record of it\n"
      "# is empty; sample_missions/README.md gives it for each plan.\n"
      "\n[mission]\nvehicle = \"BlueROV2 Heavy (simulated)\"\n";
  out += stream_toml(control_stream_spec());
  out += stream_toml(state_stream_spec());
  return out;
}

std::vector<std::filesystem::path> write_csv(const SimulatedMission& mission,
                                             const std::filesystem::path& dir) {
  check_whole_units(mission.control, "control");
  check_whole_units(mission.state, "state");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error("cannot create directory " + dir.string() + ": " + ec.message());
  std::vector<std::filesystem::path> files = {dir / "control.csv", dir / "state.csv",
                                              dir / "mapping.toml"};
  write_text(files[0], csv_of(mission.control, {"tau_x", "tau_z", "tau_N"}));
  write_text(files[1], csv_of(mission.state, {"depth", "heading"}));
  write_text(files[2], mapping_toml());
  return files;
}

std::vector<TimedLine> json_lines(const SimulatedMission& mission) {
  std::vector<TimedLine> lines;
  lines.reserve(mission.control.size() + mission.state.size());
  // Seconds as an exact decimal ("1669909208.879"), from the integer nanoseconds: converting to
  // a double first would print digits the vehicle's clock never had.
  auto seconds = [](std::int64_t ns) {
    const bool negative = ns < 0;
    const std::uint64_t a = negative ? 0 - static_cast<std::uint64_t>(ns) : ns;
    std::string frac = std::to_string(a % 1'000'000'000ull);
    frac.insert(0, 9 - frac.size(), '0');
    while (!frac.empty() && frac.back() == '0') frac.pop_back();
    std::string out = (negative ? "-" : "") + std::to_string(a / 1'000'000'000ull);
    if (!frac.empty()) out += "." + frac;
    return out;
  };
  const char* control_names[] = {"tau_x", "tau_z", "tau_N"};
  const char* state_names[] = {"depth", "heading"};
  auto add = [&](const logger::SampleBatch& b, const char* stream, const char* const* names) {
    for (std::size_t i = 0; i < b.size(); ++i) {
      std::string text = std::string("{\"stream\":\"") + stream +
                         "\",\"t\":" + seconds(b.src_ns[i]) + ",\"seq\":" + format_int(b.seq[i]);
      for (std::size_t c = 0; c < b.channels; ++c) {
        const double v = b.value(i, c);
        if (!std::isfinite(v)) continue;  // a missing key is "no reading"
        text += ",\"";
        text += names[c];
        text += "\":";
        text += format_double(v);
      }
      text += '}';
      lines.push_back({b.src_ns[i], std::move(text)});
    }
  };
  add(mission.control, "control", control_names);
  add(mission.state, "state", state_names);
  // Stable: control before state on equal source times.
  std::stable_sort(lines.begin(), lines.end(),
                   [](const TimedLine& a, const TimedLine& b) { return a.src_ns < b.src_ns; });
  return lines;
}

}  // namespace anemone::sample_missions
