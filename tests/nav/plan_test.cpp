// The one planning path (topoplan/nav/plan.h): the input rules, next hops, loop verdicts against
// a brute-force chain walk, fallbacks, path costs, the cache, failures that change nothing, and
// no allocation after create.
#include "topoplan/nav/plan.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "common/alloc_counter.h"
#include "models/model_test_util.h"

namespace tp {
namespace {

// A dense random graph: positions in a 10 m square, E with exact zeros, E* = E > 0.5.
struct Graph {
  int n = 0;
  std::vector<float> e, d, gt;
  GraphView view(bool with_truth = false) const {
    return GraphView{n, n, e.data(), d.data(), with_truth ? gt.data() : nullptr, nullptr, 0};
  }
};

Graph random_graph(Rng& rng, int n, float diagonal) {
  Graph g;
  g.n = n;
  g.e.assign(std::size_t(n) * n, 0.f);
  g.d.assign(std::size_t(n) * n, 0.f);
  g.gt.assign(std::size_t(n) * n, 0.f);
  std::vector<float> x(n), y(n);
  for (int i = 0; i < n; ++i) x[i] = rng.uniform(0.f, 10.f), y[i] = rng.uniform(0.f, 10.f);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float u = rng.uniform();
      const std::size_t k = std::size_t(i) * n + j;
      g.e[k] = i == j ? diagonal : u < 0.2f ? 0.f : rng.uniform();
      g.d[k] = std::hypot(x[i] - x[j], y[i] - y[j]);
      g.gt[k] = i == j ? diagonal : g.e[k] > 0.5f ? 1.f : 0.f;
    }
  return g;
}

// A small random planner network (probability input, or ground-truth adjacency input).
struct Model {
  test::WeightImage image;
  std::unique_ptr<PlannerGnn> gnn;
  std::unique_ptr<PlannerState> state;
};
void make_model(bool probabilities, bool adjacency, uint64_t seed, Model* m) {
  PlannerConfig c;
  c.N = 16;
  c.use_visual = false;
  c.K = 0;
  c.M = c.H = c.R = 16;
  c.steps = 2;
  c.input_probabilities = probabilities;
  c.input_adjacency = adjacency;
  ASSERT_TRUE(test::make_weights(c.spec(), seed, 0.5f, &m->image));
  ASSERT_EQ(PlannerGnn::load(m->image.file, &m->gnn, nullptr), TP_OK);
  ASSERT_EQ(PlannerState::create(*m->gnn, ExecOptions{GemmBackend::Eigen, 1}, &m->state, nullptr), TP_OK);
}

PlanOptions neural(LoopFallback fallback = LoopFallback::None) {
  PlanOptions o;
  o.planner = PlannerKind::Neural;
  o.fallback = fallback;
  o.lambda = 2.f;
  return o;
}

// Where the chain of `hops` from i ends, walking at most n steps (the reference).
ChainEnd brute_end(const int* hops, int n, int i, int target) {
  for (int step = 0; step <= n; ++step) {
    if (i == target) return ChainEnd::Target;
    if (i == kNoNode) return ChainEnd::NoPath;
    i = hops[i];
  }
  return ChainEnd::Loop;
}

TEST(PlanInputs, TheDiagonalIsReadAsZero) {
  Model m;
  make_model(true, true, 3, &m);
  Rng rng(1);
  const Graph ones = random_graph(rng, 9, 1.f);
  Graph zeros = ones;
  for (int i = 0; i < 9; ++i) zeros.e[std::size_t(i) * 9 + i] = zeros.gt[std::size_t(i) * 9 + i] = 0.f;
  std::vector<float> p1(81), a1(81), d1(81), p0(81), a0(81), d0(81);
  PlannerInput in1, in0;
  ASSERT_EQ(pack_planner_input(m.gnn->config(), ones.view(true), 4, true, p1.data(), a1.data(), d1.data(), &in1, nullptr),
            TP_OK);
  ASSERT_EQ(pack_planner_input(m.gnn->config(), zeros.view(true), 4, true, p0.data(), a0.data(), d0.data(), &in0, nullptr),
            TP_OK);
  EXPECT_EQ(p1, p0);
  EXPECT_EQ(a1, a0);
  EXPECT_EQ(p1, zeros.e);
  EXPECT_EQ(in1.probabilities, p1.data());
  EXPECT_EQ(in1.adjacency, a1.data());
  // a mod-drop model deployed on E: no adjacency (zeros)
  ASSERT_EQ(pack_planner_input(m.gnn->config(), ones.view(true), 4, false, p1.data(), a1.data(), d1.data(), &in1, nullptr),
            TP_OK);
  EXPECT_EQ(in1.adjacency, nullptr);
  // and the plans agree
  std::unique_ptr<Planner> a, b;
  ASSERT_EQ(Planner::create(9, m.gnn.get(), m.state.get(), &a, nullptr), TP_OK);
  ASSERT_EQ(Planner::create(9, m.gnn.get(), m.state.get(), &b, nullptr), TP_OK);
  ASSERT_EQ(a->plan(ones.view(), PlanKey{}, 4, neural(), nullptr), TP_OK);
  ASSERT_EQ(b->plan(zeros.view(), PlanKey{}, 4, neural(), nullptr), TP_OK);
  EXPECT_EQ(0, std::memcmp(a->probabilities(), b->probabilities(), sizeof(float) * 81));
}

TEST(PlanInputs, AModelWhoseInputTheCallerLacksIsRefused) {
  Model gt;
  make_model(false, true, 4, &gt);
  Rng rng(2);
  const Graph g = random_graph(rng, 7, 0.f);
  std::unique_ptr<Planner> p;
  ASSERT_EQ(Planner::create(7, gt.gnn.get(), gt.state.get(), &p, nullptr), TP_OK);
  ErrorDetail e;
  EXPECT_EQ(p->plan(g.view(), PlanKey{}, 2, neural(), &e), TP_ERR_MODEL_INPUT);
  EXPECT_NE(std::strstr(e.text, "ground-truth adjacency only"), nullptr) << e.text;
  PlanOptions o = neural();
  o.use_ground_truth = true;
  EXPECT_EQ(p->plan(g.view(false), PlanKey{}, 2, o, &e), TP_ERR_MODEL_INPUT);  // no E* in the view
  EXPECT_FALSE(p->has_plan());
  EXPECT_EQ(p->plan(g.view(true), PlanKey{}, 2, o, &e), TP_OK) << e.text;
  // ground truth asked of a model without an adjacency input
  Model probs;
  make_model(true, false, 5, &probs);
  ASSERT_EQ(Planner::create(7, probs.gnn.get(), probs.state.get(), &p, nullptr), TP_OK);
  EXPECT_EQ(p->plan(g.view(true), PlanKey{}, 2, o, &e), TP_ERR_INVALID_ARGUMENT);
}

TEST(PlanNextHops, ArgmaxAndSampleRules) {
  const float row[5] = {0.1f, 0.4f, 0.4f, 0.1f, 0.0f};
  EXPECT_EQ(next_hop_argmax(row, 5), 1);  // ties: lowest index
  EXPECT_EQ(next_hop_sample(row, 5, 0.0f), 0);
  EXPECT_EQ(next_hop_sample(row, 5, 0.49f), 1);
  EXPECT_EQ(next_hop_sample(row, 5, 0.51f), 2);
  EXPECT_EQ(next_hop_sample(row, 5, 0.95f), 3);
  // a draw that rounding leaves past the mass takes the last node with mass, not node 4
  EXPECT_EQ(next_hop_sample(row, 5, 1.0f), 3);
}

TEST(PlanLoops, VerdictsMatchABruteForceWalkAndFallbacksNeverLoop) {
  Model m;
  make_model(true, false, 6, &m);
  Rng rng(7);
  int loops = 0, nodes = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int n = 4 + int(rng.below(13));
    const Graph g = random_graph(rng, n, 1.f);
    const int target = int(rng.below(uint32_t(n)));
    std::unique_ptr<Planner> p;
    ASSERT_EQ(Planner::create(n, m.gnn.get(), m.state.get(), &p, nullptr), TP_OK);
    ASSERT_EQ(p->plan(g.view(), PlanKey{}, target, neural(LoopFallback::CustomCost), nullptr), TP_OK);
    // the symbolic fallback on its own, for its hops
    std::unique_ptr<Planner> cc;
    ASSERT_EQ(Planner::create(n, nullptr, nullptr, &cc, nullptr), TP_OK);
    PlanOptions co;
    co.planner = PlannerKind::CustomCost;
    co.lambda = 2.f;
    ASSERT_EQ(cc->plan(g.view(), PlanKey{}, target, co, nullptr), TP_OK);
    for (int i = 0; i < n; ++i) {
      const ChainEnd end = brute_end(p->next_hops(), n, i, target);
      ASSERT_EQ(p->chain_end(i), end) << "trial " << trial << " node " << i;
      // the argmax is the row's argmax, the target stays put
      EXPECT_EQ(p->next_hops()[i], i == target ? target : next_hop_argmax(p->probabilities() + i * n, n));
      const PlanDecision d = p->decision(i, nullptr);
      EXPECT_EQ(d.loop, end == ChainEnd::Loop);
      if (end == ChainEnd::Loop && cc->next_hops()[i] != kNoNode) {
        EXPECT_EQ(d.next, cc->next_hops()[i]);
        EXPECT_EQ(d.fallback_used, LoopFallback::CustomCost);
      } else {
        EXPECT_EQ(d.next, p->next_hops()[i]);
        EXPECT_EQ(d.fallback_used, LoopFallback::None);
      }
      // following decisions from a node the fallback can serve always arrives
      std::vector<int> path(static_cast<std::size_t>(n));
      int len = 0;
      ChainEnd pend;
      ASSERT_EQ(p->path(i, path.data(), n, &len, &pend, nullptr, nullptr, nullptr), TP_OK);
      if (cc->chain_end(i) == ChainEnd::Target) {
        EXPECT_EQ(pend, ChainEnd::Target) << "trial " << trial << " node " << i;
      }
      loops += end == ChainEnd::Loop;
      ++nodes;
    }
  }
  // random weights loop often: the test saw both verdicts
  EXPECT_GT(loops, 0);
  EXPECT_LT(loops, nodes);
}

