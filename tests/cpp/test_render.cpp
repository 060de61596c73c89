// Cameras, tessellation, point clouds, PNG I/O and (when an EGL context can be created) the renderer.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>

#include "render/camera.hpp"
#include "render/camera_rig.hpp"
#include "render/image_io.hpp"
#include "render/pointcloud.hpp"
#include "render/renderer.hpp"
#include "render/tessellation.hpp"

using namespace ea::render;
using ea::RowMatrixXd;
using ea::RowMatrixXf;

namespace {

Camera camera_looking_down(int width, int height, double height_above_table, double fov = 60.0) {
  Camera c;
  c.intrinsics = Intrinsics::from_fov(width, height, fov, 0.05, 5.0);
  c.world_from_camera = look_at({0.0, 0.0, height_above_table}, {0.0, 0.0, 0.0}, {1.0, 0.0, 0.0});
  return c;
}

VisualInstance box(const Eigen::Vector3d& size, const Eigen::Vector3d& centre, int id,
                   const Eigen::Vector4f& rgba = Eigen::Vector4f(0.8f, 0.2f, 0.1f, 1.0f)) {
  VisualInstance v;
  v.type = ShapeType::Box;
  v.size = size;
  v.world_from_shape.translation() = centre;
  v.rgba = rgba;
  v.segmentation_id = id;
  return v;
}

/// One renderer for the whole test binary; null when no EGL context can be created here.
Renderer* shared_renderer(std::string* reason = nullptr) {
  static std::string why;
  static std::unique_ptr<Renderer> renderer = [] {
    try {
      return std::make_unique<Renderer>(RendererOptions::from_environment());
    } catch (const std::exception& e) {
      why = e.what();
      return std::unique_ptr<Renderer>();
    }
  }();
  if (reason) *reason = why;
  return renderer.get();
}

#define REQUIRE_RENDERER(r)                                          \
  std::string skip_reason;                                           \
  Renderer* r = shared_renderer(&skip_reason);                       \
  if (!r) GTEST_SKIP() << "no EGL context: " << skip_reason;

}  // namespace

// ------------------------------------------------------------------------------------ cameras
TEST(Intrinsics, FromFovIsCentredWithSquarePixels) {
  const Intrinsics k = Intrinsics::from_fov(160, 120, 60.0);
  EXPECT_DOUBLE_EQ(k.fx, k.fy);
  EXPECT_NEAR(k.fy, 60.0 / std::tan(M_PI / 6.0), 1e-9);
  EXPECT_DOUBLE_EQ(k.cx, 79.5);
  EXPECT_DOUBLE_EQ(k.cy, 59.5);
  EXPECT_NEAR(k.fov_y_deg(), 60.0, 1e-9);
}

TEST(Intrinsics, ValidationNamesTheField) {
  Intrinsics k = Intrinsics::from_fov(64, 64, 50.0);
  k.far = k.near;
  try {
    k.validate("cam");
    FAIL() << "near >= far accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("cam.far:", 0), 0u) << e.what();
  }
  EXPECT_THROW(Intrinsics::from_fov(0, 64, 50.0), std::invalid_argument);
  EXPECT_THROW(Intrinsics::from_fov(64, 64, 180.0), std::invalid_argument);
}

TEST(Intrinsics, ResizeKeepsTheFieldOfView) {
  const Intrinsics k = Intrinsics::from_fov(128, 96, 55.0);
  const Intrinsics r = k.resized(256, 192);
  EXPECT_NEAR(r.fov_y_deg(), 55.0, 1e-9);
  EXPECT_DOUBLE_EQ(r.cx, 127.5);
  EXPECT_DOUBLE_EQ(r.cy, 95.5);
}

