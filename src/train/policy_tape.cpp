#include "train/policy_tape.h"

#include <vector>

#include "train/conv_stack_tape.h"

namespace tp::train {

PolicyParams::PolicyParams(const PolicyConfig& config) : ModelParams(config.spec()), config_(config) {}

PolicyWeights PolicyParams::views(const float* base) const {
  return PolicyWeights::from_tensors(config_, [&](const char* name) { return view(name, base); });
}

Status PolicyParams::load_tpw(const WeightFile& file, ErrorDetail* detail) {
  PolicyConfig cfg;
  TP_RETURN_IF_ERROR(PolicyConfig::from_file(file, &cfg, detail));
  if (cfg.channels != config_.channels || cfg.image != config_.image || cfg.fc != config_.fc ||
      cfg.hidden != config_.hidden || cfg.goal_dim != config_.goal_dim) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "the file's policy (channels %d, image %d, fc %d, hidden %d, goal %d) is not this one (channels %d, "
                "image %d, fc %d, hidden %d, goal %d)",
                cfg.channels, cfg.image, cfg.fc, cfg.hidden, cfg.goal_dim, config_.channels, config_.image, config_.fc,
                config_.hidden, config_.goal_dim);
  }
  return load_tensors(file, detail);
}

PolicyTapeParams bind_policy_params(Tape& tape, const PolicyParams& params, const float* values, float* grad) {
  // one leaf per tensor, found through the runtime's view of it (by address)
  const std::vector<ParamTensor>& tensors = params.tensors();
  std::vector<Var> vars;
  vars.reserve(tensors.size());
  for (const ParamTensor& t : tensors)
    vars.push_back(
        tape.param(const_cast<float*>(values) + t.offset, grad ? grad + t.offset : nullptr, t.rows(), t.cols()));
  auto var = [&](const float* view) {
    for (std::size_t k = 0; k < tensors.size(); ++k)
      if (values + tensors[k].offset == view) return vars[k];
    return Var{};
  };
  const PolicyWeights w = params.views(values);
  PolicyTapeParams p;
  for (int l = 0; l < 3; ++l) {
    p.conv_w[l] = var(w.conv_w[l]);
    p.conv_b[l] = var(w.conv_b[l]);
  }
  p.fc = var(w.fc.data);
  p.fc_b = var(w.fc_b);
  p.w_ih = var(w.gru.weight_ih.data);
  p.w_hh = var(w.gru.weight_hh.data);
  p.b_ih = var(w.gru.bias_ih);
  p.b_hh = var(w.gru.bias_hh);
  p.actor = var(w.actor.data);
  p.actor_b = var(w.actor_b);
  p.critic = var(w.critic.data);
  p.critic_b = var(w.critic_b);
  return p;
}

PolicySequence policy_sequence(Tape& tape, const PolicyConfig& c, const PolicyTapeParams& p,
                               const PolicySequenceInput& in) {
  const int T = in.steps, G = c.hidden;
  // z = ReLU(fc(conv stack(obs))) over all steps at once
  const ConvStackTapeParams stack{{p.conv_w[0], p.conv_w[1], p.conv_w[2]}, {p.conv_b[0], p.conv_b[1], p.conv_b[2]}, p.fc,
                                  p.fc_b};
  Var x = conv_stack_tape(tape, stack, c.channels, c.image, c.fc, in.obs, T, int(in.obs_stride), in.obs_im2col);
  if (c.goal_dim > 0) x = tape.concat_cols(x, tape.constant(in.goals, T, c.goal_dim, in.goal_stride));
  // the GRU over the episode segments of the chunk: stored state first, zero after a start
  std::vector<Var> segments;
  int t0 = 0;
  for (int t = 1; t <= T; ++t) {
    if (t < T && !in.starts[std::size_t(t) * in.starts_stride]) continue;
    const Var h0 = t0 == 0 ? tape.constant(in.h0, 1, G) : tape.zeros(1, G);
    segments.push_back(tape.gru(tape.slice_rows(x, t0, t), h0, t - t0, p.w_ih, p.w_hh, p.b_ih, p.b_hh));
    t0 = t;
  }
  const Var h = segments.size() == 1 ? segments[0] : tape.stack_rows(segments.data(), int(segments.size()));
  return {tape.linear(h, p.actor, p.actor_b), tape.linear(h, p.critic, p.critic_b)};
}

}  // namespace tp::train
