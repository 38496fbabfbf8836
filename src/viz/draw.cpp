#include "viz/draw.h"

#include "topoplan/core/file_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace tp::viz {

cv::Point2f MapView::to_pixel(float x, float y) const {
  const sim::Grid& g = world->grid;
  const float hm = float(g.height) * g.resolution;
  return {(x - g.origin_x) * float(px_per_m), (hm - (y - g.origin_y)) * float(px_per_m)};
}

cv::Mat draw_topdown(const MapView& view) {
  const sim::Grid& g = view.world->grid;
  cv::Mat cells(g.height, g.width, CV_8UC3);
  for (int j = 0; j < g.height; ++j) {
    auto* row = cells.ptr<cv::Vec3b>(g.height - 1 - j);  // north up
    for (int i = 0; i < g.width; ++i) {
      const size_t k = size_t(g.index(i, j));
      cv::Vec3b c;
      switch (g.kind[k]) {
        case sim::kWall: c = {uint8_t(kWallColour[0]), uint8_t(kWallColour[1]), uint8_t(kWallColour[2])}; break;
        case sim::kLow: c = {uint8_t(kLowObstacleColour[0]), uint8_t(kLowObstacleColour[1]), uint8_t(kLowObstacleColour[2])}; break;
        case sim::kTall: c = {uint8_t(kTallObstacleColour[0]), uint8_t(kTallObstacleColour[1]), uint8_t(kTallObstacleColour[2])}; break;
        default: {
          // a light tint per room so rooms read apart
          const int r = g.room[k] < 0 ? 0 : g.room[k];
          c = {uint8_t(225 + (r * 37) % 30), uint8_t(225 + (r * 53) % 30), uint8_t(225 + (r * 71) % 30)};
        }
      }
      row[i] = c;
    }
  }
  const double s = double(view.px_per_m) * double(g.resolution);
  cv::Mat img;
  cv::resize(cells, img, cv::Size(), s, s, cv::INTER_NEAREST);
  return img;
}

void draw_trajectory(cv::Mat& img, const MapView& view, const std::vector<sim::Pose2>& path, const cv::Scalar& colour) {
  for (size_t k = 1; k < path.size(); ++k)
    cv::line(img, view.to_pixel(path[k - 1].x, path[k - 1].y), view.to_pixel(path[k].x, path[k].y), colour, 2, cv::LINE_AA);
}

void draw_robot(cv::Mat& img, const MapView& view, const sim::Pose2& p, float radius, const cv::Scalar& colour) {
  const cv::Point2f c = view.to_pixel(p.x, p.y);
  const int r = std::max(2, int(std::lround(radius * float(view.px_per_m))));
  cv::circle(img, c, r, colour, -1, cv::LINE_AA);
  const float L = std::max(radius * 2.0f, 0.25f);
  cv::line(img, c, view.to_pixel(p.x + L * std::cos(p.yaw), p.y + L * std::sin(p.yaw)), {0, 0, 0}, 2, cv::LINE_AA);
}

void draw_goal(cv::Mat& img, const MapView& view, float x, float y, const cv::Scalar& colour) {
  const cv::Point2f c = view.to_pixel(x, y);
  const float s = 0.15f * float(view.px_per_m);
  cv::line(img, c + cv::Point2f(-s, -s), c + cv::Point2f(s, s), colour, 3, cv::LINE_AA);
  cv::line(img, c + cv::Point2f(-s, s), c + cv::Point2f(s, -s), colour, 3, cv::LINE_AA);
  cv::circle(img, c, int(s * 1.6f), colour, 2, cv::LINE_AA);
}

void draw_seen(cv::Mat& img, const MapView& view, const std::vector<uint8_t>& seen) {
  const sim::Grid& g = view.world->grid;
  if (seen.size() != g.kind.size()) return;
  cv::Mat overlay = img.clone();
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      if (!seen[size_t(g.index(i, j))]) continue;
      const cv::Point2f a = view.to_pixel(g.origin_x + float(i) * g.resolution, g.origin_y + float(j + 1) * g.resolution);
      const cv::Point2f b = view.to_pixel(g.origin_x + float(i + 1) * g.resolution, g.origin_y + float(j) * g.resolution);
      cv::rectangle(overlay, a, b, {120, 220, 120}, -1);
    }
  cv::addWeighted(overlay, 0.45, img, 0.55, 0.0, img);
}

