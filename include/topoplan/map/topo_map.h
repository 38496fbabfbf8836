// TopoMap: the uncertain topological map G = {V, E, L, D} of the paper, with a fixed capacity N.
//   L  node positions (x, y) and heading, metres / radians
//   V  node features (K floats each, optional: K may be 0)
//   E  edge probabilities, N x N, symmetric is not required (E[i][j] = P(j reachable from i))
//   D  Euclidean distances between positions, kept up to date
// All memory is allocated at construction; inserting, editing and querying never allocate.
// Every mutating call validates all its inputs first and leaves the map unchanged on error.
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "topoplan/core/error.h"

namespace tp {

struct NodePose {
  float x = 0, y = 0, heading = 0;
};

class TopoMap {
 public:
  TopoMap(int capacity, int feature_dim, float kernel_sigma = 1.0f);

  int capacity() const { return capacity_; }
  int feature_dim() const { return feature_dim_; }
  int size() const { return size_; }
  float kernel_sigma() const { return sigma_; }
  Status set_kernel_sigma(float sigma, ErrorDetail* detail);

  // Computes E entries for a new node against every existing one: fills probs_to[j] = E[new][j]
  // and probs_from[j] = E[j][new] for j < size() (the new node's own slot is ignored).
  // An f_link wrapper typically; must return TP_OK or the insertion is abandoned.
  using LinkFunction = std::function<Status(const NodePose& pose, const float* feature,
                                            const TopoMap& map, int skip_slot, float* probs_to,
                                            float* probs_from)>;

  // Adds a node. Below capacity it takes slot size(); when full it replaces the most redundant
  // node r = argmin_i sum_j exp(-|L_i - L_j|^2 / (2 sigma^2)) (eq. 7, the new node included in
  // the sums) unless the new node itself is the most redundant, in which case nothing changes and
  // *slot = -1. E entries of the new node come from `link` (or are set to 0 if link is empty).
  // feature may be null when feature_dim() == 0.
  Status insert(const NodePose& pose, const float* feature, const LinkFunction& link, int* slot,
                ErrorDetail* detail);
  // Sets E[i][j] (and E[j][i] when symmetric).
  Status set_edge(int i, int j, float probability, bool symmetric, ErrorDetail* detail);
  // Replaces the whole map at once (n nodes; features may be null iff feature_dim() == 0).
  Status assign(int n, const NodePose* poses, const float* features, const float* probabilities,
                ErrorDetail* detail);
  void clear();

  // Index of the eq. 7 redundancy scores (for tests): sum_j K(L_i, L_j) over the current nodes
  // plus `extra` (if not null).
  void redundancy_scores(const NodePose* extra, float* scores) const;

  // Nearest node to a position (Euclidean); TP_ERR_EMPTY_MAP if empty.
  Status nearest_node(float x, float y, int* node, ErrorDetail* detail) const;
  // Target node: argmax over nodes of the mean cosine similarity to `count` target feature
  // vectors (targets: count x feature_dim). Ties go to the lower index.
  Status find_target(const float* targets, int count, int* node, float* similarity,
                     ErrorDetail* detail) const;

  const NodePose& pose(int i) const { return poses_[i]; }
  const float* feature(int i) const { return features_.data() + std::size_t(i) * feature_dim_; }
  float probability(int i, int j) const { return probs_[std::size_t(i) * capacity_ + j]; }
  float distance(int i, int j) const { return dist_[std::size_t(i) * capacity_ + j]; }
  // Row-major capacity x capacity storage (rows/cols >= size() are zero).
  const float* probabilities() const { return probs_.data(); }
  const float* distances() const { return dist_.data(); }
  const float* features() const { return features_.data(); }
  // Incremented by every successful change; lets callers cache plans per map version.
  uint64_t version() const { return version_; }

 private:
  void update_distances(int slot);
  int capacity_;
  int feature_dim_;
  float sigma_;
  int size_ = 0;
  uint64_t version_ = 0;
  std::vector<NodePose> poses_;
  std::vector<float> features_;
  std::vector<float> probs_;
  std::vector<float> dist_;
  std::vector<float> scratch_;  // 2 * capacity + capacity (link rows + scores), sized once
};

}  // namespace tp
