#include "sim/image_goal_encoder.h"

#include <algorithm>
#include <cmath>
#include <new>

namespace tp::sim {

Status load_goal_encoder(const std::string& path, std::shared_ptr<const GoalEncoderFile>* out, ErrorDetail* detail) {
  auto f = std::make_shared<GoalEncoderFile>();
  f->path = path;
  ErrorDetail why;
  Status s = WeightFile::open(path.c_str(), &f->file, &why);
  if (s == TP_OK) s = LinkClassifier::load(f->file, &f->model, &why);
  if (s != TP_OK) return fail(detail, s, "goal encoder %s: %s", path.c_str(), why.text);
  if (f->model->config().channels != 4)
    return fail(detail, TP_ERR_UNSUPPORTED, "goal encoder %s reads %d channels, the simulator's views are RGB-D (4)",
                path.c_str(), f->model->config().channels);
  *out = std::move(f);
  return TP_OK;
}

int image_goal_feature_dim(const LinkConfig& encoder) { return 3 * encoder.K + 1; }

Status ImageGoalEncoder::init(std::shared_ptr<const GoalEncoderFile> encoder, int image, ErrorDetail* detail) {
  if (encoder == nullptr || encoder->model == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "image-goal encoder: no model");
  const LinkConfig& c = encoder->model->config();
  if (c.image != image)
    return fail(detail, TP_ERR_UNSUPPORTED, "goal encoder %s reads %d x %d views, the policy's are %d x %d",
                encoder->path.c_str(), c.image, c.image, image, image);
  const std::size_t bytes = encoder->model->workspace_bytes();
  memory_ = allocate_aligned(bytes);
  if (!memory_) return fail(detail, TP_ERR_OUT_OF_MEMORY, "image-goal encoder workspace of %zu bytes", bytes);
  arena_ = Arena(memory_.get(), bytes);
  gemm_.reset(new GemmContext(default_gemm_backend()));
  goal_.assign(std::size_t(c.K), 0.f);
  view_.assign(std::size_t(c.K), 0.f);
  encoder_ = std::move(encoder);
  image_ = image;
  return TP_OK;
}

ImageGoalEncoder::ImageGoalEncoder(const ImageGoalEncoder& other) {
  if (!other.encoder_) return;
  // init succeeded on `other` with these arguments: only the allocation can fail here, and it
  // throws as the copy of the Env's vectors would
  if (init(other.encoder_, other.image_, nullptr) != TP_OK) throw std::bad_alloc();
  goal_ = other.goal_;
  view_ = other.view_;
}

ImageGoalEncoder& ImageGoalEncoder::operator=(const ImageGoalEncoder& other) {
  if (this != &other) *this = ImageGoalEncoder(other);
  return *this;
}

Status ImageGoalEncoder::encode(const float* obs, std::vector<float>* z, ErrorDetail* detail) {
  if (!ready()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "image-goal encoder: not initialised");
  arena_.reset();
  const Status s = encoder_->model->encode(obs, arena_, *gemm_, z->data(), detail);
  if (s != TP_OK) std::fill(z->begin(), z->end(), 0.f);
  return s;
}

Status ImageGoalEncoder::set_goal(const float* goal_obs, ErrorDetail* detail) { return encode(goal_obs, &goal_, detail); }
Status ImageGoalEncoder::set_view(const float* view_obs, ErrorDetail* detail) { return encode(view_obs, &view_, detail); }

void ImageGoalEncoder::pack(float* goal) const {
  const std::size_t K = goal_.size();
  double dot = 0, gg = 0, vv = 0;
  for (std::size_t k = 0; k < K; ++k) {
    dot += double(goal_[k]) * view_[k];
    gg += double(goal_[k]) * goal_[k];
    vv += double(view_[k]) * view_[k];
  }
  std::copy(goal_.begin(), goal_.end(), goal);
  std::copy(view_.begin(), view_.end(), goal + K);
  for (std::size_t k = 0; k < K; ++k) goal[2 * K + k] = std::fabs(goal_[k] - view_[k]);
  goal[3 * K] = gg > 0 && vv > 0 ? float(dot / std::sqrt(gg * vv)) : 0.f;
}

}  // namespace tp::sim
