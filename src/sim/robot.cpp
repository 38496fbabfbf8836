#include "sim/robot.h"

#include <tinyxml2.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "sim/detmath.h"

namespace tp::sim {

namespace {

constexpr float kPi = 3.14159265358979f;

Eigen::Isometry3d to_iso(const urdf::Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(Eigen::Vector3d(p.position.x, p.position.y, p.position.z));
  t.rotate(Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z));
  return t;
}

Eigen::Isometry3d xyz_rpy(const char* xyz, const char* rpy) {
  double p[3] = {0, 0, 0}, r[3] = {0, 0, 0};
  if (xyz) std::sscanf(xyz, "%lf %lf %lf", &p[0], &p[1], &p[2]);
  if (rpy) std::sscanf(rpy, "%lf %lf %lf", &r[0], &r[1], &r[2]);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(Eigen::Vector3d(p[0], p[1], p[2]));
  t.rotate(Eigen::AngleAxisd(r[2], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(r[1], Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(r[0], Eigen::Vector3d::UnitX()));
  return t;
}

// Text of a child element (gazebo style: <width>64</width>).
bool child_number(const tinyxml2::XMLElement* e, const char* name, double* out) {
  const tinyxml2::XMLElement* c = e ? e->FirstChildElement(name) : nullptr;
  return c && c->GetText() && c->QueryDoubleText(out) == tinyxml2::XML_SUCCESS;
}

struct CameraElement {
  std::string link;
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();  // sensor origin in its link
  bool has_intrinsics = false;
  double hfov = 0, width = 0, height = 0;
};

// <sensor> (urdfdom sensor format) or <gazebo reference=...><sensor type="camera">.
Status find_camera_element(const tinyxml2::XMLElement* robot, CameraElement* cam, bool* found, ErrorDetail* detail) {
  *found = false;
  for (const auto* s = robot->FirstChildElement("sensor"); s; s = s->NextSiblingElement("sensor")) {
    const auto* parent = s->FirstChildElement("parent");
    const auto* camera = s->FirstChildElement("camera");
    if (!camera) continue;
    if (!parent || !parent->Attribute("link"))
      return fail(detail, TP_ERR_PARSE, "urdf: <sensor %s> has no <parent link=...>", s->Attribute("name") ? s->Attribute("name") : "");
    cam->link = parent->Attribute("link");
    if (const auto* o = s->FirstChildElement("origin")) cam->offset = xyz_rpy(o->Attribute("xyz"), o->Attribute("rpy"));
    const auto* img = camera->FirstChildElement("image");
    if (img) {
      if (img->QueryDoubleAttribute("width", &cam->width) != tinyxml2::XML_SUCCESS ||
          img->QueryDoubleAttribute("height", &cam->height) != tinyxml2::XML_SUCCESS ||
          img->QueryDoubleAttribute("hfov", &cam->hfov) != tinyxml2::XML_SUCCESS)
        return fail(detail, TP_ERR_PARSE, "urdf: <sensor><camera><image> needs numeric width, height and hfov");
      cam->has_intrinsics = true;
    }
    *found = true;
    return TP_OK;
  }
  for (const auto* g = robot->FirstChildElement("gazebo"); g; g = g->NextSiblingElement("gazebo")) {
    for (const auto* s = g->FirstChildElement("sensor"); s; s = s->NextSiblingElement("sensor")) {
      const char* type = s->Attribute("type");
      if (!type || (std::strcmp(type, "camera") != 0 && std::strcmp(type, "depth") != 0)) continue;
      if (!g->Attribute("reference"))
        return fail(detail, TP_ERR_PARSE, "urdf: <gazebo> camera block without reference link");
      cam->link = g->Attribute("reference");
      if (const auto* pose = s->FirstChildElement("pose"); pose && pose->GetText()) {
        double v[6] = {0, 0, 0, 0, 0, 0};
        std::sscanf(pose->GetText(), "%lf %lf %lf %lf %lf %lf", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]);
        char xyz[96], rpy[96];
        std::snprintf(xyz, sizeof xyz, "%.9g %.9g %.9g", v[0], v[1], v[2]);
        std::snprintf(rpy, sizeof rpy, "%.9g %.9g %.9g", v[3], v[4], v[5]);
        cam->offset = xyz_rpy(xyz, rpy);
      }
      const auto* camera = s->FirstChildElement("camera");
      if (camera) {
        const auto* img = camera->FirstChildElement("image");
        const bool ok = child_number(camera, "horizontal_fov", &cam->hfov) && child_number(img, "width", &cam->width) &&
                        child_number(img, "height", &cam->height);
        if (!ok)
          return fail(detail, TP_ERR_PARSE, "urdf: gazebo camera needs <horizontal_fov> and <image><width><height>");
        cam->has_intrinsics = true;
      }
      *found = true;
      return TP_OK;
    }
  }
  return TP_OK;
}

// The link tree, checked before urdfdom builds it: urdfdom links a joint's child to its parent
// with owning pointers and walks parents unchecked, so a link that is its own parent made the
// camera's walk loop forever, and cycles leaked. Every joint names a parent and a child that are
// links, two different ones; no link has two parents; exactly one link has none (the root) and
// every link hangs below it: anything else is a cycle or a link attached to nothing.
Status check_link_tree(const tinyxml2::XMLElement* robot, ErrorDetail* detail) {
  std::map<std::string, std::string> parent_of;  // link -> parent link ("" = none yet)
  std::vector<std::string> links;
  for (const auto* l = robot->FirstChildElement("link"); l; l = l->NextSiblingElement("link")) {
    const char* name = l->Attribute("name");
    if (!name || !*name) return fail(detail, TP_ERR_PARSE, "urdf: a <link> has no name (line %d)", l->GetLineNum());
    if (!parent_of.emplace(name, "").second) return fail(detail, TP_ERR_PARSE, "urdf: link '%s' is defined twice", name);
    links.push_back(name);
  }
  if (links.empty()) return fail(detail, TP_ERR_PARSE, "urdf: the robot has no <link>");
  for (const auto* j = robot->FirstChildElement("joint"); j; j = j->NextSiblingElement("joint")) {
    const char* name = j->Attribute("name") ? j->Attribute("name") : "";
    const auto* pe = j->FirstChildElement("parent");
    const auto* ce = j->FirstChildElement("child");
    for (const char* tag : {"parent", "child"}) {
      const auto* first = j->FirstChildElement(tag);
      if (first && first->NextSiblingElement(tag))
        return fail(detail, TP_ERR_PARSE, "urdf: joint '%s' has two <%s> elements (line %d)", name, tag,
                    first->NextSiblingElement(tag)->GetLineNum());
    }
    const char* parent = pe ? pe->Attribute("link") : nullptr;
    const char* child = ce ? ce->Attribute("link") : nullptr;
    if (!parent || !child) return fail(detail, TP_ERR_PARSE, "urdf: joint '%s' needs <parent link=...> and <child link=...>", name);
    for (const char* l : {parent, child})
      if (!parent_of.count(l))
        return fail(detail, TP_ERR_PARSE, "urdf: joint '%s' names link '%s', which is not a link of the robot", name, l);
    if (std::strcmp(parent, child) == 0)
      return fail(detail, TP_ERR_PARSE, "urdf: joint '%s' makes link '%s' its own parent", name, child);
    std::string& p = parent_of[child];
    if (!p.empty())
      return fail(detail, TP_ERR_PARSE, "urdf: link '%s' has two parents ('%s' and '%s', joint '%s')", child, p.c_str(),
                  parent, name);
    p = parent;
  }
  // with one parent each, a link is below the root iff its chain of parents ends there; a chain
  // that comes back to a link of its own walk is a cycle (each link is walked once: O(links))
  std::string root;
  for (const std::string& l : links)
    if (parent_of[l].empty()) {
      if (!root.empty())
        return fail(detail, TP_ERR_PARSE,
                    "urdf: links '%s' and '%s' both have no parent joint: one of them is attached to nothing",
                    root.c_str(), l.c_str());
      root = l;
    }
  if (root.empty()) return fail(detail, TP_ERR_PARSE, "urdf: every link has a parent: the joints form a cycle");
  std::map<std::string, int> walked;  // 1: on the current walk, 2: known to reach the root
  walked[root] = 2;
  for (const std::string& l : links) {
    std::vector<const std::string*> walk;
    const std::string* at = &l;
    while (walked[*at] == 0) {
      walked[*at] = 1;
      walk.push_back(at);
      at = &parent_of[*at];
    }
    if (walked[*at] == 1)
      return fail(detail, TP_ERR_PARSE, "urdf: link '%s' is in a cycle of joints (its parents lead back to it)",
                  at->c_str());
    for (const std::string* w : walk) walked[*w] = 2;
  }
  return TP_OK;
}

}  // namespace

Status parse_robot_urdf(const std::string& xml, RobotSpec* out, ErrorDetail* detail) {
  if (!out) return fail(detail, TP_ERR_NULL_ARGUMENT, "urdf: out is null");
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS)
    return fail(detail, TP_ERR_PARSE, "urdf: malformed XML at line %d: %s", doc.ErrorLineNum(), doc.ErrorStr());
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (!robot) return fail(detail, TP_ERR_PARSE, "urdf: no <robot> element");
  TP_RETURN_IF_ERROR(check_link_tree(robot, detail));
  // urdfdom gets the document as tinyxml2 read it, printed back: its own XML parser does not
  // always agree with tinyxml2 on a malformed file (a fuzzed "<  child" was the joint's child for
  // one and skipped by the other, which got a checked tree past check_link_tree and leaked inside
  // urdfdom), so both read the same well-formed text
  tinyxml2::XMLPrinter printed;
  doc.Print(&printed);
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(printed.CStr());
  if (!model) return fail(detail, TP_ERR_PARSE, "urdf: urdfdom rejected the model (missing name, dangling joint or bad value)");
  // urdfdom links a child to its parent with owning pointers: a tree it built as a cycle would
  // never be freed and would make the parent walks below loop. check_link_tree and the printed
  // text above should make that impossible; in depth, every model is unlinked when this
  // function returns, and its own tree is checked: each link's parents reach the root within as
  // many steps as there are links.
  struct Unlink {
    urdf::ModelInterface& m;
    ~Unlink() {
      for (auto& kv : m.links_) {
        if (!kv.second) continue;
        kv.second->child_links.clear();
        kv.second->child_joints.clear();
        kv.second->parent_joint.reset();
      }
    }
  } unlink{*model};
  for (const auto& kv : model->links_) {
    std::size_t steps = 0;
    for (urdf::LinkConstSharedPtr l = kv.second; l && l->parent_joint; l = l->getParent()) {
      if (++steps > model->links_.size())
        return fail(detail, TP_ERR_PARSE, "urdf: link '%s' is in a cycle of joints (as urdfdom reads the file)",
                    kv.first.c_str());
    }
  }
  RobotSpec spec = *out;
  spec.name = model->getName();

