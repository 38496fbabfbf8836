// Symbolic planners (src/map/symbolic_planners.cpp) against an independent brute force:
// Floyd-Warshall in double precision with its own path reconstruction, on many random graphs.
#include "topoplan/map/symbolic_planners.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <limits>
#include <vector>

#include "common/alloc_counter.h"
#include "topoplan/core/rng.h"

namespace tp {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Graph {
  int n = 0;
  std::vector<float> e, d;  // n x n
  GraphView view() const { return GraphView{n, n, e.data(), d.data(), nullptr, nullptr, 0}; }
};

// Random graph: Euclidean distances between random points (or small integers when `integer`,
// which makes ties exact), edge probabilities with a share of exact 0 and 1.
Graph random_graph(Rng& rng, int n, bool integer) {
  Graph g;
  g.n = n;
  g.e.resize(std::size_t(n) * n);
  g.d.resize(std::size_t(n) * n);
  std::vector<float> x(n), y(n);
  for (int i = 0; i < n; ++i) {
    x[i] = rng.uniform(0.f, 10.f);
    y[i] = rng.uniform(0.f, 10.f);
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float u = rng.uniform();
      g.e[i * n + j] = u < 0.3f ? 0.f : u < 0.4f ? 1.f : rng.uniform();
      if (integer) {
        g.d[i * n + j] = i == j ? 0.f : float(1 + rng.below(4));
      } else {
        const float dx = x[i] - x[j], dy = y[i] - y[j];
        g.d[i * n + j] = std::sqrt(dx * dx + dy * dy);
      }
    }
  return g;
}

// The brute force's own edge cost (written from the paper, not from edge_cost()).
double reference_cost(const Graph& g, int i, int j, const PlanParams& p) {
  if (i == j) return kInf;
  const double e = g.e[i * g.n + j], d = g.d[i * g.n + j];
  if (p.planner == PlannerKind::Threshold) return e >= double(p.threshold) ? d : kInf;
  if (e == 0.0) return kInf;
  return d - double(p.lambda) * std::log(e);  // eq. 8
}

struct FloydWarshall {
  int n;
  std::vector<double> dist;  // n x n
  std::vector<int> next;     // next[i][j]: first hop of the best path i -> j
  FloydWarshall(const Graph& g, const PlanParams& p) : n(g.n), dist(std::size_t(n) * n), next(std::size_t(n) * n, -1) {
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        dist[i * n + j] = i == j ? 0.0 : reference_cost(g, i, j, p);
        if (i == j || dist[i * n + j] < kInf) next[i * n + j] = j;
      }
    for (int k = 0; k < n; ++k)
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          if (dist[i * n + k] + dist[k * n + j] < dist[i * n + j]) {
            dist[i * n + j] = dist[i * n + k] + dist[k * n + j];
            next[i * n + j] = next[i * n + k];
          }
  }
  std::vector<int> path(int s, int t) const {
    std::vector<int> p;
    if (next[s * n + t] < 0) return p;
    for (int u = s; ; u = next[u * n + t]) {
      p.push_back(u);
      if (u == t || int(p.size()) > n) break;
    }
    return p;
  }
};

double path_cost(const Graph& g, const std::vector<int>& path, const PlanParams& p) {
  double c = 0;
  for (std::size_t k = 1; k < path.size(); ++k) c += reference_cost(g, path[k - 1], path[k], p);
  return c;
}

struct Plan {
  std::vector<int> next;
  std::vector<float> cost;
  Status status;
};

Plan plan(const Graph& g, int target, const PlanParams& p) {
  PlanScratch scratch(g.n);
  Plan r{std::vector<int>(g.n, -7), std::vector<float>(g.n, -7.f), TP_OK};
  ErrorDetail e;
  r.status = plan_symbolic(g.view(), target, p, scratch, r.next.data(), r.cost.data(), &e);
  EXPECT_EQ(r.status, TP_OK) << e.text;
  return r;
}

