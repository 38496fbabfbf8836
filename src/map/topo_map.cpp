#include "topoplan/map/topo_map.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace tp {
namespace {

bool finite(float v) { return std::isfinite(v); }

bool same_floats(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}

}  // namespace

TopoMap::TopoMap(int capacity, int feature_dim, float kernel_sigma)
    : capacity_(std::clamp(capacity, 1, kMaxCapacity)),
      feature_dim_(std::clamp(feature_dim, 0, kMaxFeatureDim)),
      sigma_((std::isfinite(kernel_sigma) && kernel_sigma > 0.f) ? kernel_sigma : 1.0f) {
  // every buffer is sized here once; nothing below allocates
  const std::size_t n = std::size_t(capacity_);
  poses_.assign(n, NodePose{});
  features_.assign(n * std::size_t(feature_dim_), 0.f);
  probs_.assign(n * n, 0.f);
  dist_.assign(n * n, 0.f);
  scratch_.assign(2 * n, 0.f);  // probs_to | probs_from of the link function
}

Status TopoMap::check_config(int capacity, int feature_dim, float kernel_sigma, ErrorDetail* detail) {
  if (capacity < 1 || capacity > kMaxCapacity)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "capacity %d outside [1, %d]", capacity, kMaxCapacity);
  if (feature_dim < 0 || feature_dim > kMaxFeatureDim)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "feature_dim %d outside [0, %d]", feature_dim,
                kMaxFeatureDim);
  if (!std::isfinite(kernel_sigma) || !(kernel_sigma > 0.f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "kernel sigma %g must be finite and > 0",
                double(kernel_sigma));
  return TP_OK;
}

Status TopoMap::set_kernel_sigma(float sigma, ErrorDetail* detail) {
  if (!std::isfinite(sigma)) return fail(detail, TP_ERR_NOT_FINITE, "kernel sigma is not finite");
  if (!(sigma > 0.f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "kernel sigma %g must be > 0", double(sigma));
  sigma_ = sigma;
  ++version_;
  return TP_OK;
}

Status TopoMap::check_pose(const NodePose& pose, ErrorDetail* detail) const {
  if (!finite(pose.x) || !finite(pose.y) || !finite(pose.heading))
    return fail(detail, TP_ERR_NOT_FINITE, "node pose (%g, %g, %g) is not finite", double(pose.x),
                double(pose.y), double(pose.heading));
  return TP_OK;
}

Status TopoMap::check_feature(const float* feature, const char* what, ErrorDetail* detail) const {
  if (feature_dim_ == 0) return TP_OK;
  if (feature == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "%s is NULL but the map stores %d-float features",
                what, feature_dim_);
  for (int k = 0; k < feature_dim_; ++k)
    if (!finite(feature[k]))
      return fail(detail, TP_ERR_NOT_FINITE, "%s[%d] is not finite", what, k);
  return TP_OK;
}

namespace {

// eq. 7 score of node i among `total` nodes: sum_j exp(-|L_i - L_j|^2 / (2 sigma^2)), j = i
// included. In double: far-apart nodes differ by terms far below float's epsilon next to the
// self term 1, and the choice must still see them. One function so that the reported scores and
// the choice agree.
template <typename At>
double kernel_score(const At& at, int i, int total, double sigma) {
  const NodePose& a = at(i);
  const double two_sigma2 = 2.0 * sigma * sigma;
  double score = 0.0;
  for (int j = 0; j < total; ++j) {
    const NodePose& b = at(j);
    const double dx = double(a.x) - double(b.x), dy = double(a.y) - double(b.y);
    score += std::exp(-(dx * dx + dy * dy) / two_sigma2);
  }
  return score;
}

}  // namespace

void TopoMap::redundancy_scores(const NodePose* extra, float* scores) const {
  const int n = size_;
  const int total = n + (extra != nullptr ? 1 : 0);
  auto at = [&](int i) -> const NodePose& { return i < n ? poses_[i] : *extra; };
  for (int i = 0; i < total; ++i) scores[i] = float(kernel_score(at, i, total, double(sigma_)));
}

int TopoMap::replacement_slot(const NodePose& pose) const {
  if (size_ < capacity_) return size_;
  // eq. 7 over the stored nodes and the new one (index capacity): the largest kernel sum (most
  // redundant) or, for the paper's literal rule, the smallest; ties: lowest index, so an exact
  // duplicate of a stored node replaces it rather than being dropped
  const int n = size_;
  auto at = [&](int i) -> const NodePose& { return i < n ? poses_[i] : pose; };
  int best = 0;
  double best_score = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double score = kernel_score(at, i, n + 1, double(sigma_));
    const bool better = rule_ == KernelRule::PaperArgmin ? score < best_score : score > best_score;
    if (i == 0 || better) {
      best = i;
      best_score = score;
    }
  }
  return best == n ? -1 : best;
}

