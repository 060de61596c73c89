#pragma once
/// Named cameras mounted on named frames (world or robot links), independent of any physics engine.
#include <functional>
#include <string>
#include <vector>

#include "render/camera.hpp"

namespace ea::render {

/// A camera fixed to a frame: world_from_camera = world_from_parent * parent_from_camera.
struct CameraMount {
  std::string name;
  Intrinsics intrinsics;
  std::string parent_frame;  ///< "" = world; otherwise a frame (link) name resolved at query time
  Eigen::Isometry3d parent_from_camera = Eigen::Isometry3d::Identity();  ///< OpenCV camera frame
};

/// Resolves a frame name to its world pose; throws (e.g. std::invalid_argument) for unknown names.
using FrameLookup = std::function<Eigen::Isometry3d(const std::string& frame)>;

/// Ordered set of named camera mounts.
class CameraRig {
 public:
  /// Adds a mount; throws std::invalid_argument if the name is empty or taken, or the mount is invalid.
  void add(const CameraMount& mount);
  /// Adds or replaces the mount with this name.
  void set(const CameraMount& mount);
  /// Removes a mount; throws std::invalid_argument naming `name` if it does not exist.
  void remove(const std::string& name);
  bool contains(const std::string& name) const;
  /// Mount names in insertion order.
  std::vector<std::string> names() const;
  const CameraMount& mount(const std::string& name) const;
  /// Parent frames the mounts need ("" for world omitted), unique, in mount order.
  std::vector<std::string> frames() const;

  /// Posed camera `name`; `frames` resolves the parent frame (not called for world mounts).
  /// width/height > 0 resize the intrinsics (same field of view); 0 keeps the mount's resolution.
  Camera camera(const std::string& name, const FrameLookup& frames, int width = 0, int height = 0) const;
  std::vector<Camera> cameras(const std::vector<std::string>& names, const FrameLookup& frames, int width = 0,
                              int height = 0) const;

 private:
  std::vector<CameraMount> mounts_;
  std::size_t find(const std::string& name) const;  // mounts_.size() when absent
};

/// Names of the six standard cameras, in this order: front, overhead, wrist_left, wrist_right,
/// over_shoulder_left, over_shoulder_right.
const std::vector<std::string>& standard_camera_names();

/// The six RLBench2-like cameras for the dual-Panda workspace (table top z = 0, arm bases at
/// (0, ±0.37, 0) facing +x, objects at x ∈ [0.25, 0.75]): front (x = 1.45 looking back at the
/// robots), overhead (1.55 m above x = 0.5), over_shoulder_left/right (behind and above each arm),
/// and wrist_left/right mounted on `left_hand_frame` / `right_hand_frame` (by convention
/// "<body name>/<link name>"; Panda hand frame: z along the fingers), 5 cm off the hand axis along
/// hand +x and 3 cm up the hand, looking past the fingertips.
CameraRig standard_camera_rig(int width = 128, int height = 128, const std::string& left_hand_frame = "panda_left/panda_hand",
                              const std::string& right_hand_frame = "panda_right/panda_hand");

}  // namespace ea::render
