// Software rasterizer for the simulator: RGB (8-bit) and metric depth (float) of a World from a
// pinhole camera whose intrinsics come from the horizontal field of view. No GPU, no window.
//
// How a frame is made (fast enough for RL: tens of thousands of 64x64 frames per second per core):
//  1. cull: face blocks outside the horizontal view wedge are skipped, the rest are visited
//     near to far; one-sided faces facing away are skipped; a 1D occlusion buffer over the
//     horizontal view angle, filled by floor-to-ceiling walls already drawn, skips whatever
//     lies entirely behind them (exact for full-height walls, at any camera pitch);
//  2. depth pass: each convex polygon is clipped against the near plane, projected, and scanned
//     row by row; 1/z (affine in screen space) is tested and written with the face id;
//  3. deferred shading: once per pixel, depth = 1/(1/z) and the texture coordinates are
//     recovered from depth and the pixel's ray (perspective-correct by construction), then
//     one texel lookup. AVX2 paths with a scalar fallback; both give the same pictures.
//
// Camera frame: x right, y down, z forward. Depth is z (distance along the optical axis),
// 0 where no face was hit. Pixel (i, j) samples the ray through (i + 0.5, j + 0.5).
#pragma once

#include <cstdint>
#include <vector>

#include "sim/world.h"
#include "topoplan/core/error.h"

namespace tp::sim {

struct CameraSpec {
  int width = 64, height = 64;
  float hfov_deg = 90.0f;
  float height_m = 1.25f;    // camera height above the floor
  float pitch_down = 0.0f;   // radians, positive looks down
  float near_m = 0.02f;
};

struct Intrinsics {
  float fx, fy, cx, cy;
};
// Square pixels: fx = fy = (width / 2) / tan(hfov / 2), principal point at the image centre.
Intrinsics intrinsics_from_hfov(int width, int height, float hfov_deg);

struct RenderStats {
  int blocks_visited = 0, faces_tested = 0, faces_drawn = 0;
};

class Renderer {
 public:
  // Validates the camera and sizes every buffer (the only allocation).
  Status configure(const CameraSpec& cam, ErrorDetail* detail);
  const CameraSpec& camera() const { return cam_; }
  const Intrinsics& intrinsics() const { return K_; }

  // Camera at (x, y, cam.height_m) looking along yaw (radians, counter-clockwise from +x).
  void render(const World& w, float x, float y, float yaw);
  // Free camera (eye in world coordinates).
  void render_eye(const World& w, const float eye[3], float yaw, float pitch_down);

  // Row-major H x W x 3 and H x W; valid until the next render.
  const uint8_t* rgb() const { return rgb_.data(); }
  const float* depth() const { return depth_.data(); }
  // The frame as the networks read it (tp::pack_rgbd_observation, the C API's layout): 4 x H x W floats, CHW,
  // R, G, B in [0, 1] then depth in metres. `out` holds 4 * width() * height() floats.
  void pack_observation(float* out) const;
  int width() const { return cam_.width; }
  int height() const { return cam_.height; }
  const RenderStats& stats() const { return stats_; }

  // Switches for tests and benchmarks (both on by default where available).
  void set_culling(bool on) { culling_ = on; }
  void set_simd(bool on);
  bool simd() const { return simd_; }

 private:
  struct FrameFace {  // per visible face: texture and the affine texture coefficients
    const uint32_t* tex;
    float cu, au, bu, du, cv, av, bv, dv;
  };
  void setup_wedge(float pitch_down);
  bool occluded(float smin, float smax, float max_invz) const;
  void add_occluder(float sa, float sb, float inv_a, float inv_b);
  void draw_face(const World& w, const struct Face& f, int id);
  void shade(const World& w);

  CameraSpec cam_;
  Intrinsics K_{};
  int stride_ = 0;
  std::vector<float> invz_;
  std::vector<int32_t> ids_;
  std::vector<uint8_t> rgb_;
  std::vector<float> depth_;
  std::vector<FrameFace> frame_faces_;
  std::vector<int32_t> group_frame_;  // shading group -> frame face id, -1 when unused
  std::vector<const Face*> drawn_groups_;
  std::vector<float> xl_, xr_;       // per-row span bounds of the polygon being drawn
  std::vector<uint32_t> row_texels_; // one row of shaded texels before packing to RGB
  struct BlockRef { float dist2; uint32_t block, fp; bool operator<(const BlockRef& o) const { return dist2 < o.dist2 || (dist2 == o.dist2 && block < o.block); } };
  std::vector<BlockRef> block_order_;
  struct BlockFootprint { float smin, smax, zmin; };
  std::vector<BlockFootprint> block_fp_;
  // horizontal view wedge and occlusion bins over s = lateral / forward
  float wedge_pitch_ = 1e9f;
  bool wedge_ok_ = false;
  float s_max_ = 1.0f;
  static constexpr int kBins = 128;
  float bin_w_ = 0.0f;
  float occ_[kBins], lp_end_[kBins], lp_val_[kBins], rp_start_[kBins], rp_val_[kBins];
  // per-frame camera basis (right, down, forward) and eye
  float r_[3], d_[3], f_[3], eye_[3];
  float fh_[2], rh_[2];  // horizontal forward and right
  bool culling_ = true;
  bool simd_ = false;
  RenderStats stats_;
};

}  // namespace tp::sim
