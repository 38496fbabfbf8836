// The image-goal task's goal input through a pretrained encoder (beyond the paper's end-to-end
// baseline; docs/ppo.md, "A pretrained encoder for the two views"). f_link's encoder
// (`train-link`, frozen: the policy's training never changes it) encodes the goal view once per
// episode and the robot's view at every step; the policy reads its own view (4 channels, RGB-D)
// and the goal vector
//   [z_goal (K), z_view (K), |z_goal - z_view| (K, element-wise), cos(z_goal, z_view)]   (3K + 1 floats)
// (the siamese comparison features: a GRU's input layer is linear, so it gets the element-wise
// distance computed; the features are ReLU outputs, so their cosine is high almost everywhere
// and only the distance tells a match)
// in place of the goal view's 4 extra channels. The one packing of the trainer's environments
// (Env::pack_goal), the policy evaluation and eval-nav's image-goal row.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/core/error.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/nn/gemm.h"

namespace tp::sim {

// A link classifier file whose encoder an image-goal policy reads through, kept mapped.
struct GoalEncoderFile {
  std::string path;
  WeightFile file;
  std::unique_ptr<LinkClassifier> model;
  uint32_t crc32() const { return file.crc32(); }  // the .tpw header's: which encoder a policy was trained on
};
// Errors: the file's and LinkClassifier::load's; TP_ERR_UNSUPPORTED for an encoder that does not
// read RGB-D (4 channels).
Status load_goal_encoder(const std::string& path, std::shared_ptr<const GoalEncoderFile>* out, ErrorDetail* detail);

// 3K + 1: the goal vector's size for an encoder of K features.
int image_goal_feature_dim(const LinkConfig& encoder);

class ImageGoalEncoder {
 public:
  ImageGoalEncoder() = default;
  // A copy has its own workspace and the same features (an Env is copied to restore a checkpoint).
  ImageGoalEncoder(const ImageGoalEncoder& other);
  ImageGoalEncoder& operator=(const ImageGoalEncoder& other);
  ImageGoalEncoder(ImageGoalEncoder&&) noexcept = default;
  ImageGoalEncoder& operator=(ImageGoalEncoder&&) noexcept = default;
  // `image`: the side of the views it will encode (the encoder's own, TP_ERR_UNSUPPORTED otherwise).
  Status init(std::shared_ptr<const GoalEncoderFile> encoder, int image, ErrorDetail* detail);
  bool ready() const { return encoder_ != nullptr; }
  // CHW RGB-D observations (tp::pack_rgbd_observation's layout). A failed encoding (a non-finite
  // output) leaves zeros and returns its error.
  Status set_goal(const float* goal_obs, ErrorDetail* detail = nullptr);
  Status set_view(const float* view_obs, ErrorDetail* detail = nullptr);
  // Writes image_goal_feature_dim(encoder config) floats.
  void pack(float* goal) const;

 private:
  Status encode(const float* obs, std::vector<float>* z, ErrorDetail* detail);
  std::shared_ptr<const GoalEncoderFile> encoder_;
  int image_ = 0;
  AlignedBuffer memory_;
  Arena arena_;
  std::unique_ptr<GemmContext> gemm_;
  std::vector<float> goal_, view_;
};

}  // namespace tp::sim
