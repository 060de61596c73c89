// EGL + OpenGL 4.3 core renderer (see renderer.hpp). GL entry points are loaded with eglGetProcAddress
// (EGL_KHR_client_get_all_proc_addresses), so no loader library is needed.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/glcorearb.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <cmath>
#include <map>
#include <set>
#include <tuple>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "render/renderer.hpp"
#include "render/renderer_internal.hpp"
#include "render/tessellation.hpp"

namespace ea::render {
namespace {

// ------------------------------------------------------------------------------------------ GL loader
#define EA_GL_FUNCTIONS(X)                                                     \
  X(PFNGLGETSTRINGPROC, GetString)                                             \
  X(PFNGLGETINTEGERVPROC, GetIntegerv)                                         \
  X(PFNGLGETERRORPROC, GetError)                                               \
  X(PFNGLENABLEPROC, Enable)                                                   \
  X(PFNGLDISABLEPROC, Disable)                                                 \
  X(PFNGLVIEWPORTPROC, Viewport)                                               \
  X(PFNGLSCISSORPROC, Scissor)                                                 \
  X(PFNGLFRONTFACEPROC, FrontFace)                                             \
  X(PFNGLCULLFACEPROC, CullFace)                                               \
  X(PFNGLDEPTHFUNCPROC, DepthFunc)                                             \
  X(PFNGLPIXELSTOREIPROC, PixelStorei)                                         \
  X(PFNGLREADBUFFERPROC, ReadBuffer)                                           \
  X(PFNGLREADPIXELSPROC, ReadPixels)                                           \
  X(PFNGLDRAWBUFFERSPROC, DrawBuffers)                                         \
  X(PFNGLCLEARBUFFERFVPROC, ClearBufferfv)                                     \
  X(PFNGLCLEARBUFFERIVPROC, ClearBufferiv)                                     \
  X(PFNGLGENFRAMEBUFFERSPROC, GenFramebuffers)                                 \
  X(PFNGLDELETEFRAMEBUFFERSPROC, DeleteFramebuffers)                           \
  X(PFNGLBINDFRAMEBUFFERPROC, BindFramebuffer)                                 \
  X(PFNGLFRAMEBUFFERRENDERBUFFERPROC, FramebufferRenderbuffer)                 \
  X(PFNGLCHECKFRAMEBUFFERSTATUSPROC, CheckFramebufferStatus)                   \
  X(PFNGLGENRENDERBUFFERSPROC, GenRenderbuffers)                               \
  X(PFNGLDELETERENDERBUFFERSPROC, DeleteRenderbuffers)                         \
  X(PFNGLBINDRENDERBUFFERPROC, BindRenderbuffer)                               \
  X(PFNGLRENDERBUFFERSTORAGEPROC, RenderbufferStorage)                         \
  X(PFNGLCREATESHADERPROC, CreateShader)                                       \
  X(PFNGLSHADERSOURCEPROC, ShaderSource)                                       \
  X(PFNGLCOMPILESHADERPROC, CompileShader)                                     \
  X(PFNGLGETSHADERIVPROC, GetShaderiv)                                         \
  X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog)                               \
  X(PFNGLDELETESHADERPROC, DeleteShader)                                       \
  X(PFNGLCREATEPROGRAMPROC, CreateProgram)                                     \
  X(PFNGLATTACHSHADERPROC, AttachShader)                                       \
  X(PFNGLLINKPROGRAMPROC, LinkProgram)                                         \
  X(PFNGLGETPROGRAMIVPROC, GetProgramiv)                                       \
  X(PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog)                             \
  X(PFNGLDELETEPROGRAMPROC, DeleteProgram)                                     \
  X(PFNGLUSEPROGRAMPROC, UseProgram)                                           \
  X(PFNGLGETUNIFORMLOCATIONPROC, GetUniformLocation)                           \
  X(PFNGLUNIFORMMATRIX4FVPROC, UniformMatrix4fv)                               \
  X(PFNGLUNIFORM3FPROC, Uniform3f)                                             \
  X(PFNGLGENVERTEXARRAYSPROC, GenVertexArrays)                                 \
  X(PFNGLDELETEVERTEXARRAYSPROC, DeleteVertexArrays)                           \
  X(PFNGLBINDVERTEXARRAYPROC, BindVertexArray)                                 \
  X(PFNGLGENBUFFERSPROC, GenBuffers)                                           \
  X(PFNGLDELETEBUFFERSPROC, DeleteBuffers)                                     \
  X(PFNGLBINDBUFFERPROC, BindBuffer)                                           \
  X(PFNGLBUFFERDATAPROC, BufferData)                                           \
  X(PFNGLBUFFERSUBDATAPROC, BufferSubData)                                     \
  X(PFNGLENABLEVERTEXATTRIBARRAYPROC, EnableVertexAttribArray)                 \
  X(PFNGLVERTEXATTRIBFORMATPROC, VertexAttribFormat)                           \
  X(PFNGLVERTEXATTRIBIFORMATPROC, VertexAttribIFormat)                         \
  X(PFNGLVERTEXATTRIBBINDINGPROC, VertexAttribBinding)                         \
  X(PFNGLBINDVERTEXBUFFERPROC, BindVertexBuffer)                               \
  X(PFNGLVERTEXBINDINGDIVISORPROC, VertexBindingDivisor)                       \
  X(PFNGLDRAWELEMENTSINSTANCEDPROC, DrawElementsInstanced)                     \
  X(PFNGLFINISHPROC, Finish)

struct Gl {
#define EA_GL_DECLARE(type, name) type name = nullptr;
  EA_GL_FUNCTIONS(EA_GL_DECLARE)
#undef EA_GL_DECLARE

