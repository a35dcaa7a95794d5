// Checkpoints: exact round trips, refusal of damaged files, and exact resume of a training.

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "anemone/analysis/checkpoint.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/logger/hash.hpp"
#include "anemone/schema/error.hpp"
#include "engine_fixtures.hpp"
#include "support.hpp"

using namespace anemone::analysis;
using anemone::test::TempDir;

namespace {

NetworkSpec test_spec() {
  ArchitectureOptions arch;
  arch.inputs = 2;
  arch.outputs = 2;
  arch.hidden = {5};
  arch.input_layer = InputLayer::Dynamic;
  arch.P = 2;
  arch.Q = 1;
  return make_network_spec(arch);
}

TrainOptions quick_options(OptimizerKind kind) {
  TrainOptions o;
  o.optimizer = kind;
  o.epochs = 10;
  o.window = 200;
  o.warmup = 20;
  o.batch_windows = 2;
  o.lr = 0.01;
  o.patience = 0;
  o.seed = 77;
  return o;
}

// A checkpoint with every field set, including values text formats often lose.
Checkpoint full_checkpoint() {
  Random random(8);
  Checkpoint c;
  c.spec = test_spec();
  DynamicNetwork net(c.spec);
  net.initialize(random);
  c.parameters = net.parameters();
  c.parameters[0] = 0.1;  // not exactly representable: must round-trip bit for bit
  c.parameters[1] = -1e-300;
  c.normalization.input_channels = {{"tau_x", "N", false}, {"tau_N", "N m", false}};
  c.normalization.output_channels = {{"depth", "m", false}, {"heading", "deg", true}};
  c.normalization.input_mean = Vector::Constant(2, 1.0 / 3.0);
  c.normalization.input_std = Vector::Constant(2, 2.5);
  c.normalization.output_mean = Vector::Constant(2, -7.125);
  c.normalization.output_std = Vector::Constant(2, 0.3);
  c.trainer = TrainerKind::Online;
  c.train_options = quick_options(OptimizerKind::Lbfgs);
  c.train_options.horizon = 100;
  c.online_options = {OnlineVariant::Truncated, 0.0025};
  c.state.epoch = 3;
  c.state.parameters = c.parameters * 2.0;
  c.state.best_parameters = c.parameters * 3.0;
  c.state.best_loss = std::numeric_limits<double>::infinity();
  c.state.best_epoch = 2;
  c.state.best_start = 1;
  c.state.start_losses = {0.25, std::numeric_limits<double>::quiet_NaN()};
  c.train_options.min_steps = 3000;
  c.train_options.patience_steps = 500;
  c.train_options.restarts = 2;
  c.train_options.cv_folds = 3;
  c.train_options.random_outputs = {0, 2};
  c.train_options.weight_decay = 0.3;
  random.normal();
  c.state.random_state = random.state();
  c.state.adam.m = Vector::Constant(c.parameters.size(), 0.5);
  c.state.adam.v = Vector::Constant(c.parameters.size(), 0.25);
  c.state.adam.t = 17;
  c.state.lbfgs.s = {c.parameters, c.parameters * 0.5};
  c.state.lbfgs.y = {c.parameters * 0.1, c.parameters * 0.2};
  c.state.lbfgs.gradient = c.parameters * 4.0;
  c.state.lbfgs.value = 0.125;
  c.state.lbfgs.has_value = true;
  c.state.lbfgs.iterations = 5;
  c.state.curve.train = {1.0, 0.5, 0.25};
  c.state.curve.val = {std::nan(""), 0.75, 0.5};
  c.state.seconds = 1.5;
  c.dataset_settings = R"({"rate_hz": 20, "inputs": ["tau_x", "tau_N"]})";
  c.metadata = "{\"note\": \"line\\nbreak <xml> & stuff\"}";
  return c;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void check_equal(const Checkpoint& a, const Checkpoint& b) {
  CHECK(a.spec == b.spec);
  CHECK(a.parameters == b.parameters);
  CHECK(a.normalization.input_channels == b.normalization.input_channels);
  CHECK(a.normalization.output_channels == b.normalization.output_channels);
  CHECK(a.normalization.input_mean == b.normalization.input_mean);
  CHECK(a.normalization.output_std == b.normalization.output_std);
  CHECK(a.trainer == b.trainer);
  CHECK(a.train_options.optimizer == b.train_options.optimizer);
  CHECK(a.train_options.horizon == b.train_options.horizon);
  CHECK(a.train_options.seed == b.train_options.seed);
  CHECK(same_bits(a.train_options.lr, b.train_options.lr));
  CHECK(a.online_options.variant == b.online_options.variant);
  CHECK(same_bits(a.online_options.eta, b.online_options.eta));
  CHECK(a.train_options.min_steps == b.train_options.min_steps);
  CHECK(a.train_options.patience_steps == b.train_options.patience_steps);
  CHECK(a.train_options.restarts == b.train_options.restarts);
  CHECK(a.train_options.cv_folds == b.train_options.cv_folds);
  CHECK(a.train_options.random_outputs == b.train_options.random_outputs);
  CHECK(same_bits(a.train_options.weight_decay, b.train_options.weight_decay));
  CHECK(a.state.epoch == b.state.epoch);
  CHECK(a.state.best_start == b.state.best_start);
  REQUIRE(a.state.start_losses.size() == b.state.start_losses.size());
  for (std::size_t i = 0; i < a.state.start_losses.size(); ++i)
    CHECK(same_bits(a.state.start_losses[i], b.state.start_losses[i]));
  CHECK(a.state.parameters == b.state.parameters);
  CHECK(a.state.best_parameters == b.state.best_parameters);
  CHECK(same_bits(a.state.best_loss, b.state.best_loss));
  CHECK(a.state.random_state == b.state.random_state);
  CHECK(a.state.adam.m == b.state.adam.m);
  CHECK(a.state.adam.t == b.state.adam.t);
  REQUIRE(a.state.lbfgs.s.size() == b.state.lbfgs.s.size());
  CHECK(a.state.lbfgs.s[1] == b.state.lbfgs.s[1]);
  CHECK(a.state.lbfgs.y[0] == b.state.lbfgs.y[0]);
  CHECK(a.state.lbfgs.gradient == b.state.lbfgs.gradient);
  CHECK(a.state.lbfgs.has_value == b.state.lbfgs.has_value);
  REQUIRE(a.state.curve.val.size() == b.state.curve.val.size());
  for (std::size_t i = 0; i < a.state.curve.val.size(); ++i)
    CHECK(same_bits(a.state.curve.val[i], b.state.curve.val[i]));
  CHECK(a.state.curve.train == b.state.curve.train);
  CHECK(a.dataset_settings == b.dataset_settings);
  CHECK(a.metadata == b.metadata);
}

}  // namespace

TEST_CASE("a checkpoint round-trips bit for bit in binary, text and XML",
          "[analysis][checkpoint]") {
  TempDir dir;
  const Checkpoint original = full_checkpoint();
  for (ArchiveFormat format : {ArchiveFormat::Binary, ArchiveFormat::Text, ArchiveFormat::Xml}) {
    INFO(to_string(format));
    const auto path = dir / ("model." + std::string(to_string(format)));
    save_checkpoint(path, original, format);
    const Checkpoint loaded = load_checkpoint(path);
    check_equal(original, loaded);
    CHECK(loaded.network().parameters() == original.parameters);
  }
  // Text formats are readable: the XML names its fields.
  CHECK_THAT(anemone::test::read_file(dir / "model.xml"), Catch::Contains("<dataset_settings>"));
}

TEST_CASE("saving leaves no temporary file and replaces an existing checkpoint",
          "[analysis][checkpoint]") {
  TempDir dir;
  Checkpoint c = full_checkpoint();
  save_checkpoint(dir / "m.bin", c);
  c.metadata = "{\"second\": true}";
  save_checkpoint(dir / "m.bin", c);
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    (void)entry;
    ++files;
  }
  CHECK(files == 1);
  CHECK(load_checkpoint(dir / "m.bin").metadata == "{\"second\": true}");
  CHECK_THROWS_WITH(save_checkpoint(dir / "missing-dir" / "m.bin", c),
                    Catch::Contains("cannot write") && Catch::Contains("missing-dir/m.bin") &&
                        Catch::Contains("No such file"));
}