double tol(double x) { return 1e-4 * std::max(1.0, std::fabs(x)); }

// Checks one plan against Floyd-Warshall: reachability, costs, that each next hop lies on a best
// path, that the extracted path costs the optimum and, with exact (integer) costs, that the next
// hop is the lowest-index best one.
void check_against_brute_force(const Graph& g, int t, const PlanParams& p, bool exact_ties) {
  const FloydWarshall fw(g, p);
  const Plan r = plan(g, t, p);
  const int n = g.n;
  EXPECT_EQ(r.next[t], t);
  EXPECT_EQ(r.cost[t], 0.f);
  for (int i = 0; i < n; ++i) {
    const double best = fw.dist[i * n + t];
    if (best == kInf) {
      EXPECT_EQ(r.next[i], kNoNode) << "node " << i;
      EXPECT_EQ(r.cost[i], kInfiniteCost) << "node " << i;
      continue;
    }
    ASSERT_NE(r.next[i], kNoNode) << "node " << i << " can reach " << t;
    EXPECT_NEAR(r.cost[i], best, tol(best)) << "node " << i;
    // the reference path itself is consistent
    const auto ref_path = fw.path(i, t);
    ASSERT_FALSE(ref_path.empty());
    EXPECT_EQ(ref_path.back(), t);
    EXPECT_NEAR(path_cost(g, ref_path, p), best, tol(best));
    if (i == t) continue;
    const int h = r.next[i];
    EXPECT_NEAR(reference_cost(g, i, h, p) + fw.dist[h * n + t], best, tol(best)) << "node " << i;
    // the planner's path from i is optimal
    std::vector<int> path(n);
    int len = 0;
    ErrorDetail e;
    ASSERT_EQ(extract_path(r.next.data(), n, i, t, path.data(), n, &len, &e), TP_OK) << e.text;
    path.resize(len);
    EXPECT_EQ(path.front(), i);
    EXPECT_EQ(path.back(), t);
    EXPECT_NEAR(path_cost(g, path, p), best, tol(best));
    if (exact_ties) {
      int lowest = -1;
      for (int j = 0; j < n && lowest < 0; ++j)
        if (j != i && reference_cost(g, i, j, p) + fw.dist[j * n + t] == best) lowest = j;
      EXPECT_EQ(h, lowest) << "node " << i << " target " << t;
    }
  }
}

PlanParams threshold(float tau) {
  PlanParams p;
  p.planner = PlannerKind::Threshold;
  p.threshold = tau;
  return p;
}
PlanParams custom(float lambda, PlannerKind planner = PlannerKind::CustomCost) {
  PlanParams p;
  p.planner = planner;
  p.lambda = lambda;
  return p;
}

TEST(SymbolicPlanners, MatchFloydWarshallOnRandomGraphs) {
  Rng rng(2024);
  for (int trial = 0; trial < 150; ++trial) {
    const int n = 1 + int(rng.below(24));
    const Graph g = random_graph(rng, n, false);
    const int t = int(rng.below(uint32_t(n)));
    check_against_brute_force(g, t, threshold(rng.uniform()), false);
    check_against_brute_force(g, t, custom(rng.uniform(0.f, 5.f)), false);
    check_against_brute_force(g, t, custom(rng.uniform(0.f, 5.f), PlannerKind::BellmanFord), false);
  }
}

