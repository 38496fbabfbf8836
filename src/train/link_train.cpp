#include "train/link_train.h"

#include "train/conv_stack_tape.h"

namespace tp::train {

LinkParams::LinkParams(const LinkConfig& config) : ModelParams(config.spec()), config_(config) {}

LinkWeights LinkParams::views(const float* base) const {
  return LinkWeights::from_tensors(config_, [&](const char* name) { return view(name, base); });
}

Status LinkParams::load_tpw(const WeightFile& file, ErrorDetail* detail) {
  LinkConfig cfg;
  TP_RETURN_IF_ERROR(LinkConfig::from_file(file, &cfg, detail));
  if (cfg.channels != config_.channels || cfg.image != config_.image || cfg.K != config_.K ||
      cfg.link_hidden != config_.link_hidden) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "the file's link classifier (K %d, hidden %d, image %d) is not this one (K %d, hidden %d, image %d)",
                cfg.K, cfg.link_hidden, cfg.image, config_.K, config_.link_hidden, config_.image);
  }
  return load_tensors(file, detail);
}

LinkTapeParams bind_link_params(Tape& tape, const LinkParams& params, const float* values, float* grad) {
  // one leaf per tensor, found through the runtime's view of it (by address)
  const std::vector<ParamTensor>& tensors = params.tensors();
  std::vector<Var> vars;
  vars.reserve(tensors.size());
  for (const ParamTensor& t : tensors)
    vars.push_back(tape.param(const_cast<float*>(values) + t.offset, grad ? grad + t.offset : nullptr, t.rows(), t.cols()));
  auto var = [&](const float* view) {
    for (std::size_t k = 0; k < tensors.size(); ++k)
      if (values + tensors[k].offset == view) return vars[k];
    return Var{};
  };
  const LinkWeights w = params.views(values);
  LinkTapeParams p;
  for (int l = 0; l < 3; ++l) {
    p.conv_w[l] = var(w.conv_w[l]);
    p.conv_b[l] = var(w.conv_b[l]);
  }
  p.fc = var(w.fc.data);
  p.fc_b = var(w.fc_b);
  p.link0 = var(w.link0.data);
  p.link0_b = var(w.link0_b);
  p.link1 = var(w.link1.data);
  p.link1_b = var(w.link1_b);
  return p;
}

Var link_encode(Tape& tape, const LinkConfig& c, const LinkTapeParams& p, const float* obs, int count) {
  // the runtime's conv stack (models/conv_stack.h) on the tape, shared with the policy
  const ConvStackTapeParams stack{{p.conv_w[0], p.conv_w[1], p.conv_w[2]}, {p.conv_b[0], p.conv_b[1], p.conv_b[2]}, p.fc,
                                  p.fc_b};
  return conv_stack_tape(tape, stack, c.channels, c.image, c.K, obs, count, c.channels * c.image * c.image);
}

Var link_logits(Tape& tape, const LinkTapeParams& p, Var features, const int* i, const int* j, const float* poses,
                int count) {
  // f_link([v_i, v_j, pose_ij]) before the sigmoid: W2 ReLU(W1 z + b1) + b2
  Var z = tape.concat_cols(tape.concat_cols(tape.gather_rows(features, i, count), tape.gather_rows(features, j, count)),
                           tape.constant(poses, count, kRelativePoseDim));
  return tape.linear(tape.relu(tape.linear(z, p.link0, p.link0_b)), p.link1, p.link1_b);
}

}  // namespace tp::train
