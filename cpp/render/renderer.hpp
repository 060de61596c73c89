#pragma once
/// Headless OpenGL renderer (EGL): RGB, metric depth and segmentation images of visual instances.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "render/camera.hpp"
#include "render/geometry.hpp"

namespace ea::render {

/// Row-major H×W images of uint8 / int32; RGB is H×(3W) interleaved (r, g, b per pixel).
using RowMatrixXu8 = Eigen::Matrix<uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixXi = Eigen::Matrix<int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// How the EGL display is obtained.
enum class EglPlatform {
  Auto,         ///< a hardware EGL device (EGL_EXT_platform_device) if one works, else Mesa surfaceless
  Device,       ///< EGL_EXT_platform_device only (a software device counts when no hardware one exists)
  Surfaceless,  ///< EGL_MESA_platform_surfaceless only (llvmpipe on a machine without a GPU)
  None          ///< cameras disabled: constructing a Renderer throws std::runtime_error
};

/// Parses "auto" | "device" | "surfaceless" | "none"; throws std::invalid_argument naming `argument`.
EglPlatform parse_egl_platform(const std::string& name, const std::string& argument = "platform");
std::string to_string(EglPlatform platform);

struct RendererOptions {
  EglPlatform platform = EglPlatform::Auto;
  int device_index = -1;  ///< EGL device index for Device/Auto (-1 = first usable hardware device)
  Eigen::Vector3f background_rgb = Eigen::Vector3f::Zero();  ///< colour of empty pixels in [0, 1]
  /// Defaults overridden by the environment: EA_EGL_PLATFORM (auto|device|surfaceless|none),
  /// EA_EGL_DEVICE (integer index).
  static RendererOptions from_environment();
};

/// Cap on an image side (pixels) in every render call: a 4096x4096 camera already needs 256 MB of
/// framebuffer (RGBA8 + float depth + int segmentation + depth buffer). Larger requests throw
/// std::invalid_argument naming cameras[i].intrinsics and the cap.
inline constexpr int kMaxImageSize = 4096;

/// What the renderer runs on.
struct RendererInfo {
  std::string platform;     ///< "device" or "surfaceless"
  int device_index = -1;    ///< EGL device index, -1 for surfaceless
  std::string egl_vendor;   ///< EGL_VENDOR
  std::string gl_vendor;    ///< GL_VENDOR
  std::string gl_renderer;  ///< GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string gl_version;   ///< GL_VERSION
  int max_framebuffer_size = 0;  ///< largest image side (pixels)
};

/// Destination of one camera's images (caller-owned, row 0 = top); a null pointer skips that output.
struct ImageTargets {
  uint8_t* rgb = nullptr;          ///< H×W×3 RGB, 0..255
  float* depth = nullptr;          ///< H×W, z-depth along the optical axis (m); background = 0
  int32_t* segmentation = nullptr;  ///< H×W, VisualInstance::segmentation_id; background = -1
};

/// Images of one camera, row 0 = top.
struct CameraImages {
  RowMatrixXu8 rgb;           ///< H×3W interleaved RGB (empty if not requested)
  RowMatrixXf depth;          ///< H×W metres, background 0 (empty if not requested)
  RowMatrixXi segmentation;   ///< H×W ids, background -1 (empty if not requested)
};

/// Which outputs to produce.
struct RenderChannels {
  bool rgb = true;
  bool depth = true;
  bool segmentation = true;
};

/// One OpenGL context (EGL, no window) drawing VisualInstances with Lambert + ambient shading
/// (a headlight plus a light from world +z). Depth is the camera-frame z of the visible surface,
/// computed per fragment (exact, not the nonlinear depth buffer); pixels with nothing between
/// near and far have depth 0 and segmentation -1. Colour alpha is ignored (opaque).
/// Primitive and mesh geometry is tessellated and uploaded once and cached (spheres, cylinders and
/// capsules at three levels of detail, picked per camera so that silhouettes stay within 0.5 px);
/// instances outside a camera's frustum are skipped; all cameras of one call are drawn into one
/// framebuffer (stacked vertically, multiple render targets) and read back per camera.
/// Thread-safe (calls are serialised); the context is made current on the calling thread.
class Renderer {
 public:
  /// Creates the EGL display and an OpenGL (>= 4.3 core) context. Throws std::runtime_error when no
  /// context can be created (or the build has no EGL, or the platform is None).
  explicit Renderer(const RendererOptions& options = RendererOptions::from_environment());
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  const RendererInfo& info() const;

  /// Renders `instances` from every camera into `targets` (one per camera, buffers sized by that
  /// camera's intrinsics). Throws std::invalid_argument naming instances[i] / cameras[i] on bad input
  /// (images larger than kMaxImageSize per side included), std::runtime_error when OpenGL fails (e.g.
  /// out of memory); after a failure the renderer is reset and later calls work.
  void render_into(const std::vector<VisualInstance>& instances, const std::vector<Camera>& cameras,
                   const std::vector<ImageTargets>& targets);
  /// Allocating convenience over render_into.
  std::vector<CameraImages> render(const std::vector<VisualInstance>& instances, const std::vector<Camera>& cameras,
                                   const RenderChannels& channels = RenderChannels());

  /// Number of cached GPU meshes (primitives, capsules, user meshes); for tests and diagnostics.
  int cached_mesh_count() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Throws std::invalid_argument naming `argument`.<field> unless the instance can be drawn (rigid
/// finite pose, finite colour, positive sizes for its type, a mesh for Mesh).
void validate_instance(const VisualInstance& instance, const std::string& argument = "instance");

/// Whether this build of the library contains the EGL renderer (EA_WITH_EGL).
bool built_with_egl();

/// Message of the std::runtime_error thrown when the library was built without EGL.
inline constexpr const char* kNoEglMessage =
    "energyaction was built without EGL (EA_WITH_EGL=OFF): cameras are unavailable";

}  // namespace ea::render
