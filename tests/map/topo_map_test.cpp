// TopoMap (src/map/topo_map.cpp): insertion with the eq. 7 kernel replacement checked against a
// direct evaluation, distances, queries, and every bad input leaving the map bit-identical.
#include "topoplan/map/topo_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "common/alloc_counter.h"
#include "topoplan/core/rng.h"

namespace tp {
namespace {

const float kNaN = std::numeric_limits<float>::quiet_NaN();
const float kInf = std::numeric_limits<float>::infinity();

// Full observable state through the public accessors (independent of same_state()).
struct Snapshot {
  int size;
  uint64_t version;
  float sigma;
  std::vector<float> poses, features, probs, dists;
  explicit Snapshot(const TopoMap& m)
      : size(m.size()), version(m.version()), sigma(m.kernel_sigma()),
        features(m.features(), m.features() + std::size_t(m.capacity()) * m.feature_dim()),
        probs(m.probabilities(), m.probabilities() + std::size_t(m.capacity()) * m.capacity()),
        dists(m.distances(), m.distances() + std::size_t(m.capacity()) * m.capacity()) {
    for (int i = 0; i < m.capacity(); ++i) {
      poses.push_back(m.pose(i).x);
      poses.push_back(m.pose(i).y);
      poses.push_back(m.pose(i).heading);
    }
  }
  bool operator==(const Snapshot& o) const {
    auto same = [](const std::vector<float>& a, const std::vector<float>& b) {
      return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * 4) == 0);
    };
    return size == o.size && version == o.version && std::memcmp(&sigma, &o.sigma, 4) == 0 &&
           same(poses, o.poses) && same(features, o.features) && same(probs, o.probs) &&
           same(dists, o.dists);
  }
};

// Direct evaluation of eq. 7 in double: S_i = sum_j exp(-|L_i - L_j|^2 / (2 sigma^2)); the most
// redundant node is argmax_i S_i (argmin_i for the paper's literal rule); first index on ties.
int direct_eq7(const std::vector<NodePose>& nodes, double sigma, bool literal_argmin = false) {
  int best = -1;
  double best_score = 0;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    double s = 0;
    for (std::size_t j = 0; j < nodes.size(); ++j) {
      const double dx = double(nodes[i].x) - double(nodes[j].x);
      const double dy = double(nodes[i].y) - double(nodes[j].y);
      s += std::exp(-(dx * dx + dy * dy) / (2.0 * sigma * sigma));
    }
    if (best < 0 || (literal_argmin ? s < best_score : s > best_score)) {
      best = int(i);
      best_score = s;
    }
  }
  return best;
}

NodePose random_pose(Rng& rng, float extent = 10.f) {
  return NodePose{rng.uniform(0.f, extent), rng.uniform(0.f, extent), rng.uniform(-3.f, 3.f)};
}

std::vector<float> random_feature(Rng& rng, int k) {
  std::vector<float> f(static_cast<std::size_t>(k), 0.f);
  for (auto& v : f) v = rng.normal();
  return f;
}

// A link function with a recognisable output: E[new][j] = (j + 1) / 100, E[j][new] = (j + 1) / 50.
Status test_link(const NodePose&, const float*, const TopoMap& map, int, float* to, float* from) {
  for (int j = 0; j < map.size(); ++j) {
    to[j] = float(j + 1) / 100.f;
    from[j] = float(j + 1) / 50.f;
  }
  return TP_OK;
}

TopoMap filled_map(Rng& rng, int capacity, int k, int n) {
  TopoMap m(capacity, k, 1.5f);
  for (int i = 0; i < n; ++i) {
    const auto f = random_feature(rng, k);
    int slot = -1;
    EXPECT_EQ(m.insert(random_pose(rng), k ? f.data() : nullptr, test_link, &slot, nullptr), TP_OK);
  }
  for (int i = 0; i < m.size(); ++i) {
    for (int j = 0; j < m.size(); ++j) {
      if (i != j) {
        EXPECT_EQ(m.set_edge(i, j, rng.uniform(), false, nullptr), TP_OK);
      }
    }
  }
  return m;
}

