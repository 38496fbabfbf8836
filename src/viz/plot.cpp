#include "viz/plot.h"

#include "viz/draw.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>


namespace tp::viz {

std::vector<double> axis_ticks(double lo, double hi, bool integers, double* step_out) {
  std::vector<double> ticks;
  if (step_out != nullptr) *step_out = 0.0;
  if (!(lo < hi) || !std::isfinite(lo) || !std::isfinite(hi)) return ticks;
  const double raw = (hi - lo) / 5.0;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10.0 * mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (std::floor(hi / (m * mag)) - std::ceil(lo / (m * mag)) + 1 <= 6) {
      step = m * mag;
      break;
    }
  }
  if (integers) step = std::max(step, 1.0);
  if (step_out != nullptr) *step_out = step;
  // multiples k * step, k whole, computed from k (no accumulated rounding)
  for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + 1e-9 * step; k += 1) ticks.push_back(k * step);
  return ticks;
}

std::string tick_label(double value, double step) {
  const int decimals = step > 0 && step < 1 ? int(std::ceil(-std::log10(step) - 1e-9)) : 0;
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, std::fabs(value) < 0.5 * step * 1e-6 ? 0.0 : value);
  return buf;
}

Status plot_lines(const std::string& path, const std::string& title, const std::string& xlabel,
                  const std::vector<PlotSeries>& series, ErrorDetail* detail, int width, int height) {
  static const cv::Scalar colors[] = {{200, 80, 30},  {40, 40, 220},  {40, 160, 40}, {160, 40, 160}, {0, 140, 220},
                                      {120, 120, 120}, {140, 140, 0}, {0, 0, 130},   {200, 0, 200},  {70, 70, 0}};
  const int kColors = int(sizeof colors / sizeof colors[0]);
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const PlotSeries& s : series)
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.lo.size() == s.y.size() ? s.lo[i] : s.y[i]);
      y1 = std::max(y1, s.hi.size() == s.y.size() ? s.hi[i] : s.y[i]);
    }
  if (x0 > x1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "plot %s: no data", path.c_str());
  bool integer_x = true;  // epochs, updates: whole-number ticks
  for (const PlotSeries& s : series)
    for (double x : s.x) integer_x = integer_x && x == std::floor(x);
  if (y0 >= 0) y0 = 0;
  if (x1 == x0) x1 = x0 + 1;
  if (y1 == y0) y1 = y0 + 1;
  y1 += 0.05 * (y1 - y0);
  // The legend: on the title's row, ending at the right edge, when it fits there; else in rows
  // of its own under the title (the plot area moves down), so it never covers a curve or the title.
  auto entry_width = [](const std::string& label) {
    return 24 + cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, nullptr).width + 14;
  };
  const int L = 70, R = 20, B = 50;
  const int title_w = cv::getTextSize(title, cv::FONT_HERSHEY_SIMPLEX, 0.6, 1, nullptr).width;
  int legend_w = 0;
  for (const PlotSeries& ps : series) legend_w += entry_width(ps.label);
  const bool legend_beside_title = L + title_w + 20 + legend_w <= width - R;
  std::vector<cv::Point> legend_at(series.size());
  int T = 40;
  if (legend_beside_title) {
    int lx = width - R - legend_w;
    for (std::size_t s = 0; s < series.size(); ++s) {
      legend_at[s] = {lx, 21};
      lx += entry_width(series[s].label);
    }
  } else {
    int lx = L, ly = 45;
    for (std::size_t s = 0; s < series.size(); ++s) {
      const int w = entry_width(series[s].label);
      if (lx > L && lx + w > width - R) {
        lx = L;
        ly += 18;
      }
      legend_at[s] = {lx, ly};
      lx += w;
    }
    T = std::min(ly + 16, height / 2);  // past half the height (dozens of series) the legend overlaps the plot
  }
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  auto px = [&](double x) { return int(L + (x - x0) / (x1 - x0) * (width - L - R)); };
  auto py = [&](double y) { return int(height - B - (y - y0) / (y1 - y0) * (height - T - B)); };
  // grid and ticks at round values
  double ystep = 0.0, xstep = 0.0;
  const std::vector<double> yt = axis_ticks(y0, y1, false, &ystep), xt = axis_ticks(x0, x1, integer_x, &xstep);
  for (double yv : yt) {
    cv::line(img, {L, py(yv)}, {width - R, py(yv)}, {225, 225, 225}, 1);
    const std::string label = tick_label(yv, ystep);
    cv::putText(img, label, {5, py(yv) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (double xv : xt) {
    cv::line(img, {px(xv), T}, {px(xv), height - B}, {225, 225, 225}, 1);
    const std::string label = tick_label(xv, xstep);
    const int tw = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, nullptr).width;
    cv::putText(img, label, {std::max(2, std::min(px(xv) - tw / 2, width - 2 - tw)), height - B + 18},
                cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {L, T}, {width - R, height - B}, {0, 0, 0}, 1);
  cv::putText(img, title, {L, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(img, xlabel, {width / 2 - 30, height - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 1, cv::LINE_AA);
  for (std::size_t s = 0; s < series.size(); ++s) {
    const PlotSeries& ps = series[s];
    const cv::Scalar c = colors[int(s) % kColors];
    const bool band = ps.lo.size() == ps.y.size() && ps.hi.size() == ps.y.size();
    for (std::size_t i = 0; i < ps.x.size() && i < ps.y.size(); ++i) {
      if (band) cv::line(img, {px(ps.x[i]), py(ps.lo[i])}, {px(ps.x[i]), py(ps.hi[i])}, c * 0.5 + cv::Scalar(120, 120, 120), 1);
      if (i > 0) cv::line(img, {px(ps.x[i - 1]), py(ps.y[i - 1])}, {px(ps.x[i]), py(ps.y[i])}, c, 2, cv::LINE_AA);
      if (ps.x.size() < 40) cv::circle(img, {px(ps.x[i]), py(ps.y[i])}, ps.x.size() == 1 ? 5 : 3, c, -1, cv::LINE_AA);
    }
  }
  for (std::size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar c = colors[int(s) % kColors];
    const cv::Point at = legend_at[s];
    if (series[s].x.size() == 1)  // a point, as drawn
      cv::circle(img, {at.x + 10, at.y}, 4, c, -1, cv::LINE_AA);
    else
      cv::line(img, {at.x, at.y}, {at.x + 20, at.y}, c, 2);
    cv::putText(img, series[s].label, {at.x + 24, at.y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  return write_image(path, img, detail);
}

}  // namespace tp::viz
