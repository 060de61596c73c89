#include "kinematics/chain.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "common/types.hpp"

namespace ea::kinematics {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;
// An attempt is "stalled" (a local minimum, typically against joint limits) when its cost
// |e|² has not dropped below kStallFactor times its value kStallWindow iterations earlier.
constexpr int kStallWindow = 15;
constexpr double kStallFactor = 0.9;

/// Rotation about a unit axis (Rodrigues), faster than going through AngleAxis for hot loops.
inline Eigen::Matrix3d axis_rotation(const Eigen::Vector3d& u, double angle) {
  const double c = std::cos(angle), s = std::sin(angle), v = 1.0 - c;
  Eigen::Matrix3d r;
  r << c + u.x() * u.x() * v, u.x() * u.y() * v - u.z() * s, u.x() * u.z() * v + u.y() * s,
      u.y() * u.x() * v + u.z() * s, c + u.y() * u.y() * v, u.y() * u.z() * v - u.x() * s,
      u.z() * u.x() * v - u.y() * s, u.z() * u.y() * v + u.x() * s, c + u.z() * u.z() * v;
  return r;
}

/// Rotation vector (axis * angle) of R, angle in [0, pi].
inline Eigen::Vector3d rotation_log(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.axis() * aa.angle();
}

}  // namespace

// ------------------------------------------------------------------ construction

Chain Chain::from_urdf(const std::string& path, const std::string& base_link, const std::string& tip_link) {
  urdf::ParseOptions options;
  options.load_meshes = false;  // a chain uses primitive collision shapes only
  return from_model(urdf::parse_urdf_file(path, options), base_link, tip_link);
}

Chain Chain::from_urdf_string(const std::string& xml, const std::string& base_link, const std::string& tip_link,
                              const std::string& source_name) {
  urdf::ParseOptions options;
  options.load_meshes = false;
  return from_model(urdf::parse_urdf_string(xml, ".", source_name, options), base_link, tip_link);
}

