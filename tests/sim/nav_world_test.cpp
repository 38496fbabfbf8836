#include "sim/nav_world.h"

#include <gtest/gtest.h>

#include <cmath>

#include "sim/floorplan.h"

namespace tp::sim {
namespace {

// two rooms joined by a door at the top of a wall, a low table in the right room
const char* kTwoRooms = R"(topoplan-floorplan 1
map
##############################
#.............#..............#
#.............#..............#
#............................#
#............................#
#............................#
#............................#
#.............#.....ooo......#
#.............#.....ooo......#
#.............#..............#
#.............#..............#
##############################
end
)";

NavWorld two_rooms() {
  World w;
  EXPECT_EQ(parse_floorplan_text(kTwoRooms, 1, &w, nullptr), TP_OK);
  NavWorld nw;
  ErrorDetail e;
  EXPECT_EQ(make_nav_world(std::move(w), 1, RobotSpec(), &nw, &e), TP_OK) << e.text;
  return nw;
}

TEST(NavWorld, RegionIsFreeAndConnected) {
  const NavWorld w = two_rooms();
  ASSERT_FALSE(w.region.empty());
  for (int k : w.region) EXPECT_FALSE(w.blocked[std::size_t(k)]);
  // both rooms are one region (through the door)
  bool left = false, right = false;
  for (int k : w.region) {
    left |= w.cell_x(k) < 1.4f;
    right |= w.cell_x(k) > 1.6f;
  }
  EXPECT_TRUE(left && right);
}

TEST(NavWorld, GeneratedApartmentsAndBadSources) {
  NavWorld w;
  ErrorDetail e;
  ASSERT_EQ(make_nav_world(WorldSource(), 3, RobotSpec(), &w, &e), TP_OK) << e.text;
  EXPECT_GT(w.region.size(), 100u);
  WorldSource missing;
  missing.floorplan = "/nonexistent/plan.txt";
  NavWorld untouched = two_rooms();
  const std::size_t before = untouched.region.size();
  EXPECT_NE(make_nav_world(missing, 3, RobotSpec(), &untouched, &e), TP_OK);
  EXPECT_NE(std::string(e.text).find("nonexistent"), std::string::npos) << e.text;
  EXPECT_EQ(untouched.region.size(), before);  // unchanged on error
  // a robot wider than the rooms
  World small;
  ASSERT_EQ(parse_floorplan_text(kTwoRooms, 1, &small, nullptr), TP_OK);
  RobotSpec big;
  big.radius = 1.0f;
  EXPECT_EQ(make_nav_world(std::move(small), 1, big, &untouched, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(e.text).find("radius"), std::string::npos);
}

TEST(NavWorld, GroundTruthEdgesAreDrivableWithMargin) {
  const NavWorld w = two_rooms();
  // one wall cell is added around the plan: text column c spans x in [(c + 1) / 10, (c + 2) / 10),
  // the wall is column 14 (x 1.5-1.6) with a door over y 0.6-1.0 (0.7-0.9 for the robot's centre)
  const NodePose a{0.65f, 0.65f, 0}, b{1.05f, 0.65f, 0};           // left room, open floor
  const NodePose c{1.95f, 0.35f, 0};                               // right room, below the door
  const NodePose door_l{1.25f, 0.85f, 0}, door_r{1.85f, 0.85f, 0};  // either side of the door
  EXPECT_TRUE(edge_in_ground_truth(w, 4.0f, a, b));
  EXPECT_TRUE(edge_in_ground_truth(w, 4.0f, b, a));
  EXPECT_FALSE(edge_in_ground_truth(w, 4.0f, a, c));
  EXPECT_FALSE(straight_free(w, a.x, a.y, c.x, c.y));
  EXPECT_TRUE(straight_free(w, door_l.x, door_l.y, door_r.x, door_r.y));
  EXPECT_FALSE(edge_in_ground_truth(w, 0.3f, a, b));  // 0.4 m: out of range
  // the wall crossing sits far from the door: a large clearance; the open edge: drivable
  EXPECT_GT(boundary_clearance(w, a.x, a.y, c.x, c.y, false), 0.2f);
  // through the door: drivable, but without the extra margin, so not in E*; a small bend flips it
  EXPECT_FALSE(edge_in_ground_truth(w, 4.0f, door_l, door_r));
  EXPECT_LE(boundary_clearance(w, door_l.x, door_l.y, door_r.x, door_r.y, true), 0.15f);
  EXPECT_LE(boundary_clearance(w, a.x, a.y, b.x, b.y, true), 1.05f);
}

}  // namespace
}  // namespace tp::sim