void blend_line(cv::Mat& img, cv::Point2f a, cv::Point2f b, const cv::Scalar& colour, int thickness, double opacity) {
  const int pad = thickness + 1;
  const cv::Rect box = cv::Rect(cv::Point(int(std::min(a.x, b.x)) - pad, int(std::min(a.y, b.y)) - pad),
                                cv::Point(int(std::max(a.x, b.x)) + pad + 1, int(std::max(a.y, b.y)) + pad + 1)) &
                       cv::Rect(0, 0, img.cols, img.rows);
  if (box.area() <= 0) return;
  cv::Mat roi = img(box);
  cv::Mat drawn = roi.clone();
  cv::line(drawn, a - cv::Point2f(box.tl()), b - cv::Point2f(box.tl()), colour, thickness, cv::LINE_AA);
  cv::addWeighted(drawn, opacity, roi, 1.0 - opacity, 0.0, roi);
}

void draw_graph(cv::Mat& img, const MapView& view, const std::vector<float>& xy, const std::vector<float>& prob,
                float min_prob, const std::vector<int>& targets) {
  const size_t n = xy.size() / 2;
  if (prob.size() != n * n) return;
  // each edge blended on its own so that opacity = probability
  for (size_t a = 0; a < n; ++a)
    for (size_t b = a + 1; b < n; ++b) {
      const float p = std::max(prob[a * n + b], prob[b * n + a]);
      if (!(p >= min_prob)) continue;
      blend_line(img, view.to_pixel(xy[2 * a], xy[2 * a + 1]), view.to_pixel(xy[2 * b], xy[2 * b + 1]),
                 kGraphEdgeColour, 2, double(std::min(1.0f, p)));
    }
  for (size_t a = 0; a < n; ++a) {
    const bool target = std::find(targets.begin(), targets.end(), int(a)) != targets.end();
    const cv::Point2f c = view.to_pixel(xy[2 * a], xy[2 * a + 1]);
    cv::circle(img, c, 5, target ? cv::Scalar(0, 0, 230) : kGraphEdgeColour, -1, cv::LINE_AA);
    cv::circle(img, c, 5, {255, 255, 255}, 1, cv::LINE_AA);
  }
}

