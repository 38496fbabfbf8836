#include "sim/robot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>

#include "sim/apartment.h"
#include "sim/ground_truth.h"

namespace tp::sim {
namespace {

const std::string kRobots = std::string(TOPOPLAN_SOURCE_DIR) + "/examples/robots/";

TEST(Urdf, HabitatAgent) {
  RobotSpec r;
  ErrorDetail e;
  ASSERT_EQ(load_robot_urdf(kRobots + "habitat_agent.urdf", &r, &e), TP_OK) << e.text;
  EXPECT_EQ(r.name, "habitat_agent");
  EXPECT_NEAR(r.radius, 0.1f, 1e-6f);
  EXPECT_NEAR(r.camera_height, 1.25f, 1e-6f);
  EXPECT_NEAR(r.camera_pitch_down, 0.0f, 1e-6f);
  EXPECT_NEAR(r.hfov_deg, 90.0f, 1e-4f);
  EXPECT_EQ(r.image_width, 64);
  EXPECT_EQ(r.image_height, 64);
  EXPECT_TRUE(r.camera_from_urdf);
}

TEST(Urdf, TurtlebotLikeWithGazeboCamera) {
  RobotSpec r;
  ErrorDetail e;
  ASSERT_EQ(load_robot_urdf(kRobots + "turtlebot3_waffle_like.urdf", &r, &e), TP_OK) << e.text;
  // farthest corner of the 0.281 x 0.306 box centred 0.064 m behind the turning centre
  EXPECT_NEAR(r.radius, std::hypot(0.1405 + 0.064, 0.153), 1e-5);
  EXPECT_NEAR(r.camera_height, 0.12f, 1e-5f);
  EXPECT_NEAR(r.camera_pitch_down, 0.0872665f, 1e-5f);
  EXPECT_NEAR(r.hfov_deg, 1.2043f * 180.0f / 3.14159265f, 1e-3f);
  EXPECT_TRUE(r.camera_from_urdf);
}

const char* kMinimal = R"(<?xml version="1.0"?>
<robot name="r">
  <link name="base"><collision><geometry><sphere radius="0.3"/></geometry></collision></link>
  <link name="front_camera"/>
  <joint name="j" type="fixed"><parent link="base"/><child link="front_camera"/>
    <origin xyz="0.1 0 0.8" rpy="0 0.2 0"/></joint>
</robot>)";

TEST(Urdf, FallbackWithoutCameraElement) {
  RobotSpec r;
  r.hfov_deg = 33.0f;
  ErrorDetail e;
  ASSERT_EQ(parse_robot_urdf(kMinimal, &r, &e), TP_OK) << e.text;
  EXPECT_NEAR(r.radius, 0.3f, 1e-6f);
  EXPECT_NEAR(r.camera_height, 0.8f, 1e-6f);
  EXPECT_NEAR(r.camera_pitch_down, 0.2f, 1e-6f);
  EXPECT_FALSE(r.camera_from_urdf);
  EXPECT_FLOAT_EQ(r.hfov_deg, 90.0f);
  EXPECT_EQ(r.image_width, 64);
}

struct BadCase {
  const char* name;
  std::string xml;
  Status status;
  const char* needle;
};

std::string replace(std::string s, const std::string& a, const std::string& b) {
  const size_t p = s.find(a);
  EXPECT_NE(p, std::string::npos) << a;
  if (p != std::string::npos) s.replace(p, a.size(), b);
  return s;
}

// Link trees urdfdom cannot walk: a joint whose parent is its child hung `sim --robot` forever
// (the camera's walk to the root looped); cycles, second parents and links attached to nothing
// are refused by name before urdfdom builds them (it leaked their owning cycles), and a cycle in
// what urdfdom built is refused after.
TEST(Urdf, CyclesAndLinksAttachedToNothingAreRefused) {
  const std::string ok = kMinimal;
  const std::string arm = "<link name=\"arm\"/><link name=\"hand\"/>";
  const std::vector<BadCase> cases = {
      {"own parent", replace(ok, "<parent link=\"base\"/>", "<parent link=\"front_camera\"/>"), TP_ERR_PARSE,
       "its own parent"},
      {"two links in a cycle",
       replace(ok, "</robot>",
               arm + "<joint name=\"a\" type=\"fixed\"><parent link=\"arm\"/><child link=\"hand\"/></joint>"
                     "<joint name=\"b\" type=\"fixed\"><parent link=\"hand\"/><child link=\"arm\"/></joint></robot>"),
       TP_ERR_PARSE, "cycle"},
      {"everything in a cycle",
       replace(ok, "</robot>", "<joint name=\"back\" type=\"fixed\"><parent link=\"front_camera\"/><child link=\"base\"/></joint></robot>"),
       TP_ERR_PARSE, "cycle"},
      {"two parents",
       replace(ok, "</robot>", arm + "<joint name=\"k\" type=\"fixed\"><parent link=\"arm\"/><child link=\"front_camera\"/></joint></robot>"),
       TP_ERR_PARSE, "two parents"},
      {"orphan link", replace(ok, "</robot>", "<link name=\"loose\"/></robot>"), TP_ERR_PARSE, "attached to nothing"},
      {"duplicate link", replace(ok, "</robot>", "<link name=\"base\"/></robot>"), TP_ERR_PARSE, "defined twice"},
      {"joint without child", replace(ok, "<child link=\"front_camera\"/>", ""), TP_ERR_PARSE, "<child"},
      {"no links", "<?xml version=\"1.0\"?><robot name=\"r\"/>", TP_ERR_PARSE, "no <link>"},
      // found by fuzz_urdf (leaks): tinyxml2 reads "<  child" as the joint's child, urdfdom's
      // own parser skipped it and took the next one, so urdfdom built a link that is its own
      // parent; a second <child> is refused, and urdfdom reads what tinyxml2 read
      {"a tag the two XML parsers read differently",
       replace(ok, "<child link=\"front_camera\"/>", "<  child link=\"front_camera\"/><child link=\"base\"/>"),
       TP_ERR_PARSE, "two <child>"},
      {"two parents in one joint",
       replace(ok, "<parent link=\"base\"/>", "<parent link=\"base\"/><parent link=\"front_camera\"/>"),
       TP_ERR_PARSE, "two <parent>"},
  };
  for (const auto& c : cases) {
    RobotSpec r;
    r.radius = 0.77f;
    ErrorDetail e;
    EXPECT_EQ(parse_robot_urdf(c.xml, &r, &e), c.status) << c.name;
    EXPECT_NE(std::strstr(e.text, c.needle), nullptr) << c.name << ": " << e.text;
    EXPECT_FLOAT_EQ(r.radius, 0.77f) << c.name;
  }
}

// The two inputs with which fuzz_urdf found leaks inside urdfdom (tests/data/fuzz): both are
// refused now, and under the asan preset LeakSanitizer fails this test if anything leaks.
TEST(Urdf, FuzzFindingsAreRefusedWithoutLeaks) {
  for (const char* name : {"urdf_leak_cycle.urdf", "urdf_leak_urdfdom_error.urdf"}) {
    std::ifstream in(std::string(TOPOPLAN_TEST_DATA_DIR) + "/fuzz/" + name, std::ios::binary);
    ASSERT_TRUE(in) << name;
    const std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    RobotSpec r;
    r.radius = 0.77f;
    ErrorDetail e;
    EXPECT_EQ(parse_robot_urdf(xml, &r, &e), TP_ERR_PARSE) << name;
    EXPECT_GT(std::strlen(e.text), 0u) << name;
    EXPECT_FLOAT_EQ(r.radius, 0.77f) << name;
  }
}

TEST(Urdf, MalformedAndIncompleteFilesGetClearErrors) {
  const std::string ok = kMinimal;
  const std::vector<BadCase> cases = {
      {"broken xml", replace(ok, "</robot>", ""), TP_ERR_PARSE, "malformed XML"},
      {"no robot", "<?xml version=\"1.0\"?><robut/>", TP_ERR_PARSE, "no <robot>"},
      {"dangling joint", replace(ok, "<child link=\"front_camera\"/>", "<child link=\"nowhere\"/>"), TP_ERR_PARSE, "'nowhere'"},
      {"no collision", replace(ok, "<collision><geometry><sphere radius=\"0.3\"/></geometry></collision>", ""), TP_ERR_PARSE,
       "no collision"},
      {"mesh", replace(ok, "<sphere radius=\"0.3\"/>", "<mesh filename=\"base.stl\"/>"), TP_ERR_UNSUPPORTED, "mesh"},
      {"no camera", replace(replace(ok, "front_camera", "front_link"), "front_camera", "front_link"), TP_ERR_PARSE, "no camera"},
      {"bad hfov", replace(ok, "</robot>", "<sensor name=\"s\"><parent link=\"front_camera\"/><camera><image width=\"64\" height=\"64\" hfov=\"7\"/></camera></sensor></robot>"),
       TP_ERR_PARSE, "hfov"},
      {"sensor without numbers", replace(ok, "</robot>", "<sensor name=\"s\"><parent link=\"front_camera\"/><camera><image width=\"x\"/></camera></sensor></robot>"),
       TP_ERR_PARSE, "numeric"},
      {"sensor on missing link", replace(ok, "</robot>", "<sensor name=\"s\"><parent link=\"ghost\"/><camera/></sensor></robot>"),
       TP_ERR_PARSE, "ghost"},
      {"camera under the floor", replace(ok, "0.1 0 0.8", "0.1 0 -0.5"), TP_ERR_PARSE, "height"},
  };
  for (const auto& c : cases) {
    RobotSpec r;
    r.radius = 0.77f;
    ErrorDetail e;
    EXPECT_EQ(parse_robot_urdf(c.xml, &r, &e), c.status) << c.name;
    EXPECT_NE(std::strstr(e.text, c.needle), nullptr) << c.name << ": " << e.text;
    EXPECT_FLOAT_EQ(r.radius, 0.77f) << c.name;  // output untouched
  }
  RobotSpec r;
  ErrorDetail e;
  EXPECT_EQ(load_robot_urdf("/nonexistent/robot.urdf", &r, &e), TP_ERR_IO);
}

Grid box_room() {
  Grid g;
  g.resize(40, 30, 0.1f);
  for (int j = 0; j < 30; ++j)
    for (int i = 0; i < 40; ++i)
      if (i == 0 || j == 0 || i == 39 || j == 29) g.kind[size_t(g.index(i, j))] = kWall;
  return g;
}

TEST(Motion, ForwardTurnStopAndCollisionStops) {
  Grid g = box_room();
  std::vector<uint8_t> blocked;
  RobotSpec r;
  inflate(g, r.radius, &blocked);
  ActuationNoise none;
  Pose2 p{1.0f, 1.5f, 0.0f};
  MoveResult m = apply_action(g, blocked, r, none, nullptr, Action::Forward, &p);
  EXPECT_FALSE(m.collided);
  EXPECT_NEAR(p.x, 1.25f, 1e-5f);
  EXPECT_NEAR(m.distance, 0.25f, 1e-5f);
  apply_action(g, blocked, r, none, nullptr, Action::TurnLeft, &p);
  EXPECT_NEAR(p.yaw, 10.0f * 3.14159265f / 180.0f, 1e-5f);
  apply_action(g, blocked, r, none, nullptr, Action::TurnRight, &p);
  apply_action(g, blocked, r, none, nullptr, Action::TurnRight, &p);
  EXPECT_NEAR(p.yaw, -10.0f * 3.14159265f / 180.0f, 1e-5f);
  const Pose2 before = p;
  apply_action(g, blocked, r, none, nullptr, Action::Stop, &p);
  EXPECT_EQ(std::memcmp(&before, &p, sizeof p), 0);
  // drive east into the wall at x = 3.9: stops at the last free sub-step, no sliding in y
  p = {3.3f, 1.5f, 0.0f};
  for (int k = 0; k < 6; ++k) m = apply_action(g, blocked, r, none, nullptr, Action::Forward, &p);
  EXPECT_TRUE(m.collided);
  EXPECT_FLOAT_EQ(p.y, 1.5f);
  EXPECT_LT(p.x, 3.9f - r.radius + 1e-4f);
  EXPECT_GT(p.x, 3.9f - r.radius - 0.1f - 0.03f);
  EXPECT_TRUE(pose_free(g, blocked, p.x, p.y));
}

TEST(Motion, NoiseIsSeeded) {
  Grid g = box_room();
  std::vector<uint8_t> blocked;
  RobotSpec r;
  inflate(g, r.radius, &blocked);
  ActuationNoise n{0.1f, 2.0f, 2.0f};
  auto run = [&](uint64_t seed) {
    Rng rng(seed);
    Pose2 p{2.0f, 1.5f, 0.3f};
    for (int k = 0; k < 20; ++k) apply_action(g, blocked, r, n, &rng, Action(k % 3), &p);  // forward, left, right
    return p;
  };
  const Pose2 a = run(1), b = run(1), c = run(2);
  EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0);
  EXPECT_NE(std::memcmp(&a, &c, sizeof a), 0);
}

