// E from f_link: the one place where the runtime turns nodes (pose + encoder features) into edge
// probabilities. The C API's tp_map_insert_linked(), the simulator's maps with learned links
// (the demo) and the graph sets written from exploration data (`topoplan link-graphs`) all go
// through link_edge_probability(), so a map built on a robot, a map in the demo and a training
// graph hold the same E for the same nodes.
//
//   E[i][j] = f_link(v_i, v_j, relative_pose(pose_i, pose_j))   (directional: j seen from i)
//   E[i][i] = 1 (TopoMap's convention; graph files and planners read the diagonal as 0)
//
// No allocation: scratch comes from the caller's arena (LinkClassifier::workspace_bytes()).
#pragma once

#include "topoplan/core/arena.h"
#include "topoplan/core/error.h"
#include "topoplan/map/topo_map.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/nn/gemm.h"

namespace tp {

// P(edge from -> to) for two nodes with features of model.config().K floats.
Status link_edge_probability(const LinkClassifier& model, const NodePose& from, const float* feature_from,
                             const NodePose& to, const float* feature_to, Arena& arena, GemmContext& gemm,
                             float* probability, ErrorDetail* detail);

// TopoMap::LinkFunction's rows for a new node (pose, feature) against every node of `map` (whose
// features are the model's): to[j] = E[new][j], from[j] = E[j][new]; slot `skip` gets 0.
Status link_rows(const LinkClassifier& model, const NodePose& pose, const float* feature, const TopoMap& map,
                 int skip, Arena& arena, GemmContext& gemm, float* to, float* from, ErrorDetail* detail);

// A whole map at once: encodes n observations (model.config().channels x image x image floats
// each, CHW, tp::pack_rgbd_observation's layout) into features (n x K) and fills E (n x n,
// row-major, E_ii = 1) between them.
Status link_map_from_observations(const LinkClassifier& model, int n, const NodePose* poses,
                                  const float* observations, Arena& arena, GemmContext& gemm, float* features,
                                  float* probabilities, ErrorDetail* detail);

}  // namespace tp