TEST(SymbolicPlanners, TiesGoToTheLowestIndex) {
  // small integer distances give many exact ties
  Rng rng(77);
  for (int trial = 0; trial < 150; ++trial) {
    const int n = 2 + int(rng.below(14));
    const Graph g = random_graph(rng, n, true);
    const int t = int(rng.below(uint32_t(n)));
    check_against_brute_force(g, t, threshold(0.5f), true);
    check_against_brute_force(g, t, custom(0.f), true);
    check_against_brute_force(g, t, custom(0.f, PlannerKind::BellmanFord), true);
  }
  // a hand-made tie: 0 -> {1, 2} -> 3, both cost 2; 0 must pick 1
  Graph g;
  g.n = 4;
  g.e = {0, 1, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0};
  g.d = {0, 1, 1, 9, 1, 0, 9, 1, 1, 9, 0, 1, 9, 1, 1, 0};
  const Plan r = plan(g, 3, threshold(0.5f));
  EXPECT_EQ(r.next, (std::vector<int>{1, 3, 3, 3}));
  EXPECT_EQ(r.cost, (std::vector<float>{2, 1, 1, 0}));
}

TEST(SymbolicPlanners, BellmanFordIsBitIdenticalToCustomCostDijkstra) {
  Rng rng(5);
  for (int trial = 0; trial < 100; ++trial) {
    const int n = 1 + int(rng.below(40));
    const Graph g = random_graph(rng, n, trial % 2 == 0);
    const int t = int(rng.below(uint32_t(n)));
    const float lambda = rng.uniform(0.f, 3.f);
    const Plan a = plan(g, t, custom(lambda));
    const Plan b = plan(g, t, custom(lambda, PlannerKind::BellmanFord));
    EXPECT_EQ(a.next, b.next);
    ASSERT_EQ(a.cost.size(), b.cost.size());
    for (int i = 0; i < n; ++i) EXPECT_EQ(std::memcmp(&a.cost[i], &b.cost[i], 4), 0) << i;
  }
}

TEST(SymbolicPlanners, DisconnectedGraph) {
  // nodes 0-2 form a chain, 3-4 another; no edge between the groups
  Graph g;
  g.n = 5;
  g.e.assign(25, 0.f);
  g.d.assign(25, 1.f);
  auto edge = [&](int i, int j) { g.e[i * 5 + j] = g.e[j * 5 + i] = 0.9f; };
  edge(0, 1);
  edge(1, 2);
  edge(3, 4);
  for (const PlanParams& p : {threshold(0.5f), custom(1.f), custom(1.f, PlannerKind::BellmanFord)}) {
    const Plan r = plan(g, 2, p);
    EXPECT_EQ(r.next, (std::vector<int>{1, 2, 2, kNoNode, kNoNode}));
    EXPECT_EQ(r.cost[3], kInfiniteCost);
    EXPECT_EQ(r.cost[4], kInfiniteCost);
    EXPECT_LT(r.cost[0], kInfiniteCost);
    int path[5], len = -1;
    ErrorDetail e;
    EXPECT_EQ(extract_path(r.next.data(), 5, 3, 2, path, 5, &len, &e), TP_ERR_NO_PATH);
    EXPECT_EQ(len, 0);
    ASSERT_EQ(extract_path(r.next.data(), 5, 0, 2, path, 5, &len, &e), TP_OK);
    EXPECT_EQ(len, 3);
    EXPECT_EQ(path[0], 0);
    EXPECT_EQ(path[1], 1);
    EXPECT_EQ(path[2], 2);
  }
  // with threshold above every probability, only the target reaches itself
  const Plan r = plan(g, 2, threshold(0.95f));
  EXPECT_EQ(r.next, (std::vector<int>{kNoNode, kNoNode, 2, kNoNode, kNoNode}));
}

TEST(SymbolicPlanners, SingleNode) {
  Graph g;
  g.n = 1;
  g.e = {1.f};
  g.d = {0.f};
  for (const PlanParams& p : {threshold(0.f), threshold(1.f), custom(0.f), custom(2.f, PlannerKind::BellmanFord)}) {
    const Plan r = plan(g, 0, p);
    EXPECT_EQ(r.next, std::vector<int>{0});
    EXPECT_EQ(r.cost, std::vector<float>{0.f});
  }
  int path[1], len = 0;
  const int next[1] = {0};
  ASSERT_EQ(extract_path(next, 1, 0, 0, path, 1, &len, nullptr), TP_OK);
  EXPECT_EQ(len, 1);
  EXPECT_EQ(path[0], 0);
}

