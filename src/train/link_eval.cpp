#include "train/link_eval.h"

#include <mutex>

#include "topoplan/core/arena.h"
#include "topoplan/map/topo_map.h"

namespace tp::train {
namespace {

// What one world contributes, gathered in world order after the workers are done.
struct WorldResult {
  std::vector<float> pair_logits, all_logits;
  std::vector<uint8_t> pair_labels, all_labels;
  std::vector<uint8_t> pair_kinds;
  int64_t queries = 0, hits = 0;
  Status status = TP_OK;
  ErrorDetail detail;
};

struct EvalJob {
  const LinkClassifier* model;
  const data::ExplorationHeader* header;
  const std::vector<data::ExplorationWorld>* worlds;
  const LinkEvalOptions* options;
  std::vector<WorldResult>* results;
  int threads;
};

Status eval_world(const LinkClassifier& model, const data::ExplorationHeader& h, const data::ExplorationWorld& w,
                  const LinkEvalOptions& o, Arena& arena, GemmContext& gemm, WorldResult* r, ErrorDetail* detail) {
  const int K = model.config().K, views = w.views();
  std::vector<float> obs(std::size_t(4) * h.image_width * h.image_height), feats(std::size_t(views) * K);
  for (int v = 0; v < views; ++v) {
    data::unpack_observation(w, h, v, obs.data());
    TP_RETURN_IF_ERROR(model.encode(obs.data(), arena, gemm, feats.data() + std::size_t(v) * K, detail));
  }
  auto logit = [&](int i, int j, float* out) -> Status {
    float pose[kRelativePoseDim], p = 0.f;
    relative_pose(&w.poses[std::size_t(3) * i], &w.poses[std::size_t(3) * j], pose);
    return model.link_probability(feats.data() + std::size_t(i) * K, feats.data() + std::size_t(j) * K, pose, arena,
                                  gemm, &p, detail, out);
  };
  for (const data::LinkPair& p : w.pairs) {
    float l = 0.f;
    TP_RETURN_IF_ERROR(logit(p.i, p.j, &l));
    r->pair_logits.push_back(l);
    r->pair_labels.push_back(p.positive() ? 1 : 0);
    r->pair_kinds.push_back(uint8_t(p.kind));
  }
  if (o.all_pairs)
    for (int i = 0; i < w.n; ++i)
      for (int j = 0; j < w.n; ++j) {
        if (i == j) continue;
        float l = 0.f;
        TP_RETURN_IF_ERROR(logit(i, j, &l));
        r->all_logits.push_back(l);
        r->all_labels.push_back(w.edge(i, j) ? 1 : 0);
      }
  if (o.retrieval && w.targets() > 0) {
    // the runtime's target search over a map of the world's nodes
    TopoMap map(w.n, K);
    std::vector<NodePose> poses(std::size_t(w.n));
    for (int i = 0; i < w.n; ++i) poses[std::size_t(i)] = {w.poses[3 * i], w.poses[3 * i + 1], w.poses[3 * i + 2]};
    const std::vector<float> zeros(std::size_t(w.n) * w.n, 0.f);
    TP_RETURN_IF_ERROR(map.assign(w.n, poses.data(), feats.data(), zeros.data(), detail));
    for (int k = 0; k < w.targets(); ++k) {
      int node = -1;
      TP_RETURN_IF_ERROR(map.find_target(feats.data() + std::size_t(w.n + k) * K, 1, &node, nullptr, detail));
      ++r->queries;
      r->hits += node == int(w.target_node[std::size_t(k)]);
    }
  }
  return TP_OK;
}

void eval_worker(void* context, int worker) {
  EvalJob& job = *static_cast<EvalJob*>(context);
  AlignedBuffer mem = allocate_aligned(job.model->workspace_bytes());
  Arena arena(mem.get(), job.model->workspace_bytes());
  GemmContext gemm(GemmBackend::Eigen);
  for (std::size_t k = std::size_t(worker); k < job.worlds->size(); k += std::size_t(job.threads)) {
    WorldResult& r = (*job.results)[k];
    r.status = eval_world(*job.model, *job.header, (*job.worlds)[k], *job.options, arena, gemm, &r, &r.detail);
    if (r.status != TP_OK) return;
  }
}

}  // namespace

Status evaluate_link(const LinkClassifier& model, const data::ExplorationHeader& header,
                     const std::vector<data::ExplorationWorld>& worlds, const LinkEvalOptions& options,
                     WorkerPool* pool, LinkEvaluation* out, ErrorDetail* detail) {
  const LinkConfig& c = model.config();
  if (header.image_width != c.image || header.image_height != c.image || c.channels != 4)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "the data's %dx%d RGB-D views do not fit a model of %d x %d x %d inputs",
                header.image_width, header.image_height, c.channels, c.image, c.image);
  std::vector<WorldResult> results(worlds.size());
  EvalJob job{&model, &header, &worlds, &options, &results, pool ? pool->size() : 1};
  if (pool) pool->run(eval_worker, &job);
  else eval_worker(&job, 0);
  // world order, whatever the thread count
  LinkEvaluation e;
  e.worlds = int64_t(worlds.size());
  std::vector<float> pl, al;
  std::vector<uint8_t> py, ay;
  int64_t kind_right[data::kPairKindCount] = {0, 0, 0, 0, 0}, hits = 0;
  double chance = 0.0;
  for (std::size_t k = 0; k < results.size(); ++k) {
    const WorldResult& r = results[k];
    if (r.status != TP_OK) return fail(detail, r.status, "world %u: %s", worlds[k].index, r.detail.text);
    pl.insert(pl.end(), r.pair_logits.begin(), r.pair_logits.end());
    py.insert(py.end(), r.pair_labels.begin(), r.pair_labels.end());
    al.insert(al.end(), r.all_logits.begin(), r.all_logits.end());
    ay.insert(ay.end(), r.all_labels.begin(), r.all_labels.end());
    for (std::size_t q = 0; q < r.pair_kinds.size(); ++q) {
      ++e.kind_count[r.pair_kinds[q]];
      kind_right[r.pair_kinds[q]] += (link_probability_of(r.pair_logits[q]) >= 0.5f) == (r.pair_labels[q] != 0);
    }
    e.retrieval_queries += r.queries;
    hits += r.hits;
    chance += double(r.queries) / double(worlds[k].n);
  }
  e.pairs = score_binary(pl, py, options.bins);
  if (options.all_pairs) e.all_pairs = score_binary(al, ay, options.bins);
  for (int k = 0; k < data::kPairKindCount; ++k)
    e.kind_accuracy[k] = e.kind_count[k] > 0 ? double(kind_right[k]) / double(e.kind_count[k]) : 0.0;
  if (e.retrieval_queries > 0) {
    e.retrieval_top1 = double(hits) / double(e.retrieval_queries);
    e.retrieval_chance = chance / double(e.retrieval_queries);
  }
  *out = std::move(e);
  return TP_OK;
}

nlohmann::json LinkEvaluation::to_json(bool curves) const {
  nlohmann::json kinds = nlohmann::json::object();
  for (int k = 0; k < data::kPairKindCount; ++k)
    kinds[data::pair_kind_name(data::PairKind(k))] = {{"count", kind_count[k]}, {"accuracy", kind_accuracy[k]}};
  nlohmann::json j = {{"worlds", worlds},
                      {"pairs", pairs.to_json(curves)},
                      {"pairs_by_kind", kinds},
                      {"retrieval", {{"queries", retrieval_queries}, {"top1", retrieval_top1}, {"chance", retrieval_chance}}}};
  if (all_pairs.count > 0) j["all_pairs"] = all_pairs.to_json(curves);
  return j;
}

}  // namespace tp::train