cv::Mat legend_band(int width, float px_per_m, const std::vector<LegendItem>& items) {
  constexpr int kRow = 18;
  const double kFont = 0.4;
  // lay the items out first: the band's height follows the rows they need
  std::vector<cv::Point> at;
  int x = 8, y = px_per_m > 0 ? 2 * kRow + 6 : kRow;
  for (const LegendItem& item : items) {
    int base = 0;
    const int w = 40 + cv::getTextSize(item.text, cv::FONT_HERSHEY_SIMPLEX, kFont, 1, &base).width + 16;
    if (x > 8 && x + w > width) x = 8, y += kRow;
    at.push_back({x, y});
    x += w;
  }
  cv::Mat band(y + 8, width, CV_8UC3, cv::Scalar(255, 255, 255));
  if (px_per_m > 0) {
    float bar_m = 1;
    for (float m : {1.0f, 2.0f, 5.0f, 10.0f})
      if (std::fabs(m * px_per_m - 100) < std::fabs(bar_m * px_per_m - 100)) bar_m = m;
    const int len = int(std::lround(bar_m * px_per_m)), by = kRow - 4;
    cv::line(band, {8, by}, {8 + len, by}, {0, 0, 0}, 2);
    cv::line(band, {8, by - 5}, {8, by + 5}, {0, 0, 0}, 1);
    cv::line(band, {8 + len, by - 5}, {8 + len, by + 5}, {0, 0, 0}, 1);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g m", double(bar_m));
    cv::putText(band, buf, {14 + len, by + 5}, cv::FONT_HERSHEY_SIMPLEX, kFont, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (std::size_t k = 0; k < items.size(); ++k) {
    const LegendItem& it = items[k];
    const cv::Point p = at[k];
    const cv::Point a{p.x, p.y - 4}, b{p.x + 30, p.y - 4}, c{p.x + 15, p.y - 4};
    switch (it.symbol) {
      case LegendItem::Symbol::Line: cv::line(band, a, b, it.colour, 2, cv::LINE_AA); break;
      case LegendItem::Symbol::Arrow: cv::arrowedLine(band, a, b, it.colour, 2, cv::LINE_AA, 0, 0.3); break;
      case LegendItem::Symbol::FaintLine:
        // the same colour at half and at full opacity, as probability 0.5 and 1 draw it
        blend_line(band, cv::Point2f(a), cv::Point2f(float(p.x + 14), float(p.y - 4)), it.colour, 2, 0.5);
        cv::line(band, {p.x + 16, p.y - 4}, b, it.colour, 2, cv::LINE_AA);
        break;
      case LegendItem::Symbol::Dot: cv::circle(band, c, 6, it.colour, -1, cv::LINE_AA); break;
      case LegendItem::Symbol::Ring: cv::circle(band, c, 6, it.colour, 2, cv::LINE_AA); break;
      case LegendItem::Symbol::Swatch: cv::rectangle(band, {p.x + 5, p.y - 11}, {p.x + 25, p.y + 3}, it.colour, -1); break;
      case LegendItem::Symbol::Cross: draw_untrue_mark(band, cv::Point2f(c)); break;
    }
    cv::putText(band, it.text, {p.x + 38, p.y}, cv::FONT_HERSHEY_SIMPLEX, kFont, {0, 0, 0}, 1, cv::LINE_AA);
  }
  return band;
}

cv::Mat with_legend(const cv::Mat& picture, const cv::Mat& band) {
  cv::Mat out;
  cv::vconcat(picture, band, out);
  return out;
}

void draw_untrue_mark(cv::Mat& img, cv::Point2f m) {
  const cv::Scalar red(kUntrueMarkColour[0], kUntrueMarkColour[1], kUntrueMarkColour[2]);
  cv::line(img, m + cv::Point2f(-5, -5), m + cv::Point2f(5, 5), red, 2, cv::LINE_AA);
  cv::line(img, m + cv::Point2f(-5, 5), m + cv::Point2f(5, -5), red, 2, cv::LINE_AA);
}

cv::Mat rgb_to_bgr(const uint8_t* rgb, int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  for (int j = 0; j < h; ++j) {
    auto* row = m.ptr<cv::Vec3b>(j);
    for (int i = 0; i < w; ++i) {
      const uint8_t* p = rgb + (size_t(j) * size_t(w) + size_t(i)) * 3;
      row[i] = {p[2], p[1], p[0]};
    }
  }
  return m;
}

cv::Mat depth_to_bgr(const float* depth, int w, int h, float max_depth) {
  cv::Mat gray(h, w, CV_8UC1);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const float d = depth[size_t(j) * size_t(w) + size_t(i)];
      gray.at<uint8_t>(j, i) = uint8_t(std::lround(255.0f * std::min(1.0f, std::max(0.0f, d / max_depth))));
    }
  cv::Mat col;
  cv::applyColorMap(gray, col, cv::COLORMAP_TURBO);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (!(depth[size_t(j) * size_t(w) + size_t(i)] > 0)) col.at<cv::Vec3b>(j, i) = {0, 0, 0};
  return col;
}

cv::Mat observation_strip(const std::vector<const uint8_t*>& rgb, const std::vector<const float*>& depth, int w, int h,
                          float max_depth, int scale) {
  std::vector<cv::Mat> cols;
  for (size_t k = 0; k < rgb.size(); ++k) {
    cv::Mat c = rgb_to_bgr(rgb[k], w, h);
    if (k < depth.size() && depth[k]) {
      cv::Mat d = depth_to_bgr(depth[k], w, h, max_depth);
      cv::vconcat(c, d, c);
    }
    cv::Mat big;
    cv::resize(c, big, cv::Size(), scale, scale, cv::INTER_NEAREST);
    cols.push_back(big);
  }
  return hconcat_padded(cols, 2);
}

cv::Mat hconcat_padded(const std::vector<cv::Mat>& parts, int gap) {
  int H = 0, W = 0;
  for (const auto& p : parts) { H = std::max(H, p.rows); W += p.cols + gap; }
  if (parts.empty()) return {};
  cv::Mat out(H, W - gap, CV_8UC3, cv::Scalar(255, 255, 255));
  int x = 0;
  for (const auto& p : parts) {
    p.copyTo(out(cv::Rect(x, 0, p.cols, p.rows)));
    x += p.cols + gap;
  }
  return out;
}

cv::Mat tile_grid(const std::vector<std::vector<cv::Mat>>& rows, int tile_width, int gap) {
  std::vector<cv::Mat> lines;
  int width = 0, height = 0;
  for (const auto& row : rows) {
    std::vector<cv::Mat> tiles;
    for (const cv::Mat& t : row) {
      if (t.empty()) {
        tiles.emplace_back(1, tile_width, CV_8UC3, cv::Scalar(255, 255, 255));
        continue;
      }
      cv::Mat scaled;
      const int h = std::max(1, int(std::lround(double(t.rows) * tile_width / t.cols)));
      cv::resize(t, scaled, cv::Size(tile_width, h), 0, 0, cv::INTER_AREA);
      tiles.push_back(scaled);
    }
    if (tiles.empty()) continue;
    lines.push_back(hconcat_padded(tiles, gap));
    width = std::max(width, lines.back().cols);
    height += lines.back().rows + (lines.size() > 1 ? gap : 0);
  }
  if (lines.empty()) return {};
  cv::Mat out(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  int y = 0;
  for (const cv::Mat& l : lines) {
    l.copyTo(out(cv::Rect(0, y, l.cols, l.rows)));
    y += l.rows + gap;
  }
  return out;
}

Status write_image(const std::string& path, const cv::Mat& img, ErrorDetail* detail) {
  if (img.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "viz: empty image for '%s'", path.c_str());
  // encoded in memory (the format from the name), then the one atomic-write path
  const std::size_t dot = path.find_last_of('.');
  const std::string ext = dot == std::string::npos ? ".png" : path.substr(dot);
  std::vector<uchar> bytes;
  bool encoded = false;
  try {
    encoded = cv::imencode(ext, img, bytes);
  } catch (const std::exception& e) {  // cv::Exception (an unknown format), bad_alloc
    return fail(detail, TP_ERR_IO, "viz: cannot encode '%s': %s", path.c_str(), e.what());
  }
  if (!encoded) return fail(detail, TP_ERR_IO, "viz: cannot encode '%s'", path.c_str());
  return write_file_atomically(path, bytes.data(), bytes.size(), detail);
}

namespace {

// Minimal GIF89a: fixed palette (6x6x6 cube + 40 grays), LZW with 8-bit minimum code size.
class GifWriter {
 public:
  explicit GifWriter(std::vector<uint8_t>* out) : out_(out) {}
  void header(int w, int h, int delay_cs) {
    delay_ = delay_cs;
    for (const char* c = "GIF89a"; *c; ++c) put(*c);
    u16(w); u16(h);
    put(0xF7);  // global table, 8 bits, 256 entries
    put(0); put(0);
    for (int k = 0; k < 256; ++k) {
      uint8_t r, g, b;
      palette(k, &r, &g, &b);
      put(r); put(g); put(b);
    }
    const uint8_t loop[] = {0x21, 0xFF, 0x0B, 'N', 'E', 'T', 'S', 'C', 'A', 'P', 'E', '2', '.', '0', 3, 1, 0, 0, 0};
    write(loop, sizeof loop);
  }
  void frame(const cv::Mat& bgr) {
    const uint8_t gce[] = {0x21, 0xF9, 4, 0, uint8_t(delay_ & 0xFF), uint8_t(delay_ >> 8), 0, 0};
    write(gce, sizeof gce);
    put(0x2C);
    u16(0); u16(0); u16(bgr.cols); u16(bgr.rows);
    put(0);
    std::vector<uint8_t> idx(size_t(bgr.cols) * size_t(bgr.rows));
    for (int j = 0; j < bgr.rows; ++j)
      for (int i = 0; i < bgr.cols; ++i) {
        const cv::Vec3b p = bgr.at<cv::Vec3b>(j, i);
        idx[size_t(j) * size_t(bgr.cols) + size_t(i)] = nearest(p[2], p[1], p[0]);
      }
    lzw(idx);
  }
  void trailer() { put(0x3B); }

 private:
  static void palette(int k, uint8_t* r, uint8_t* g, uint8_t* b) {
    if (k < 216) { *r = uint8_t((k / 36) * 51); *g = uint8_t(((k / 6) % 6) * 51); *b = uint8_t((k % 6) * 51); }
    else { const uint8_t v = uint8_t((k - 216) * 255 / 39); *r = *g = *b = v; }
  }
  static uint8_t nearest(int r, int g, int b) {
    const int cube = ((r + 25) / 51) * 36 + ((g + 25) / 51) * 6 + ((b + 25) / 51);
    const int mx = std::max({r, g, b}), mn = std::min({r, g, b});
    if (mx - mn < 12) return uint8_t(216 + ((r + g + b) / 3 * 39 + 127) / 255);  // near gray
    return uint8_t(cube);
  }
  void u16(int v) { put(v & 0xFF); put((v >> 8) & 0xFF); }
  void bits(int code, int size) {
    acc_ |= uint32_t(code) << nbits_;
    nbits_ += size;
    while (nbits_ >= 8) { byte(uint8_t(acc_ & 0xFF)); acc_ >>= 8; nbits_ -= 8; }
  }
  void byte(uint8_t b) {
    block_[nblock_++] = b;
    if (nblock_ == 255) flush_block();
  }
  void flush_block() {
    if (!nblock_) return;
    put(nblock_);
    write(block_, size_t(nblock_));
    nblock_ = 0;
  }
  void lzw(const std::vector<uint8_t>& data) {
    put(8);
    std::vector<int16_t> table(4096 * 256, -1);
    const int clear = 256, eoi = 257;
    int next = 258, size = 9;
    acc_ = 0; nbits_ = 0; nblock_ = 0;
    bits(clear, size);
    int prefix = data.empty() ? -1 : data[0];
    for (size_t k = 1; k < data.size(); ++k) {
      const uint8_t c = data[k];
      const int16_t hit = table[size_t(prefix) * 256 + c];
      if (hit >= 0) { prefix = hit; continue; }
      bits(prefix, size);
      if (next < 4096) {
        table[size_t(prefix) * 256 + c] = int16_t(next);
        if (next == (1 << size) && size < 12) ++size;
        ++next;
      } else {
        bits(clear, size);
        std::fill(table.begin(), table.end(), int16_t(-1));
        next = 258;
        size = 9;
      }
      prefix = c;
    }
    if (prefix >= 0) bits(prefix, size);
    bits(eoi, size);
    if (nbits_ > 0) byte(uint8_t(acc_ & 0xFF));
    flush_block();
    put(0);
  }
  void put(int byte) { out_->push_back(uint8_t(byte)); }
  void write(const void* bytes, std::size_t n) {
    const uint8_t* b = static_cast<const uint8_t*>(bytes);
    out_->insert(out_->end(), b, b + n);
  }
  std::vector<uint8_t>* out_;
  int delay_ = 10;
  uint32_t acc_ = 0;
  int nbits_ = 0;
  uint8_t block_[255];
  int nblock_ = 0;
};

}  // namespace

Status write_video(const std::string& path, const std::vector<cv::Mat>& frames, double fps, ErrorDetail* detail) {
  if (frames.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "viz: no frames for '%s'", path.c_str());
  if (!(fps > 0.0 && fps <= 100.0)) return fail(detail, TP_ERR_INVALID_ARGUMENT, "viz: fps %g outside (0, 100]", fps);
  for (const auto& f : frames)
    if (f.size() != frames[0].size() || f.type() != CV_8UC3)
      return fail(detail, TP_ERR_SIZE_MISMATCH, "viz: video frames must share one size and be BGR");
  const bool gif = path.size() >= 4 && path.compare(path.size() - 4, 4, ".gif") == 0;
  if (gif) {
    std::vector<uint8_t> bytes;
    GifWriter w(&bytes);
    w.header(frames[0].cols, frames[0].rows, int(std::lround(100.0 / fps)));
    for (const auto& fr : frames) w.frame(fr);
    w.trailer();
    return write_file_atomically(path, bytes.data(), bytes.size(), detail);
  }
  cv::VideoWriter vw;
  try {
    vw.open(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, frames[0].size(), true);
  } catch (const cv::Exception& e) {
    return fail(detail, TP_ERR_IO, "viz: cannot open video '%s': %s", path.c_str(), e.what());
  }
  if (!vw.isOpened()) return fail(detail, TP_ERR_IO, "viz: cannot open video '%s' (use .avi or .gif)", path.c_str());
  for (const auto& fr : frames) vw.write(fr);
  vw.release();
  return TP_OK;
}

}  // namespace tp::viz
