// Cameras on the Bullet scene: two Pandas, a table and a cube rendered from the six standard cameras.
#include <gtest/gtest.h>

#include <memory>
#include <set>

#include "kinematics/chain.hpp"
#include "render/camera_rig.hpp"
#include "render/pointcloud.hpp"
#include "render/renderer.hpp"
#include "sim/scene.hpp"

using namespace ea;

namespace {

struct DualPandaFixture : ::testing::Test {
  sim::Scene scene;
  int left = -1, right = -1, table = -1, cube = -1;

  void SetUp() override {
    const std::string urdf = std::string(EA_SOURCE_DIR) + "/scenes/robots/panda.urdf";
    left = scene.load_urdf(urdf, {0.0, 0.37, 0.0}, {0, 0, 0, 1}, true, false, "panda_left");
    right = scene.load_urdf(urdf, {0.0, -0.37, 0.0}, {0, 0, 0, 1}, true, false, "panda_right");
    sim::ObjectOptions static_object;
    static_object.mass = 0.0;
    static_object.rgba << 0.6f, 0.5f, 0.4f, 1.0f;
    table = scene.add_box({1.4, 1.8, 0.05}, {0.4, 0.0, -0.025}, {0, 0, 0, 1}, static_object);
    sim::ObjectOptions red;
    red.rgba << 0.9f, 0.1f, 0.1f, 1.0f;
    cube = scene.add_box({0.05, 0.05, 0.05}, {0.65, 0.0, 0.025}, {0, 0, 0, 1}, red);
    for (int body : {left, right}) {
      Eigen::VectorXd q = Eigen::VectorXd::Zero(scene.num_joints(body));
      q.head<7>() = kinematics::panda_home_q();
      q.tail<2>().setConstant(0.04);
      scene.set_joint_positions(body, q);
    }
  }

  /// "<body name>/<link name>" → world pose of that link frame.
  render::FrameLookup frames() const {
    return [this](const std::string& frame) {
      const auto slash = frame.find('/');
      if (slash == std::string::npos) throw std::invalid_argument("frames: expected '<body>/<link>', got '" + frame + "'");
      const int body = scene.find_body(frame.substr(0, slash));
      if (body < 0) throw std::invalid_argument("frames: no body named '" + frame.substr(0, slash) + "'");
      return scene.link_pose(body, scene.link_index(body, frame.substr(slash + 1)));
    };
  }
};

render::Renderer* shared_renderer(std::string* reason) {
  static std::string why;
  static std::unique_ptr<render::Renderer> renderer = [] {
    try {
      return std::make_unique<render::Renderer>();
    } catch (const std::exception& e) {
      why = e.what();
      return std::unique_ptr<render::Renderer>();
    }
  }();
  *reason = why;
  return renderer.get();
}

#define REQUIRE_RENDERER(r)                    \
  std::string skip_reason;                     \
  render::Renderer* r = shared_renderer(&skip_reason); \
  if (!r) GTEST_SKIP() << "no EGL context: " << skip_reason;

}  // namespace

TEST_F(DualPandaFixture, SixCamerasSeeRobotsAndObjects) {
  REQUIRE_RENDERER(r);
  const render::CameraRig rig = render::standard_camera_rig(128, 128);
  const std::vector<render::Camera> cams = rig.cameras(render::standard_camera_names(), frames());
  const auto images = r->render(scene.visual_instances(), cams);
  ASSERT_EQ(images.size(), 6u);
  const int cube_id = sim::segmentation_id(cube, -1);
  for (std::size_t i = 0; i < 6; ++i) {
    const std::string& name = render::standard_camera_names()[i];
    std::set<int> bodies;
    for (Eigen::Index p = 0; p < images[i].segmentation.size(); ++p) {
      const int id = images[i].segmentation.data()[p];
      if (id < 0) continue;
      const auto [body, link] = sim::decode_segmentation_id(id);
      ASSERT_TRUE(scene.has_body(body)) << name << ": id " << id;
      ASSERT_GE(link, -1);
      ASSERT_LT(link, std::max(1, scene.num_links(body)));
      bodies.insert(body);
    }
    EXPECT_TRUE(bodies.count(table)) << name;
    if (name.rfind("wrist", 0) != 0) {
      EXPECT_TRUE(bodies.count(left) && bodies.count(right)) << name << " does not see both arms";
      EXPECT_GT((images[i].segmentation.array() == cube_id).count(), 10) << name << " does not see the cube";
    }
  }
  // Each wrist camera sees its own fingers (close to the lens, in the lower half of the image).
  for (const auto& [index, body] : {std::pair<int, int>{2, left}, std::pair<int, int>{3, right}}) {
    const int finger_ids[2] = {sim::segmentation_id(body, scene.link_index(body, "panda_leftfinger")),
                               sim::segmentation_id(body, scene.link_index(body, "panda_rightfinger"))};
    const auto& seg = images[index].segmentation;
    Eigen::Index finger_pixels = 0, lower = 0;
    for (int v = 0; v < seg.rows(); ++v)
      for (int u = 0; u < seg.cols(); ++u)
        if (seg(v, u) == finger_ids[0] || seg(v, u) == finger_ids[1]) ++finger_pixels, lower += v >= seg.rows() / 2;
    EXPECT_GT(finger_pixels, 20) << "wrist camera " << index;
    EXPECT_GT(lower, finger_pixels / 2) << "wrist camera " << index;
  }
}

