#include "commands.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace anemone::cli {
namespace {

std::vector<std::pair<int, Registration>>& registry() {
  static std::vector<std::pair<int, Registration>> entries;
  return entries;
}

}  // namespace

CommandRegistrar::CommandRegistrar(int order, Registration registration) {
  registry().emplace_back(order, registration);
}

const CLI::Validator kPositiveNumber(
    [](std::string& text) -> std::string {
      try {
        std::size_t used = 0;
        const double v = std::stod(text, &used);
        if (used == text.size() && std::isfinite(v) && v > 0) return {};
      } catch (const std::exception&) {
      }
      return "expected a number > 0, got '" + text + "'";
    },
    "POSITIVE");

const CLI::Validator kSeed(
    [](std::string& text) -> std::string {
      const bool digits = !text.empty() && std::all_of(text.begin(), text.end(),
                                                       [](char c) { return c >= '0' && c <= '9'; });
      if (digits) {
        try {
          std::stoull(text);
          return {};
        } catch (const std::exception&) {  // beyond 2^64 - 1
        }
      }
      return "expected a whole number from 0 to 18446744073709551615, got '" + text + "'";
    },
    "SEED");

const CLI::Validator kNonEmpty(
    [](const std::string& text) -> std::string {
      return text.empty() ? "must not be empty (give the id or a unique prefix of it)" : "";
    },
    "");

void register_all_commands(CLI::App& app, Context& ctx) {
  auto entries = registry();
  std::stable_sort(entries.begin(), entries.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [order, registration] : entries) registration(app, ctx);
}

}  // namespace anemone::cli
