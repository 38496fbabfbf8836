#include "sim/apartment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "sim/ground_truth.h"
#include "sim/renderer.h"

namespace tp::sim {
namespace {

TEST(Apartment, SameSeedSameWorldAndImages) {
  ApartmentParams p;
  World a, b, c;
  ASSERT_EQ(generate_apartment(p, 123, &a, nullptr), TP_OK);
  ASSERT_EQ(generate_apartment(p, 123, &b, nullptr), TP_OK);
  ASSERT_EQ(generate_apartment(p, 124, &c, nullptr), TP_OK);
  EXPECT_EQ(a.hash(), b.hash());
  EXPECT_NE(a.hash(), c.hash());
  EXPECT_EQ(a.grid.kind, b.grid.kind);
  Renderer r1, r2;
  ASSERT_EQ(r1.configure(CameraSpec{}, nullptr), TP_OK);
  ASSERT_EQ(r2.configure(CameraSpec{}, nullptr), TP_OK);
  const Room& rm = a.rooms[0];
  const float x = 0.5f * (rm.x0 + rm.x1), y = 0.5f * (rm.y0 + rm.y1);
  r1.render(a, x, y, 0.7f);
  r2.render(b, x, y, 0.7f);
  EXPECT_EQ(std::memcmp(r1.rgb(), r2.rgb(), 64 * 64 * 3), 0);
  EXPECT_EQ(std::memcmp(r1.depth(), r2.depth(), 64 * 64 * 4), 0);
  r2.render(c, x, y, 0.7f);
  EXPECT_NE(std::memcmp(r1.rgb(), r2.rgb(), 64 * 64 * 3), 0);
}

// The same seed gives the same world on every machine: pinned hashes (computed identically by
// -march=x86-64, x86-64-v3 and native builds). Update them only when the generator changes on
// purpose.
TEST(Apartment, GoldenHashes) {
  World w;
  ASSERT_EQ(generate_apartment(ApartmentParams{}, 0, &w, nullptr), TP_OK);
  EXPECT_EQ(w.hash(), 0x69e4c5ef9fb39f68ull);
  ASSERT_EQ(generate_apartment(ApartmentParams{}, 1, &w, nullptr), TP_OK);
  EXPECT_EQ(w.hash(), 0x6da739ce5849eecbull);
}

TEST(Apartment, RoomsDoorsFurnitureAndConnectivity) {
  ApartmentParams p;
  p.clutter = 1.0f;
  int low = 0, tall = 0;
  for (uint64_t seed = 0; seed < 8; ++seed) {
    World w;
    ASSERT_EQ(generate_apartment(p, seed, &w, nullptr), TP_OK);
    EXPECT_GE(int(w.rooms.size()), 3) << seed;
    EXPECT_LE(int(w.rooms.size()), p.max_rooms) << seed;
    const float wm = float(w.grid.width - 2) * 0.1f, hm = float(w.grid.height - 2) * 0.1f;
    EXPECT_GE(wm, p.min_size - 0.11f);
    EXPECT_LE(wm, p.max_size + 0.11f);
    EXPECT_GE(hm, p.min_size - 0.11f);
    for (uint8_t k : w.grid.kind) { low += k == kLow; tall += k == kTall; }
    // the border is wall
    for (int i = 0; i < w.grid.width; ++i) {
      EXPECT_EQ(w.grid.kind[size_t(w.grid.index(i, 0))], kWall);
      EXPECT_EQ(w.grid.kind[size_t(w.grid.index(i, w.grid.height - 1))], kWall);
    }
    // every room reachable from every other for the clearance radius
    std::vector<uint8_t> blocked;
    inflate(w.grid, p.clearance_radius, &blocked);
    int start = -1;
    for (size_t k = 0; k < blocked.size() && start < 0; ++k) if (!blocked[k]) start = int(k);
    ASSERT_GE(start, 0);
    DistanceField f;
    geodesic_field(w.grid, blocked, w.grid.center_x(start % w.grid.width), w.grid.center_y(start / w.grid.width), &f);
    std::vector<int> reach(w.rooms.size(), 0);
    for (size_t k = 0; k < blocked.size(); ++k)
      if (std::isfinite(f.dist[k]) && w.grid.room[k] >= 0) ++reach[size_t(w.grid.room[k])];
    for (size_t r = 0; r < w.rooms.size(); ++r) EXPECT_GT(reach[r], 0) << "seed " << seed << " room " << r;
    // faces: walls are occluders, textures exist for every face
    int occluders = 0;
    for (const Face& fc : w.faces) {
      occluders += fc.occluder;
      ASSERT_LT(fc.texture, w.num_textures());
    }
    EXPECT_GT(occluders, 10);
    EXPECT_FALSE(w.blocks.empty());
  }
  EXPECT_GT(low, 100);
  EXPECT_GT(tall, 20);
}

TEST(Apartment, ParametersChangeTheWorld) {
  ApartmentParams small, big;
  small.min_size = small.max_size = 6.0f;
  small.min_rooms = small.max_rooms = 2;
  big.min_size = big.max_size = 14.0f;
  big.min_rooms = big.max_rooms = 10;
  big.corridor_prob = 0.0f;
  World a, b;
  ASSERT_EQ(generate_apartment(small, 1, &a, nullptr), TP_OK);
  ASSERT_EQ(generate_apartment(big, 1, &b, nullptr), TP_OK);
  EXPECT_EQ(a.rooms.size(), 2u);
  EXPECT_EQ(b.rooms.size(), 10u);
  EXPECT_EQ(a.grid.width, 62);
  EXPECT_EQ(b.grid.width, 142);
  ApartmentParams empty;
  empty.clutter = 0.0f;
  World e;
  ASSERT_EQ(generate_apartment(empty, 1, &e, nullptr), TP_OK);
  for (uint8_t k : e.grid.kind) EXPECT_TRUE(k == kFree || k == kWall);
}

// (its speed is measured by bench_sim's BM_GenerateApartment, not asserted here)
TEST(Apartment, EverySeedOfARangeGivesAWorld) {
  ApartmentParams p;
  for (uint64_t s = 0; s < 40; ++s) {
    World w;
    ASSERT_EQ(generate_apartment(p, s, &w, nullptr), TP_OK) << "seed " << s;
    EXPECT_EQ(w.seed, s);
  }
}

TEST(Apartment, RejectsBadParameters) {
  ErrorDetail e;
  World w;
  w.seed = 77;
  ApartmentParams p;
  p.min_rooms = 0;
  EXPECT_EQ(generate_apartment(p, 1, &w, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(e.text, "rooms"), nullptr);
  p = ApartmentParams{};
  p.max_size = 2.0f;
  EXPECT_EQ(generate_apartment(p, 1, &w, &e), TP_ERR_INVALID_ARGUMENT);
  p = ApartmentParams{};
  p.clutter = 1.5f;
  EXPECT_EQ(generate_apartment(p, 1, &w, &e), TP_ERR_INVALID_ARGUMENT);
  p = ApartmentParams{};
  p.clearance_radius = 0.6f;
  EXPECT_EQ(generate_apartment(p, 1, &w, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(w.seed, 77u);  // untouched
  EXPECT_EQ(generate_apartment(ApartmentParams{}, 1, nullptr, &e), TP_ERR_NULL_ARGUMENT);
}

}  // namespace
}  // namespace tp::sim
