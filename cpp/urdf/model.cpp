#include "urdf/model.hpp"

#include <console_bridge/console.h>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <sstream>

#include "urdf/util.hpp"

namespace ea::urdf {
namespace fs = std::filesystem;
using detail::fail;
using detail::read_file;

namespace {

// ------------------------------------------------------------------ urdfdom error capture
class CaptureHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) {
      if (!messages.empty()) messages += "; ";
      messages += text;
    }
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR) {
      if (!errors.empty()) errors += "; ";
      errors += text;
    }
  }
  std::string messages;
  std::string errors;  ///< urdfdom logs an error and silently drops the element (e.g. an unparsable <mass>)
};

std::mutex& parse_mutex() {
  static std::mutex m;
  return m;
}

Eigen::Isometry3d to_iso(const ::urdf::Pose& p) {
  double x, y, z, w;
  p.rotation.getQuaternion(x, y, z, w);
  Eigen::Quaterniond q(w, x, y, z);
  if (q.norm() < 1e-12) q = Eigen::Quaterniond::Identity();
  q.normalize();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q.toRotationMatrix();
  t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return t;
}

// Per-link information only available from the raw XML (urdfdom drops it).
struct RawLinkInfo {
  bool has_contact = false;
  ContactParams contact;
  std::set<int> capsule_collisions;  // indices of <collision> elements whose geometry was a <capsule>
  std::set<int> capsule_visuals;
};

double contact_value(TiXmlElement* contact, const char* tag, double fallback, const std::string& file,
                     const std::string& link) {
  TiXmlElement* e = contact->FirstChildElement(tag);
  if (!e) return fallback;
  const char* v = e->Attribute("value");
  char* end = nullptr;
  const double x = v ? std::strtod(v, &end) : std::nan("");
  if (!v || *end != '\0' || !std::isfinite(x) || x < 0)
    fail("urdf_path", file, "link '" + link + "': <contact><" + tag + " value=...> must be a finite number >= 0");
  return x;
}


// ------------------------------------------------------------------ raw numeric checks
// urdfdom logs an unparsable number ("nan", "1e400") as an error and silently drops the element or
// substitutes zeros, so every number that reaches Bullet is checked here, in the raw XML, first.

/// Parses a whitespace-separated list of numbers; false when a token is not a number.
bool parse_numbers(const char* text, std::vector<double>& out) {
  out.clear();
  if (!text) return false;
  std::istringstream in(text);
  std::string token;
  while (in >> token) {
    char* end = nullptr;
    const double x = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') return false;
    out.push_back(x);
  }
  return true;
}

/// The value checks of one link or joint: every message reads
/// "urdf_path: <file>: <owner>: <element> <attribute>=\"<text>\": expected ...".
enum class Sign { Any, Positive, NonNegative, NonZero };
struct ValueChecker {
  const std::string& file;
  std::string owner;  // "link 'name'" or "joint 'name'"

  [[noreturn]] void fail_here(const std::string& problem) const { fail("urdf_path", file, owner + ": " + problem); }

  /// `attribute` of `element` (named `where`): `count` numbers, all finite, and > 0 (Positive),
  /// >= 0 (NonNegative) or != 0 (NonZero) when asked; absent is fine unless `required`.
  void numbers(TiXmlElement* element, const char* attribute, size_t count, Sign sign, bool required,
               const std::string& where) const {
    const char* text = element->Attribute(attribute);
    if (!text) {
      if (required) fail_here(where + " lacks the attribute '" + attribute + "'");
      return;
    }
    std::vector<double> v;
    bool ok = parse_numbers(text, v) && v.size() == count;
    for (double x : v) {
      ok = ok && std::isfinite(x);
      if (sign == Sign::Positive) ok = ok && x > 0;
      if (sign == Sign::NonNegative) ok = ok && x >= 0;
      if (sign == Sign::NonZero) ok = ok && x != 0;
    }
    if (ok) return;
    const std::string noun = count == 1 ? " number" : " numbers";
    const std::string what = sign == Sign::Positive      ? noun + ", finite and > 0"
                             : sign == Sign::NonNegative ? noun + ", finite and >= 0"
                             : sign == Sign::NonZero     ? noun + ", finite and non-zero"
                                                         : " finite" + noun;
    fail_here(where + " " + attribute + "=\"" + text + "\": expected " + std::to_string(count) + what);
  }

