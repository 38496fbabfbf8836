// LinkClassifier: the observation encoder and the f_link head (paper section 3.3).
//
//   encoder: RGB-D obs [C x S x S] (C = 4, S = 64) -> conv 32 8x8/4 -> ReLU -> conv 64 4x4/2 ->
//            ReLU -> conv 64 3x3/1 -> ReLU -> flatten -> Linear(K) -> ReLU   = node feature v (K)
//   f_link:  [v_i, v_j, pose_ij] -> Linear(L) -> ReLU -> Linear(1) -> sigmoid = P(line of sight)
//   pose_ij: position of node j in node i's frame and the heading difference:
//            [dx, dy, cos(dθ), sin(dθ)] (metres, radians)
// The same features find the target node (cosine similarity to a target image's features).
#pragma once

#include <memory>

#include "topoplan/core/arena.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/conv_quant.h"
#include "topoplan/models/model_spec.h"
#include "topoplan/nn/kernels.h"

namespace tp {

constexpr int kRelativePoseDim = 4;

struct LinkConfig {
  static constexpr ModelKind kKind = ModelKind::LinkClassifier;
  static constexpr const char* kName = "link classifier";

  // the paper's model; the meaning and range of each field are in visit_hparams below
  int channels = 4;
  int image = 64;
  int K = 512;
  int link_hidden = 256;

  // The hyper-parameters in file order: visit(HParamDef{key, lo, hi, meaning}, field) for each.
  template <typename Self, typename Visit>
  static void visit_hparams(Self& c, Visit&& visit) {
    visit(HParamDef{"channels", 1, 16, "observation channels (RGB-D: 4)"}, c.channels);
    visit(HParamDef{"image", 36, 512, "observation side in pixels (36: the smallest the convs take)"}, c.image);
    visit(HParamDef{"K", 1, 65536, "node feature size"}, c.K);
    visit(HParamDef{"link_hidden", 1, 65536, "hidden width L of f_link"}, c.link_hidden);
  }

  static LinkConfig paper();     // K=512, link_hidden=256
  static LinkConfig embedded();  // K=64, link_hidden=64
  static bool named(const char* name, LinkConfig* out);
  Status validate(ErrorDetail* detail) const;
  ModelSpec spec() const;
  static Status from_file(const WeightFile& file, LinkConfig* out, ErrorDetail* detail);
  double encoder_flops() const;
  double link_flops() const;
  // Side of the last conv output (4 for 64 x 64 inputs); the fc layer takes 64 * side^2 inputs.
  int conv_side() const;
};

struct LinkWeights {
  const float* conv_w[3] = {nullptr, nullptr, nullptr};
  const float* conv_b[3] = {nullptr, nullptr, nullptr};
  MatView fc;  // [K x 1024 (flattened conv output)]
  const float* fc_b = nullptr;
  MatView link0;  // [L x 2K + 4]
  const float* link0_b = nullptr;
  MatView link1;  // [1 x L]
  const float* link1_b = nullptr;
  // Binds views to the tensors of a validated file (float tensors).
  static Status bind(const LinkConfig& config, const WeightFile& file, LinkWeights* out,
                     ErrorDetail* detail);
  // Binds every view by tensor name (the spec's names): `matrix(name)` gives the tensor.
  static LinkWeights from_tensors(const LinkConfig& config, FunctionRef<MatView(const char* name)> matrix);
};

// Relative pose of node j seen from node i (positions in metres, headings in radians).
void relative_pose(const float pose_i[3], const float pose_j[3], float out[kRelativePoseDim]);

struct LinkInt8;

class LinkClassifier {
 public:
  using Config = LinkConfig;
  using Weights = LinkWeights;
  static Status load(const WeightFile& file, std::unique_ptr<LinkClassifier>* out, ErrorDetail* detail);
  LinkClassifier(const LinkConfig& config, const LinkWeights& weights) : config_(config), weights_(weights) {}
  // The int8 model (conv_quant.h) on its tables: what load() makes of a quantized file.
  LinkClassifier(const LinkConfig& config, std::shared_ptr<const LinkInt8> tables);

  // A file with quant = kConvQuantScheme loads as the int8 model (conv_quant.h): the same calls
  // run the integer forward (the GEMM backend is not used), weights() is empty.
  const LinkConfig& config() const { return config_; }
  const LinkWeights& weights() const { return weights_; }
  bool quantized() const { return int8_ != nullptr; }
  std::size_t workspace_bytes() const;

  // obs: channels x image x image floats (CHW; RGB in [0, 1], depth in metres).
  // Writes K features. Never allocates (with the oneDNN backend, pass a GemmContext kept per
  // thread: the GemmBackend overload makes a throwaway context, hence new primitives, per call).
  // Scratch comes from `arena` (workspace_bytes()) and is released before return.
  Status encode(const float* obs, Arena& arena, GemmBackend backend, float* features,
                ErrorDetail* detail) const;
  // A calibration tap (nullable; a float model only) is shown the conv stack's activations.
  Status encode(const float* obs, Arena& arena, GemmContext& gemm, float* features,
                ErrorDetail* detail, ConvTap* tap = nullptr) const;
  // Probability that two places see each other; `logit` (nullable) gets the pre-sigmoid value;
  // a tap (nullable; a float model only) is shown the hidden layer.
  Status link_probability(const float* feature_i, const float* feature_j,
                          const float pose_ij[kRelativePoseDim], Arena& arena, GemmBackend backend,
                          float* probability, ErrorDetail* detail) const;
  Status link_probability(const float* feature_i, const float* feature_j,
                          const float pose_ij[kRelativePoseDim], Arena& arena, GemmContext& gemm,
                          float* probability, ErrorDetail* detail, float* logit = nullptr,
                          ConvTap* tap = nullptr) const;

 private:
  LinkConfig config_;
  LinkWeights weights_;
  std::shared_ptr<const LinkInt8> int8_;
};

}  // namespace tp
