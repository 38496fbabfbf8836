// The robot: a disc that drives and turns in place, with one forward-looking RGB-D camera.
// Loaded from URDF with urdfdom (geometry, camera joint) and TinyXML2 (camera element):
//  - radius: the base link's collision geometry, measured in the x-y plane from the base
//    origin the robot turns about (cylinder/sphere radius plus its offset, or a box's farthest
//    corner); the base link is the root link, or "base_link"/"base_footprint" when the root
//    has no collision;
//  - camera height and pitch: the fixed chain from the root link to the camera link, the
//    camera link being the parent link of a <sensor> (urdfdom sensor format) or the reference of
//    a <gazebo> camera block, else a link whose name contains "camera";
//  - hfov and resolution: <sensor><camera><image width height hfov/></camera></sensor>, or
//    <gazebo reference><sensor type="camera"><camera><horizontal_fov>, <image><width>...;
//  - fallback when no camera element exists: hfov 90 deg, 64x64 (and `camera_from_urdf` false);
//    the camera link itself is required.
// Motion: forward moves along the heading in sub-steps of at most a quarter cell and STOPS at
// the last collision-free sub-step (no sliding along walls); turns never collide.
#pragma once

#include <cstdint>
#include <string>

#include "sim/world.h"
#include "topoplan/core/error.h"
#include "topoplan/core/rng.h"
#include "topoplan/models/policy.h"  // tp::Action, the one action enum

namespace tp::sim {

struct RobotSpec {
  std::string name = "habitat_agent";
  float radius = 0.1f;
  float camera_height = 1.25f;
  float camera_pitch_down = 0.0f;  // radians, positive looks down
  float hfov_deg = 90.0f;
  int image_width = 64, image_height = 64;
  bool camera_from_urdf = false;   // true when hfov/resolution came from a camera element
  // actions (configurable; Habitat's defaults)
  float forward_step = 0.25f;
  float turn_deg = 10.0f;
};

Status load_robot_urdf(const std::string& path, RobotSpec* out, ErrorDetail* detail);
Status parse_robot_urdf(const std::string& xml, RobotSpec* out, ErrorDetail* detail);

struct Pose2 {
  float x = 0, y = 0, yaw = 0;
};

// Seeded Gaussian actuation noise (standard deviations; zero means exact motion).
struct ActuationNoise {
  float forward_sigma = 0.0f;       // relative, on the distance
  float forward_yaw_sigma_deg = 0.0f;
  float turn_sigma_deg = 0.0f;
};

struct MoveResult {
  bool collided = false;
  float distance = 0.0f;  // distance actually travelled
};

// Applies one action to `pose` on the configuration-space grid `blocked` (from inflate() with
// the robot radius). `rng` may be null when there is no noise.
MoveResult apply_action(const Grid& grid, const std::vector<uint8_t>& blocked, const RobotSpec& robot,
                        const ActuationNoise& noise, Rng* rng, Action a, Pose2* pose);

// True when the robot centre may stand at (x, y).
bool pose_free(const Grid& grid, const std::vector<uint8_t>& blocked, float x, float y);

}  // namespace tp::sim