  // base radius from the collision geometry of the root link (or base_link / base_footprint)
  urdf::LinkConstSharedPtr base = model->getRoot();
  auto has_collision = [](const urdf::LinkConstSharedPtr& l) { return l && l->collision && l->collision->geometry; };
  if (!has_collision(base)) {
    for (const char* name : {"base_link", "base_footprint"})
      if (has_collision(model->getLink(name))) { base = model->getLink(name); break; }
  }
  if (!has_collision(base))
    return fail(detail, TP_ERR_PARSE, "urdf: base link '%s' has no collision geometry (needed for the robot radius)",
                model->getRoot() ? model->getRoot()->name.c_str() : "?");
  double radius = 0;
  for (const auto& c : base->collision_array.empty() ? std::vector<urdf::CollisionSharedPtr>{base->collision} : base->collision_array) {
    if (!c || !c->geometry) continue;
    // radius about the base origin (the robot turns about it): round shapes grow by their
    // offset, boxes take their farthest corner
    const Eigen::Isometry3d o = to_iso(c->origin);
    const double off = std::hypot(c->origin.position.x, c->origin.position.y);
    double r = 0;
    switch (c->geometry->type) {
      case urdf::Geometry::CYLINDER: r = static_cast<const urdf::Cylinder&>(*c->geometry).radius + off; break;
      case urdf::Geometry::SPHERE: r = static_cast<const urdf::Sphere&>(*c->geometry).radius + off; break;
      case urdf::Geometry::BOX: {
        const auto& d = static_cast<const urdf::Box&>(*c->geometry).dim;
        for (int k = 0; k < 8; ++k) {
          const Eigen::Vector3d corner = o * Eigen::Vector3d((k & 1 ? 0.5 : -0.5) * d.x, (k & 2 ? 0.5 : -0.5) * d.y,
                                                             (k & 4 ? 0.5 : -0.5) * d.z);
          r = std::max(r, std::hypot(corner.x(), corner.y()));
        }
        break;
      }
      default:
        return fail(detail, TP_ERR_UNSUPPORTED, "urdf: base collision of '%s' is a mesh/capsule; use a cylinder, box or sphere",
                    base->name.c_str());
    }
    radius = std::max(radius, r);
  }
  if (!(radius > 0.01 && radius < 2.0))
    return fail(detail, TP_ERR_PARSE, "urdf: base radius %g m outside (0.01, 2)", radius);
  spec.radius = float(radius);

