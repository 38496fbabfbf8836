// Maps with learned links: the nodes of an exploration map (sim/explore.h) see their RGB-D views
// rendered at their poses with the camera gen-data renders node views with (node_camera()), the
// encoder's features become V and f_link gives E through the runtime's one path
// (topoplan/nav/link_map.h). The demo builds its maps this way when link weights exist, and
// `topoplan link-graphs` computes the same E from the views gen-data stored (the same floats:
// both pack observations with tp::pack_rgbd_observation).
#pragma once

#include "sim/explore.h"
#include "sim/renderer.h"
#include "topoplan/core/error.h"
#include "topoplan/models/link_classifier.h"

namespace tp::sim {

// The node-view camera of a robot at `image` x `image` pixels (gen-data's views, the demo's maps).
CameraSpec node_camera(const RobotSpec& robot, int image);

// Replaces map->noisy by the same nodes with V = encoder features of each node's view and E from
// f_link (map->truth is unchanged). Errors: TP_ERR_SIZE_MISMATCH (a model that does not read
// 4-channel views), the renderer's, the model's. `map` is only changed on success.
Status learn_map_links(const NavWorld& world, const LinkClassifier& model, BuiltMap* map, ErrorDetail* detail);

}  // namespace tp::sim