// exact disc-versus-square test against every blocking cell near the robot
bool disc_clear(const Grid& g, float x, float y, float r) {
  int ci, cj;
  g.cell_of(x, y, &ci, &cj);
  const int reach = int(std::ceil(r / g.resolution)) + 1;
  for (int j = cj - reach; j <= cj + reach; ++j)
    for (int i = ci - reach; i <= ci + reach; ++i) {
      if (g.in_bounds(i, j) && !blocks_motion(g.kind[size_t(g.index(i, j))])) continue;
      const float x0 = g.origin_x + float(i) * g.resolution, y0 = g.origin_y + float(j) * g.resolution;
      const float dx = std::max({x0 - x, 0.0f, x - (x0 + g.resolution)});
      const float dy = std::max({y0 - y, 0.0f, y - (y0 + g.resolution)});
      if (dx * dx + dy * dy < r * r) return false;
    }
  return true;
}

TEST(Motion, LongRandomWalksNeverIntersectWalls) {
  ApartmentParams ap;
  ap.clutter = 1.0f;
  for (float radius : {0.1f, 0.2554f}) {
    for (uint64_t seed = 0; seed < 3; ++seed) {
      World w;
      ASSERT_EQ(generate_apartment(ap, seed, &w, nullptr), TP_OK);
      RobotSpec r;
      r.radius = radius;
      std::vector<uint8_t> blocked;
      inflate(w.grid, r.radius, &blocked);
      Rng rng(seed + 100);
      size_t start = 0;
      while (blocked[start]) ++start;
      Pose2 p{w.grid.center_x(int(start) % w.grid.width), w.grid.center_y(int(start) / w.grid.width), 0.0f};
      ActuationNoise noise{0.2f, 5.0f, 3.0f};
      int collisions = 0;
      for (int k = 0; k < 5000; ++k) {
        const Action a = rng.bernoulli(0.6f) ? Action::Forward : rng.below(2) == 0 ? Action::TurnLeft : Action::TurnRight;
        collisions += apply_action(w.grid, blocked, r, noise, &rng, a, &p).collided;
        ASSERT_TRUE(disc_clear(w.grid, p.x, p.y, r.radius)) << "step " << k << " at " << p.x << "," << p.y;
      }
      EXPECT_GT(collisions, 10);  // the walk did hit things
    }
  }
}

}  // namespace
}  // namespace tp::sim