Chain Chain::from_model(const urdf::RobotModel& model, const std::string& base_link, const std::string& tip_link) {
  const std::string& source_name = model.source;
  const int base = model.find_link(base_link);
  if (base < 0) throw std::invalid_argument("base_link: " + source_name + " has no link named '" + base_link + "'");
  const int tip = model.find_link(tip_link);
  if (tip < 0) throw std::invalid_argument("tip_link: " + source_name + " has no link named '" + tip_link + "'");

  // Walk tip -> base through the parent links.
  std::vector<int> path{tip};  // model link indices
  for (int i = tip; i != base; i = model.links[i].parent) {
    if (model.links[i].parent < 0) {
      throw std::invalid_argument("tip_link: in " + source_name + ", '" + tip_link +
                                  "' is not reachable from base_link '" + base_link + "' (not a descendant)");
    }
    path.push_back(model.links[i].parent);
  }
  std::reverse(path.begin(), path.end());

  Chain chain;
  chain.source_ = source_name;
  for (int i : path) chain.link_names_.push_back(model.links[i].name);
  std::vector<double> lower, upper, velocity, effort;
  Eigen::Isometry3d pending = Eigen::Isometry3d::Identity();
  for (size_t i = 1; i < path.size(); ++i) {
    const urdf::LinkModel& l = model.links[path[i]];  // the joint of l connects link i-1 -> link i
    Segment seg;
    seg.name = l.joint_name;
    seg.type = l.joint_type;
    seg.origin = l.joint_origin;
    if (seg.type != JointType::Fixed) {
      seg.axis = l.joint_axis;  // unit (the parser rejects zero axes)
      seg.actuated_index = chain.num_joints();
      const bool limited = seg.type != JointType::Continuous;  // the parser checked lower <= upper
      lower.push_back(limited ? l.lower_limit : -kInf);
      upper.push_back(limited ? l.upper_limit : kInf);
      velocity.push_back(l.velocity_limit);
      effort.push_back(l.effort_limit);
      chain.joint_names_.push_back(l.joint_name);
      chain.joint_types_.push_back(seg.type);
      chain.joint_child_link_.push_back(static_cast<int>(i));
      chain.fixed_before_.push_back(pending * seg.origin);
      chain.axes_.push_back(seg.axis);
      pending = Eigen::Isometry3d::Identity();
    } else {
      pending = pending * seg.origin;
    }
    chain.segments_.push_back(seg);
  }
  chain.tip_offset_ = pending;
  const int n = chain.num_joints();
  chain.lower_ = Eigen::Map<Eigen::VectorXd>(lower.data(), n);
  chain.upper_ = Eigen::Map<Eigen::VectorXd>(upper.data(), n);
  chain.velocity_ = Eigen::Map<Eigen::VectorXd>(velocity.data(), n);
  chain.effort_ = Eigen::Map<Eigen::VectorXd>(effort.data(), n);

  // Default capsules from collision geometry.
  std::vector<LinkCapsule> caps;
  for (int li = 0; li < static_cast<int>(path.size()); ++li) {
    std::vector<LinkCapsule> spheres;
    for (const urdf::CollisionElement& col : model.links[path[li]].collisions) {
      const Eigen::Isometry3d& origin = col.origin;
      const urdf::Geometry& g = col.geometry;
      LinkCapsule c;
      c.link_index = li;
      switch (g.type) {
        case urdf::ShapeType::Cylinder:
        case urdf::ShapeType::Capsule: {  // size = (radius, length along z)
          c.a = origin * Eigen::Vector3d(0, 0, -0.5 * g.size.y());
          c.b = origin * Eigen::Vector3d(0, 0, 0.5 * g.size.y());
          c.radius = g.size.x();
          caps.push_back(c);
          break;
        }
        case urdf::ShapeType::Sphere: {
          c.a = c.b = origin.translation();
          c.radius = g.size.x();
          spheres.push_back(c);
          break;
        }
        case urdf::ShapeType::Box: {
          const Eigen::Vector3d dim = g.size;
          int axis = 0;
          dim.maxCoeff(&axis);
          Eigen::Vector3d half = Eigen::Vector3d::Zero();
          half[axis] = 0.5 * dim[axis];
          Eigen::Vector3d cross = 0.5 * dim;
          cross[axis] = 0.0;
          c.a = origin * (-half);
          c.b = origin * half;
          c.radius = cross.norm();
          caps.push_back(c);
          break;
        }
        case urdf::ShapeType::Mesh: break;  // meshes carry no primitive extent
      }
    }
    // Spheres already inside a capsule of the same link (end caps of a cylinder) add nothing.
    for (const auto& s : spheres) {
      bool covered = false;
      for (const auto& c : caps) {
        if (c.link_index != li) continue;
        const double d = segment_distance(s.a, s.a, c.a, c.b).distance;
        if (d + s.radius <= c.radius + 1e-9) covered = true;
      }
      if (!covered) caps.push_back(s);
    }
  }
  chain.capsules_ = std::move(caps);
  return chain;
}

int Chain::link_index(const std::string& link) const {
  const auto it = std::find(link_names_.begin(), link_names_.end(), link);
  if (it == link_names_.end()) throw std::invalid_argument("link: '" + link + "' is not on the chain (" + source_ + ")");
  return static_cast<int>(it - link_names_.begin());
}

void Chain::check_q(const Eigen::VectorXd& q, const char* argument) const {
  if (q.size() != num_joints()) {
    throw std::invalid_argument(std::string(argument) + ": expected " + std::to_string(num_joints()) +
                                " joint values, got " + std::to_string(q.size()));
  }
  require_finite(q, argument);
}

// ------------------------------------------------------------------ forward kinematics

Eigen::Isometry3d Chain::joint_motion(int k, double value) const {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  if (joint_types_[k] == JointType::Prismatic) {
    m.translation() = axes_[k] * value;
  } else {
    m.linear() = axis_rotation(axes_[k], value);
  }
  return m;
}

