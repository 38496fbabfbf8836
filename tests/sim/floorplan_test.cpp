#include "sim/floorplan.h"

#include <gtest/gtest.h>

#include "sim/png_test_helpers.h"

#include <cstring>
#include <fstream>

#include "sim/png_io.h"

namespace tp::sim {
namespace {

const std::string kPlans = std::string(TOPOPLAN_SOURCE_DIR) + "/examples/floorplans/";

const char* kText = R"(# a test plan
topoplan-floorplan 1
resolution 0.1
ceiling 2.4
map
#######
#..o..#
#.T...#
#######
end
)";

TEST(Floorplan, TextCellsLandWhereWritten) {
  World w;
  ErrorDetail e;
  ASSERT_EQ(parse_floorplan_text(kText, 1, &w, &e), TP_OK) << e.text;
  EXPECT_EQ(w.grid.width, 7 + 2);
  EXPECT_EQ(w.grid.height, 4 + 2);
  EXPECT_FLOAT_EQ(w.ceiling, 2.4f);
  // first map row is north: 'o' at text row 1 col 3 -> grid (3 + 1, (4 - 1 - 1) + 1)
  EXPECT_EQ(w.grid.kind[size_t(w.grid.index(4, 3))], kLow);
  EXPECT_EQ(w.grid.kind[size_t(w.grid.index(3, 2))], kTall);
  EXPECT_EQ(w.grid.kind[size_t(w.grid.index(2, 2))], kFree);
  EXPECT_EQ(w.grid.kind[size_t(w.grid.index(0, 0))], kWall);
  EXPECT_FALSE(w.faces.empty());
  World again;
  ASSERT_EQ(parse_floorplan_text(kText, 1, &again, &e), TP_OK);
  EXPECT_EQ(w.hash(), again.hash());  // textures assigned deterministically
}

TEST(Floorplan, ExampleFilesLoadWithRooms) {
  World t, p;
  ErrorDetail e;
  ASSERT_EQ(load_floorplan(kPlans + "two_rooms.txt", 0.05f, 3, &t, &e), TP_OK) << e.text;
  EXPECT_EQ(t.rooms.size(), 2u);  // the door splits the free space in two rooms
  ASSERT_EQ(load_floorplan(kPlans + "small_flat.png", 0.05f, 3, &p, &e), TP_OK) << e.text;
  EXPECT_EQ(p.grid.width, 90 + 2);
  EXPECT_EQ(p.grid.height, 70 + 2);
  EXPECT_GE(p.rooms.size(), 3u);
  int low = 0, tall = 0;
  for (uint8_t k : p.grid.kind) { low += k == kLow; tall += k == kTall; }
  EXPECT_GT(low, 50);
  EXPECT_GT(tall, 20);
}

TEST(Floorplan, PngPixelMeaningAndScale) {
  // 40 x 20 px at 0.05 m/px = 2 m x 1 m; left half free, a low block, a tall block, a wall
  std::vector<uint8_t> px(40 * 20, 255);
  auto rect = [&](int x0, int y0, int x1, int y1, uint8_t v) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) px[size_t(y * 40 + x)] = v;
  };
  rect(20, 0, 22, 20, 10);   // wall column at x = 1.0 .. 1.1 m
  rect(4, 0, 8, 4, 150);     // low block in the top-left corner (north-west)
  rect(28, 16, 32, 20, 100); // tall block bottom (south) right
  const std::string path = std::string(::testing::TempDir()) + "plan.png";
  ASSERT_EQ(testing::write_png(path, px.data(), 40, 20, 1, nullptr), TP_OK);
  World w;
  ErrorDetail e;
  ASSERT_EQ(load_floorplan_png(path, 0.05f, 1, &w, &e), TP_OK) << e.text;
  EXPECT_EQ(w.grid.width, 20 + 2);
  EXPECT_EQ(w.grid.height, 10 + 2);
  auto kind = [&](float x, float y) { return w.grid.kind_at(x + 0.1f, y + 0.1f); };  // +1 border cell
  EXPECT_EQ(kind(1.05f, 0.5f), kWall);
  EXPECT_EQ(kind(0.3f, 0.95f), kLow);   // north-west
  EXPECT_EQ(kind(1.5f, 0.05f), kTall);  // south-east
  EXPECT_EQ(kind(0.5f, 0.5f), kFree);
  // coarser pixels than cells: 0.2 m/px
  ASSERT_EQ(load_floorplan_png(path, 0.2f, 1, &w, &e), TP_OK);
  EXPECT_EQ(w.grid.width, 80 + 2);
}

TEST(Floorplan, MalformedInputsGetClearErrors) {
  struct Case { const char* name; std::string text; Status status; const char* needle; };
  const std::vector<Case> cases = {
      {"no header", "map\n###\n", TP_ERR_PARSE, "topoplan-floorplan"},
      {"version", "topoplan-floorplan 7\nmap\n#.#\n", TP_ERR_BAD_VERSION, "version 7"},
      {"bad char", "topoplan-floorplan 1\nmap\n#####\n#.x.#\n#####\n", TP_ERR_PARSE, "line 4 column 3"},
      {"no map", "topoplan-floorplan 1\nresolution 0.1\n", TP_ERR_PARSE, "map"},
      {"bad number", "topoplan-floorplan 1\nresolution abc\nmap\n#.#\n", TP_ERR_PARSE, "resolution"},
      {"bad resolution", "topoplan-floorplan 1\nresolution 3\nmap\n#.#\n", TP_ERR_INVALID_ARGUMENT, "resolution"},
      {"unknown key", "topoplan-floorplan 1\ncolour red\nmap\n#.#\n", TP_ERR_PARSE, "colour"},
      {"all wall", "topoplan-floorplan 1\nmap\n###\n###\n", TP_ERR_INVALID_ARGUMENT, "no free"},
      {"bad ceiling", "topoplan-floorplan 1\nceiling 0.5\nmap\n#.#\n", TP_ERR_INVALID_ARGUMENT, "ceiling"},
  };
  for (const auto& c : cases) {
    World w;
    w.seed = 99;
    ErrorDetail e;
    EXPECT_EQ(parse_floorplan_text(c.text, 1, &w, &e), c.status) << c.name;
    EXPECT_NE(std::strstr(e.text, c.needle), nullptr) << c.name << ": " << e.text;
    EXPECT_EQ(w.seed, 99u) << c.name;
  }
  World w;
  ErrorDetail e;
  EXPECT_EQ(load_floorplan("/nonexistent/plan.txt", 0.05f, 1, &w, &e), TP_ERR_IO);
  EXPECT_EQ(load_floorplan("/nonexistent/plan.png", 0.05f, 1, &w, &e), TP_ERR_IO);
  EXPECT_EQ(load_floorplan("plan.bmp", 0.05f, 1, &w, &e), TP_ERR_UNSUPPORTED);
  EXPECT_EQ(load_floorplan(kPlans + "small_flat.png", 0.0f, 1, &w, &e), TP_ERR_INVALID_ARGUMENT);
}

}  // namespace
}  // namespace tp::sim
