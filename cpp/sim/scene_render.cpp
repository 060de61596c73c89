// sim::Scene: the rendering interface (visual instances at the current link poses, colours).
#include "sim/scene_internal.hpp"

namespace ea::sim {

// ------------------------------------------------------------------ rendering interface
std::vector<render::VisualInstance> Scene::visual_instances() const {
  std::vector<render::VisualInstance> out;
  for (const auto& [id, bp] : bodies_) {
    const SceneBody& b = *bp;
    const std::vector<btTransform> com = com_transforms(*b.mb);
    for (size_t i = 0; i < b.links.size(); ++i) {
      if (b.links[i].visuals.empty()) continue;
      const Eigen::Isometry3d link_pose = eig(com[b.links[i].bullet + 1]) * b.links[i].com_from_link;
      for (const VisualElement& v : b.links[i].visuals) {
        render::VisualInstance vi;
        vi.type = v.geometry.type;
        vi.size = v.geometry.type == ShapeType::Mesh ? Eigen::Vector3d::Zero() : v.geometry.size;
        vi.mesh = v.geometry.mesh;
        vi.world_from_shape = link_pose * v.origin;
        vi.rgba = v.rgba;
        vi.segmentation_id = segmentation_id(id, static_cast<int>(i) - 1);
        out.push_back(std::move(vi));
      }
    }
  }
  return out;
}

void Scene::set_rgba(int body_id, int link, const Eigen::Vector4f& rgba) {
  SceneBody& b = body(body_id);
  if (link != kAnyLink) check_link(b, link);
  require(rgba.allFinite() && (rgba.array() >= 0).all() && (rgba.array() <= 1).all(), "rgba", "expected 4 values in [0, 1]");
  for (size_t i = 0; i < b.links.size(); ++i) {
    if (link != kAnyLink && static_cast<int>(i) - 1 != link) continue;
    for (auto& v : b.links[i].visuals) v.rgba = rgba;
  }
}

}  // namespace ea::sim
