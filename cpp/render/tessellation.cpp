#include "render/tessellation.hpp"

#include <cmath>
#include <string>

#include "common/types.hpp"

namespace ea::render {
namespace {

void push_vertex(ShadedMesh& m, double x, double y, double z, double nx, double ny, double nz) {
  m.vertices.insert(m.vertices.end(), {float(x), float(y), float(z), float(nx), float(ny), float(nz)});
}

void push_triangle(ShadedMesh& m, uint32_t a, uint32_t b, uint32_t c) { m.indices.insert(m.indices.end(), {a, b, c}); }

/// Rings of a surface of revolution around z. ring_z[k], ring_r[k]: height and radius of ring k;
/// ring_nz[k], ring_nr[k]: normal components. Rings go from bottom (k = 0) to top.
void revolve(ShadedMesh& m, const std::vector<double>& ring_z, const std::vector<double>& ring_r,
             const std::vector<double>& ring_nz, const std::vector<double>& ring_nr, int slices) {
  const uint32_t base = uint32_t(m.vertex_count());
  const int rings = int(ring_z.size());
  for (int k = 0; k < rings; ++k) {
    for (int s = 0; s <= slices; ++s) {
      const double phi = 2.0 * M_PI * s / slices;
      const double c = std::cos(phi), sn = std::sin(phi);
      push_vertex(m, ring_r[k] * c, ring_r[k] * sn, ring_z[k], ring_nr[k] * c, ring_nr[k] * sn, ring_nz[k]);
    }
  }
  const uint32_t stride = uint32_t(slices + 1);
  for (int k = 0; k + 1 < rings; ++k) {
    for (int s = 0; s < slices; ++s) {
      const uint32_t a = base + k * stride + s, b = a + 1, c = a + stride, d = c + 1;
      // Skip the degenerate half of a quad at a pole (radius 0 ring).
      if (ring_r[k] > 0.0) push_triangle(m, a, b, d);
      if (ring_r[k + 1] > 0.0) push_triangle(m, a, d, c);
    }
  }
}

void disk(ShadedMesh& m, double z, double radius, bool facing_up, int slices) {
  const uint32_t centre = uint32_t(m.vertex_count());
  const double nz = facing_up ? 1.0 : -1.0;
  push_vertex(m, 0.0, 0.0, z, 0.0, 0.0, nz);
  for (int s = 0; s <= slices; ++s) {
    const double phi = 2.0 * M_PI * s / slices;
    push_vertex(m, radius * std::cos(phi), radius * std::sin(phi), z, 0.0, 0.0, nz);
  }
  for (int s = 0; s < slices; ++s) {
    const uint32_t a = centre + 1 + s, b = a + 1;
    if (facing_up)
      push_triangle(m, centre, a, b);
    else
      push_triangle(m, centre, b, a);
  }
}

}  // namespace

ShadedMesh tessellate_unit_box() {
  ShadedMesh m;
  // For each face: normal axis, sign; the two tangent axes chosen so that (t1 × t2) = normal.
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      const int t1 = (axis + 1) % 3, t2 = (axis + 2) % 3;
      const uint32_t base = uint32_t(m.vertex_count());
      const double corners[4][2] = {{-0.5, -0.5}, {0.5, -0.5}, {0.5, 0.5}, {-0.5, 0.5}};
      for (const auto& c : corners) {
        double p[3], n[3] = {0.0, 0.0, 0.0};
        p[axis] = 0.5 * sign;
        // Mirror t1 on negative faces to keep counter-clockwise winding seen from outside.
        p[t1] = c[0] * sign;
        p[t2] = c[1];
        n[axis] = sign;
        push_vertex(m, p[0], p[1], p[2], n[0], n[1], n[2]);
      }
      push_triangle(m, base, base + 1, base + 2);
      push_triangle(m, base, base + 2, base + 3);
    }
  }
  return m;
}