  /// Loads every entry point; returns the name of the first missing one ("" on success).
  std::string load() {
#define EA_GL_LOAD(type, name)                                             \
  name = reinterpret_cast<type>(eglGetProcAddress("gl" #name));            \
  if (!name) return "gl" #name;
    EA_GL_FUNCTIONS(EA_GL_LOAD)
#undef EA_GL_LOAD
    return "";
  }
};

std::string hex(EGLint code) {
  std::ostringstream os;
  os << "0x" << std::hex << code;
  return os.str();
}

bool has_extension(const char* list, const std::string& name) {
  if (!list) return false;
  const std::string s = std::string(" ") + list + " ";
  return s.find(" " + name + " ") != std::string::npos;
}

// ------------------------------------------------------------------------------------------ EGL displays
/// eglInitialize/eglTerminate are not reference counted: displays are shared by all renderers of the
/// process, initialised on first use and kept for the process lifetime (see release()).
class DisplayRegistry {
 public:
  static DisplayRegistry& instance() {
    static DisplayRegistry* registry = new DisplayRegistry();  // never destroyed: outlives every renderer
    return *registry;
  }
  /// Initialises `display` on first use; returns false (with the EGL error) when that fails.
  bool acquire(EGLDisplay display, EGLint* error) {
    std::lock_guard<std::mutex> lock(mutex_);
    int& count = counts_[display];
    if (initialised_.count(display) == 0) {
      EGLint major = 0, minor = 0;
      if (!eglInitialize(display, &major, &minor)) {
        *error = eglGetError();
        counts_.erase(display);
        return false;
      }
      initialised_.insert(display);
    }
    ++count;
    return true;
  }
  void release(EGLDisplay display) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = counts_.find(display);
    if (it == counts_.end()) return;
    // Kept initialised at count 0: Mesa leaks ~9 KB per eglInitialize/eglTerminate cycle, so
    // create/destroy loops of renderers would grow without bound. The next renderer reuses it.
    if (it->second > 0) --it->second;
  }

 private:
  std::mutex mutex_;
  std::map<EGLDisplay, int> counts_;
  std::set<EGLDisplay> initialised_;  ///< displays eglInitialize'd once for the process lifetime
};

// ------------------------------------------------------------------------------------------ shaders
const char* kVertexShader = R"(#version 430 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 a_model0;
layout(location = 3) in vec4 a_model1;
layout(location = 4) in vec4 a_model2;
layout(location = 5) in vec4 a_model3;
layout(location = 6) in vec3 a_normal_matrix0;
layout(location = 7) in vec3 a_normal_matrix1;
layout(location = 8) in vec3 a_normal_matrix2;
layout(location = 9) in vec4 a_rgba;
layout(location = 10) in int a_segmentation;
uniform mat4 u_camera_from_world;
uniform mat4 u_clip_from_camera;
out vec3 v_position;
out vec3 v_normal;
flat out vec3 v_rgb;
flat out int v_segmentation;
void main() {
  mat4 camera_from_shape = u_camera_from_world * mat4(a_model0, a_model1, a_model2, a_model3);
  vec4 p = camera_from_shape * vec4(a_position, 1.0);
  v_position = p.xyz;
  v_normal = mat3(u_camera_from_world) * (mat3(a_normal_matrix0, a_normal_matrix1, a_normal_matrix2) * a_normal);
  v_rgb = a_rgba.rgb;
  v_segmentation = a_segmentation;
  gl_Position = u_clip_from_camera * p;
}
)";

const char* kFragmentShader = R"(#version 430 core
in vec3 v_position;
in vec3 v_normal;
flat in vec3 v_rgb;
flat in int v_segmentation;
uniform vec3 u_sky_direction;  // towards the sky light, camera frame
layout(location = 0) out vec4 o_color;
layout(location = 1) out float o_depth;
layout(location = 2) out int o_segmentation;
void main() {
  vec3 n = normalize(v_normal);
  if (!gl_FrontFacing) n = -n;
  float headlight = max(dot(n, normalize(-v_position)), 0.0);
  float sky = max(dot(n, u_sky_direction), 0.0);
  o_color = vec4(clamp(v_rgb * (0.3 + 0.5 * headlight + 0.2 * sky), 0.0, 1.0), 1.0);
  o_depth = v_position.z;
  o_segmentation = v_segmentation;
}
)";

/// GPU copy of one mesh.
struct GpuMesh {
  GLuint vbo = 0, ibo = 0;
  GLsizei index_count = 0;
  float bound_radius = 0.0f;    ///< max distance of a vertex from the shape-frame origin
  bool cull_back_faces = true;  ///< closed primitives; user meshes are drawn two-sided
  int order = 0;                ///< stable draw order (creation order)
  uint64_t last_used = 0;       ///< render call that last drew it
  std::shared_ptr<const TriangleMesh> owner;  ///< keeps a user mesh (and its address) alive
};

/// Per-instance vertex data (binding 1): model matrix and world normal matrix (column-major), colour, id.
struct InstanceRecord {
  float model[16];
  float normal[12];  // three columns, each padded to 4 floats
  float rgba[4];
  int32_t segmentation;
  int32_t padding[3];
};
static_assert(sizeof(InstanceRecord) == 144, "instance layout");

