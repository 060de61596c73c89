#pragma once
/// The dual-arm layout's one number (docs/design.md §2): arm bases at (0, +kDualArmBaseY, 0) ("left")
/// and (0, -kDualArmBaseY, 0) ("right"), both facing +x, table top at z = 0. Used by kinematics
/// (dual_arm_base_pose), the action codec's default bases and, through _core, by Python
/// (energyaction.action.LEFT_BASE / RIGHT_BASE / ARM_BASES).

namespace ea {

/// Lateral offset of each arm base from the world origin (m).
constexpr double kDualArmBaseY = 0.37;

}  // namespace ea