  /// Optional <origin xyz rpy> child of `parent`.
  void origin(TiXmlElement* parent, const std::string& where) const {
    if (TiXmlElement* o = parent->FirstChildElement("origin")) {
      numbers(o, "xyz", 3, Sign::Any, false, where + "<origin>");
      numbers(o, "rpy", 3, Sign::Any, false, where + "<origin>");
    }
  }
};

std::string name_of(TiXmlElement* e) {
  const char* name = e->Attribute("name");
  return name ? name : "?";
}

void check_link_numbers(TiXmlElement* link, const std::string& file) {
  const std::string name = name_of(link);
  const ValueChecker check{file, "link '" + name + "'"};
  if (TiXmlElement* in = link->FirstChildElement("inertial")) {
    check.origin(in, "<inertial>");
    TiXmlElement* mass = in->FirstChildElement("mass");
    if (!mass) check.fail_here("<inertial> without <mass>");
    // mass 0 is URDF's massless link (same as no <inertial>); any other value must be > 0.
    check.numbers(mass, "value", 1, Sign::NonNegative, true, "<inertial><mass>");
    TiXmlElement* inertia = in->FirstChildElement("inertia");
    if (!inertia) check.fail_here("<inertial> without <inertia>");
    for (const char* a : {"ixx", "iyy", "izz"}) check.numbers(inertia, a, 1, Sign::NonNegative, true, "<inertial><inertia>");
    for (const char* a : {"ixy", "ixz", "iyz"}) check.numbers(inertia, a, 1, Sign::Any, true, "<inertial><inertia>");
    // A body with mass needs every principal moment > 0 (Bullet divides by them).
    auto value = [](TiXmlElement* e, const char* a) { return std::strtod(e->Attribute(a), nullptr); };
    if (value(mass, "value") > 0) {
      Eigen::Matrix3d m;
      m << value(inertia, "ixx"), value(inertia, "ixy"), value(inertia, "ixz"), value(inertia, "ixy"),
          value(inertia, "iyy"), value(inertia, "iyz"), value(inertia, "ixz"), value(inertia, "iyz"),
          value(inertia, "izz");
      if (!(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m).eigenvalues().minCoeff() > 0))
        check.fail_here("<inertial><inertia> must be positive definite (every principal moment > 0) when mass > 0");
    }
  }
  for (const char* kind : {"collision", "visual"}) {
    const std::string tag = std::string("<") + kind + ">";
    for (TiXmlElement* el = link->FirstChildElement(kind); el; el = el->NextSiblingElement(kind)) {
      check.origin(el, tag);
      TiXmlElement* geom = el->FirstChildElement("geometry");
      if (!geom) check.fail_here(tag + " without <geometry>");
      TiXmlElement* shape = geom->FirstChildElement();
      if (!shape) check.fail_here(tag + "<geometry> is empty");
      const std::string type = shape->Value();
      const std::string where = tag + "<" + type + ">";
      if (type == "box") {
        check.numbers(shape, "size", 3, Sign::Positive, true, where);
      } else if (type == "sphere") {
        check.numbers(shape, "radius", 1, Sign::Positive, true, where);
      } else if (type == "cylinder" || type == "capsule") {
        check.numbers(shape, "radius", 1, Sign::Positive, true, where);
        // a capsule of length 0 is a sphere; a cylinder needs a length
        check.numbers(shape, "length", 1, type == "capsule" ? Sign::NonNegative : Sign::Positive, true, where);
      } else if (type == "mesh") {
        check.numbers(shape, "scale", 3, Sign::NonZero, false, where);
      } else {
        check.fail_here(tag + "<geometry> has unsupported shape <" + type + "> (box, sphere, cylinder, capsule, mesh)");
      }
    }
  }
}

