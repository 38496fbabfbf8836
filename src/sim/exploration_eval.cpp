#include "sim/exploration_eval.h"

#include <algorithm>
#include <memory>

#include "sim/learned_map.h"
#include "topoplan/core/worker_pool.h"

namespace tp::sim {

namespace {

// The map's undirected E* edges as gen-data draws them and whether they connect its nodes.
void truth_graph_figures(const NavWorld& world, const ExplorationDataOptions& data, const TopoMap& map,
                         ExploredWorld* w) {
  const int n = map.size();
  w->nodes = n;
  w->truth_edges = 0;
  std::vector<uint8_t> edge(std::size_t(n) * n, 0);
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (data::pair_kind_positive(classify_pair(world, data, map.pose(i), map.pose(j)))) {
        edge[std::size_t(i) * n + j] = edge[std::size_t(j) * n + i] = 1;
        ++w->truth_edges;
      }
  std::vector<uint8_t> reached(std::size_t(n), 0);
  std::vector<int> queue;
  if (n > 0) {
    reached[0] = 1;
    queue.push_back(0);
  }
  for (std::size_t q = 0; q < queue.size(); ++q)
    for (int j = 0; j < n; ++j)
      if (edge[std::size_t(queue[q]) * n + j] && !reached[std::size_t(j)]) {
        reached[std::size_t(j)] = 1;
        queue.push_back(j);
      }
  w->connected = int(queue.size()) == n;
}

struct Job {
  ExplorerKind kind;
  const Policy* policy;
  const ExplorationEvalOptions* options;
  std::vector<ExploredWorld>* worlds;
  std::vector<Status> status;
  std::vector<ErrorDetail> errors;
  int threads = 1;
};

Status explore_one(const Job& job, int i, Renderer* renderer, ExploredWorld* out, ErrorDetail* detail) {
  const ExplorationEvalOptions& o = *job.options;
  const uint64_t seed = o.seed + uint64_t(i);
  NavWorld w;
  TP_RETURN_IF_ERROR(make_nav_world(o.source, seed, o.data.robot, &w, detail));
  std::unique_ptr<Explorer> explorer;
  TP_RETURN_IF_ERROR(make_explorer(job.kind, w, job.policy, &explorer, detail));
  BuiltMap map;
  MapBuildOptions mo = o.data.map;
  mo.edges = MapEdges::None;  // gen-data's walk: E is not measured here, E* is
  TP_RETURN_IF_ERROR(build_map(w, *explorer, mo, seed, renderer, &map, detail));
  out->coverage = map.coverage;
  truth_graph_figures(w, o.data, *map.noisy, out);
  return TP_OK;
}

void worker(void* context, int t) {
  Job& job = *static_cast<Job*>(context);
  Renderer renderer;
  const bool policy = explorer_needs_policy(job.kind);
  if (policy) {
    const Status s = renderer.configure(node_camera(job.options->data.robot, job.options->data.image),
                                        &job.errors[std::size_t(t)]);
    if (s != TP_OK) {
      job.status[std::size_t(t)] = s;
      return;
    }
  }
  const int n = int(job.worlds->size());
  for (int i = t; i < n; i += job.threads) {
    const Status s = explore_one(job, i, policy ? &renderer : nullptr, &(*job.worlds)[std::size_t(i)],
                                 &job.errors[std::size_t(t)]);
    if (s != TP_OK) {
      job.status[std::size_t(t)] = s;
      return;
    }
  }
}

}  // namespace

Status evaluate_explorer(ExplorerKind kind, const Policy* policy, const ExplorationEvalOptions& o,
                         ExplorationEvaluation* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "evaluate_explorer: null output");
  if (o.worlds < 1 || o.threads < 1)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "evaluate_explorer: %d worlds, %d threads", o.worlds, o.threads);
  TP_RETURN_IF_ERROR(validate(o.data, detail));
  if (explorer_needs_policy(kind)) {
    if (policy == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "evaluate_explorer: the %s explorer needs a policy",
                                       explorer_kind_name(kind));
    TP_RETURN_IF_ERROR(check_exploration_policy(policy->config(), o.data.image, detail));
  } else if (kind != ExplorerKind::Frontier && kind != ExplorerKind::Random) {
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "evaluate_explorer: unknown explorer %d", int(kind));
  }
  std::vector<ExploredWorld> worlds(std::size_t(o.worlds));
  Job job{kind, policy, &o, &worlds, {}, {}, std::min(o.threads, o.worlds)};
  job.status.assign(std::size_t(job.threads), TP_OK);
  job.errors.assign(std::size_t(job.threads), ErrorDetail{});
  WorkerPool pool;
  if (!pool.start(job.threads)) return fail(detail, TP_ERR_OUT_OF_MEMORY, "evaluate_explorer: no worker threads");
  pool.run(worker, &job);
  for (int t = 0; t < job.threads; ++t)
    if (job.status[std::size_t(t)] != TP_OK) {
      if (detail != nullptr) *detail = job.errors[std::size_t(t)];
      return job.status[std::size_t(t)];
    }
  ExplorationEvaluation r;
  for (const ExploredWorld& w : worlds) {
    r.coverage += w.coverage;
    r.nodes += w.nodes;
    r.truth_edges += w.truth_edges;
    r.connected += w.connected ? 1.0 : 0.0;
  }
  const double n = double(worlds.size());
  r.coverage /= n;
  r.nodes /= n;
  r.truth_edges /= n;
  r.connected /= n;
  r.per_world = std::move(worlds);
  *out = std::move(r);
  return TP_OK;
}

}  // namespace tp::sim
