#include "render/camera.hpp"

#include <cmath>
#include <limits>

namespace ea::render {

Intrinsics Intrinsics::from_fov(int width, int height, double fov_y_deg, double near, double far) {
  require(width > 0, "width", "expected a positive image width, got " + std::to_string(width));
  require(height > 0, "height", "expected a positive image height, got " + std::to_string(height));
  require(std::isfinite(fov_y_deg) && fov_y_deg > 0.0 && fov_y_deg < 180.0, "fov_y_deg",
          "expected a field of view in (0, 180) degrees, got " + std::to_string(fov_y_deg));
  Intrinsics k;
  k.fy = 0.5 * height / std::tan(0.5 * fov_y_deg * M_PI / 180.0);
  k.fx = k.fy;
  k.cx = 0.5 * (width - 1);
  k.cy = 0.5 * (height - 1);
  k.width = width;
  k.height = height;
  k.near = near;
  k.far = far;
  k.validate("intrinsics");
  return k;
}

void Intrinsics::validate(const std::string& argument) const {
  require(width > 0 && width <= 16384, argument + ".width",
          "expected an image width in [1, 16384], got " + std::to_string(width));
  require(height > 0 && height <= 16384, argument + ".height",
          "expected an image height in [1, 16384], got " + std::to_string(height));
  require(std::isfinite(fx) && fx > 0.0, argument + ".fx", "expected a finite positive focal length, got " + std::to_string(fx));
  require(std::isfinite(fy) && fy > 0.0, argument + ".fy", "expected a finite positive focal length, got " + std::to_string(fy));
  require(std::isfinite(cx), argument + ".cx", "expected a finite principal point");
  require(std::isfinite(cy), argument + ".cy", "expected a finite principal point");
  require(std::isfinite(near) && near > 0.0, argument + ".near",
          "expected a finite positive near distance, got " + std::to_string(near));
  require(std::isfinite(far) && far > near, argument + ".far",
          "expected a finite far distance greater than near (" + std::to_string(near) + "), got " + std::to_string(far));
}

Intrinsics Intrinsics::resized(int new_width, int new_height) const {
  require(new_width > 0, "width", "expected a positive image width, got " + std::to_string(new_width));
  require(new_height > 0, "height", "expected a positive image height, got " + std::to_string(new_height));
  Intrinsics k = *this;
  const double sx = double(new_width) / width, sy = double(new_height) / height;
  k.fx = fx * sx;
  k.fy = fy * sy;
  // Pixel edges scale; pixel centres sit half a pixel inside them.
  k.cx = (cx + 0.5) * sx - 0.5;
  k.cy = (cy + 0.5) * sy - 0.5;
  k.width = new_width;
  k.height = new_height;
  return k;
}

Eigen::Matrix3d Intrinsics::matrix() const {
  Eigen::Matrix3d k;
  k << fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0;
  return k;
}

Eigen::Matrix4d Intrinsics::projection() const {
  // NDC x = 2 (u + 0.5) / W - 1 with u = fx x / z + cx (pixel centre at integer u); likewise y with v.
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = 2.0 * fx / width;
  p(0, 2) = (2.0 * cx + 1.0) / width - 1.0;
  p(1, 1) = 2.0 * fy / height;
  p(1, 2) = (2.0 * cy + 1.0) / height - 1.0;
  p(2, 2) = (far + near) / (far - near);
  p(2, 3) = -2.0 * far * near / (far - near);
  p(3, 2) = 1.0;
  return p;
}

double Intrinsics::fov_y_deg() const { return 2.0 * std::atan(0.5 * height / fy) * 180.0 / M_PI; }

bool is_rigid(const Eigen::Matrix4d& pose) {
  if (!pose.allFinite()) return false;
  const Eigen::Matrix3d r = pose.topLeftCorner<3, 3>();
  return (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 && r.determinant() > 0.0 &&
         pose.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1));
}

void require_rigid(const Eigen::Matrix4d& pose, const std::string& argument) {
  if (is_rigid(pose)) return;
  require_finite(pose, argument);
  const Eigen::Matrix3d r = pose.topLeftCorner<3, 3>();
  const bool orthonormal = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
                           r.determinant() > 0.0;
  require(orthonormal, argument, "expected a rigid transform (orthonormal right-handed rotation)");
  require(pose.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1)), argument, "expected last row (0, 0, 0, 1)");
}

void Camera::validate(const std::string& argument) const {
  intrinsics.validate(argument + ".intrinsics");
  require_rigid(world_from_camera.matrix(), argument + ".world_from_camera");
}

RowMatrixXd Camera::to_camera(const Eigen::Ref<const RowMatrixXd>& points) const {
  require_shape(points, -1, 3, "points");
  require_finite(points, "points");
  const Eigen::Isometry3d camera_from_world = world_from_camera.inverse();
  RowMatrixXd out(points.rows(), 3);
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    out.row(i) = (camera_from_world * Eigen::Vector3d(points.row(i).transpose())).transpose();
  return out;
}

RowMatrixXd Camera::project(const Eigen::Ref<const RowMatrixXd>& points) const {
  const RowMatrixXd p = to_camera(points);
  RowMatrixXd uv(p.rows(), 2);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const double z = p(i, 2);
    if (z <= 0.0) {
      uv.row(i) << nan, nan;
    } else {
      uv(i, 0) = intrinsics.fx * p(i, 0) / z + intrinsics.cx;
      uv(i, 1) = intrinsics.fy * p(i, 1) / z + intrinsics.cy;
    }
  }
  return uv;
}

Eigen::Isometry3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  require_finite(eye, "eye");
  require_finite(target, "target");
  require_finite(up, "up");
  const Eigen::Vector3d forward = target - eye;
  require(forward.norm() > 1e-9, "target", "expected a target different from eye");
  const Eigen::Vector3d z = forward.normalized();
  // OpenCV frame: y (down) = -up projected, x (right) = y × z = z × up, y = z × x.
  const Eigen::Vector3d x_raw = z.cross(up);
  require(x_raw.norm() > 1e-9 * std::max(1.0, up.norm()), "up",
          "expected an up vector not parallel to the viewing direction");
  const Eigen::Vector3d x = x_raw.normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = x;
  pose.linear().col(1) = y;
  pose.linear().col(2) = z;
  pose.translation() = eye;
  return pose;
}

}  // namespace ea::render