void check_joint_numbers(TiXmlElement* joint, const std::string& file) {
  const ValueChecker check{file, "joint '" + name_of(joint) + "'"};
  check.origin(joint, "");
  if (TiXmlElement* a = joint->FirstChildElement("axis")) check.numbers(a, "xyz", 3, Sign::Any, false, "<axis>");
  if (TiXmlElement* l = joint->FirstChildElement("limit"))
    for (const char* attr : {"lower", "upper", "effort", "velocity"}) check.numbers(l, attr, 1, Sign::Any, false, "<limit>");
  if (TiXmlElement* d = joint->FirstChildElement("dynamics"))
    for (const char* attr : {"damping", "friction"}) check.numbers(d, attr, 1, Sign::Any, false, "<dynamics>");
}

/// Parses the XML and checks every number (see validate_urdf_values); returns the <robot> element.
TiXmlElement* parse_and_check(TiXmlDocument& doc, const std::string& xml, const std::string& file) {
  doc.Parse(xml.c_str());
  if (doc.Error()) {
    std::ostringstream os;
    os << "malformed XML (line " << doc.ErrorRow() << ", column " << doc.ErrorCol() << "): " << doc.ErrorDesc();
    fail("urdf_path", file, os.str());
  }
  TiXmlElement* robot = doc.RootElement();
  if (!robot || std::string(robot->Value()) != "robot") fail("urdf_path", file, "root element is not <robot>");
  for (TiXmlElement* link = robot->FirstChildElement("link"); link; link = link->NextSiblingElement("link"))
    check_link_numbers(link, file);
  for (TiXmlElement* j = robot->FirstChildElement("joint"); j; j = j->NextSiblingElement("joint"))
    check_joint_numbers(j, file);
  return robot;
}

// Scans the document: <contact> extensions, capsules (renamed to cylinders for urdfdom), joint order.
void scan_document(TiXmlElement* robot, const std::string& file, std::map<std::string, RawLinkInfo>& links,
                   std::vector<std::string>& joint_child_order) {
  for (TiXmlElement* link = robot->FirstChildElement("link"); link; link = link->NextSiblingElement("link")) {
    const char* name = link->Attribute("name");
    if (!name) continue;  // urdfdom reports it
    RawLinkInfo& info = links[name];
    if (TiXmlElement* c = link->FirstChildElement("contact")) {
      info.has_contact = true;
      ContactParams& p = info.contact;
      p.lateral_friction = contact_value(c, "lateral_friction", p.lateral_friction, file, name);
      p.spinning_friction = contact_value(c, "spinning_friction", p.spinning_friction, file, name);
      p.rolling_friction = contact_value(c, "rolling_friction", p.rolling_friction, file, name);
      p.restitution = contact_value(c, "restitution", p.restitution, file, name);
      p.contact_stiffness = contact_value(c, "stiffness", p.contact_stiffness, file, name);
      p.contact_damping = contact_value(c, "damping", p.contact_damping, file, name);
      p.friction_anchor = c->FirstChildElement("friction_anchor") != nullptr;
      if (p.restitution > 1) fail("urdf_path", file, "link '" + std::string(name) + "': restitution must be <= 1");
    }
    for (const char* kind : {"collision", "visual"}) {
      int index = 0;
      for (TiXmlElement* el = link->FirstChildElement(kind); el; el = el->NextSiblingElement(kind), ++index) {
        TiXmlElement* geom = el->FirstChildElement("geometry");
        TiXmlElement* cap = geom ? geom->FirstChildElement("capsule") : nullptr;
        if (!cap) continue;
        cap->SetValue("cylinder");
        (std::strcmp(kind, "collision") == 0 ? info.capsule_collisions : info.capsule_visuals).insert(index);
      }
    }
  }
  for (TiXmlElement* j = robot->FirstChildElement("joint"); j; j = j->NextSiblingElement("joint")) {
    TiXmlElement* child = j->FirstChildElement("child");
    if (child && child->Attribute("link")) joint_child_order.emplace_back(child->Attribute("link"));
  }
}

