// The executor's pure parts: the one ETA formula and the log line (the lease heartbeat runs
// trials, so its tests are in runner_test.cpp beside the runner's fixture).
#include <cmath>
#include <string>

#include <catch2/catch.hpp>

#include "anemone/sweeps/executor.hpp"

namespace sw = anemone::sweeps;

TEST_CASE("the ETA is unknown until a trial has finished, then the rest at the run's rate",
          "[sweeps][executor]") {
  CHECK(std::isnan(sw::eta_seconds(10, 0.0)));
  CHECK(sw::eta_seconds(10, 3600.0) == Approx(10.0));
  sw::TrialCounts counts;
  counts.pending = 3;
  counts.running = 1;
  counts.done = 2;
  const sw::Progress none = sw::make_progress(counts, 0, 60.0);
  CHECK(none.trials_per_hour == 0.0);
  CHECK(std::isnan(none.eta_s));
  // Two trials in a minute: 120 per hour, the four left in two minutes.
  const sw::Progress p = sw::make_progress(counts, 2, 60.0);
  CHECK(p.trials_per_hour == Approx(120.0));
  CHECK(p.eta_s == Approx(120.0));
  CHECK(p.elapsed_s == 60.0);
  CHECK(p.counts.pending == 3);
}

TEST_CASE("a trial's log line names it, its fold and seed, its time and where it ran",
          "[sweeps][executor]") {
  sw::TrialSpec trial;
  trial.key = "0123456789abcdef0123";
  trial.configuration = 1;
  trial.fold.label = "fold 2/3";
  trial.seed = 7;
  sw::TrialOutcome done;
  done.done = true;
  CHECK(sw::trial_log_line(trial, done, 12.34) ==
        "done 0123456789ab (configuration 2, fold 2/3, seed 7) in 12.3 s");
  sw::TrialOutcome failed;
  failed.reason = "diverged: loss 1e300";
  CHECK(sw::trial_log_line(trial, failed, 1.0, " on rank 2") ==
        "FAILED 0123456789ab (configuration 2, fold 2/3, seed 7) in 1.0 s on rank 2: "
        "diverged: loss 1e300");
}

TEST_CASE("a lease of a few seconds is renewed three times per lease, a long one every 5 s",
          "[sweeps][executor]") {
  CHECK(sw::heartbeat_interval(60.0) == std::chrono::seconds(5));
  CHECK(sw::heartbeat_interval(3.0) == std::chrono::milliseconds(1000));
  CHECK(sw::heartbeat_interval(0.0) == std::chrono::milliseconds(10));
}