TEST(SymbolicPlanners, ThresholdExtremes) {
  Rng rng(9);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 2 + int(rng.below(20));
    Graph g = random_graph(rng, n, false);
    const int t = int(rng.below(uint32_t(n)));
    // tau = 0 keeps every edge (E = 0 included): Euclidean D makes the direct edge optimal
    const Plan all = plan(g, t, threshold(0.f));
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(all.next[i], t) << i;
      EXPECT_FLOAT_EQ(all.cost[i], g.d[i * n + t]);
    }
    // tau = 1 keeps only certain edges (E == 1 exactly)
    check_against_brute_force(g, t, threshold(1.f), false);
    Graph no_certain = g;
    for (auto& e : no_certain.e) e = std::min(e, 0.999f);
    const Plan none = plan(no_certain, t, threshold(1.f));
    for (int i = 0; i < n; ++i) EXPECT_EQ(none.next[i], i == t ? t : kNoNode);
  }
  // an edge exactly at the threshold counts
  Graph g;
  g.n = 2;
  g.e = {0.f, 0.3f, 0.f, 0.f};
  g.d = {0.f, 1.f, 1.f, 0.f};
  EXPECT_EQ(plan(g, 1, threshold(0.3f)).next[0], 1);
  EXPECT_EQ(plan(g, 1, threshold(std::nextafter(0.3f, 1.f))).next[0], kNoNode);
}

TEST(SymbolicPlanners, LambdaZeroIsDistanceOnEdgesWithPositiveProbability) {
  // lambda = 0: every E > 0 edge costs D, E = 0 edges are absent
  Graph g;
  g.n = 3;
  g.e = {0, 0.01f, 0, 0, 0, 0.01f, 0, 0, 0};  // 0 -> 1 -> 2, no direct 0 -> 2
  g.d = {0, 1, 1, 1, 0, 1, 1, 1, 0};
  const Plan r = plan(g, 2, custom(0.f));
  EXPECT_EQ(r.next, (std::vector<int>{1, 2, 2}));
  EXPECT_EQ(r.cost, (std::vector<float>{2, 1, 0}));
  // a larger lambda prefers the more probable detour
  Graph h;
  h.n = 3;
  h.e = {0, 0.9f, 0.1f, 0, 0, 0.9f, 0, 0, 0};
  h.d = {0, 1, 1.5f, 1, 0, 1, 1.5f, 1, 0};
  EXPECT_EQ(plan(h, 2, custom(0.f)).next[0], 2);
  EXPECT_EQ(plan(h, 2, custom(2.f)).next[0], 1);
  EXPECT_FLOAT_EQ(plan(h, 2, custom(2.f)).cost[0], 2.f - 4.f * std::log(0.9f));
}

TEST(SymbolicPlanners, SelfLoopsAreIgnored) {
  Rng rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 2 + int(rng.below(12));
    Graph a = random_graph(rng, n, false);
    Graph b = a;
    for (int i = 0; i < n; ++i) {
      a.e[i * n + i] = 0.f;
      b.e[i * n + i] = 1.f;
    }
    const int t = int(rng.below(uint32_t(n)));
    for (const PlanParams& p : {threshold(0.4f), custom(1.f), custom(1.f, PlannerKind::BellmanFord)}) {
      const Plan ra = plan(a, t, p), rb = plan(b, t, p);
      EXPECT_EQ(ra.next, rb.next);
      EXPECT_EQ(ra.cost, rb.cost);
    }
  }
}

