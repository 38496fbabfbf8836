// Policy: recurrent AtariNet (local point-goal policy and explorative policy, paper section 4).
//
//   obs [C x S x S] -> conv 32 8x8/4 -> ReLU -> conv 64 4x4/2 -> ReLU -> conv 64 3x3/1 -> ReLU
//   -> flatten -> Linear(F) -> ReLU -> z
//   h' = GRU([z, goal], h)    goal: point-goal in the robot frame [distance, cos(angle),
//                             sin(angle)] (goal_dim = 3), none (goal_dim = 0, exploration), or
//                             an image goal's encoder features (3K + 1: the simulator's
//                             sim/image_goal_encoder.h; the runtime only sees a vector)
//   logits = actor(h') over {forward, left, right, stop};  value = critic(h')
#pragma once

#include <cmath>
#include <memory>

#include "topoplan.h"  // tp_action: the C API's values of Action
#include "topoplan/core/arena.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/conv_quant.h"
#include "topoplan/models/model_spec.h"
#include "topoplan/nn/kernels.h"

namespace tp {

// The one action enum: the order of the policy's logits, the navigator's and the simulator's
// actions, and the C API's tp_action, value for value.
enum class Action : int { Forward = 0, TurnLeft = 1, TurnRight = 2, Stop = 3 };
constexpr int kNumActions = 4;
static_assert(int(Action::Forward) == TP_ACTION_FORWARD, "Action and tp_action differ");
static_assert(int(Action::TurnLeft) == TP_ACTION_TURN_LEFT, "Action and tp_action differ");
static_assert(int(Action::TurnRight) == TP_ACTION_TURN_RIGHT, "Action and tp_action differ");
static_assert(int(Action::Stop) == TP_ACTION_STOP, "Action and tp_action differ");

struct PolicyConfig {
  static constexpr ModelKind kKind = ModelKind::Policy;
  static constexpr const char* kName = "policy";

  // the paper's model; the meaning and range of each field are in visit_hparams below
  int channels = 4;
  int image = 64;
  int fc = 512;
  int hidden = 512;
  int goal_dim = 3;

  // The hyper-parameters in file order: visit(HParamDef{key, lo, hi, meaning}, field) for each.
  template <typename Self, typename Visit>
  static void visit_hparams(Self& c, Visit&& visit) {
    visit(HParamDef{"channels", 1, 16, "observation channels (RGB-D: 4)"}, c.channels);
    visit(HParamDef{"image", 36, 512, "observation side in pixels (36: the smallest the convs take)"}, c.image);
    visit(HParamDef{"fc", 1, 65536, "width F of the layer after the convs"}, c.fc);
    visit(HParamDef{"hidden", 1, 65536, "GRU state size"}, c.hidden);
    visit(HParamDef{"goal_dim", 0, 4096, "goal input size (3: point goal; 0: exploration; 3K + 1: image goal features)"}, c.goal_dim);
  }