  // camera link and intrinsics
  CameraElement cam;
  bool found = false;
  TP_RETURN_IF_ERROR(find_camera_element(robot, &cam, &found, detail));
  if (!found) {
    for (const auto& kv : model->links_)
      if (kv.first.find("camera") != std::string::npos && (cam.link.empty() || kv.first == "camera_link")) cam.link = kv.first;
    if (cam.link.empty())
      return fail(detail, TP_ERR_PARSE, "urdf: no camera: add a <sensor>/<gazebo> camera element or a link named *camera*");
  }
  urdf::LinkConstSharedPtr link = model->getLink(cam.link);
  if (!link) return fail(detail, TP_ERR_PARSE, "urdf: camera link '%s' is not a link of the model", cam.link.c_str());
  Eigen::Isometry3d t = cam.offset;
  for (urdf::LinkConstSharedPtr l = link; l && l->parent_joint; l = l->getParent())
    t = to_iso(l->parent_joint->parent_to_joint_origin_transform) * t;
  // ROS convention: a link looks along +x; an optical frame ("*optical*") along +z
  const bool optical = cam.link.find("optical") != std::string::npos;
  const Eigen::Vector3d fwd = t.linear() * (optical ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX());
  spec.camera_height = float(t.translation().z());
  spec.camera_pitch_down = float(std::atan2(-fwd.z(), std::hypot(fwd.x(), fwd.y())));
  if (!(spec.camera_height > 0.01f && spec.camera_height < 5.0f))
    return fail(detail, TP_ERR_PARSE, "urdf: camera height %g m outside (0.01, 5) (heights are measured from the root link, taken to be on the floor)",
                double(spec.camera_height));
  if (std::abs(spec.camera_pitch_down) > 1.2f)
    return fail(detail, TP_ERR_PARSE, "urdf: camera pitch %g rad is steeper than 1.2 rad", double(spec.camera_pitch_down));
  spec.camera_from_urdf = cam.has_intrinsics;
  if (cam.has_intrinsics) {
    if (!(cam.hfov > 0.02 && cam.hfov < 3.1))
      return fail(detail, TP_ERR_PARSE, "urdf: camera hfov %g rad outside (0.02, 3.1)", cam.hfov);
    if (!(cam.width >= 1 && cam.width <= 4096 && cam.height >= 1 && cam.height <= 4096))
      return fail(detail, TP_ERR_PARSE, "urdf: camera image %gx%g outside 1..4096", cam.width, cam.height);
    spec.hfov_deg = float(cam.hfov * 180.0 / double(kPi));
    spec.image_width = int(cam.width);
    spec.image_height = int(cam.height);
  } else {
    spec.hfov_deg = 90.0f;
    spec.image_width = 64;
    spec.image_height = 64;
  }
  *out = spec;
  return TP_OK;
}

