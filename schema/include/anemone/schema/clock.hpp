#pragma once
// Wall-clock helpers: UTC ISO 8601 strings for everything stored or printed as absolute time.

#include <cstdint>
#include <optional>
#include <string>

namespace anemone {

// Now, as "2026-12-13T14:58:56.123Z".
std::string utc_now_iso8601();

// Nanoseconds since the Unix epoch as "YYYY-MM-DDTHH:MM:SS.mmmZ".
std::string iso8601_from_ns(std::int64_t ns_since_epoch);

// Nanoseconds since the Unix epoch, now.
std::int64_t unix_now_ns();

// The largest |seconds| that int64 nanoseconds hold, rounded down: 9.2e9 s, about 292 years.
// Times and durations given in seconds beyond it would wrap around.
inline constexpr double kMaxClockSeconds = 9.2e9;

// Seconds as int64 nanoseconds (rounded); nullopt when not finite or beyond kMaxClockSeconds.
std::optional<std::int64_t> ns_from_seconds(double seconds);

}  // namespace anemone