TEST(Intrinsics, ProjectionMatrixAgreesWithPinholeModel) {
  Intrinsics k;
  k.fx = 110.0;
  k.fy = 95.0;
  k.cx = 70.3;  // off-centre principal point
  k.cy = 40.8;
  k.width = 150;
  k.height = 90;
  k.near = 0.1;
  k.far = 4.0;
  const Eigen::Matrix4d p = k.projection();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> xy(-0.5, 0.5), zd(0.2, 3.5);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector4d x(xy(rng), xy(rng), zd(rng), 1.0);
    const Eigen::Vector4d clip = p * x;
    const Eigen::Vector3d ndc = clip.head<3>() / clip.w();
    // Window coordinate (pixel edges at integers) → pixel centre convention u = window - 0.5.
    const double u = 0.5 * (ndc.x() + 1.0) * k.width - 0.5, v = 0.5 * (ndc.y() + 1.0) * k.height - 0.5;
    EXPECT_NEAR(u, k.fx * x.x() / x.z() + k.cx, 1e-9);
    EXPECT_NEAR(v, k.fy * x.y() / x.z() + k.cy, 1e-9);
  }
  const Eigen::Vector4d at_near = p * Eigen::Vector4d(0, 0, k.near, 1), at_far = p * Eigen::Vector4d(0, 0, k.far, 1);
  EXPECT_NEAR(at_near.z() / at_near.w(), -1.0, 1e-12);
  EXPECT_NEAR(at_far.z() / at_far.w(), 1.0, 1e-12);
}

TEST(Camera, LookAtIsOpenCvFrame) {
  const Eigen::Isometry3d pose = look_at({1.0, 0.0, 0.5}, {0.0, 0.0, 0.5}, {0.0, 0.0, 1.0});
  EXPECT_TRUE(pose.linear().col(2).isApprox(Eigen::Vector3d(-1, 0, 0)));  // forward
  EXPECT_TRUE(pose.linear().col(1).isApprox(Eigen::Vector3d(0, 0, -1)));  // down
  EXPECT_TRUE(pose.linear().col(0).isApprox(Eigen::Vector3d(0, 1, 0)));   // right
  EXPECT_NEAR(pose.linear().determinant(), 1.0, 1e-12);
  EXPECT_THROW(look_at({0, 0, 1}, {0, 0, 0}, {0, 0, 1}), std::invalid_argument);
}

TEST(Camera, ProjectAndRejectNonRigidPose) {
  Camera c = camera_looking_down(100, 80, 1.0);
  RowMatrixXd pts(2, 3);
  pts << 0.0, 0.0, 0.0, 0.0, 0.0, 2.0;  // below (visible), above the camera (behind)
  const RowMatrixXd uv = c.project(pts);
  EXPECT_NEAR(uv(0, 0), c.intrinsics.cx, 1e-9);
  EXPECT_NEAR(uv(0, 1), c.intrinsics.cy, 1e-9);
  EXPECT_TRUE(std::isnan(uv(1, 0)));
  c.world_from_camera.matrix()(0, 0) = 2.0;
  EXPECT_THROW(c.validate("camera"), std::invalid_argument);
}

// ------------------------------------------------------------------------------------ tessellation
TEST(Tessellation, PrimitivesAreClosedWithOutwardNormalsAndCounterClockwiseFaces) {
  for (const ShadedMesh& m : {tessellate_unit_box(), tessellate_unit_sphere(), tessellate_unit_cylinder(),
                              tessellate_capsule(0.05, 0.2)}) {
    ASSERT_GT(m.triangle_count(), 0u);
    double signed_volume = 0.0;
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
      Eigen::Vector3d p[3];
      for (int j = 0; j < 3; ++j) {
        const float* v = &m.vertices[6 * m.indices[3 * t + j]];
        p[j] = Eigen::Vector3d(v[0], v[1], v[2]);
        const Eigen::Vector3d n(v[3], v[4], v[5]);
        EXPECT_NEAR(n.norm(), 1.0, 1e-5);
      }
      const Eigen::Vector3d face = (p[1] - p[0]).cross(p[2] - p[0]);
      if (face.norm() < 1e-12) continue;
      const Eigen::Vector3d centroid = (p[0] + p[1] + p[2]) / 3.0;
      EXPECT_GT(face.dot(centroid), 0.0) << "inward-facing triangle " << t;  // convex, centred at 0
      signed_volume += p[0].dot(p[1].cross(p[2])) / 6.0;
    }
    EXPECT_GT(signed_volume, 0.0);
  }
  EXPECT_NEAR([] {
    double v = 0.0;
    const ShadedMesh m = tessellate_unit_box();
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
      Eigen::Vector3d p[3];
      for (int j = 0; j < 3; ++j) {
        const float* x = &m.vertices[6 * m.indices[3 * t + j]];
        p[j] = Eigen::Vector3d(x[0], x[1], x[2]);
      }
      v += p[0].dot(p[1].cross(p[2])) / 6.0;
    }
    return v;
  }(), 1.0, 1e-6);
}

