// A model file as JSON (model_file.hpp: model_to_json), what `model show --json` prints.

#include <algorithm>
#include <complex>

#include "anemone/analysis/model_file.hpp"

namespace anemone::analysis {

namespace {

nlohmann::json complex_list(const std::vector<std::complex<double>>& poles) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& p : poles) {
    list.push_back({{"re", p.real()}, {"im", p.imag()}, {"abs", std::abs(p)}});
  }
  return list;
}

}  // namespace

nlohmann::json model_to_json(const ModelFile& model, bool with_coefficients) {
  DynamicNetwork net = model.network();
  nlohmann::json layers = nlohmann::json::array();
  for (std::size_t l = 0; l < net.layers().size(); ++l) {
    const auto& layer = net.layers()[l];
    nlohmann::json neurons = nlohmann::json::array();
    for (int j = 0; j < layer.spec.neurons; ++j) {
      nlohmann::json n = {{"poles", complex_list(net.poles(static_cast<int>(l), j))}};
      if (with_coefficients) {
        auto row = [&](const Matrix& m) {
          std::vector<double> v(static_cast<std::size_t>(m.cols()));
          for (Index c = 0; c < m.cols(); ++c) v[static_cast<std::size_t>(c)] = m(j, c);
          return v;
        };
        n["w"] = row(layer.W);
        n["bias"] = layer.spec.bias ? nlohmann::json(layer.c(j)) : nlohmann::json();
        n["b"] = row(layer.B);
        n["a"] = row(layer.A);
        n["g"] = layer.g(j);
      }
      neurons.push_back(n);
    }
    layers.push_back({{"neurons", layer.spec.neurons},
                      {"inputs", layer.inputs},
                      {"P", layer.spec.P},
                      {"Q", layer.spec.Q},
                      {"activation", to_string(layer.spec.activation)},
                      {"bias", layer.spec.bias},
                      {"single_input", layer.spec.single_input},
                      {"bypass", static_cast<int>(l) >= net.bypass_begin()},
                      {"neuron", neurons}});
  }
  nlohmann::json norm = {
      {"input_mean", std::vector<double>(model.normalization.input_mean.data(),
                                         model.normalization.input_mean.data() +
                                             model.normalization.input_mean.size())},
      {"input_std", std::vector<double>(model.normalization.input_std.data(),
                                        model.normalization.input_std.data() +
                                            model.normalization.input_std.size())},
      {"output_mean", std::vector<double>(model.normalization.output_mean.data(),
                                          model.normalization.output_mean.data() +
                                              model.normalization.output_mean.size())},
      {"output_std", std::vector<double>(model.normalization.output_std.data(),
                                         model.normalization.output_std.data() +
                                             model.normalization.output_std.size())}};
  // --linear-outputs: the outputs that started from the linear model (null without --init linear).
  nlohmann::json linear_outputs;
  if (model.options.init_kind == InitKind::Linear) {
    linear_outputs = nlohmann::json::array();
    const auto& released = model.options.random_outputs;
    for (std::size_t i = 0; i < model.dataset.outputs.size(); ++i) {
      if (std::find(released.begin(), released.end(), static_cast<int>(i)) == released.end())
        linear_outputs.push_back(model.dataset.outputs[i]);
    }
  }
  return {{"inputs", net.inputs()},
          {"outputs", net.outputs()},
          {"linear_outputs", linear_outputs},
          {"parameters", net.parameter_count()},
          {"max_pole", net.max_pole_modulus()},
          {"layers", layers},
          {"layers_spec", layers_text(net.spec())},
          {"normalization", norm},
          {"dataset", model.dataset.to_json()},
          {"missions", model.info.value("missions", nlohmann::json())},
          {"datasets", model.info.value("datasets", nlohmann::json())},
          {"trainer", to_string(model.trainer)},
          {"horizon_s", model.info.value("horizon_s", nlohmann::json())},
          {"exclude", model.info.value("exclude", nlohmann::json::array())},
          {"training", model.info.value("summary", nlohmann::json())},
          {"online", model.info.value("online", nlohmann::json())},
          {"recipe", model.info.value("recipe", nlohmann::json())},
          {"seed", model.options.seed},
          {"epochs", model.options.epochs},
          {"optimizer", to_string(model.options.optimizer)},
          {"lr", model.options.lr}};
}

}  // namespace anemone::analysis