TEST(SymbolicPlanners, ZeroCostEdgesNeverMakeLoops) {
  // several nodes at the same position joined by certain edges: zero-cost edges both ways
  Rng rng(11);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = 3 + int(rng.below(10));
    Graph g = random_graph(rng, n, false);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        if (i != j && (i % 3) == (j % 3)) {
          g.d[i * n + j] = 0.f;
          g.e[i * n + j] = 1.f;
        }
    const int t = int(rng.below(uint32_t(n)));
    for (const PlanParams& p : {threshold(0.5f), custom(1.f), custom(0.5f, PlannerKind::BellmanFord)}) {
      const Plan r = plan(g, t, p);
      const FloydWarshall fw(g, p);
      for (int s = 0; s < n; ++s) {
        if (r.next[s] == kNoNode) {
          EXPECT_EQ(fw.dist[s * n + t], kInf);
          continue;
        }
        std::vector<int> path(n);
        int len = 0;
        ErrorDetail e;
        ASSERT_EQ(extract_path(r.next.data(), n, s, t, path.data(), n, &len, &e), TP_OK) << e.text;
        path.resize(len);
        EXPECT_NEAR(path_cost(g, path, p), fw.dist[s * n + t], tol(fw.dist[s * n + t]));
      }
    }
  }
}

TEST(SymbolicPlanners, StrideLargerThanN) {
  // a 3-node graph stored in a 5-wide buffer (as a TopoMap stores it), padding garbage ignored
  Rng rng(1);
  const Graph g = random_graph(rng, 3, false);
  std::vector<float> e(25, 0.5f), d(25, -1.f);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      e[i * 5 + j] = g.e[i * 3 + j];
      d[i * 5 + j] = g.d[i * 3 + j];
    }
  PlanScratch scratch(5);
  int next[3];
  float cost[3];
  ASSERT_EQ(plan_symbolic(GraphView{3, 5, e.data(), d.data()}, 1, custom(1.f), scratch, next, cost, nullptr), TP_OK);
  const Plan ref = plan(g, 1, custom(1.f));
  EXPECT_EQ(std::vector<int>(next, next + 3), ref.next);
  EXPECT_EQ(std::vector<float>(cost, cost + 3), ref.cost);
}

