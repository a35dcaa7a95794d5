// bench train: how fast the batch trainer runs on this machine, to estimate a sweep's time.
//
// The workload is fixed and seeded so that two machines (or two builds) compare like for like:
// 3 inputs of low-pass filtered Gaussian noise (unit variance) drive a known nonlinear system
// with 2 outputs (below), and the network [3 inputs] -> hidden tanh layer -> 2 identity neurons,
// every neuron an IIR filter of orders P, Q (ArchitectureOptions, no dynamic input layer) is
// trained with Adam on windows of `window` samples, no validation and no early stopping, for
// exactly `epochs` epochs. The data generator and the FLOP count are shared with
// bench/train_bench.cpp (anemone/analysis/workload.hpp), so the two report comparable figures.
//
// Figures: seconds_per_epoch = wall time of all epochs / epochs (data generation and network
// initialization excluded: TrainSummary::seconds); samples_per_second = samples x epochs /
// that time (sample-steps per second, the unit of issue 5's targets); flops_per_epoch by the
// counting rule of flops_per_step() over the samples the windows hold (overlaps included).
#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <thread>

#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/analysis/workload.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

namespace an = anemone::analysis;

struct BenchTrainArgs {
  int hidden = 32;
  int P = 2;
  int Q = 2;
  an::Index samples = 100000;
  int epochs = 20;
  int threads = 1;
  std::uint64_t seed = 1;
  an::Index window = 1000;
  an::Index batch_windows = an::TrainOptions{}.batch_windows;
  bool json = false;
};

// The workload and the FLOP count: anemone/analysis/workload.hpp.
using an::flops_per_step;
using an::synthetic_sequence;

void bench_train(Context& ctx, const BenchTrainArgs& a) {
  an::ArchitectureOptions arch;
  arch.inputs = 3;
  arch.outputs = 2;
  arch.hidden = {a.hidden};
  arch.P = a.P;
  arch.Q = a.Q;
  an::DynamicNetwork network(an::make_network_spec(arch));

  an::TrainOptions options;
  options.epochs = a.epochs;
  options.optimizer = an::OptimizerKind::Adam;
  options.window = a.window;
  options.batch_windows = a.batch_windows;
  options.val_fraction = 0.0;
  options.patience = 0;
  options.seed = a.seed;
  options.threads = a.threads;
  options.validate();
  const int threads = a.threads > 0
                          ? a.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  std::vector<an::Sequence> data = {synthetic_sequence(a.samples, a.seed)};
  const an::DataSplit split = an::split_data(data, options);
  an::Index window_samples = 0;
  for (const auto& w : split.windows) window_samples += w.length;
  // Forward + backward ~ 3x forward (the adjoint recursion, the gradient reductions and the
  // transposed products each cost about one forward); the optimizer (~10 flops per parameter
  // and step) is left out.
  const double flops_per_epoch = 3.0 * flops_per_step(network.spec()) * window_samples;

  ctx.log("bench train: " + std::to_string(network.parameter_count()) + " parameters, " +
          std::to_string(a.samples) + " samples in " + std::to_string(split.windows.size()) +
          " windows, " + std::to_string(a.epochs) + " epochs, " + std::to_string(threads) +
          " thread(s)");
  double min_epoch = std::numeric_limits<double>::infinity();
  an::TrainerState state;
  const an::TrainSummary summary =
      an::train_batch(network, data, options, state, [&](const an::EpochReport& r, const auto&) {
        min_epoch = std::min(min_epoch, r.seconds);
        return true;
      });
  if (summary.status != an::TrainStatus::Completed) {
    throw Error("bench train: training ended early (" + std::string(an::to_string(summary.status)) +
                "): " + summary.message);
  }

  const double seconds = summary.seconds;
  const double per_epoch = seconds / summary.epochs_run;
  const double rate = static_cast<double>(a.samples) * summary.epochs_run / seconds;
  const double gflops = flops_per_epoch / per_epoch * 1e-9;
  if (a.json) {
    print_json({{"threads", threads},
                {"kernels", an::kernel_build()},
                {"hidden", a.hidden},
                {"P", a.P},
                {"Q", a.Q},
                {"samples", a.samples},
                {"epochs", summary.epochs_run},
                {"window", a.window},
                {"batch_windows", a.batch_windows},
                {"windows", split.windows.size()},
                {"seed", a.seed},
                {"parameters", network.parameter_count()},
                {"seconds", seconds},
                {"seconds_per_epoch", per_epoch},
                {"min_epoch_s", min_epoch},
                {"samples_per_second", rate},
                {"flops_per_epoch", flops_per_epoch},
                {"gflops", gflops},
                {"final_train_loss", summary.final_train_loss}});
    return;
  }
  std::cout << "seconds per epoch:   " << format_fixed(per_epoch, 4) << " (fastest epoch "
            << format_fixed(min_epoch, 4) << ")\n"
            << "kernels:             " << an::kernel_build() << "\n"
            << "sample-steps per s:  " << format_fixed(rate, 0) << "\n"
            << "GFLOP/s:             " << format_fixed(gflops, 2) << " ("
            << format_fixed(flops_per_epoch * 1e-9, 3) << " GFLOP per epoch)\n"
            << "estimate:            " << format_fixed(per_epoch * 300, 0)
            << " s for 300 epochs of this network and data size\n";
}

void register_bench(CLI::App& app, Context& ctx) {
  auto* bench = app.add_subcommand("bench", "Measure this machine's speed");
  bench->require_subcommand(1);
  auto* train = bench->add_subcommand(
      "train",
      "Time the batch trainer (Adam) on seeded synthetic data: 3 inputs, 2 outputs, one hidden "
      "tanh layer; prints seconds per epoch and sample-steps per second");
  static BenchTrainArgs a;
  train->add_option("--hidden", a.hidden, "Neurons of the hidden layer")
      ->check(CLI::Range(1, 4096));
  train->add_option("--P", a.P, "Feedback order of every neuron")->check(CLI::Range(0, 64));
  train->add_option("--Q", a.Q, "Feed-forward order of every neuron")->check(CLI::Range(0, 64));
  train->add_option("--samples", a.samples, "Length of the synthetic sequence")
      ->check(CLI::Range(2, std::numeric_limits<int>::max()));
  train->add_option("--epochs", a.epochs, "Epochs (all of them run)")
      ->check(CLI::Range(1, 1000000));
  train->add_option("--threads", a.threads, "Worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
  train->add_option("--seed", a.seed, "Seed of the data and the initialization")->check(kSeed);
  train->add_option("--window", a.window, "Training window length in samples")
      ->check(CLI::Range(2, std::numeric_limits<int>::max()));
  train->add_option("--batch-windows", a.batch_windows, "Windows per Adam step (0: all)")
      ->check(CLI::Range(0, std::numeric_limits<int>::max()));
  train->add_flag("--json", a.json, "Print one JSON document");
  train->callback([&ctx] { bench_train(ctx, a); });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(70, register_bench);

}  // namespace anemone::cli
