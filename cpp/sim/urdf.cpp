#include "sim/urdf.hpp"

#include <console_bridge/console.h>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>

namespace ea::sim {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const std::string& argument, const std::string& file, const std::string& problem) {
  throw std::invalid_argument(argument + ": " + file + ": " + problem);
}

bool read_file(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  out = ss.str();
  return static_cast<bool>(in) || in.eof();
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// ------------------------------------------------------------------ meshes
void parse_obj(const std::string& text, const std::string& file, TriangleMesh& mesh) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag)) continue;
    if (tag == "v") {
      double x, y, z;
      if (!(ls >> x >> y >> z) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
        fail("mesh_path", file, "line " + std::to_string(line_no) + ": expected 'v x y z'");
      mesh.vertices.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    } else if (tag == "f") {
      std::vector<int> face;
      std::string token;
      while (ls >> token) {
        const std::string index_text = token.substr(0, token.find('/'));
        char* end = nullptr;
        const long index = std::strtol(index_text.c_str(), &end, 10);
        if (index_text.empty() || *end != '\0' || index == 0)
          fail("mesh_path", file, "line " + std::to_string(line_no) + ": bad face index '" + token + "'");
        const long n = static_cast<long>(mesh.vertices.size());
        const long resolved = index > 0 ? index - 1 : n + index;
        if (resolved < 0 || resolved >= n)
          fail("mesh_path", file, "line " + std::to_string(line_no) + ": face index " + token + " out of range");
        face.push_back(static_cast<int>(resolved));
      }
      if (face.size() < 3) fail("mesh_path", file, "line " + std::to_string(line_no) + ": face with < 3 vertices");
      for (size_t k = 1; k + 1 < face.size(); ++k) mesh.triangles.emplace_back(face[0], face[k], face[k + 1]);
    }
  }
}

void parse_stl(const std::string& data, const std::string& file, TriangleMesh& mesh) {
  // Binary STL: 80-byte header, uint32 count, 50 bytes per triangle.
  if (data.size() >= 84) {
    std::uint32_t count = 0;
    std::memcpy(&count, data.data() + 80, 4);
    if (data.size() == 84 + static_cast<size_t>(count) * 50) {
      for (std::uint32_t t = 0; t < count; ++t) {
        const char* rec = data.data() + 84 + static_cast<size_t>(t) * 50 + 12;
        const int base = static_cast<int>(mesh.vertices.size());
        for (int v = 0; v < 3; ++v) {
          float xyz[3];
          std::memcpy(xyz, rec + 12 * v, 12);
          if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2]))
            fail("mesh_path", file, "non-finite vertex in binary STL");
          mesh.vertices.emplace_back(xyz[0], xyz[1], xyz[2]);
        }
        mesh.triangles.emplace_back(base, base + 1, base + 2);
      }
      return;
    }
  }
  // ASCII STL: "vertex x y z" triples.
  if (lower(data.substr(0, 5)) != "solid") fail("mesh_path", file, "not a binary or ASCII STL file");
  std::istringstream in(data);
  std::string word;
  std::vector<Eigen::Vector3f> facet;
  while (in >> word) {
    if (word == "vertex") {
      double x, y, z;
      if (!(in >> x >> y >> z)) fail("mesh_path", file, "bad 'vertex' record in ASCII STL");
      facet.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    } else if (word == "endfacet") {
      if (facet.size() != 3) fail("mesh_path", file, "facet without exactly 3 vertices in ASCII STL");
      const int base = static_cast<int>(mesh.vertices.size());
      for (const auto& v : facet) mesh.vertices.push_back(v);
      mesh.triangles.emplace_back(base, base + 1, base + 2);
      facet.clear();
    }
  }
}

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

