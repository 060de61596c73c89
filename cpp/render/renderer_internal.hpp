#pragma once
/// Internal helpers shared by renderer_egl.cpp and renderer_noegl.cpp.
#include <vector>

#include "render/renderer.hpp"

namespace ea::render {

/// validate_instance(instance, "instances[index]") that builds no strings unless the instance is bad.
void validate_instance_at(const VisualInstance& instance, std::size_t index);
/// Throws std::invalid_argument on bad cameras or a target count that differs from the camera count.
void validate_targets(const std::vector<Camera>& cameras, const std::vector<ImageTargets>& targets);

}  // namespace ea::render
