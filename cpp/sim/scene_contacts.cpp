// sim::Scene: contact materials of colliders and contact-point queries.
#include "sim/scene_internal.hpp"

namespace ea::sim {

// ------------------------------------------------------------------ contact material
const ContactParams& Scene::contact_params(int body_id, int link) const {
  const SceneBody& b = body(body_id);
  check_link(b, link);
  return b.groups[b.links[link + 1].bullet + 1].contact;
}

void Scene::set_contact_params(int body_id, int link, const ContactParams& p) {
  SceneBody& b = body(body_id);
  if (link != kAnyLink) check_link(b, link);
  check_contact_params(p);
  for (int g = -1; g < static_cast<int>(b.groups.size()) - 1; ++g) {
    if (link != kAnyLink && g != b.links[link + 1].bullet) continue;
    b.groups[g + 1].contact = p;
    apply_contact_params(b, g);
  }
}

void Scene::apply_contact_params(SceneBody& b, int bullet_link) {
  SceneGroup& g = b.groups[bullet_link + 1];
  btMultiBodyLinkCollider* col = g.collider.get();
  if (!col) return;
  const ContactParams& p = g.contact;
  col->setFriction(p.lateral_friction);
  col->setSpinningFriction(p.spinning_friction);
  col->setRollingFriction(p.rolling_friction);
  col->setRestitution(p.restitution);
  int flags = col->getCollisionFlags();
  if (p.contact_stiffness > 0) {
    col->setContactStiffnessAndDamping(p.contact_stiffness, p.contact_damping);
    flags = col->getCollisionFlags();
  } else {
    flags &= ~btCollisionObject::CF_HAS_CONTACT_STIFFNESS_DAMPING;
  }
  if (p.friction_anchor)
    flags |= btCollisionObject::CF_HAS_FRICTION_ANCHOR;
  else
    flags &= ~btCollisionObject::CF_HAS_FRICTION_ANCHOR;
  col->setCollisionFlags(flags);
}

// ------------------------------------------------------------------ contacts
namespace {
bool matches(int body, int link, int want_body, int want_link) {
  return (want_body == kAnyBody || body == want_body) && (want_link == kAnyLink || link == want_link);
}
}  // namespace

std::vector<ContactPoint> Scene::contacts(int body_a, int body_b, int link_a, int link_b, double max_distance) const {
  require(std::isfinite(max_distance), "max_distance", "expected a finite distance (m)");
  if (body_a != kAnyBody) body(body_a);
  if (body_b != kAnyBody) body(body_b);
  std::vector<ContactPoint> out;
  btDispatcher* dispatcher = impl_->world->getDispatcher();
  const double dt = options_.time_step;
  for (int i = 0; i < dispatcher->getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    if (m->getNumContacts() == 0) continue;
    const ColliderId c0 = collider_id(m->getBody0()), c1 = collider_id(m->getBody1());
    if (c0.body < 0 || c1.body < 0) continue;
    const bool forward_bodies = matches(c0.body, 0, body_a, kAnyLink) && matches(c1.body, 0, body_b, kAnyLink);
    const bool reverse_bodies = matches(c1.body, 0, body_a, kAnyLink) && matches(c0.body, 0, body_b, kAnyLink);
    if (!forward_bodies && !reverse_bodies) continue;
    const SceneGroup& g0 = bodies_.at(c0.body)->groups[c0.link + 1];
    const SceneGroup& g1 = bodies_.at(c1.body)->groups[c1.link + 1];
    auto urdf_link = [](const SceneGroup& g, int child) {
      return child >= 0 && child < static_cast<int>(g.child_link.size()) ? g.child_link[child] : g.shape_link;
    };
    for (int k = 0; k < m->getNumContacts(); ++k) {
      const btManifoldPoint& pt = m->getContactPoint(k);
      if (pt.getDistance() > max_distance) continue;
      const int l0 = urdf_link(g0, pt.m_index0), l1 = urdf_link(g1, pt.m_index1);
      bool swap;
      if (forward_bodies && matches(c0.body, l0, body_a, link_a) && matches(c1.body, l1, body_b, link_b))
        swap = false;
      else if (reverse_bodies && matches(c1.body, l1, body_a, link_a) && matches(c0.body, l0, body_b, link_b))
        swap = true;
      else
        continue;
      ContactPoint cp;
      const Eigen::Vector3d friction =
          (eig(pt.m_lateralFrictionDir1) * pt.m_appliedImpulseLateral1 + eig(pt.m_lateralFrictionDir2) * pt.m_appliedImpulseLateral2) / dt;
      cp.distance = pt.getDistance();
      cp.normal_force = pt.m_appliedImpulse / dt;
      if (!swap) {
        cp.body_a = c0.body, cp.link_a = l0, cp.body_b = c1.body, cp.link_b = l1;
        cp.position_on_a = eig(pt.getPositionWorldOnA());
        cp.position_on_b = eig(pt.getPositionWorldOnB());
        cp.normal_on_b = eig(pt.m_normalWorldOnB);
        cp.friction_force = friction;
      } else {
        cp.body_a = c1.body, cp.link_a = l1, cp.body_b = c0.body, cp.link_b = l0;
        cp.position_on_a = eig(pt.getPositionWorldOnB());
        cp.position_on_b = eig(pt.getPositionWorldOnA());
        cp.normal_on_b = -eig(pt.m_normalWorldOnB);
        cp.friction_force = -friction;
      }
      out.push_back(cp);
    }
  }
  return out;
}

bool Scene::in_contact(int body_a, int body_b, double max_distance) const {
  return !contacts(body_a, body_b, kAnyLink, kAnyLink, max_distance).empty();
}

}  // namespace ea::sim
