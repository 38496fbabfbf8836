#include "train/synthetic_graphs.h"

#include "topoplan/map/symbolic_planners.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "sim/edge_noise.h"

namespace tp::train {
namespace {

float point_segment_distance(float px, float py, float ax, float ay, float bx, float by) {
  const float dx = bx - ax, dy = by - ay;
  const float len2 = dx * dx + dy * dy;
  float t = len2 > 0.f ? ((px - ax) * dx + (py - ay) * dy) / len2 : 0.f;
  t = std::min(1.f, std::max(0.f, t));
  const float cx = ax + t * dx - px, cy = ay + t * dy - py;
  return std::sqrt(cx * cx + cy * cy);
}

float orient(float ax, float ay, float bx, float by, float cx, float cy) {
  return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
}

bool on_segment(float ax, float ay, float bx, float by, float px, float py) {
  return std::min(ax, bx) <= px && px <= std::max(ax, bx) && std::min(ay, by) <= py && py <= std::max(ay, by);
}

// one spanning wall with 1-2 door gaps, split into its solid pieces
void add_spanning_wall(bool vertical, float side, Rng& rng, std::vector<Wall>* walls) {
  const float at = rng.uniform(0.2f * side, 0.8f * side);
  const int doors = 1 + int(rng.below(2));
  std::vector<std::pair<float, float>> gaps;
  for (int d = 0; d < doors; ++d) {
    const float c = rng.uniform(1.f, side - 1.f), w = rng.uniform(0.9f, 1.3f);
    gaps.push_back({std::max(0.f, c - w / 2), std::min(side, c + w / 2)});
  }
  std::sort(gaps.begin(), gaps.end());
  float start = 0.f;
  for (auto& g : gaps) {
    if (g.first > start) {
      walls->push_back(vertical ? Wall{at, start, at, g.first} : Wall{start, at, g.first, at});
    }
    start = std::max(start, g.second);
  }
  if (start < side) walls->push_back(vertical ? Wall{at, start, at, side} : Wall{start, at, side, at});
}

}  // namespace

bool segment_hits_wall(float ax, float ay, float bx, float by, const Wall& w) {
  const float o1 = orient(ax, ay, bx, by, w.x0, w.y0), o2 = orient(ax, ay, bx, by, w.x1, w.y1);
  const float o3 = orient(w.x0, w.y0, w.x1, w.y1, ax, ay), o4 = orient(w.x0, w.y0, w.x1, w.y1, bx, by);
  if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0))) return true;
  if (o1 == 0 && on_segment(ax, ay, bx, by, w.x0, w.y0)) return true;
  if (o2 == 0 && on_segment(ax, ay, bx, by, w.x1, w.y1)) return true;
  if (o3 == 0 && on_segment(w.x0, w.y0, w.x1, w.y1, ax, ay)) return true;
  if (o4 == 0 && on_segment(w.x0, w.y0, w.x1, w.y1, bx, by)) return true;
  return false;
}