TEST(Tessellation, SphereVerticesOnUnitSphereAndMeshChecksIndices) {
  const ShadedMesh s = tessellate_unit_sphere();
  for (std::size_t i = 0; i < s.vertex_count(); ++i)
    EXPECT_NEAR(Eigen::Vector3f(s.vertices[6 * i], s.vertices[6 * i + 1], s.vertices[6 * i + 2]).norm(), 1.0f, 1e-5f);
  TriangleMesh bad;
  bad.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  bad.triangles = {{0, 1, 3}};
  EXPECT_THROW(tessellate_triangle_mesh(bad), std::invalid_argument);
  bad.triangles = {{0, 1, 2}};
  const ShadedMesh ok = tessellate_triangle_mesh(bad);
  EXPECT_EQ(ok.triangle_count(), 1u);
  EXPECT_FLOAT_EQ(ok.vertices[5], 1.0f);  // face normal +z
}

// ------------------------------------------------------------------------------------ point clouds
TEST(PointCloud, BackProjectsSyntheticPlaneDepth) {
  const Camera c = camera_looking_down(40, 30, 0.8);
  RowMatrixXf depth = RowMatrixXf::Constant(30, 40, 0.8f);
  depth(0, 0) = 0.0f;  // background
  depth(1, 0) = std::numeric_limits<float>::quiet_NaN();
  RowMatrixXi seg = RowMatrixXi::Constant(30, 40, 7);
  const PointCloud cloud = point_cloud_from_depth(c, depth, RowMatrixXu8(), seg);
  ASSERT_EQ(cloud.size(), 40 * 30 - 2);
  EXPECT_FALSE(cloud.has_colors);
  EXPECT_TRUE(cloud.has_segmentation);
  EXPECT_NEAR(cloud.points.col(2).cwiseAbs().maxCoeff(), 0.0, 1e-6);
  EXPECT_EQ(cloud.segmentation.minCoeff(), 7);
  EXPECT_THROW(point_cloud_from_depth(c, RowMatrixXf::Zero(30, 41)), std::invalid_argument);
}

TEST(PointCloud, FuseCropsVoxelisesAndResamplesDeterministically) {
  PointCloud a, b;
  a.points.resize(4, 3);
  a.points << 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.5, 0.5, 0.5, 5.0, 0.0, 0.0;
  a.segmentation.resize(4);
  a.segmentation << 1, 2, 3, 4;
  a.has_segmentation = true;
  b.points.resize(1, 3);
  b.points << 0.002, 0.001, 0.0;
  b.segmentation.resize(1);
  b.segmentation << 5;
  b.has_segmentation = true;
  FuseOptions o;
  o.crop_min = Eigen::Vector3d(-1, -1, -1);
  o.crop_max = Eigen::Vector3d(1, 1, 1);
  const PointCloud cropped = fuse_point_clouds({a, b}, o);
  EXPECT_EQ(cropped.size(), 4);  // x = 5 cropped away
  o.voxel_size = 0.01;
  const PointCloud voxels = fuse_point_clouds({a, b}, o);
  ASSERT_EQ(voxels.size(), 2);
  EXPECT_EQ(voxels.segmentation[0], 2);  // nearest to centroid (0.001, 0.00033, 0)
  EXPECT_EQ(voxels.segmentation[1], 3);
  o.num_points = 10;
  o.seed = 4;
  const PointCloud up = fuse_point_clouds({a, b}, o), again = fuse_point_clouds({a, b}, o);
  ASSERT_EQ(up.size(), 10);
  EXPECT_TRUE(up.points.isApprox(again.points));
  EXPECT_FALSE(up.has_colors);  // no input had colours
  EXPECT_EQ(up.colors.rows(), 0);
  o.voxel_size = 0.0;
  o.num_points = 3;
  const PointCloud down = fuse_point_clouds({a, b}, o);
  ASSERT_EQ(down.size(), 3);
  EXPECT_NE(down.segmentation[0], down.segmentation[1]);
  EXPECT_NE(down.segmentation[1], down.segmentation[2]);
  o.crop_max = Eigen::Vector3d(-0.5, -0.5, -0.5);
  const PointCloud none = fuse_point_clouds({a, b}, o);
  ASSERT_EQ(none.size(), 3);
  EXPECT_EQ(none.segmentation.maxCoeff(), -1);
}