TEST(PlanPaths, ASymbolicPathCostsItsPlannersCostToTheBit) {
  Rng rng(8);
  for (PlannerKind k : {PlannerKind::Threshold, PlannerKind::CustomCost, PlannerKind::BellmanFord}) {
    for (int trial = 0; trial < 20; ++trial) {
      const int n = 3 + int(rng.below(20));
      const Graph g = random_graph(rng, n, 1.f);
      const int target = int(rng.below(uint32_t(n)));
      std::unique_ptr<Planner> p;
      ASSERT_EQ(Planner::create(n, nullptr, nullptr, &p, nullptr), TP_OK);
      PlanOptions o;
      o.planner = k;
      o.threshold = 0.3f;
      o.lambda = 1.5f;
      ASSERT_EQ(p->plan(g.view(), PlanKey{}, target, o, nullptr), TP_OK);
      for (int s = 0; s < n; ++s) {
        std::vector<int> path(static_cast<std::size_t>(n));
        int len = 0;
        ChainEnd end;
        float metres = -1, cost = -1;
        ASSERT_EQ(p->path(s, path.data(), n, &len, &end, &metres, &cost, nullptr), TP_OK);
        if (p->next_hops()[s] == kNoNode) {
          EXPECT_EQ(end, ChainEnd::NoPath);
          EXPECT_EQ(cost, kInfiniteCost);
          continue;
        }
        ASSERT_EQ(end, ChainEnd::Target);
        EXPECT_EQ(cost, p->costs()[s]) << planner_kind_name(k) << " from " << s;  // bitwise
        if (k == PlannerKind::Threshold) {
          EXPECT_EQ(metres, cost);
        }
        float m = 0;
        for (int h = len - 1; h >= 1; --h) m = g.d[std::size_t(path[h - 1]) * n + path[h]] + m;
        EXPECT_EQ(metres, m);
      }
    }
  }
}