Eigen::Isometry3d Chain::forward(const Eigen::VectorXd& q) const {
  check_q(q, "q");
  Eigen::Isometry3d t = base_;
  for (int k = 0; k < num_joints(); ++k) t = t * fixed_before_[k] * joint_motion(k, q[k]);
  return t * tip_offset_;
}

void Chain::forward_with_jacobian(const Eigen::VectorXd& q, Eigen::Isometry3d& tip,
                                  Eigen::Matrix<double, 6, Eigen::Dynamic>& jacobian) const {
  check_q(q, "q");
  const int n = num_joints();
  jacobian.resize(6, n);
  // First pass stores each joint's world origin (top rows) and axis (bottom rows).
  Eigen::Isometry3d t = base_;
  for (int k = 0; k < n; ++k) {
    t = t * fixed_before_[k];
    jacobian.col(k).head<3>() = t.translation();
    jacobian.col(k).tail<3>() = t.linear() * axes_[k];
    t = t * joint_motion(k, q[k]);
  }
  tip = t * tip_offset_;
  const Eigen::Vector3d p = tip.translation();
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d axis = jacobian.col(k).tail<3>();
    if (joint_types_[k] == JointType::Prismatic) {
      jacobian.col(k).head<3>() = axis;
      jacobian.col(k).tail<3>().setZero();
    } else {
      const Eigen::Vector3d origin = jacobian.col(k).head<3>();
      jacobian.col(k).head<3>() = axis.cross(p - origin);
    }
  }
}

Eigen::Matrix<double, 6, Eigen::Dynamic> Chain::jacobian(const Eigen::VectorXd& q) const {
  Eigen::Isometry3d tip;
  Eigen::Matrix<double, 6, Eigen::Dynamic> j;
  forward_with_jacobian(q, tip, j);
  return j;
}

Eigen::Matrix<double, Eigen::Dynamic, 6> Chain::jacobian_pseudo_inverse(const Eigen::VectorXd& q,
                                                                        double damping) const {
  require(std::isfinite(damping) && damping >= 0.0, "damping", "expected a finite value >= 0");
  const Eigen::Matrix<double, 6, Eigen::Dynamic> j = jacobian(q);
  if (damping > 0.0) {
    Eigen::Matrix<double, 6, 6> a = j * j.transpose();
    a.diagonal().array() += damping;
    return j.transpose() * a.ldlt().solve(Eigen::Matrix<double, 6, 6>::Identity());
  }
  return Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>(j).pseudoInverse();
}

std::vector<Eigen::Isometry3d> Chain::link_poses(const Eigen::VectorXd& q) const {
  check_q(q, "q");
  std::vector<Eigen::Isometry3d> poses;
  poses.reserve(link_names_.size());
  Eigen::Isometry3d t = base_;
  poses.push_back(t);
  for (const auto& seg : segments_) {
    t = t * seg.origin;
    if (seg.actuated_index >= 0) t = t * joint_motion(seg.actuated_index, q[seg.actuated_index]);
    poses.push_back(t);
  }
  return poses;
}

ChainState Chain::state(const Eigen::VectorXd& q) const {
  check_q(q, "q");
  const int n = num_joints();
  ChainState s;
  s.q = q;
  s.joint_axes.resize(3, n);
  s.joint_origins.resize(3, n);
  s.link_poses.reserve(link_names_.size());
  Eigen::Isometry3d t = base_;
  s.link_poses.push_back(t);
  for (const auto& seg : segments_) {
    t = t * seg.origin;
    if (seg.actuated_index >= 0) {
      const int k = seg.actuated_index;
      s.joint_origins.col(k) = t.translation();
      s.joint_axes.col(k) = t.linear() * seg.axis;
      t = t * joint_motion(k, q[k]);
    }
    s.link_poses.push_back(t);
  }
  return s;
}

