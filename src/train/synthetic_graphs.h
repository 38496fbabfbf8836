// Synthetic planning graphs (no simulator): the sanity check of the paper's Table 2b and a first
// uncertain-graph benchmark.
//
// World: a side x side square (10 m) crossed by axis-aligned walls: `long_walls` walls spanning
// the square (vertical or horizontal, position uniform in the middle 60 %), each with 1-2 door
// gaps of 0.9-1.3 m, plus `stubs` short free-standing segments (0.6-2 m).
// Nodes: n uniform in [n_min, n_max], positions uniform in the square, at least 0.15 m from any
// wall; resampled (20 node draws per wall layout, up to 50 layouts) until the ground-truth
// graph is connected; a graph still disconnected after that is returned as it is (about 1 in
// 20,000 with the defaults; gen-graphs reports the connected fraction).
// E* (ground truth): i ~ j iff |p_i - p_j| < max_range and the segment crosses no wall.
// D: Euclidean. Labels: Dijkstra next hop on (E*, D), ties to the lowest index.
//
// Uncertain E, symmetric, E_ii = 0: the structured noise model of sim/edge_noise.h (shared with
// the maps the simulator builds), with c = clearance of segment ij to the nearest wall end
// point, i.e. door edges and stub ends, d = |p_i - p_j|, r = max_range, sigma = noise; one draw
// per pair i < j in row order. Symbolic search on E sees a door-grazing blocked edge and a long
// true edge alike; a learner that sees E with D and the graph's context can tell more.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "data/graph.h"
#include "topoplan/core/rng.h"

namespace tp::train {

struct SynthConfig {
  int n_min = 12;
  int n_max = 32;
  float side = 10.f;
  float max_range = 4.f;
  int long_walls = 3;
  int stubs = 2;
  float noise = 0.08f;
};

struct Wall {
  float x0, y0, x1, y1;
};

// Generates one graph (positions, E, E*; metadata: walls, seed). Deterministic in `seed`.
data::Graph generate_graph(const SynthConfig& config, uint64_t seed, std::vector<Wall>* walls_out = nullptr);

// True if segment a-b intersects wall w (touching counts).
bool segment_hits_wall(float ax, float ay, float bx, float by, const Wall& w);

// Ground truth derived from E* and D for every target: next hop, hop count and cost of the
// Dijkstra path (ties to the lowest index). Unreachable: next = -1, hops = -1, cost = inf.
struct GraphTruth {
  int n = 0;
  std::vector<float> dist;  // n x n
  std::vector<float> adj;   // n x n, E*
  std::vector<int> next;    // [t * n + i]
  std::vector<int> hops;    // [t * n + i]
  std::vector<float> cost;  // [t * n + i]
};
GraphTruth compute_truth(const data::Graph& graph);

// A graph prepared for training and evaluation.
struct PlanGraph {
  data::Graph graph;
  GraphTruth truth;
  std::vector<float> dist;  // n x n (same as truth.dist)
};
std::vector<PlanGraph> prepare_graphs(std::vector<data::Graph> graphs);

// Per-node loss weights by hop count (class balancing over path lengths): weight(h) =
// min(clip, 1 / (freq(h) * H)) where freq is the fraction of (node, target) pairs of the
// training set at h hops and H the number of distinct h >= 1; so a uniform histogram gives 1.
// Index h (0 .. size-1); the target itself and unreachable nodes get 0.
std::vector<float> hop_weights(const std::vector<PlanGraph>& train, float clip = 1000.f);

}  // namespace tp::train