TEST_CASE("a truncated, corrupted, wrong-version or foreign file is refused with a clear error",
          "[analysis][checkpoint]") {
  TempDir dir;
  const auto path = dir / "m.bin";
  save_checkpoint(path, full_checkpoint());
  const std::string good = anemone::test::read_file(path);
  const std::size_t eol = good.find('\n');

  SECTION("missing") {
    CHECK_THROWS_WITH(load_checkpoint(dir / "none.bin"), Catch::Contains("cannot open"));
  }
  SECTION("truncated at several lengths") {
    for (std::size_t length :
         {std::size_t{0}, std::size_t{10}, eol, eol + 1, good.size() / 2, good.size() - 1}) {
      INFO(length);
      anemone::test::write_file(path, good.substr(0, length));
      CHECK_THROWS_AS(load_checkpoint(path), anemone::Error);
    }
    anemone::test::write_file(path, good.substr(0, good.size() - 7));
    CHECK_THROWS_WITH(load_checkpoint(path), Catch::Contains("truncated"));
  }
  SECTION("one flipped byte anywhere in the payload") {
    for (std::size_t at = eol + 1; at < good.size(); at += 97) {
      std::string bad = good;
      bad[at] = static_cast<char>(bad[at] ^ 0x20);
      anemone::test::write_file(path, bad);
      CHECK_THROWS_WITH(load_checkpoint(path), Catch::Contains("corrupted"));
    }
  }
  const std::string current = " " + std::to_string(kCheckpointFormatVersion) + " ";
  SECTION("another format version") {
    const std::string newer = std::to_string(kCheckpointFormatVersion + 1);
    std::string bad = good;
    bad.replace(good.find(current), current.size(), " " + newer + " ");
    anemone::test::write_file(path, bad);
    CHECK_THROWS_WITH(
        load_checkpoint(path),
        Catch::Contains("format version " + newer) &&
            Catch::Contains("reads versions 1 to " + std::to_string(kCheckpointFormatVersion)));
  }
  SECTION("relabelled as an older format version (the header is outside the hash)") {
    // A payload of the current version read by the rules of an older one is misaligned: a clear
    // error, and never an allocation larger than the file (the sizes are bounded by the payload).
    for (ArchiveFormat format : {ArchiveFormat::Binary, ArchiveFormat::Text, ArchiveFormat::Xml}) {
      save_checkpoint(path, full_checkpoint(), format);
      const std::string file = anemone::test::read_file(path);
      for (int version = 1; version < kCheckpointFormatVersion; ++version) {
        const std::string older = " " + std::to_string(version) + " ";
        std::string bad = file;
        bad.replace(file.find(current), current.size(), older);
        anemone::test::write_file(path, bad);
        INFO(to_string(format) << " as version" << older);
        CHECK_THROWS_AS(load_checkpoint(path), anemone::Error);
      }
    }
  }
  SECTION("a damaged byte under a hash that matches it (a relabelled or rewritten file)") {
    // The hash proves the payload was not damaged in transit, not that it was written by this
    // code: every byte set in turn to 0xF0 and the file re-hashed must load or be refused, never
    // read a flag that is neither true nor false (the model_file fuzzer found one under UBSan).
    const std::string header_end = " binary ";
    const std::size_t payload_at = eol + 1;
    const std::string payload = good.substr(payload_at);
    const std::string prefix = good.substr(0, good.find(header_end) + header_end.size());
    int flags_refused = 0;
    for (std::size_t at = 0; at < payload.size(); ++at) {
      std::string bad = payload;
      if (bad[at] == static_cast<char>(0xF0)) continue;
      bad[at] = static_cast<char>(0xF0);
      const std::string bytes =
          prefix + std::to_string(bad.size()) + " " + anemone::logger::sha256_hex(bad) + "\n" + bad;
      try {
        (void)checkpoint_from_bytes(bytes, "damaged");
      } catch (const anemone::Error& e) {
        if (std::string(e.what()).find("invalid flag") != std::string::npos) ++flags_refused;
      }
    }
    // Flags: bias and single_input per layer, is_angle per channel, initialize, linear_poles,
    // the L-BFGS state's.
    CHECK(flags_refused >= 6);
  }
  SECTION("not a checkpoint") {
    anemone::test::write_file(path, "time_s,depth\n0,1\n");
    CHECK_THROWS_WITH(load_checkpoint(path), Catch::Contains("not an anemone checkpoint"));
  }
  SECTION("a consistent file whose parameters do not fit its architecture") {
    Checkpoint c = full_checkpoint();
    c.parameters.conservativeResize(c.parameters.size() - 1);
    save_checkpoint(path, c);
    CHECK_THROWS_WITH(load_checkpoint(path), Catch::Contains("inconsistent"));
  }
}

