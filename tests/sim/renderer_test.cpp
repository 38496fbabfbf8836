#include "sim/renderer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "sim/apartment.h"
#include "sim/ground_truth.h"
#include "topoplan/core/rng.h"

namespace tp::sim {
namespace {

constexpr uint32_t kRed = 0xFF0000FFu, kBlue = 0xFFFF0000u;

// A world with two hand-made textures: 0 = red for u < 16 else blue, 1 = all red.
World two_colour_world() {
  World w;
  w.texels.assign(2 * kTexSize * kTexSize, kRed);
  for (int v = 0; v < kTexSize; ++v)
    for (int u = kTexSize / 2; u < kTexSize; ++u) w.texels[size_t(v * kTexSize + u)] = kBlue;
  return w;
}

Renderer make_renderer(int w = 64, int h = 64, float hfov = 90.0f) {
  Renderer r;
  CameraSpec c;
  c.width = w;
  c.height = h;
  c.hfov_deg = hfov;
  ErrorDetail e;
  EXPECT_EQ(r.configure(c, &e), TP_OK) << e.text;
  return r;
}

uint32_t pixel(const Renderer& r, int i, int j) {
  const uint8_t* p = r.rgb() + (size_t(j) * size_t(r.width()) + size_t(i)) * 3;
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | 0xFF000000u;
}

TEST(Renderer, IntrinsicsFromHfov) {
  const Intrinsics k = intrinsics_from_hfov(64, 48, 90.0f);
  EXPECT_NEAR(k.fx, 32.0f, 1e-4f);
  EXPECT_NEAR(k.fy, 32.0f, 1e-4f);
  EXPECT_FLOAT_EQ(k.cx, 32.0f);
  EXPECT_FLOAT_EQ(k.cy, 24.0f);
  const Intrinsics k60 = intrinsics_from_hfov(100, 100, 60.0f);
  EXPECT_NEAR(k60.fx, 50.0f / std::tan(30.0f * 3.14159265f / 180.0f), 1e-3f);
}

TEST(Renderer, WallAtKnownDistanceHasThatDepthEverywhere) {
  for (float dist : {0.5f, 2.0f, 7.25f}) {
    World w = two_colour_world();
    // a big wall at x = dist facing -x (towards the camera at the origin looking +x)
    const float v[4][3] = {{dist, 50, -50}, {dist, -50, -50}, {dist, -50, 50}, {dist, 50, 50}};
    const float ua[3] = {0, 1, 0}, va[3] = {0, 0, 1}, org[3] = {0, 0, 0};
    ASSERT_TRUE(w.add_polygon(v, 4, 1, ua, va, org, 16, 16));
    EXPECT_LT(w.faces[0].normal[0], -0.99f);
    w.finalize();
    for (bool simd : {false, true}) {
      Renderer r = make_renderer(64, 48);
      r.set_simd(simd);
      const float eye[3] = {0, 0, 0};
      r.render_eye(w, eye, 0.0f, 0.0f);
      for (int k = 0; k < 64 * 48; ++k) ASSERT_NEAR(r.depth()[k], dist, dist * 1e-6f) << k;
    }
  }
}

TEST(Renderer, SmallWallCoversExactlyItsProjection) {
  World w = two_colour_world();
  // 2 m x 2 m wall at 2 m: projects to [16, 48) x [16, 48) at 64x64, hfov 90 (fx = 32)
  const float v[4][3] = {{2, 1, -1}, {2, -1, -1}, {2, -1, 1}, {2, 1, 1}};
  const float ua[3] = {0, -1, 0}, va[3] = {0, 0, -1}, org[3] = {0, 1, 1};
  ASSERT_TRUE(w.add_polygon(v, 4, 0, ua, va, org, 16, 16));
  w.finalize();
  Renderer r = make_renderer();
  const float eye[3] = {0, 0, 0};
  r.render_eye(w, eye, 0.0f, 0.0f);
  for (int j = 0; j < 64; ++j)
    for (int i = 0; i < 64; ++i) {
      const bool inside = i >= 16 && i < 48 && j >= 16 && j < 48;
      const float d = r.depth()[j * 64 + i];
      if (!inside) {
        EXPECT_EQ(d, 0.0f) << i << "," << j;
        EXPECT_EQ(pixel(r, i, j), 0xFF000000u);
        continue;
      }
      EXPECT_NEAR(d, 2.0f, 1e-5f);
      // u = (1 - y) * 16 texels: the left half of the image (y > 0) is red, the right blue
      EXPECT_EQ(pixel(r, i, j), i < 32 ? kRed : kBlue) << i << "," << j;
    }
}

TEST(Renderer, FloorTextureIsPerspectiveCorrect) {
  World w = two_colour_world();
  // floor 1 m below the eye from x = 0.5 to 40; u = 16 x: red for x mod 2 in [0, 1)
  const float v[4][3] = {{0.5f, -40, -1}, {40, -40, -1}, {40, 40, -1}, {0.5f, 40, -1}};
  const float ua[3] = {1, 0, 0}, va[3] = {0, 1, 0}, org[3] = {0, 0, 0};
  ASSERT_TRUE(w.add_polygon(v, 4, 0, ua, va, org, 16, 16));
  EXPECT_GT(w.faces[0].normal[2], 0.99f);
  w.finalize();
  Renderer r = make_renderer();
  const float eye[3] = {0, 0, 0};
  r.render_eye(w, eye, 0.0f, 0.0f);
  int checked = 0;
  for (int j = 33; j < 64; ++j) {
    const float yn = (float(j) + 0.5f - 32.0f) / 32.0f;
    const float x = 1.0f / yn;  // the ray hits the floor at forward distance 1 / yn
    if (x < 0.5f) continue;
    const float frac = x - 2.0f * std::floor(x / 2.0f);
    if (std::abs(frac - 1.0f) < 0.02f || frac < 0.02f || frac > 1.98f) continue;  // stripe borders
    for (int i = 0; i < 64; ++i) {
      EXPECT_NEAR(r.depth()[j * 64 + i], x, x * 1e-5f);
      EXPECT_EQ(pixel(r, i, j), frac < 1.0f ? kRed : kBlue) << "row " << j << " x " << x;
      ++checked;
    }
  }
  EXPECT_GT(checked, 64 * 20);
  for (int j = 0; j <= 32; ++j) EXPECT_EQ(r.depth()[j * 64 + 5], 0.0f);  // above the horizon
}

TEST(Renderer, PolygonCrossingTheNearPlaneIsClipped) {
  World w = two_colour_world();
  // a side wall at y = -0.5 (on the camera's right) from 3 m behind to 6 m ahead, facing +y
  const float v[4][3] = {{-3, -0.5f, 2}, {6, -0.5f, 2}, {6, -0.5f, -2}, {-3, -0.5f, -2}};
  const float ua[3] = {1, 0, 0}, va[3] = {0, 0, 1}, org[3] = {0, 0, 0};
  ASSERT_TRUE(w.add_polygon(v, 4, 1, ua, va, org, 16, 16));
  // and a triangle crossing the near plane on the left, at y = +0.5
  const float t[3][3] = {{-2, 0.5f, -1}, {4, 0.5f, -1}, {4, 0.5f, 1}};
  ASSERT_TRUE(w.add_polygon(t, 3, 1, ua, va, org, 16, 16));
  w.finalize();
  for (bool cull : {false, true}) {
    Renderer r = make_renderer();
    r.set_culling(cull);
    const float eye[3] = {0, 0, 0};
    r.render_eye(w, eye, 0.0f, 0.0f);
    int covered = 0;
    for (int j = 0; j < 64; ++j)
      for (int i = 0; i < 64; ++i) {
        const float d = r.depth()[j * 64 + i];
        ASSERT_TRUE(std::isfinite(d));
        const float xn = (float(i) + 0.5f - 32.0f) / 32.0f, yn = (float(j) + 0.5f - 32.0f) / 32.0f;
        if (xn > 0) {
          const float z = 0.5f / xn;  // depth where the ray meets y = -0.5
          const bool hit = z <= 6.0f && std::abs(yn * z) <= 2.0f;
          const bool edge = std::abs(z - 6.0f) < 0.1f || std::abs(std::abs(yn * z) - 2.0f) < 0.1f;
          if (edge) continue;
          if (hit) {
            EXPECT_NEAR(d, z, z * 1e-5f) << i << "," << j;
            ++covered;
          } else {
            EXPECT_EQ(d, 0.0f) << i << "," << j;
          }
        }
      }
    EXPECT_GT(covered, 500);
    // the triangle (left half): points with depth z lie at y = +0.5 on the plane
    int tri = 0;
    for (int j = 0; j < 64; ++j)
      for (int i = 0; i < 32; ++i)
        if (r.depth()[j * 64 + i] > 0) {
          const float xn = (float(i) + 0.5f - 32.0f) / 32.0f;
          EXPECT_NEAR(-xn * r.depth()[j * 64 + i], 0.5f, 1e-4f);
          ++tri;
        }
    EXPECT_GT(tri, 100);
  }
}

TEST(Renderer, BackFacesAreNotDrawn) {
  World w = two_colour_world();
  const float v[4][3] = {{2, -1, -1}, {2, 1, -1}, {2, 1, 1}, {2, -1, 1}};  // normal +x: away
  const float ua[3] = {0, 1, 0}, va[3] = {0, 0, 1}, org[3] = {0, 0, 0};
  ASSERT_TRUE(w.add_polygon(v, 4, 0, ua, va, org, 16, 16));
  w.finalize();
  Renderer r = make_renderer();
  const float eye[3] = {0, 0, 0};
  r.render_eye(w, eye, 0.0f, 0.0f);
  for (int k = 0; k < 64 * 64; ++k) ASSERT_EQ(r.depth()[k], 0.0f);
}

TEST(Renderer, CullingAndSimdDoNotChangeThePicture) {
  ApartmentParams p;
  World w;
  ASSERT_EQ(generate_apartment(p, 11, &w, nullptr), TP_OK);
  std::vector<uint8_t> blocked;
  inflate(w.grid, 0.1f, &blocked);
  Rng rng(5);
  int poses = 0, differing = 0;
  for (int n = 0; n < 400 && poses < 40; ++n) {
    const int k = int(rng.below(uint32_t(blocked.size())));
    if (blocked[size_t(k)]) continue;
    const float x = w.grid.center_x(k % w.grid.width), y = w.grid.center_y(k / w.grid.width);
    const float yaw = rng.uniform(-3.14159f, 3.14159f);
    struct Cam { int w, h; float fov; };
    for (const Cam cam : {Cam{64, 64, 90.0f}, Cam{96, 48, 120.0f}, Cam{50, 30, 75.0f}})
    for (float pitch : {0.0f, 0.3f, -0.4f, 1.1f}) {
      Renderer ref = make_renderer(cam.w, cam.h, cam.fov);
      ref.set_culling(false);
      ref.set_simd(false);
      const float eye[3] = {x, y, 1.25f};
      ref.render_eye(w, eye, yaw, pitch);
      Renderer fast = make_renderer(cam.w, cam.h, cam.fov);
      fast.render_eye(w, eye, yaw, pitch);
      EXPECT_LE(fast.stats().faces_drawn, ref.stats().faces_drawn);
      const size_t n = size_t(cam.w) * size_t(cam.h);
      if (std::memcmp(ref.rgb(), fast.rgb(), n * 3) != 0 || std::memcmp(ref.depth(), fast.depth(), n * 4) != 0)
        ++differing;
    }
    ++poses;
  }
  EXPECT_EQ(differing, 0);
}

TEST(Renderer, AnySizeRenders) {
  ApartmentParams p;
  World w;
  ASSERT_EQ(generate_apartment(p, 3, &w, nullptr), TP_OK);
  const Room& rm = w.rooms[0];
  for (auto wh : {std::pair<int, int>{1, 1}, {13, 7}, {64, 64}, {160, 120}}) {
    Renderer r = make_renderer(wh.first, wh.second);
    r.render(w, 0.5f * (rm.x0 + rm.x1), 0.5f * (rm.y0 + rm.y1), 0.3f);
    int hit = 0;
    for (int k = 0; k < wh.first * wh.second; ++k) hit += r.depth()[k] > 0;
    EXPECT_GT(hit, wh.first * wh.second * 9 / 10);  // closed rooms: (almost) every ray hits
  }
}

TEST(Renderer, RejectsBadCamera) {
  Renderer r;
  ErrorDetail e;
  CameraSpec c;
  c.width = 0;
  EXPECT_EQ(r.configure(c, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(e.text, "image size"), nullptr);
  c = CameraSpec{};
  c.hfov_deg = 180.0f;
  EXPECT_EQ(r.configure(c, &e), TP_ERR_INVALID_ARGUMENT);
  c = CameraSpec{};
  c.near_m = 0.0f;
  EXPECT_EQ(r.configure(c, &e), TP_ERR_INVALID_ARGUMENT);
  c = CameraSpec{};
  c.pitch_down = NAN;
  EXPECT_EQ(r.configure(c, &e), TP_ERR_INVALID_ARGUMENT);
}

TEST(Renderer, PackedObservationIsChwRgbThenDepth) {
  World w;
  ASSERT_EQ(generate_apartment(ApartmentParams(), 3, &w, nullptr), TP_OK);
  Renderer r = make_renderer(32, 24);
  r.render(w, w.grid.center_x(w.grid.width / 2), w.grid.center_y(w.grid.height / 2), 0.7f);
  const int hw = 32 * 24;
  std::vector<float> obs(std::size_t(4) * hw, -1.0f);
  r.pack_observation(obs.data());
  for (int k = 0; k < hw; ++k) {
    for (int ch = 0; ch < 3; ++ch) ASSERT_NEAR(obs[std::size_t(ch * hw + k)], float(r.rgb()[3 * k + ch]) / 255.0f, 1e-7f);
    ASSERT_EQ(obs[std::size_t(3 * hw + k)], r.depth()[k]);
  }
}

}  // namespace
}  // namespace tp::sim
