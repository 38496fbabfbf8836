// Planning on one graph as a picture (viz/plan_draw.h).
#include "viz/plan_draw.h"

#include "viz/draw.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace tp::viz {

std::vector<int> follow_next_hops(const int* next, int n, int source, int target) {
  std::vector<int> walk{source};
  std::vector<unsigned char> seen(std::size_t(std::max(n, 0)), 0);
  if (source < 0 || source >= n) return walk;
  seen[std::size_t(source)] = 1;
  int u = source;
  for (int hop = 0; hop < n && u != target; ++hop) {
    const int v = next[u];
    if (v < 0 || v >= n) break;  // dead end
    walk.push_back(v);
    if (seen[std::size_t(v)]) break;  // the loop closed
    seen[std::size_t(v)] = 1;
    u = v;
  }
  return walk;
}

bool is_true_hop(const float* ground_truth, int n, int a, int b) {
  return ground_truth[std::size_t(a) * n + b] > 0.5f || ground_truth[std::size_t(b) * n + a] > 0.5f;
}

int untrue_hops(const std::vector<int>& walk, const float* ground_truth, int n) {
  int count = 0;
  for (std::size_t h = 0; h + 1 < walk.size(); ++h) count += !is_true_hop(ground_truth, n, walk[h], walk[h + 1]);
  return count;
}

std::string walk_outcome(const std::vector<int>& walk, int target) {
  const int hops = int(walk.size()) - 1;
  char buf[64];
  if (!walk.empty() && walk.back() == target) {
    std::snprintf(buf, sizeof buf, "reached in %d hop%s", hops, hops == 1 ? "" : "s");
  } else {
    bool repeated = false;
    for (std::size_t k = 0; k + 1 < walk.size(); ++k) repeated |= walk[k] == walk.back();
    std::snprintf(buf, sizeof buf, "%s after %d hop%s", repeated ? "loops" : "dead end", hops, hops == 1 ? "" : "s");
  }
  return buf;
}

namespace {

const cv::Scalar kTrueEdge{40, 40, 40}, kProbEdge = kGraphEdgeColour, kNode{70, 70, 70};
const cv::Scalar kSource{0, 160, 0}, kTarget{0, 0, 220}, kText{0, 0, 0};

void text(cv::Mat& img, const std::string& s, cv::Point at, double size = 0.42, cv::Scalar colour = kText) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, size, colour, 1, cv::LINE_AA);
}

bool is_true_edge(const PlanPicture& p, int a, int b) {
  return p.ground_truth != nullptr && is_true_hop(p.ground_truth, p.n, a, b);
}

}  // namespace

cv::Mat draw_plan_map(const PlanPicture& p, int width, float* px_per_m) {
  width = std::max(width, 480);
  const int n = p.n, margin = 36, title_h = 30;
  // the graph's extent, at least 1 m each way
  float x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  for (int i = 0; i < n; ++i) {
    const float x = p.positions[2 * i], y = p.positions[2 * i + 1];
    if (i == 0) x0 = x1 = x, y0 = y1 = y;
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  const float ex = std::max(x1 - x0, 1.0f), ey = std::max(y1 - y0, 1.0f);
  float scale = float(width - 2 * margin) / ex;  // pixels per metre
  scale = std::min(scale, float(1.2 * width - 2 * margin) / ey);
  const int map_h = int(std::ceil(ey * scale)) + 2 * margin;
  cv::Mat img(title_h + map_h, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const float ox = (float(width) - ex * scale) / 2;
  auto px = [&](int i) {
    return cv::Point2f(ox + (p.positions[2 * i] - x0) * scale,
                       float(title_h + margin) + (y1 - p.positions[2 * i + 1]) * scale);
  };
  text(img, p.title, {8, 20}, 0.5);

  // E (opacity = probability, light enough to read through), then E* over it
  if (p.probabilities != nullptr)
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b) {
        const float e = std::max(p.probabilities[std::size_t(a) * n + b], p.probabilities[std::size_t(b) * n + a]);
        if (e >= 0.05f) blend_line(img, px(a), px(b), kProbEdge, 2, 0.45 * std::min(1.0, double(e)));
      }
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      if (is_true_edge(p, a, b)) cv::line(img, px(a), px(b), kTrueEdge, 1, cv::LINE_AA);

  // the paths, side by side where they share a hop
  const int P = int(p.paths.size());
  std::vector<std::pair<cv::Point2f, int>> crosses;
  for (int k = 0; k < P; ++k) {
    const PlanPath& path = p.paths[std::size_t(k)];
    const float shift = (float(k) - float(P - 1) / 2) * 4.0f;
    for (std::size_t h = 0; h + 1 < path.nodes.size(); ++h) {
      const int a = path.nodes[h], b = path.nodes[h + 1];
      if (a < 0 || a >= n || b < 0 || b >= n || a == b) continue;
      const cv::Point2f pa = px(a), pb = px(b), d = pb - pa;
      const float len = std::max(1.0f, std::sqrt(d.dot(d)));
      const cv::Point2f off(-d.y / len * shift, d.x / len * shift);
      cv::arrowedLine(img, pa + off, pb + off, path.colour, 2, cv::LINE_AA, 0, std::min(0.5, 12.0 / len));
      if (!is_true_edge(p, a, b)) crosses.push_back({(pa + pb) * 0.5f + off, k});
    }
  }
  for (const auto& c : crosses) draw_untrue_mark(img, c.first);

  // nodes, the source and the target on top, with their indices
  for (int i = 0; i < n; ++i) {
    const bool end = i == p.source || i == p.target;
    const cv::Scalar colour = i == p.source ? kSource : i == p.target ? kTarget : kNode;
    cv::circle(img, px(i), end ? 7 : 4, colour, -1, cv::LINE_AA);
    cv::circle(img, px(i), end ? 7 : 4, {255, 255, 255}, 1, cv::LINE_AA);
    text(img, std::to_string(i), px(i) + cv::Point2f(6, -5), 0.32, {90, 90, 90});
  }

  if (px_per_m != nullptr) *px_per_m = scale;
  return img;
}

cv::Mat draw_plan_picture(const PlanPicture& p, int width) {
  float scale = 0;
  const cv::Mat img = draw_plan_map(p, width, &scale);
  std::vector<LegendItem> key = {{LegendItem::Symbol::Line, kTrueEdge, "true edge (E*)"},
                                 {LegendItem::Symbol::FaintLine, kProbEdge, "edge probability E (opacity)"},
                                 {LegendItem::Symbol::Dot, kSource, "source"},
                                 {LegendItem::Symbol::Dot, kTarget, "target"},
                                 {LegendItem::Symbol::Cross, {}, "hop on no true edge (not drivable)"}};
  for (const PlanPath& path : p.paths) key.push_back({LegendItem::Symbol::Arrow, path.colour, path.label + ": " + path.outcome});
  return with_legend(img, legend_band(img.cols, scale, key));
}

}  // namespace tp::viz
