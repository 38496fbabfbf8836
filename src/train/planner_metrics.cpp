#include "train/planner_metrics.h"

#include <algorithm>
#include <cmath>

namespace tp::train {

GraphScores score_graph(const GraphTruth& t, const int* pred, int capacity) {
  GraphScores s;
  const int n = t.n;
  double acc = 0.0, hspl = 0.0, succ = 0.0, near = 0.0, rivals = 0.0;
  double pacc[kPaccMax + 1] = {}, pcount[kPaccMax + 1] = {};
  int pairs = 0;
  for (int tg = 0; tg < n; ++tg) {
    const int* gt_next = t.next.data() + std::size_t(tg) * n;
    const int* gt_hops = t.hops.data() + std::size_t(tg) * n;
    const int* p = pred + std::size_t(tg) * n;
    for (int src = 0; src < n; ++src) {
      if (gt_hops[src] < 2) continue;
      ++pairs;
      const bool hit = p[src] == gt_next[src];
      acc += hit;
      // next hops on a path within kNearShare of the shortest: is pred one, are there several
      const double bound = (1.0 + kNearShare) * double(t.cost[std::size_t(tg) * n + src]);
      auto near_hop = [&](int v) {
        return v >= 0 && v < n && v != src && t.adj[std::size_t(src) * n + v] > 0.f &&
               double(t.dist[std::size_t(src) * n + v]) + double(t.cost[std::size_t(tg) * n + v]) <= bound;
      };
      near += near_hop(p[src]);
      int qualifying = 0;
      for (int v = 0; v < n && qualifying < 2; ++v) qualifying += near_hop(v);
      rivals += qualifying >= 2;
      const int k = std::min(gt_hops[src], kPaccMax);
      pacc[k] += hit;
      pcount[k] += 1.0;
      // roll the prediction out on the graph
      int u = src, steps = 0;
      double len = 0.0;
      bool ok = true;
      while (u != tg && steps < 2 * capacity) {
        const int v = p[u];
        if (v < 0 || v >= n || t.adj[std::size_t(u) * n + v] <= 0.f) {
          ok = false;
          break;
        }
        len += t.dist[std::size_t(u) * n + v];
        u = v;
        ++steps;
      }
      if (ok && u == tg) {
        const double l = t.cost[std::size_t(tg) * n + src];
        hspl += l / std::max(len, l);
        succ += 1.0;
      }
    }
  }
  s.pairs = pairs;
  if (pairs == 0) return s;
  s.has_pairs = true;
  s.acc = acc / pairs;
  s.hspl = hspl / pairs;
  s.success = succ / pairs;
  s.acc_near = near / pairs;
  s.rivals = rivals / pairs;
  for (int k = kPaccMin; k <= kPaccMax; ++k) {
    s.pacc_has[k] = pcount[k] > 0;
    s.pacc[k] = pcount[k] > 0 ? pacc[k] / pcount[k] : 0.0;
  }
  return s;
}

SetScores aggregate_scores(const std::vector<GraphScores>& per_graph, int resamples, uint64_t seed) {
  SetScores out;
  std::vector<double> acc, hspl, succ, near, rivals, pk[kPaccMax + 1];
  for (const GraphScores& g : per_graph) {
    if (!g.has_pairs) continue;
    acc.push_back(g.acc);
    hspl.push_back(g.hspl);
    succ.push_back(g.success);
    near.push_back(g.acc_near);
    rivals.push_back(g.rivals);
    for (int k = kPaccMin; k <= kPaccMax; ++k)
      if (g.pacc_has[k]) pk[k].push_back(g.pacc[k]);
  }
  out.graphs = int(acc.size());
  out.acc = bootstrap_mean(acc, resamples, seed);
  out.hspl = bootstrap_mean(hspl, resamples, seed + 1);
  out.success = bootstrap_mean(succ, resamples, seed + 2);
  out.acc_near = bootstrap_mean(near, resamples, seed + 3);
  out.rivals = bootstrap_mean(rivals, resamples, seed + 4);
  for (int k = kPaccMin; k <= kPaccMax; ++k) out.pacc[k] = bootstrap_mean(pk[k], resamples, seed + 10 + k);
  return out;
}

}  // namespace tp::train
