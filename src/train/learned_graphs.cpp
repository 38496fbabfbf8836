#include "train/learned_graphs.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "topoplan/core/worker_pool.h"
#include "topoplan/nav/link_map.h"

namespace tp::train {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// One batch of worlds, worker t taking worlds t, t + T, ...
struct BatchJob {
  const LinkClassifier* model;
  const data::ExplorationHeader* header;
  const std::vector<data::ExplorationWorld>* worlds;
  std::vector<data::Graph>* graphs;
  std::vector<Status>* status;
  std::vector<ErrorDetail>* details;
  bool features;
  int threads;
};

void batch_worker(void* context, int worker) {
  BatchJob& job = *static_cast<BatchJob*>(context);
  AlignedBuffer mem = allocate_aligned(job.model->workspace_bytes());
  Arena arena(mem.get(), job.model->workspace_bytes());
  GemmContext gemm(GemmBackend::Eigen);
  for (std::size_t k = std::size_t(worker); k < job.worlds->size(); k += std::size_t(job.threads))
    (*job.status)[k] = learned_graph(*job.model, *job.header, (*job.worlds)[k], job.features, arena, gemm,
                                     &(*job.graphs)[k], &(*job.details)[k]);
}

}  // namespace

Status learned_graph(const LinkClassifier& model, const data::ExplorationHeader& header,
                     const data::ExplorationWorld& world, bool features, Arena& arena, GemmContext& gemm,
                     data::Graph* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "learned_graph: out is null");
  const LinkConfig& c = model.config();
  if (header.image_width != c.image || header.image_height != c.image || c.channels != 4)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "%dx%d RGB-D views; the link classifier reads %d x %d x %d",
                header.image_width, header.image_height, c.channels, c.image, c.image);
  const std::size_t n = std::size_t(world.n), px = std::size_t(4) * c.image * c.image, K = std::size_t(c.K);
  std::vector<float> obs(n * px), v(n * K), e(n * n);
  std::vector<NodePose> poses(n);
  for (std::size_t i = 0; i < n; ++i) {
    data::unpack_observation(world, header, int(i), obs.data() + i * px);
    poses[i] = NodePose{world.poses[3 * i], world.poses[3 * i + 1], world.poses[3 * i + 2]};
  }
  TP_RETURN_IF_ERROR(
      link_map_from_observations(model, world.n, poses.data(), obs.data(), arena, gemm, v.data(), e.data(), detail));
  for (std::size_t i = 0; i < n; ++i) e[i * n + i] = 0.f;  // graph files: E_ii = 0
  data::Graph g = data::exploration_graph(world, e.data());
  if (features) {
    g.feature_dim = c.K;
    g.features = std::move(v);
  }
  g.metadata["edges"] = "f_link";
  *out = std::move(g);
  return TP_OK;
}

nlohmann::json LearnedGraphReport::to_json() const {
  return {{"graphs", graphs},
          {"mean_nodes", mean_nodes},
          {"mean_true_edges", mean_true_edges},
          {"mean_edges_above_half", mean_edges_above_half},
          {"seconds", seconds}};
}

Status write_learned_graph_set(const LinkClassifier& model, const std::string& exploration_path,
                               const std::string& graph_path, bool features, int threads, int64_t limit,
                               const std::function<void(int64_t, int64_t)>& on_progress,
                               LearnedGraphReport* report, ErrorDetail* detail) {
  const double t0 = now_s();
  data::ExplorationFileReader reader;
  TP_RETURN_IF_ERROR(reader.open(exploration_path, detail));
  const int64_t total = limit >= 0 ? std::min<int64_t>(limit, reader.count()) : int64_t(reader.count());
  WorkerPool pool;
  if (!pool.start(std::max(1, threads))) return fail(detail, TP_ERR_OUT_OF_MEMORY, "link-graphs: no worker threads");
  data::GraphFileWriter writer;
  TP_RETURN_IF_ERROR(writer.open(graph_path, detail));
  LearnedGraphReport r;
  const std::size_t batch = std::size_t(16 * pool.size());
  std::vector<data::ExplorationWorld> worlds;
  std::vector<data::Graph> graphs;
  std::vector<Status> status;
  std::vector<ErrorDetail> details;
  if (on_progress) on_progress(0, total);
  for (int64_t done = 0; done < total;) {
    const std::size_t count = std::size_t(std::min<int64_t>(int64_t(batch), total - done));
    worlds.resize(count);
    for (std::size_t k = 0; k < count; ++k) TP_RETURN_IF_ERROR(reader.next(&worlds[k], detail));
    graphs.assign(count, data::Graph());
    status.assign(count, TP_OK);
    details.assign(count, ErrorDetail());
    BatchJob job{&model, &reader.header(), &worlds, &graphs, &status, &details, features, pool.size()};
    pool.run(batch_worker, &job);
    for (std::size_t k = 0; k < count; ++k) {
      if (status[k] != TP_OK)
        return fail(detail, status[k], "%s: world %u: %s", exploration_path.c_str(), worlds[k].index, details[k].text);
      const data::Graph& g = graphs[k];
      r.mean_nodes += g.n;
      for (int i = 0; i < g.n; ++i)
        for (int j = i + 1; j < g.n; ++j) {
          r.mean_true_edges += g.adjacency(i, j) > 0.5f;
          r.mean_edges_above_half += g.probability(i, j) > 0.5f;
        }
      TP_RETURN_IF_ERROR(writer.append(g, detail));
    }
    done += int64_t(count);
    if (on_progress) on_progress(done, total);
  }
  TP_RETURN_IF_ERROR(writer.close(detail));
  r.graphs = total;
  if (total > 0) {
    r.mean_nodes /= double(total);
    r.mean_true_edges /= double(total);
    r.mean_edges_above_half /= double(total);
  }
  r.seconds = now_s() - t0;
  if (report) *report = r;
  return TP_OK;
}

}  // namespace tp::train