Status load_robot_urdf(const std::string& path, RobotSpec* out, ErrorDetail* detail) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return fail(detail, TP_ERR_IO, "urdf: cannot open '%s'", path.c_str());
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_robot_urdf(ss.str(), out, detail);
}

bool pose_free(const Grid& g, const std::vector<uint8_t>& blocked, float x, float y) {
  if (!std::isfinite(x) || !std::isfinite(y)) return false;
  int i, j;
  g.cell_of(x, y, &i, &j);
  return g.in_bounds(i, j) && !blocked[size_t(g.index(i, j))];
}

MoveResult apply_action(const Grid& g, const std::vector<uint8_t>& blocked, const RobotSpec& robot,
                        const ActuationNoise& noise, Rng* rng, Action a, Pose2* pose) {
  MoveResult res;
  auto wrap = [](float yaw) {
    while (yaw > kPi) yaw -= 2.0f * kPi;
    while (yaw <= -kPi) yaw += 2.0f * kPi;
    return yaw;
  };
  const float deg = kPi / 180.0f;
  switch (a) {
    case Action::Stop: break;
    case Action::TurnLeft:
    case Action::TurnRight: {
      float turn = robot.turn_deg * deg * (a == Action::TurnLeft ? 1.0f : -1.0f);
      if (rng && noise.turn_sigma_deg > 0) turn += rng->normal() * noise.turn_sigma_deg * deg;
      pose->yaw = wrap(pose->yaw + turn);
      break;
    }
    case Action::Forward: {
      float dist = robot.forward_step;
      float dyaw = 0.0f;
      if (rng && noise.forward_sigma > 0) dist = std::max(0.0f, dist * (1.0f + rng->normal() * noise.forward_sigma));
      if (rng && noise.forward_yaw_sigma_deg > 0) dyaw = rng->normal() * noise.forward_yaw_sigma_deg * deg;
      const float dir = pose->yaw + dyaw;
      const int n = std::max(1, int(std::ceil(dist / (0.25f * g.resolution))));
      const float sx = det_cos(dir) * dist / float(n), sy = det_sin(dir) * dist / float(n);
      for (int k = 0; k < n; ++k) {
        const float nx = pose->x + sx, ny = pose->y + sy;
        if (!pose_free(g, blocked, nx, ny)) { res.collided = true; break; }
        pose->x = nx;
        pose->y = ny;
        res.distance += dist / float(n);
      }
      pose->yaw = wrap(pose->yaw + dyaw);
      break;
    }
  }
  return res;
}

}  // namespace tp::sim
