#pragma once
// Reading TOML files that people write (import mappings, sweep specs): every message says which
// file, line and key is wrong, in one format, "FILE: line N: where: what". Unknown keys are
// errors (a typo must not be ignored silently). Include only where toml++ is used.

#include <toml++/toml.h>

#include <cmath>
#include <initializer_list>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "anemone/schema/error.hpp"

namespace anemone::logger {

// Validation context: the file's name and where in it we are ("stream 'state', channel
// 'heading'"). Throws anemone::Error.
class TomlChecker {
 public:
  explicit TomlChecker(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const toml::node* node, const std::string& where,
                         const std::string& what) const {
    std::string msg = file_;
    if (node && node->source().begin.line > 0) {
      msg += ": line " + std::to_string(node->source().begin.line);
    }
    msg += ": ";
    if (!where.empty()) msg += where + ": ";
    msg += what;
    throw Error(msg);
  }

  // Rejects keys outside `known` (typos must not be ignored silently).
  void known_keys(const toml::table& table, const std::string& where,
                  std::initializer_list<std::string_view> known) const {
    known_keys(table, where, std::span<const std::string_view>(known.begin(), known.size()));
  }
  void known_keys(const toml::table& table, const std::string& where,
                  std::span<const std::string_view> known) const {
    for (auto&& [key, value] : table) {
      bool ok = false;
      for (auto k : known) ok = ok || key.str() == k;
      if (!ok) {
        std::string list;
        for (auto k : known) {
          if (!list.empty()) list += ", ";
          list += k;
        }
        fail(&value, where,
             "unknown key '" + std::string(key.str()) + "' (expected one of: " + list + ")");
      }
    }
  }

  static std::string key_where(const std::string& where, std::string_view key) {
    std::string w = where;
    if (!w.empty()) w += ": ";
    return w + "key '" + std::string(key) + "'";
  }

  std::optional<std::string> string(const toml::table& t, std::string_view key,
                                    const std::string& where, bool required) const {
    const toml::node* n = t.get(key);
    if (!n) {
      if (required) fail(&t, where, "missing key '" + std::string(key) + "' (a string)");
      return std::nullopt;
    }
    if (!n->is_string()) fail(n, key_where(where, key), "expected a string");
    return n->as_string()->get();
  }

  std::optional<double> number(const toml::table& t, std::string_view key, const std::string& where,
                               bool required) const {
    const toml::node* n = t.get(key);
    if (!n) {
      if (required) fail(&t, where, "missing key '" + std::string(key) + "' (a number)");
      return std::nullopt;
    }
    if (!n->is_number()) fail(n, key_where(where, key), "expected a number");
    double v = n->value<double>().value();
    if (!std::isfinite(v)) fail(n, key_where(where, key), "expected a finite number");
    return v;
  }

  std::optional<bool> boolean(const toml::table& t, std::string_view key,
                              const std::string& where) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_boolean()) fail(n, key_where(where, key), "expected true or false");
    return n->as_boolean()->get();
  }

  const toml::table* table(const toml::table& t, std::string_view key,
                           const std::string& where) const {
    const toml::node* n = t.get(key);
    if (!n) return nullptr;
    if (!n->is_table()) {
      fail(n, key_where(where, key),
           "expected a table, e.g. " + std::string(key) + " = { column = \"...\" }");
    }
    return n->as_table();
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

}  // namespace anemone::logger
