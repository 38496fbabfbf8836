// libFuzzer target: a robot description (tp::sim::parse_robot_urdf: tinyxml2, the link-tree check,
// urdfdom), as `topoplan sim --robot F.urdf` reads it. Seeds: examples/robots/*.urdf.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "sim/robot.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string xml(reinterpret_cast<const char*>(data), size);
  tp::sim::RobotSpec r;
  tp::ErrorDetail e;
  if (tp::sim::parse_robot_urdf(xml, &r, &e) != TP_OK) return 0;
  if (!(r.radius > 0.01f && r.radius < 2.0f) || !std::isfinite(r.camera_height)) std::abort();
  return 0;
}
