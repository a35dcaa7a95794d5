#pragma once
// Command groups register themselves: each commands/<group>.cpp defines a function that adds its
// subcommand(s) to the app, and registers it with ANEMONE_REGISTER_COMMANDS(order, function).
// main() calls them in ascending order, which is the order of `anemone --help`.

#include <CLI/CLI.hpp>

#include "context.hpp"

namespace anemone::cli {

using Registration = void (*)(CLI::App& app, Context& ctx);

struct CommandRegistrar {
  CommandRegistrar(int order, Registration registration);
};

// Calls every registered function, in order.
void register_all_commands(CLI::App& app, Context& ctx);

// A finite number > 0. CLI::PositiveNumber's message prints the range up to DBL_MAX in full
// (a 300-digit number); this one says what is wanted and what was given.
extern const CLI::Validator kPositiveNumber;
// A whole number from 0 to 2^64 - 1 (a seed). CLI11 reads "-1" into an unsigned option as
// 2^64 - 1 without a word; this refuses it.
extern const CLI::Validator kSeed;
// Not empty: for ids taken as prefixes (an empty prefix, e.g. an unset shell variable, would
// match the newest dataset or sweep).
extern const CLI::Validator kNonEmpty;

}  // namespace anemone::cli

#define ANEMONE_REGISTER_COMMANDS(order, function) \
  static const ::anemone::cli::CommandRegistrar kRegistrar_##function(order, function)