std::string resolve_mesh(const std::string& filename, const std::string& base_dir) {
  std::string f = filename;
  if (f.rfind("file://", 0) == 0) f = f.substr(7);
  if (f.rfind("package://", 0) == 0) {
    const std::string rest = f.substr(10);
    const auto slash = rest.find('/');
    const std::string inner = slash == std::string::npos ? rest : rest.substr(slash + 1);
    fs::path dir = fs::absolute(base_dir);
    for (int up = 0; up < 6 && !dir.empty(); ++up) {
      if (fs::exists(dir / inner)) return (dir / inner).lexically_normal().string();
      if (fs::exists(dir / rest)) return (dir / rest).lexically_normal().string();
      if (dir == dir.parent_path()) break;
      dir = dir.parent_path();
    }
    return (fs::absolute(base_dir) / inner).lexically_normal().string();
  }
  fs::path p(f);
  if (p.is_relative()) p = fs::absolute(base_dir) / p;
  return p.lexically_normal().string();
}

Geometry convert_geometry(const ::urdf::GeometrySharedPtr& g, bool capsule, const std::string& base_dir,
                          const std::string& file, const std::string& link, bool load_meshes,
                          std::map<std::string, std::shared_ptr<const TriangleMesh>>& mesh_cache) {
  Geometry out;
  if (!g) fail("urdf_path", file, "link '" + link + "': element without geometry");
  switch (g->type) {
    case ::urdf::Geometry::BOX: {
      const auto* b = static_cast<const ::urdf::Box*>(g.get());
      out.type = ShapeType::Box;
      out.size = Eigen::Vector3d(b->dim.x, b->dim.y, b->dim.z);
      break;
    }
    case ::urdf::Geometry::SPHERE: {
      const auto* s = static_cast<const ::urdf::Sphere*>(g.get());
      out.type = ShapeType::Sphere;
      out.size = Eigen::Vector3d(s->radius, 0, 0);
      break;
    }
    case ::urdf::Geometry::CYLINDER: {
      const auto* c = static_cast<const ::urdf::Cylinder*>(g.get());
      out.type = capsule ? ShapeType::Capsule : ShapeType::Cylinder;
      out.size = Eigen::Vector3d(c->radius, c->length, 0);
      break;
    }
    case ::urdf::Geometry::MESH: {
      const auto* m = static_cast<const ::urdf::Mesh*>(g.get());
      out.type = ShapeType::Mesh;
      out.size = Eigen::Vector3d(m->scale.x, m->scale.y, m->scale.z);
      out.mesh_path = resolve_mesh(m->filename, base_dir);
      if (!load_meshes) break;
      std::ostringstream key;
      key.precision(17);
      key << out.mesh_path << '|' << out.size.transpose();
      auto it = mesh_cache.find(key.str());
      if (it == mesh_cache.end()) {
        try {
          it = mesh_cache.emplace(key.str(), load_mesh(out.mesh_path, out.size)).first;
        } catch (const std::invalid_argument& e) {
          fail("urdf_path", file, "link '" + link + "': " + e.what());
        }
      }
      out.mesh = it->second;
      break;
    }
  }
  if (!out.size.allFinite() || (out.type != ShapeType::Mesh && (out.size.array() < 0).any()) ||
      (out.type == ShapeType::Box && (out.size.array() <= 0).any()) ||
      ((out.type == ShapeType::Sphere || out.type == ShapeType::Cylinder || out.type == ShapeType::Capsule) &&
       out.size.x() <= 0) ||
      ((out.type == ShapeType::Cylinder) && out.size.y() <= 0))
    fail("urdf_path", file, "link '" + link + "': geometry sizes must be finite and positive");
  return out;
}

}  // namespace

void validate_urdf_values(const std::string& xml, const std::string& source_name) {
  TiXmlDocument doc;
  parse_and_check(doc, xml, source_name);
}

int RobotModel::find_link(const std::string& link_name) const {
  for (size_t i = 0; i < links.size(); ++i)
    if (links[i].name == link_name) return static_cast<int>(i);
  return -1;
}

int RobotModel::find_joint(const std::string& joint_name) const {
  for (size_t i = 0; i < links.size(); ++i)
    if (!links[i].joint_name.empty() && links[i].joint_name == joint_name) return static_cast<int>(i);
  return -1;
}

