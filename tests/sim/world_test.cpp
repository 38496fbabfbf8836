#include "sim/world.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tp::sim {
namespace {

TEST(World, FacesFromGridCoverWallsFloorsAndObstacles) {
  World w;
  w.ceiling = 2.5f;
  w.grid.resize(12, 10, 0.1f);
  Grid& g = w.grid;
  for (int j = 0; j < 10; ++j)
    for (int i = 0; i < 12; ++i) {
      const bool border = i == 0 || j == 0 || i == 11 || j == 9;
      g.kind[size_t(g.index(i, j))] = border ? kWall : kFree;
      g.room[size_t(g.index(i, j))] = border ? -1 : 0;
    }
  g.kind[size_t(g.index(5, 5))] = kLow;
  g.top[size_t(g.index(5, 5))] = 0.5f;
  MaterialDesc m;
  const uint16_t mat = w.add_material(m);
  w.rooms.push_back(Room{0.1f, 0.1f, 1.1f, 0.9f, 0, mat, mat, mat});
  EXPECT_EQ(w.num_textures(), 2);
  w.build_faces_from_grid();
  w.finalize();
  // area of upward faces at z = 0 equals the free floor area; ceilings cover free + obstacle
  double floor_area = 0, ceil_area = 0, top_area = 0, wall_len = 0;
  int occluders = 0;
  for (const Face& f : w.faces) {
    const float dx = f.v[2][0] - f.v[0][0], dy = f.v[2][1] - f.v[0][1];
    if (f.normal[2] > 0.5f) (f.v[0][2] == 0.0f ? floor_area : top_area) += std::abs(dx * dy);
    if (f.normal[2] < -0.5f) ceil_area += std::abs(dx * dy);
    if (f.occluder) { ++occluders; wall_len += std::hypot(f.v[1][0] - f.v[0][0], f.v[1][1] - f.v[0][1]); }
  }
  EXPECT_NEAR(floor_area, 10 * 8 * 0.01 - 0.01, 1e-4);
  EXPECT_NEAR(top_area, 0.01, 1e-5);
  EXPECT_NEAR(ceil_area, 10 * 8 * 0.01, 1e-4);
  EXPECT_NEAR(wall_len, 2 * (1.0 + 0.8), 1e-4);  // the room's perimeter
  EXPECT_GE(occluders, 4);
  size_t in_blocks = 0;
  for (const FaceBlock& b : w.blocks) in_blocks += b.count;
  EXPECT_EQ(in_blocks, w.faces.size());
}

TEST(World, AddPolygonRejectsDegenerate) {
  World w;
  const float line[3][3] = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  const float a[3] = {1, 0, 0}, b[3] = {0, 1, 0}, o[3] = {0, 0, 0};
  EXPECT_FALSE(w.add_polygon(line, 3, 0, a, b, o, 1, 1));
  EXPECT_FALSE(w.add_polygon(line, 2, 0, a, b, o, 1, 1));
  EXPECT_TRUE(w.faces.empty());
}

TEST(World, TexturesAreDeterministicAndPatterned) {
  MaterialDesc m;
  m.pattern = Pattern::kChecker;
  m.seed = 5;
  std::vector<uint32_t> t1(kTexSize * kTexSize), t2(kTexSize * kTexSize);
  make_texture(m, 1.0f, t1.data());
  make_texture(m, 1.0f, t2.data());
  EXPECT_EQ(t1, t2);
  // checker: texel (0,0) near colour a, texel (8,0) near colour b
  EXPECT_NEAR(int(t1[0] & 0xFF), m.a[0], 12);
  EXPECT_NEAR(int(t1[8] & 0xFF), m.b[0], 12);
  make_texture(m, 0.5f, t2.data());
  EXPECT_LT(int(t2[0] & 0xFF), int(t1[0] & 0xFF));
}

TEST(Grid, CellOfAndKindAt) {
  Grid g;
  g.resize(4, 3, 0.5f);
  g.origin_x = -1.0f;
  g.kind[size_t(g.index(1, 2))] = kTall;
  int i, j;
  g.cell_of(-0.3f, 1.2f, &i, &j);
  EXPECT_EQ(i, 1);
  EXPECT_EQ(j, 2);
  EXPECT_EQ(g.kind_at(-0.3f, 1.2f), kTall);
  EXPECT_EQ(g.kind_at(5.0f, 0.1f), kWall);  // outside
  EXPECT_TRUE(blocks_sight(kTall));
  EXPECT_FALSE(blocks_sight(kLow));
  EXPECT_TRUE(blocks_motion(kLow));
}

}  // namespace
}  // namespace tp::sim