TEST_CASE("a training resumed from its checkpoint ends with exactly the uninterrupted parameters",
          "[analysis][checkpoint][batch]") {
  Random random(9);
  const auto data = anemone::test::simulated_system(random, 2, 600);
  TempDir dir;
  for (OptimizerKind kind : {OptimizerKind::Adam, OptimizerKind::Lbfgs}) {
    INFO(to_string(kind));
    const TrainOptions options = quick_options(kind);
    DynamicNetwork whole(test_spec());
    TrainerState whole_state;
    const TrainSummary whole_summary = train_batch(whole, data, options, whole_state);
    REQUIRE(whole_summary.epochs_run == options.epochs);

    // Interrupted after 4 epochs, checkpointed in the callback as the CLI does.
    const auto path = dir / ("resume-" + std::string(to_string(kind)) + ".bin");
    DynamicNetwork first(test_spec());
    TrainerState first_state;
    train_batch(first, data, options, first_state,
                [&](const EpochReport& r, const TrainerState& s) {
                  Checkpoint c;
                  c.spec = first.spec();
                  c.parameters = s.parameters;
                  c.train_options = options;
                  c.state = s;
                  save_checkpoint(path, c);
                  return r.epoch < 4;
                });

    const Checkpoint loaded = load_checkpoint(path);
    REQUIRE(loaded.state.epoch == 4);
    DynamicNetwork resumed = loaded.network();
    TrainerState state = loaded.state;
    TrainOptions resumed_options = loaded.train_options;
    resumed_options.threads = 2;  // resuming on more threads changes nothing either
    const TrainSummary s = train_batch(resumed, data, resumed_options, state);
    CHECK(s.epochs_run == options.epochs);
    CHECK(resumed.parameters() == whole.parameters());
    CHECK(state.parameters == whole_state.parameters);
    CHECK(state.curve.train == whole_state.curve.train);
  }
}
