#include "sim/nav_setup.h"

#include <string>

#include "sim/learned_map.h"

namespace tp::sim {

namespace {
// `status` with "<what><the detail so far>" as its detail.
Status with_prefix(ErrorDetail* detail, Status status, const std::string& what) {
  if (detail == nullptr || what.empty()) return status;
  const std::string text = detail->text;
  return fail(detail, status, "%s%s", what.c_str(), text.c_str());
}
}  // namespace

Status prepare_nav_world(const NavWorldSetup& setup, uint64_t seed, PreparedNavWorld* out, ErrorDetail* detail) {
  const std::string where = setup.source.floorplan.empty() ? std::string() : setup.source.floorplan + ": ";
  Status st = make_nav_world(setup.source, seed, RobotSpec(), &out->world, detail);
  if (st != TP_OK) return with_prefix(detail, st, where);
  MapBuildOptions mo = setup.map;
  if (setup.link) mo.edges = MapEdges::None;  // the same walk and nodes; E from f_link
  FrontierExplorer explorer(out->world);
  if ((st = build_map(out->world, explorer, mo, seed, nullptr, &out->map, detail)) != TP_OK)
    return with_prefix(detail, st, where + "map: ");
  if (setup.link && (st = learn_map_links(out->world, *setup.link, &out->map, detail)) != TP_OK)
    return with_prefix(detail, st, where + "map links: ");
  out->episodes = sample_nav_episodes(out->world, out->map, setup.episodes, seed);
  return TP_OK;
}

}  // namespace tp::sim
