#include "topoplan/nav/link_map.h"

#include <cstddef>

namespace tp {

Status link_edge_probability(const LinkClassifier& model, const NodePose& from, const float* feature_from,
                             const NodePose& to, const float* feature_to, Arena& arena, GemmContext& gemm,
                             float* probability, ErrorDetail* detail) {
  const float pi[3] = {from.x, from.y, from.heading}, pj[3] = {to.x, to.y, to.heading};
  float rel[kRelativePoseDim];
  relative_pose(pi, pj, rel);
  return model.link_probability(feature_from, feature_to, rel, arena, gemm, probability, detail);
}

Status link_rows(const LinkClassifier& model, const NodePose& pose, const float* feature, const TopoMap& map,
                 int skip, Arena& arena, GemmContext& gemm, float* to, float* from, ErrorDetail* detail) {
  for (int j = 0; j < map.size(); ++j) {
    if (j == skip) {
      to[j] = from[j] = 0.f;
      continue;
    }
    TP_RETURN_IF_ERROR(link_edge_probability(model, pose, feature, map.pose(j), map.feature(j), arena, gemm, &to[j], detail));
    TP_RETURN_IF_ERROR(link_edge_probability(model, map.pose(j), map.feature(j), pose, feature, arena, gemm, &from[j], detail));
  }
  return TP_OK;
}

Status link_map_from_observations(const LinkClassifier& model, int n, const NodePose* poses,
                                  const float* observations, Arena& arena, GemmContext& gemm, float* features,
                                  float* probabilities, ErrorDetail* detail) {
  if (n < 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "link map: %d nodes", n);
  if (n > 0 && (poses == nullptr || observations == nullptr || features == nullptr || probabilities == nullptr))
    return fail(detail, TP_ERR_NULL_ARGUMENT, "link map: poses, observations, features and E are required");
  const LinkConfig& c = model.config();
  const std::size_t K = std::size_t(c.K), obs = std::size_t(c.channels) * c.image * c.image, N = std::size_t(n);
  for (std::size_t i = 0; i < N; ++i)
    TP_RETURN_IF_ERROR(model.encode(observations + i * obs, arena, gemm, features + i * K, detail));
  for (std::size_t i = 0; i < N; ++i)
    for (std::size_t j = 0; j < N; ++j) {
      if (i == j) {
        probabilities[i * N + j] = 1.f;
        continue;
      }
      TP_RETURN_IF_ERROR(link_edge_probability(model, poses[i], features + i * K, poses[j], features + j * K, arena,
                                               gemm, &probabilities[i * N + j], detail));
    }
  return TP_OK;
}

}  // namespace tp