Status TopoMap::prepare_insert(const NodePose& pose, const float* feature, int* target,
                              ErrorDetail* detail) const {
  TP_RETURN_IF_ERROR(check_pose(pose, detail));
  TP_RETURN_IF_ERROR(check_feature(feature, "feature", detail));
  *target = replacement_slot(pose);
  return TP_OK;
}

Status TopoMap::check_link_rows(int skip, ErrorDetail* detail) const {
  const float* to = scratch_.data();
  const float* from = to + capacity_;
  for (int j = 0; j < size_; ++j) {
    if (j == skip) continue;
    for (int side = 0; side < 2; ++side) {
      const float p = side == 0 ? to[j] : from[j];
      char where[40];
      if (side == 0) std::snprintf(where, sizeof where, "E[new][%d]", j);
      else std::snprintf(where, sizeof where, "E[%d][new]", j);
      if (!finite(p)) return fail(detail, TP_ERR_NOT_FINITE, "%s = %g is not finite", where, double(p));
      if (p < 0.f || p > 1.f)
        return fail(detail, TP_ERR_PROBABILITY_RANGE, "%s = %g outside [0, 1]", where, double(p));
    }
  }
  return TP_OK;
}

void TopoMap::commit_insert(const NodePose& pose, const float* feature, int s) {
  const float* to = scratch_.data();
  const float* from = to + capacity_;
  poses_[s] = pose;
  if (feature_dim_ > 0)
    std::memcpy(features_.data() + std::size_t(s) * feature_dim_, feature,
                sizeof(float) * std::size_t(feature_dim_));
  if (s == size_) ++size_;
  const std::size_t cap = std::size_t(capacity_);
  for (int j = 0; j < size_; ++j) {
    if (j == s) continue;
    probs_[std::size_t(s) * cap + j] = to[j];
    probs_[std::size_t(j) * cap + s] = from[j];
  }
  probs_[std::size_t(s) * cap + s] = 1.f;  // a place reaches itself
  update_distances(s);
  ++version_;
}

Status TopoMap::insert(const NodePose& pose, const float* feature, const LinkFunction& link,
                       int* slot, ErrorDetail* detail) {
  // validate everything (the link's output included) before any change
  int target = -1;
  TP_RETURN_IF_ERROR(prepare_insert(pose, feature, &target, detail));
  if (target < 0) {
    // the new node is the most redundant one: the map keeps its nodes
    if (slot != nullptr) *slot = -1;
    return TP_OK;
  }
  const int skip = target < size_ ? target : -1;
  float* to = scratch_.data();
  float* from = to + capacity_;
  std::fill(to, to + 2 * std::size_t(capacity_), 0.f);
  if (link) {
    // a link wrapper may write its own detail (e.g. into the same handle); keep it if so. A
    // success leaves the detail as it was (capi/topoplan.h: "unchanged by successful calls").
    ErrorDetail before;
    if (detail != nullptr) {
      before = *detail;
      detail->clear();
    }
    if (const Status s = link(pose, feature_dim_ > 0 ? feature : nullptr, *this, skip, to, from);
        s != TP_OK) {
      if (detail != nullptr && detail->text[0] == '\0')
        fail(detail, s, "link function failed: %s", tp_status_string(s));
      return s;
    }
    if (detail != nullptr) *detail = before;
    ErrorDetail rows;
    if (const Status s = check_link_rows(skip, &rows); s != TP_OK)
      return fail(detail, s, "the new node's edge probabilities: %s", rows.text);
  }
  commit_insert(pose, feature, target);
  if (slot != nullptr) *slot = target;
  return TP_OK;
}