Eigen::Isometry3d to_iso(const urdf::Pose& p) {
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

/// Checks `attribute` of `element` (named `where` in messages): `count` numbers, all finite, and
/// > 0 (positive), >= 0 (non_negative) or != 0 (non_zero) when asked; absent is fine unless `required`.
enum class Sign { Any, Positive, NonNegative, NonZero };
void check_numbers(TiXmlElement* element, const char* attribute, size_t count, Sign sign, bool required,
                   const std::string& where, const std::string& file, const std::string& link) {
  const char* text = element->Attribute(attribute);
  if (!text) {
    if (required)
      fail("urdf_path", file, "link '" + link + "': " + where + " lacks the attribute '" + attribute + "'");
    return;
  }
  std::vector<double> v;
  const bool parsed = parse_numbers(text, v);
  bool ok = parsed && v.size() == count;
  for (double x : v) {
    ok = ok && std::isfinite(x);
    if (sign == Sign::Positive) ok = ok && x > 0;
    if (sign == Sign::NonNegative) ok = ok && x >= 0;
    if (sign == Sign::NonZero) ok = ok && x != 0;
  }
  if (ok) return;
  const char* what = sign == Sign::Positive ? "finite and > 0"
                     : sign == Sign::NonNegative ? "finite and >= 0"
                     : sign == Sign::NonZero ? "finite and non-zero" : "finite";
  fail("urdf_path", file, "link '" + link + "': " + where + " " + attribute + "=\"" + text + "\": expected " +
                              std::to_string(count) + (count == 1 ? " number, " : " numbers, ") + what);
}

void check_origin(TiXmlElement* parent, const std::string& where, const std::string& file, const std::string& link) {
  if (TiXmlElement* o = parent->FirstChildElement("origin")) {
    check_numbers(o, "xyz", 3, Sign::Any, false, where + "<origin>", file, link);
    check_numbers(o, "rpy", 3, Sign::Any, false, where + "<origin>", file, link);
  }
}

void check_link_numbers(TiXmlElement* link, const std::string& file) {
  const char* name_attr = link->Attribute("name");
  const std::string name = name_attr ? name_attr : "?";
  if (TiXmlElement* in = link->FirstChildElement("inertial")) {
    check_origin(in, "<inertial>", file, name);
    TiXmlElement* mass = in->FirstChildElement("mass");
    if (!mass) fail("urdf_path", file, "link '" + name + "': <inertial> without <mass>");
    // mass 0 is URDF's massless link (same as no <inertial>); any other value must be > 0.
    check_numbers(mass, "value", 1, Sign::NonNegative, true, "<inertial><mass>", file, name);
    TiXmlElement* inertia = in->FirstChildElement("inertia");
    if (!inertia) fail("urdf_path", file, "link '" + name + "': <inertial> without <inertia>");
    for (const char* a : {"ixx", "iyy", "izz"})
      check_numbers(inertia, a, 1, Sign::NonNegative, true, "<inertial><inertia>", file, name);
    for (const char* a : {"ixy", "ixz", "iyz"})
      check_numbers(inertia, a, 1, Sign::Any, true, "<inertial><inertia>", file, name);
    // A body with mass needs every principal moment > 0 (Bullet divides by them).
    auto value = [](TiXmlElement* e, const char* a) { return std::strtod(e->Attribute(a), nullptr); };
    if (value(mass, "value") > 0) {
      Eigen::Matrix3d m;
      m << value(inertia, "ixx"), value(inertia, "ixy"), value(inertia, "ixz"), value(inertia, "ixy"),
          value(inertia, "iyy"), value(inertia, "iyz"), value(inertia, "ixz"), value(inertia, "iyz"),
          value(inertia, "izz");
      if (!(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m).eigenvalues().minCoeff() > 0))
        fail("urdf_path", file, "link '" + name + "': <inertial><inertia> must be positive definite "
                                "(every principal moment > 0) when mass > 0");
    }
  }
  for (const char* kind : {"collision", "visual"}) {
    const std::string tag = std::string("<") + kind + ">";
    for (TiXmlElement* el = link->FirstChildElement(kind); el; el = el->NextSiblingElement(kind)) {
      check_origin(el, tag, file, name);
      TiXmlElement* geom = el->FirstChildElement("geometry");
      if (!geom) fail("urdf_path", file, "link '" + name + "': " + tag + " without <geometry>");
      TiXmlElement* shape = geom->FirstChildElement();
      if (!shape) fail("urdf_path", file, "link '" + name + "': " + tag + "<geometry> is empty");
      const std::string type = shape->Value();
      const std::string where = tag + "<" + type + ">";
      if (type == "box") {
        check_numbers(shape, "size", 3, Sign::Positive, true, where, file, name);
      } else if (type == "sphere") {
        check_numbers(shape, "radius", 1, Sign::Positive, true, where, file, name);
      } else if (type == "cylinder" || type == "capsule") {
        check_numbers(shape, "radius", 1, Sign::Positive, true, where, file, name);
        // a capsule of length 0 is a sphere; a cylinder needs a length
        check_numbers(shape, "length", 1, type == "capsule" ? Sign::NonNegative : Sign::Positive, true, where, file,
                      name);
      } else if (type == "mesh") {
        check_numbers(shape, "scale", 3, Sign::NonZero, false, where, file, name);
      } else {
        fail("urdf_path", file, "link '" + name + "': " + tag + "<geometry> has unsupported shape <" + type +
                                    "> (box, sphere, cylinder, capsule, mesh)");
      }
    }
  }
}

