#pragma once
/// Triangle meshes with normals for the renderer's primitives and user meshes (no OpenGL here).
#include <cstdint>
#include <vector>

#include "render/geometry.hpp"

namespace ea::render {

/// Interleaved vertices (x, y, z, nx, ny, nz) and counter-clockwise (seen from outside) triangles.
struct ShadedMesh {
  std::vector<float> vertices;   ///< 6 floats per vertex
  std::vector<uint32_t> indices;  ///< 3 per triangle
  std::size_t vertex_count() const { return vertices.size() / 6; }
  std::size_t triangle_count() const { return indices.size() / 3; }
};

/// Unit cube [-0.5, 0.5]^3, one normal per face (24 vertices, 12 triangles).
ShadedMesh tessellate_unit_box();
/// Unit sphere (radius 1) as a UV sphere with `slices` around z and `stacks` pole to pole.
ShadedMesh tessellate_unit_sphere(int slices = 32, int stacks = 16);
/// Capped cylinder of radius 1 and length 1 along z, centred at the origin.
ShadedMesh tessellate_unit_cylinder(int slices = 32);
/// Capsule along z, centred: cylinder of `radius` and `length` between hemisphere centres (m).
ShadedMesh tessellate_capsule(double radius, double length, int slices = 32, int hemisphere_stacks = 8);
/// Flat-shaded copy of a user mesh (face normals, three vertices per triangle). Throws
/// std::invalid_argument naming `argument` on out-of-range indices or non-finite vertices.
ShadedMesh tessellate_triangle_mesh(const TriangleMesh& mesh, const std::string& argument = "mesh");

}  // namespace ea::render
