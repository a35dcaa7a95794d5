#include "anemone/logger/csv.hpp"

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::logger {
namespace {

std::string hex_byte(unsigned char c) {
  char buffer[8];
  std::snprintf(buffer, sizeof buffer, "0x%02x", static_cast<unsigned>(c));
  return buffer;
}

// Length of the valid UTF-8 sequence starting at s[0] (a byte >= 0x80), or 0 when invalid
// (stray continuation byte, truncated sequence, overlong form, surrogate, beyond U+10FFFF).
std::size_t utf8_sequence(const unsigned char* s, std::size_t available) {
  const unsigned char c = s[0];
  std::size_t n = 0;
  unsigned lo = 0x80, hi = 0xbf;  // allowed range of the second byte
  if (c >= 0xc2 && c <= 0xdf) {
    n = 2;
  } else if (c >= 0xe0 && c <= 0xef) {
    n = 3;
    if (c == 0xe0) lo = 0xa0;
    if (c == 0xed) hi = 0x9f;
  } else if (c >= 0xf0 && c <= 0xf4) {
    n = 4;
    if (c == 0xf0) lo = 0x90;
    if (c == 0xf4) hi = 0x8f;
  } else {
    return 0;
  }
  if (available < n) return 0;
  if (s[1] < lo || s[1] > hi) return 0;
  for (std::size_t i = 2; i < n; ++i) {
    if (s[i] < 0x80 || s[i] > 0xbf) return 0;
  }
  return n;
}

// Bytes that need no attention while splitting: printable ASCII and tab, except ',' and '"'.
constexpr std::array<bool, 256> make_plain() {
  std::array<bool, 256> t{};
  for (int c = 0x20; c < 0x7f; ++c) t[static_cast<std::size_t>(c)] = true;
  t['\t'] = true;
  t[','] = false;
  t['"'] = false;
  return t;
}
constexpr std::array<bool, 256> kPlain = make_plain();

}  // namespace

std::string format_issue(std::string_view file, const CsvIssue& issue) {
  std::string out(file);
  out += ": line ";
  out += std::to_string(issue.line);
  if (issue.column > 0) {
    out += ", column ";
    out += std::to_string(issue.column);
    if (!issue.column_name.empty()) {
      out += " (";
      out += issue.column_name;
      out += ')';
    }
  }
  out += ": ";
  out += issue.what;
  return out;
}

std::string quote_for_message(std::string_view field) {
  constexpr std::size_t kMax = 40;
  std::string out = "\"";
  for (std::size_t i = 0; i < field.size() && i < kMax; ++i) {
    auto c = static_cast<unsigned char>(field[i]);
    if (c < 0x20 || c >= 0x7f) {
      out += "\\x";
      out += hex_byte(c).substr(2);
    } else {
      out += static_cast<char>(c);
    }
  }
  if (field.size() > kMax) out += "...";
  out += '"';
  return out;
}

CsvReader::CsvReader(std::unique_ptr<std::string> owned, std::string_view text,
                     std::string file_name)
    : owned_(std::move(owned)), text_(text), file_name_(std::move(file_name)) {
  if (text_.size() >= 3 && text_.compare(0, 3, "\xEF\xBB\xBF") == 0) pos_ = 3;
}

CsvReader::CsvReader(std::string text, std::string file_name)
    : CsvReader(std::make_unique<std::string>(std::move(text)), {}, std::move(file_name)) {
  text_ = *owned_;
  if (text_.size() >= 3 && text_.compare(0, 3, "\xEF\xBB\xBF") == 0) pos_ = 3;
}

CsvReader CsvReader::borrow(std::string_view text, std::string file_name) {
  return CsvReader(nullptr, text, std::move(file_name));
}

std::string read_text_file(const std::filesystem::path& path, const std::string& file_name) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw Error("cannot open " + file_name + ": " + std::strerror(errno));
  }
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0, std::ios::beg);
  std::string text;
  if (size > 0) {
    text.resize(static_cast<std::size_t>(size));
    in.read(text.data(), size);
  }
  if (!in && size > 0) throw Error("cannot read " + file_name + ": " + std::strerror(errno));
  return text;
}

CsvReader CsvReader::from_file(const std::filesystem::path& path, std::string file_name) {
  std::string text = read_text_file(path, file_name);
  return CsvReader(std::move(text), std::move(file_name));
}

bool CsvReader::empty() const {
  for (std::size_t i = pos_; i < text_.size(); ++i) {
    char c = text_[i];
    if (c != ' ' && c != '\t' && c != '\r' && c != '\n') return false;
  }
  return true;
}

bool CsvReader::next_line(std::size_t& begin, std::size_t& end) {
  while (pos_ < text_.size()) {
    begin = pos_;
    const void* nl = std::memchr(text_.data() + pos_, '\n', text_.size() - pos_);
    end = nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - text_.data()) : text_.size();
    pos_ = nl ? end + 1 : text_.size();
    line_ = next_line_++;
    if (end > begin && text_[end - 1] == '\r') --end;  // CRLF
    if (end > begin) return true;                      // blank lines are not records
  }
  return false;
}

bool CsvReader::fail(std::size_t column, std::string what) {
  issue_ = CsvIssue{line_, column, "", std::move(what)};
  if (column > 0 && column <= header_.size()) issue_.column_name = header_[column - 1];
  return false;
}

