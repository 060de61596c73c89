#pragma once
/// Visual geometry handed from a scene (e.g. the Bullet scene) to the renderer.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <vector>

namespace ea::render {

/// Primitive kind of a visual shape.
enum class ShapeType { Box, Sphere, Cylinder, Capsule, Mesh };

/// Triangle mesh in its shape frame (metres), counter-clockwise winding seen from outside.
struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;   ///< N vertex positions (m)
  std::vector<Eigen::Vector3i> triangles;  ///< M index triples into `vertices`
};

/// One visual shape to draw.
struct VisualInstance {
  ShapeType type = ShapeType::Box;
  /// Box: full extents (m); Sphere: (radius, 0, 0); Cylinder/Capsule: (radius, length along local z, 0).
  /// For a capsule, `length` is the cylindrical part between the two hemisphere centres.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  /// Mesh only: already scaled, in the shape frame. Renderers cache uploaded meshes by address, so a
  /// mesh must not be modified once shared (make a new one instead).
  std::shared_ptr<const TriangleMesh> mesh;
  Eigen::Isometry3d world_from_shape = Eigen::Isometry3d::Identity();
  Eigen::Vector4f rgba = Eigen::Vector4f(0.7f, 0.7f, 0.7f, 1.0f);  ///< linear RGBA in [0, 1]
  int segmentation_id = 0;  ///< written to the segmentation image; background = -1
};

}  // namespace ea::render