Status TopoMap::insert(const NodePose& pose, const float* feature, const float* probs_to,
                       const float* probs_from, int* slot, ErrorDetail* detail) {
  // given rows are a link function that copies them (a FunctionRef: nothing allocates)
  auto rows = [&](const NodePose&, const float*, const TopoMap&, int skip, float* to, float* from) {
    for (int j = 0; j < size_; ++j) {
      const bool given = j != skip;
      to[j] = (given && probs_to != nullptr) ? probs_to[j] : 0.f;
      from[j] = (given && probs_from != nullptr) ? probs_from[j] : 0.f;
    }
    return TP_OK;
  };
  return insert(pose, feature, rows, slot, detail);
}

Status TopoMap::set_edge(int i, int j, float probability, bool symmetric, ErrorDetail* detail) {
  if (i < 0 || i >= size_ || j < 0 || j >= size_)
    return fail(detail, TP_ERR_OUT_OF_RANGE, "edge (%d, %d): the map has %d nodes", i, j, size_);
  if (!finite(probability))
    return fail(detail, TP_ERR_NOT_FINITE, "edge (%d, %d): probability is not finite", i, j);
  if (probability < 0.f || probability > 1.f)
    return fail(detail, TP_ERR_PROBABILITY_RANGE, "edge (%d, %d): probability %g outside [0, 1]", i,
                j, double(probability));
  probs_[std::size_t(i) * capacity_ + j] = probability;
  if (symmetric) probs_[std::size_t(j) * capacity_ + i] = probability;
  ++version_;
  return TP_OK;
}

Status TopoMap::assign(int n, const NodePose* poses, const float* features,
                       const float* probabilities, ErrorDetail* detail) {
  if (n < 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "node count %d is negative", n);
  if (n > capacity_)
    return fail(detail, TP_ERR_CAPACITY, "%d nodes do not fit a map of capacity %d", n, capacity_);
  if (n > 0 && (poses == nullptr || probabilities == nullptr))
    return fail(detail, TP_ERR_NULL_ARGUMENT, "poses and probabilities are required for %d nodes", n);
  if (n > 0 && feature_dim_ > 0 && features == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "features are required (the map stores %d floats per node)",
                feature_dim_);
  for (int i = 0; i < n; ++i) {
    ErrorDetail inner;
    if (const Status s = check_pose(poses[i], &inner); s != TP_OK)
      return fail(detail, s, "node %d: %s", i, inner.text);
  }
  if (feature_dim_ > 0)
    for (std::size_t k = 0; k < std::size_t(n) * feature_dim_; ++k)
      if (!finite(features[k]))
        return fail(detail, TP_ERR_NOT_FINITE, "features[%zu][%zu] is not finite", k / feature_dim_,
                    k % feature_dim_);
  for (std::size_t k = 0; k < std::size_t(n) * n; ++k) {
    const float p = probabilities[k];
    if (!finite(p))
      return fail(detail, TP_ERR_NOT_FINITE, "E[%zu][%zu] is not finite", k / n, k % n);
    if (p < 0.f || p > 1.f)
      return fail(detail, TP_ERR_PROBABILITY_RANGE, "E[%zu][%zu] = %g outside [0, 1]", k / n, k % n,
                  double(p));
  }

  // commit: rows and columns past n are zero, as after clear()
  std::fill(probs_.begin(), probs_.end(), 0.f);
  std::fill(dist_.begin(), dist_.end(), 0.f);
  std::fill(features_.begin(), features_.end(), 0.f);
  std::fill(poses_.begin(), poses_.end(), NodePose{});
  const std::size_t cap = std::size_t(capacity_);
  for (int i = 0; i < n; ++i) {
    poses_[i] = poses[i];
    std::memcpy(probs_.data() + i * cap, probabilities + std::size_t(i) * n, sizeof(float) * n);
  }
  if (feature_dim_ > 0 && n > 0)
    std::memcpy(features_.data(), features, sizeof(float) * std::size_t(n) * feature_dim_);
  size_ = n;
  for (int i = 0; i < n; ++i) update_distances(i);
  ++version_;
  return TP_OK;
}

