#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "urdf/model.hpp"
#include "urdf/util.hpp"

namespace ea::urdf {
namespace fs = std::filesystem;
using detail::fail;
using detail::lower;
using detail::read_file;

namespace {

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

}  // namespace ea::urdf
