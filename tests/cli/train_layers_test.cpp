// train --layers (every layer of the network given explicitly) through the real binary, on a
// short simulated mission: the architecture built, what model show reports, and the errors.
#include <filesystem>
#include <string>
#include <vector>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "support.hpp"

using anemone::test::run_anemone;

namespace {

// One database with one short simulated mission (inputs tau_x,tau_z,tau_N; outputs
// depth,heading), shared by the tests of this file.
struct Fixture {
  anemone::test::TempDir dir;
  std::string db = (dir / "layers.db").string();
  Fixture() {
    auto r = run_anemone({"--db", db, "-q", "simulate", "--plan", "transit", "--mission", "m",
                          "--duration", "30", "--seed", "2"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
  }
  // A short training run of `out` with the given architecture options.
  anemone::test::RunResult train(const std::string& out, std::vector<std::string> arch) const {
    std::vector<std::string> args = {"--db",   db,   "-q",       "train", "--mission",  "m",
                                     "--rate", "10", "--epochs", "3",     "--window",   "100",
                                     "--seed", "4",  "--out",    out,     "--patience", "0"};
    args.insert(args.end(), arch.begin(), arch.end());
    return run_anemone(args);
  }
  nlohmann::json show(const std::string& model) const {
    auto r = run_anemone({"model", "show", model, "--json"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    return nlohmann::json::parse(r.out);
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

}  // namespace

TEST_CASE("train --layers builds every layer as given and model show reports each one",
          "[cli][model][layers]") {
  auto& f = fixture();
  const std::string model = (f.dir / "wh.model").string();
  // An input layer of single-input filters, a static tanh layer without bias, a dynamic linear
  // layer and a static linear output: every field of the grammar at least once.
  const std::string spec = "3:2:2:identity:single, 6:0:0:nobias, 4:1:1:identity, 2:0:0";
  auto r = f.train(model, {"--layers", spec, "--init", "random"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);

  auto j = f.show(model);
  // The canonical form names every field, so it can be pasted back into --layers.
  CHECK(j["layers_spec"] ==
        "3:2:2:identity:single,6:0:0:tanh:nobias,4:1:1:identity,2:0:0:identity");
  const auto& layers = j["layers"];
  REQUIRE(layers.size() == 4);
  struct Expected {
    int neurons, inputs, P, Q;
    const char* activation;
    bool bias, single;
  };
  const Expected expected[] = {{3, 3, 2, 2, "identity", true, true},
                               {6, 3, 0, 0, "tanh", false, false},
                               {4, 6, 1, 1, "identity", true, false},
                               {2, 4, 0, 0, "identity", true, false}};
  for (std::size_t l = 0; l < 4; ++l) {
    INFO("layer " << l);
    CHECK(layers[l]["neurons"] == expected[l].neurons);
    CHECK(layers[l]["inputs"] == expected[l].inputs);
    CHECK(layers[l]["P"] == expected[l].P);
    CHECK(layers[l]["Q"] == expected[l].Q);
    CHECK(layers[l]["activation"] == expected[l].activation);
    CHECK(layers[l]["bias"] == expected[l].bias);
    CHECK(layers[l]["single_input"] == expected[l].single);
    CHECK(layers[l]["neuron"].size() == static_cast<std::size_t>(expected[l].neurons));
  }
  // W + c + B + theta + g per layer: 3+3+9+6+3, 18+0+6+0+6, 24+4+8+4+4, 8+2+2+0+2.
  CHECK(j["parameters"] == 24 + 30 + 44 + 14);

  auto text = run_anemone({"model", "show", model});
  INFO(text.err);
  REQUIRE(text.exit_code == 0);
  CHECK_THAT(text.out,
             Catch::Contains("layers (train --layers): 3:2:2:identity:single,6:0:0:tanh:nobias,"
                             "4:1:1:identity,2:0:0:identity"));
  CHECK_THAT(text.out, Catch::Contains("layer 0: 3 neurons, P=2 Q=2, identity, single-input"));
  CHECK_THAT(text.out, Catch::Contains("layer 1: 6 neurons, P=0 Q=0, tanh, no bias"));
  CHECK_THAT(text.out, Catch::Contains("layer 3: 2 neurons, P=0 Q=0, identity\n"));
}

TEST_CASE("train --layers with the layers of --hidden gives the same model bit for bit",
          "[cli][model][layers]") {
  auto& f = fixture();
  const std::string a = (f.dir / "hidden.model").string();
  const std::string b = (f.dir / "layers.model").string();
  auto ra = f.train(a, {"--hidden", "5,3", "--P", "1", "--Q", "2"});
  INFO(ra.err);
  REQUIRE(ra.exit_code == 0);
  // Activations left out: tanh for the hidden layers, identity for the output layer, as --hidden
  // and --output-activation default.
  auto rb = f.train(b, {"--layers", "5:1:2,3:1:2,2:1:2"});
  INFO(rb.err);
  REQUIRE(rb.exit_code == 0);
  auto ja = f.show(a);
  auto jb = f.show(b);
  // The layers, then (after '+') the linear start's bypass (--init linear, the default).
  CHECK(jb["layers_spec"] ==
        "5:1:2:tanh,3:1:2:tanh,2:1:2:identity+8:4:4:identity,2:0:0:identity:nobias");
  CHECK(ja["layers_spec"] == jb["layers_spec"]);
  // Same architecture, same seed: the same initialization and training, so every coefficient
  // is identical (the JSON numbers round-trip exactly).
  CHECK(ja["layers"] == jb["layers"]);
  CHECK(ja["parameters"] == jb["parameters"]);
}

TEST_CASE("an output layer given tanh keeps it", "[cli][model][layers]") {
  auto& f = fixture();
  const std::string model = (f.dir / "tanh_out.model").string();
  auto r = f.train(model, {"--layers", "4:2:2:identity,2:1:0:tanh"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = f.show(model);
  CHECK(j["layers"][0]["activation"] == "identity");
  CHECK(j["layers"][1]["activation"] == "tanh");
  CHECK(j["layers"][1]["P"] == 1);
  CHECK(j["layers"][1]["Q"] == 0);
}

TEST_CASE("--layers combined with another architecture option is a usage error naming both",
          "[cli][model][layers]") {
  auto& f = fixture();
  const std::vector<std::vector<std::string>> others = {{"--hidden", "8"},
                                                        {"--P", "1"},
                                                        {"--Q", "1"},
                                                        {"--input-layer", "dynamic"},
                                                        {"--output-activation", "tanh"},
                                                        {"--no-bias"}};
  for (const auto& other : others) {
    INFO(other[0]);
    const std::string model = (f.dir / "excluded.model").string();
    std::vector<std::string> arch = {"--layers", "4:2:2,2:0:0"};
    arch.insert(arch.end(), other.begin(), other.end());
    auto r = f.train(model, arch);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("--layers") && Catch::Contains(other[0]));
    CHECK_FALSE(std::filesystem::exists(model));
  }
}

TEST_CASE("a last layer of the wrong size is an error naming its size and the outputs",
          "[cli][model][layers]") {
  auto& f = fixture();
  const std::string model = (f.dir / "wrong_out.model").string();
  auto r = f.train(model, {"--layers", "8:2:2,1:0:0"});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("last layer") && Catch::Contains("1 neuron(s)") &&
                        Catch::Contains("2 output channel(s) (depth,heading)"));
  CHECK_FALSE(std::filesystem::exists(model));
}

TEST_CASE("a malformed --layers item is an error quoting the item and what was expected",
          "[cli][model][layers]") {
  auto& f = fixture();
  struct Case {
    const char* spec;
    const char* message;  // expected in stderr
  };
  const Case cases[] = {
      {"4:2,2:0:0", "layer 0 ('4:2'): expected NEURONS:P:Q[:tanh|identity][:nobias][:single]"},
      {"4:2:2,,2:0:0", "layer 1 (''): expected NEURONS:P:Q"},
      {"4:x:2,2:0:0", "layer 0 ('4:x:2'): P must be an integer >= 0 (got 'x')"},
      {"0:2:2,2:0:0", "layer 0 ('0:2:2'): NEURONS must be an integer >= 1 (got '0')"},
      {"4:2:-1,2:0:0", "Q must be an integer >= 0 (got '-1')"},
      {"4:2:2:relu,2:0:0", "unknown option 'relu' (expected tanh, identity, nobias or single)"},
      {"4:2:2:tanh:identity,2:0:0", "layer 0 ('4:2:2:tanh:identity'): more than one activation"},
      {"4:2:2:nobias:nobias,2:0:0", "'nobias' given twice"},
      {"", "--layers needs at least one layer"},
      // The mission has 3 inputs: a single-input layer needs 3 neurons.
      {"2:2:2:single,2:0:0", "a single-input layer needs one neuron per input (3), got 2"},
  };
  for (const auto& c : cases) {
    INFO(c.spec);
    const std::string model = (f.dir / "malformed.model").string();
    auto r = f.train(model, {"--layers", c.spec});
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::Contains(c.message));
    CHECK_FALSE(std::filesystem::exists(model));
  }
}

TEST_CASE("train --help documents the --layers grammar", "[cli][model][layers]") {
  auto r = run_anemone({"train", "--help"});
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("--layers") &&
                        Catch::Contains("NEURONS:P:Q[:tanh|identity][:nobias][:single]"));
}

TEST_CASE("a '+' in --layers adds a bypass stack, which --init linear refuses",
          "[cli][model][layers]") {
  auto& f = fixture();
  const std::string model = (f.dir / "bypass.model").string();
  const std::string spec = "4:1:1:tanh,2:1:1:identity+3:2:0:tanh,2:0:0:identity";
  auto r = f.train(model, {"--layers", spec, "--init", "random"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = f.show(model);
  CHECK(j["layers_spec"] == spec);
  REQUIRE(j["layers"].size() == 4);
  CHECK(j["layers"][2]["bypass"] == true);
  CHECK(j["layers"][2]["inputs"] == 3);  // the bypass reads the network's inputs
  auto refused = f.train((f.dir / "no.model").string(), {"--layers", spec});
  CHECK(refused.exit_code == 1);
  CHECK(refused.err.find("needs --init random") != std::string::npos);
}