/// Level of detail of curved primitives: circumference segments by projected radius r (pixels). An
/// N-gon deviates from its circle by r (1 - cos(pi / N)); levels keep that below 0.5 px up to a
/// radius of 230 px (12 segments up to 14 px, 24 up to 57 px, then 48).
constexpr int kLevels = 3;
constexpr int kSlices[kLevels] = {12, 24, 48};
constexpr double kLevelMaxPixels[kLevels - 1] = {14.0, 57.0};

/// Per-call geometry of one instance.
struct InstanceBound {
  Eigen::Vector3d centre;  ///< world centre of the bounding sphere
  double radius;           ///< bounding sphere radius (m); < 0 for a mesh not yet cached
  double curve_radius;     ///< radius driving the level of detail (0: none)
};

constexpr uint64_t kEvictAfterCalls = 256;  // user meshes / capsules unused this long are freed

}  // namespace

// ------------------------------------------------------------------------------------------ Impl
struct Renderer::Impl {
  RendererOptions options;
  RendererInfo info;
  Gl gl;
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  std::mutex mutex;

  GLuint program = 0, vao = 0, instance_buffer = 0, framebuffer = 0;
  GLint u_camera_from_world = -1, u_clip_from_camera = -1, u_sky_direction = -1;
  std::array<GLuint, 4> renderbuffers{};  // colour, depth (R32F), segmentation (R32I), depth buffer
  int fb_width = 0, fb_height = 0;
  std::size_t instance_capacity = 0;

  GpuMesh unit_box;
  std::array<GpuMesh, kLevels> unit_spheres, unit_cylinders;  // unit sized, scaled per instance
  std::map<std::tuple<double, double, int>, GpuMesh> capsules;  // (radius, length, level)
  std::unordered_map<const TriangleMesh*, GpuMesh> meshes;
  int next_order = 1 + 2 * kLevels;
  uint64_t call = 0;

  // Per-call scratch, kept to avoid reallocations.
  std::vector<InstanceRecord> instance_records;  // one per instance
  std::vector<InstanceBound> bounds;             // one per instance
  std::vector<std::pair<GpuMesh*, std::size_t>> draw_order;
  std::vector<InstanceRecord> records;  // per camera: its visible instances, grouped by mesh
  struct Batch {
    GpuMesh* mesh;
    std::size_t first, count;
  };
  std::vector<Batch> batches;
  std::vector<std::size_t> camera_batches;  // batches of camera i: [camera_batches[i], camera_batches[i + 1])

