#include "render/camera_rig.hpp"

#include <algorithm>

namespace ea::render {

std::size_t CameraRig::find(const std::string& name) const {
  for (std::size_t i = 0; i < mounts_.size(); ++i)
    if (mounts_[i].name == name) return i;
  return mounts_.size();
}

void CameraRig::add(const CameraMount& mount) {
  require(!mount.name.empty(), "name", "expected a non-empty camera name");
  require(find(mount.name) == mounts_.size(), "name", "a camera named '" + mount.name + "' already exists");
  set(mount);
}

void CameraRig::set(const CameraMount& mount) {
  require(!mount.name.empty(), "name", "expected a non-empty camera name");
  mount.intrinsics.validate("intrinsics");
  require_rigid(mount.parent_from_camera.matrix(), "parent_from_camera");
  const std::size_t i = find(mount.name);
  if (i == mounts_.size())
    mounts_.push_back(mount);
  else
    mounts_[i] = mount;
}

void CameraRig::remove(const std::string& name) {
  const std::size_t i = find(name);
  require(i < mounts_.size(), "name", "no camera named '" + name + "'");
  mounts_.erase(mounts_.begin() + std::ptrdiff_t(i));
}

bool CameraRig::contains(const std::string& name) const { return find(name) < mounts_.size(); }

std::vector<std::string> CameraRig::names() const {
  std::vector<std::string> out;
  for (const CameraMount& m : mounts_) out.push_back(m.name);
  return out;
}

const CameraMount& CameraRig::mount(const std::string& name) const {
  const std::size_t i = find(name);
  if (i == mounts_.size()) {
    std::string known;
    for (const CameraMount& m : mounts_) known += (known.empty() ? "" : ", ") + m.name;
    throw std::invalid_argument("name: no camera named '" + name + "' (cameras: " + known + ")");
  }
  return mounts_[i];
}

std::vector<std::string> CameraRig::frames() const {
  std::vector<std::string> out;
  for (const CameraMount& m : mounts_)
    if (!m.parent_frame.empty() && std::find(out.begin(), out.end(), m.parent_frame) == out.end())
      out.push_back(m.parent_frame);
  return out;
}

Camera CameraRig::camera(const std::string& name, const FrameLookup& frames, int width, int height) const {
  const CameraMount& m = mount(name);
  require(width >= 0 && height >= 0 && (width > 0) == (height > 0), "width",
          "expected width and height both > 0 (resize) or both 0 (mount resolution), got " + std::to_string(width) + "x" +
              std::to_string(height));
  Camera camera;
  camera.intrinsics = width > 0 ? m.intrinsics.resized(width, height) : m.intrinsics;
  Eigen::Isometry3d world_from_parent = Eigen::Isometry3d::Identity();
  if (!m.parent_frame.empty()) {
    require(bool(frames), "frames", "camera '" + name + "' is mounted on frame '" + m.parent_frame + "' but no frame lookup was given");
    world_from_parent = frames(m.parent_frame);
    require_rigid(world_from_parent.matrix(), "frames['" + m.parent_frame + "']");
  }
  camera.world_from_camera = world_from_parent * m.parent_from_camera;
  return camera;
}

std::vector<Camera> CameraRig::cameras(const std::vector<std::string>& names, const FrameLookup& frames, int width,
                                       int height) const {
  std::vector<Camera> out;
  out.reserve(names.size());
  for (const std::string& name : names) out.push_back(camera(name, frames, width, height));
  return out;
}

const std::vector<std::string>& standard_camera_names() {
  static const std::vector<std::string> names = {"front",       "overhead",           "wrist_left",
                                                 "wrist_right", "over_shoulder_left", "over_shoulder_right"};
  return names;
}

CameraRig standard_camera_rig(int width, int height, const std::string& left_hand_frame,
                              const std::string& right_hand_frame) {
  require(!left_hand_frame.empty(), "left_hand_frame", "expected a frame name");
  require(!right_hand_frame.empty(), "right_hand_frame", "expected a frame name");
  const Intrinsics fixed = Intrinsics::from_fov(width, height, 55.0, 0.05, 5.0);
  const Intrinsics wrist = Intrinsics::from_fov(width, height, 70.0, 0.01, 3.0);
  const Eigen::Vector3d z_up(0.0, 0.0, 1.0);
  CameraRig rig;
  auto world_camera = [&](const std::string& name, const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& up) { rig.add({name, fixed, "", look_at(eye, target, up)}); };
  // Wrist: 5 cm off the hand axis along hand +x, 3 cm up the hand, looking past the fingertips
  // (TCP at z = 0.1034); image up = hand +x, so the fingers show in the lower half.
  const Eigen::Isometry3d hand_from_wrist_camera =
      look_at(Eigen::Vector3d(0.05, 0.0, 0.03), Eigen::Vector3d(0.0, 0.0, 0.25), Eigen::Vector3d(1.0, 0.0, 0.0));
  world_camera("front", {1.65, 0.0, 0.95}, {0.3, 0.0, 0.2}, z_up);
  world_camera("overhead", {0.45, 0.0, 1.7}, {0.45, 0.0, 0.0}, {1.0, 0.0, 0.0});
  rig.add({"wrist_left", wrist, left_hand_frame, hand_from_wrist_camera});
  rig.add({"wrist_right", wrist, right_hand_frame, hand_from_wrist_camera});
  world_camera("over_shoulder_left", {-0.3, 0.9, 1.2}, {0.5, 0.1, 0.0}, z_up);
  world_camera("over_shoulder_right", {-0.3, -0.9, 1.2}, {0.5, -0.1, 0.0}, z_up);
  return rig;
}

}  // namespace ea::render
