// The `train --layers` grammar (network.hpp): text to NetworkSpec and back.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <string>
#include <vector>

#include "anemone/analysis/network.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::analysis {
namespace {

// Splits on `sep`, keeping empty items (an empty layer or field is an error the caller names).
std::vector<std::string> split_keep_empty(const std::string& text, char sep) {
  std::vector<std::string> items(1);
  for (char c : text) {
    if (c == sep) {
      items.emplace_back();
    } else if (c != ' ') {
      items.back().push_back(c);
    }
  }
  return items;
}

// One stack of layers ("16:2:2,2:2:2"); `what` is "layer" or "bypass layer" in messages.
std::vector<LayerSpec> parse_stack(const std::string& text, const char* what) {
  const std::vector<std::string> items = split_keep_empty(text, ',');
  if (items.size() == 1 && items[0].empty()) {
    throw Error(std::string("--layers needs at least one ") + what + ", " + kLayerGrammar);
  }
  std::vector<LayerSpec> stack;
  for (std::size_t l = 0; l < items.size(); ++l) {
    const std::string where =
        std::string("--layers: ") + what + " " + std::to_string(l) + " ('" + items[l] + "'): ";
    const std::vector<std::string> fields = split_keep_empty(items[l], ':');
    if (items[l].empty() || fields.size() < 3) {
      throw Error(where + "expected " + kLayerGrammar + ", e.g. 16:2:2:tanh");
    }
    auto count = [&](std::size_t i, const char* name, std::int64_t min) {
      auto v = parse_int(fields[i]);
      if (!v || *v < min || *v > 100000) {
        throw Error(where + name + " must be an integer >= " + std::to_string(min) + " (got '" +
                    fields[i] + "')");
      }
      return static_cast<int>(*v);
    };
    LayerSpec layer;
    layer.neurons = count(0, "NEURONS", 1);
    layer.P = count(1, "P", 0);
    layer.Q = count(2, "Q", 0);
    const bool last = l + 1 == items.size();
    layer.activation = last ? Activation::Identity : Activation::Tanh;
    bool activation_given = false;
    for (std::size_t i = 3; i < fields.size(); ++i) {
      const std::string& option = fields[i];
      if (option == "tanh" || option == "identity") {
        if (activation_given) throw Error(where + "more than one activation");
        activation_given = true;
        layer.activation = parse_activation(option);
      } else if (option == "nobias" && layer.bias) {
        layer.bias = false;
      } else if (option == "single" && !layer.single_input) {
        layer.single_input = true;
      } else if (option == "nobias" || option == "single") {
        // NOLINTNEXTLINE(performance-inefficient-string-concatenation): error message, built once
        throw Error(where + "'" + option + "' given twice");
      } else {
        // NOLINTNEXTLINE(performance-inefficient-string-concatenation): error message, built once
        throw Error(where + "unknown option '" + option +
                    "' (expected tanh, identity, nobias or single)");
      }
    }
    stack.push_back(layer);
  }
  return stack;
}

}  // namespace

NetworkSpec parse_layers(const std::string& text, int inputs,
                         const std::vector<std::string>& output_names) {
  const std::vector<std::string> stacks = split_keep_empty(text, '+');
  if (stacks.size() > 2) throw Error("--layers: at most one '+' (the main stack + the bypass)");
  NetworkSpec spec;
  spec.inputs = inputs;
  spec.layers = parse_stack(stacks[0], "layer");
  if (stacks.size() == 2) spec.bypass = parse_stack(stacks[1], "bypass layer");
  const int n_out = spec.outputs();
  if (n_out != static_cast<int>(output_names.size())) {
    throw Error("--layers: the last layer (the output layer) has " + std::to_string(n_out) +
                " neuron(s) but there are " + std::to_string(output_names.size()) +
                " output channel(s) (" + fmt::format("{}", fmt::join(output_names, ",")) +
                "): it needs one neuron per output");
  }
  try {
    spec.validate();
  } catch (const Error& e) {
    throw Error(std::string("--layers: ") + e.what());
  }
  return spec;
}

std::string layers_text(const NetworkSpec& spec) {
  std::string text;
  for (std::size_t i = 0; i < spec.layers.size() + spec.bypass.size(); ++i) {
    const bool bypass = i >= spec.layers.size();
    const LayerSpec& l = bypass ? spec.bypass[i - spec.layers.size()] : spec.layers[i];
    if (i == spec.layers.size()) {
      text += '+';
    } else if (!text.empty()) {
      text += ',';
    }
    text += std::to_string(l.neurons) + ':' + std::to_string(l.P) + ':' + std::to_string(l.Q) +
            ':' + std::string(to_string(l.activation));
    if (!l.bias) text += ":nobias";
    if (l.single_input) text += ":single";
  }
  return text;
}

}  // namespace anemone::analysis
