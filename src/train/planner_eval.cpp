#include "train/planner_eval.h"

#include <algorithm>
#include <memory>

#include "topoplan/core/worker_pool.h"
#include "topoplan/map/edge_calibration.h"

namespace tp::train {

GraphView plan_graph_view(const PlanGraph& g, bool certain_map) {
  GraphView v;
  v.n = v.stride = g.graph.n;
  v.probabilities = certain_map ? g.truth.adj.data() : g.graph.edge_probabilities.data();
  v.distances = g.dist.data();
  v.ground_truth = g.truth.adj.data();
  v.features = g.graph.has_features() ? g.graph.features.data() : nullptr;
  v.feature_dim = g.graph.feature_dim;
  return v;
}

void make_maps_certain(std::vector<PlanGraph>* graphs) {
  for (PlanGraph& g : *graphs) g.graph.edge_probabilities = g.truth.adj;
}

void calibrate_map_edges(std::vector<PlanGraph>* graphs, const float* weights) {
  for (PlanGraph& g : *graphs) {
    std::vector<float> calibrated(g.graph.edge_probabilities.size());
    calibrate_edges(g.graph.n, g.graph.edge_probabilities.data(), g.dist.data(), weights, calibrated.data());
    g.graph.edge_probabilities = std::move(calibrated);
  }
}

double next_hop_agreement(const std::vector<GraphPlans>& a, const std::vector<GraphPlans>& b, int64_t* pairs) {
  int64_t total = 0, same = 0;
  for (std::size_t k = 0; k < std::min(a.size(), b.size()); ++k) {
    const int n = std::min(a[k].n, b[k].n);
    for (int t = 0; t < n; ++t) {
      for (int i = 0; i < n; ++i) {
        if (i == t) continue;
        ++total;
        same += a[k].pred[std::size_t(t) * n + i] == b[k].pred[std::size_t(t) * n + i] ? 1 : 0;
      }
    }
  }
  if (pairs != nullptr) *pairs = total;
  return total > 0 ? double(same) / double(total) : 1.0;
}

bool reads_ground_truth_only(const PlannerConfig& c) { return c.input_adjacency && !c.input_probabilities; }

Status evaluate_planner_on(const PlannerGnn* model, const std::vector<PlanGraph>& graphs, PlanOptions options,
                           int threads, std::vector<GraphScores>* scores, std::vector<GraphPlans>* plans,
                           ErrorDetail* detail, GemmPrecision gru_precision) {
  if (scores == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null scores");
  const bool neural = options.planner == PlannerKind::Neural;
  if (neural && model == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "the neural planner needs a model");
  if (neural && reads_ground_truth_only(model->config())) options.use_ground_truth = true;
  options.sample = false;
  TP_RETURN_IF_ERROR(options.validate(detail));
  int capacity = 1;
  for (const PlanGraph& g : graphs) capacity = std::max(capacity, g.graph.n);
  // the metrics' rollouts are capped at 2N hops, N = the planner's capacity
  const int metric_capacity = neural ? model->config().N : 32;
  threads = std::max(1, std::min(threads, int(graphs.size())));
  scores->assign(graphs.size(), GraphScores{});
  if (plans != nullptr) plans->assign(graphs.size(), GraphPlans{});
  std::vector<Status> status(std::size_t(threads), TP_OK);
  std::vector<ErrorDetail> errors(static_cast<std::size_t>(threads));
  auto work = [&](int w) {
    ErrorDetail& e = errors[std::size_t(w)];
    std::unique_ptr<PlannerState> state;
    std::unique_ptr<Planner> planner;
    Status st = TP_OK;
    ExecOptions exec;
    exec.gru_precision = gru_precision;
    if (neural) st = PlannerState::create(*model, exec, &state, &e);
    if (st == TP_OK) st = Planner::create(capacity, neural ? model : nullptr, state.get(), &planner, &e);
    GraphPlans gp;
    for (std::size_t k = std::size_t(w); st == TP_OK && k < graphs.size(); k += std::size_t(threads)) {
      const PlanGraph& g = graphs[k];
      const int n = g.graph.n;
      gp.n = n;
      gp.pred.assign(std::size_t(n) * n, kNoNode);
      gp.loop.assign(std::size_t(n) * n, 0);
      for (int t = 0; t < n && st == TP_OK; ++t) {
        st = planner->plan(plan_graph_view(g), PlanKey{}, t, options, &e);
        for (int i = 0; st == TP_OK && i < n; ++i) {
          const PlanDecision d = planner->decision(i, nullptr);
          gp.pred[std::size_t(t) * n + i] = d.next;
          gp.loop[std::size_t(t) * n + i] = d.loop ? 1 : 0;
        }
      }
      if (st != TP_OK) break;
      (*scores)[k] = score_graph(g.truth, gp.pred.data(), metric_capacity);
      if (plans != nullptr) (*plans)[k] = gp;
    }
    status[std::size_t(w)] = st;
  };
  WorkerPool pool;
  if (!pool.start(threads)) return fail(detail, TP_ERR_OUT_OF_MEMORY, "could not start %d worker threads", threads - 1);
  pool.run([](void* ctx, int w) { (*static_cast<decltype(work)*>(ctx))(w); }, &work);
  for (int w = 0; w < threads; ++w)
    if (status[std::size_t(w)] != TP_OK) {
      if (detail != nullptr) *detail = errors[std::size_t(w)];
      return status[std::size_t(w)];
    }
  return TP_OK;
}

}  // namespace tp::train