void check_document_numbers(TiXmlElement* robot, const std::string& file) {
  for (TiXmlElement* link = robot->FirstChildElement("link"); link; link = link->NextSiblingElement("link"))
    check_link_numbers(link, file);
  for (TiXmlElement* j = robot->FirstChildElement("joint"); j; j = j->NextSiblingElement("joint")) {
    const char* jn = j->Attribute("name");
    const std::string where = std::string("joint '") + (jn ? jn : "?") + "'";
    auto check_joint = [&](TiXmlElement* e, const char* attribute, size_t count, const char* tag) {
      const char* text = e->Attribute(attribute);
      if (!text) return;
      std::vector<double> v;
      bool ok = parse_numbers(text, v) && v.size() == count;
      for (double x : v) ok = ok && std::isfinite(x);
      if (!ok)
        fail("urdf_path", file, where + ": " + tag + " " + attribute + "=\"" + text + "\": expected " +
                                    std::to_string(count) + (count == 1 ? " finite number" : " finite numbers"));
    };
    if (TiXmlElement* o = j->FirstChildElement("origin")) {
      check_joint(o, "xyz", 3, "<origin>");
      check_joint(o, "rpy", 3, "<origin>");
    }
    if (TiXmlElement* a = j->FirstChildElement("axis")) check_joint(a, "xyz", 3, "<axis>");
    if (TiXmlElement* l = j->FirstChildElement("limit"))
      for (const char* attr : {"lower", "upper", "effort", "velocity"}) check_joint(l, attr, 1, "<limit>");
    if (TiXmlElement* d = j->FirstChildElement("dynamics"))
      for (const char* attr : {"damping", "friction"}) check_joint(d, attr, 1, "<dynamics>");
  }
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

Geometry convert_geometry(const urdf::GeometrySharedPtr& g, bool capsule, const std::string& base_dir,
                          const std::string& file, const std::string& link,
                          std::map<std::string, std::shared_ptr<const TriangleMesh>>& mesh_cache) {
  Geometry out;
  if (!g) fail("urdf_path", file, "link '" + link + "': element without geometry");
  switch (g->type) {
    case urdf::Geometry::BOX: {
      const auto* b = static_cast<const urdf::Box*>(g.get());
      out.type = ShapeType::Box;
      out.size = Eigen::Vector3d(b->dim.x, b->dim.y, b->dim.z);
      break;
    }
    case urdf::Geometry::SPHERE: {
      const auto* s = static_cast<const urdf::Sphere*>(g.get());
      out.type = ShapeType::Sphere;
      out.size = Eigen::Vector3d(s->radius, 0, 0);
      break;
    }
    case urdf::Geometry::CYLINDER: {
      const auto* c = static_cast<const urdf::Cylinder*>(g.get());
      out.type = capsule ? ShapeType::Capsule : ShapeType::Cylinder;
      out.size = Eigen::Vector3d(c->radius, c->length, 0);
      break;
    }
    case urdf::Geometry::MESH: {
      const auto* m = static_cast<const urdf::Mesh*>(g.get());
      out.type = ShapeType::Mesh;
      out.size = Eigen::Vector3d(m->scale.x, m->scale.y, m->scale.z);
      out.mesh_path = resolve_mesh(m->filename, base_dir);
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

std::shared_ptr<const TriangleMesh> load_mesh(const std::string& mesh_path, const Eigen::Vector3d& scale) {
  if (!scale.allFinite() || (scale.array() == 0).any())
    throw std::invalid_argument("scale: expected finite non-zero per-axis scale");
  if (!fs::exists(mesh_path)) fail("mesh_path", mesh_path, "file not found");
  std::string data;
  if (!read_file(mesh_path, data)) fail("mesh_path", mesh_path, "cannot read file");
  auto mesh = std::make_shared<TriangleMesh>();
  const std::string ext = lower(fs::path(mesh_path).extension().string());
  if (ext == ".obj") {
    parse_obj(data, mesh_path, *mesh);
  } else if (ext == ".stl") {
    parse_stl(data, mesh_path, *mesh);
  } else {
    fail("mesh_path", mesh_path, "unsupported mesh format '" + ext + "' (OBJ and STL are supported)");
  }
  if (mesh->triangles.empty()) fail("mesh_path", mesh_path, "mesh has no triangles");
  const Eigen::Vector3f s = scale.cast<float>();
  for (auto& v : mesh->vertices) v = v.cwiseProduct(s);
  if (scale.prod() < 0)  // mirrored: keep counter-clockwise winding
    for (auto& t : mesh->triangles) std::swap(t[1], t[2]);
  return mesh;
}

void validate_urdf_values(const std::string& xml, const std::string& source_name) {
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error()) {
    std::ostringstream os;
    os << "malformed XML (line " << doc.ErrorRow() << ", column " << doc.ErrorCol() << "): " << doc.ErrorDesc();
    fail("urdf_path", source_name, os.str());
  }
  TiXmlElement* robot = doc.RootElement();
  if (!robot || std::string(robot->Value()) != "robot") fail("urdf_path", source_name, "root element is not <robot>");
  check_document_numbers(robot, source_name);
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

RobotModel parse_urdf_file(const std::string& urdf_path) {
  if (urdf_path.empty()) throw std::invalid_argument("urdf_path: empty file name");
  if (!fs::exists(urdf_path)) fail("urdf_path", urdf_path, "file not found");
  if (fs::is_directory(urdf_path)) fail("urdf_path", urdf_path, "is a directory, expected a URDF file");
  std::string xml;
  if (!read_file(urdf_path, xml)) fail("urdf_path", urdf_path, "cannot read file");
  const std::string dir = fs::absolute(urdf_path).parent_path().string();
  RobotModel model = parse_urdf_string(xml, dir, urdf_path);
  return model;
}

RobotModel parse_urdf_string(const std::string& xml, const std::string& base_directory,
                             const std::string& source_name) {
  const std::string& file = source_name;
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error()) {
    std::ostringstream os;
    os << "malformed XML (line " << doc.ErrorRow() << ", column " << doc.ErrorCol() << "): " << doc.ErrorDesc();
    fail("urdf_path", file, os.str());
  }
  TiXmlElement* robot = doc.RootElement();
  if (!robot || std::string(robot->Value()) != "robot") fail("urdf_path", file, "root element is not <robot>");
  check_document_numbers(robot, file);

  std::map<std::string, RawLinkInfo> raw;
  std::vector<std::string> joint_child_order;
  scan_document(robot, file, raw, joint_child_order);
  TiXmlPrinter printer;
  doc.Accept(&printer);

  urdf::ModelInterfaceSharedPtr urdf_model;
  std::string messages, errors;
  {
    std::lock_guard<std::mutex> lock(parse_mutex());
    CaptureHandler handler;
    console_bridge::useOutputHandler(&handler);
    try {
      urdf_model = urdf::parseURDF(printer.CStr());
    } catch (const std::exception& e) {
      handler.messages += std::string(handler.messages.empty() ? "" : "; ") + e.what();
    }
    console_bridge::restorePreviousOutputHandler();
    messages = handler.messages;
    errors = handler.errors;
  }
  if (urdf_model && !errors.empty()) fail("urdf_path", file, "invalid URDF: " + errors);
  if (!urdf_model) fail("urdf_path", file, "invalid URDF: " + (messages.empty() ? std::string("parse failed") : messages));
  urdf::LinkConstSharedPtr root = urdf_model->getRoot();
  if (!root) fail("urdf_path", file, "invalid URDF: no root link");

  std::map<std::string, int> order;
  for (size_t i = 0; i < joint_child_order.size(); ++i) order.emplace(joint_child_order[i], static_cast<int>(i));

  RobotModel model;
  model.name = urdf_model->getName();
  model.source = file;
  std::map<std::string, std::shared_ptr<const TriangleMesh>> mesh_cache;

  std::function<void(const urdf::LinkConstSharedPtr&, int)> visit = [&](const urdf::LinkConstSharedPtr& link,
                                                                        int parent) {
    LinkModel lm;
    lm.name = link->name;
    lm.parent = parent;
    if (parent >= 0) {
      const urdf::JointConstSharedPtr& j = link->parent_joint;
      lm.joint_name = j->name;
      lm.joint_origin = to_iso(j->parent_to_joint_origin_transform);
      switch (j->type) {
        case urdf::Joint::REVOLUTE: lm.joint_type = JointType::Revolute; break;
        case urdf::Joint::CONTINUOUS: lm.joint_type = JointType::Continuous; break;
        case urdf::Joint::PRISMATIC: lm.joint_type = JointType::Prismatic; break;
        case urdf::Joint::FIXED: lm.joint_type = JointType::Fixed; break;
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
                                     base_directory, file, lm.name, mesh_cache);
      lm.collisions.push_back(std::move(ce));
    }
    for (size_t v = 0; v < link->visual_array.size(); ++v) {
      const urdf::VisualSharedPtr& vis = link->visual_array[v];
      VisualElement ve;
      ve.origin = to_iso(vis->origin);
      ve.geometry = convert_geometry(vis->geometry, info.capsule_visuals.count(static_cast<int>(v)) > 0, base_directory,
                                     file, lm.name, mesh_cache);
      if (vis->material) {
        const auto& c = vis->material->color;
        ve.rgba = Eigen::Vector4f(c.r, c.g, c.b, c.a);
      }
      lm.visuals.push_back(std::move(ve));
    }
    const int index = static_cast<int>(model.links.size());
    model.links.push_back(std::move(lm));
    std::vector<urdf::LinkSharedPtr> children = link->child_links;
    std::stable_sort(children.begin(), children.end(), [&](const urdf::LinkSharedPtr& a, const urdf::LinkSharedPtr& b) {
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

}  // namespace ea::sim