// ------------------------------------------------------------------------------------ PNG
TEST(ImageIo, PngRoundTripRgbAndDepth) {
  cv::Mat rgb(17, 23, CV_8UC3);
  cv::randu(rgb, 0, 256);
  const cv::Mat decoded = decode_png(encode_png(rgb));
  ASSERT_EQ(decoded.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(decoded, rgb, cv::NORM_INF), 0.0);
  const auto bytes = encode_png(rgb);
  EXPECT_EQ(bytes[1], 'P');

  const std::string path = (std::filesystem::temp_directory_path() / "ea_test_render_rgb.png").string();
  write_png(path, rgb);
  EXPECT_EQ(cv::norm(read_png(path), rgb, cv::NORM_INF), 0.0);
  std::filesystem::remove(path);

  RowMatrixXf depth(2, 3);
  depth << 0.0f, 0.5004f, 1.2346f, std::numeric_limits<float>::infinity(), 70.0f, -1.0f;
  const cv::Mat mm = depth_to_millimetres(depth);
  EXPECT_EQ(mm.at<uint16_t>(0, 1), 500);
  EXPECT_EQ(mm.at<uint16_t>(0, 2), 1235);
  EXPECT_EQ(mm.at<uint16_t>(1, 0), 0);
  EXPECT_EQ(mm.at<uint16_t>(1, 1), 65535);
  EXPECT_EQ(mm.at<uint16_t>(1, 2), 0);
  const RowMatrixXf back = millimetres_to_depth(decode_png(encode_png(mm)));
  EXPECT_NEAR(back(0, 2), 1.235f, 1e-6f);
  EXPECT_THROW(decode_png({1, 2, 3}), std::invalid_argument);
  EXPECT_THROW(read_png("/nonexistent/x.png"), std::runtime_error);
}

// ------------------------------------------------------------------------------------ rig
TEST(CameraRig, StandardRigAndFrames) {
  const CameraRig rig = standard_camera_rig(64, 48, "L", "R");
  EXPECT_EQ(rig.names(), standard_camera_names());
  EXPECT_EQ(rig.frames(), (std::vector<std::string>{"L", "R"}));
  Eigen::Isometry3d hand = Eigen::Isometry3d::Identity();
  hand.translation() << 0.4, 0.3, 0.5;
  const FrameLookup frames = [&](const std::string& name) {
    if (name != "L" && name != "R") throw std::invalid_argument("frames: unknown " + name);
    return hand;
  };
  const Camera wrist = rig.camera("wrist_left", frames);
  EXPECT_TRUE(wrist.world_from_camera.isApprox(hand * rig.mount("wrist_left").parent_from_camera));
  const Camera big = rig.camera("front", frames, 256, 256);
  EXPECT_EQ(big.intrinsics.width, 256);
  EXPECT_NEAR(big.intrinsics.fov_y_deg(), rig.mount("front").intrinsics.fov_y_deg(), 1e-9);
  // Static cameras look at the workspace: its centre projects inside the image, in front of them.
  RowMatrixXd centre(1, 3);
  centre << 0.5, 0.0, 0.05;
  for (const std::string& name : {"front", "overhead", "over_shoulder_left", "over_shoulder_right"}) {
    const Camera c = rig.camera(name, frames);
    const RowMatrixXd uv = c.project(centre);
    EXPECT_GT(uv(0, 0), 0.0) << name;
    EXPECT_LT(uv(0, 0), 64.0) << name;
    EXPECT_GT(uv(0, 1), 0.0) << name;
    EXPECT_LT(uv(0, 1), 48.0) << name;
  }
  CameraRig copy = rig;
  EXPECT_THROW(copy.add(rig.mount("front")), std::invalid_argument);
  copy.remove("front");
  EXPECT_FALSE(copy.contains("front"));
  EXPECT_THROW(copy.camera("front", frames), std::invalid_argument);
  EXPECT_THROW(rig.camera("wrist_left", FrameLookup()), std::invalid_argument);
}