ShadedMesh tessellate_unit_sphere(int slices, int stacks) {
  ShadedMesh m;
  std::vector<double> z, r, nz, nr;
  for (int k = 0; k <= stacks; ++k) {
    const double theta = M_PI * (1.0 - double(k) / stacks);  // bottom pole to top pole
    const double c = std::cos(theta), s = k == 0 || k == stacks ? 0.0 : std::sin(theta);
    z.push_back(c);
    r.push_back(s);
    nz.push_back(c);
    nr.push_back(s);
  }
  revolve(m, z, r, nz, nr, slices);
  return m;
}

ShadedMesh tessellate_unit_cylinder(int slices) {
  ShadedMesh m;
  revolve(m, {-0.5, 0.5}, {1.0, 1.0}, {0.0, 0.0}, {1.0, 1.0}, slices);
  disk(m, 0.5, 1.0, true, slices);
  disk(m, -0.5, 1.0, false, slices);
  return m;
}

ShadedMesh tessellate_capsule(double radius, double length, int slices, int hemisphere_stacks) {
  require(std::isfinite(radius) && radius > 0.0, "radius", "expected a finite positive capsule radius");
  require(std::isfinite(length) && length >= 0.0, "length", "expected a finite non-negative capsule length");
  ShadedMesh m;
  std::vector<double> z, r, nz, nr;
  const double h = 0.5 * length;
  for (int k = 0; k <= hemisphere_stacks; ++k) {  // bottom hemisphere, pole to equator
    const double theta = M_PI * (1.0 - 0.5 * double(k) / hemisphere_stacks);
    const double c = std::cos(theta), s = k == 0 ? 0.0 : std::sin(theta);
    z.push_back(-h + radius * c);
    r.push_back(radius * s);
    nz.push_back(c);
    nr.push_back(s);
  }
  for (int k = 0; k <= hemisphere_stacks; ++k) {  // top hemisphere, equator to pole
    const double theta = 0.5 * M_PI * (1.0 - double(k) / hemisphere_stacks);
    const double c = std::cos(theta), s = k == hemisphere_stacks ? 0.0 : std::sin(theta);
    z.push_back(h + radius * c);
    r.push_back(radius * s);
    nz.push_back(c);
    nr.push_back(s);
  }
  revolve(m, z, r, nz, nr, slices);
  return m;
}

ShadedMesh tessellate_triangle_mesh(const TriangleMesh& mesh, const std::string& argument) {
  const int n = int(mesh.vertices.size());
  require(!mesh.triangles.empty(), argument + ".triangles", "expected at least one triangle");
  for (int i = 0; i < n; ++i)
    require(mesh.vertices[i].allFinite(), argument + ".vertices",
            "expected finite values (vertex " + std::to_string(i) + " is NaN or Inf)");
  ShadedMesh m;
  m.vertices.reserve(mesh.triangles.size() * 18);
  m.indices.reserve(mesh.triangles.size() * 3);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    for (int j = 0; j < 3; ++j)
      require(tri[j] >= 0 && tri[j] < n, argument + ".triangles",
              "index " + std::to_string(tri[j]) + " of triangle " + std::to_string(t) + " is outside [0, " +
                  std::to_string(n) + ")");
    const Eigen::Vector3f a = mesh.vertices[tri[0]], b = mesh.vertices[tri[1]], c = mesh.vertices[tri[2]];
    Eigen::Vector3f normal = (b - a).cross(c - a);
    const float len = normal.norm();
    normal = len > 0.0f ? Eigen::Vector3f(normal / len) : Eigen::Vector3f(0.0f, 0.0f, 1.0f);
    const uint32_t base = uint32_t(m.vertex_count());
    for (const Eigen::Vector3f& p : {a, b, c}) push_vertex(m, p.x(), p.y(), p.z(), normal.x(), normal.y(), normal.z());
    push_triangle(m, base, base + 1, base + 2);
  }
  return m;
}

}  // namespace ea::render
