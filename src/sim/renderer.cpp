#include "sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "sim/detmath.h"
#include "topoplan/models/observation.h"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define TP_SIM_AVX2 1
#endif

namespace tp::sim {

Intrinsics intrinsics_from_hfov(int width, int height, float hfov_deg) {
  Intrinsics k;
  const float half = hfov_deg * 0.5f * 3.14159265358979f / 180.0f;
  double s, c;
  det_sincos(half, &s, &c);
  k.fx = float(double(width) * 0.5 * c / s);
  k.fy = k.fx;
  k.cx = float(width) * 0.5f;
  k.cy = float(height) * 0.5f;
  return k;
}

Status Renderer::configure(const CameraSpec& cam, ErrorDetail* detail) {
  if (cam.width < 1 || cam.height < 1 || cam.width > 4096 || cam.height > 4096)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "renderer: image size %dx%d outside 1..4096", cam.width, cam.height);
  if (!(cam.hfov_deg > 1.0f && cam.hfov_deg < 179.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "renderer: hfov %g outside (1, 179) degrees", double(cam.hfov_deg));
  if (!(cam.near_m > 1e-4f && cam.near_m < 1.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "renderer: near plane %g outside (1e-4, 1) m", double(cam.near_m));
  if (!std::isfinite(cam.height_m) || !std::isfinite(cam.pitch_down) || std::abs(cam.pitch_down) > 1.5f)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "renderer: camera height/pitch not finite or |pitch| > 1.5 rad");
  cam_ = cam;
  K_ = intrinsics_from_hfov(cam.width, cam.height, cam.hfov_deg);
  stride_ = (cam.width + 7) & ~7;
  // +8: a span may start anywhere in a row, and its 8-wide blend touches up to 7 entries past
  // the row (unchanged values, as lanes outside the span keep theirs): pad the last row too
  invz_.assign(size_t(stride_) * size_t(cam.height) + 8, 0.0f);
  ids_.assign(size_t(stride_) * size_t(cam.height) + 8, -1);
  rgb_.assign(size_t(cam.width) * size_t(cam.height) * 3 + 32, 0);  // padding: 8-pixel packed stores
  depth_.assign(size_t(cam.width) * size_t(cam.height) + 8, 0.0f);  // padding: 8-wide stores
  xl_.assign(size_t(cam.height), 0.0f);
  xr_.assign(size_t(cam.height), 0.0f);
  row_texels_.assign(size_t(stride_) + 16, 0);
  frame_faces_.reserve(4096);
  block_order_.reserve(1024);
  block_fp_.reserve(1024);
  drawn_groups_.reserve(4096);
  wedge_pitch_ = 1e9f;
#if TP_SIM_AVX2
  simd_ = true;
#endif
  return TP_OK;
}

void Renderer::set_simd(bool on) {
#if TP_SIM_AVX2
  simd_ = on;
#else
  (void)on;
  simd_ = false;
#endif
}

// The wedge of horizontal directions the pixel rays span at this pitch: s = lateral/forward
// over the left and right image columns (the extremes of every row). Culling is off when some
// ray points too steeply down or up to have a forward horizontal component.
void Renderer::setup_wedge(float pitch) {
  if (pitch == wedge_pitch_) return;
  wedge_pitch_ = pitch;
  const float cp = det_cos(pitch), sp = det_sin(pitch);
  float smax = 0.0f;
  bool ok = true;
  auto ray = [&](float px, float py) {
    const float xn = (px - K_.cx) / K_.fx, yn = (py - K_.cy) / K_.fy;
    // horizontal frame: forward component and lateral component of the ray (right, down, fwd)
    const float fwd = cp - yn * sp;  // pitch down tilts the down axis toward forward
    const float len = std::sqrt(xn * xn + yn * yn + 1.0f);
    if (fwd < 0.05f * len) ok = false;
    else smax = std::max(smax, std::abs(xn) / fwd);
  };
  for (int j = 0; j < cam_.height; ++j) {
    ray(0.5f, float(j) + 0.5f);
    ray(float(cam_.width) - 0.5f, float(j) + 0.5f);
  }
  for (int i = 0; i < cam_.width; ++i) {
    ray(float(i) + 0.5f, 0.5f);
    ray(float(i) + 0.5f, float(cam_.height) - 0.5f);
  }
  wedge_ok_ = ok;
  s_max_ = smax * 1.0001f + 1e-6f;
  bin_w_ = 2.0f * s_max_ / float(kBins);
}

bool Renderer::occluded(float smin, float smax, float max_invz) const {
  const int ka = std::max(0, int(std::floor((smin + s_max_) / bin_w_)));
  const int kb = std::min(kBins - 1, int(std::floor((smax + s_max_) / bin_w_)));
  for (int k = ka; k <= kb; ++k)
    if (!(occ_[k] > max_invz)) return false;
  return true;
}

// A full-height wall seen over [sa, sb] with horizontal inverse depth inv_a .. inv_b (affine in
// s). Bins it covers entirely take the smallest inverse depth over the bin; bins covered from
// one side are remembered, so two walls meeting inside a bin still close it.
void Renderer::add_occluder(float sa, float sb, float inv_a, float inv_b) {
  if (sb <= sa) return;
  const float slope = (inv_b - inv_a) / (sb - sa);
  auto inv = [&](float s) { return inv_a + (s - sa) * slope; };
  const float lo_edge = -s_max_;
  int ka = int(std::floor((sa - lo_edge) / bin_w_));
  int kb = int(std::floor((sb - lo_edge) / bin_w_));
  for (int k = std::max(0, ka); k <= std::min(kBins - 1, kb); ++k) {
    const float e0 = lo_edge + float(k) * bin_w_, e1 = e0 + bin_w_;
    const bool covers_lo = sa <= e0, covers_hi = sb >= e1;
    const float a = std::max(sa, e0), b = std::min(sb, e1);
    const float val = std::min(inv(a), inv(b));
    if (covers_lo && covers_hi) {
      occ_[k] = std::max(occ_[k], val);
    } else if (covers_hi) {  // covers [a, e1]
      if (lp_end_[k] >= a) occ_[k] = std::max(occ_[k], std::min(val, lp_val_[k]));
      if (a < rp_start_[k]) { rp_start_[k] = a; rp_val_[k] = val; }
    } else if (covers_lo) {  // covers [e0, b]
      if (rp_start_[k] <= b) occ_[k] = std::max(occ_[k], std::min(val, rp_val_[k]));
      if (b > lp_end_[k]) { lp_end_[k] = b; lp_val_[k] = val; }
    }
  }
}

namespace {

struct V3 { float x, y, z; };
struct V2 { float x, y; };

// Sutherland-Hodgman against z >= near; intersections computed from the endpoints in a
// canonical order so that an edge shared by two faces clips to the same point.
int clip_near(const V3* in, int n, float near, V3* out) {
  int m = 0;
  for (int k = 0; k < n; ++k) {
    const V3& a = in[k];
    const V3& b = in[(k + 1) % n];
    const bool ain = a.z >= near, bin = b.z >= near;
    if (ain) out[m++] = a;
    if (ain != bin) {
      const V3& p = a.z < b.z ? a : b;
      const V3& q = a.z < b.z ? b : a;
      const float t = (near - p.z) / (q.z - p.z);
      out[m++] = {p.x + t * (q.x - p.x), p.y + t * (q.y - p.y), near};
    }
  }
  return m;
}

}  // namespace

void Renderer::draw_face(const World& w, const Face& f, int id) {
  const int W = cam_.width, H = cam_.height;
  // camera-space vertices
  V3 cv[4], clipped[8];
  for (int k = 0; k < f.nverts; ++k) {
    const float px = f.v[k][0] - eye_[0], py = f.v[k][1] - eye_[1], pz = f.v[k][2] - eye_[2];
    cv[k] = {r_[0] * px + r_[1] * py + r_[2] * pz, d_[0] * px + d_[1] * py + d_[2] * pz,
             f_[0] * px + f_[1] * py + f_[2] * pz};
  }
  const int n = clip_near(cv, f.nverts, cam_.near_m, clipped);
  if (n < 3) return;
  // 1/z is affine in screen space: 1/z = A sx + B sy + C, from the plane in camera space
  const float ncx = r_[0] * f.normal[0] + r_[1] * f.normal[1] + r_[2] * f.normal[2];
  const float ncy = d_[0] * f.normal[0] + d_[1] * f.normal[1] + d_[2] * f.normal[2];
  const float ncz = f_[0] * f.normal[0] + f_[1] * f.normal[1] + f_[2] * f.normal[2];
  const float dc = f.d - (f.normal[0] * eye_[0] + f.normal[1] * eye_[1] + f.normal[2] * eye_[2]);
  if (std::abs(dc) < 1e-7f) return;  // plane through the eye: seen edge-on
  const float A = ncx / (K_.fx * dc), B = ncy / (K_.fy * dc);
  const float C = (ncz - ncx * K_.cx / K_.fx - ncy * K_.cy / K_.fy) / dc;
  V2 s[8];
  float ymin = 1e30f, ymax = -1e30f;
  for (int k = 0; k < n; ++k) {
    const float iz = 1.0f / clipped[k].z;
    s[k] = {K_.cx + K_.fx * clipped[k].x * iz, K_.cy + K_.fy * clipped[k].y * iz};
    ymin = std::min(ymin, s[k].y);
    ymax = std::max(ymax, s[k].y);
  }
  const int j0 = std::max(0, int(std::ceil(ymin - 0.5f)));
  const int j1 = std::min(H, int(std::ceil(ymax - 0.5f)));
  if (j0 >= j1) return;
  // walk each edge once: its rows get their x in the left or right bound (a convex polygon
  // crosses each row twice); x comes from the endpoints in canonical order (lower y first) so
  // an edge shared by two faces rasterizes identically for both
  float* xl = xl_.data();
  float* xr = xr_.data();
  for (int j = j0; j < j1; ++j) { xl[j] = 1e30f; xr[j] = -1e30f; }
  for (int k = 0; k < n; ++k) {
    V2 a = s[k], b = s[(k + 1) % n];
    if (a.y == b.y) continue;
    if (a.y > b.y) std::swap(a, b);
    const int ea = std::max(j0, int(std::ceil(a.y - 0.5f)));
    const int eb = std::min(j1, int(std::ceil(b.y - 0.5f)));
    if (ea >= eb) continue;
    const float slope = (b.x - a.x) / (b.y - a.y);
    for (int j = ea; j < eb; ++j) {
      const float x = a.x + (float(j) + 0.5f - a.y) * slope;
      xl[j] = std::min(xl[j], x);
      xr[j] = std::max(xr[j], x);
    }
  }
  ++stats_.faces_drawn;
  for (int j = j0; j < j1; ++j) {
    const float yc = float(j) + 0.5f;
    if (!(xl[j] < xr[j])) continue;
    const int i0 = std::max(0, int(std::ceil(xl[j] - 0.5f)));
    const int i1 = std::min(W, int(std::ceil(xr[j] - 0.5f)));
    if (i0 >= i1) continue;
    float* zrow = invz_.data() + size_t(j) * size_t(stride_);
    int32_t* irow = ids_.data() + size_t(j) * size_t(stride_);
    const float base = B * yc + C + 0.5f * A;  // 1/z at column i is A*i + base
#if TP_SIM_AVX2
    if (simd_) {
      const __m256 va = _mm256_set1_ps(A);
      const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
      const __m256i vid = _mm256_set1_epi32(id);
      const __m256i lanei = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
      // blend + plain stores (masked stores are slow): lanes outside the span or farther keep
      // their old values; rows are padded to a multiple of 8, so full-width access is safe
      for (int i = i0; i < i1; i += 8) {
        const __m256i limit = _mm256_set1_epi32(i1 - i);
        const __m256i inside = _mm256_cmpgt_epi32(limit, lanei);
        const __m256 iz = _mm256_fmadd_ps(va, _mm256_add_ps(_mm256_set1_ps(float(i)), lane), _mm256_set1_ps(base));
        const __m256 old = _mm256_loadu_ps(zrow + i);
        const __m256 closer = _mm256_and_ps(_mm256_cmp_ps(iz, old, _CMP_GT_OQ), _mm256_castsi256_ps(inside));
        _mm256_storeu_ps(zrow + i, _mm256_blendv_ps(old, iz, closer));
        const __m256i oid = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(irow + i));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(irow + i),
                            _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(oid), _mm256_castsi256_ps(vid), closer)));
      }
      continue;
    }
