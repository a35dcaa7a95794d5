#pragma once
// The one seeded generator of a training run: anemone::Random (schema/random.hpp), which the
// simulator draws from too.

#include "anemone/schema/random.hpp"

namespace anemone::analysis {
using anemone::Random;
}  // namespace anemone::analysis