  // -------------------------------------------------------------------------------- context
  /// Tries one display; on failure appends the reason to `log` and returns false.
  bool try_display(EGLDisplay candidate, const std::string& platform, int device_index, std::ostringstream& log) {
    const std::string label = platform + (device_index >= 0 ? " " + std::to_string(device_index) : "");
    if (candidate == EGL_NO_DISPLAY) {
      log << "\n  " << label << ": no display (" << hex(eglGetError()) << ")";
      return false;
    }
    EGLint error = 0;
    if (!DisplayRegistry::instance().acquire(candidate, &error)) {
      log << "\n  " << label << ": eglInitialize failed (" << hex(error) << ")";
      return false;
    }
    auto fail = [&](const std::string& what) {
      log << "\n  " << label << ": " << what;
      if (context != EGL_NO_CONTEXT) {
        eglMakeCurrent(candidate, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        eglDestroyContext(candidate, context);
        context = EGL_NO_CONTEXT;
      }
      DisplayRegistry::instance().release(candidate);
      return false;
    };
    if (!has_extension(eglQueryString(candidate, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context"))
      return fail("EGL_KHR_surfaceless_context missing");
    if (!eglBindAPI(EGL_OPENGL_API)) return fail("eglBindAPI(EGL_OPENGL_API) failed (" + hex(eglGetError()) + ")");
    const EGLint config_attributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, 0, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint config_count = 0;
    if (!eglChooseConfig(candidate, config_attributes, &config, 1, &config_count) || config_count < 1) {
      if (!has_extension(eglQueryString(candidate, EGL_EXTENSIONS), "EGL_KHR_no_config_context"))
        return fail("no OpenGL-renderable EGL config");
      config = EGL_NO_CONFIG_KHR;
    }
    const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 3,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                         EGL_NONE};
    context = eglCreateContext(candidate, config, EGL_NO_CONTEXT, context_attributes);
    if (context == EGL_NO_CONTEXT) return fail("no OpenGL 4.3 core context (" + hex(eglGetError()) + ")");
    if (!eglMakeCurrent(candidate, EGL_NO_SURFACE, EGL_NO_SURFACE, context))
      return fail("eglMakeCurrent failed (" + hex(eglGetError()) + ")");
    const std::string missing = gl.load();
    if (!missing.empty()) return fail("OpenGL entry point " + missing + " not found");
    display = candidate;
    info.platform = platform;
    info.device_index = device_index;
    const char* egl_vendor = eglQueryString(candidate, EGL_VENDOR);
    info.egl_vendor = egl_vendor ? egl_vendor : "";
    auto gl_string = [&](GLenum name) {
      const GLubyte* s = gl.GetString(name);
      return s ? std::string(reinterpret_cast<const char*>(s)) : std::string();
    };
    info.gl_vendor = gl_string(GL_VENDOR);
    info.gl_renderer = gl_string(GL_RENDERER);
    info.gl_version = gl_string(GL_VERSION);
    return true;
  }

  void create_context() {
    std::ostringstream log;
    const char* client_extensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (!has_extension(client_extensions, "EGL_KHR_client_get_all_proc_addresses"))
      log << "\n  EGL_KHR_client_get_all_proc_addresses missing (GL entry points cannot be loaded)";
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    const bool want_device = options.platform == EglPlatform::Auto || options.platform == EglPlatform::Device;
    const bool want_surfaceless =
        options.platform == EglPlatform::Auto || options.platform == EglPlatform::Surfaceless;

    // EGL devices: hardware ones first (Auto), a software device only when asked for by index or
    // when the platform is Device and nothing else exists.
    std::vector<EGLDeviceEXT> devices;
    std::vector<bool> software;
    if (want_device && get_platform_display && has_extension(client_extensions, "EGL_EXT_platform_device")) {
      auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
      auto query_device_string =
          reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(eglGetProcAddress("eglQueryDeviceStringEXT"));
      EGLint count = 0;
      if (query_devices && query_devices(0, nullptr, &count) && count > 0) {
        devices.resize(count);
        query_devices(count, devices.data(), &count);
        devices.resize(count);
        for (EGLDeviceEXT device : devices)
          software.push_back(query_device_string &&
                             has_extension(query_device_string(device, EGL_EXTENSIONS), "EGL_MESA_device_software"));
      } else {
        log << "\n  device: no EGL devices";
      }
    } else if (want_device) {
      log << "\n  device: EGL_EXT_platform_device unavailable";
    }
    auto try_device = [&](int index) {
      return try_display(get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[index], nullptr), "device", index, log);
    };
    if (want_device) {
      if (options.device_index >= 0) {
        if (options.device_index < int(devices.size())) {
          if (try_device(options.device_index)) return;
        } else {
          log << "\n  device " << options.device_index << ": only " << devices.size() << " EGL device(s)";
        }
      } else {
        for (int i = 0; i < int(devices.size()); ++i)
          if (!software[i] && try_device(i)) return;
      }
    }
    if (want_surfaceless) {
      if (get_platform_display && has_extension(client_extensions, "EGL_MESA_platform_surfaceless")) {
        if (try_display(get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr),
                        "surfaceless", -1, log))
          return;
      } else {
        log << "\n  surfaceless: EGL_MESA_platform_surfaceless unavailable";
      }
    }
    if (options.platform == EglPlatform::Device && options.device_index < 0)
      for (int i = 0; i < int(devices.size()); ++i)
        if (software[i] && try_device(i)) return;
    throw std::runtime_error("energyaction cameras: no EGL OpenGL 4.3 context could be created (platform '" +
                             to_string(options.platform) + "'):" + log.str());
  }

  void make_current() {
    eglBindAPI(EGL_OPENGL_API);  // per-thread state: the calling thread may not be the creating one
    if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context))
      throw std::runtime_error("energyaction cameras: eglMakeCurrent failed (" + hex(eglGetError()) + ")");
  }
  void release_current() { eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }

  void check_gl(const char* where) {
    const GLenum error = gl.GetError();
    if (error != GL_NO_ERROR) {
      std::ostringstream os;
      os << "energyaction cameras: OpenGL error 0x" << std::hex << error << " in " << where;
      throw std::runtime_error(os.str());
    }
  }

  // -------------------------------------------------------------------------------- GL resources
  GLuint compile(GLenum stage, const char* source) {
    const GLuint shader = gl.CreateShader(stage);
    gl.ShaderSource(shader, 1, &source, nullptr);
    gl.CompileShader(shader);
    GLint ok = 0;
    gl.GetShaderiv(shader, GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char text[4096] = {0};
      gl.GetShaderInfoLog(shader, sizeof(text) - 1, nullptr, text);
      gl.DeleteShader(shader);
      throw std::runtime_error(std::string("energyaction cameras: shader compilation failed: ") + text);
    }
    return shader;
  }

  void create_resources() {
    const GLuint vs = compile(GL_VERTEX_SHADER, kVertexShader), fs = compile(GL_FRAGMENT_SHADER, kFragmentShader);
    program = gl.CreateProgram();
    gl.AttachShader(program, vs);
    gl.AttachShader(program, fs);
    gl.LinkProgram(program);
    gl.DeleteShader(vs);
    gl.DeleteShader(fs);
    GLint ok = 0;
    gl.GetProgramiv(program, GL_LINK_STATUS, &ok);
    if (!ok) {
      char text[4096] = {0};
      gl.GetProgramInfoLog(program, sizeof(text) - 1, nullptr, text);
      throw std::runtime_error(std::string("energyaction cameras: shader link failed: ") + text);
    }
    u_camera_from_world = gl.GetUniformLocation(program, "u_camera_from_world");
    u_clip_from_camera = gl.GetUniformLocation(program, "u_clip_from_camera");
    u_sky_direction = gl.GetUniformLocation(program, "u_sky_direction");

    gl.GenVertexArrays(1, &vao);
    gl.BindVertexArray(vao);
    gl.GenBuffers(1, &instance_buffer);
    // Binding 0: per vertex (position, normal); binding 1: per instance (InstanceRecord).
    gl.VertexAttribFormat(0, 3, GL_FLOAT, GL_FALSE, 0);
    gl.VertexAttribFormat(1, 3, GL_FLOAT, GL_FALSE, 12);
    for (GLuint a = 0; a < 2; ++a) {
      gl.VertexAttribBinding(a, 0);
      gl.EnableVertexAttribArray(a);
    }
    for (GLuint c = 0; c < 4; ++c) gl.VertexAttribFormat(2 + c, 4, GL_FLOAT, GL_FALSE, 16 * c);
    for (GLuint c = 0; c < 3; ++c)
      gl.VertexAttribFormat(6 + c, 3, GL_FLOAT, GL_FALSE, GLuint(offsetof(InstanceRecord, normal) + 16 * c));
    gl.VertexAttribFormat(9, 4, GL_FLOAT, GL_FALSE, offsetof(InstanceRecord, rgba));
    gl.VertexAttribIFormat(10, 1, GL_INT, offsetof(InstanceRecord, segmentation));
    for (GLuint a = 2; a < 11; ++a) {
      gl.VertexAttribBinding(a, 1);
      gl.EnableVertexAttribArray(a);
    }
    gl.VertexBindingDivisor(1, 1);

    gl.GenFramebuffers(1, &framebuffer);
    gl.GenRenderbuffers(GLsizei(renderbuffers.size()), renderbuffers.data());
    gl.GetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &info.max_framebuffer_size);
    GLint max_viewport[2] = {0, 0};
    gl.GetIntegerv(GL_MAX_VIEWPORT_DIMS, max_viewport);
    info.max_framebuffer_size = std::min({info.max_framebuffer_size, max_viewport[0], max_viewport[1]});

    unit_box = upload(tessellate_unit_box(), true, 0);
    for (int level = 0; level < kLevels; ++level) {
      unit_spheres[level] = upload(tessellate_unit_sphere(kSlices[level], kSlices[level] / 2), true, 1 + level);
      unit_cylinders[level] = upload(tessellate_unit_cylinder(kSlices[level]), true, 1 + kLevels + level);
    }
    gl.Enable(GL_DEPTH_TEST);
    gl.DepthFunc(GL_LESS);
    // The projection maps image row v to framebuffer row v (y up), a mirror: front faces are clockwise.
    gl.FrontFace(GL_CW);
    gl.CullFace(GL_BACK);
    gl.PixelStorei(GL_PACK_ALIGNMENT, 1);
    check_gl("resource creation");
  }

  GpuMesh upload(const ShadedMesh& mesh, bool cull, int order) {
    GpuMesh g;
    gl.GenBuffers(1, &g.vbo);
    gl.GenBuffers(1, &g.ibo);
    gl.BindBuffer(GL_ARRAY_BUFFER, g.vbo);
    gl.BufferData(GL_ARRAY_BUFFER, GLsizeiptr(mesh.vertices.size() * sizeof(float)), mesh.vertices.data(), GL_STATIC_DRAW);
    gl.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, g.ibo);
    gl.BufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(mesh.indices.size() * sizeof(uint32_t)), mesh.indices.data(),
                  GL_STATIC_DRAW);
    g.index_count = GLsizei(mesh.indices.size());
    for (std::size_t i = 0; i < mesh.vertex_count(); ++i)
      g.bound_radius = std::max(g.bound_radius, Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[6 * i]).norm());
    g.cull_back_faces = cull;
    g.order = order;
    return g;
  }

  void free_mesh(GpuMesh& g) {
    gl.DeleteBuffers(1, &g.vbo);
    gl.DeleteBuffers(1, &g.ibo);
    g.vbo = g.ibo = 0;
  }

  void destroy_resources() {
    free_mesh(unit_box);
    for (GpuMesh& g : unit_spheres) free_mesh(g);
    for (GpuMesh& g : unit_cylinders) free_mesh(g);
    for (auto& entry : capsules) free_mesh(entry.second);
    for (auto& entry : meshes) free_mesh(entry.second);
    capsules.clear();
    meshes.clear();
    gl.DeleteBuffers(1, &instance_buffer);
    gl.DeleteVertexArrays(1, &vao);
    gl.DeleteRenderbuffers(GLsizei(renderbuffers.size()), renderbuffers.data());
    gl.DeleteFramebuffers(1, &framebuffer);
    gl.DeleteProgram(program);
  }

  /// Discards pending OpenGL error flags (they are sticky: one failure would fail every later check).
  void clear_gl_errors() {
    for (int i = 0; i < 16 && gl.GetError() != GL_NO_ERROR; ++i) {
    }
  }

  void allocate_framebuffer(int width, int height) {
    const GLenum formats[4] = {GL_RGBA8, GL_R32F, GL_R32I, GL_DEPTH_COMPONENT32F};
    gl.BindFramebuffer(GL_FRAMEBUFFER, framebuffer);
    for (int i = 0; i < 4; ++i) {
      gl.BindRenderbuffer(GL_RENDERBUFFER, renderbuffers[i]);
      gl.RenderbufferStorage(GL_RENDERBUFFER, formats[i], width, height);
      gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, i < 3 ? GLenum(GL_COLOR_ATTACHMENT0 + i) : GLenum(GL_DEPTH_ATTACHMENT),
                                 GL_RENDERBUFFER, renderbuffers[i]);
    }
  }

  /// Grows the framebuffer to at least width x height. On failure (incomplete, out of memory) the
  /// framebuffer is released (size 0 x 0, reallocated by the next call) and std::runtime_error thrown,
  /// so one failed render never poisons later ones.
  void ensure_framebuffer(int width, int height) {
    if (width <= fb_width && height <= fb_height) return;
    const int new_width = std::max(width, fb_width), new_height = std::max(height, fb_height);
    clear_gl_errors();
    allocate_framebuffer(new_width, new_height);
    const GLenum status = gl.CheckFramebufferStatus(GL_FRAMEBUFFER);
    const GLenum error = gl.GetError();
    if (status != GL_FRAMEBUFFER_COMPLETE || error != GL_NO_ERROR) {
      reset_framebuffer();
      std::ostringstream os;
      os << "energyaction cameras: framebuffer " << new_width << "x" << new_height << " could not be allocated ("
         << (status != GL_FRAMEBUFFER_COMPLETE ? "incomplete, status 0x" : "OpenGL error 0x") << std::hex
         << (status != GL_FRAMEBUFFER_COMPLETE ? status : error) << "); the renderer stays usable for smaller images";
      throw std::runtime_error(os.str());
    }
    fb_width = new_width;
    fb_height = new_height;
    const GLenum draw_buffers[3] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
    gl.DrawBuffers(3, draw_buffers);
    check_gl("framebuffer allocation");
  }

  /// Frees the framebuffer storage and clears GL error flags (after any failed render).
  void reset_framebuffer() {
    clear_gl_errors();
    allocate_framebuffer(0, 0);
    fb_width = fb_height = 0;
    clear_gl_errors();
  }

  // -------------------------------------------------------------------------------- per call
  GpuMesh* user_mesh(const VisualInstance& instance, std::size_t index) {
    auto it = meshes.find(instance.mesh.get());
    if (it == meshes.end()) {
      GpuMesh g = upload(tessellate_triangle_mesh(*instance.mesh, "instances[" + std::to_string(index) + "].mesh"), false,
                         next_order++);
      g.owner = instance.mesh;
      it = meshes.emplace(instance.mesh.get(), std::move(g)).first;
    }
    return &it->second;
  }

  GpuMesh* mesh_for(const VisualInstance& instance, std::size_t index, int level) {
    switch (instance.type) {
      case ShapeType::Box: return &unit_box;
      case ShapeType::Sphere: return &unit_spheres[level];
      case ShapeType::Cylinder: return &unit_cylinders[level];
      case ShapeType::Capsule: {
        const auto key = std::make_tuple(instance.size.x(), instance.size.y(), level);
        auto it = capsules.find(key);
        if (it == capsules.end())
          it = capsules
                   .emplace(key, upload(tessellate_capsule(instance.size.x(), instance.size.y(), kSlices[level],
                                                           std::max(2, kSlices[level] / 4)),
                                        true, next_order++))
                   .first;
        return &it->second;
      }
      case ShapeType::Mesh: return user_mesh(instance, index);
    }
    return &unit_box;
  }

  static Eigen::Vector3d shape_scale(const VisualInstance& instance) {
    const Eigen::Vector3d& s = instance.size;
    switch (instance.type) {
      case ShapeType::Box: return s;
      case ShapeType::Sphere: return Eigen::Vector3d::Constant(s.x());
      case ShapeType::Cylinder: return Eigen::Vector3d(s.x(), s.x(), s.y());
      case ShapeType::Capsule:
      case ShapeType::Mesh: break;
    }
    return Eigen::Vector3d::Ones();
  }

  /// Instance records and bounding spheres (uploads user meshes on first sight).
  void prepare_instances(const std::vector<VisualInstance>& instances) {
    instance_records.resize(instances.size());
    bounds.resize(instances.size());
    for (std::size_t i = 0; i < instances.size(); ++i) {
      const VisualInstance& instance = instances[i];
      const Eigen::Vector3d scale = shape_scale(instance);
      const Eigen::Matrix3d rotation = instance.world_from_shape.linear();
      Eigen::Matrix4d model = instance.world_from_shape.matrix();
      model.topLeftCorner<3, 3>() = rotation * scale.asDiagonal();
      const Eigen::Matrix3d normal = rotation * scale.cwiseInverse().asDiagonal();
      InstanceRecord& r = instance_records[i];
      const Eigen::Matrix4f model_f = model.cast<float>();
      std::memcpy(r.model, model_f.data(), sizeof(r.model));
      for (int c = 0; c < 3; ++c) {
        for (int k = 0; k < 3; ++k) r.normal[4 * c + k] = float(normal(k, c));
        r.normal[4 * c + 3] = 0.0f;
      }
      for (int c = 0; c < 4; ++c) r.rgba[c] = instance.rgba[c];
      r.segmentation = instance.segmentation_id;
      r.padding[0] = r.padding[1] = r.padding[2] = 0;
      InstanceBound& b = bounds[i];
      b.centre = instance.world_from_shape.translation();
      const Eigen::Vector3d& s = instance.size;
      switch (instance.type) {
        case ShapeType::Box: b.radius = 0.5 * s.norm(), b.curve_radius = 0.0; break;
        case ShapeType::Sphere: b.radius = b.curve_radius = s.x(); break;
        case ShapeType::Cylinder: b.radius = std::hypot(s.x(), 0.5 * s.y()), b.curve_radius = s.x(); break;
        case ShapeType::Capsule: b.radius = s.x() + 0.5 * s.y(), b.curve_radius = s.x(); break;
        case ShapeType::Mesh: {
          GpuMesh* mesh = user_mesh(instance, i);
          mesh->last_used = call;
          b.radius = mesh->bound_radius, b.curve_radius = 0.0;
          break;
        }
      }
    }
  }

  /// Appends, for one camera, the records of the instances whose bounding sphere meets the view
  /// frustum, grouped by mesh (level of detail chosen by projected radius), and their batches.
  void collect_camera(const std::vector<VisualInstance>& instances, const Camera& camera) {
    const Intrinsics& k = camera.intrinsics;
    const Eigen::Isometry3d camera_from_world = camera.world_from_camera.inverse();
    // Side planes through the optical centre and the image borders (pixel edges at -0.5, W - 0.5).
    const double left = (-0.5 - k.cx) / k.fx, right = (k.width - 0.5 - k.cx) / k.fx;
    const double top = (-0.5 - k.cy) / k.fy, bottom = (k.height - 0.5 - k.cy) / k.fy;
    const double n_left = std::sqrt(1.0 + left * left), n_right = std::sqrt(1.0 + right * right);
    const double n_top = std::sqrt(1.0 + top * top), n_bottom = std::sqrt(1.0 + bottom * bottom);
    draw_order.clear();
    for (std::size_t i = 0; i < instances.size(); ++i) {
      const InstanceBound& b = bounds[i];
      const Eigen::Vector3d c = camera_from_world * b.centre;
      const double r = b.radius;
      if (c.z() + r < k.near || c.z() - r > k.far) continue;
      if ((c.x() - left * c.z()) / n_left < -r || (right * c.z() - c.x()) / n_right < -r) continue;
      if ((c.y() - top * c.z()) / n_top < -r || (bottom * c.z() - c.y()) / n_bottom < -r) continue;
      int level = kLevels - 1;
      if (b.curve_radius > 0.0 && c.z() - r > k.near) {
        const double pixels = std::max(k.fx, k.fy) * b.curve_radius / (c.z() - r);
        level = 0;
        while (level < kLevels - 1 && pixels > kLevelMaxPixels[level]) ++level;
      }
      GpuMesh* mesh = mesh_for(instances[i], i, level);
      mesh->last_used = call;
      draw_order.emplace_back(mesh, i);
    }
    std::sort(draw_order.begin(), draw_order.end(), [](const auto& a, const auto& b) {
      return a.first->order != b.first->order ? a.first->order < b.first->order : a.second < b.second;
    });
    const std::size_t first_batch = batches.size();
    for (const auto& [mesh, index] : draw_order) {
      if (batches.size() == first_batch || batches.back().mesh != mesh) batches.push_back({mesh, records.size(), 0});
      records.push_back(instance_records[index]);
      ++batches.back().count;
    }
  }

  void upload_records() {
    gl.BindBuffer(GL_ARRAY_BUFFER, instance_buffer);
    if (records.size() > instance_capacity) {
      instance_capacity = std::max<std::size_t>(256, 2 * records.size());
      gl.BufferData(GL_ARRAY_BUFFER, GLsizeiptr(instance_capacity * sizeof(InstanceRecord)), nullptr, GL_DYNAMIC_DRAW);
    }
    if (!records.empty())
      gl.BufferSubData(GL_ARRAY_BUFFER, 0, GLsizeiptr(records.size() * sizeof(InstanceRecord)), records.data());
  }

  void draw_camera(const Camera& camera, std::size_t camera_index, int y_offset) {
    const Intrinsics& k = camera.intrinsics;
    gl.Viewport(0, y_offset, k.width, k.height);
    const Eigen::Isometry3d camera_from_world = camera.world_from_camera.inverse();
    const Eigen::Matrix4f view = camera_from_world.matrix().cast<float>();
    const Eigen::Matrix4f clip = k.projection().cast<float>();
    const Eigen::Vector3d sky = camera_from_world.linear() * Eigen::Vector3d(0.3, 0.2, 1.0).normalized();
    gl.UniformMatrix4fv(u_camera_from_world, 1, GL_FALSE, view.data());
    gl.UniformMatrix4fv(u_clip_from_camera, 1, GL_FALSE, clip.data());
    gl.Uniform3f(u_sky_direction, float(sky.x()), float(sky.y()), float(sky.z()));
    bool culling = false;
    gl.Disable(GL_CULL_FACE);
    for (std::size_t j = camera_batches[camera_index]; j < camera_batches[camera_index + 1]; ++j) {
      const Batch& b = batches[j];
      if (b.mesh->cull_back_faces != culling) {
        culling = b.mesh->cull_back_faces;
        culling ? gl.Enable(GL_CULL_FACE) : gl.Disable(GL_CULL_FACE);
      }
      gl.BindVertexBuffer(0, b.mesh->vbo, 0, 6 * sizeof(float));
      gl.BindVertexBuffer(1, instance_buffer, GLintptr(b.first * sizeof(InstanceRecord)), sizeof(InstanceRecord));
      gl.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, b.mesh->ibo);
      gl.DrawElementsInstanced(GL_TRIANGLES, b.mesh->index_count, GL_UNSIGNED_INT, nullptr, GLsizei(b.count));
    }
  }

  void read_back(const Camera& camera, int y_offset, const ImageTargets& target) {
    const int w = camera.intrinsics.width, h = camera.intrinsics.height;
    if (target.rgb) {
      gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
      gl.ReadPixels(0, y_offset, w, h, GL_RGB, GL_UNSIGNED_BYTE, target.rgb);
    }
    if (target.depth) {
      gl.ReadBuffer(GL_COLOR_ATTACHMENT1);
      gl.ReadPixels(0, y_offset, w, h, GL_RED, GL_FLOAT, target.depth);
    }
    if (target.segmentation) {
      gl.ReadBuffer(GL_COLOR_ATTACHMENT2);
      gl.ReadPixels(0, y_offset, w, h, GL_RED_INTEGER, GL_INT, target.segmentation);
    }
  }

  void evict_unused() {
    if (call % 64 != 0) return;
    auto stale = [&](const GpuMesh& g) { return call - g.last_used > kEvictAfterCalls; };
    for (auto it = capsules.begin(); it != capsules.end();)
      if (stale(it->second)) {
        free_mesh(it->second);
        it = capsules.erase(it);
      } else {
        ++it;
      }
    for (auto it = meshes.begin(); it != meshes.end();)
      if (stale(it->second)) {
        free_mesh(it->second);
        it = meshes.erase(it);
      } else {
        ++it;
      }
  }

  void render_into(const std::vector<VisualInstance>& instances, const std::vector<Camera>& cameras,
                   const std::vector<ImageTargets>& targets) {
    validate_targets(cameras, targets);
    for (std::size_t i = 0; i < instances.size(); ++i) validate_instance_at(instances[i], i);
    const int max_size = info.max_framebuffer_size;
    for (std::size_t i = 0; i < cameras.size(); ++i) {
      const Intrinsics& k = cameras[i].intrinsics;
      require(k.width <= kMaxImageSize && k.height <= kMaxImageSize, "cameras[" + std::to_string(i) + "].intrinsics",
              "image " + std::to_string(k.width) + "x" + std::to_string(k.height) + " exceeds the cap of " +
                  std::to_string(kMaxImageSize) + " pixels per side (kMaxImageSize)");
      require(k.width <= max_size && k.height <= max_size, "cameras[" + std::to_string(i) + "].intrinsics",
              "image " + std::to_string(k.width) + "x" + std::to_string(k.height) + " exceeds the largest framebuffer (" +
                  std::to_string(max_size) + ")");
    }
    if (cameras.empty()) return;

    std::lock_guard<std::mutex> lock(mutex);
    make_current();
    struct Released {
      Impl* impl;
      ~Released() { impl->release_current(); }
    } released{this};
    ++call;
    clear_gl_errors();  // never let an earlier failure's sticky error flag fail this call
    try {
      render_locked(instances, cameras, targets, max_size);
    } catch (...) {
      reset_framebuffer();  // the next call starts from a clean framebuffer and no pending errors
      throw;
    }
  }

  void render_locked(const std::vector<VisualInstance>& instances, const std::vector<Camera>& cameras,
                     const std::vector<ImageTargets>& targets, int max_size) {
    gl.UseProgram(program);
    gl.BindVertexArray(vao);
    prepare_instances(instances);
    records.clear();
    batches.clear();
    camera_batches.assign(1, 0);
    for (const Camera& camera : cameras) {
      collect_camera(instances, camera);
      camera_batches.push_back(batches.size());
    }
    upload_records();

    // Cameras stacked vertically in one framebuffer, in chunks no taller than the largest framebuffer.
    std::size_t begin = 0;
    while (begin < cameras.size()) {
      std::size_t end = begin;
      int height = 0, width = 0;
      while (end < cameras.size() && height + cameras[end].intrinsics.height <= max_size) {
        height += cameras[end].intrinsics.height;
        width = std::max(width, cameras[end].intrinsics.width);
        ++end;
      }
      ensure_framebuffer(width, height);
      gl.BindFramebuffer(GL_FRAMEBUFFER, framebuffer);
      gl.Enable(GL_SCISSOR_TEST);
      gl.Scissor(0, 0, width, height);
      const Eigen::Vector3f& bg = options.background_rgb;
      const GLfloat background[4] = {bg.x(), bg.y(), bg.z(), 1.0f};
      const GLfloat zero_depth[4] = {0.0f, 0.0f, 0.0f, 0.0f};
      const GLint no_segment[4] = {-1, 0, 0, 0};
      const GLfloat far_plane = 1.0f;
      gl.ClearBufferfv(GL_COLOR, 0, background);
      gl.ClearBufferfv(GL_COLOR, 1, zero_depth);
      gl.ClearBufferiv(GL_COLOR, 2, no_segment);
      gl.ClearBufferfv(GL_DEPTH, 0, &far_plane);
      gl.Disable(GL_SCISSOR_TEST);
      int y = 0;
      for (std::size_t i = begin; i < end; ++i) {
        draw_camera(cameras[i], i, y);
        y += cameras[i].intrinsics.height;
      }
      y = 0;
      for (std::size_t i = begin; i < end; ++i) {
        read_back(cameras[i], y, targets[i]);
        y += cameras[i].intrinsics.height;
      }
      begin = end;
    }
    check_gl("render");
    evict_unused();
  }
};