#endif
    for (int i = i0; i < i1; ++i) {
      const float iz = std::fma(A, float(i), base);
      if (iz > zrow[i]) {
        zrow[i] = iz;
        irow[i] = id;
      }
    }
  }
  (void)w;
}

void Renderer::pack_observation(float* out) const {
  pack_rgbd_observation(rgb_.data(), depth_.data(), cam_.width, cam_.height, out);
}

void Renderer::render(const World& w, float x, float y, float yaw) {
  const float eye[3] = {x, y, cam_.height_m};
  render_eye(w, eye, yaw, cam_.pitch_down);
}

void Renderer::render_eye(const World& w, const float eye[3], float yaw, float pitch) {
  stats_ = RenderStats{};
  const float cy = det_cos(yaw), sy = det_sin(yaw), cp = det_cos(pitch), sp = det_sin(pitch);
  // forward, right, down = forward x right
  f_[0] = cy * cp; f_[1] = sy * cp; f_[2] = -sp;
  r_[0] = sy; r_[1] = -cy; r_[2] = 0.0f;
  d_[0] = f_[1] * r_[2] - f_[2] * r_[1];
  d_[1] = f_[2] * r_[0] - f_[0] * r_[2];
  d_[2] = f_[0] * r_[1] - f_[1] * r_[0];
  for (int c = 0; c < 3; ++c) eye_[c] = eye[c];
  fh_[0] = cy; fh_[1] = sy;
  rh_[0] = sy; rh_[1] = -cy;
  setup_wedge(pitch);
  const bool cull = culling_ && wedge_ok_;
  for (int k = 0; k < kBins; ++k) {
    occ_[k] = 0.0f;
    lp_end_[k] = -1e30f;
    lp_val_[k] = 0.0f;
    rp_start_[k] = 1e30f;
    rp_val_[k] = 0.0f;
  }
  if (group_frame_.size() < w.num_shading_groups) group_frame_.assign(w.num_shading_groups, -1);
  std::fill(invz_.begin(), invz_.end(), 0.0f);
  std::fill(ids_.begin(), ids_.end(), -1);
  frame_faces_.clear();
  const float eps = 1e-3f;

  // footprint of 2D points in the horizontal frame: s-range and nearest forward distance;
  // false when all of it lies behind the eye
  auto footprint = [&](const float (*pts)[2], int n, float* smin, float* smax, float* zmin) {
    float xh[8], zh[8];
    for (int k = 0; k < n; ++k) {
      const float px = pts[k][0] - eye_[0], py = pts[k][1] - eye_[1];
      xh[k] = rh_[0] * px + rh_[1] * py;
      zh[k] = fh_[0] * px + fh_[1] * py;
    }
    float lo = 1e30f, hi = -1e30f, zm = 1e30f;
    bool any = false;
    for (int k = 0; k < n; ++k) {
      const int q = (k + 1) % n;
      if (zh[k] >= eps) {
        const float s = xh[k] / zh[k];
        lo = std::min(lo, s); hi = std::max(hi, s); zm = std::min(zm, zh[k]);
        any = true;
      }
      if ((zh[k] >= eps) != (zh[q] >= eps)) {
        const float t = (eps - zh[k]) / (zh[q] - zh[k]);
        const float s = (xh[k] + t * (xh[q] - xh[k])) / eps;
        lo = std::min(lo, s); hi = std::max(hi, s); zm = eps;
        any = true;
      }
    }
    *smin = lo; *smax = hi; *zmin = zm;
    return any;
  };

  // blocks in view, near to far
  block_order_.clear();
  block_fp_.clear();
  for (uint32_t b = 0; b < w.blocks.size(); ++b) {
    const FaceBlock& bl = w.blocks[b];
    float smin = 0, smax = 0, zmin = 0;
    if (cull) {
      const float pts[4][2] = {{bl.x0, bl.y0}, {bl.x1, bl.y0}, {bl.x1, bl.y1}, {bl.x0, bl.y1}};
      if (!footprint(pts, 4, &smin, &smax, &zmin)) continue;
      if (smax < -s_max_ || smin > s_max_) continue;
    }
    block_fp_.push_back({smin, smax, zmin});
    const float dx = std::max(0.0f, std::max(bl.x0 - eye_[0], eye_[0] - bl.x1));
    const float dy = std::max(0.0f, std::max(bl.y0 - eye_[1], eye_[1] - bl.y1));
    block_order_.push_back({dx * dx + dy * dy, b, uint32_t(block_fp_.size() - 1)});
  }
  std::sort(block_order_.begin(), block_order_.end());

  for (const auto& bo : block_order_) {
    const FaceBlock& bl = w.blocks[bo.block];
    if (cull) {
      const BlockFootprint& fp = block_fp_[bo.fp];
      if (fp.zmin > eps && occluded(fp.smin, fp.smax, 1.0f / fp.zmin)) continue;
    }
    ++stats_.blocks_visited;
    for (uint32_t fi = bl.first; fi < bl.first + bl.count; ++fi) {
      const Face& f = w.faces[fi];
      ++stats_.faces_tested;
      // one-sided: the eye must be in front of the plane
      if (f.normal[0] * eye_[0] + f.normal[1] * eye_[1] + f.normal[2] * eye_[2] - f.d <= 1e-6f) continue;
      // a vertical face's footprint is its bottom edge (v0, v1)
      float pts[4][2];
      const int np = f.normal[2] == 0.0f ? 2 : f.nverts;
      for (int k = 0; k < np; ++k) { pts[k][0] = f.v[k][0]; pts[k][1] = f.v[k][1]; }
      float smin = 0, smax = 0, zmin = 0;
      const bool front = !cull || footprint(pts, np, &smin, &smax, &zmin);
      if (cull) {
        if (!front) continue;
        if (smax < -s_max_ || smin > s_max_) continue;
        if (zmin > eps && occluded(smin, smax, 1.0f / zmin)) continue;
      }
      // faces of one shading group share a frame id (same texture and mapping, so the same
      // shading coefficients); ungrouped worlds (not finalized) get one id per face
      const bool grouped = f.shading_group < group_frame_.size() && w.num_shading_groups > 0;
      int32_t id = grouped ? group_frame_[f.shading_group] : -1;
      if (id < 0) {
        id = int32_t(frame_faces_.size());
        if (grouped) {
          group_frame_[f.shading_group] = id;
          drawn_groups_.push_back(&f);
        }
        // texture coefficients: u = cu + z * (au sx + bu sy + du)
        FrameFace ff;
        ff.tex = w.texels.data() + size_t(f.texture) * kTexSize * kTexSize;
        auto coef = [&](const float* U, float* c0, float* a, float* b, float* d) {
          const float ur = U[0] * r_[0] + U[1] * r_[1] + U[2] * r_[2];
          const float ud = U[0] * d_[0] + U[1] * d_[1] + U[2] * d_[2];
          const float uf = U[0] * f_[0] + U[1] * f_[1] + U[2] * f_[2];
          *c0 = U[0] * eye_[0] + U[1] * eye_[1] + U[2] * eye_[2] + U[3];
          *a = ur / K_.fx;
          *b = ud / K_.fy;
          *d = uf - *a * K_.cx - *b * K_.cy;
        };
        coef(f.u_coef, &ff.cu, &ff.au, &ff.bu, &ff.du);
        coef(f.v_coef, &ff.cv, &ff.av, &ff.bv, &ff.dv);
        frame_faces_.push_back(ff);
      }
      draw_face(w, f, id);
      if (cull && f.occluder && front) {
        // the wall's bottom edge (v0, v1) in the horizontal frame
        float ax = f.v[0][0] - eye_[0], ay = f.v[0][1] - eye_[1];
        float bx = f.v[1][0] - eye_[0], by = f.v[1][1] - eye_[1];
        float xa = rh_[0] * ax + rh_[1] * ay, za = fh_[0] * ax + fh_[1] * ay;
        float xb = rh_[0] * bx + rh_[1] * by, zb = fh_[0] * bx + fh_[1] * by;
        if (za < eps && zb < eps) continue;
        if (za < eps || zb < eps) {  // clip to the eps plane
          const float t = (eps - za) / (zb - za);
          const float xc = xa + t * (xb - xa);
          if (za < eps) { xa = xc; za = eps; } else { xb = xc; zb = eps; }
        }
        float sa = xa / za, sb = xb / zb, ia = 1.0f / za, ib = 1.0f / zb;
        if (sa > sb) { std::swap(sa, sb); std::swap(ia, ib); }
        add_occluder(sa, sb, ia, ib);
      }
    }
  }
  shade(w);
  // only the groups drawn this frame were set
  for (const Face* f : drawn_groups_) group_frame_[f->shading_group] = -1;
  drawn_groups_.clear();
}