  static PolicyConfig paper();     // fc=512, GRU 512, 3-dim goal
  static PolicyConfig embedded();  // fc=256, GRU 256, 3-dim goal
  static bool named(const char* name, PolicyConfig* out);
  Status validate(ErrorDetail* detail) const;
  ModelSpec spec() const;
  static Status from_file(const WeightFile& file, PolicyConfig* out, ErrorDetail* detail);
  double flops() const;
  int conv_side() const;  // side of the last conv output (4 for 64 x 64)
};

struct PolicyWeights {
  const float* conv_w[3] = {nullptr, nullptr, nullptr};
  const float* conv_b[3] = {nullptr, nullptr, nullptr};
  MatView fc;
  const float* fc_b = nullptr;
  GruLayerWeights gru;
  MatView actor;  // [4 x hidden]
  const float* actor_b = nullptr;
  MatView critic;  // [1 x hidden]
  const float* critic_b = nullptr;
  // Binds views to the tensors of a validated file (float tensors).
  static Status bind(const PolicyConfig& config, const WeightFile& file, PolicyWeights* out,
                     ErrorDetail* detail);
  // Binds every view by tensor name (the spec's names): `matrix(name)` gives the tensor.
  static PolicyWeights from_tensors(const PolicyConfig& config, FunctionRef<MatView(const char* name)> matrix);
};

struct PolicyOutput {
  float logits[kNumActions];
  float value;
};

// The action of largest logit (the first on ties): how the navigator, the evaluation and the
// quantizer's agreement check turn an output into an action.
inline Action greedy_action(const PolicyOutput& o) {
  int best = 0;
  for (int a = 1; a < kNumActions; ++a)
    if (o.logits[a] > o.logits[best]) best = a;
  return Action(best);
}

// An action drawn from softmax(logits) by the inverse CDF at `uniform` in [0, 1) (in double,
// max-shifted): how PPO's rollouts, the sampled evaluation and a sampling controller draw one.
inline Action sampled_action(const PolicyOutput& o, double uniform) {
  float mx = o.logits[0];
  for (int a = 1; a < kNumActions; ++a) mx = o.logits[a] > mx ? o.logits[a] : mx;
  double p[kNumActions], sum = 0.0;
  for (int a = 0; a < kNumActions; ++a) sum += p[a] = std::exp(double(o.logits[a] - mx));
  const double u = uniform * sum;
  double acc = 0.0;
  for (int a = 0; a < kNumActions - 1; ++a) {
    acc += p[a];
    if (u < acc) return Action(a);
  }
  return Action(kNumActions - 1);
}

// The STOP gate of a point-goal controller: a rule of the runtime, not of the network. While the
// goal vector puts the goal farther than `stop_gate_m` metres (goal[0]), STOP is masked out: the
// action is the largest of the other three logits, or (sampling) a draw from the softmax of the
// other three. Inside the gate the network's choice stands. The trained networks stop a few
// centimetres early: on 1,000 validation episodes (env seeds from 2e9), 93 of the fine-tuned
// policy's 1,942 STOPs fell outside the 0.2 m success radius, at a median goal distance of
// 0.203 m, and none of the STOPs inside it read above 0.2 m (docs/ppo.md, "The STOP gate").
// kStopGateMetres was chosen on those worlds. It is the default of PolicyController and
// tp_policy_step; 0 (or no goal vector) turns the gate off.
constexpr float kStopGateMetres = 0.18f;
inline bool stop_vetoed(const float* goal, float stop_gate_m) {
  return goal != nullptr && stop_gate_m > 0.0f && goal[0] > stop_gate_m;
}
// The action a point-goal controller runs: greedy_action, or sampled_action at `uniform`
// (`sample`), with the STOP gate applied. The one rule of the navigator's PolicyController, the
// policy evaluation and tp_policy_step.
inline Action controller_action(const PolicyOutput& o, const float* goal, float stop_gate_m, bool sample,
                                double uniform) {
  if (!stop_vetoed(goal, stop_gate_m)) return sample ? sampled_action(o, uniform) : greedy_action(o);
  PolicyOutput rest = o;
  rest.logits[int(Action::Stop)] = -INFINITY;
  const Action b = sample ? sampled_action(rest, uniform) : greedy_action(rest);
  return b == Action::Stop ? greedy_action(rest) : b;  // (a uniform at the rounding edge of the CDF)
}

struct PolicyInt8;

class Policy {
 public:
  using Config = PolicyConfig;
  using Weights = PolicyWeights;
  static Status load(const WeightFile& file, std::unique_ptr<Policy>* out, ErrorDetail* detail);
  Policy(const PolicyConfig& config, const PolicyWeights& weights) : config_(config), weights_(weights) {}
  // The int8 model (conv_quant.h) on its tables: what load() makes of a quantized file.
  Policy(const PolicyConfig& config, std::shared_ptr<const PolicyInt8> tables);

  // A file with quant = kConvQuantScheme loads as the int8 model (conv_quant.h): step() runs the
  // integer forward (the GEMM backend is not used), weights() is empty.
  const PolicyConfig& config() const { return config_; }
  const PolicyWeights& weights() const { return weights_; }
  bool quantized() const { return int8_ != nullptr; }
  std::size_t workspace_bytes() const;

  // One step: reads obs (CHW) and goal (goal_dim floats, may be null iff goal_dim == 0),
  // updates hidden (hidden floats) in place, writes the output. Never allocates (with the oneDNN
  // backend, pass a GemmContext kept per thread: the GemmBackend overload makes a throwaway
  // context, hence new primitives, per call). Bad input leaves hidden unchanged. A calibration
  // tap (nullable; a float model only) is shown the conv stack's activations.
  Status step(const float* obs, const float* goal, float* hidden, Arena& arena,
              GemmBackend backend, PolicyOutput* out, ErrorDetail* detail) const;
  Status step(const float* obs, const float* goal, float* hidden, Arena& arena,
              GemmContext& gemm, PolicyOutput* out, ErrorDetail* detail, ConvTap* tap = nullptr) const;

 private:
  PolicyConfig config_;
  PolicyWeights weights_;
  std::shared_ptr<const PolicyInt8> int8_;
};

}  // namespace tp
