#include "anemone/schema/clock.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>

namespace anemone {

std::int64_t unix_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string iso8601_from_ns(std::int64_t ns) {
  std::int64_t seconds = ns >= 0 ? ns / 1'000'000'000 : (ns - 999'999'999) / 1'000'000'000;
  auto millis = static_cast<int>((ns - seconds * 1'000'000'000) / 1'000'000);
  std::time_t t = static_cast<std::time_t>(seconds);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, millis);
  return buffer;
}

std::string utc_now_iso8601() { return iso8601_from_ns(unix_now_ns()); }

std::optional<std::int64_t> ns_from_seconds(double seconds) {
  if (!std::isfinite(seconds) || std::fabs(seconds) > kMaxClockSeconds) return std::nullopt;
  return std::llround(seconds * 1e9);
}

}  // namespace anemone
