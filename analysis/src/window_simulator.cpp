// The input-disturbance predictor's re-simulation of a model or an ensemble (pipeline.hpp).

#include <utility>

#include "anemone/analysis/linear_init.hpp"
#include "anemone/analysis/pipeline.hpp"
#include "anemone/schema/error.hpp"

namespace anemone::analysis {
namespace {

// One member: its network, normalization, normalized test inputs and, per segment, the free run's
// state at the last sample asked for (windows come in order, so each segment is run once).
struct Member {
  struct Cursor {
    Index position = -1;  // -1: not started
    NetworkState state;
  };
  DynamicNetwork network;
  Normalization normalization;
  std::vector<Matrix> inputs;  // normalized, per segment
  std::vector<Index> start;    // per segment: where the free run's own state begins (observer)
  std::vector<Cursor> cursors;
  Workspace workspace;
};

class ModelWindowSimulator final : public WindowSimulator {
 public:
  ModelWindowSimulator(const std::vector<ModelFile>& models, const SequenceSet& data,
                       std::optional<double> warmup_s)
      : data_(data) {
    if (models.empty()) throw Error("the input-disturbance predictor needs a model");
    for (const ModelFile& model : models) {
      Member m{model.network(), model.normalization, {}, {}, {}, {}};
      const bool observe = model.options.initial_state == InitialState::Observer &&
                           linear_stack(m.network.spec()) >= 0;
      const auto warmup = static_cast<Index>(
          std::llround(warmup_s.value_or(default_warmup_s(data.rate_hz)) * data.rate_hz));
      for (std::size_t s = 0; s < data.segments(); ++s) {
        m.inputs.push_back(model.normalization.normalize_inputs(data.inputs[s]));
        m.start.push_back(observe ? std::min(std::max<Index>(0, warmup), data.inputs[s].rows())
                                  : 0);
      }
      m.cursors.resize(data.segments());
      members_.push_back(std::move(m));
    }
  }

  Matrix simulate(std::size_t segment, std::int64_t begin, std::int64_t end,
                  const Eigen::RowVectorXd& offset) override {
    Matrix sum;
    for (Member& m : members_) {
      NetworkState state = state_at(m, segment, begin);
      const Normalization& n = m.normalization;
      const Eigen::RowVectorXd shift = offset.cwiseQuotient(n.input_std.transpose());
      const Matrix u = m.inputs[segment].middleRows(begin, end - begin).rowwise() + shift;
      const Matrix y = n.denormalize_outputs(m.network.simulate(u, m.workspace, &state));
      if (sum.size() == 0) {
        sum = y;
      } else {
        sum += y;
      }
    }
    // The mean as ensemble_mean() forms it: summed in order, then divided by the count.
    if (members_.size() > 1) sum /= static_cast<double>(members_.size());
    return sum;
  }

  std::int64_t earliest(std::size_t segment) const override {
    Index e = 0;
    for (const Member& m : members_) e = std::max(e, m.start[segment]);
    return e;
  }
  Eigen::RowVectorXd input_scale() const override {
    return members_.front().normalization.input_std.transpose();
  }
  Eigen::RowVectorXd output_scale() const override {
    return members_.front().normalization.output_std.transpose();
  }

 private:
  // The free run's state at sample k of segment s (simulate_model's run: the observer's state at
  // the end of its warm-up, or the zero state, carried forward).
  NetworkState state_at(Member& m, std::size_t s, Index k) {
    Member::Cursor& c = m.cursors[s];
    if (c.position < 0 || c.position > k) {
      const Index w = m.start[s];
      c.state =
          w > 0 ? observe_state(m.network, m.inputs[s],
                                m.normalization.normalize_outputs(data_.outputs[s]), w, m.workspace)
                : m.network.zero_state();
      c.position = w;
    }
    if (k > c.position) {
      m.network.simulate(m.inputs[s].middleRows(c.position, k - c.position), m.workspace, &c.state);
      c.position = k;
    }
    return c.state;
  }

  const SequenceSet& data_;
  std::vector<Member> members_;
};

}  // namespace

std::unique_ptr<WindowSimulator> make_window_simulator(const std::vector<ModelFile>& models,
                                                       const SequenceSet& data,
                                                       std::optional<double> warmup_s) {
  return std::make_unique<ModelWindowSimulator>(models, data, warmup_s);
}

}  // namespace anemone::analysis