Eigen::Matrix3Xd Chain::point_jacobian(const ChainState& state, int link_index,
                                       const Eigen::Vector3d& point_world) const {
  require(link_index >= 0 && link_index < static_cast<int>(link_names_.size()), "link_index",
          "expected 0 <= link_index < " + std::to_string(link_names_.size()) + ", got " + std::to_string(link_index));
  require(state.joint_axes.cols() == num_joints() && state.link_poses.size() == link_names_.size(), "state",
          "was not computed by this chain");
  require_finite(point_world, "point_world");
  const int n = num_joints();
  Eigen::Matrix3Xd j = Eigen::Matrix3Xd::Zero(3, n);
  for (int k = 0; k < n && joint_child_link_[k] <= link_index; ++k) {
    if (joint_types_[k] == JointType::Prismatic) {
      j.col(k) = state.joint_axes.col(k);
    } else {
      j.col(k) = state.joint_axes.col(k).cross(point_world - state.joint_origins.col(k));
    }
  }
  return j;
}

Eigen::Matrix3Xd Chain::point_jacobian(const Eigen::VectorXd& q, int link_index,
                                       const Eigen::Vector3d& point_world) const {
  return point_jacobian(state(q), link_index, point_world);
}

// ------------------------------------------------------------------ limits

Eigen::VectorXd Chain::clamp(const Eigen::VectorXd& q) const {
  check_q(q, "q");
  return q.cwiseMax(lower_).cwiseMin(upper_);
}

bool Chain::within_limits(const Eigen::VectorXd& q, double tolerance) const {
  check_q(q, "q");
  return ((q.array() >= lower_.array() - tolerance) && (q.array() <= upper_.array() + tolerance)).all();
}

Eigen::VectorXd Chain::random_configuration(std::mt19937_64& rng) const {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Eigen::VectorXd q(num_joints());
  for (int k = 0; k < num_joints(); ++k) {
    const double lo = std::isfinite(lower_[k]) ? lower_[k] : -kPi;
    const double hi = std::isfinite(upper_[k]) ? upper_[k] : kPi;
    q[k] = lo + (hi - lo) * unit(rng);
  }
  return q;
}

// ------------------------------------------------------------------ inverse kinematics