// ------------------------------------------------------------------------------------ renderer
#ifndef EA_WITH_EGL
TEST(RendererNoEgl, ConstructionThrowsClearError) {
  EXPECT_FALSE(built_with_egl());
  try {
    Renderer r;
    FAIL() << "constructed a renderer without EGL";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), kNoEglMessage);
  }
}
#else
TEST(Renderer, PlatformNoneThrowsClearError) {
  EXPECT_TRUE(built_with_egl());
  RendererOptions o;
  o.platform = EglPlatform::None;
  try {
    Renderer r(o);
    FAIL() << "platform none constructed a renderer";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cameras are unavailable"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_egl_platform("gpu"), std::invalid_argument);
}

TEST(Renderer, PlaneDepthIsExactOverTheImage) {
  REQUIRE_RENDERER(r);
  std::printf("renderer: %s | %s | %s (%s)\n", r->info().gl_vendor.c_str(), r->info().gl_renderer.c_str(),
              r->info().gl_version.c_str(), r->info().platform.c_str());
  // Tilted camera looking at a large table-top slab: every pixel sees the plane z = 0.
  Camera c;
  c.intrinsics = Intrinsics::from_fov(96, 64, 50.0, 0.05, 5.0);
  c.world_from_camera = look_at({-0.6, 0.2, 0.9}, {0.3, 0.0, 0.0}, {0.0, 0.0, 1.0});
  const VisualInstance table = box({20.0, 20.0, 0.1}, {0.0, 0.0, -0.05}, 3);
  const auto images = r->render({table}, {c});
  const Eigen::Isometry3d cw = c.world_from_camera;
  const Eigen::Vector3d n_cam = cw.linear().transpose() * Eigen::Vector3d::UnitZ();
  const double d_cam = -(cw.inverse() * Eigen::Vector3d::Zero()).dot(n_cam);  // plane n·x + d = 0 in camera
  double worst = 0.0;
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 96; ++u) {
      const Eigen::Vector3d ray((u - c.intrinsics.cx) / c.intrinsics.fx, (v - c.intrinsics.cy) / c.intrinsics.fy, 1.0);
      const double z = -d_cam / n_cam.dot(ray);
      worst = std::max(worst, std::abs(images[0].depth(v, u) - z));
      ASSERT_EQ(images[0].segmentation(v, u), 3);
    }
  EXPECT_LT(worst, 1e-3) << "max depth error (m)";
}

TEST(Renderer, FrontFaceDepthSegmentationAndColourOfBoxes) {
  REQUIRE_RENDERER(r);
  const Camera c = camera_looking_down(128, 128, 1.0);
  const VisualInstance table = box({2.0, 2.0, 0.02}, {0.0, 0.0, -0.01}, 1, {0.5f, 0.5f, 0.5f, 1.0f});
  const VisualInstance red = box({0.1, 0.1, 0.2}, {0.1, 0.1, 0.1}, 7, {0.9f, 0.1f, 0.1f, 1.0f});
  const auto images = r->render({table, red}, {c});
  RowMatrixXd p(2, 3);
  p << 0.1, 0.1, 0.2, -0.2, -0.2, 0.0;  // top centre of the box, a table point
  const RowMatrixXd uv = c.project(p);
  const int ub = int(std::lround(uv(0, 0))), vb = int(std::lround(uv(0, 1)));
  const int ut = int(std::lround(uv(1, 0))), vt = int(std::lround(uv(1, 1)));
  EXPECT_EQ(images[0].segmentation(vb, ub), 7);
  EXPECT_EQ(images[0].segmentation(vt, ut), 1);
  EXPECT_NEAR(images[0].depth(vb, ub), 0.8, 1e-3);  // top face, not the bottom
  EXPECT_NEAR(images[0].depth(vt, ut), 1.0, 1e-3);
  const uint8_t* box_px = &images[0].rgb(vb, 3 * ub);
  EXPECT_GT(box_px[0], 100);
  EXPECT_LT(box_px[1], 50);
  const uint8_t* table_px = &images[0].rgb(vt, 3 * ut);
  EXPECT_NEAR(table_px[0], table_px[1], 2);
  EXPECT_GT(table_px[0], 40);
}