TEST(PlanCache, OnePlanPerKeyTargetAndOptions) {
  Model m;
  make_model(true, false, 9, &m);
  Rng rng(10);
  const Graph g = random_graph(rng, 8, 0.f);
  std::unique_ptr<Planner> p;
  ASSERT_EQ(Planner::create(8, m.gnn.get(), m.state.get(), &p, nullptr), TP_OK);
  PlanKey key{42, 1, true};
  ASSERT_EQ(p->plan(g.view(), key, 3, neural(), nullptr), TP_OK);
  ASSERT_EQ(p->plan(g.view(), key, 3, neural(), nullptr), TP_OK);
  EXPECT_EQ(p->plans_computed(), 1);
  key.version = 2;  // the map changed
  ASSERT_EQ(p->plan(g.view(), key, 3, neural(), nullptr), TP_OK);
  EXPECT_EQ(p->plans_computed(), 2);
  ASSERT_EQ(p->plan(g.view(), key, 4, neural(), nullptr), TP_OK);  // another target
  EXPECT_EQ(p->plans_computed(), 3);
  ASSERT_EQ(p->plan(g.view(), key, 4, neural(LoopFallback::Threshold), nullptr), TP_OK);  // other options
  EXPECT_EQ(p->plans_computed(), 4);
  ASSERT_EQ(p->plan(g.view(), PlanKey{}, 4, neural(LoopFallback::Threshold), nullptr), TP_OK);  // not cacheable
  ASSERT_EQ(p->plan(g.view(), PlanKey{}, 4, neural(LoopFallback::Threshold), nullptr), TP_OK);
  EXPECT_EQ(p->plans_computed(), 6);
}