TEST(SymbolicPlanners, BadInputsAreRejectedAndOutputsUntouched) {
  Rng rng(4);
  Graph g = random_graph(rng, 4, false);
  PlanScratch scratch(4), small(3);
  struct Case {
    const char* what;
    Status status;
    GraphView view;
    int target;
    PlanParams params;
    PlanScratch* scratch;
  };
  Graph nan_e = g, big_e = g, neg_e = g, nan_d = g, neg_d = g, inf_d = g;
  nan_e.e[5] = std::nanf("");
  big_e.e[6] = 1.5f;
  neg_e.e[7] = -0.25f;
  nan_d.d[1] = std::nanf("");
  neg_d.d[2] = -1.f;
  inf_d.d[3] = std::numeric_limits<float>::infinity();
  const Case cases[] = {
      {"null E", TP_ERR_NULL_ARGUMENT, GraphView{4, 4, nullptr, g.d.data()}, 0, threshold(0.5f), &scratch},
      {"null D", TP_ERR_NULL_ARGUMENT, GraphView{4, 4, g.e.data(), nullptr}, 0, threshold(0.5f), &scratch},
      {"n = 0", TP_ERR_INVALID_ARGUMENT, GraphView{0, 4, g.e.data(), g.d.data()}, 0, threshold(0.5f), &scratch},
      {"stride < n", TP_ERR_INVALID_ARGUMENT, GraphView{4, 3, g.e.data(), g.d.data()}, 0, threshold(0.5f), &scratch},
      {"target -1", TP_ERR_OUT_OF_RANGE, g.view(), -1, threshold(0.5f), &scratch},
      {"target n", TP_ERR_OUT_OF_RANGE, g.view(), 4, threshold(0.5f), &scratch},
      {"threshold < 0", TP_ERR_INVALID_ARGUMENT, g.view(), 0, threshold(-0.1f), &scratch},
      {"threshold > 1", TP_ERR_INVALID_ARGUMENT, g.view(), 0, threshold(1.1f), &scratch},
      {"threshold NaN", TP_ERR_INVALID_ARGUMENT, g.view(), 0, threshold(std::nanf("")), &scratch},
      {"lambda < 0", TP_ERR_INVALID_ARGUMENT, g.view(), 0, custom(-1.f), &scratch},
      {"lambda inf", TP_ERR_INVALID_ARGUMENT, g.view(), 0, custom(std::numeric_limits<float>::infinity()), &scratch},
      {"lambda NaN (BF)", TP_ERR_INVALID_ARGUMENT, g.view(), 0, custom(std::nanf(""), PlannerKind::BellmanFord), &scratch},
      {"unknown planner", TP_ERR_INVALID_ARGUMENT, g.view(), 0, PlanParams{PlannerKind(7), 0.5f, 1.f}, &scratch},
      {"scratch too small", TP_ERR_BUFFER_TOO_SMALL, g.view(), 0, threshold(0.5f), &small},
      {"E NaN", TP_ERR_NOT_FINITE, nan_e.view(), 0, custom(1.f), &scratch},
      {"E > 1", TP_ERR_PROBABILITY_RANGE, big_e.view(), 0, threshold(0.5f), &scratch},
      {"E < 0", TP_ERR_PROBABILITY_RANGE, neg_e.view(), 0, custom(1.f, PlannerKind::BellmanFord), &scratch},
      {"D NaN", TP_ERR_NOT_FINITE, nan_d.view(), 0, threshold(0.5f), &scratch},
      {"D inf", TP_ERR_NOT_FINITE, inf_d.view(), 0, threshold(0.5f), &scratch},
      {"D < 0", TP_ERR_INVALID_ARGUMENT, neg_d.view(), 0, custom(1.f), &scratch},
  };
  for (const Case& c : cases) {
    int next[4] = {-9, -9, -9, -9};
    float cost[4] = {-9, -9, -9, -9};
    ErrorDetail e;
    EXPECT_EQ(plan_symbolic(c.view, c.target, c.params, *c.scratch, next, cost, &e), c.status) << c.what;
    EXPECT_NE(e.text[0], '\0') << c.what;
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(next[i], -9) << c.what;
      EXPECT_EQ(cost[i], -9.f) << c.what;
    }
  }
  int next[4];
  EXPECT_EQ(plan_symbolic(g.view(), 0, threshold(0.5f), scratch, next, nullptr, nullptr), TP_ERR_NULL_ARGUMENT);
  float cost[4];
  EXPECT_EQ(plan_symbolic(g.view(), 0, threshold(0.5f), scratch, nullptr, cost, nullptr), TP_ERR_NULL_ARGUMENT);
}