bool CsvReader::split(std::size_t begin, std::size_t end) {
  fields_.clear();
  const auto* p = reinterpret_cast<const unsigned char*>(text_.data());
  // Checks one byte at p[i] (not ',' or '"'); advances i over a UTF-8 sequence. Returns false
  // (with issue_ set) on binary data.
  auto check = [&](std::size_t& i, std::size_t column) {
    const unsigned char c = p[i];
    if (c >= 0x20 && c < 0x7f) return true;
    if (c == '\t') return true;
    if (c < 0x80) {
      return fail(column, "binary data (byte " + hex_byte(c) + ") where text was expected");
    }
    std::size_t n = utf8_sequence(p + i, end - i);
    if (n == 0) {
      return fail(column, "invalid UTF-8 (byte " + hex_byte(c) + ") where text was expected");
    }
    i += n - 1;
    return true;
  };

  // Fast path, the common case: no quotes, fields are views into text_. Printable ASCII
  // needs no further look, so the loop tests one table entry per byte.
  if (std::memchr(p + begin, '"', end - begin) == nullptr) {
    std::size_t start = begin;
    std::size_t column = 1;
    for (std::size_t i = begin; i < end; ++i) {
      if (kPlain[p[i]]) continue;
      if (p[i] == ',') {
        fields_.emplace_back(text_.data() + start, i - start);
        start = i + 1;
        ++column;
      } else if (!check(i, column)) {
        return false;
      }
    }
    fields_.emplace_back(text_.data() + start, end - start);
    return true;
  }

  // Quoted fields: unescape into scratch_. Reserving the line's length first means scratch_
  // never reallocates while views into it are being collected (unescaping only shrinks).
  scratch_.clear();
  scratch_.reserve(end - begin);
  std::vector<std::pair<std::size_t, std::size_t>> spans;  // rare path: allocation is fine
  std::size_t column = 1;
  std::size_t i = begin;
  while (true) {
    // Leading blanks before an opening quote are tolerated.
    std::size_t j = i;
    while (j < end && (p[j] == ' ' || p[j] == '\t')) ++j;
    const std::size_t field_start = scratch_.size();
    if (j < end && p[j] == '"') {
      i = j + 1;
      bool closed = false;
      while (i < end) {
        if (p[i] == '"') {
          if (i + 1 < end && p[i + 1] == '"') {
            scratch_ += '"';
            i += 2;
            continue;
          }
          closed = true;
          ++i;
          break;
        }
        std::size_t k = i;
        if (!check(k, column)) return false;
        scratch_.append(text_, i, k - i + 1);
        i = k + 1;
      }
      if (!closed) {
        return fail(column,
                    "unterminated quoted field (expected a closing '\"' before the end "
                    "of the line)");
      }
      while (i < end && (p[i] == ' ' || p[i] == '\t')) ++i;
      if (i < end && p[i] != ',') {
        return fail(column, "expected ',' after the closing quote, found " +
                                quote_for_message(std::string_view(text_).substr(i, end - i)));
      }
    } else {
      while (i < end && p[i] != ',') {
        if (p[i] == '"') {
          return fail(column, "a '\"' inside an unquoted field (quote the whole field)");
        }
        std::size_t k = i;
        if (!check(k, column)) return false;
        scratch_.append(text_, i, k - i + 1);
        i = k + 1;
      }
    }
    spans.emplace_back(field_start, scratch_.size() - field_start);
    if (i >= end) break;
    ++i;  // the comma
    ++column;
  }
  for (auto [offset, length] : spans) fields_.emplace_back(scratch_.data() + offset, length);
  return true;
}

const std::vector<std::string>& CsvReader::read_header() {
  std::size_t begin = 0, end = 0;
  if (empty() || !next_line(begin, end)) {
    throw Error(format_issue(file_name_, CsvIssue{1, 0, "", "empty file"}));
  }
  if (!split(begin, end)) throw Error(format_issue(file_name_, issue_));
  header_.clear();
  for (std::string_view name : fields_) header_.emplace_back(trim_blanks(name));
  if (header_.size() > 1 && header_.back().empty()) header_.pop_back();  // trailing comma
  return header_;
}

std::optional<std::size_t> CsvReader::column_index(std::string_view name) const {
  for (std::size_t i = 0; i < header_.size(); ++i) {
    if (header_[i] == name) return i;
  }
  return std::nullopt;
}

bool CsvReader::duplicated(std::string_view name) const {
  std::size_t n = 0;
  for (const auto& h : header_) n += h == name;
  return n > 1;
}

std::string CsvReader::header_list() const {
  std::string out;
  for (std::size_t i = 0; i < header_.size(); ++i) {
    if (i) out += ", ";
    out += header_[i].empty() ? "(unnamed)" : header_[i];
  }
  return out;
}

CsvStatus CsvReader::next() {
  std::size_t begin = 0, end = 0;
  if (!next_line(begin, end)) return CsvStatus::End;
  if (!split(begin, end)) return CsvStatus::Bad;
  const std::size_t expected = header_.size();
  if (fields_.size() == expected + 1 && fields_.back().empty()) fields_.pop_back();
  if (fields_.size() < expected) {
    fail(fields_.size() + 1, "the line ends after " + std::to_string(fields_.size()) +
                                 " fields, expected " + std::to_string(expected) +
                                 " (as in the header)");
    return CsvStatus::Bad;
  }
  if (fields_.size() > expected) {
    fail(expected + 1, "found " + std::to_string(fields_.size()) + " fields, expected " +
                           std::to_string(expected) + " (as in the header)");
    return CsvStatus::Bad;
  }
  return CsvStatus::Row;
}

}  // namespace anemone::logger