Renderer::Renderer(const RendererOptions& options) : impl_(std::make_unique<Impl>()) {
  if (options.platform == EglPlatform::None)
    throw std::runtime_error(
        "energyaction cameras are disabled (EGL platform 'none', e.g. EA_EGL_PLATFORM=none): cameras are unavailable");
  require(options.background_rgb.allFinite(), "options.background_rgb", "expected finite values");
  impl_->options = options;
  impl_->create_context();
  try {
    impl_->create_resources();
  } catch (...) {
    impl_->release_current();
    eglDestroyContext(impl_->display, impl_->context);
    DisplayRegistry::instance().release(impl_->display);
    throw;
  }
  impl_->release_current();
}

Renderer::~Renderer() {
  if (!impl_ || impl_->context == EGL_NO_CONTEXT) return;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl_->context)) {
    impl_->destroy_resources();
    impl_->release_current();
  }
  eglDestroyContext(impl_->display, impl_->context);
  DisplayRegistry::instance().release(impl_->display);
}

const RendererInfo& Renderer::info() const { return impl_->info; }

void Renderer::render_into(const std::vector<VisualInstance>& instances, const std::vector<Camera>& cameras,
                           const std::vector<ImageTargets>& targets) {
  impl_->render_into(instances, cameras, targets);
}

int Renderer::cached_mesh_count() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return int(1 + 2 * kLevels + impl_->capsules.size() + impl_->meshes.size());
}

}  // namespace ea::render
