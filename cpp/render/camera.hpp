#pragma once
/// Pinhole cameras in the OpenCV convention (x right, y down, z forward; pixel centres at integers).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "common/types.hpp"

namespace ea::render {

/// Pinhole intrinsics. Pixel (u, v) = (column, row), row 0 = top; the centre of pixel (i, j) is at
/// u = i, v = j, so a centred principal point is cx = (width - 1) / 2, cy = (height - 1) / 2.
/// u = fx * x / z + cx, v = fy * y / z + cy for a point (x, y, z) in the camera frame.
struct Intrinsics {
  double fx = 0.0;     ///< focal length along u (pixels)
  double fy = 0.0;     ///< focal length along v (pixels)
  double cx = 0.0;     ///< principal point u (pixels)
  double cy = 0.0;     ///< principal point v (pixels)
  int width = 0;       ///< image width (pixels)
  int height = 0;      ///< image height (pixels)
  double near = 0.01;  ///< near clipping distance along z (m)
  double far = 10.0;   ///< far clipping distance along z (m); nothing beyond it is rendered

  /// Square pixels, centred principal point, vertical field of view `fov_y_deg` (degrees).
  static Intrinsics from_fov(int width, int height, double fov_y_deg, double near = 0.01, double far = 10.0);

  /// Throws std::invalid_argument naming `argument`.<field> unless the intrinsics are usable.
  void validate(const std::string& argument = "intrinsics") const;
  /// Same camera at another resolution (focal lengths and principal point scaled with the image).
  Intrinsics resized(int new_width, int new_height) const;
  /// 3×3 calibration matrix K.
  Eigen::Matrix3d matrix() const;
  /// 4×4 OpenGL clip-from-camera matrix for a camera frame in the OpenCV convention: image row v is
  /// framebuffer row v (GL window y = v, so the framebuffer read from y = 0 up is the image from the
  /// top down); clip z maps [near, far] to [-1, 1]; clip w = z.
  Eigen::Matrix4d projection() const;
  /// Vertical field of view (degrees).
  double fov_y_deg() const;
};

/// A posed pinhole camera.
struct Camera {
  Intrinsics intrinsics;
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();  ///< camera frame: OpenCV

  /// Throws std::invalid_argument naming `argument` on bad intrinsics or a non-finite/non-rigid pose.
  void validate(const std::string& argument = "camera") const;
  /// Pixel coordinates (u, v) of world points, N×2; points: N×3 world (m). Points at z <= 0 give NaN.
  RowMatrixXd project(const Eigen::Ref<const RowMatrixXd>& points) const;
  /// Points in the camera frame, N×3 (m); z is the depth an ideal depth image reports.
  RowMatrixXd to_camera(const Eigen::Ref<const RowMatrixXd>& points) const;
};

/// world_from_camera for a camera at `eye` looking at `target` (OpenCV frame: z towards the target,
/// image up ≈ `up`, i.e. camera y ≈ -up). Throws std::invalid_argument if eye == target or up ∥ view.
Eigen::Isometry3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

/// Whether `pose` is finite, rigid (orthonormal right-handed rotation, tolerance 1e-6), last row (0, 0, 0, 1).
bool is_rigid(const Eigen::Matrix4d& pose);
/// Throws std::invalid_argument naming `argument` unless `pose` is finite with an orthonormal,
/// right-handed rotation (tolerance 1e-6) and last row (0, 0, 0, 1).
void require_rigid(const Eigen::Matrix4d& pose, const std::string& argument);

}  // namespace ea::render