double Chain::ik_attempt(const Eigen::Isometry3d& target, Eigen::VectorXd& q, const IkOptions& opt, int& iterations,
                         double& position_error, double& orientation_error, std::string& status) const {
  const int n = num_joints();
  const bool has_rest = opt.rest_pose.size() == n;
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  Eigen::Matrix<double, 6, Eigen::Dynamic> jac(6, n), jac_accepted(6, n), jf(6, n);
  Eigen::Isometry3d tip;
  Vector6d err, err_accepted;
  Eigen::VectorXd q_accepted = q, dq(n), null_step(n), pinned_dq(n), ns(n);
  std::vector<char> locked(n);

  auto evaluate = [&](const Eigen::VectorXd& qq, Vector6d& e, Eigen::Matrix<double, 6, Eigen::Dynamic>& jj) {
    forward_with_jacobian(qq, tip, jj);
    e.head<3>() = target.translation() - tip.translation();
    if (opt.use_orientation) {
      e.tail<3>() = rotation_log(target.linear() * tip.linear().transpose());
    } else {
      e.tail<3>().setZero();
      jj.bottomRows<3>().setZero();
    }
  };

  evaluate(q_accepted, err_accepted, jac_accepted);
  double cost_accepted = err_accepted.squaredNorm();
  double best_cost_window = cost_accepted;
  int window_start = 0;
  double lm_factor = 1.0;  // grows on rejected steps (Levenberg–Marquardt trust region)
  status = "max_iterations";
  int it = 0;
  for (; it < opt.max_iterations; ++it) {
    const double pe = err_accepted.head<3>().norm(), oe = err_accepted.tail<3>().norm();
    if (pe <= opt.position_tolerance && oe <= opt.orientation_tolerance) {
      status = "converged";
      break;
    }
    if (it - window_start >= kStallWindow) {
      if (cost_accepted > kStallFactor * best_cost_window) {
        status = "stalled";
        break;
      }
      best_cost_window = cost_accepted;
      window_start = it;
    }

    const double mu = lm_factor * (opt.damping + cost_accepted);
    // Null-space objective: pull toward the rest pose, push out of the limit margin bands.
    null_step.setZero();
    bool has_null_step = has_rest;
    for (int k = 0; k < n; ++k) {
      if (has_rest) null_step[k] = opt.null_space_gain * (opt.rest_pose[k] - q_accepted[k]);
      if (opt.limit_margin > 0.0) {
        const double to_lower = q_accepted[k] - lower_[k], to_upper = upper_[k] - q_accepted[k];
        if (to_lower < opt.limit_margin) {
          null_step[k] += 0.5 * (opt.limit_margin - to_lower);
          has_null_step = true;
        }
        if (to_upper < opt.limit_margin) {
          null_step[k] -= 0.5 * (opt.limit_margin - to_upper);
          has_null_step = true;
        }
      }
    }
    // Null-space steps are scaled with the residual so they never hold off convergence.
    const double null_scale = std::min(1.0, std::sqrt(cost_accepted) / 0.01);
    null_step *= null_scale;

    // Active set: joints whose step would leave the limits are pinned at the limit, the rest re-solve.
    std::fill(locked.begin(), locked.end(), 0);
    for (int pass = 0; pass <= n; ++pass) {
      jf = jac_accepted;
      Vector6d e = err_accepted;
      pinned_dq.setZero();
      for (int k = 0; k < n; ++k) {
        if (!locked[k]) continue;
        const double target_q = (locked[k] > 0 ? upper_[k] : lower_[k]);
        pinned_dq[k] = target_q - q_accepted[k];
        e -= jac_accepted.col(k) * pinned_dq[k];
        jf.col(k).setZero();
      }
      Matrix6d a = jf * jf.transpose();
      a.diagonal().array() += mu;
      const Eigen::LDLT<Matrix6d> ldlt(a);
      dq = jf.transpose() * ldlt.solve(e);
      if (has_null_step) {
        ns = null_step;
        for (int k = 0; k < n; ++k)
          if (locked[k]) ns[k] = 0.0;
        dq += ns - jf.transpose() * ldlt.solve(jf * ns);
      }
      for (int k = 0; k < n; ++k)
        if (locked[k]) dq[k] = pinned_dq[k];
      bool changed = false;
      for (int k = 0; k < n; ++k) {
        if (locked[k]) continue;
        if (q_accepted[k] + dq[k] > upper_[k]) {
          locked[k] = 1;
          changed = true;
        } else if (q_accepted[k] + dq[k] < lower_[k]) {
          locked[k] = -1;
          changed = true;
        }
      }
      if (!changed) break;
    }
    const double step = dq.cwiseAbs().maxCoeff();
    if (step > opt.max_step) dq *= opt.max_step / step;
    if (!dq.allFinite()) {
      status = "stalled";
      break;
    }
    q = (q_accepted + dq).cwiseMax(lower_).cwiseMin(upper_);
    evaluate(q, err, jac);
    const double cost = err.squaredNorm();
    if (cost < cost_accepted) {
      q_accepted = q;
      err_accepted = err;
      jac_accepted = jac;
      cost_accepted = cost;
      lm_factor = std::max(1.0, lm_factor * 0.3);
    } else {
      lm_factor = std::min(lm_factor * 10.0, 1e12);
      if (lm_factor >= 1e12) {
        status = "stalled";
        break;
      }
    }
  }
  if (status != "converged" && err_accepted.head<3>().norm() <= opt.position_tolerance &&
      err_accepted.tail<3>().norm() <= opt.orientation_tolerance)
    status = "converged";
  q = q_accepted;
  iterations += it;
  position_error = err_accepted.head<3>().norm();
  orientation_error = err_accepted.tail<3>().norm();
  return cost_accepted;
}