void TopoMap::clear() {
  std::fill(probs_.begin(), probs_.end(), 0.f);
  std::fill(dist_.begin(), dist_.end(), 0.f);
  std::fill(features_.begin(), features_.end(), 0.f);
  std::fill(poses_.begin(), poses_.end(), NodePose{});
  size_ = 0;
  ++version_;
}

void TopoMap::update_distances(int slot) {
  // D is symmetric: refresh the slot's row and column
  const std::size_t cap = std::size_t(capacity_);
  const NodePose& a = poses_[slot];
  for (int j = 0; j < size_; ++j) {
    const float dx = a.x - poses_[j].x, dy = a.y - poses_[j].y;
    const float d = j == slot ? 0.f : std::sqrt(dx * dx + dy * dy);
    dist_[std::size_t(slot) * cap + j] = d;
    dist_[std::size_t(j) * cap + slot] = d;
  }
}

Status TopoMap::nearest_node(float x, float y, int* node, ErrorDetail* detail) const {
  if (node == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "nearest_node: node is NULL");
  if (!finite(x) || !finite(y))
    return fail(detail, TP_ERR_NOT_FINITE, "position (%g, %g) is not finite", double(x), double(y));
  if (size_ == 0) return fail(detail, TP_ERR_EMPTY_MAP, "nearest_node: the map has no nodes");
  int best = 0;
  float best_d2 = 0.f;
  for (int i = 0; i < size_; ++i) {
    const float dx = poses_[i].x - x, dy = poses_[i].y - y;
    const float d2 = dx * dx + dy * dy;
    if (i == 0 || d2 < best_d2) {
      best = i;
      best_d2 = d2;
    }
  }
  *node = best;
  return TP_OK;
}

Status TopoMap::find_target(const float* targets, int count, int* node, float* similarity,
                            ErrorDetail* detail) const {
  if (targets == nullptr || node == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "find_target: targets and node are required");
  if (count < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "find_target: count %d < 1", count);
  if (feature_dim_ == 0)
    return fail(detail, TP_ERR_UNSUPPORTED, "find_target: the map stores no features");
  const int k = feature_dim_;
  for (std::size_t q = 0; q < std::size_t(count) * k; ++q)
    if (!finite(targets[q]))
      return fail(detail, TP_ERR_NOT_FINITE, "target feature %zu, entry %zu is not finite", q / k,
                  q % k);
  if (size_ == 0) return fail(detail, TP_ERR_EMPTY_MAP, "find_target: the map has no nodes");

  // mean over targets of cos(v_i, t); norms in double so large features do not overflow
  int best = 0;
  double best_sim = 0.0;
  for (int i = 0; i < size_; ++i) {
    const float* v = feature(i);
    double vv = 0.0;
    for (int c = 0; c < k; ++c) vv += double(v[c]) * v[c];
    double sum = 0.0;
    for (int t = 0; t < count; ++t) {
      const float* u = targets + std::size_t(t) * k;
      double uu = 0.0, uv = 0.0;
      for (int c = 0; c < k; ++c) {
        uu += double(u[c]) * u[c];
        uv += double(u[c]) * v[c];
      }
      const double denom = std::sqrt(uu) * std::sqrt(vv);
      sum += denom > 0.0 ? uv / denom : 0.0;
    }
    const double mean = sum / count;
    if (i == 0 || mean > best_sim) {
      best = i;
      best_sim = mean;
    }
  }
  *node = best;
  if (similarity != nullptr) *similarity = float(best_sim);
  return TP_OK;
}

bool TopoMap::same_state(const TopoMap& o) const {
  if (capacity_ != o.capacity_ || feature_dim_ != o.feature_dim_ || size_ != o.size_ ||
      version_ != o.version_ || rule_ != o.rule_ ||
      std::memcmp(&sigma_, &o.sigma_, sizeof(float)) != 0)
    return false;
  for (int i = 0; i < capacity_; ++i)
    if (std::memcmp(&poses_[i], &o.poses_[i], sizeof(NodePose)) != 0) return false;
  return same_floats(features_, o.features_) && same_floats(probs_, o.probs_) &&
         same_floats(dist_, o.dist_);
}

}  // namespace tp