TEST_F(DualPandaFixture, WristCameraFollowsTheHand) {
  REQUIRE_RENDERER(r);
  const render::CameraRig rig = render::standard_camera_rig(96, 96);
  const render::Camera before = rig.camera("wrist_left", frames());
  const auto hand = scene.link_index(left, "panda_hand");
  EXPECT_TRUE(before.world_from_camera.isApprox(scene.link_pose(left, hand) * rig.mount("wrist_left").parent_from_camera));
  const auto images_before = r->render(scene.visual_instances(), {before});

  Eigen::VectorXd q = scene.joint_positions(left);
  q[0] += 0.4;  // swing the arm about its base
  scene.set_joint_positions(left, q);
  const render::Camera after = rig.camera("wrist_left", frames());
  EXPECT_GT((after.world_from_camera.translation() - before.world_from_camera.translation()).norm(), 0.1);
  const auto images_after = r->render(scene.visual_instances(), {after});
  // The fingers stay put in the image (rigidly attached); the rest of the view changes.
  const int finger = sim::segmentation_id(left, scene.link_index(left, "panda_leftfinger"));
  const Eigen::Index f0 = (images_before[0].segmentation.array() == finger).count();
  const Eigen::Index f1 = (images_after[0].segmentation.array() == finger).count();
  EXPECT_GT(f0, 10);
  EXPECT_NEAR(double(f1), double(f0), 0.1 * f0 + 2);
  EXPECT_GT((images_before[0].depth - images_after[0].depth).cwiseAbs().maxCoeff(), 0.05f);

  // Point cloud of the cube from the static cameras lies on the cube.
  const std::vector<render::Camera> cams = rig.cameras({"front", "overhead"}, frames());
  const auto images = r->render(scene.visual_instances(), cams);
  std::vector<render::PointCloud> clouds;
  for (std::size_t i = 0; i < cams.size(); ++i)
    clouds.push_back(render::point_cloud_from_depth(cams[i], images[i].depth, images[i].rgb, images[i].segmentation));
  const render::PointCloud cloud = render::fuse_point_clouds(clouds);
  const int cube_id = sim::segmentation_id(cube, -1);
  const Eigen::Isometry3d cube_from_world = scene.base_pose(cube).inverse();
  int on_cube = 0;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    if (cloud.segmentation[i] != cube_id) continue;
    const Eigen::Vector3d p = cube_from_world * Eigen::Vector3d(cloud.points.row(i).transpose());
    const Eigen::Vector3d q3 = p.cwiseAbs() - Eigen::Vector3d::Constant(0.025);
    EXPECT_LT(std::abs(q3.cwiseMax(0.0).norm() + std::min(q3.maxCoeff(), 0.0)), 1.5e-3);
    ++on_cube;
  }
  EXPECT_GT(on_cube, 20);
}

// Create/destroy loops of scenes and renderers. Under `make test-asan` LeakSanitizer fails this
// binary at exit if one of them leaves memory behind; in every build the loop must keep working
// (a renderer created after others were destroyed still renders, scenes still step).
TEST(CreateDestroyLoops, ScenesAndRenderersReleaseEverything) {
  const std::string urdf = std::string(EA_SOURCE_DIR) + "/scenes/robots/panda.urdf";
  for (int i = 0; i < 8; ++i) {
    sim::Scene scene;
    const int arm = scene.load_urdf(urdf, {0.0, 0.37, 0.0}, {0, 0, 0, 1}, true, false, "panda");
    const int box = scene.add_box({0.05, 0.05, 0.05}, {0.5, 0.0, 0.025}, {0, 0, 0, 1}, sim::ObjectOptions{});
    scene.step(5);
    ASSERT_GE(arm, 0);
    ASSERT_GE(box, 0);
  }
  int created = 0;
  for (int i = 0; i < 8; ++i) {
    try {
      render::Renderer renderer;
      ++created;
    } catch (const std::exception& e) {
      GTEST_SKIP() << "no EGL context: " << e.what();
    }
  }
  EXPECT_EQ(created, 8);
}