IkResult Chain::ik(const Eigen::Isometry3d& target, const Eigen::VectorXd& q_init, const IkOptions& options) const {
  check_q(q_init, "q_init");
  require(target.matrix().allFinite(), "target", "expected finite values (found NaN or Inf)");
  const Eigen::Matrix3d r = target.linear();
  require((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-5 && r.determinant() > 0.0,
          "target", "rotation part is not a proper rotation matrix (orthonormal, det = +1)");
  require(options.max_iterations >= 0, "max_iterations", "expected >= 0");
  require(options.position_tolerance >= 0 && options.orientation_tolerance >= 0, "tolerance", "expected >= 0");
  require(std::isfinite(options.damping) && options.damping >= 0, "damping", "expected a finite value >= 0");
  require(std::isfinite(options.null_space_gain) && options.null_space_gain >= 0, "null_space_gain",
          "expected a finite value >= 0");
  require(std::isfinite(options.max_step) && options.max_step > 0, "max_step", "expected a finite value > 0");
  require(std::isfinite(options.limit_margin) && options.limit_margin >= 0, "limit_margin", "expected >= 0");
  require(options.num_restarts >= 0, "num_restarts", "expected >= 0");
  if (options.rest_pose.size() != 0) check_q(options.rest_pose, "rest_pose");

  IkResult best;
  double best_cost = kInf;
  int iterations = 0;
  std::optional<std::mt19937_64> rng;  // seeded only when a restart is needed (seeding costs ~1 us)
  for (int attempt = 0; attempt <= options.num_restarts; ++attempt) {
    if (attempt == 1) rng.emplace(options.seed);
    Eigen::VectorXd q = attempt == 0 ? clamp(q_init) : random_configuration(*rng);
    double pe = 0, oe = 0;
    std::string status;
    const double cost = ik_attempt(target, q, options, iterations, pe, oe, status);
    if (cost < best_cost || attempt == 0) {
      best_cost = cost;
      best.q = std::move(q);
      best.position_error = pe;
      best.orientation_error = oe;
      best.status = status;
      best.converged = status == "converged";
      best.restarts = attempt;
    }
    if (best.converged) break;
  }
  best.iterations = iterations;
  return best;
}

// ------------------------------------------------------------------ capsules

void Chain::set_capsules(std::vector<LinkCapsule> capsules) {
  for (size_t i = 0; i < capsules.size(); ++i) {
    const auto& c = capsules[i];
    const std::string name = "capsules[" + std::to_string(i) + "]";
    require(c.link_index >= 0 && c.link_index < static_cast<int>(link_names_.size()), name,
            "link_index out of range [0, " + std::to_string(link_names_.size()) + ")");
    require(std::isfinite(c.radius) && c.radius >= 0.0, name, "expected a finite radius >= 0");
    require(c.a.allFinite() && c.b.allFinite(), name, "expected finite endpoints");
  }
  capsules_ = std::move(capsules);
}

std::vector<Capsule> Chain::link_capsules(const Eigen::VectorXd& q) const {
  const std::vector<Eigen::Isometry3d> poses = link_poses(q);
  std::vector<Capsule> out;
  out.reserve(capsules_.size());
  for (const auto& c : capsules_) {
    Capsule w;
    w.link_index = c.link_index;
    w.a = poses[c.link_index] * c.a;
    w.b = poses[c.link_index] * c.b;
    w.radius = c.radius;
    out.push_back(w);
  }
  return out;
}

SegmentDistance segment_distance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                                 const Eigen::Vector3d& q1) {
  // Closest points of two segments (clamped parametric solution, as in Ericson, RTCD §5.1.9).
  constexpr double eps = 1e-18;
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a <= eps && e <= eps) {
    s = t = 0.0;
  } else if (a <= eps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= eps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > eps * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  SegmentDistance out;
  out.s = s;
  out.t = t;
  out.point_a = p0 + d1 * s;
  out.point_b = q0 + d2 * t;
  out.distance = (out.point_a - out.point_b).norm();
  return out;
}

SegmentDistance capsule_distance(const Capsule& a, const Capsule& b) {
  SegmentDistance d = segment_distance(a.a, a.b, b.a, b.b);
  d.distance -= a.radius + b.radius;
  return d;
}

