// energyaction._core.render: EGL cameras, camera rigs, point clouds, PNG I/O.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <map>

#include "render/camera.hpp"
#include "render/camera_rig.hpp"
#include "render/geometry.hpp"
#include "render/image_io.hpp"
#include "render/pointcloud.hpp"
#include "render/renderer.hpp"
#include "sim/scene.hpp"

namespace py = pybind11;
using namespace ea::render;
using ea::RowMatrixXd;
using ea::RowMatrixXf;
using ea::require;

namespace {

Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& m, const std::string& argument) {
  require_rigid(m, argument);
  Eigen::Isometry3d pose;
  pose.matrix() = m;
  return pose;
}

std::string shape_string(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

/// A C-contiguous numpy image (uint8 or uint16; (H, W) or (H, W, C)) viewed as a cv::Mat (no copy).
cv::Mat image_view(const py::array& image, const std::string& argument) {
  require(image.ndim() == 2 || image.ndim() == 3, argument, "expected shape (H, W) or (H, W, C), got " + shape_string(image));
  const bool u8 = image.dtype().is(py::dtype::of<uint8_t>()), u16 = image.dtype().is(py::dtype::of<uint16_t>());
  require(u8 || u16, argument, "expected dtype uint8 or uint16, got " + std::string(py::str(image.dtype())));
  require(image.flags() & py::array::c_style, argument, "expected a C-contiguous array");
  const int channels = image.ndim() == 3 ? int(image.shape(2)) : 1;
  require(channels == 1 || channels == 3 || channels == 4, argument,
          "expected 1, 3 (RGB) or 4 (RGBA) channels, got " + std::to_string(channels));
  require(image.shape(0) > 0 && image.shape(1) > 0, argument, "expected a non-empty image");
  return cv::Mat(int(image.shape(0)), int(image.shape(1)), CV_MAKETYPE(u8 ? CV_8U : CV_16U, channels),
                 const_cast<void*>(image.data()));
}

py::array mat_to_array(const cv::Mat& m) {
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  std::vector<py::ssize_t> shape = {c.rows, c.cols};
  if (c.channels() > 1) shape.push_back(c.channels());
  if (c.depth() == CV_8U) {
    py::array_t<uint8_t> out(shape);
    std::memcpy(out.mutable_data(), c.data, c.total() * c.elemSize());
    return std::move(out);
  }
  require(c.depth() == CV_16U, "data", "expected an 8- or 16-bit image");
  py::array_t<uint16_t> out(shape);
  std::memcpy(out.mutable_data(), c.data, c.total() * c.elemSize());
  return std::move(out);
}

FrameLookup frame_lookup(const std::map<std::string, Eigen::Matrix4d>& frames) {
  return [frames](const std::string& name) {
    auto it = frames.find(name);
    if (it == frames.end()) throw std::invalid_argument("frames: no pose for frame '" + name + "'");
    return to_isometry(it->second, "frames['" + name + "']");
  };
}

/// Renders into freshly allocated numpy arrays: a list of (rgb | None, depth | None, segmentation | None).
py::list render_to_arrays(Renderer& r, const std::vector<VisualInstance>& instances, const std::vector<Camera>& cameras,
                          bool rgb, bool depth, bool segmentation) {
  for (std::size_t i = 0; i < cameras.size(); ++i) cameras[i].validate("cameras[" + std::to_string(i) + "]");
  std::vector<ImageTargets> targets(cameras.size());
  py::list out;
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    const py::ssize_t h = cameras[i].intrinsics.height, w = cameras[i].intrinsics.width;
    py::object a_rgb = py::none(), a_depth = py::none(), a_seg = py::none();
    if (rgb) {
      py::array_t<uint8_t> a({h, w, py::ssize_t(3)});
      targets[i].rgb = a.mutable_data();
      a_rgb = std::move(a);
    }
    if (depth) {
      py::array_t<float> a({h, w});
      targets[i].depth = a.mutable_data();
      a_depth = std::move(a);
    }
    if (segmentation) {
      py::array_t<int32_t> a({h, w});
      targets[i].segmentation = a.mutable_data();
      a_seg = std::move(a);
    }
    out.append(py::make_tuple(a_rgb, a_depth, a_seg));
  }
  {
    py::gil_scoped_release release;
    r.render_into(instances, cameras, targets);
  }
  return out;
}