void Renderer::shade(const World& w) {
  (void)w;
  const int W = cam_.width, H = cam_.height;
  const FrameFace* faces = frame_faces_.data();
  for (int j = 0; j < H; ++j) {
    const float* zrow = invz_.data() + size_t(j) * size_t(stride_);
    const int32_t* irow = ids_.data() + size_t(j) * size_t(stride_);
    float* drow = depth_.data() + size_t(j) * size_t(W);
    uint8_t* crow = rgb_.data() + size_t(j) * size_t(W) * 3;
    const float sy = float(j) + 0.5f;
    int i = 0;
#if TP_SIM_AVX2
    if (simd_) {
      // runs of equal face id: each run is shaded 8 pixels at a time with its face's
      // coefficients in registers; a run's last group spills garbage past its end, which the
      // next run (or the padding) overwrites
      const __m256 lane = _mm256_setr_ps(0.5f, 1.5f, 2.5f, 3.5f, 4.5f, 5.5f, 6.5f, 7.5f);
      const __m256i mask = _mm256_set1_epi32(kTexMask);
      uint32_t* tx = row_texels_.data();
      auto run = [&](int a, int b) {
        const int id = irow[a];
        if (id < 0) {
          for (int q = a; q < b; q += 8) {
            _mm256_storeu_ps(drow + q, _mm256_setzero_ps());
            _mm256_storeu_si256(reinterpret_cast<__m256i*>(tx + q), _mm256_setzero_si256());
          }
          return;
        }
        const FrameFace& ff = faces[id];
        const __m256 au = _mm256_set1_ps(ff.au), av = _mm256_set1_ps(ff.av);
        const __m256 ru0 = _mm256_set1_ps(std::fma(ff.bu, sy, ff.du)), rv0 = _mm256_set1_ps(std::fma(ff.bv, sy, ff.dv));
        const __m256 cu = _mm256_set1_ps(ff.cu), cv = _mm256_set1_ps(ff.cv);
        const __m256 one = _mm256_set1_ps(1.0f);
        for (int q = a; q < b; q += 8) {
          const __m256 z = _mm256_div_ps(one, _mm256_loadu_ps(zrow + q));
          const __m256 sx = _mm256_add_ps(_mm256_set1_ps(float(q)), lane);
          const __m256 u = _mm256_fmadd_ps(z, _mm256_fmadd_ps(au, sx, ru0), cu);
          const __m256 v = _mm256_fmadd_ps(z, _mm256_fmadd_ps(av, sx, rv0), cv);
          const __m256i tu = _mm256_and_si256(_mm256_cvttps_epi32(_mm256_floor_ps(u)), mask);
          const __m256i tv = _mm256_and_si256(_mm256_cvttps_epi32(_mm256_floor_ps(v)), mask);
          const __m256i idx = _mm256_add_epi32(_mm256_slli_epi32(tv, 5), tu);
          _mm256_storeu_ps(drow + q, z);
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(tx + q),
                              _mm256_i32gather_epi32(reinterpret_cast<const int*>(ff.tex), idx, 4));
        }
      };
      int start = 0;
      for (int q = 0; q < W; q += 8) {
        // lanes whose id differs from the pixel before start a run
        const __m256i cur = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(irow + q));
        const __m256i prev = q == 0 ? _mm256_permutevar8x32_epi32(cur, _mm256_setr_epi32(0, 0, 1, 2, 3, 4, 5, 6))
                                    : _mm256_loadu_si256(reinterpret_cast<const __m256i*>(irow + q - 1));
        unsigned starts = ~unsigned(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(cur, prev)))) & 0xFFu;
        if (q == 0) starts &= ~1u;
        if (q + 8 > W) starts &= (1u << (W - q)) - 1u;
        while (starts) {
          const int p = q + __builtin_ctz(starts);
          starts &= starts - 1;
          run(start, p);
          start = p;
        }
      }
      run(start, W);
      // RGBA -> RGB, 8 pixels per two overlapping 16-byte stores
      const __m128i pack = _mm_setr_epi8(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1);
      for (int q = 0; q < W; q += 8) {
        const __m256i t = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(tx + q));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(crow + 3 * q), _mm_shuffle_epi8(_mm256_castsi256_si128(t), pack));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(crow + 3 * q + 12), _mm_shuffle_epi8(_mm256_extracti128_si256(t, 1), pack));
      }
      continue;
    }
#endif
    for (; i < W; ++i) {
      const int id = irow[i];
      uint8_t* px = crow + 3 * i;
      if (id < 0) { drow[i] = 0.0f; px[0] = px[1] = px[2] = 0; continue; }
      const FrameFace& ff = faces[id];
      const float z = 1.0f / zrow[i];
      const float sx = float(i) + 0.5f;
      const float u = std::fma(z, std::fma(ff.au, sx, std::fma(ff.bu, sy, ff.du)), ff.cu);
      const float v = std::fma(z, std::fma(ff.av, sx, std::fma(ff.bv, sy, ff.dv)), ff.cv);
      const int tu = int(std::floor(u)) & kTexMask, tv = int(std::floor(v)) & kTexMask;
      const uint32_t t = ff.tex[tv * kTexSize + tu];
      drow[i] = z;
      px[0] = uint8_t(t); px[1] = uint8_t(t >> 8); px[2] = uint8_t(t >> 16);
    }
  }
}

}  // namespace tp::sim