TEST(TopoMap, ConfigChecks) {
  ErrorDetail e;
  EXPECT_EQ(TopoMap::check_config(32, 64, 1.f, &e), TP_OK);
  EXPECT_EQ(TopoMap::check_config(0, 64, 1.f, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(TopoMap::check_config(TopoMap::kMaxCapacity + 1, 0, 1.f, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(TopoMap::check_config(8, -1, 1.f, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(TopoMap::check_config(8, 0, 0.f, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(TopoMap::check_config(8, 0, kNaN, &e), TP_ERR_INVALID_ARGUMENT);
  const TopoMap m(8, 3, 2.f);
  EXPECT_EQ(m.capacity(), 8);
  EXPECT_EQ(m.feature_dim(), 3);
  EXPECT_EQ(m.size(), 0);
  EXPECT_EQ(m.kernel_sigma(), 2.f);
}

TEST(TopoMap, InsertBelowCapacityAppendsAndFillsRows) {
  TopoMap m(6, 2, 1.f);
  Rng rng(1);
  std::vector<NodePose> poses;
  for (int i = 0; i < 4; ++i) {
    const NodePose p = random_pose(rng);
    const float f[2] = {float(i), -float(i)};
    const uint64_t v = m.version();
    int slot = -1;
    ASSERT_EQ(m.insert(p, f, test_link, &slot, nullptr), TP_OK);
    EXPECT_EQ(slot, i);
    EXPECT_EQ(m.size(), i + 1);
    EXPECT_GT(m.version(), v);
    poses.push_back(p);
    EXPECT_EQ(m.feature(i)[0], float(i));
    EXPECT_EQ(m.feature(i)[1], -float(i));
    EXPECT_EQ(m.probability(i, i), 1.f);
    for (int j = 0; j < i; ++j) {
      EXPECT_FLOAT_EQ(m.probability(i, j), float(j + 1) / 100.f);
      EXPECT_FLOAT_EQ(m.probability(j, i), float(j + 1) / 50.f);
    }
  }
  // distances are Euclidean and symmetric, zero outside the nodes
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      if (i < 4 && j < 4) {
        const float dx = poses[i].x - poses[j].x, dy = poses[i].y - poses[j].y;
        EXPECT_FLOAT_EQ(m.distance(i, j), std::sqrt(dx * dx + dy * dy));
      } else {
        EXPECT_EQ(m.distance(i, j), 0.f);
        EXPECT_EQ(m.probability(i, j), 0.f);
      }
    }
  // no link: zeros
  int slot = -1;
  const float f[2] = {1, 1};
  ASSERT_EQ(m.insert(NodePose{1, 1, 0}, f, TopoMap::LinkFunction(), &slot, nullptr), TP_OK);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(m.probability(4, j), 0.f);
}

TEST(TopoMap, KernelReplacementMatchesDirectEq7) {
  Rng rng(42);
  for (int trial = 0; trial < 40; ++trial) {
    const int capacity = 2 + int(rng.below(30));
    const float sigma = rng.uniform(0.3f, 3.f);
    const bool literal = trial % 4 == 3;  // the paper's printed argmin, as an option
    TopoMap m(capacity, 0, sigma);
    if (literal) m.set_replacement_rule(TopoMap::KernelRule::PaperArgmin);
    std::vector<NodePose> nodes;
    for (int i = 0; i < capacity; ++i) {
      const NodePose p = random_pose(rng);
      int slot = -1;
      ASSERT_EQ(m.insert(p, nullptr, test_link, &slot, nullptr), TP_OK);
      nodes.push_back(p);
    }
    for (int step = 0; step < 30; ++step) {
      // sometimes next to an existing node (clearly redundant), sometimes far away
      NodePose p = random_pose(rng, step % 3 == 0 ? 30.f : 10.f);
      if (step % 4 == 1) {
        const NodePose& q = nodes[rng.below(uint32_t(capacity))];
        p = NodePose{q.x + 0.01f, q.y - 0.01f, 0};
      }
      std::vector<NodePose> all = nodes;
      all.push_back(p);
      const int r = direct_eq7(all, sigma, literal);
      const int expect = r == capacity ? -1 : r;
      // the scores the map reports agree with eq. 7 as well
      std::vector<float> scores(capacity + 1);
      m.redundancy_scores(&p, scores.data());
      for (int i = 0; i <= capacity; ++i) {
        double s = 0;
        for (int j = 0; j <= capacity; ++j) {
          const double dx = double(all[i].x) - all[j].x, dy = double(all[i].y) - all[j].y;
          s += std::exp(-(dx * dx + dy * dy) / (2.0 * sigma * sigma));
        }
        EXPECT_NEAR(scores[i], s, 1e-4 * s);
      }
      EXPECT_EQ(m.replacement_slot(p), expect);
      const Snapshot before(m);
      int slot = -7;
      ASSERT_EQ(m.insert(p, nullptr, test_link, &slot, nullptr), TP_OK);
      EXPECT_EQ(slot, expect) << "trial " << trial << " step " << step;
      EXPECT_EQ(m.size(), capacity);
      if (expect < 0) {
        EXPECT_TRUE(Snapshot(m) == before) << "a dropped node must not change the map";
        continue;
      }
      nodes[expect] = p;
      EXPECT_EQ(m.pose(expect).x, p.x);
      // the replaced slot's row and column come from the link, with the old slot's entry skipped
      for (int j = 0; j < capacity; ++j) {
        if (j == expect) continue;
        EXPECT_FLOAT_EQ(m.probability(expect, j), float(j + 1) / 100.f);
        EXPECT_FLOAT_EQ(m.probability(j, expect), float(j + 1) / 50.f);
        const float dx = p.x - nodes[j].x, dy = p.y - nodes[j].y;
        EXPECT_FLOAT_EQ(m.distance(expect, j), std::sqrt(dx * dx + dy * dy));
        EXPECT_EQ(m.distance(j, expect), m.distance(expect, j));
      }
      // entries not touching the slot are kept
      for (int i = 0; i < capacity; ++i) {
        for (int j = 0; j < capacity; ++j) {
          if (i != expect && j != expect) {
            EXPECT_EQ(m.probability(i, j), before.probs[std::size_t(i) * capacity + j]);
          }
        }
      }
    }
  }
}

TEST(TopoMap, KernelSigmaChangesTheChoice) {
  // nodes on a line at 0, 1, 3 and a new one at 10. sigma 0.1: every node is alone, all sums are
  // 1 in double and the tie goes to node 0; sigma 1: node 1 has the closest neighbours; sigma 50:
  // the kernel is nearly quadratic and the most central node (at 3, slot 2) wins. The literal
  // argmin drops the isolated new node instead.
  const std::vector<NodePose> all = {{0, 0, 0}, {1, 0, 0}, {3, 0, 0}, {10, 0, 0}};
  const std::pair<float, int> expected[] = {{0.1f, 0}, {1.f, 1}, {50.f, 2}};
  for (const auto& [sigma, slot] : expected) {
    TopoMap m(3, 0, sigma);
    for (int i = 0; i < 3; ++i) ASSERT_EQ(m.insert(all[i], nullptr, nullptr, nullptr, nullptr, nullptr), TP_OK);
    EXPECT_EQ(direct_eq7(all, sigma), slot) << sigma;
    EXPECT_EQ(m.replacement_slot(all[3]), slot) << sigma;
    m.set_replacement_rule(TopoMap::KernelRule::PaperArgmin);
    EXPECT_EQ(m.replacement_slot(all[3]), sigma < 1.f ? 0 : -1) << sigma;
  }
  TopoMap m(2, 0, 1.f);
  ErrorDetail e;
  const Snapshot before(m);
  EXPECT_EQ(m.set_kernel_sigma(0.f, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(m.set_kernel_sigma(-1.f, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(m.set_kernel_sigma(kNaN, &e), TP_ERR_NOT_FINITE);
  EXPECT_EQ(m.set_kernel_sigma(kInf, &e), TP_ERR_NOT_FINITE);
  EXPECT_TRUE(Snapshot(m) == before);
  EXPECT_EQ(m.set_kernel_sigma(2.5f, &e), TP_OK);
  EXPECT_EQ(m.kernel_sigma(), 2.5f);
}

TEST(TopoMap, LinkSeesTheMapBeforeTheChangeAndTheSkippedSlot) {
  Rng rng(3);
  TopoMap m(4, 0, 1.f);
  for (float x : {0.f, 0.1f, 5.f, 9.f}) ASSERT_EQ(m.insert(NodePose{x, 0, 0}, nullptr, nullptr, nullptr, nullptr, nullptr), TP_OK);
  // a node far away: 0 and 1 are the redundant pair, 1 is also nearer to the node at 5
  int seen_skip = -2, seen_size = -1;
  float seen_x0 = -1;
  const auto spy = [&](const NodePose&, const float*, const TopoMap& map, int skip,
                                        float* to, float* from) {
    seen_skip = skip;
    seen_size = map.size();
    seen_x0 = map.pose(0).x;
    for (int j = 0; j < map.size(); ++j) to[j] = from[j] = 0.5f;
    if (skip >= 0) to[skip] = from[skip] = 7.f;  // ignored: it is the replaced slot
    return TP_OK;
  };
  int slot = -1;
  ASSERT_EQ(m.insert(NodePose{20, 0, 0}, nullptr, spy, &slot, nullptr), TP_OK);
  EXPECT_EQ(slot, 1);
  EXPECT_EQ(seen_skip, 1);
  EXPECT_EQ(seen_size, 4);
  EXPECT_EQ(seen_x0, 0.f);
  EXPECT_EQ(m.pose(1).x, 20.f);
  EXPECT_EQ(m.probability(1, 1), 1.f);
  EXPECT_EQ(m.probability(1, 2), 0.5f);
  EXPECT_EQ(m.probability(0, 1), 0.5f);
  EXPECT_FLOAT_EQ(m.distance(0, 1), 20.f);
  // below capacity the skip is -1
  TopoMap small(3, 0, 1.f);
  ASSERT_EQ(small.insert(NodePose{0, 0, 0}, nullptr, spy, &slot, nullptr), TP_OK);
  EXPECT_EQ(seen_skip, -1);
  EXPECT_EQ(seen_size, 0);
  ASSERT_EQ(small.insert(NodePose{1, 0, 0}, nullptr, spy, &slot, nullptr), TP_OK);
  EXPECT_EQ(slot, 1);
  EXPECT_EQ(small.probability(1, 0), 0.5f);
}

TEST(TopoMap, FailingOrBadLinkLeavesTheMapUnchanged) {
  Rng rng(5);
  TopoMap m = filled_map(rng, 5, 3, 5);
  const Snapshot before(m);
  const TopoMap copy = m;
  const auto f = random_feature(rng, 3);
  ErrorDetail e;
  const auto failing = [](const NodePose&, const float*, const TopoMap&, int, float*, float*) {
    return TP_ERR_UNSUPPORTED;
  };
  EXPECT_EQ(m.insert(NodePose{50, 50, 0}, f.data(), failing, nullptr, &e), TP_ERR_UNSUPPORTED);
  EXPECT_NE(e.text[0], '\0');
  const auto nan_link = [](const NodePose&, const float*, const TopoMap& map, int skip, float* to,
                                            float* from) {
    for (int j = 0; j < map.size(); ++j) to[j] = from[j] = 0.5f;
    from[skip == 1 ? 2 : 1] = std::numeric_limits<float>::quiet_NaN();
    return TP_OK;
  };
  EXPECT_EQ(m.insert(NodePose{50, 50, 0}, f.data(), nan_link, nullptr, &e), TP_ERR_NOT_FINITE);
  const auto big_link = [](const NodePose&, const float*, const TopoMap& map, int skip, float* to,
                                            float* from) {
    for (int j = 0; j < map.size(); ++j) to[j] = from[j] = 0.5f;
    to[skip == 3 ? 4 : 3] = 1.01f;
    return TP_OK;
  };
  EXPECT_EQ(m.insert(NodePose{50, 50, 0}, f.data(), big_link, nullptr, &e), TP_ERR_PROBABILITY_RANGE);
  EXPECT_NE(std::string(e.text).find("E[new]"), std::string::npos) << e.text;
  EXPECT_TRUE(Snapshot(m) == before);
  EXPECT_TRUE(m.same_state(copy));
}

TEST(TopoMap, EveryBadInputLeavesTheMapBitIdentical) {
  Rng rng(6);
  TopoMap m = filled_map(rng, 6, 4, 5);
  const Snapshot before(m);
  const TopoMap copy = m;
  auto f = random_feature(rng, 4);
  auto bad_f = f;
  bad_f[2] = kNaN;
  auto inf_f = f;
  inf_f[0] = -kInf;
  const std::vector<float> to = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f}, bad_to = {0.1f, 0.2f, 1.3f, 0.4f, 0.5f},
                           nan_from = {0.1f, kNaN, 0.3f, 0.4f, 0.5f}, neg_from = {0.1f, 0.2f, 0.3f, -0.4f, 0.5f};
  std::vector<NodePose> poses(5);
  std::vector<float> probs(25, 0.5f), feats(20, 1.f);
  for (auto& p : poses) p = random_pose(rng);
  auto nan_poses = poses;
  nan_poses[3].heading = kNaN;
  auto bad_probs = probs;
  bad_probs[24] = 2.f;
  auto nan_probs = probs;
  nan_probs[7] = kNaN;
  auto nan_feats = feats;
  nan_feats[19] = kInf;
  std::vector<NodePose> many(7);
  std::vector<float> many_probs(49, 0.f), many_feats(28, 0.f);

  struct Case {
    const char* what;
    Status expect;
    std::function<Status(ErrorDetail*)> call;
  };
  const std::vector<Case> cases = {
      {"insert NaN x", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.insert(NodePose{kNaN, 0, 0}, f.data(), test_link, nullptr, e); }},
      {"insert inf y", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.insert(NodePose{0, kInf, 0}, f.data(), test_link, nullptr, e); }},
      {"insert NaN heading", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.insert(NodePose{0, 0, kNaN}, f.data(), test_link, nullptr, e); }},
      {"insert NaN feature", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.insert(NodePose{1, 1, 0}, bad_f.data(), test_link, nullptr, e); }},
      {"insert inf feature", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.insert(NodePose{1, 1, 0}, inf_f.data(), to.data(), to.data(), nullptr, e); }},
      {"insert null feature", TP_ERR_NULL_ARGUMENT, [&](ErrorDetail* e) { return m.insert(NodePose{1, 1, 0}, nullptr, test_link, nullptr, e); }},
      {"insert probs_to > 1", TP_ERR_PROBABILITY_RANGE, [&](ErrorDetail* e) { return m.insert(NodePose{1, 1, 0}, f.data(), bad_to.data(), to.data(), nullptr, e); }},
      {"insert probs_from NaN", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.insert(NodePose{1, 1, 0}, f.data(), to.data(), nan_from.data(), nullptr, e); }},
      {"insert probs_from < 0", TP_ERR_PROBABILITY_RANGE, [&](ErrorDetail* e) { return m.insert(NodePose{1, 1, 0}, f.data(), nullptr, neg_from.data(), nullptr, e); }},
      {"set_edge i = -1", TP_ERR_OUT_OF_RANGE, [&](ErrorDetail* e) { return m.set_edge(-1, 0, 0.5f, false, e); }},
      {"set_edge j = size", TP_ERR_OUT_OF_RANGE, [&](ErrorDetail* e) { return m.set_edge(0, 5, 0.5f, true, e); }},
      {"set_edge i = capacity", TP_ERR_OUT_OF_RANGE, [&](ErrorDetail* e) { return m.set_edge(6, 0, 0.5f, true, e); }},
      {"set_edge NaN", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.set_edge(0, 1, kNaN, true, e); }},
      {"set_edge inf", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.set_edge(0, 1, kInf, false, e); }},
      {"set_edge 1.5", TP_ERR_PROBABILITY_RANGE, [&](ErrorDetail* e) { return m.set_edge(0, 1, 1.5f, true, e); }},
      {"set_edge -0.1", TP_ERR_PROBABILITY_RANGE, [&](ErrorDetail* e) { return m.set_edge(2, 1, -0.1f, false, e); }},
      {"assign over capacity", TP_ERR_CAPACITY, [&](ErrorDetail* e) { return m.assign(7, many.data(), many_feats.data(), many_probs.data(), e); }},
      {"assign negative", TP_ERR_INVALID_ARGUMENT, [&](ErrorDetail* e) { return m.assign(-1, poses.data(), feats.data(), probs.data(), e); }},
      {"assign null poses", TP_ERR_NULL_ARGUMENT, [&](ErrorDetail* e) { return m.assign(5, nullptr, feats.data(), probs.data(), e); }},
      {"assign null probs", TP_ERR_NULL_ARGUMENT, [&](ErrorDetail* e) { return m.assign(5, poses.data(), feats.data(), nullptr, e); }},
      {"assign null features", TP_ERR_NULL_ARGUMENT, [&](ErrorDetail* e) { return m.assign(5, poses.data(), nullptr, probs.data(), e); }},
      {"assign NaN pose", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.assign(5, nan_poses.data(), feats.data(), probs.data(), e); }},
      {"assign E > 1", TP_ERR_PROBABILITY_RANGE, [&](ErrorDetail* e) { return m.assign(5, poses.data(), feats.data(), bad_probs.data(), e); }},
      {"assign E NaN", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.assign(5, poses.data(), feats.data(), nan_probs.data(), e); }},
      {"assign inf feature", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { return m.assign(5, poses.data(), nan_feats.data(), probs.data(), e); }},
      {"sigma 0", TP_ERR_INVALID_ARGUMENT, [&](ErrorDetail* e) { return m.set_kernel_sigma(0.f, e); }},
      {"nearest NaN", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { int n; return m.nearest_node(kNaN, 0, &n, e); }},
      {"nearest null", TP_ERR_NULL_ARGUMENT, [&](ErrorDetail* e) { return m.nearest_node(0, 0, nullptr, e); }},
      {"target null", TP_ERR_NULL_ARGUMENT, [&](ErrorDetail* e) { int n; return m.find_target(nullptr, 1, &n, nullptr, e); }},
      {"target count 0", TP_ERR_INVALID_ARGUMENT, [&](ErrorDetail* e) { int n; return m.find_target(f.data(), 0, &n, nullptr, e); }},
      {"target NaN", TP_ERR_NOT_FINITE, [&](ErrorDetail* e) { int n; return m.find_target(bad_f.data(), 1, &n, nullptr, e); }},
  };
  for (const auto& c : cases) {
    ErrorDetail e;
    EXPECT_EQ(c.call(&e), c.expect) << c.what;
    EXPECT_NE(e.text[0], '\0') << c.what << ": no detail message";
    EXPECT_TRUE(Snapshot(m) == before) << c.what << " changed the map";
    EXPECT_TRUE(m.same_state(copy)) << c.what;
  }
  // and a good call does change it (the snapshot can tell)
  ASSERT_EQ(m.set_edge(0, 1, 0.25f, false, nullptr), TP_OK);
  EXPECT_FALSE(Snapshot(m) == before);
  EXPECT_FALSE(m.same_state(copy));
}

