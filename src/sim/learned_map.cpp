#include "sim/learned_map.h"

#include <memory>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/nav/link_map.h"

namespace tp::sim {

CameraSpec node_camera(const RobotSpec& robot, int image) {
  CameraSpec cam;
  cam.width = cam.height = image;
  cam.hfov_deg = robot.hfov_deg;
  cam.height_m = robot.camera_height;
  cam.pitch_down = robot.camera_pitch_down;
  return cam;
}

Status learn_map_links(const NavWorld& world, const LinkClassifier& model, BuiltMap* map, ErrorDetail* detail) {
  if (map == nullptr || !map->noisy) return fail(detail, TP_ERR_NULL_ARGUMENT, "learn_map_links: no map");
  const LinkConfig& c = model.config();
  if (c.channels != 4)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "the link classifier reads %d channels, the renderer makes RGB-D (4)",
                c.channels);
  Renderer renderer;
  TP_RETURN_IF_ERROR(renderer.configure(node_camera(world.robot, c.image), detail));
  const TopoMap& old = *map->noisy;
  const int n = old.size();
  const std::size_t px = std::size_t(4) * c.image * c.image;
  std::vector<NodePose> poses(static_cast<std::size_t>(n));
  std::vector<float> obs(std::size_t(n) * px), features(std::size_t(n) * c.K), e(std::size_t(n) * n);
  for (int i = 0; i < n; ++i) {
    poses[std::size_t(i)] = old.pose(i);
    renderer.render(world.world, poses[std::size_t(i)].x, poses[std::size_t(i)].y, poses[std::size_t(i)].heading);
    renderer.pack_observation(obs.data() + std::size_t(i) * px);
  }
  AlignedBuffer mem = allocate_aligned(model.workspace_bytes());
  Arena arena(mem.get(), model.workspace_bytes());
  GemmContext gemm(GemmBackend::Eigen);
  TP_RETURN_IF_ERROR(link_map_from_observations(model, n, poses.data(), obs.data(), arena, gemm, features.data(),
                                                e.data(), detail));
  auto learned = std::make_unique<TopoMap>(old.capacity(), c.K, old.kernel_sigma());
  TP_RETURN_IF_ERROR(learned->assign(n, poses.data(), features.data(), e.data(), detail));
  map->noisy = std::move(learned);
  return TP_OK;
}

}  // namespace tp::sim