data::Graph generate_graph(const SynthConfig& cfg, uint64_t seed, std::vector<Wall>* walls_out) {
  Rng rng(seed);
  const float side = cfg.side;
  const int n = cfg.n_min + int(rng.below(uint32_t(cfg.n_max - cfg.n_min + 1)));
  data::Graph g = data::Graph::zeros(n);
  g.ground_truth_adjacency.assign(std::size_t(n) * n, 0.f);
  std::vector<Wall> walls;
  std::vector<std::pair<float, float>> ends;
  // walls can split the square into closed parts: then draw new walls, not only new nodes
  bool connected = false;
  for (int layout = 0; layout < 50 && !connected; ++layout) {
    walls.clear();
    ends.clear();
    for (int k = 0; k < cfg.long_walls; ++k) add_spanning_wall(rng.below(2) == 0, side, rng, &walls);
    for (int k = 0; k < cfg.stubs; ++k) {
      const float len = rng.uniform(0.6f, 2.f), x = rng.uniform(1.f, side - 1.f), y = rng.uniform(1.f, side - 1.f);
      if (rng.below(2) == 0)
        walls.push_back(Wall{x, y, std::min(side, x + len), y});
      else
        walls.push_back(Wall{x, y, x, std::min(side, y + len)});
    }
    // wall ends inside the square: door edges and stub ends
    auto interior = [&](float x, float y) { return x > 1e-3f && x < side - 1e-3f && y > 1e-3f && y < side - 1e-3f; };
    for (const Wall& w : walls) {
      if (interior(w.x0, w.y0)) ends.push_back({w.x0, w.y0});
      if (interior(w.x1, w.y1)) ends.push_back({w.x1, w.y1});
    }
    for (int attempt = 0; attempt < 20 && !connected; ++attempt) {
      // nodes away from walls
      for (int i = 0; i < n; ++i) {
        for (int tries = 0; tries < 100; ++tries) {
          const float x = rng.uniform(0.f, side), y = rng.uniform(0.f, side);
          bool ok = true;
          for (const Wall& w : walls)
            if (point_segment_distance(x, y, w.x0, w.y0, w.x1, w.y1) < 0.15f) ok = false;
          g.positions[2 * i] = x;
          g.positions[2 * i + 1] = y;
          if (ok) break;
        }
      }
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          float a = 0.f;
          if (i != j && g.distance(i, j) < cfg.max_range) {
            a = 1.f;
            for (const Wall& w : walls)
              if (segment_hits_wall(g.x(i), g.y(i), g.x(j), g.y(j), w)) a = 0.f;
          }
          g.ground_truth_adjacency[std::size_t(i) * n + j] = a;
        }
      std::vector<int> seen(n, 0), stack{0};
      seen[0] = 1;
      int count = 1;
      while (!stack.empty()) {
        const int u = stack.back();
        stack.pop_back();
        for (int v = 0; v < n; ++v)
          if (!seen[v] && g.adjacency(u, v) > 0.f) {
            seen[v] = 1;
            ++count;
            stack.push_back(v);
          }
      }
      connected = count == n;
    }
  }
  // the structured noise model (header comment)
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const float d = g.distance(i, j);
      float c = std::numeric_limits<float>::infinity();
      for (auto& e : ends) c = std::min(c, point_segment_distance(e.first, e.second, g.x(i), g.y(i), g.x(j), g.y(j)));
      const float p = sim::noisy_edge_probability(g.adjacency(i, j) > 0.f, d, c, cfg.max_range, cfg.noise, rng);
      g.edge_probabilities[std::size_t(i) * n + j] = p;
      g.edge_probabilities[std::size_t(j) * n + i] = p;
    }
  }
  nlohmann::json wj = nlohmann::json::array();
  for (const Wall& w : walls) wj.push_back({w.x0, w.y0, w.x1, w.y1});
  g.metadata = nlohmann::json::object();
  g.metadata["seed"] = seed;
  g.metadata["walls"] = wj;
  if (walls_out) *walls_out = walls;
  return g;
}

GraphTruth compute_truth(const data::Graph& g) {
  GraphTruth t;
  const int n = g.n;
  t.n = n;
  t.dist = g.distances();
  t.adj = g.ground_truth_adjacency;
  if (t.adj.empty()) t.adj.assign(std::size_t(n) * n, 0.f);
  t.next.assign(std::size_t(n) * n, -1);
  t.hops.assign(std::size_t(n) * n, -1);
  t.cost.assign(std::size_t(n) * n, std::numeric_limits<float>::infinity());
  // the oracle is the project's one Dijkstra (map/symbolic_planners.h) on E* with cost D: the
  // threshold planner at tau = 0.5 on a 0/1 matrix
  PlanScratch scratch(n);
  PlanParams oracle;
  oracle.planner = PlannerKind::Threshold;
  oracle.threshold = 0.5f;
  const GraphView view{n, n, t.adj.data(), t.dist.data(), nullptr, nullptr, 0};
  for (int tg = 0; tg < n; ++tg) {
    int* next = t.next.data() + std::size_t(tg) * n;
    float* cost = t.cost.data() + std::size_t(tg) * n;
    if (plan_symbolic(view, tg, oracle, scratch, next, cost, nullptr) != TP_OK) continue;  // validated graphs only
    // hop counts along the next-hop chains (which never loop)
    int* hops = t.hops.data() + std::size_t(tg) * n;
    for (int i = 0; i < n; ++i) {
      int h = 0, u = i;
      while (u != tg && u != kNoNode && h <= n) u = next[u], ++h;
      hops[i] = u == tg ? h : -1;
    }
  }
  return t;
}

std::vector<PlanGraph> prepare_graphs(std::vector<data::Graph> graphs) {
  std::vector<PlanGraph> out(graphs.size());
  for (std::size_t k = 0; k < graphs.size(); ++k) {
    out[k].graph = std::move(graphs[k]);
    out[k].truth = compute_truth(out[k].graph);
    out[k].dist = out[k].truth.dist;
  }
  return out;
}

std::vector<float> hop_weights(const std::vector<PlanGraph>& train, float clip) {
  std::map<int, double> count;
  double total = 0.0;
  for (const PlanGraph& g : train)
    for (int h : g.truth.hops)
      if (h >= 1) {
        count[h] += 1.0;
        total += 1.0;
      }
  int hmax = 0;
  for (auto& kv : count) hmax = std::max(hmax, kv.first);
  std::vector<float> w(std::size_t(hmax) + 1, 0.f);
  const double distinct = double(count.size());
  for (auto& kv : count) w[kv.first] = float(std::min<double>(clip, 1.0 / ((kv.second / total) * distinct)));
  return w;
}

}  // namespace tp::train
