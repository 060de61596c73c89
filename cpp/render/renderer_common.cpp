// Renderer parts shared by the EGL and the no-EGL builds: options, validation, allocating render().
#include <cctype>
#include <cmath>
#include <cstdlib>

#include "render/renderer.hpp"
#include "render/renderer_internal.hpp"

namespace ea::render {

EglPlatform parse_egl_platform(const std::string& name, const std::string& argument) {
  std::string lower;
  for (char c : name) lower += char(std::tolower(static_cast<unsigned char>(c)));
  if (lower == "auto" || lower.empty()) return EglPlatform::Auto;
  if (lower == "device") return EglPlatform::Device;
  if (lower == "surfaceless") return EglPlatform::Surfaceless;
  if (lower == "none") return EglPlatform::None;
  throw std::invalid_argument(argument + ": expected one of 'auto', 'device', 'surfaceless', 'none', got '" + name + "'");
}

std::string to_string(EglPlatform platform) {
  switch (platform) {
    case EglPlatform::Auto: return "auto";
    case EglPlatform::Device: return "device";
    case EglPlatform::Surfaceless: return "surfaceless";
    case EglPlatform::None: return "none";
  }
  return "auto";
}

RendererOptions RendererOptions::from_environment() {
  RendererOptions options;
  if (const char* platform = std::getenv("EA_EGL_PLATFORM")) options.platform = parse_egl_platform(platform, "EA_EGL_PLATFORM");
  if (const char* device = std::getenv("EA_EGL_DEVICE")) {
    char* end = nullptr;
    const long index = std::strtol(device, &end, 10);
    require(end != device && *end == '\0' && index >= -1, "EA_EGL_DEVICE",
            std::string("expected an integer device index >= -1, got '") + device + "'");
    options.device_index = int(index);
  }
  return options;
}

bool built_with_egl() {
#ifdef EA_WITH_EGL
  return true;
#else
  return false;
#endif
}

namespace {

bool size_ok(const VisualInstance& instance) {
  const Eigen::Vector3d& s = instance.size;
  if (!s.allFinite()) return false;
  switch (instance.type) {
    case ShapeType::Box: return (s.array() > 0.0).all();
    case ShapeType::Sphere: return s.x() > 0.0;
    case ShapeType::Cylinder: return s.x() > 0.0 && s.y() > 0.0;
    case ShapeType::Capsule: return s.x() > 0.0 && s.y() >= 0.0;
    case ShapeType::Mesh: return true;
  }
  return false;
}

bool instance_ok(const VisualInstance& instance) {
  return is_rigid(instance.world_from_shape.matrix()) && instance.rgba.allFinite() && size_ok(instance) &&
         (instance.type != ShapeType::Mesh || instance.mesh != nullptr);
}

}  // namespace

void validate_instance(const VisualInstance& instance, const std::string& argument) {
  require_rigid(instance.world_from_shape.matrix(), argument + ".world_from_shape");
  require_finite(instance.rgba, argument + ".rgba");
  require_finite(instance.size, argument + ".size");
  if (!size_ok(instance)) {
    static const char* expected[] = {"expected positive box extents", "expected a positive sphere radius in size[0]",
                                     "expected a positive cylinder radius and length in size[0:2]",
                                     "expected a positive capsule radius and a non-negative length in size[0:2]", ""};
    throw std::invalid_argument(argument + ".size: " + expected[int(instance.type)]);
  }
  require(instance.type != ShapeType::Mesh || instance.mesh != nullptr, argument + ".mesh",
          "expected a triangle mesh for a Mesh instance");
}

void validate_instance_at(const VisualInstance& instance, std::size_t index) {
  if (!instance_ok(instance)) validate_instance(instance, "instances[" + std::to_string(index) + "]");
}

void validate_targets(const std::vector<Camera>& cameras, const std::vector<ImageTargets>& targets) {
  require(targets.size() == cameras.size(), "targets",
          "expected one target per camera (" + std::to_string(cameras.size()) + "), got " + std::to_string(targets.size()));
  for (std::size_t i = 0; i < cameras.size(); ++i) cameras[i].validate("cameras[" + std::to_string(i) + "]");
}

std::vector<CameraImages> Renderer::render(const std::vector<VisualInstance>& instances,
                                           const std::vector<Camera>& cameras, const RenderChannels& channels) {
  std::vector<CameraImages> images(cameras.size());
  std::vector<ImageTargets> targets(cameras.size());
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    cameras[i].validate("cameras[" + std::to_string(i) + "]");
    const int h = cameras[i].intrinsics.height, w = cameras[i].intrinsics.width;
    if (channels.rgb) {
      images[i].rgb.resize(h, 3 * w);
      targets[i].rgb = images[i].rgb.data();
    }
    if (channels.depth) {
      images[i].depth.resize(h, w);
      targets[i].depth = images[i].depth.data();
    }
    if (channels.segmentation) {
      images[i].segmentation.resize(h, w);
      targets[i].segmentation = images[i].segmentation.data();
    }
  }
  render_into(instances, cameras, targets);
  return images;
}

}  // namespace ea::render
