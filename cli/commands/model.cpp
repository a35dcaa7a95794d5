// train, eval, predict and model (show, export): the dynamic network from the command line.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "anemone/analysis/evaluation.hpp"
#include "anemone/analysis/online_trainer.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/logger/csv.hpp"
#include "anemone/schema/numbers.hpp"
#include "commands.hpp"
#include "modeling.hpp"

namespace anemone::cli {
namespace {

namespace an = anemone::analysis;

volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void on_interrupt(int) { g_interrupted = 1; }

std::string fixed(double v, int digits) { return format_fixed(v, digits); }

std::string duration_text(double seconds) {
  if (!std::isfinite(seconds)) return "?";
  if (seconds < 90) return fixed(seconds, 0) + " s";
  if (seconds < 5400) return fixed(seconds / 60, 1) + " min";
  return fixed(seconds / 3600, 1) + " h";
}

// Channels ending in "_rate" are derived by the synchronizer.
std::vector<std::string> derived_channels(const DatasetSettings& s) {
  std::vector<std::string> out;
  for (const auto* list : {&s.inputs, &s.outputs}) {
    for (const auto& name : *list) {
      if (name.size() > 5 && name.ends_with("_rate")) out.push_back(name);
    }
  }
  return out;
}

std::map<std::string, std::string> parse_clocks(const std::vector<std::string>& items) {
  std::map<std::string, std::string> clocks;
  for (const auto& item : items) {
    auto eq = item.find('=');
    if (eq == std::string::npos) throw Error("--clock takes STREAM=receive|source, got " + item);
    std::string clock = item.substr(eq + 1);
    logger::parse_clock(clock);  // validates
    clocks[item.substr(0, eq)] = clock;
  }
  return clocks;
}

// ---- train -----------------------------------------------------------------------------------

struct TrainArgs {
  std::vector<std::string> missions;
  std::string inputs = "tau_x,tau_z,tau_N";
  std::string outputs = "depth,heading";
  double rate = 0.0;
  std::string dataset;
  std::vector<std::string> clocks;
  std::optional<double> max_gap;
  int P = 2;
  int Q = 2;
  std::string hidden = "16";
  std::optional<std::string>
      layers;  // --layers: every layer explicitly (parse_layers); excludes the above
  std::string input_layer = "pass";
  std::string output_activation = "identity";
  bool no_bias = false;
  std::string horizon = "inf";
  std::string trainer = "batch";
  double online_lr = an::OnlineOptions{}.eta;
  std::string online_variant = "recursive";
  std::string optimizer = "adam";
  double lr = an::TrainOptions{}.lr;
  int epochs = an::TrainOptions{}.epochs;
  an::Index window = an::TrainOptions{}.window;
  an::Index train_warmup = an::TrainOptions{}.warmup;
  an::Index batch_windows = an::TrainOptions{}.batch_windows;
  an::Index anchor_stride = an::TrainOptions{}.anchor_stride;
  double val_fraction = an::TrainOptions{}.val_fraction;
  int patience = an::TrainOptions{}.patience;
  double clip = an::TrainOptions{}.clip_norm;
  std::uint64_t seed = 1;
  int threads = 1;
  bool resume = false;
  std::string out;
  std::string format = "binary";
  double checkpoint_every_s = 10.0;
  bool json = false;
};

std::string checkpoint_path(const std::string& out) { return out + ".checkpoint"; }

// The --layers grammar (docs/cli.md, train): layers from input to output, separated by commas,
//   LAYER  = NEURONS ":" P ":" Q { ":" OPTION }
//   OPTION = "tanh" | "identity" | "nobias" | "single"
// Activation: tanh unless given, except the last (output) layer, which is identity unless given
// (the defaults of --hidden and --output-activation). `nobias`: no bias c_j. `single`: a
// single-input layer (neuron j sees input j only, so NEURONS must equal the layer's inputs).
// The last layer must have one neuron per output channel.
const char* const kLayerGrammar = "NEURONS:P:Q[:tanh|identity][:nobias][:single]";

an::NetworkSpec parse_layers(const std::string& text, const std::vector<std::string>& inputs,
                             const std::vector<std::string>& outputs) {
  std::vector<std::string> items;
  std::string item;
  for (char c : text + ",") {
    if (c == ',') {
      items.push_back(item);
      item.clear();
    } else if (c != ' ') {
      item.push_back(c);
    }
  }
  if (items.size() == 1 && items[0].empty()) {
    throw Error(std::string("--layers needs at least one layer, ") + kLayerGrammar);
  }
  an::NetworkSpec spec;
  spec.inputs = static_cast<int>(inputs.size());
  for (std::size_t l = 0; l < items.size(); ++l) {
    const std::string where = "--layers: layer " + std::to_string(l) + " ('" + items[l] + "'): ";
    std::vector<std::string> fields;
    std::string field;
    for (char c : items[l] + ":") {
      if (c == ':') {
        fields.push_back(field);
        field.clear();
      } else {
        field.push_back(c);
      }
    }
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
    an::LayerSpec layer;
    layer.neurons = count(0, "NEURONS", 1);
    layer.P = count(1, "P", 0);
    layer.Q = count(2, "Q", 0);
    const bool last = l + 1 == items.size();
    layer.activation = last ? an::Activation::Identity : an::Activation::Tanh;
    bool activation_given = false;
    for (std::size_t i = 3; i < fields.size(); ++i) {
      const std::string& option = fields[i];
      if (option == "tanh" || option == "identity") {
        if (activation_given) throw Error(where + "more than one activation");
        activation_given = true;
        layer.activation = an::parse_activation(option);
      } else if (option == "nobias" && layer.bias) {
        layer.bias = false;
      } else if (option == "single" && !layer.single_input) {
        layer.single_input = true;
      } else if (option == "nobias" || option == "single") {
        throw Error(where + "'" + option + "' given twice");
      } else {
        throw Error(where + "unknown option '" + option +
                    "' (expected tanh, identity, nobias or single)");
      }
    }
    spec.layers.push_back(layer);
  }
  const int n_out = spec.outputs();
  if (n_out != static_cast<int>(outputs.size())) {
    throw Error("--layers: the last layer (the output layer) has " + std::to_string(n_out) +
                " neuron(s) but there are " + std::to_string(outputs.size()) +
                " output channel(s) (" + join_list(outputs) + "): it needs one neuron per output");
  }
  try {
    spec.Validate();
  } catch (const Error& e) {
    throw Error(std::string("--layers: ") + e.what());
  }
  return spec;
}

// The --layers text that rebuilds `spec` (every field explicit), e.g. "8:2:2:identity,1:0:0:..".
std::string layers_text(const an::NetworkSpec& spec) {
  std::string text;
  for (const auto& l : spec.layers) {
    if (!text.empty()) text += ',';
    text += std::to_string(l.neurons) + ':' + std::to_string(l.P) + ':' + std::to_string(l.Q) +
            ':' + std::string(an::to_string(l.activation));
    if (!l.bias) text += ":nobias";
    if (l.single_input) text += ":single";
  }
  return text;
}

nlohmann::json summary_json(const an::TrainSummary& s) {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  nlohmann::json curve_train = nlohmann::json::array(), curve_val = nlohmann::json::array();
  for (double v : s.curve.train) curve_train.push_back(num(v));
  for (double v : s.curve.val) curve_val.push_back(num(v));
  return {{"status", an::to_string(s.status)},
          {"message", s.message},
          {"epochs_run", s.epochs_run},
          {"best_epoch", s.best_epoch},
          {"final_train_loss", num(s.final_train_loss)},
          {"final_val_loss", num(s.final_val_loss)},
          {"best_loss", num(s.best_loss)},
          {"seconds", s.seconds},
          {"train_samples", s.train_samples},
          {"val_samples", s.val_samples},
          {"windows", s.windows},
          {"learning_curve", {{"train", curve_train}, {"val", curve_val}}}};
}

void run_train(const Context& ctx, const TrainArgs& a) {
  if (a.out.empty()) throw Error("give --out MODEL");
  ModelFile model;
  DatasetSettings settings;
  bool resuming = false;
  if (a.resume && std::filesystem::exists(checkpoint_path(a.out))) {
    model = load_model_file(checkpoint_path(a.out));
    settings = model.settings();
    resuming = true;
    ctx.log("resuming from " + checkpoint_path(a.out) + " after epoch " +
            std::to_string(model.state.epoch));
  } else {
    if (a.resume) ctx.log("no checkpoint " + checkpoint_path(a.out) + " yet: starting afresh");
    settings.rate_hz = a.rate;
    settings.inputs = split_list(a.inputs);
    settings.outputs = split_list(a.outputs);
    settings.clocks = parse_clocks(a.clocks);
    // Default: 1 s as for `sync`, but never less than 3 grid periods, so that slowly sampled
    // data (the Cascaded Tanks at Ts = 4 s) is not cut at every sample.
    settings.max_gap_s = a.max_gap.value_or(a.rate > 0 ? std::max(1.0, 3.0 / a.rate) : 1.0);
    settings.derive = derived_channels(settings);
  }

  std::vector<std::string> hashes;
  an::SequenceSet data = load_sequences(ctx, a.missions, settings, a.dataset, &hashes);
  if (settings.rate_hz <= 0) settings.rate_hz = data.rate_hz;

  an::TrainOptions options;
  if (resuming) {
    options = model.options;
    options.epochs = a.epochs;  // a resumed run may be extended
    options.threads = a.threads;
  } else {
    options.epochs = a.epochs;
    options.optimizer = an::parse_optimizer(a.optimizer);
    options.lr = a.lr;
    options.window = a.window;
    options.warmup = a.train_warmup;
    options.batch_windows = a.batch_windows;
    options.anchor_stride = a.anchor_stride;
    options.val_fraction = a.val_fraction;
    options.patience = a.patience;
    options.clip_norm = a.clip;
    options.seed = a.seed;
    options.threads = a.threads;
    double h = parse_horizon(a.horizon);
    options.horizon =
        std::isfinite(h) ? std::max<an::Index>(1, std::llround(h * settings.rate_hz)) : 0;
  }
  options.Validate();

  if (!resuming) {
    if (a.layers) {
      model.spec = parse_layers(*a.layers, settings.inputs, settings.outputs);
    } else {
      an::ArchitectureOptions arch;
      arch.inputs = static_cast<int>(settings.inputs.size());
      arch.outputs = static_cast<int>(settings.outputs.size());
      arch.input_layer = an::parse_input_layer(a.input_layer);
      arch.hidden.clear();
      for (const auto& h : split_list(a.hidden)) {
        auto n = parse_int(h);
        if (!n || *n < 1)
          throw Error("--hidden takes sizes like 16 or 16,8 (got '" + a.hidden + "')");
        arch.hidden.push_back(static_cast<int>(*n));
      }
      arch.P = a.P;
      arch.Q = a.Q;
      arch.output_activation = an::parse_activation(a.output_activation);
      arch.bias = !a.no_bias;
      model.spec = an::make_network_spec(arch);
    }
    model.normalization = an::Normalization::Fit(data.inputs, data.outputs, data.input_channels,
                                                 data.output_channels);
    // Baselines are fitted now, on the same training data in physical units, and travel with
    // the model so that every evaluation can show them.
    model.info["baselines"] = an::baselines_to_json(an::fit_baselines(data.inputs, data.outputs));
  }
  model.info["dataset"] = settings.to_json();
  model.info["missions"] = a.missions;
  model.info["datasets"] = hashes;
  model.info["trainer"] = "batch";
  model.info["horizon_s"] =
      options.horizon > 0 ? nlohmann::json(static_cast<double>(options.horizon) / settings.rate_hz)
                          : nlohmann::json("inf");

  an::DynamicNetwork network(model.spec);
  if (resuming) network.set_parameters(model.parameters);
  auto sequences = normalized_sequences(data, model.normalization);
  ctx.log("training " + std::to_string(network.parameter_count()) + " parameters (layers " +
          layers_text(model.spec) + ") on " + std::to_string(data.samples()) + " samples (" +
          std::to_string(data.segments()) + " segment(s)), " + std::to_string(options.epochs) +
          " epochs max, " + std::string(an::to_string(options.optimizer)) + ", seed " +
          std::to_string(options.seed));

  if (a.trainer == "online") {
    if (resuming) throw Error("--resume applies to the batch trainer only");
    // The paper's per-sample algorithm, `epochs` passes over the training segments, starting
    // from the seeded initialization.
    an::Random random(options.seed);
    network.initialize(random, options.init);
    an::OnlineOptions online;
    online.eta = a.online_lr;
    online.variant = an::parse_online_variant(a.online_variant);
    online.Validate();
    const auto start = std::chrono::steady_clock::now();
    an::OnlineTrainer trainer(network, online);
    for (int epoch = 1; epoch <= options.epochs; ++epoch) {
      for (const auto& seq : sequences) {
        trainer.reset();
        trainer.run(seq.inputs, seq.outputs);
      }
      double loss = an::sequence_loss(network, sequences, options.loss());
      ctx.log("online pass " + std::to_string(epoch) + "/" + std::to_string(options.epochs) +
              "  free-run loss " + format_fixed(loss, 6));
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    model.parameters = network.parameters();
    model.options = options;
    model.info["trainer"] = "online";
    model.info["online"] = {{"eta", online.eta},
                            {"variant", an::to_string(online.variant)},
                            {"passes", options.epochs},
                            {"updates", trainer.steps()},
                            {"skipped_updates", trainer.skipped_updates()},
                            {"seconds", seconds}};
    save_model_file(a.out, model, a.format);
    if (a.json) {
      print_json({{"model", a.out},
                  {"trainer", "online"},
                  {"parameters", network.parameter_count()},
                  {"max_pole", network.max_pole_modulus()},
                  {"online", model.info["online"]}});
    } else {
      std::cout << "trained " << network.parameter_count() << " parameters online ("
                << an::to_string(online.variant) << ", eta " << format_double(online.eta) << ", "
                << options.epochs << " passes, " << duration_text(seconds) << "); model written to "
                << a.out << '\n';
    }
    return;
  }

  g_interrupted = 0;
  auto previous_int = std::signal(SIGINT, on_interrupt);
  auto previous_term = std::signal(SIGTERM, on_interrupt);
  const bool tty = isatty(STDERR_FILENO);
  auto last_checkpoint = std::chrono::steady_clock::now();
  auto last_line = std::chrono::steady_clock::time_point{};
  double epoch_seconds = 0;
  auto save_checkpoint = [&](const an::TrainerState& state) {
    ModelFile ck = model;
    ck.parameters = state.parameters;
    ck.options = options;
    ck.state = state;
    save_model_file(checkpoint_path(a.out), ck, "binary");
  };
  auto on_epoch = [&](const an::EpochReport& r, const an::TrainerState& state) {
    epoch_seconds = 0.8 * epoch_seconds + 0.2 * r.seconds;
    if (r.epoch == 1) epoch_seconds = r.seconds;
    auto now = std::chrono::steady_clock::now();
    if (now - last_checkpoint > std::chrono::duration<double>(a.checkpoint_every_s) ||
        g_interrupted) {
      save_checkpoint(state);
      last_checkpoint = now;
    }
    if (!ctx.quiet &&
        (tty || ctx.verbose || now - last_line > std::chrono::seconds(5) || r.epoch == r.epochs)) {
      last_line = now;
      std::string line = "epoch " + std::to_string(r.epoch) + "/" + std::to_string(r.epochs) +
                         "  loss " + format_fixed(r.train_loss, 6) + "  val " +
                         (std::isfinite(r.val_loss) ? format_fixed(r.val_loss, 6) : "-") +
                         (r.improved ? " *" : "  ") + "  ETA " +
                         duration_text(epoch_seconds * (r.epochs - r.epoch));
      std::cerr << (tty ? "\r" + line + "   " : line + "\n") << std::flush;
    }
    return g_interrupted == 0;
  };
  an::TrainSummary summary = an::train_batch(network, sequences, options, model.state, on_epoch);
  std::signal(SIGINT, previous_int);
  std::signal(SIGTERM, previous_term);
  if (tty && !ctx.quiet) std::cerr << '\n';
  save_checkpoint(model.state);

  model.parameters = network.parameters();  // the best epoch's parameters
  model.options = options;
  model.info["summary"] = summary_json(summary);
  save_model_file(a.out, model, a.format);

  if (a.json) {
    nlohmann::json j = summary_json(summary);
    j["model"] = a.out;
    j["parameters"] = network.parameter_count();
    j["max_pole"] = network.max_pole_modulus();
    print_json(j);
  } else {
    std::cout << "trained " << network.parameter_count()
              << " parameters: " << an::to_string(summary.status) << " after " << summary.epochs_run
              << " epochs (best " << summary.best_epoch << ", loss "
              << format_fixed(summary.best_loss, 6) << "), " << duration_text(summary.seconds)
              << "; max |pole| " << format_fixed(network.max_pole_modulus(), 4) << "\n"
              << summary.message << "\nmodel written to " << a.out << '\n';
  }
  if (summary.status == an::TrainStatus::Interrupted) {
    throw Error("training interrupted; continue with the same command and --resume");
  }
}

// ---- eval ------------------------------------------------------------------------------------

struct EvalArgs {
  std::vector<std::string> models;  // one model, or the members of an ensemble
  std::vector<std::string> missions;
  std::string dataset;
  std::string mode = "simulation";
  std::string horizon = "inf";
  std::optional<double> warmup;
  bool json = false;
  std::string predictions;
  double online_lr = an::OnlineOptions{}.eta;
  std::string online_variant = "recursive";
};

// Prediction mode (the paper's first phase): the model adapts online to the measured outputs
// while it steps through the mission, each output predicted before the update that uses it.
// The parameters carry over from segment to segment; the filter state restarts at each one.
std::vector<an::Matrix> predict_online(const ModelFile& model, const an::SequenceSet& data,
                                       const an::OnlineOptions& options) {
  an::DynamicNetwork network = model.network();
  an::OnlineTrainer trainer(network, options);
  std::vector<an::Matrix> out;
  for (std::size_t s = 0; s < data.segments(); ++s) {
    trainer.reset();
    an::Matrix y = trainer.run(model.normalization.normalize_inputs(data.inputs[s]),
                               model.normalization.normalize_outputs(data.outputs[s]));
    out.push_back(model.normalization.denormalize_outputs(y));
  }
  return out;
}

// The model's free-run output over each segment, in physical units.
std::vector<an::Matrix> simulate_model(const ModelFile& model, const an::SequenceSet& data) {
  an::DynamicNetwork network = model.network();
  std::vector<an::Matrix> out;
  for (std::size_t s = 0; s < data.segments(); ++s) {
    an::Matrix y = network.simulate(model.normalization.normalize_inputs(data.inputs[s]));
    out.push_back(model.normalization.denormalize_outputs(y));
  }
  return out;
}

// The output of an ensemble: per segment, the mean over models of their outputs in physical
// units, summed in the order the models were given and then divided by their count. A single
// model's output is returned as it is, so one --model reproduces the single-model result bit for
// bit. outputs[m][s] is model m's output on segment s; every model has the same segments and
// shapes (same dataset settings, load_ensemble).
std::vector<an::Matrix> ensemble_mean(std::vector<std::vector<an::Matrix>> outputs) {
  std::vector<an::Matrix> mean = std::move(outputs.front());
  if (outputs.size() == 1) return mean;
  for (std::size_t m = 1; m < outputs.size(); ++m) {
    for (std::size_t s = 0; s < mean.size(); ++s) mean[s] += outputs[m][s];
  }
  for (auto& segment : mean) segment /= static_cast<double>(outputs.size());
  return mean;
}

void print_eval_text(const an::EvaluationReport& r) {
  std::cout << "horizon "
            << (std::isfinite(r.horizon_s) ? format_double(r.horizon_s) + " s" : "inf")
            << ", warm-up " << format_double(r.warmup_s) << " s, " << r.segments << " segment(s), "
            << r.windows << " window(s), " << r.samples << " evaluated samples\n";
  std::printf("%-14s %-10s %12s %9s %9s %12s\n", "model", "output", "RMSE", "NRMSE", "fit %",
              "max |e|");
  auto rows = [](const std::string& name, const std::vector<an::OutputReport>& outputs) {
    for (const auto& o : outputs) {
      std::printf("%-14s %-10s %12s %9s %9s %12s  %s\n", name.c_str(), o.channel.name.c_str(),
                  format_fixed(o.metrics.rmse, 4).c_str(), format_fixed(o.metrics.nrmse, 3).c_str(),
                  format_fixed(o.metrics.fit_pct, 1).c_str(),
                  format_fixed(o.metrics.max_abs, 4).c_str(), o.channel.unit.c_str());
    }
  };
  rows("network", r.outputs);
  for (const auto& b : r.baselines) rows(b.name, b.outputs);
  for (std::size_t i = 0; i < r.outputs.size(); ++i) {
    if (i < r.beaten_by.size() && !r.beaten_by[i].empty()) {
      std::string names;
      for (const auto& n : r.beaten_by[i]) names += (names.empty() ? "" : ", ") + n;
      std::cout << "FLAG: on " << r.outputs[i].channel.name
                << " the network loses to the naive baseline(s) " << names << '\n';
    }
  }
}

void run_eval(const Context& ctx, const EvalArgs& a) {
  // Several models form an ensemble: the reported output is the mean of theirs. Averaging
  // commutes with the additive anchoring of a finite horizon (mean(y_m - y_m(k0)) + y(k0) is the
  // mean of the anchored outputs), so the protocol runs once on the mean. In prediction mode each
  // model adapts online on its own, as it would alone. Baselines come from the first model.
  std::vector<ModelFile> models = load_ensemble(a.models);
  const ModelFile& model = models.front();
  DatasetSettings settings = model.settings();
  an::SequenceSet data = load_sequences(ctx, a.missions, settings, a.dataset);
  std::vector<std::vector<an::Matrix>> outputs;
  if (a.mode == "prediction") {
    an::OnlineOptions online;
    online.eta = a.online_lr;
    online.variant = an::parse_online_variant(a.online_variant);
    online.Validate();
    for (const auto& m : models) outputs.push_back(predict_online(m, data, online));
  } else {
    for (const auto& m : models) outputs.push_back(simulate_model(m, data));
  }
  std::vector<an::Matrix> predicted = ensemble_mean(std::move(outputs));

  an::EvaluationInput input;
  for (const auto& c : data.output_channels) input.outputs.push_back({c.name, c.unit, c.is_angle});
  for (const auto& c : data.input_channels) input.input_names.push_back(c.name);
  input.inputs = data.inputs;
  input.measured = data.outputs;
  input.model = predicted;
  an::EvaluationOptions options;
  options.protocol.rate_hz = data.rate_hz;
  options.protocol.horizon_s = parse_horizon(a.horizon);
  // Default warm-up: 5 grid samples (the Cascaded Tanks literature skips 5).
  options.protocol.warmup_s = a.warmup.value_or(5.0 / data.rate_hz);
  an::EvaluationReport report = an::evaluate(input, model.baselines(), options);

  if (!a.predictions.empty()) {
    auto protocol = an::apply_protocol(data.outputs, predicted, options.protocol);
    std::vector<std::string> names;
    for (const auto& c : data.output_channels) names.push_back(c.name);
    std::vector<std::int64_t> ids;
    for (std::size_t s = 0; s < data.segments(); ++s) ids.push_back(static_cast<std::int64_t>(s));
    std::ofstream out(a.predictions, std::ios::binary);
    if (!out) throw Error(a.predictions + ": cannot write");
    an::write_predictions_csv(out, names, ids, data.start_s, data.rate_hz, data.outputs, protocol);
    if (!out) throw Error(a.predictions + ": write failed");
  }
  if (a.json) {
    auto j = nlohmann::json::parse(an::report_to_json(report));
    j["model"] = a.models.front();
    j["models"] = a.models;
    j["missions"] = a.missions;
    j["mode"] = a.mode;
    print_json(j);
  } else {
    if (models.size() > 1) {
      std::cout << "network: the mean of " << models.size() << " models (baselines from "
                << a.models.front() << ")\n";
    }
    print_eval_text(report);
  }
}

// ---- predict ---------------------------------------------------------------------------------

struct PredictArgs {
  std::vector<std::string> models;  // one model, or the members of an ensemble
  std::string mission;
  std::string controls;
  std::string out;
};

void run_predict(const Context& ctx, const PredictArgs& a) {
  std::vector<ModelFile> models = load_ensemble(a.models);
  DatasetSettings settings = models.front().settings();
  an::SequenceSet data;
  if (!a.mission.empty()) {
    data = load_sequences(ctx, {a.mission}, settings, "");
  } else {
    // A CSV with a header naming the model's input channels (other columns are ignored) and
    // optionally time_s; rows are taken as consecutive samples at the model's rate.
    auto reader = logger::CsvReader::from_file(a.controls, a.controls);
    reader.read_header();
    std::vector<std::size_t> columns;
    for (const auto& name : settings.inputs) {
      auto index = reader.column_index(name);
      if (!index) {
        throw Error(a.controls + ": no column '" + name + "' (the model's inputs are needed; " +
                    "the header has: " + reader.header_list() + ")");
      }
      columns.push_back(*index);
    }
    std::vector<double> values;
    an::Index rows = 0;
    while (true) {
      auto status = reader.next();
      if (status == logger::CsvStatus::End) break;
      if (status != logger::CsvStatus::Row) {
        throw Error(a.controls + ": line " + std::to_string(reader.line()) + ": malformed row");
      }
      for (std::size_t c = 0; c < columns.size(); ++c) {
        auto v = parse_double(reader.fields()[columns[c]]);
        if (!v || !std::isfinite(*v)) {
          throw Error(a.controls + ": line " + std::to_string(reader.line()) + ", column " +
                      std::to_string(columns[c] + 1) + ": expected a finite number for " +
                      settings.inputs[c]);
        }
        values.push_back(*v);
      }
      ++rows;
    }
    if (rows == 0) throw Error(a.controls + ": no rows");
    an::Matrix u =
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            values.data(), rows, static_cast<an::Index>(columns.size()));
    data.rate_hz = settings.rate_hz;
    data.inputs.push_back(u);
    data.outputs.push_back(an::Matrix::Zero(rows, static_cast<an::Index>(settings.outputs.size())));
    data.start_s.push_back(0.0);
  }
  std::vector<std::vector<an::Matrix>> outputs;
  for (const auto& m : models) outputs.push_back(simulate_model(m, data));
  auto predicted = ensemble_mean(std::move(outputs));
  std::ofstream out(a.out, std::ios::binary);
  if (!out) throw Error(a.out + ": cannot write");
  out << "segment,time_s";
  for (const auto& n : settings.inputs) out << ',' << n;
  for (const auto& n : settings.outputs) out << ',' << n << "_model";
  out << '\n';
  for (std::size_t s = 0; s < data.segments(); ++s) {
    for (an::Index k = 0; k < predicted[s].rows(); ++k) {
      out << s << ',' << format_double(data.start_s[s] + static_cast<double>(k) / data.rate_hz);
      for (an::Index c = 0; c < data.inputs[s].cols(); ++c) {
        out << ',' << format_double(data.inputs[s](k, c));
      }
      for (an::Index c = 0; c < predicted[s].cols(); ++c) {
        out << ',' << format_double(predicted[s](k, c));
      }
      out << '\n';
    }
  }
  if (!out) throw Error(a.out + ": write failed");
  ctx.log("predicted " + std::to_string(data.samples()) + " samples into " + a.out);
}

// ---- model show / export ---------------------------------------------------------------------

nlohmann::json complex_list(const std::vector<std::complex<double>>& poles) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& p : poles) {
    list.push_back({{"re", p.real()}, {"im", p.imag()}, {"abs", std::abs(p)}});
  }
  return list;
}

