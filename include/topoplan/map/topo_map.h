// TopoMap: the uncertain topological map G = {V, E, L, D} of the paper, with a fixed capacity N.
//   L  node positions (x, y) and heading, metres / radians
//   V  node features (K floats each, optional: K may be 0)
//   E  edge probabilities, N x N, symmetric is not required (E[i][j] = P(j reachable from i))
//   D  Euclidean distances between positions, kept up to date
// All memory is allocated at construction; inserting, editing and querying never allocate.
// Every mutating call validates all its inputs first and leaves the map unchanged on error.
// Thread safety: const members may run concurrently; a mutating call needs exclusive access.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/function_ref.h"

namespace tp {

struct NodePose {
  float x = 0, y = 0, heading = 0;
};

class TopoMap {
 public:
  // capacity in [1, kMaxCapacity], feature_dim in [0, kMaxFeatureDim], kernel_sigma finite > 0.
  // The constructor clamps out-of-range values (it cannot fail); check_config() tells.
  static constexpr int kMaxCapacity = 4096;
  static constexpr int kMaxFeatureDim = 65536;
  TopoMap(int capacity, int feature_dim, float kernel_sigma = 1.0f);
  static Status check_config(int capacity, int feature_dim, float kernel_sigma, ErrorDetail* detail);

  int capacity() const { return capacity_; }
  int feature_dim() const { return feature_dim_; }
  int size() const { return size_; }
  float kernel_sigma() const { return sigma_; }
  Status set_kernel_sigma(float sigma, ErrorDetail* detail);
  // Which node eq. 7 replaces when full (see insert()).
  enum class KernelRule : int { MostRedundant = 0, PaperArgmin = 1 };
  KernelRule replacement_rule() const { return rule_; }
  void set_replacement_rule(KernelRule rule) { rule_ = rule; }

  // Computes E entries for a new node against every existing one: fills probs_to[j] = E[new][j]
  // and probs_from[j] = E[j][new] for j < size() (the new node's own slot is ignored).
  // An f_link wrapper typically; must return TP_OK or the insertion is abandoned.
  using LinkFunction = FunctionRef<Status(const NodePose& pose, const float* feature,
                                            const TopoMap& map, int skip_slot, float* probs_to,
                                            float* probs_from)>;

  // Adds a node. Below capacity it takes slot size(); when full it replaces the most redundant
  // node: the one whose summed Gaussian kernel to all nodes, S_i = sum_j exp(-|L_i - L_j|^2 /
  // (2 sigma^2)) (eq. 7, the new node included in the sums), is LARGEST, i.e. the node with the
  // most close neighbours. The paper prints r = argmin_i S_i, which with a similarity kernel picks
  // the most isolated node and so contradicts its stated aim (keep coverage, drop the redundant
  // node); set_replacement_rule(KernelRule::PaperArgmin) gives the literal reading. If the new
  // node itself is chosen, nothing changes and *slot = -1. Ties: lowest index (the new node
  // counts as the last one). E entries of the new node come from `link` (or are set to 0 if
  // link is empty). feature may be null when feature_dim() == 0.
  // The link function's outputs are validated (finite, in [0, 1]) before anything changes.
  // The new node's self-probability E[s][s] is set to 1. slot may be null.
  // Errors: TP_ERR_NOT_FINITE (pose, feature or link output), TP_ERR_NULL_ARGUMENT (feature null
  // with feature_dim() > 0), TP_ERR_PROBABILITY_RANGE (link output), or the link's own status.
  Status insert(const NodePose& pose, const float* feature, const LinkFunction& link, int* slot,
                ErrorDetail* detail);
  // The same with the rows given directly: probs_to[j] = E[new][j], probs_from[j] = E[j][new]
  // for the size() existing slots (nullable: zeros); the replaced slot's entries are ignored.
  Status insert(const NodePose& pose, const float* feature, const float* probs_to,
                const float* probs_from, int* slot, ErrorDetail* detail);
  // The slot insert() would use for a node at `pose` without changing anything: size() below
  // capacity, else the eq. 7 choice (-1 = the new node itself). Pose must be finite.
  int replacement_slot(const NodePose& pose) const;
  // Sets E[i][j] (and E[j][i] when symmetric). TP_ERR_OUT_OF_RANGE for i, j outside
  // [0, size()), TP_ERR_NOT_FINITE / TP_ERR_PROBABILITY_RANGE for p.
  Status set_edge(int i, int j, float probability, bool symmetric, ErrorDetail* detail);
  // Replaces the whole map at once (n nodes; features may be null iff feature_dim() == 0;
  // probabilities n x n row-major; poses n). n in [0, capacity()] else TP_ERR_CAPACITY.
  Status assign(int n, const NodePose* poses, const float* features, const float* probabilities,
                ErrorDetail* detail);
  void clear();

  // The eq. 7 redundancy scores: scores[i] = sum_j K(L_i, L_j) over the current nodes plus
  // `extra` (if not null; its own score goes to scores[size()]); j = i included (K = 1).
  // scores has size() (+1 with extra) entries. Positions only (x, y); heading is not a location.
  void redundancy_scores(const NodePose* extra, float* scores) const;

  // Nearest node to a position (Euclidean; ties: lowest index); TP_ERR_EMPTY_MAP if empty,
  // TP_ERR_NOT_FINITE for a NaN/inf position.
  Status nearest_node(float x, float y, int* node, ErrorDetail* detail) const;
  // Target node: argmax over nodes of the mean cosine similarity to `count` target feature
  // vectors (targets: count x feature_dim). Ties go to the lower index. A zero vector has
  // similarity 0 to everything. similarity (nullable) receives the winning mean.
  // Errors: TP_ERR_NULL_ARGUMENT, TP_ERR_INVALID_ARGUMENT (count < 1), TP_ERR_UNSUPPORTED
  // (feature_dim() == 0), TP_ERR_EMPTY_MAP, TP_ERR_NOT_FINITE.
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
  // Whole-state equality (sizes, poses, features, E, D, sigma; bitwise on floats), for tests.
  bool same_state(const TopoMap& other) const;

 private:
  void update_distances(int slot);
  Status check_pose(const NodePose& pose, ErrorDetail* detail) const;
  Status check_feature(const float* feature, const char* what, ErrorDetail* detail) const;
  Status prepare_insert(const NodePose& pose, const float* feature, int* target,
                        ErrorDetail* detail) const;
  Status check_link_rows(int skip, ErrorDetail* detail) const;
  void commit_insert(const NodePose& pose, const float* feature, int slot);
  int capacity_;
  int feature_dim_;
  float sigma_;
  KernelRule rule_ = KernelRule::MostRedundant;
  int size_ = 0;
  uint64_t version_ = 0;
  std::vector<NodePose> poses_;
  std::vector<float> features_;
  std::vector<float> probs_;
  std::vector<float> dist_;
  std::vector<float> scratch_;  // 2 * capacity: the link function's rows, sized once
};

}  // namespace tp