TEST(Renderer, BackgroundIsZeroDepthAndMinusOne) {
  REQUIRE_RENDERER(r);
  const Camera c = camera_looking_down(32, 24, 1.0);
  const auto images = r->render({}, {c});
  EXPECT_EQ(images[0].depth.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ(images[0].segmentation.maxCoeff(), -1);
  EXPECT_EQ(images[0].segmentation.minCoeff(), -1);
  EXPECT_EQ(images[0].rgb.maxCoeff(), 0);
}

TEST(Renderer, KnownPointsLandAtProjectedPixels) {
  REQUIRE_RENDERER(r);
  Camera c;
  c.intrinsics.fx = 150.0;
  c.intrinsics.fy = 140.0;
  c.intrinsics.cx = 70.0;  // off-centre principal point, non-square image
  c.intrinsics.cy = 52.0;
  c.intrinsics.width = 160;
  c.intrinsics.height = 100;
  c.world_from_camera = look_at({0.9, 0.5, 0.7}, {0.4, 0.0, 0.1}, {0.0, 0.0, 1.0});
  std::vector<VisualInstance> spheres;
  RowMatrixXd centres(4, 3);
  centres << 0.4, 0.0, 0.1, 0.5, 0.2, 0.0, 0.3, -0.15, 0.2, 0.55, -0.1, 0.15;
  for (int i = 0; i < 4; ++i) {
    VisualInstance s;
    s.type = ShapeType::Sphere;
    s.size = Eigen::Vector3d(0.01, 0, 0);
    s.world_from_shape.translation() = centres.row(i).transpose();
    s.segmentation_id = 10 + i;
    spheres.push_back(s);
  }
  const auto images = r->render(spheres, {c}, RenderChannels{false, false, true});
  EXPECT_EQ(images[0].rgb.size(), 0);
  const RowMatrixXd uv = c.project(centres);
  for (int i = 0; i < 4; ++i) {
    double su = 0.0, sv = 0.0;
    int n = 0;
    for (int v = 0; v < 100; ++v)
      for (int u = 0; u < 160; ++u)
        if (images[0].segmentation(v, u) == 10 + i) su += u, sv += v, ++n;
    ASSERT_GT(n, 3) << "sphere " << i << " not visible";
    EXPECT_NEAR(su / n, uv(i, 0), 0.35) << "sphere " << i;
    EXPECT_NEAR(sv / n, uv(i, 1), 0.35) << "sphere " << i;
  }
}

TEST(Renderer, PointCloudOfABoxLiesOnTheBox) {
  REQUIRE_RENDERER(r);
  const Eigen::Vector3d half(0.06, 0.04, 0.05);
  VisualInstance b = box(2.0 * half, Eigen::Vector3d::Zero(), 5);
  b.world_from_shape = Eigen::Translation3d(0.5, 0.05, 0.05) * Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ());
  std::vector<Camera> cams;
  for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0.9, 0.4, 0.4), Eigen::Vector3d(0.2, -0.3, 0.35)}) {
    Camera c;
    c.intrinsics = Intrinsics::from_fov(128, 128, 45.0, 0.05, 3.0);
    c.world_from_camera = look_at(eye, {0.5, 0.05, 0.05}, {0, 0, 1});
    cams.push_back(c);
  }
  const auto images = r->render({b}, cams);
  std::vector<PointCloud> clouds;
  for (int i = 0; i < 2; ++i)
    clouds.push_back(point_cloud_from_depth(cams[i], images[i].depth, images[i].rgb, images[i].segmentation));
  const PointCloud cloud = fuse_point_clouds(clouds);
  ASSERT_GT(cloud.size(), 1000);
  const Eigen::Isometry3d shape_from_world = b.world_from_shape.inverse();
  double worst = 0.0;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = shape_from_world * Eigen::Vector3d(cloud.points.row(i).transpose());
    // Distance to the box surface from outside or inside.
    const Eigen::Vector3d q = p.cwiseAbs() - half;
    const double outside = q.cwiseMax(0.0).norm(), inside = std::min(q.maxCoeff(), 0.0);
    worst = std::max(worst, std::abs(outside + inside));
    EXPECT_EQ(cloud.segmentation[i], 5);
  }
  EXPECT_LT(worst, 1.5e-3) << "max distance to the box surface (m)";
}

