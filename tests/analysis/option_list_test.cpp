// Lists as option values (pipeline.hpp join_option_list / split_option_list): channel names are
// data, so any name survives the text form a sweep trial's key and a model file store.
#include <catch2/catch.hpp>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/schema/error.hpp"

using namespace anemone;
using namespace anemone::analysis;

namespace {

const std::vector<std::string> kHostileNames = {"tau_x",
                                                "a,b",
                                                "say \"hi\"",
                                                "it's",
                                                "nav|state",
                                                "../up",
                                                "/abs",
                                                "<script>",
                                                "line\nbreak",
                                                " pad ",
                                                "ünïcødé",
                                                "x=y",
                                                "x'); DROP TABLE missions;--"};

}  // namespace

TEST_CASE("a list of any names round-trips through its option text",
          "[analysis][pipeline][names]") {
  CHECK(split_option_list(join_option_list(kHostileNames)) == kHostileNames);
  for (const auto& name : kHostileNames) {
    CHECK(split_option_list(join_option_list({name})) == std::vector<std::string>{name});
  }
}

TEST_CASE("plain lists keep their old spelling", "[analysis][pipeline][names]") {
  CHECK(join_option_list({"tau_x", "tau_z", "tau_N"}) == "tau_x,tau_z,tau_N");
  CHECK(split_option_list("tau_x, tau_z ,tau_N,") ==
        std::vector<std::string>{"tau_x", "tau_z", "tau_N"});
  CHECK(join_option_list({"a,b", "c"}) == "\"a,b\",c");
  CHECK(split_option_list(" \"a,b\" , \"say \"\"hi\"\"\"") ==
        std::vector<std::string>{"a,b", "say \"hi\""});
}

TEST_CASE("a malformed quoted list item is an error naming where", "[analysis][pipeline][names]") {
  CHECK_THROWS_WITH(split_option_list("a,\"b"),
                    Catch::Contains("unterminated quote at character 3"));
  CHECK_THROWS_WITH(split_option_list("\"a\"b,c"),
                    Catch::Contains("text after a closing quote at character 4"));
}

TEST_CASE("train options name channels holding commas and streams holding '='",
          "[analysis][pipeline][names]") {
  const TrainOptionValues given = {{"inputs", join_option_list({"tau,x", "tau_z"})},
                                   {"outputs", join_option_list({"depth \"m\""})},
                                   {"clock", join_option_list({"nav=1=source"})},
                                   {"rate", "10"}};
  const TrainJob job = make_train_job(given);
  CHECK(job.dataset.inputs == std::vector<std::string>{"tau,x", "tau_z"});
  CHECK(job.dataset.outputs == std::vector<std::string>{"depth \"m\""});
  REQUIRE(job.dataset.clocks.size() == 1);
  CHECK(job.dataset.clocks.at("nav=1") == "source");
  // The canonical text (what a sweep trial's key hashes and its train_command shows) splits
  // back to the same names.
  const TrainOptionValues resolved = resolve_train_options(given);
  CHECK(split_option_list(resolved.at("inputs")) == job.dataset.inputs);
  CHECK(split_option_list(resolved.at("outputs")) == job.dataset.outputs);
  CHECK(split_option_list(resolved.at("clock")) == std::vector<std::string>{"nav=1=source"});
}

// Regression (a hostile-input probe): "--hidden ," split into no size and meant a network without
// hidden layers, while "--hidden 0" was refused; both are refused now, naming --layers.
TEST_CASE("an empty list of hidden sizes is refused like a size of 0", "[analysis][options]") {
  for (const char* hidden : {",", "", "0"}) {
    INFO("--hidden '" << hidden << "'");
    const TrainOptionValues given = {
        {"inputs", "u"}, {"outputs", "y"}, {"rate", "10"}, {"hidden", hidden}};
    CHECK_THROWS_WITH(resolve_train_options(given), Catch::Contains("sizes like 16 or 16,8"));
  }
}