RobotModel parse_urdf_file(const std::string& urdf_path, const ParseOptions& options) {
  if (urdf_path.empty()) throw std::invalid_argument("urdf_path: empty file name");
  if (!fs::exists(urdf_path)) fail("urdf_path", urdf_path, "file not found");
  if (fs::is_directory(urdf_path)) fail("urdf_path", urdf_path, "is a directory, expected a URDF file");
  std::string xml;
  if (!read_file(urdf_path, xml)) fail("urdf_path", urdf_path, "cannot read file");
  const std::string dir = fs::absolute(urdf_path).parent_path().string();
  return parse_urdf_string(xml, dir, urdf_path, options);
}

RobotModel parse_urdf_string(const std::string& xml, const std::string& base_directory,
                             const std::string& source_name, const ParseOptions& options) {
  const std::string& file = source_name;
  TiXmlDocument doc;
  TiXmlElement* robot = parse_and_check(doc, xml, file);

  std::map<std::string, RawLinkInfo> raw;
  std::vector<std::string> joint_child_order;
  scan_document(robot, file, raw, joint_child_order);
  TiXmlPrinter printer;
  doc.Accept(&printer);

  ::urdf::ModelInterfaceSharedPtr urdf_model;
  std::string messages, errors;
  {
    // console_bridge's output handler is process-global: this is the one lock around it.
    std::lock_guard<std::mutex> lock(parse_mutex());
    CaptureHandler handler;
    console_bridge::useOutputHandler(&handler);
    try {
      urdf_model = ::urdf::parseURDF(printer.CStr());
    } catch (const std::exception& e) {
      handler.messages += std::string(handler.messages.empty() ? "" : "; ") + e.what();
    }
    console_bridge::restorePreviousOutputHandler();
    messages = handler.messages;
    errors = handler.errors;
  }
  if (urdf_model && !errors.empty()) fail("urdf_path", file, "invalid URDF: " + errors);
  if (!urdf_model) fail("urdf_path", file, "invalid URDF: " + (messages.empty() ? std::string("parse failed") : messages));
  ::urdf::LinkConstSharedPtr root = urdf_model->getRoot();
  if (!root) fail("urdf_path", file, "invalid URDF: no root link");

  std::map<std::string, int> order;
  for (size_t i = 0; i < joint_child_order.size(); ++i) order.emplace(joint_child_order[i], static_cast<int>(i));

  RobotModel model;
  model.name = urdf_model->getName();
  model.source = file;
  std::map<std::string, std::shared_ptr<const TriangleMesh>> mesh_cache;

  std::function<void(const ::urdf::LinkConstSharedPtr&, int)> visit = [&](const ::urdf::LinkConstSharedPtr& link,
                                                                        int parent) {
    LinkModel lm;
    lm.name = link->name;
    lm.parent = parent;
    if (parent >= 0) {
      const ::urdf::JointConstSharedPtr& j = link->parent_joint;
      lm.joint_name = j->name;
      lm.joint_origin = to_iso(j->parent_to_joint_origin_transform);
      switch (j->type) {
        case ::urdf::Joint::REVOLUTE: lm.joint_type = JointType::Revolute; break;
        case ::urdf::Joint::CONTINUOUS: lm.joint_type = JointType::Continuous; break;
        case ::urdf::Joint::PRISMATIC: lm.joint_type = JointType::Prismatic; break;
        case ::urdf::Joint::FIXED: lm.joint_type = JointType::Fixed; break;
        default:
          fail("urdf_path", file, "joint '" + j->name + "': unsupported type (only revolute, continuous, prismatic, fixed)");
      }
      if (lm.joint_type != JointType::Fixed) {
        Eigen::Vector3d axis(j->axis.x, j->axis.y, j->axis.z);
        if (!axis.allFinite() || axis.norm() < 1e-9) fail("urdf_path", file, "joint '" + j->name + "': zero axis");
        lm.joint_axis = axis.normalized();
      }
      if (j->limits) {
        lm.lower_limit = j->limits->lower;
        lm.upper_limit = j->limits->upper;
        lm.effort_limit = j->limits->effort;
        lm.velocity_limit = j->limits->velocity;
        if (lm.effort_limit < 0 || lm.velocity_limit < 0)
          fail("urdf_path", file, "joint '" + j->name + "': negative effort or velocity limit");
      }
      if ((lm.joint_type == JointType::Revolute || lm.joint_type == JointType::Prismatic) &&
          !(lm.lower_limit <= lm.upper_limit))
        fail("urdf_path", file, "joint '" + j->name + "': lower limit above upper limit");
      if (j->dynamics) {
        lm.damping = j->dynamics->damping;
        lm.friction = j->dynamics->friction;
        if (lm.damping < 0 || lm.friction < 0)
          fail("urdf_path", file, "joint '" + j->name + "': negative damping or friction");
      }
      if (j->mimic) {
        lm.mimic_joint = j->mimic->joint_name;
        lm.mimic_multiplier = j->mimic->multiplier;
        lm.mimic_offset = j->mimic->offset;
      }
    }
    if (link->inertial) {
      lm.has_inertial = true;
      lm.mass = link->inertial->mass;
      lm.inertial_origin = to_iso(link->inertial->origin);
      const auto& in = *link->inertial;
      lm.inertia << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      if (!(lm.mass >= 0) || !std::isfinite(lm.mass))
        fail("urdf_path", file, "link '" + lm.name + "': mass must be finite and >= 0");
      if (!lm.inertia.allFinite()) fail("urdf_path", file, "link '" + lm.name + "': non-finite inertia");
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(lm.inertia);
      if (es.eigenvalues().minCoeff() < -1e-9 * std::max(1.0, es.eigenvalues().maxCoeff()))
        fail("urdf_path", file, "link '" + lm.name + "': inertia is not positive semi-definite");
      if (lm.mass > 0 && !(es.eigenvalues().minCoeff() > 0))
        fail("urdf_path", file, "link '" + lm.name + "': <inertial><inertia> must be positive definite "
                                "(every principal moment > 0) when mass > 0");
    }
    const RawLinkInfo& info = raw[lm.name];
    lm.has_contact = info.has_contact;
    lm.contact = info.contact;
    for (size_t c = 0; c < link->collision_array.size(); ++c) {
      CollisionElement ce;
      ce.origin = to_iso(link->collision_array[c]->origin);
      ce.geometry = convert_geometry(link->collision_array[c]->geometry, info.capsule_collisions.count(static_cast<int>(c)) > 0,
                                     base_directory, file, lm.name, options.load_meshes, mesh_cache);
      lm.collisions.push_back(std::move(ce));
    }
    for (size_t v = 0; v < link->visual_array.size(); ++v) {
      const ::urdf::VisualSharedPtr& vis = link->visual_array[v];
      VisualElement ve;
      ve.origin = to_iso(vis->origin);
      ve.geometry = convert_geometry(vis->geometry, info.capsule_visuals.count(static_cast<int>(v)) > 0, base_directory,
                                     file, lm.name, options.load_meshes, mesh_cache);
      if (vis->material) {
        const auto& c = vis->material->color;
        ve.rgba = Eigen::Vector4f(c.r, c.g, c.b, c.a);
      }
      lm.visuals.push_back(std::move(ve));
    }
    const int index = static_cast<int>(model.links.size());
    model.links.push_back(std::move(lm));
    std::vector<::urdf::LinkSharedPtr> children = link->child_links;
    std::stable_sort(children.begin(), children.end(), [&](const ::urdf::LinkSharedPtr& a, const ::urdf::LinkSharedPtr& b) {
      const auto ia = order.find(a->name), ib = order.find(b->name);
      return (ia == order.end() ? 1 << 30 : ia->second) < (ib == order.end() ? 1 << 30 : ib->second);
    });
    for (const auto& child : children) visit(child, index);
  };
  visit(root, -1);

  for (const LinkModel& l : model.links) {
    if (l.mimic_joint.empty()) continue;
    const int leader = model.find_joint(l.mimic_joint);
    if (leader < 0) fail("urdf_path", file, "joint '" + l.joint_name + "': mimics unknown joint '" + l.mimic_joint + "'");
    if (model.links[leader].joint_type == JointType::Fixed || l.joint_type == JointType::Fixed)
      fail("urdf_path", file, "joint '" + l.joint_name + "': mimic between fixed joints");
  }
  return model;
}

}  // namespace ea::urdf