TEST(Renderer, ManyCamerasMixedResolutionsAndAllShapes) {
  REQUIRE_RENDERER(r);
  auto mesh = std::make_shared<TriangleMesh>();
  mesh->vertices = {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.1f, 0}, {0, 0, 0.1f}};
  mesh->triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  std::vector<VisualInstance> scene = {box({2.0, 2.0, 0.02}, {0.4, 0.0, -0.01}, 0, {0.6f, 0.6f, 0.6f, 1.0f})};
  const ShapeType types[] = {ShapeType::Box, ShapeType::Sphere, ShapeType::Cylinder, ShapeType::Capsule, ShapeType::Mesh};
  for (int i = 0; i < 5; ++i) {
    VisualInstance v;
    v.type = types[i];
    v.size = types[i] == ShapeType::Box ? Eigen::Vector3d(0.05, 0.05, 0.05) : Eigen::Vector3d(0.03, 0.06, 0.0);
    v.mesh = types[i] == ShapeType::Mesh ? mesh : nullptr;
    v.world_from_shape.translation() << 0.3 + 0.1 * i, 0.0, 0.05;
    v.rgba << 0.2f * i, 0.9f, 0.3f, 1.0f;
    v.segmentation_id = 100 + i;
    scene.push_back(v);
  }
  const CameraRig rig = standard_camera_rig(64, 64, "L", "R");
  Eigen::Isometry3d hand = look_at({0.5, 0.0, 0.5}, {0.5, 0.0, 0.0}, {1.0, 0.0, 0.0});
  const FrameLookup frames = [&](const std::string&) { return hand; };
  std::vector<Camera> cams = rig.cameras(standard_camera_names(), frames);
  cams.push_back(rig.camera("front", frames, 200, 120));
  const auto images = r->render(scene, cams);
  ASSERT_EQ(images.size(), 7u);
  EXPECT_EQ(images[6].depth.rows(), 120);
  EXPECT_EQ(images[6].depth.cols(), 200);
  for (std::size_t i = 0; i < images.size(); ++i) {
    const Eigen::ArrayXf rgb = images[i].rgb.cast<float>().reshaped();
    const float mean = rgb.mean();
    EXPECT_GT((rgb - mean).square().mean(), 25.0f) << "blank image from camera " << i;
    EXPECT_GT(images[i].segmentation.maxCoeff(), 0) << "no object in camera " << i;
  }
  // The front camera sees all five shapes at both resolutions.
  for (int id = 100; id < 105; ++id) {
    EXPECT_GT((images[0].segmentation.array() == id).count(), 0) << id;
    EXPECT_GT((images[6].segmentation.array() == id).count(), 0) << id;
  }
  EXPECT_GE(r->cached_mesh_count(), 5);
  std::vector<VisualInstance> bad = scene;
  bad[2].size.x() = -1.0;
  EXPECT_THROW(r->render(bad, cams), std::invalid_argument);
  bad = scene;
  bad[5].mesh.reset();
  EXPECT_THROW(r->render(bad, cams), std::invalid_argument);
}
#endif
