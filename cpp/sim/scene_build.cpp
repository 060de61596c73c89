// sim::Scene: URDF models and primitive objects -> Bullet multibodies (links merged into rigid groups,
// mass properties, colliders, joint limits, motors, mimic gears); adding and removing bodies.
#include "sim/scene_internal.hpp"

namespace ea::sim {

// Bullet shape of a group's collision elements in the group's COM frame; records which URDF link
// each compound child belongs to.
static btCollisionShape* make_group_shape(SceneBody& body, SceneGroup& group, const std::vector<int>& members,
                                          double margin) {
  struct Part {
    btCollisionShape* shape;
    Eigen::Isometry3d pose;
    int link;
  };
  std::vector<Part> parts;
  for (int member : members) {
    const LinkModel& link = body.model->links[member];
    const SceneLink& sl = body.links[member];
    for (const CollisionElement& ce : link.collisions) {
      const Geometry& g = ce.geometry;
      btCollisionShape* shape = nullptr;
      switch (g.type) {
        case ShapeType::Box:
          shape = new btBoxShape(bt(Eigen::Vector3d(0.5 * g.size)));
          shape->setMargin(margin);
          break;
        case ShapeType::Sphere: shape = new btSphereShape(g.size.x()); break;
        case ShapeType::Cylinder:
          shape = new btCylinderShapeZ(btVector3(g.size.x(), g.size.x(), 0.5 * g.size.y()));
          shape->setMargin(margin);
          break;
        case ShapeType::Capsule: shape = new btCapsuleShapeZ(g.size.x(), g.size.y()); break;
        case ShapeType::Mesh: {
          auto* hull = new btConvexHullShape();
          for (const auto& v : g.mesh->vertices) hull->addPoint(btVector3(v.x(), v.y(), v.z()), false);
          hull->recalcLocalAabb();
          hull->optimizeConvexHull();
          hull->setMargin(margin);
          shape = hull;
          break;
        }
      }
      body.shapes.emplace_back(shape);
      parts.push_back(Part{shape, sl.com_from_link * ce.origin, member - 1});
    }
  }
  group.child_link.clear();
  if (parts.empty()) return nullptr;
  if (parts.size() == 1 && is_identity(parts[0].pose)) {
    group.shape_link = parts[0].link;
    return parts[0].shape;
  }
  auto* compound = new btCompoundShape(/*enableDynamicAabbTree=*/parts.size() > 8, static_cast<int>(parts.size()));
  for (const Part& part : parts) {
    compound->addChildShape(bt(part.pose), part.shape);
    group.child_link.push_back(part.link);
  }
  group.shape_link = parts.front().link;
  body.shapes.emplace_back(compound);
  return compound;
}

namespace {
bool same_contact(const ContactParams& a, const ContactParams& b) {
  return a.lateral_friction == b.lateral_friction && a.spinning_friction == b.spinning_friction &&
         a.rolling_friction == b.rolling_friction && a.restitution == b.restitution &&
         a.contact_stiffness == b.contact_stiffness && a.contact_damping == b.contact_damping &&
         a.friction_anchor == b.friction_anchor;
}
}  // namespace

void Scene::build_multibody(SceneBody& b, const Eigen::Isometry3d& base_pose, bool merge_fixed_links) {
  const RobotModel& m = *b.model;
  const int nl = static_cast<int>(m.links.size());
  const std::string& file = m.source;
  if (nl - 1 > kMaxLinks) throw std::invalid_argument("urdf_path: " + file + ": more than 1022 links");
  auto contact_of = [&](int i) { return m.links[i].has_contact ? m.links[i].contact : ContactParams(); };

  // Groups: a link on a fixed joint joins its parent's group (same contact material), else starts one.
  b.links.assign(nl, SceneLink());
  b.groups.clear();
  std::vector<Eigen::Isometry3d> root_from_link(nl, Eigen::Isometry3d::Identity());
  std::vector<std::vector<int>> members;
  for (int i = 0; i < nl; ++i) {
    const LinkModel& l = m.links[i];
    b.links[i].visuals = l.visuals;
    const bool merge = i > 0 && merge_fixed_links && l.joint_type == JointType::Fixed &&
                       same_contact(contact_of(i), b.groups[b.links[l.parent].bullet + 1].contact);
    if (merge) {
      b.links[i].bullet = b.links[l.parent].bullet;
      root_from_link[i] = root_from_link[l.parent] * l.joint_origin;
      members[b.links[i].bullet + 1].push_back(i);
    } else {
      b.links[i].bullet = static_cast<int>(b.groups.size()) - 1;
      SceneGroup g;
      g.root = i;
      g.contact = contact_of(i);
      b.groups.push_back(std::move(g));
      members.push_back({i});
    }
  }

  // Mass properties of each group in its root link frame; COM frame = principal axes.
  b.total_mass = 0.0;
  for (size_t k = 0; k < b.groups.size(); ++k) {
    SceneGroup& g = b.groups[k];
    double mass = 0;
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
    int massive = 0, last = -1;
    for (int i : members[k]) {
      const LinkModel& l = m.links[i];
      if (!l.has_inertial || l.mass <= 0) continue;
      mass += l.mass;
      com += l.mass * (root_from_link[i] * l.inertial_origin.translation());
      ++massive, last = i;
    }
    Eigen::Isometry3d link_from_com = Eigen::Isometry3d::Identity();
    Eigen::Matrix3d I = Eigen::Matrix3d::Zero();
    if (massive == 1) {  // the common case: one link's own inertial frame
      link_from_com = root_from_link[last] * m.links[last].inertial_origin;
      I = m.links[last].inertia;
    } else if (massive > 1) {
      com /= mass;
      link_from_com.translation() = com;
      for (int i : members[k]) {
        const LinkModel& l = m.links[i];
        if (!l.has_inertial || l.mass <= 0) continue;
        const Eigen::Isometry3d frame = root_from_link[i] * l.inertial_origin;
        const Eigen::Vector3d r = frame.translation() - com;
        I += frame.linear() * l.inertia * frame.linear().transpose() +
             l.mass * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
      }
    } else if (k == 0 && !b.fixed_base) {
      throw std::invalid_argument("fixed_base: " + file + ": root link '" + m.links[0].name +
                                  "' has no mass; load it with fixed_base=true or give it an <inertial>");
    }
    Eigen::Vector3d moments = Eigen::Vector3d::Constant(kMinInertia);
    if (mass > 0) {
      const double off = std::abs(I(0, 1)) + std::abs(I(0, 2)) + std::abs(I(1, 2));
      if (off <= 1e-12 * std::max(1e-30, I.diagonal().cwiseAbs().maxCoeff())) {
        moments = I.diagonal();
      } else {
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
        Eigen::Matrix3d axes = es.eigenvectors();
        if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
        moments = es.eigenvalues();
        link_from_com.linear() = link_from_com.linear() * axes;
      }
      moments = moments.cwiseMax(kMinInertia);
    } else {
      mass = kMinLinkMass;
    }
    g.mass = mass;
    g.inertia = bt(moments);
    g.link_from_com = link_from_com;
    b.total_mass += mass;
    for (int i : members[k]) b.links[i].com_from_link = link_from_com.inverse() * root_from_link[i];
  }

  const int n = static_cast<int>(b.groups.size()) - 1;  // Bullet links
  b.mb = std::make_unique<btMultiBody>(n, b.groups[0].mass, b.groups[0].inertia, b.fixed_base, /*canSleep=*/false);
  btMultiBody& mb = *b.mb;
  for (int k = 1; k <= n; ++k) {
    const SceneGroup& gc = b.groups[k];
    const LinkModel& l = m.links[gc.root];
    const SceneLink& parent_link = b.links[l.parent];
    const int parent = parent_link.bullet;
    const Eigen::Isometry3d& pcom_from_plink = parent_link.com_from_link;  // parent link in the parent group's COM frame
    const Eigen::Isometry3d com_from_root = gc.link_from_com.inverse();
    // Parent COM frame -> child COM frame at q = 0.
    const Eigen::Matrix3d rel = pcom_from_plink.linear() * l.joint_origin.linear() * gc.link_from_com.linear();
    const btQuaternion rot_parent_to_this = bt_quat(rel.transpose());
    const Eigen::Vector3d d = pcom_from_plink * l.joint_origin.translation();              // pivot, parent COM frame
    const Eigen::Vector3d e = com_from_root.linear() * gc.link_from_com.translation();     // pivot -> COM, this frame
    const Eigen::Vector3d axis = com_from_root.linear() * l.joint_axis;
    switch (l.joint_type) {
      case JointType::Revolute:
      case JointType::Continuous:
        mb.setupRevolute(k - 1, gc.mass, gc.inertia, parent, rot_parent_to_this, bt(axis), bt(d), bt(e), true);
        break;
      case JointType::Prismatic:
        mb.setupPrismatic(k - 1, gc.mass, gc.inertia, parent, rot_parent_to_this, bt(axis), bt(d), bt(e), true);
        break;
      case JointType::Fixed:
        mb.setupFixed(k - 1, gc.mass, gc.inertia, parent, rot_parent_to_this, bt(d), bt(e));
        break;
    }
  }
  for (int i = 1; i < nl; ++i) {
    const LinkModel& l = m.links[i];
    if (l.joint_type == JointType::Fixed) continue;
    JointInfo ji;
    ji.index = static_cast<int>(b.joints.size());
    ji.name = l.joint_name;
    ji.type = l.joint_type;
    ji.link = i - 1;
    const bool limited = l.joint_type != JointType::Continuous;
    ji.lower_limit = limited ? l.lower_limit : -std::numeric_limits<double>::infinity();
    ji.upper_limit = limited ? l.upper_limit : std::numeric_limits<double>::infinity();
    ji.max_force = l.effort_limit;
    ji.max_velocity = l.velocity_limit;
    ji.damping = l.damping;
    ji.friction = l.friction;
    b.joints.push_back(ji);
    b.joint_bullet.push_back(b.links[i].bullet);
  }
  mb.finalizeMultiDof();
  mb.setCanSleep(false);
  mb.setLinearDamping(options_.linear_damping);
  mb.setAngularDamping(options_.angular_damping);
  mb.setHasSelfCollision(b.self_collision);
  mb.setUserIndex(b.id);
  mb.setBaseWorldTransform(bt(Eigen::Isometry3d(base_pose * b.groups[0].link_from_com)));

  // Colliders.
  for (int k = 0; k <= n; ++k) {
    SceneGroup& g = b.groups[k];
    btCollisionShape* shape = make_group_shape(b, g, members[k], options_.collision_margin);
    if (!shape) continue;
    auto col = std::make_unique<btMultiBodyLinkCollider>(&mb, k - 1);
    col->setCollisionShape(shape);
    if (k == 0 && b.fixed_base) {
      col->setCollisionFlags(col->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
    } else {
      col->setActivationState(DISABLE_DEACTIVATION);
    }
    if (k == 0)
      mb.setBaseCollider(col.get());
    else
      mb.getLink(k - 1).m_collider = col.get();
    g.collider = std::move(col);
    apply_contact_params(b, k - 1);
  }

  // Joint limits, motors (also Coulomb friction of passive joints); mimic joints as gears.
  const int nj = static_cast<int>(b.joints.size());
  b.control.assign(nj, JointControl());
  b.motor_force.assign(nj, 0.0);
  b.limits.resize(nj);
  for (int j = 0; j < nj; ++j) {
    const JointInfo& ji = b.joints[j];
    const int link = b.joint_bullet[j];
    if (ji.type != JointType::Continuous)
      b.limits[j] = std::make_unique<btMultiBodyJointLimitConstraint>(&mb, link, ji.lower_limit, ji.upper_limit);
    b.motors.push_back(std::make_unique<btMultiBodyJointMotor>(&mb, link, 0, btScalar(0), btScalar(0)));
    if (ji.max_force > 0) b.control[j].max_force = ji.max_force;
  }
  for (int i = 1; i < nl; ++i) {
    const LinkModel& l = m.links[i];
    if (l.mimic_joint.empty()) continue;
    const int leader = m.find_joint(l.mimic_joint);
    auto gear = std::make_unique<btMultiBodyGearConstraint>(&mb, b.links[i].bullet, &mb, b.links[leader].bullet,
                                                            btVector3(0, 0, 0), btVector3(0, 0, 0),
                                                            btMatrix3x3::getIdentity(), btMatrix3x3::getIdentity());
    gear->setGearRatio(-l.mimic_multiplier);
    gear->setRelativePositionTarget(l.mimic_offset);
    gear->setErp(options_.joint_erp);
    const double force = l.effort_limit > 0 ? l.effort_limit : 1000.0;
    gear->setMaxAppliedImpulse(force * options_.time_step);
    b.mimics.push_back(std::move(gear));
  }
  for (int j = 0; j < nj; ++j) update_motor(b, j);
  sync_colliders(b);
}

void Scene::sync_colliders(SceneBody& b) {
  b.mb->updateCollisionObjectWorldTransforms(impl_->scratch_q, impl_->scratch_v);
  if (!impl_->world) return;
  for (auto& g : b.groups)
    if (g.collider && g.collider->getBroadphaseHandle()) impl_->world->updateSingleAabb(g.collider.get());
}

int Scene::insert_body(std::unique_ptr<SceneBody> body, const Eigen::Isometry3d& base_pose) {
  body->id = next_body_id_;
  if (body->name.empty()) body->name = body->model->name.empty() ? "body" : body->model->name;
  build_multibody(*body, base_pose, body->merge_fixed_links);
  SceneBody& ref = *body;
  bodies_.emplace(ref.id, std::move(body));
  ++next_body_id_;
  attach_body(ref);
  sync_colliders(ref);
  return ref.id;
}

int Scene::load_urdf(const std::string& urdf_path, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                     bool fixed_base, bool self_collision, const std::string& name, bool merge_fixed_links) {
  make_pose(position, orientation);  // validate before parsing
  const RobotModel model = parse_urdf_file(urdf_path);
  return add_model(model, position, orientation, fixed_base, self_collision, name.empty() ? model.name : name,
                   merge_fixed_links);
}

int Scene::add_model(const RobotModel& model, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                     bool fixed_base, bool self_collision, const std::string& name, bool merge_fixed_links) {
  const Eigen::Isometry3d pose = make_pose(position, orientation);
  require(!model.links.empty(), "model", "has no links");
  auto body = std::make_unique<SceneBody>();
  body->model = std::make_shared<const RobotModel>(model);
  body->fixed_base = fixed_base;
  body->self_collision = self_collision;
  body->merge_fixed_links = merge_fixed_links;
  body->name = name;
  return insert_body(std::move(body), pose);
}

namespace {

// Mass properties of a primitive of unit density scaled to `mass`: COM offset and inertia about it.
void primitive_inertia(const Geometry& g, double mass, Eigen::Vector3d& com, Eigen::Matrix3d& inertia) {
  com.setZero();
  inertia.setZero();
  switch (g.type) {
    case ShapeType::Box: {
      const Eigen::Vector3d s2 = g.size.cwiseProduct(g.size);
      inertia.diagonal() << mass / 12 * (s2.y() + s2.z()), mass / 12 * (s2.x() + s2.z()), mass / 12 * (s2.x() + s2.y());
      break;
    }
    case ShapeType::Sphere: inertia.diagonal().setConstant(0.4 * mass * g.size.x() * g.size.x()); break;
    case ShapeType::Cylinder: {
      const double r = g.size.x(), l = g.size.y();
      inertia.diagonal() << mass * (3 * r * r + l * l) / 12, mass * (3 * r * r + l * l) / 12, 0.5 * mass * r * r;
      break;
    }
    case ShapeType::Capsule: {
      const double r = g.size.x(), l = g.size.y();
      const double vc = M_PI * r * r * l, vs = 4.0 / 3.0 * M_PI * r * r * r;
      const double mc = mass * vc / (vc + vs), ms = mass * vs / (vc + vs);
      const double izz = 0.5 * mc * r * r + 0.4 * ms * r * r;
      const double ixx = mc * (3 * r * r + l * l) / 12 + ms * (0.4 * r * r + l * l / 4 + 3 * l * r / 8);
      inertia.diagonal() << ixx, ixx, izz;
      break;
    }
    case ShapeType::Mesh: {
      // Divergence theorem over the closed triangle surface (signed tetrahedra from the origin).
      double volume = 0;
      Eigen::Vector3d first = Eigen::Vector3d::Zero();
      Eigen::Matrix3d second = Eigen::Matrix3d::Zero();  // ∫ x x^T dV
      for (const auto& t : g.mesh->triangles) {
        const Eigen::Vector3d a = g.mesh->vertices[t[0]].cast<double>(), b = g.mesh->vertices[t[1]].cast<double>(),
                              c = g.mesh->vertices[t[2]].cast<double>();
        const double v = a.dot(b.cross(c)) / 6.0;
        volume += v;
        first += v * (a + b + c) / 4.0;
        const Eigen::Vector3d s = a + b + c;
        second += v / 20.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
      }
      if (volume > 1e-12) {
        com = first / volume;
        const Eigen::Matrix3d cov = second / volume - com * com.transpose();  // per unit mass, about the COM
        inertia = mass * (cov.trace() * Eigen::Matrix3d::Identity() - cov);
      } else {  // open mesh: inertia of the bounding box
        Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
        for (const auto& v : g.mesh->vertices) {
          lo = lo.cwiseMin(v.cast<double>());
          hi = hi.cwiseMax(v.cast<double>());
        }
        com = 0.5 * (lo + hi);
        const Eigen::Vector3d s = hi - lo, s2 = s.cwiseProduct(s);
        inertia.diagonal() << mass / 12 * (s2.y() + s2.z()), mass / 12 * (s2.x() + s2.z()), mass / 12 * (s2.x() + s2.y());
      }
      break;
    }
  }
}

}  // namespace

int Scene::add_primitive(const Geometry& geometry, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                         const ObjectOptions& options, const char* kind) {
  const Eigen::Isometry3d pose = make_pose(position, orientation);
  require(std::isfinite(options.mass) && options.mass >= 0, "mass", "expected a finite mass >= 0 kg");
  require(options.rgba.allFinite() && (options.rgba.array() >= 0).all() && (options.rgba.array() <= 1).all(), "rgba",
          "expected 4 values in [0, 1]");
  check_contact_params(options.contact);
  RobotModel model;
  model.name = options.name.empty() ? std::string(kind) + "_" + std::to_string(next_body_id_) : options.name;
  model.source = std::string("<") + kind + ">";
  LinkModel link;
  link.name = "base";
  link.has_inertial = options.mass > 0;
  link.mass = options.mass;
  Eigen::Vector3d com;
  Eigen::Matrix3d inertia;
  primitive_inertia(geometry, options.mass > 0 ? options.mass : 1.0, com, inertia);
  link.inertial_origin = Eigen::Isometry3d::Identity();
  link.inertial_origin.translation() = com;
  link.inertia = inertia;
  link.collisions.push_back(CollisionElement{geometry, Eigen::Isometry3d::Identity()});
  link.visuals.push_back(VisualElement{geometry, Eigen::Isometry3d::Identity(), options.rgba});
  link.contact = options.contact;
  link.has_contact = true;
  model.links.push_back(std::move(link));
  auto body = std::make_unique<SceneBody>();
  body->model = std::make_shared<const RobotModel>(std::move(model));
  body->fixed_base = options.mass == 0;
  body->name = body->model->name;
  return insert_body(std::move(body), pose);
}

int Scene::add_box(const Eigen::Vector3d& size, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                   const ObjectOptions& options) {
  require(size.allFinite() && (size.array() > 0).all(), "size", "expected 3 positive full extents (m)");
  Geometry g;
  g.type = ShapeType::Box;
  g.size = size;
  return add_primitive(g, position, orientation, options, "box");
}

int Scene::add_sphere(double radius, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                      const ObjectOptions& options) {
  require(std::isfinite(radius) && radius > 0, "radius", "expected a positive radius (m)");
  Geometry g;
  g.type = ShapeType::Sphere;
  g.size = Eigen::Vector3d(radius, 0, 0);
  return add_primitive(g, position, orientation, options, "sphere");
}

int Scene::add_cylinder(double radius, double length, const Eigen::Vector3d& position,
                        const Eigen::Vector4d& orientation, const ObjectOptions& options) {
  require(std::isfinite(radius) && radius > 0, "radius", "expected a positive radius (m)");
  require(std::isfinite(length) && length > 0, "length", "expected a positive length (m)");
  Geometry g;
  g.type = ShapeType::Cylinder;
  g.size = Eigen::Vector3d(radius, length, 0);
  return add_primitive(g, position, orientation, options, "cylinder");
}

int Scene::add_capsule(double radius, double length, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                       const ObjectOptions& options) {
  require(std::isfinite(radius) && radius > 0, "radius", "expected a positive radius (m)");
  require(std::isfinite(length) && length >= 0, "length", "expected a length >= 0 (m)");
  Geometry g;
  g.type = ShapeType::Capsule;
  g.size = Eigen::Vector3d(radius, length, 0);
  return add_primitive(g, position, orientation, options, "capsule");
}

int Scene::add_mesh(const std::string& mesh_path, const Eigen::Vector3d& scale, const Eigen::Vector3d& position,
                    const Eigen::Vector4d& orientation, const ObjectOptions& options) {
  Geometry g;
  g.type = ShapeType::Mesh;
  g.size = scale;
  g.mesh_path = mesh_path;
  g.mesh = load_mesh(mesh_path, scale);
  return add_primitive(g, position, orientation, options, "mesh");
}

void Scene::remove_body(int body_id) {
  SceneBody& b = body(body_id);
  std::vector<int> dead;
  for (auto& [id, c] : user_constraints_)
    if (c->body_a == body_id || c->body_b == body_id) dead.push_back(id);
  for (int id : dead) remove_constraint(id);
  detach_body(b);
  bodies_.erase(body_id);
}

}  // namespace ea::sim
