// The planner's graphs from exploration data with learned links (issue 11, item 3): per world of
// a gen-data split, the stored node views go through the runtime's one map path
// (tp::link_map_from_observations: encoder features as V, f_link as E), and positions, headings
// and E* come from the world (data::exploration_graph). The diagonal of E is written as 0, as in
// every graph file. `topoplan link-graphs` writes these sets; train-planner and eval-planner read
// them (planner_graph_set.h). The demo builds its maps through the same runtime function
// (sim/learned_map.h), on views it renders.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "data/exploration_set.h"
#include "data/graph.h"
#include "topoplan/core/arena.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/nn/gemm.h"

namespace tp::train {

// One world's graph: metadata {source: "exploration", world, seed, floorplan?, edges: "f_link"}.
// `features` false: no V (K = 0). Errors: TP_ERR_SIZE_MISMATCH (views not the model's size),
// the model's.
Status learned_graph(const LinkClassifier& model, const data::ExplorationHeader& header,
                     const data::ExplorationWorld& world, bool features, Arena& arena, GemmContext& gemm,
                     data::Graph* out, ErrorDetail* detail);

struct LearnedGraphReport {
  int64_t graphs = 0;
  double mean_nodes = 0, mean_true_edges = 0, mean_edges_above_half = 0;  // per graph, i < j counted once
  double seconds = 0;
  nlohmann::json to_json() const;
};

// Streams split file `exploration_path` into the binary graph set `graph_path` (world order,
// whatever the thread count; the file appears only when complete). limit >= 0: the first
// `limit` worlds. on_progress(done, total) before the first and after every batch of worlds.
Status write_learned_graph_set(const LinkClassifier& model, const std::string& exploration_path,
                               const std::string& graph_path, bool features, int threads, int64_t limit,
                               const std::function<void(int64_t, int64_t)>& on_progress,
                               LearnedGraphReport* report, ErrorDetail* detail);

}  // namespace tp::train
