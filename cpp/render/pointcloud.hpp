#pragma once
/// Point clouds in the world frame from depth images; multi-camera fusion, crop and downsampling.
#include <cstdint>
#include <limits>
#include <vector>

#include "render/camera.hpp"
#include "render/renderer.hpp"

namespace ea::render {

/// N points with optional per-point colour and segmentation id.
struct PointCloud {
  RowMatrixXd points;                                                  ///< N×3 world (m)
  Eigen::Matrix<uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> colors;  ///< N×3 RGB if has_colors, else 0×3
  Eigen::VectorXi segmentation;                                        ///< N ids if has_segmentation, else empty
  bool has_colors = false;
  bool has_segmentation = false;
  Eigen::Index size() const { return points.rows(); }
};

/// Back-projects every pixel with a finite depth > 0 into the world frame (row-major pixel order).
/// depth: H×W z-depth (m); rgb: H×3W interleaved or empty; segmentation: H×W or empty (H, W of the camera).
PointCloud point_cloud_from_depth(const Camera& camera, const Eigen::Ref<const RowMatrixXf>& depth,
                                  const Eigen::Ref<const RowMatrixXu8>& rgb = RowMatrixXu8(),
                                  const Eigen::Ref<const RowMatrixXi>& segmentation = RowMatrixXi());

/// Fusion of several clouds, applied in this order: concatenate, crop to the box
/// [crop_min, crop_max], voxel downsample (voxel_size > 0: one point per occupied voxel, the input
/// point nearest to the voxel's centroid, so colour and id stay those of a real point), then
/// resample to exactly num_points (num_points > 0: a seeded random subset without replacement, or,
/// if fewer points remain, all of them followed by seeded draws with replacement; zero remaining
/// points give num_points points at the origin with colour 0 and segmentation -1).
struct FuseOptions {
  Eigen::Vector3d crop_min = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  Eigen::Vector3d crop_max = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  double voxel_size = 0.0;  ///< m; 0 = no voxel downsampling
  int num_points = 0;       ///< 0 = keep every point
  uint64_t seed = 0;        ///< random resampling seed
};

/// Colours / segmentation are kept only when every input cloud has them.
PointCloud fuse_point_clouds(const std::vector<PointCloud>& clouds, const FuseOptions& options = FuseOptions());

}  // namespace ea::render