TEST(ExtractPath, BrokenChainsLoopsAndSmallBuffers) {
  int path[8], len = -1;
  ErrorDetail e;
  const int chain[4] = {1, 2, 3, 3};  // 0 -> 1 -> 2 -> 3
  ASSERT_EQ(extract_path(chain, 4, 0, 3, path, 8, &len, &e), TP_OK);
  EXPECT_EQ(len, 4);
  EXPECT_EQ(extract_path(chain, 4, 0, 3, path, 3, &len, &e), TP_ERR_BUFFER_TOO_SMALL);
  EXPECT_EQ(len, 0);
  ASSERT_EQ(extract_path(chain, 4, 3, 3, path, 1, &len, &e), TP_OK);
  EXPECT_EQ(len, 1);
  const int loop[4] = {1, 2, 0, 3};  // 0 -> 1 -> 2 -> 0 ...
  EXPECT_EQ(extract_path(loop, 4, 0, 3, path, 8, &len, &e), TP_ERR_NO_PATH);
  EXPECT_NE(std::string(e.text).find("loop"), std::string::npos) << e.text;
  const int broken[4] = {1, kNoNode, 3, 3};
  EXPECT_EQ(extract_path(broken, 4, 0, 3, path, 8, &len, &e), TP_ERR_NO_PATH);
  const int wild[4] = {7, 2, 3, 3};
  EXPECT_EQ(extract_path(wild, 4, 0, 3, path, 8, &len, &e), TP_ERR_OUT_OF_RANGE);
  EXPECT_EQ(extract_path(chain, 4, 4, 3, path, 8, &len, &e), TP_ERR_OUT_OF_RANGE);
  EXPECT_EQ(extract_path(chain, 4, 0, -1, path, 8, &len, &e), TP_ERR_OUT_OF_RANGE);
  EXPECT_EQ(extract_path(nullptr, 4, 0, 3, path, 8, &len, &e), TP_ERR_NULL_ARGUMENT);
  EXPECT_EQ(extract_path(chain, 4, 0, 3, path, 8, nullptr, &e), TP_ERR_NULL_ARGUMENT);
  EXPECT_EQ(extract_path(chain, 0, 0, 0, path, 8, &len, &e), TP_ERR_INVALID_ARGUMENT);
  // a failure leaves the path buffer as it was
  int untouched[8] = {5, 5, 5, 5, 5, 5, 5, 5};
  EXPECT_EQ(extract_path(broken, 4, 0, 3, untouched, 8, &len, &e), TP_ERR_NO_PATH);
  for (int v : untouched) EXPECT_EQ(v, 5);
}

TEST(SymbolicPlanners, NamesRoundTrip) {
  for (PlannerKind p : {PlannerKind::Neural, PlannerKind::Threshold, PlannerKind::CustomCost, PlannerKind::BellmanFord}) {
    PlannerKind q = PlannerKind(9);
    ASSERT_TRUE(parse_planner_kind(planner_kind_name(p), &q));
    EXPECT_EQ(q, p);
  }
  PlannerKind q = PlannerKind::Threshold;
  EXPECT_FALSE(parse_planner_kind("dijkstra", &q));
  EXPECT_FALSE(parse_planner_kind(nullptr, &q));
  EXPECT_EQ(q, PlannerKind::Threshold);
}

TEST(SymbolicPlanners, RefusesTheNeuralKind) {
  Rng rng(3);
  const Graph g = random_graph(rng, 3, false);
  PlanScratch scratch(3);
  int next[3] = {7, 7, 7};
  float cost[3] = {7, 7, 7};
  ErrorDetail e;
  EXPECT_EQ(plan_symbolic(g.view(), 0, PlanParams{PlannerKind::Neural, 0.5f, 1.f}, scratch, next, cost, &e),
            TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(next[0], 7);
}

TEST(SymbolicPlanners, NoAllocationWhilePlanning) {
  if (!test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is unavailable under AddressSanitizer";
  Rng rng(8);
  const Graph g = random_graph(rng, 64, false);
  PlanScratch scratch(64);
  std::vector<int> next(64), path(64);
  std::vector<float> cost(64);
  ErrorDetail e;
  const long before = test::allocations();
  int len = 0;
  for (const PlanParams& p : {threshold(0.5f), custom(1.f), custom(1.f, PlannerKind::BellmanFord)}) {
    ASSERT_EQ(plan_symbolic(g.view(), 3, p, scratch, next.data(), cost.data(), &e), TP_OK);
    ASSERT_EQ(extract_path(next.data(), 64, 10, 3, path.data(), 64, &len, &e), TP_OK);
  }
  // a failing call allocates nothing either
  EXPECT_EQ(plan_symbolic(g.view(), 99, threshold(0.5f), scratch, next.data(), cost.data(), &e), TP_ERR_OUT_OF_RANGE);
  EXPECT_EQ(test::allocations(), before);
}

}  // namespace
}  // namespace tp