/// Frames of a sim::Scene by name: "<body name>/<link name>" (a link frame) or "<body name>" (base).
FrameLookup scene_frames(const ea::sim::Scene& scene) {
  return [&scene](const std::string& frame) {
    const std::size_t slash = frame.find('/');
    const std::string body_name = frame.substr(0, slash);
    const int body = scene.find_body(body_name);
    if (body < 0)
      throw std::invalid_argument("frames: no body named '" + body_name + "' in the scene (camera frame '" + frame + "')");
    const int link = slash == std::string::npos ? -1 : scene.link_index(body, frame.substr(slash + 1));
    return scene.link_pose(body, link);
  };
}

py::tuple cloud_to_tuple(const PointCloud& c) {
  py::object colors = py::none(), ids = py::none();
  if (c.has_colors) {
    py::array_t<uint8_t> a({py::ssize_t(c.colors.rows()), py::ssize_t(3)});
    std::memcpy(a.mutable_data(), c.colors.data(), c.colors.size());
    colors = std::move(a);
  }
  if (c.has_segmentation) ids = py::cast(c.segmentation);
  return py::make_tuple(py::cast(c.points), colors, ids);
}

}  // namespace

void bind_render(py::module_& m) {
  m.doc() = "EGL offscreen cameras: RGB (uint8), depth (float32 m), segmentation (int32); pinhole cameras "
            "(OpenCV frame); camera rigs; point clouds; PNG encoding (OpenCV).";
  m.def("built_with_egl", &built_with_egl, "Whether this build contains the EGL renderer.");
  m.attr("NO_EGL_MESSAGE") = kNoEglMessage;

  py::enum_<ShapeType>(m, "ShapeType")
      .value("Box", ShapeType::Box)
      .value("Sphere", ShapeType::Sphere)
      .value("Cylinder", ShapeType::Cylinder)
      .value("Capsule", ShapeType::Capsule)
      .value("Mesh", ShapeType::Mesh);

  py::class_<TriangleMesh, std::shared_ptr<TriangleMesh>>(m, "TriangleMesh")
      .def(py::init([](const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>& vertices,
                       const Eigen::Ref<const Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>& triangles) {
             ea::require_shape(vertices, -1, 3, "vertices");
             ea::require_finite(vertices, "vertices");
             ea::require_shape(triangles, -1, 3, "triangles");
             require(triangles.rows() > 0, "triangles", "expected at least one triangle");
             require(triangles.minCoeff() >= 0 && triangles.maxCoeff() < vertices.rows(), "triangles",
                     "expected indices in [0, " + std::to_string(vertices.rows()) + ")");
             auto mesh = std::make_shared<TriangleMesh>();
             for (Eigen::Index i = 0; i < vertices.rows(); ++i) mesh->vertices.emplace_back(vertices.row(i).transpose());
             for (Eigen::Index i = 0; i < triangles.rows(); ++i) mesh->triangles.emplace_back(triangles.row(i).transpose());
             return mesh;
           }),
           py::arg("vertices"), py::arg("triangles"))
      .def_property_readonly("vertices",
                             [](const TriangleMesh& t) {
                               Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> v(t.vertices.size(), 3);
                               for (std::size_t i = 0; i < t.vertices.size(); ++i) v.row(i) = t.vertices[i].transpose();
                               return v;
                             })
      .def_property_readonly("triangles", [](const TriangleMesh& t) {
        Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> f(t.triangles.size(), 3);
        for (std::size_t i = 0; i < t.triangles.size(); ++i) f.row(i) = t.triangles[i].transpose();
        return f;
      });

  py::class_<VisualInstance>(m, "VisualInstance")
      .def(py::init([](ShapeType type, const Eigen::Vector3d& size, const Eigen::Matrix4d& world_from_shape,
                       const Eigen::Vector4f& rgba, int segmentation_id, std::shared_ptr<TriangleMesh> mesh) {
             VisualInstance v;
             v.type = type;
             v.size = size;
             v.world_from_shape = to_isometry(world_from_shape, "world_from_shape");
             v.rgba = rgba;
             v.segmentation_id = segmentation_id;
             v.mesh = std::move(mesh);
             validate_instance(v, "instance");
             return v;
           }),
           py::arg("type"), py::arg("size"), py::arg("world_from_shape") = Eigen::Matrix4d::Identity().eval(),
           py::arg("rgba") = Eigen::Vector4f(0.7f, 0.7f, 0.7f, 1.0f), py::arg("segmentation_id") = 0,
           py::arg("mesh") = nullptr)
      .def_readwrite("type", &VisualInstance::type)
      .def_readwrite("size", &VisualInstance::size)
      .def_readwrite("rgba", &VisualInstance::rgba)
      .def_readwrite("segmentation_id", &VisualInstance::segmentation_id)
      .def_property(
          "mesh", [](const VisualInstance& v) { return std::const_pointer_cast<TriangleMesh>(v.mesh); },
          [](VisualInstance& v, std::shared_ptr<TriangleMesh> mesh) { v.mesh = std::move(mesh); })
      .def_property(
          "world_from_shape", [](const VisualInstance& v) { return Eigen::Matrix4d(v.world_from_shape.matrix()); },
          [](VisualInstance& v, const Eigen::Matrix4d& p) { v.world_from_shape = to_isometry(p, "world_from_shape"); });

  py::class_<Intrinsics>(m, "Intrinsics")
      .def(py::init([](double fx, double fy, double cx, double cy, int width, int height, double near, double far) {
             Intrinsics k;
             k.fx = fx, k.fy = fy, k.cx = cx, k.cy = cy, k.width = width, k.height = height, k.near = near, k.far = far;
             k.validate("intrinsics");
             return k;
           }),
           py::arg("fx"), py::arg("fy"), py::arg("cx"), py::arg("cy"), py::arg("width"), py::arg("height"),
           py::arg("near") = 0.01, py::arg("far") = 10.0)
      .def_static("from_fov", &Intrinsics::from_fov, py::arg("width"), py::arg("height"), py::arg("fov_y_deg"),
                  py::arg("near") = 0.01, py::arg("far") = 10.0)
      .def_readwrite("fx", &Intrinsics::fx)
      .def_readwrite("fy", &Intrinsics::fy)
      .def_readwrite("cx", &Intrinsics::cx)
      .def_readwrite("cy", &Intrinsics::cy)
      .def_readwrite("width", &Intrinsics::width)
      .def_readwrite("height", &Intrinsics::height)
      .def_readwrite("near", &Intrinsics::near)
      .def_readwrite("far", &Intrinsics::far)
      .def("validate", &Intrinsics::validate, py::arg("argument") = "intrinsics")
      .def("resized", &Intrinsics::resized, py::arg("new_width"), py::arg("new_height"))
      .def_property_readonly("matrix", &Intrinsics::matrix)
      .def("projection", &Intrinsics::projection)
      .def_property_readonly("fov_y_deg", &Intrinsics::fov_y_deg)
      .def("__repr__", [](const Intrinsics& k) {
        return "Intrinsics(fx=" + std::to_string(k.fx) + ", fy=" + std::to_string(k.fy) + ", cx=" + std::to_string(k.cx) +
               ", cy=" + std::to_string(k.cy) + ", width=" + std::to_string(k.width) + ", height=" +
               std::to_string(k.height) + ", near=" + std::to_string(k.near) + ", far=" + std::to_string(k.far) + ")";
      });

  py::class_<Camera>(m, "Camera")
      .def(py::init([](const Intrinsics& intrinsics, const Eigen::Matrix4d& world_from_camera) {
             Camera c;
             c.intrinsics = intrinsics;
             c.world_from_camera = to_isometry(world_from_camera, "world_from_camera");
             c.validate("camera");
             return c;
           }),
           py::arg("intrinsics"), py::arg("world_from_camera"))
      .def_readwrite("intrinsics", &Camera::intrinsics)
      .def_property(
          "world_from_camera", [](const Camera& c) { return Eigen::Matrix4d(c.world_from_camera.matrix()); },
          [](Camera& c, const Eigen::Matrix4d& p) { c.world_from_camera = to_isometry(p, "world_from_camera"); })
      .def("project", &Camera::project, py::arg("points"))
      .def("to_camera", &Camera::to_camera, py::arg("points"));

  m.def(
      "look_at",
      [](const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
        return Eigen::Matrix4d(look_at(eye, target, up).matrix());
      },
      py::arg("eye"), py::arg("target"), py::arg("up"));

  py::class_<Renderer>(m, "Renderer")
      .def(py::init([](const std::string& platform, int device_index, const Eigen::Vector3f& background_rgb) {
             RendererOptions o = RendererOptions::from_environment();
             if (!platform.empty()) o.platform = parse_egl_platform(platform, "platform");
             if (device_index >= 0) o.device_index = device_index;
             require(device_index >= -1, "device_index", "expected an index >= -1");
             o.background_rgb = background_rgb;
             return std::make_unique<Renderer>(o);
           }),
           py::arg("platform") = "", py::arg("device_index") = -1,
           py::arg("background_rgb") = Eigen::Vector3f::Zero().eval())
      .def_property_readonly("info",
                             [](const Renderer& r) {
                               const RendererInfo& i = r.info();
                               py::dict d;
                               d["platform"] = i.platform;
                               d["device_index"] = i.device_index;
                               d["egl_vendor"] = i.egl_vendor;
                               d["gl_vendor"] = i.gl_vendor;
                               d["gl_renderer"] = i.gl_renderer;
                               d["gl_version"] = i.gl_version;
                               d["max_framebuffer_size"] = i.max_framebuffer_size;
                               return d;
                             })
      .def_property_readonly("cached_mesh_count", &Renderer::cached_mesh_count)
      .def("render", &render_to_arrays, py::arg("instances"), py::arg("cameras"), py::arg("rgb") = true,
           py::arg("depth") = true, py::arg("segmentation") = true,
           "List of (rgb (H, W, 3) uint8 | None, depth (H, W) float32 m | None, segmentation (H, W) int32 | None).")
      .def(
          "render_scene",
          [](Renderer& r, const ea::sim::Scene& scene, const std::vector<Camera>& cameras, bool rgb, bool depth,
             bool segmentation) { return render_to_arrays(r, scene.visual_instances(), cameras, rgb, depth, segmentation); },
          py::arg("scene"), py::arg("cameras"), py::arg("rgb") = true, py::arg("depth") = true,
          py::arg("segmentation") = true, "render() of a sim.Scene's visual_instances() at its current state.");

  py::class_<CameraMount>(m, "CameraMount")
      .def_readonly("name", &CameraMount::name)
      .def_readonly("intrinsics", &CameraMount::intrinsics)
      .def_readonly("parent_frame", &CameraMount::parent_frame)
      .def_property_readonly("parent_from_camera",
                             [](const CameraMount& c) { return Eigen::Matrix4d(c.parent_from_camera.matrix()); });

  auto make_mount = [](const std::string& name, const Intrinsics& intrinsics, const std::string& parent_frame,
                       const Eigen::Matrix4d& parent_from_camera) {
    return CameraMount{name, intrinsics, parent_frame, to_isometry(parent_from_camera, "parent_from_camera")};
  };
  py::class_<CameraRig>(m, "CameraRig")
      .def(py::init<>())
      .def(
          "add",
          [make_mount](CameraRig& rig, const std::string& name, const Intrinsics& intrinsics, const std::string& parent_frame,
                       const Eigen::Matrix4d& parent_from_camera) {
            rig.add(make_mount(name, intrinsics, parent_frame, parent_from_camera));
          },
          py::arg("name"), py::arg("intrinsics"), py::arg("parent_frame") = "",
          py::arg("parent_from_camera") = Eigen::Matrix4d::Identity().eval())
      .def(
          "set",
          [make_mount](CameraRig& rig, const std::string& name, const Intrinsics& intrinsics, const std::string& parent_frame,
                       const Eigen::Matrix4d& parent_from_camera) {
            rig.set(make_mount(name, intrinsics, parent_frame, parent_from_camera));
          },
          py::arg("name"), py::arg("intrinsics"), py::arg("parent_frame") = "",
          py::arg("parent_from_camera") = Eigen::Matrix4d::Identity().eval())
      .def("remove", &CameraRig::remove, py::arg("name"))
      .def("contains", &CameraRig::contains, py::arg("name"))
      .def("__contains__", &CameraRig::contains, py::arg("name"))
      .def("__len__", [](const CameraRig& rig) { return rig.names().size(); })
      .def("names", &CameraRig::names)
      .def("frames", &CameraRig::frames)
      .def("mount", &CameraRig::mount, py::arg("name"))
      .def(
          "camera",
          [](const CameraRig& rig, const std::string& name, const std::map<std::string, Eigen::Matrix4d>& frames, int width,
             int height) { return rig.camera(name, frame_lookup(frames), width, height); },
          py::arg("name"), py::arg("frames") = std::map<std::string, Eigen::Matrix4d>(), py::arg("width") = 0,
          py::arg("height") = 0)
      .def(
          "cameras",
          [](const CameraRig& rig, const std::vector<std::string>& names,
             const std::map<std::string, Eigen::Matrix4d>& frames, int width,
             int height) { return rig.cameras(names, frame_lookup(frames), width, height); },
          py::arg("names"), py::arg("frames") = std::map<std::string, Eigen::Matrix4d>(), py::arg("width") = 0,
          py::arg("height") = 0);

  m.def(
      "scene_cameras",
      [](const ea::sim::Scene& scene, const CameraRig& rig, const std::vector<std::string>& names, int width, int height) {
        return rig.cameras(names, scene_frames(scene), width, height);
      },
      py::arg("scene"), py::arg("rig"), py::arg("names"), py::arg("width") = 0, py::arg("height") = 0,
      "Posed cameras of `rig` with frames '<body>/<link>' (or '<body>' = base) resolved in a sim.Scene.");
  m.def("standard_camera_names", &standard_camera_names);
  m.def("standard_camera_rig", &standard_camera_rig, py::arg("width") = 128, py::arg("height") = 128,
        py::arg("left_hand_frame") = "panda_left/panda_hand", py::arg("right_hand_frame") = "panda_right/panda_hand");

  m.def(
      "point_cloud_from_depth",
      [](const Camera& camera, const Eigen::Ref<const RowMatrixXf>& depth, std::optional<py::array_t<uint8_t, py::array::c_style>> rgb,
         std::optional<Eigen::Ref<const RowMatrixXi>> segmentation) {
        RowMatrixXu8 rgb_rows;
        if (rgb) {
          const auto& a = *rgb;
          require(a.ndim() == 3 && a.shape(2) == 3, "rgb", "expected shape (H, W, 3), got " + shape_string(a));
          rgb_rows = Eigen::Map<const RowMatrixXu8>(a.data(), a.shape(0), 3 * a.shape(1));
        }
        PointCloud c;
        {
          py::gil_scoped_release release;
          c = segmentation ? point_cloud_from_depth(camera, depth, rgb_rows, *segmentation)
                           : point_cloud_from_depth(camera, depth, rgb_rows);
        }
        return cloud_to_tuple(c);
      },
      py::arg("camera"), py::arg("depth"), py::arg("rgb") = py::none(), py::arg("segmentation") = py::none(),
      "(points (N, 3) float64 world m, colors (N, 3) uint8 | None, segmentation (N,) int32 | None).");

  m.def(
      "fuse_point_clouds",
      [](const std::vector<std::tuple<RowMatrixXd, std::optional<py::array_t<uint8_t, py::array::c_style | py::array::forcecast>>,
                                      std::optional<Eigen::VectorXi>>>& clouds,
         const Eigen::Vector3d& crop_min, const Eigen::Vector3d& crop_max, double voxel_size, int num_points, uint64_t seed) {
        std::vector<PointCloud> in(clouds.size());
        for (std::size_t i = 0; i < clouds.size(); ++i) {
          in[i].points = std::get<0>(clouds[i]);
          if (const auto& colors = std::get<1>(clouds[i])) {
            require(colors->ndim() == 2 && colors->shape(1) == 3, "clouds[" + std::to_string(i) + "].colors",
                    "expected shape (N, 3), got " + shape_string(*colors));
            in[i].has_colors = true;
            in[i].colors = Eigen::Map<const Eigen::Matrix<uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>>(colors->data(),
                                                                                                          colors->shape(0), 3);
          }
          if (const auto& ids = std::get<2>(clouds[i])) {
            in[i].has_segmentation = true;
            in[i].segmentation = *ids;
          }
        }
        FuseOptions o;
        o.crop_min = crop_min;
        o.crop_max = crop_max;
        o.voxel_size = voxel_size;
        o.num_points = num_points;
        o.seed = seed;
        PointCloud c;
        {
          py::gil_scoped_release release;
          c = fuse_point_clouds(in, o);
        }
        return cloud_to_tuple(c);
      },
      py::arg("clouds"), py::arg("crop_min"), py::arg("crop_max"), py::arg("voxel_size") = 0.0,
      py::arg("num_points") = 0, py::arg("seed") = 0);

  m.def(
      "encode_png",
      [](const py::array& image, int compression) {
        const cv::Mat view = image_view(image, "image");
        std::vector<uint8_t> bytes;
        {
          py::gil_scoped_release release;
          bytes = encode_png(view, compression);
        }
        return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
      },
      py::arg("image"), py::arg("compression") = 3);
  m.def(
      "decode_png",
      [](const py::bytes& data) {
        const std::string s = data;
        return mat_to_array(decode_png(std::vector<uint8_t>(s.begin(), s.end())));
      },
      py::arg("data"));
  m.def(
      "write_png",
      [](const std::string& path, const py::array& image, int compression) {
        const cv::Mat view = image_view(image, "image");
        py::gil_scoped_release release;
        write_png(path, view, compression);
      },
      py::arg("path"), py::arg("image"), py::arg("compression") = 3);
  m.def(
      "read_png", [](const std::string& path) { return mat_to_array(read_png(path)); }, py::arg("path"));
  m.def(
      "depth_to_millimetres", [](const Eigen::Ref<const RowMatrixXf>& depth) { return mat_to_array(depth_to_millimetres(depth)); },
      py::arg("depth"));
}