nlohmann::json model_json(const ModelFile& model, bool with_coefficients) {
  an::DynamicNetwork net = model.network();
  nlohmann::json layers = nlohmann::json::array();
  for (std::size_t l = 0; l < net.layers().size(); ++l) {
    const auto& layer = net.layers()[l];
    nlohmann::json neurons = nlohmann::json::array();
    for (int j = 0; j < layer.spec.neurons; ++j) {
      nlohmann::json n = {{"poles", complex_list(net.poles(static_cast<int>(l), j))}};
      if (with_coefficients) {
        auto row = [&](const an::Matrix& m) {
          std::vector<double> v(static_cast<std::size_t>(m.cols()));
          for (an::Index c = 0; c < m.cols(); ++c) v[static_cast<std::size_t>(c)] = m(j, c);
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
                      {"activation", an::to_string(layer.spec.activation)},
                      {"bias", layer.spec.bias},
                      {"single_input", layer.spec.single_input},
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
  return {{"inputs", net.inputs()},
          {"outputs", net.outputs()},
          {"parameters", net.parameter_count()},
          {"max_pole", net.max_pole_modulus()},
          {"layers", layers},
          {"layers_spec", layers_text(net.spec())},
          {"normalization", norm},
          {"dataset", model.info.value("dataset", nlohmann::json())},
          {"missions", model.info.value("missions", nlohmann::json())},
          {"datasets", model.info.value("datasets", nlohmann::json())},
          {"trainer", model.info.value("trainer", nlohmann::json())},
          {"horizon_s", model.info.value("horizon_s", nlohmann::json())},
          {"training", model.info.value("summary", nlohmann::json())},
          {"seed", model.options.seed},
          {"epochs", model.options.epochs},
          {"optimizer", an::to_string(model.options.optimizer)},
          {"lr", model.options.lr}};
}

void show_model(const std::string& path, bool json) {
  ModelFile model = load_model_file(path);
  nlohmann::json j = model_json(model, true);
  if (json) {
    print_json(j);
    return;
  }
  auto settings = model.settings();
  std::cout << "model " << path << "\n  inputs:  ";
  for (const auto& n : settings.inputs) std::cout << n << ' ';
  std::cout << "\n  outputs: ";
  for (const auto& n : settings.outputs) std::cout << n << ' ';
  std::cout << "\n  rate " << format_double(settings.rate_hz) << " Hz, max gap "
            << format_double(settings.max_gap_s) << " s\n  " << j["parameters"].get<long long>()
            << " parameters, max |pole| " << format_fixed(j["max_pole"].get<double>(), 4)
            << "\n  layers (train --layers): " << j["layers_spec"].get<std::string>() << '\n';
  int index = 0;
  for (const auto& layer : j["layers"]) {
    std::cout << "  layer " << index++ << ": " << layer["neurons"].get<int>()
              << " neurons, P=" << layer["P"].get<int>() << " Q=" << layer["Q"].get<int>() << ", "
              << layer["activation"].get<std::string>()
              << (layer["bias"].get<bool>() ? "" : ", no bias")
              << (layer["single_input"].get<bool>() ? ", single-input" : "") << '\n';
    int n = 0;
    for (const auto& neuron : layer["neuron"]) {
      std::cout << "    neuron " << n++ << ": g=" << format_fixed(neuron["g"].get<double>(), 4)
                << " b=[";
      for (const auto& b : neuron["b"]) std::cout << ' ' << format_fixed(b.get<double>(), 4);
      std::cout << " ] a=[";
      for (const auto& v : neuron["a"]) std::cout << ' ' << format_fixed(v.get<double>(), 4);
      std::cout << " ] |poles|=[";
      for (const auto& p : neuron["poles"])
        std::cout << ' ' << format_fixed(p["abs"].get<double>(), 4);
      std::cout << " ]\n";
    }
  }
  if (j["training"].is_object()) {
    const auto& t = j["training"];
    std::cout << "  training: " << t["status"].get<std::string>() << ", "
              << t["epochs_run"].get<int>() << " epochs, best " << t["best_epoch"].get<int>()
              << ", " << duration_text(t["seconds"].get<double>()) << '\n';
  }
}

void register_model_commands(CLI::App& app, Context& ctx) {
  // train
  static TrainArgs t;
  auto* train = app.add_subcommand(
      "train",
      "Train a dynamic neural network (IIR neurons, the paper's model) on synchronized "
      "missions, by backpropagation through time (or --trainer online, the paper's algorithm); "
      "checkpoints to MODEL.checkpoint as it goes");
  train->add_option("--mission", t.missions, "Training mission (repeatable)")->required();
  train->add_option("--inputs", t.inputs, "Input (control) channels");
  train->add_option("--outputs", t.outputs,
                    "Output (state) channels; NAME_rate channels are derived by the synchronizer");
  train->add_option("--rate", t.rate, "Grid rate of the synchronized data in Hz")->type_name("HZ");
  train->add_option("--dataset", t.dataset,
                    "Use this stored dataset (hash or prefix) of the mission");
  train->add_option("--clock", t.clocks, "STREAM=receive|source (default: docs/sync.md)");
  train->add_option("--max-gap", t.max_gap,
                    "Gap in seconds that splits segments (default: 1 s, at least 3 grid periods)");
  train->add_option("--P", t.P, "Feedback (denominator) order of every neuron's IIR filter");
  train->add_option("--Q", t.Q, "Feed-forward (numerator) order of every neuron's IIR filter");
  train->add_option("--hidden", t.hidden, "Hidden layer sizes, e.g. 16 or 16,8");
  train
      ->add_option("--layers", t.layers,
                   "Every layer explicitly, input to output: comma-separated "
                   "NEURONS:P:Q[:tanh|identity][:nobias][:single] (tanh by default, the last "
                   "layer identity; single: one single-input neuron per input; the last layer "
                   "has one neuron per output), e.g. a Wiener-Hammerstein stack "
                   "8:2:2:identity,16:0:0:tanh,8:2:2:identity,1:0:0:identity. Replaces --hidden, "
                   "--P, --Q, --input-layer, --output-activation and --no-bias")
      ->type_name("SPEC");
  train
      ->add_option("--input-layer", t.input_layer,
                   "dynamic: one single-input dynamic neuron per input (the paper); pass: none")
      ->check(CLI::IsMember({"dynamic", "pass"}));
  train->add_option("--output-activation", t.output_activation, "identity or tanh")
      ->check(CLI::IsMember({"identity", "tanh"}));
  train->add_flag("--no-bias", t.no_bias, "Neurons without bias");
  train->add_option("--horizon", t.horizon,
                    "inf: simulation error over whole windows; SECONDS: the anchored-window loss "
                    "that `eval --horizon SECONDS` measures");
  train
      ->add_option("--trainer", t.trainer,
                   "batch: BPTT with Adam or L-BFGS (default); online: the paper's per-sample "
                   "algorithm, --epochs passes")
      ->check(CLI::IsMember({"batch", "online"}));
  train->add_option("--online-lr", t.online_lr, "Online trainer: learning rate eta (eq. 10)");
  train
      ->add_option("--online-variant", t.online_variant,
                   "Online trainer: truncated (the paper) or recursive (exact sensitivities)")
      ->check(CLI::IsMember({"truncated", "recursive"}));
  train->add_option("--optimizer", t.optimizer, "adam or lbfgs")
      ->check(CLI::IsMember({"adam", "lbfgs"}));
  train->add_option("--lr", t.lr, "Adam step size");
  train->add_option("--epochs", t.epochs, "Maximum epochs (early stopping may end sooner)");
  train->add_option("--window", t.window, "Training window length in samples");
  train->add_option("--train-warmup", t.train_warmup,
                    "Samples at the start of each window excluded from the loss");
  train->add_option("--batch-windows", t.batch_windows, "Windows per Adam step (0: all)");
  train->add_option("--anchor-stride", t.anchor_stride,
                    "With --horizon: anchor a horizon window at every N-th sample of a training "
                    "window (0: only eval's consecutive windows)");
  train->add_option("--val-fraction", t.val_fraction,
                    "Tail of the training data held out for early stopping");
  train->add_option("--patience", t.patience,
                    "Epochs without improvement before stopping (0: off)");
  train->add_option("--clip", t.clip, "Gradient norm clip (0: off)");
  train->add_option("--seed", t.seed, "Seed of every random choice");
  train->add_option("--threads", t.threads, "Worker threads (results do not depend on it)");
  train->add_flag("--resume", t.resume, "Continue from MODEL.checkpoint");
  train->add_option("--out", t.out, "Model file to write")->required()->type_name("MODEL");
  train->add_option("--format", t.format, "Archive format of the model file")
      ->check(CLI::IsMember({"binary", "text", "xml"}));
  train->add_option("--checkpoint-every", t.checkpoint_every_s, "Seconds between checkpoints");
  train->add_flag("--json", t.json, "Print the training summary as JSON");
  train->callback([&ctx, train] {
    if (t.layers) {
      for (const char* name :
           {"--hidden", "--P", "--Q", "--input-layer", "--output-activation", "--no-bias"}) {
        if (train->count(name) > 0) {
          throw CLI::ValidationError(std::string("--layers gives every layer explicitly and "
                                                 "cannot be combined with ") +
                                     name);
        }
      }
    }
    run_train(ctx, t);
  });

  // eval
  static EvalArgs e;
  auto* eval = app.add_subcommand(
      "eval",
      "Evaluate a model on a mission beside the hold, training-mean and ARX baselines: RMSE, "
      "NRMSE, fit %, max error per output (docs/evaluation.md)");
  eval->add_option("--model", e.models,
                   "Model file; repeat it for an ensemble: the mean of the models' outputs in "
                   "physical units (same channels and dataset settings; baselines from the first)")
      ->required()
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  eval->add_option("--mission", e.missions, "Test mission (repeatable)")->required();
  eval->add_option("--dataset", e.dataset, "Use this stored dataset of the mission");
  eval->add_option("--mode", e.mode,
                   "simulation: free run, parameters frozen; prediction: the model adapts online "
                   "to the measured outputs as it steps through the mission (the paper's first "
                   "phase), each sample predicted before its update")
      ->check(CLI::IsMember({"simulation", "prediction"}));
  eval->add_option("--online-lr", e.online_lr, "Prediction mode: learning rate eta (eq. 10)");
  eval->add_option("--online-variant", e.online_variant,
                   "Prediction mode: truncated (the paper) or recursive (exact sensitivities)")
      ->check(CLI::IsMember({"truncated", "recursive"}));
  eval->add_option("--horizon", e.horizon,
                   "inf: whole segments; SECONDS: consecutive windows, anchored at their start");
  eval->add_option("--warmup", e.warmup,
                   "Seconds at the start of each segment excluded from every metric (default: 5 "
                   "grid samples)");
  eval->add_flag("--json", e.json, "Print one JSON document");
  eval->add_option("--export-predictions", e.predictions,
                   "CSV: segment,time_s,warmup,<channel>,<channel>_model per sample");
  eval->callback([&ctx] { run_eval(ctx, e); });

  // predict
  static PredictArgs p;
  auto* predict = app.add_subcommand(
      "predict", "Drive the model with control inputs alone (a simulator of the vehicle)");
  predict
      ->add_option("--model", p.models,
                   "Model file; repeat it for an ensemble: the mean of the models' outputs "
                   "(same channels and dataset settings)")
      ->required()
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  auto* pm = predict->add_option("--mission", p.mission, "Take the controls of this mission");
  auto* pc = predict->add_option("--controls", p.controls,
                                 "CSV with a header naming the model's inputs, one row per sample");
  pm->excludes(pc);
  predict->add_option("--out", p.out, "Output CSV")->required();
  predict->callback([&ctx] {
    if (p.mission.empty() && p.controls.empty())
      throw CLI::RequiredError("--mission or --controls");
    run_predict(ctx, p);
  });

  // model show / export
  auto* model = app.add_subcommand("model", "Inspect and export model files");
  model->require_subcommand(1);
  static std::string show_path;
  static bool show_json = false;
  auto* show = model->add_subcommand(
      "show", "Architecture, parameter count, coefficients, poles per neuron, training summary");
  show->add_option("MODEL", show_path, "Model file")->required();
  show->add_flag("--json", show_json, "Print one JSON document");
  show->callback([] { show_model(show_path, show_json); });
  static std::string export_path, export_out, export_format = "json";
  auto* exp = model->add_subcommand("export", "Write the whole model as JSON");
  exp->add_option("MODEL", export_path, "Model file")->required();
  exp->add_option("--format", export_format, "json")->check(CLI::IsMember({"json"}));
  exp->add_option("--out", export_out, "Output file")->required();
  exp->callback([] {
    ModelFile m = load_model_file(export_path);
    std::ofstream out(export_out, std::ios::binary);
    out << model_json(m, true).dump(2) << '\n';
    if (!out) throw Error(export_out + ": write failed");
  });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(60, register_model_commands);

}  // namespace anemone::cli
