// The trial store's states: enums in the code, text in SQLite (schema/migrations/002_sweeps.sql).
#include <catch2/catch.hpp>

#include "anemone/schema/error.hpp"
#include "anemone/sweeps/store.hpp"

namespace sw = anemone::sweeps;

TEST_CASE("trial and sweep states are stored as the text the schema has and read back",
          "[sweeps][store]") {
  for (auto s : {sw::TrialState::Pending, sw::TrialState::Running, sw::TrialState::Done,
                 sw::TrialState::Failed})
    CHECK(sw::parse_trial_state(sw::to_string(s)) == s);
  CHECK(sw::to_string(sw::TrialState::Done) == "done");
  for (auto s : {sw::SweepState::Active, sw::SweepState::Cancelled, sw::SweepState::Finished})
    CHECK(sw::parse_sweep_state(sw::to_string(s)) == s);
  CHECK(sw::to_string(sw::SweepState::Cancelled) == "cancelled");
  CHECK_THROWS_WITH(sw::parse_trial_state("Done"), Catch::Contains("unknown trial state 'Done'"));
  CHECK_THROWS_WITH(sw::parse_sweep_state("over"), Catch::Contains("unknown sweep state 'over'"));
}
