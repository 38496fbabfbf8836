// The link classifier (include/topoplan/models/link_classifier.h: the observation encoder and
// the f_link head) on the autodiff tape, over the trainer's flat parameter buffer: the spec's
// tensors (LinkConfig::spec()) under the runtime's names and layouts, so LinkParams::views()
// gives tp::LinkWeights over the very memory the optimizer updates.
//
// A batch is a set of observations and pairs of them: link_encode() runs the encoder over every
// observation once ([count x K] features), link_logits() the head over pairs of feature rows.
#pragma once

#include <vector>

#include "topoplan/models/link_classifier.h"
#include "train/model_params.h"

namespace tp::train {

class LinkParams : public ModelParams {
 public:
  explicit LinkParams(const LinkConfig& config);
  const LinkConfig& config() const { return config_; }
  // Runtime views over values() (or another buffer of the same layout).
  LinkWeights views(const float* base = nullptr) const;
  // A valid link-classifier file with exactly this model's hyper-parameters and tensors.
  Status load_tpw(const WeightFile& file, ErrorDetail* detail);

 private:
  LinkConfig config_;
};

// The parameters as tape leaves (one binding per tape pass; grad may be null).
struct LinkTapeParams {
  Var conv_w[3], conv_b[3], fc, fc_b, link0, link0_b, link1, link1_b;
};
LinkTapeParams bind_link_params(Tape& tape, const LinkParams& params, const float* values, float* grad);

// Encoder features of `count` observations stored back to back (each channels x image x image
// floats, CHW, as LinkClassifier::encode reads them): [count x K].
Var link_encode(Tape& tape, const LinkConfig& config, const LinkTapeParams& p, const float* observations, int count);
// f_link logits of `count` pairs: row r from feature rows i[r], j[r] and pose_ij row r of `poses`
// ([count x 4], relative_pose()): [count x 1]; sigmoid gives LinkClassifier's probability.
Var link_logits(Tape& tape, const LinkTapeParams& p, Var features, const int* i, const int* j, const float* poses,
                int count);

}  // namespace tp::train
