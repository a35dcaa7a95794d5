#pragma once
// Locale-independent number formatting and parsing (std::to_chars / std::from_chars).
//
// Qt and other libraries may call setlocale(LC_ALL, ""), which would make printf and iostreams
// write decimal commas in some locales. Everything anemone writes for machines (CSV, JSON, SQL
// text) goes through these functions, and format_double() output reads back to the same double.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace anemone {

// Shortest representation that parses back exactly ("0.1", "1e-300", "nan", "inf", "-inf").
std::string format_double(double value);

// Fixed notation with `digits` decimals, for human-facing tables ("12.35").
std::string format_fixed(double value, int digits);

std::string format_int(std::int64_t value);

// `text` without the blanks (spaces, tabs) around it and the carriage returns after it: a field
// of a hand-edited file as its reader means it.
std::string_view trim_blanks(std::string_view text);

// Parses a whole field (surrounding blanks allowed) as a double, accepting "nan", "inf",
// "-inf", "infinity" in any case; nullopt for anything else, including an empty field.
std::optional<double> parse_double(std::string_view text);

// Parses a whole field as a signed 64-bit integer; nullopt on failure or overflow.
std::optional<std::int64_t> parse_int(std::string_view text);

}  // namespace anemone