LinkDistance min_link_distance(const Chain& chain_a, const Eigen::VectorXd& q_a, const Chain& chain_b,
                               const Eigen::VectorXd& q_b, bool with_gradient) {
  require(!chain_a.capsules().empty(), "chain_a", "has no capsules (no collision geometry on the chain)");
  require(!chain_b.capsules().empty(), "chain_b", "has no capsules (no collision geometry on the chain)");
  if (q_a.size() != chain_a.num_joints())
    throw std::invalid_argument("q_a: expected " + std::to_string(chain_a.num_joints()) + " joint values, got " +
                                std::to_string(q_a.size()));
  if (q_b.size() != chain_b.num_joints())
    throw std::invalid_argument("q_b: expected " + std::to_string(chain_b.num_joints()) + " joint values, got " +
                                std::to_string(q_b.size()));
  require_finite(q_a, "q_a");
  require_finite(q_b, "q_b");
  const ChainState sa = chain_a.state(q_a), sb = chain_b.state(q_b);
  const auto& ca = chain_a.capsules();
  const auto& cb = chain_b.capsules();
  std::vector<Capsule> wa(ca.size()), wb(cb.size());
  for (size_t i = 0; i < ca.size(); ++i) {
    wa[i] = {ca[i].link_index, sa.link_poses[ca[i].link_index] * ca[i].a, sa.link_poses[ca[i].link_index] * ca[i].b,
             ca[i].radius};
  }
  for (size_t i = 0; i < cb.size(); ++i) {
    wb[i] = {cb[i].link_index, sb.link_poses[cb[i].link_index] * cb[i].a, sb.link_poses[cb[i].link_index] * cb[i].b,
             cb[i].radius};
  }
  LinkDistance out;
  out.distance = kInf;
  SegmentDistance best;
  for (size_t i = 0; i < wa.size(); ++i) {
    for (size_t j = 0; j < wb.size(); ++j) {
      const SegmentDistance d = capsule_distance(wa[i], wb[j]);
      if (d.distance < out.distance) {
        out.distance = d.distance;
        out.capsule_a = static_cast<int>(i);
        out.capsule_b = static_cast<int>(j);
        best = d;
      }
    }
  }
  out.point_a = best.point_a;
  out.point_b = best.point_b;
  if (with_gradient) {
    Eigen::Vector3d n = best.point_a - best.point_b;
    const double len = n.norm();
    if (len > 1e-12) {
      n /= len;
    } else {
      const Capsule& x = wa[out.capsule_a];
      const Capsule& y = wb[out.capsule_b];
      n = (x.b - x.a).cross(y.b - y.a);
      if (n.norm() < 1e-12) n = sa.link_poses[x.link_index].translation() - sb.link_poses[y.link_index].translation();
      if (n.norm() < 1e-12) n = Eigen::Vector3d::UnitZ();
      n.normalize();
    }
    out.gradient_a = (n.transpose() * chain_a.point_jacobian(sa, wa[out.capsule_a].link_index, best.point_a)).transpose();
    out.gradient_b =
        -(n.transpose() * chain_b.point_jacobian(sb, wb[out.capsule_b].link_index, best.point_b)).transpose();
  }
  return out;
}

// ------------------------------------------------------------------ Panda helpers

Eigen::Isometry3d dual_arm_base_pose(const std::string& arm) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (arm == "left") {
    t.translation() = Eigen::Vector3d(0.0, kDualArmBaseY, 0.0);
  } else if (arm == "right") {
    t.translation() = Eigen::Vector3d(0.0, -kDualArmBaseY, 0.0);
  } else {
    throw std::invalid_argument("arm: expected 'left' or 'right', got '" + arm + "'");
  }
  return t;
}

Chain panda_chain(const std::string& urdf_path, const std::string& arm, const std::string& tip_link) {
  const Eigen::Isometry3d base = dual_arm_base_pose(arm);
  Chain chain = Chain::from_urdf(urdf_path, "panda_link0", tip_link);
  chain.set_base_pose(base);
  return chain;
}

Eigen::Matrix<double, 7, 1> panda_home_q() {
  Eigen::Matrix<double, 7, 1> q;
  q << 0.0, -kPi / 4, 0.0, -3 * kPi / 4, 0.0, kPi / 2, kPi / 4;
  return q;
}

}  // namespace ea::kinematics
