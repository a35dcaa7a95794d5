// Damaged model files (docs/RELIABILITY.md, "Model files and checkpoints"): a model trained by
// the pipeline `anemone train` calls, saved as `train` saves it (binary, with its training state
// for --resume), then cut at every length and hit by random byte flips. Each damaged file must
// be refused with anemone::Error (never a crash, never another exception), or, where a flip
// cannot change the meaning (a blank in the header swapped for another blank), load to exactly
// the same model.
#include <cstdio>
#include <random>

#include <catch2/catch.hpp>

#include "anemone/analysis/model_file.hpp"
#include "anemone/analysis/pipeline.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/schema/error.hpp"
#include "engine_fixtures.hpp"
#include "support.hpp"

using namespace anemone;
using namespace anemone::analysis;

namespace {

// A small trained model, as `anemone train --hidden 4 --P 2 --Q 1 --epochs 5` makes it.
ModelFile trained_model() {
  Random random(21);
  SequenceSet data;
  data.rate_hz = 10.0;
  data.input_channels = {{"tau_x", "N", false}, {"tau_N", "N m", false}};
  data.output_channels = {{"depth", "m", false}, {"heading", "deg", true}};
  for (auto& s : test::simulated_system(random, 2, 300)) {
    data.inputs.push_back(s.inputs);
    data.outputs.push_back(s.outputs);
    data.start_s.push_back(0.0);
    data.mission.push_back("sim");
  }
  const TrainJob job = make_train_job({{"rate", "10"},
                                       {"inputs", "tau_x,tau_N"},
                                       {"outputs", "depth,heading"},
                                       {"hidden", "4"},
                                       {"P", "2"},
                                       {"Q", "1"},
                                       {"epochs", "5"},
                                       {"window", "100"},
                                       {"patience", "0"},
                                       {"seed", "3"}});
  ModelFile model = new_model(job, data, {"sim"}, {"0123456789abcdef"}, nullptr);
  fit_model(model, data, {});
  return model;
}

// Loads `bytes`; "" when refused with anemone::Error, the re-serialized model when loaded.
// Any other exception escapes and fails the test.
std::string load(const std::string& bytes) {
  try {
    return model_file_bytes(model_file_from_bytes(bytes, "damaged.model"));
  } catch (const Error& e) {
    CHECK(std::string(e.what()).rfind("damaged.model", 0) == 0);  // the message names the file
    return "";
  }
}

}  // namespace

TEST_CASE("a model file cut at any length is refused with a clear error",
          "[analysis][model_file][damage]") {
  const std::string good = model_file_bytes(trained_model());
  const std::string reference = load(good);
  REQUIRE(reference == good);
  for (std::size_t length = 0; length < good.size(); ++length) {
    INFO("cut at " << length << " of " << good.size() << " bytes");
    REQUIRE(load(good.substr(0, length)).empty());
  }
  // And one byte too many.
  REQUIRE(load(good + "x").empty());
}

TEST_CASE("random byte flips in a model file are refused or change nothing",
          "[analysis][model_file][damage]") {
  const std::string good = model_file_bytes(trained_model());
  const std::string reference = load(good);
  const int flips = test::env_count("ANEMONE_SOAK_MODEL_FLIPS", 2000);
  std::mt19937 rng(4242);
  std::uniform_int_distribution<std::size_t> where(0, good.size() - 1);
  std::uniform_int_distribution<int> mask(1, 255);
  std::uniform_int_distribution<int> how_many(1, 4);
  int refused = 0;
  int loaded = 0;
  for (int i = 0; i < flips; ++i) {
    std::string bad = good;
    const int n = how_many(rng);
    for (int k = 0; k < n; ++k) {
      const std::size_t at = where(rng);
      bad[at] = static_cast<char>(bad[at] ^ mask(rng));
    }
    if (bad == good) continue;
    INFO("flip " << i);
    const std::string loaded_bytes = load(bad);
    if (loaded_bytes.empty()) {
      ++refused;
    } else {
      ++loaded;
      CHECK(loaded_bytes == reference);  // loaded: then it is the very same model
    }
  }
  // Nearly every flip lands in the hashed payload; only blanks of the header may pass.
  CHECK(refused >= flips * 95 / 100);
  std::printf(
      "model file damage: %zu-byte file, every cut refused; %d random flips of 1 to 4 "
      "bytes: %d refused, %d loaded the identical model\n",
      good.size(), flips, refused, loaded);
}

TEST_CASE("a model with its training state in text and XML archives, cut or flipped, is refused",
          "[analysis][model_file][damage]") {
  // What `train --format text|xml` writes, with the trainer state that --resume reads (Adam
  // moments, random state, learning curve).
  const ModelFile model = trained_model();
  REQUIRE(model.state.started());
  for (ArchiveFormat format : {ArchiveFormat::Text, ArchiveFormat::Xml}) {
    const std::string good = model_file_bytes(model, format);
    const std::string reference = load(good);
    REQUIRE(!reference.empty());
    for (std::size_t length = 0; length < good.size(); ++length) {
      INFO(to_string(format) << " cut at " << length);
      REQUIRE(load(good.substr(0, length)).empty());
    }
    std::mt19937 rng(99);
    for (int i = 0; i < 500; ++i) {
      std::string bad = good;
      const std::size_t at = std::uniform_int_distribution<std::size_t>(0, good.size() - 1)(rng);
      bad[at] = static_cast<char>(bad[at] ^ std::uniform_int_distribution<int>(1, 255)(rng));
      const std::string loaded = load(bad);
      if (!loaded.empty()) CHECK(loaded == reference);
    }
  }
}