TEST(TopoMap, SetEdgeAssignAndClear) {
  Rng rng(7);
  TopoMap m = filled_map(rng, 8, 0, 4);
  ASSERT_EQ(m.set_edge(1, 2, 0.75f, false, nullptr), TP_OK);
  EXPECT_EQ(m.probability(1, 2), 0.75f);
  EXPECT_NE(m.probability(2, 1), 0.75f);
  ASSERT_EQ(m.set_edge(3, 0, 1.f, true, nullptr), TP_OK);
  EXPECT_EQ(m.probability(3, 0), 1.f);
  EXPECT_EQ(m.probability(0, 3), 1.f);
  ASSERT_EQ(m.set_edge(2, 2, 0.f, true, nullptr), TP_OK);  // a self loop is allowed
  // assign replaces everything; rows past n are zero
  const std::vector<NodePose> poses = {{0, 0, 0}, {3, 4, 1}, {6, 8, 2}};
  std::vector<float> probs = {1, 0.5f, 0, 0.5f, 1, 0.25f, 0, 0.25f, 1};
  const uint64_t v = m.version();
  ASSERT_EQ(m.assign(3, poses.data(), nullptr, probs.data(), nullptr), TP_OK);
  EXPECT_GT(m.version(), v);
  EXPECT_EQ(m.size(), 3);
  EXPECT_FLOAT_EQ(m.distance(0, 1), 5.f);
  EXPECT_FLOAT_EQ(m.distance(2, 0), 10.f);
  EXPECT_EQ(m.probability(1, 2), 0.25f);
  for (int j = 0; j < 8; ++j) {
    EXPECT_EQ(m.probability(3, j), 0.f);
    EXPECT_EQ(m.distance(j, 3), 0.f);
  }
  EXPECT_EQ(m.pose(1).heading, 1.f);
  ASSERT_EQ(m.assign(0, nullptr, nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(m.size(), 0);
  ASSERT_EQ(m.assign(3, poses.data(), nullptr, probs.data(), nullptr), TP_OK);
  m.clear();
  EXPECT_EQ(m.size(), 0);
  EXPECT_EQ(m.probability(0, 1), 0.f);
  int node;
  EXPECT_EQ(m.nearest_node(0, 0, &node, nullptr), TP_ERR_EMPTY_MAP);
}

TEST(TopoMap, NearestNodeIsTheBruteForceMinimum) {
  Rng rng(8);
  TopoMap m = filled_map(rng, 20, 0, 20);
  for (int q = 0; q < 200; ++q) {
    const float x = rng.uniform(-2.f, 12.f), y = rng.uniform(-2.f, 12.f);
    int best = 0;
    double bd = 1e300;
    for (int i = 0; i < m.size(); ++i) {
      const double d = std::hypot(double(m.pose(i).x) - x, double(m.pose(i).y) - y);
      if (d < bd) {
        bd = d;
        best = i;
      }
    }
    int node = -1;
    ASSERT_EQ(m.nearest_node(x, y, &node, nullptr), TP_OK);
    EXPECT_EQ(node, best);
  }
  // ties: the lower index
  TopoMap t(3, 0, 1.f);
  for (float x : {-1.f, 1.f, 1.f}) ASSERT_EQ(t.insert(NodePose{x, 0, 0}, nullptr, nullptr, nullptr, nullptr, nullptr), TP_OK);
  int node = -1;
  ASSERT_EQ(t.nearest_node(0, 0, &node, nullptr), TP_OK);
  EXPECT_EQ(node, 0);
  ASSERT_EQ(t.nearest_node(1, 0, &node, nullptr), TP_OK);
  EXPECT_EQ(node, 1);
}

TEST(TopoMap, FindTargetByMeanCosineSimilarity) {
  Rng rng(9);
  const int k = 16;
  TopoMap m = filled_map(rng, 12, k, 12);
  for (int trial = 0; trial < 50; ++trial) {
    const int count = 1 + int(rng.below(4));
    std::vector<float> targets;
    for (int t = 0; t < count; ++t) {
      const auto f = random_feature(rng, k);
      targets.insert(targets.end(), f.begin(), f.end());
    }
    int best = -1;
    double best_sim = -2;
    for (int i = 0; i < m.size(); ++i) {
      double sum = 0;
      for (int t = 0; t < count; ++t) {
        double uv = 0, uu = 0, vv = 0;
        for (int c = 0; c < k; ++c) {
          uv += double(targets[t * k + c]) * m.feature(i)[c];
          uu += double(targets[t * k + c]) * targets[t * k + c];
          vv += double(m.feature(i)[c]) * m.feature(i)[c];
        }
        sum += uv / std::sqrt(uu * vv);
      }
      if (sum / count > best_sim) {
        best_sim = sum / count;
        best = i;
      }
    }
    int node = -1;
    float sim = 0;
    ASSERT_EQ(m.find_target(targets.data(), count, &node, &sim, nullptr), TP_OK);
    EXPECT_EQ(node, best);
    EXPECT_NEAR(sim, best_sim, 1e-5);
  }
  // a node's own feature (scaled) finds it with similarity 1
  std::vector<float> own(m.feature(7), m.feature(7) + k);
  for (auto& v : own) v *= 3.f;
  int node = -1;
  float sim = 0;
  ASSERT_EQ(m.find_target(own.data(), 1, &node, &sim, nullptr), TP_OK);
  EXPECT_EQ(node, 7);
  EXPECT_NEAR(sim, 1.f, 1e-6);
  // a zero target is similar to nothing: every mean is 0, the tie goes to node 0
  std::vector<float> zero(k, 0.f);
  ASSERT_EQ(m.find_target(zero.data(), 1, &node, &sim, nullptr), TP_OK);
  EXPECT_EQ(node, 0);
  EXPECT_EQ(sim, 0.f);
  // maps without features, empty maps
  TopoMap plain(4, 0, 1.f);
  ErrorDetail e;
  EXPECT_EQ(plain.find_target(zero.data(), 1, &node, &sim, &e), TP_ERR_UNSUPPORTED);
  TopoMap empty(4, k, 1.f);
  EXPECT_EQ(empty.find_target(own.data(), 1, &node, &sim, &e), TP_ERR_EMPTY_MAP);
}

TEST(TopoMap, NothingAllocatesAfterConstruction) {
  if (!test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is unavailable under AddressSanitizer";
  Rng rng(10);
  TopoMap m(32, 64, 1.f);
  std::vector<float> f(64), to(32, 0.5f), from(32, 0.25f), targets(3 * 64);
  for (auto& v : targets) v = rng.normal();
  const long before = test::allocations();
  for (int step = 0; step < 100; ++step) {
    for (auto& v : f) v = rng.normal();
    int slot = -1;
    ASSERT_EQ(m.insert(random_pose(rng), f.data(), to.data(), from.data(), &slot, nullptr), TP_OK);
    ASSERT_EQ(m.insert(random_pose(rng), f.data(), test_link, &slot, nullptr), TP_OK);
    ASSERT_EQ(m.set_edge(0, m.size() - 1, 0.5f, true, nullptr), TP_OK);
    int node = -1;
    ASSERT_EQ(m.nearest_node(3, 4, &node, nullptr), TP_OK);
    ASSERT_EQ(m.find_target(targets.data(), 3, &node, nullptr, nullptr), TP_OK);
    EXPECT_EQ(m.insert(NodePose{kNaN, 0, 0}, f.data(), to.data(), from.data(), &slot, nullptr), TP_ERR_NOT_FINITE);
  }
  EXPECT_EQ(test::allocations(), before);
  EXPECT_EQ(m.size(), 32);
}

}  // namespace
}  // namespace tp
