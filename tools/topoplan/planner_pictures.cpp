// eval-planner's map pictures (planner_pictures.h).
#include "planner_pictures.h"

#include <cstdio>

#include "viz/draw.h"
#include "viz/plan_draw.h"

namespace tp::cli {

namespace {

// path colours (BGR): the truth, then one per method in report order
const cv::Scalar kTruth{0, 170, 0};
const cv::Scalar kMethodColours[] = {{200, 0, 200}, {0, 140, 255}, {160, 160, 0}, {40, 40, 160}, {120, 120, 120}};

// the walk's outcome, with the number of its hops on no true edge (a hop a robot cannot drive)
std::string outcome(const std::vector<int>& walk, int target, const std::vector<float>& adj, int n) {
  const int untrue = viz::untrue_hops(walk, adj.data(), n);
  std::string s = viz::walk_outcome(walk, target);
  if (untrue > 0) s += ", " + std::to_string(untrue) + " on no true edge";
  return s;
}

}  // namespace

Status write_plan_pictures(const std::string& out_dir, const std::vector<train::PlanGraph>& graphs,
                           const std::vector<train::Method>& methods, int count, std::string* markdown,
                           ErrorDetail* detail) {
  if (count <= 0 || graphs.empty()) return TP_OK;
  const int pictures = count < int(graphs.size()) ? count : int(graphs.size());
  std::string md =
      "\n## Maps\n\nThe first test graphs, each with its longest true path: true edges E* in dark gray, edge "
      "probabilities E as blue opacity, the true path (Dijkstra on E*) in green and each planner's walk of "
      "next hops; a red cross marks a hop on no true edge.\n\n";
  for (int k = 0; k < pictures; ++k) {
    const train::PlanGraph& pg = graphs[std::size_t(k)];
    const int n = pg.graph.n;
    const train::GraphTruth& t = pg.truth;
    int source = 0, target = 0, best = -1;
    for (int tt = 0; tt < n; ++tt)
      for (int s = 0; s < n; ++s) {
        const int h = t.hops[std::size_t(tt) * n + s];
        if (h > best) best = h, source = s, target = tt;
      }
    viz::PlanPicture pic;
    pic.n = n;
    pic.positions = pg.graph.positions.data();
    pic.probabilities = pg.graph.edge_probabilities.data();
    pic.ground_truth = t.adj.data();
    pic.source = source;
    pic.target = target;
    char title[160];
    const std::string name = pg.graph.name.empty() ? "graph " + std::to_string(k) : pg.graph.name;
    std::snprintf(title, sizeof title, "%s: %d nodes, node %d to node %d", name.c_str(), n, source, target);
    pic.title = title;
    std::vector<int> truth(t.next.begin() + std::ptrdiff_t(target) * n, t.next.begin() + std::ptrdiff_t(target + 1) * n);
    const std::vector<int> true_walk = viz::follow_next_hops(truth.data(), n, source, target);
    pic.paths.push_back({"true path", true_walk, viz::walk_outcome(true_walk, target), kTruth});
    std::string lines;
    int colour = 0;
    for (const train::Method& m : methods) {
      if (m.options.use_ground_truth || m.plans.size() != graphs.size()) continue;
      const train::GraphPlans& plans = m.plans[std::size_t(k)];
      if (plans.n != n || colour >= int(sizeof kMethodColours / sizeof kMethodColours[0])) continue;
      const std::vector<int> walk = viz::follow_next_hops(plans.pred.data() + std::size_t(target) * n, n, source, target);
      const std::string label = m.name + (m.param.empty() ? "" : " " + m.param);
      const std::string how = outcome(walk, target, t.adj, n);
      pic.paths.push_back({label, walk, how, kMethodColours[colour++]});
      lines += "- " + label + ": " + how + "\n";
    }
    const std::string file = "map_" + std::to_string(k) + ".png";
    TP_RETURN_IF_ERROR(viz::write_image(out_dir + "/" + file, viz::draw_plan_picture(pic, 860), detail));
    md += "### " + std::string(title) + "\n\n![" + name + "](" + file + ")\n\n- true path: " +
          viz::walk_outcome(true_walk, target) + "\n" + lines + "\n";
  }
  *markdown += md;
  return TP_OK;
}

}  // namespace tp::cli