TEST(PlanErrors, BadInputChangesNothing) {
  Model m;
  make_model(true, false, 11, &m);
  Rng rng(12);
  const Graph g = random_graph(rng, 8, 0.f);
  std::unique_ptr<Planner> p;
  ASSERT_EQ(Planner::create(8, m.gnn.get(), m.state.get(), &p, nullptr), TP_OK);
  ASSERT_EQ(p->plan(g.view(), PlanKey{}, 3, neural(), nullptr), TP_OK);
  std::vector<float> before(p->probabilities(), p->probabilities() + 64);
  std::vector<int> hops(p->next_hops(), p->next_hops() + 8);
  struct Case {
    const char* what;
    Graph graph;
    int target;
    PlanOptions options;
    Status status;
  };
  Graph nan_e = g, big_e = g, neg_d = g, inf_d = g;
  nan_e.e[5] = std::nanf("");
  big_e.e[9] = 1.5f;
  neg_d.d[10] = -1.f;
  inf_d.d[11] = INFINITY;
  PlanOptions bad_kind = neural(), bad_fb = neural(), bad_lambda = neural(LoopFallback::CustomCost);
  bad_kind.planner = PlannerKind(9);
  bad_fb.fallback = LoopFallback(17);
  bad_lambda.lambda = -1.f;
  PlanOptions sampled_symbolic;
  sampled_symbolic.planner = PlannerKind::CustomCost;
  sampled_symbolic.sample = true;
  const std::vector<Case> cases = {
      {"E NaN", nan_e, 3, neural(), TP_ERR_NOT_FINITE},
      {"E > 1", big_e, 3, neural(), TP_ERR_PROBABILITY_RANGE},
      {"D < 0", neg_d, 3, neural(), TP_ERR_INVALID_ARGUMENT},
      {"D inf", inf_d, 3, neural(), TP_ERR_NOT_FINITE},
      {"target", g, 8, neural(), TP_ERR_OUT_OF_RANGE},
      {"target -1", g, -1, neural(), TP_ERR_OUT_OF_RANGE},
      {"planner kind", g, 3, bad_kind, TP_ERR_INVALID_ARGUMENT},
      {"fallback kind", g, 3, bad_fb, TP_ERR_INVALID_ARGUMENT},
      {"lambda of the fallback", g, 3, bad_lambda, TP_ERR_INVALID_ARGUMENT},
      {"sampling a symbolic plan", g, 3, sampled_symbolic, TP_ERR_INVALID_ARGUMENT},
  };
  for (const Case& c : cases) {
    ErrorDetail e;
    EXPECT_EQ(p->plan(c.graph.view(), PlanKey{}, c.target, c.options, &e), c.status) << c.what;
    EXPECT_NE(e.text[0], '\0') << c.what;
    ASSERT_TRUE(p->has_plan()) << c.what;
    EXPECT_EQ(p->target(), 3) << c.what;
    EXPECT_EQ(0, std::memcmp(p->probabilities(), before.data(), sizeof(float) * 64)) << c.what;
    EXPECT_EQ(std::vector<int>(p->next_hops(), p->next_hops() + 8), hops) << c.what;
  }
  // a graph larger than the planner
  const Graph big = random_graph(rng, 9, 0.f);
  EXPECT_EQ(p->plan(big.view(), PlanKey{}, 0, neural(), nullptr), TP_ERR_CAPACITY);
  // create
  std::unique_ptr<Planner> q;
  EXPECT_EQ(Planner::create(0, nullptr, nullptr, &q, nullptr), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(Planner::create(17, m.gnn.get(), m.state.get(), &q, nullptr), TP_ERR_CAPACITY);
  EXPECT_EQ(Planner::create(8, m.gnn.get(), nullptr, &q, nullptr), TP_ERR_NULL_ARGUMENT);
  std::vector<uint8_t> small(Planner::bytes(8) + 64);
  void* aligned = reinterpret_cast<void*>((reinterpret_cast<uintptr_t>(small.data()) + 63) & ~uintptr_t(63));
  EXPECT_EQ(Planner::create_in(8, nullptr, nullptr, aligned, Planner::bytes(8) - 1, &q, nullptr), TP_ERR_BUFFER_TOO_SMALL);
  EXPECT_EQ(Planner::create_in(8, nullptr, nullptr, static_cast<uint8_t*>(aligned) + 4, Planner::bytes(8), &q, nullptr),
            TP_ERR_MISALIGNED);
  EXPECT_EQ(Planner::create_in(8, nullptr, nullptr, aligned, Planner::bytes(8), &q, nullptr), TP_OK);
}

TEST(PlanSampling, SeededAndOnlyWhereAsked) {
  Model m;
  make_model(true, false, 13, &m);
  Rng rng(14);
  const Graph g = random_graph(rng, 12, 0.f);
  std::unique_ptr<Planner> p;
  ASSERT_EQ(Planner::create(12, m.gnn.get(), m.state.get(), &p, nullptr), TP_OK);
  PlanOptions o = neural(LoopFallback::Sample);
  ASSERT_EQ(p->plan(g.view(), PlanKey{}, 0, o, nullptr), TP_OK);
  for (int i = 1; i < 12; ++i) {
    Rng a(99), b(99);
    const PlanDecision da = p->decision(i, &a), db = p->decision(i, &b);
    EXPECT_EQ(da.next, db.next);
    if (p->chain_end(i) == ChainEnd::Target) {
      EXPECT_EQ(da.next, p->next_hops()[i]);  // the chain reaches: no draw
      EXPECT_EQ(da.fallback_used, LoopFallback::None);
    } else {
      Rng c(99);
      EXPECT_EQ(da.next, next_hop_sample(p->probabilities() + i * 12, 12, c.uniform()));
      EXPECT_EQ(da.fallback_used, LoopFallback::Sample);
    }
  }
}

TEST(PlanMemory, NothingIsAllocatedAfterCreate) {
  if (!test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is unavailable under AddressSanitizer";
  Model m;
  make_model(true, false, 15, &m);
  Rng rng(16);
  const Graph g = random_graph(rng, 16, 1.f);
  std::unique_ptr<Planner> p;
  ASSERT_EQ(Planner::create(16, m.gnn.get(), m.state.get(), &p, nullptr), TP_OK);
  std::vector<int> path(16);
  const long before = test::allocations();
  for (int t = 0; t < 16; ++t) {
    ASSERT_EQ(p->plan(g.view(), PlanKey{}, t, neural(LoopFallback::BellmanFord), nullptr), TP_OK);
    Rng r(1);
    PlanDecision d;
    int len = 0;
    for (int i = 0; i < 16; ++i) {
      ASSERT_EQ(p->decide(i, &r, &d, nullptr), TP_OK);
      ASSERT_EQ(p->path(i, path.data(), 16, &len, nullptr, nullptr, nullptr, nullptr), TP_OK);
    }
  }
  EXPECT_EQ(test::allocations(), before);
}

}  // namespace
}  // namespace tp
