#include "trial_world.h"

#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <BulletCollision/CollisionShapes/btConvexPolyhedron.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <vector>

#include "box_hull_collision.h"

namespace affordbench::physics {
namespace {

// Bullet's stock margins (4 cm) are far too big at grasp scale.
constexpr double kGripperMargin = 0.001;

btVector3 ToBullet(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
Eigen::Vector3d ToEigen(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

// Only the object collides with the gripper; gripper parts never collide with each other.
constexpr int kGripperGroup = 1 << 6;
constexpr int kObjectGroup = 1 << 7;

struct PenetrationCallback : public btCollisionWorld::ContactResultCallback {
  double deepest = 0.0;
  btScalar addSingleResult(btManifoldPoint& cp, const btCollisionObjectWrapper*, int, int,
                           const btCollisionObjectWrapper*, int, int) override {
    deepest = std::max(deepest, -static_cast<double>(cp.getDistance()));
    return 0;
  }
};

// Polyhedral features (the face lists SAT and clipping need, and for hulls the edge and
// face data of the fast separating-axis test) cost more to build than a box trial's
// collision detection. They are a pure function of the shape's points and margin, so each
// thread keeps the ones it built (bounded) and copies them into new shapes: the result is
// identical to building them afresh, whatever the cache holds.
struct CachedFeatures {
  std::unique_ptr<btConvexPolyhedron> polyhedron;
  std::shared_ptr<const HullSatFeatures> sat;  // hulls only
};

const CachedFeatures& InitPolyhedralFeatures(btPolyhedralConvexShape& shape,
                                             std::vector<btScalar> key, bool hull) {
  constexpr size_t kMaxCached = 4096;
  thread_local std::map<std::vector<btScalar>, CachedFeatures> cache;
  key.push_back(shape.getMargin());
  auto it = cache.find(key);
  if (it != cache.end()) {
    shape.setPolyhedralFeatures(*it->second.polyhedron);
    return it->second;
  }
  shape.initializePolyhedralFeatures();
  if (cache.size() >= kMaxCached) cache.clear();
  CachedFeatures entry;
  entry.polyhedron = std::make_unique<btConvexPolyhedron>(*shape.getConvexPolyhedron());
  if (hull) entry.sat = BuildHullSatFeatures(*entry.polyhedron);
  return cache.emplace(std::move(key), std::move(entry)).first->second;
}

void InitBoxFeatures(btBoxShape& box) {
  const btVector3 h = box.getHalfExtentsWithMargin();
  InitPolyhedralFeatures(box, {btScalar(-1), h.x(), h.y(), h.z()}, false);  // -1: not a hull
}

void InitHullFeatures(FeaturedHullShape& hull) {
  std::vector<btScalar> key;
  key.reserve(3 * hull.getNumPoints() + 1);
  key.push_back(btScalar(hull.getNumPoints()));
  for (int i = 0; i < hull.getNumPoints(); ++i) {
    const btVector3& p = hull.getUnscaledPoints()[i];
    key.insert(key.end(), {p.x(), p.y(), p.z()});
  }
  hull.sat = InitPolyhedralFeatures(hull, std::move(key), true).sat;
}

bool Contains(const std::vector<std::string>& list, const std::string& name) {
  return std::find(list.begin(), list.end(), name) != list.end();
}

}  // namespace

Eigen::Isometry3d ToEigen(const btTransform& X) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const btMatrix3x3& R = X.getBasis();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.linear()(r, c) = R[r][c];
  }
  out.translation() = ToEigen(X.getOrigin());
  return out;
}

btTransform ToBullet(const Eigen::Isometry3d& X) {
  const Eigen::Matrix3d& R = X.linear();
  btMatrix3x3 basis(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1),
                    R(2, 2));
  return btTransform(basis, ToBullet(Eigen::Vector3d(X.translation())));
}

TrialWorld::TrialWorld(const GripperModel& gripper, const ObjectAsset* object,
                       const Eigen::Isometry3d& X_WG, const ProtocolParams& protocol)
    : gripper_(gripper), protocol_(protocol), dt_(protocol.time_step_s) {
  // Small pools: a trial has a handful of bodies, and the default 4096-entry pools cost more
  // to allocate than the whole trial's collision detection.
  btDefaultCollisionConstructionInfo info;
  info.m_defaultMaxPersistentManifoldPoolSize = 256;
  info.m_defaultMaxCollisionAlgorithmPoolSize = 256;
  config_ = std::make_unique<btDefaultCollisionConfiguration>(info);
  dispatcher_ = std::make_unique<btCollisionDispatcher>(config_.get());
  // Pad (box) against object part (hull): the fast exact separating-axis test.
  static BoxHullCollisionAlgorithm::CreateFunc box_hull;
  dispatcher_->registerCollisionCreateFunc(BOX_SHAPE_PROXYTYPE, CONVEX_HULL_SHAPE_PROXYTYPE,
                                           &box_hull);
  dispatcher_->registerCollisionCreateFunc(CONVEX_HULL_SHAPE_PROXYTYPE, BOX_SHAPE_PROXYTYPE,
                                           &box_hull);
  broadphase_ = std::make_unique<btDbvtBroadphase>();
  solver_ = std::make_unique<btSequentialImpulseConstraintSolver>();
  world_ = std::make_unique<btDiscreteDynamicsWorld>(dispatcher_.get(), broadphase_.get(),
                                                     solver_.get(), config_.get());
  world_->setGravity(btVector3(0, 0, 0));
  // Hull-hull contacts by separating-axis test + face clipping (the shapes carry polyhedral
  // features): exact at grasp scale, where GJK's absolute tolerances report a box pad against
  // a 32-gon hull millimetres late (see README).
  world_->getDispatchInfo().m_enableSatConvex = true;
  btContactSolverInfo& solver_info = world_->getSolverInfo();
  solver_info.m_numIterations = protocol.solver_iterations;
  solver_info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
  // The solver's random order would make worlds differ between runs; keep it fixed.
  solver_info.m_solverMode &= ~SOLVER_RANDMIZE_ORDER;
  // A held object is a quasi-static problem: start every step from the last step's impulses
  // in full, so the iterations only have to resolve what changed.
  solver_info.m_warmstartingFactor = 1.0;
  // Friction directions fixed per contact point (not re-derived from the sliding velocity
  // each step): otherwise the warm-started friction impulses are applied along new
  // directions every step and a held object creeps.
  solver_info.m_solverMode |= SOLVER_DISABLE_VELOCITY_DEPENDENT_FRICTION_DIRECTION |
                              SOLVER_ENABLE_FRICTION_DIRECTION_CACHING;
  solver_info.m_splitImpulse = false;
  // Stop iterating once the solve has converged (deterministic: same residuals, same exit).
  solver_info.m_leastSquaresResidualThreshold = 1e-7;

  min_half_span_ = gripper.PadCentreHalfSpan(gripper.max_angle());
  max_half_span_ = gripper.PadCentreHalfSpan(gripper.min_angle());
  theta_ = gripper.min_angle();
  half_span_ = half_span_previous_ = max_half_span_;
  X_WG_spawn_ = X_WG;
  X_WG_now_ = X_WG_next_ = X_WG;
  // Contact compliance relative to the object's mobility (see README): a contact row's
  // compliance is `contact_regularization` times the object's inverse mass, so the squeeze is
  // equally well conditioned for a 1 g and a 1 kg object; capped at the pads' physical
  // stiffness.
  const double mass = object ? std::max(object->mass_kg, 1e-6) : 1.0;
  contact_stiffness_ = std::min(protocol.contact_stiffness_n_m,
                                mass / (protocol.contact_regularization * dt_ * dt_));
  contact_damping_ = 2.0 * protocol.contact_damping_ratio * std::sqrt(contact_stiffness_ * mass);
  AddGripper();
  if (object != nullptr) AddObject(*object);
}

TrialWorld::~TrialWorld() {
  for (LinkBody& l : links_) world_->removeRigidBody(l.body.get());
  if (object_body_) world_->removeRigidBody(object_body_.get());
}

void TrialWorld::AddGripper() {
  const GripperModel& g = gripper_;
  std::map<std::string, size_t> index;
  for (const GripperBox& b : g.boxes()) {
    if (!index.count(b.link)) {
      index[b.link] = links_.size();
      LinkBody link;
      link.link = b.link;
      link.link_index = g.LinkIndex(b.link);
      for (int side = 0; side < 2; ++side) {
        if (Contains(g.pad_assembly_links()[side], b.link)) {
          link.side = side;
          link.pad = true;
        }
        if (Contains(g.swinging_links()[side], b.link)) link.side = side;
      }
      link.shape = std::make_unique<btCompoundShape>(false, 2);
      links_.push_back(std::move(link));
    }
    auto box = std::make_unique<btBoxShape>(ToBullet(Eigen::Vector3d(0.5 * b.size_m)));
    box->setMargin(kGripperMargin);
    InitBoxFeatures(*box);
    links_[index[b.link]].shape->addChildShape(ToBullet(b.X_LB), box.get());
    shapes_.push_back(std::move(box));
  }
  g.LinkPosesByIndex(theta_, &X_GL_);
  for (LinkBody& link : links_) {
    btRigidBody::btRigidBodyConstructionInfo info(0.0, nullptr, link.shape.get());
    info.m_startWorldTransform = ToBullet(X_WG_now_ * X_GL_[link.link_index]);
    info.m_friction = 1.0;  // the protocol's mu sits on the object (Bullet multiplies)
    link.body = std::make_unique<btRigidBody>(info);
    link.body->setCollisionFlags(link.body->getCollisionFlags() |
                                 btCollisionObject::CF_KINEMATIC_OBJECT);
    // Friction anchors: a contact point that sticks keeps its place on both bodies from
    // step to step instead of being re-created where the clipping puts it, so a held object
    // does not creep (velocity-level friction alone lets it drift by the solver's residual).
    link.body->setCollisionFlags(link.body->getCollisionFlags() |
                                 btCollisionObject::CF_HAS_FRICTION_ANCHOR);
    link.body->setActivationState(DISABLE_DEACTIVATION);
    // Compliant contacts: a squeeze between two kinematic bodies is only well-posed with
    // some softness, and the 2F-85's pads are silicone.
    link.body->setContactStiffnessAndDamping(contact_stiffness_, contact_damping_);
    if (protocol_.torsional_friction_m > 0.0) {
      // Bullet only adds torsional (spinning) friction rows when rolling friction is
      // positive; a negligible rolling coefficient switches them on.
      link.body->setRollingFriction(1e-9);
      link.body->setSpinningFriction(protocol_.torsional_friction_m);
    }
    world_->addRigidBody(link.body.get(), kGripperGroup, kObjectGroup);
  }
}

void TrialWorld::AddObject(const ObjectAsset& object) {
  // Body frame B: centre of mass with principal axes (Bullet's convention).
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(object.I_Cm_O);
  Eigen::Matrix3d R_OB = eig.eigenvectors();
  if (R_OB.determinant() < 0) R_OB.col(2) *= -1.0;
  X_OB_ = Eigen::Isometry3d::Identity();
  X_OB_.linear() = R_OB;
  X_OB_.translation() = object.p_OCm;
  const Eigen::Isometry3d X_BO = X_OB_.inverse();

  auto compound = std::make_unique<btCompoundShape>(true, static_cast<int>(object.parts.size()));
  for (const ConvexPart& part : object.parts) {
    auto hull = std::make_unique<FeaturedHullShape>();
    for (const Eigen::Vector3d& v : part.hull_vertices) hull->addPoint(ToBullet(v), false);
    hull->setMargin(object.collision_margin_m);
    hull->recalcLocalAabb();
    // Polyhedral features make Bullet clip hull faces against the pad faces: a whole contact
    // patch per step, at the geometric surfaces (the margin is not added; see README).
    InitHullFeatures(*hull);
    compound->addChildShape(ToBullet(X_BO), hull.get());
    shapes_.push_back(std::move(hull));
  }
  const Eigen::Vector3d principal = eig.eigenvalues().cwiseMax(1e-12);
  const double mass = std::max(object.mass_kg, 1e-6);
  btRigidBody::btRigidBodyConstructionInfo info(mass, nullptr, compound.get(), ToBullet(principal));
  info.m_startWorldTransform = ToBullet(X_OB_);  // X_WO = identity
  info.m_friction = protocol_.friction;
  info.m_rollingFriction = 0.0;
  info.m_spinningFriction = 0.0;
  info.m_linearDamping = 0.0;
  info.m_angularDamping = 0.0;
  object_body_ = std::make_unique<btRigidBody>(info);
  if (protocol_.torsional_friction_m > 0.0) {
    object_body_->setRollingFriction(1e-9);
    object_body_->setSpinningFriction(1.0);  // combined = product with the pads' coefficient
  }
  // Sleeping would freeze a held object mid-shake.
  object_body_->setActivationState(DISABLE_DEACTIVATION);
  world_->addRigidBody(object_body_.get(), kObjectGroup, kGripperGroup);
  object_body_->setGravity(btVector3(0, 0, 0));
  shapes_.push_back(std::move(compound));
}

double TrialWorld::SpawnPenetration() const {
  if (!object_body_) return 0.0;
  PenetrationCallback callback;
  // Every URDF collision box at the open configuration.
  for (const auto& [X_GB, size] : gripper_.CollisionBoxesInG(gripper_.min_angle())) {
    btBoxShape box(ToBullet(Eigen::Vector3d(0.5 * size)));
    box.setMargin(kGripperMargin);
    InitBoxFeatures(box);
    btCollisionObject probe;
    probe.setCollisionShape(&box);
    probe.setWorldTransform(ToBullet(Eigen::Isometry3d(X_WG_spawn_ * X_GB)));
    world_->contactPairTest(object_body_.get(), &probe, callback);
  }
  return callback.deepest;
}

void TrialWorld::SetBaseTarget(const Eigen::Isometry3d& X_WG_next) { X_WG_next_ = X_WG_next; }

void TrialWorld::CommandDrive(double speed_m_s, double force_n, bool may_open) {
  drive_speed_ = std::max(0.0, speed_m_s);
  drive_force_ = force_n;
  drive_may_open_ = may_open;
  target_half_span_ = -1.0;
}

void TrialWorld::CommandHalfSpan(double half_span_m, double speed_m_s) {
  target_half_span_ = std::min(max_half_span_, std::max(min_half_span_, half_span_m));
  drive_speed_ = std::max(0.0, speed_m_s);
}

void TrialWorld::UpdateDrive() {
  const double q = HalfSpan();
  half_span_previous_ = q;
  const double max_step = drive_speed_ * dt_;
  double q_next = q;
  if (target_half_span_ >= 0.0) {
    q_next = q + std::max(-max_step, std::min(max_step, target_half_span_ - q));
  } else {
    const bool squeezing = finger_touching_[0] && finger_touching_[1];
    squeeze_steps_ = squeezing ? squeeze_steps_ + 1 : 0;
    const double force = GripForce();
    double step = max_step;
    if (squeezing) {
      // The force target rises over the ramp (a real gripper's force builds up too). The force
      // a closure step produces is mostly the contacts' damping while the pads move (Bullet's
      // soft contact reads k*depth + (c + k*dt)*speed, and c >> k*dt at these masses), so
      // neither the static stiffness nor the secant of the last step predicts it: a secant
      // once read 10^7 N/m and stalled the squeeze at 0 N, and a 4x-bounded one made the
      // drive ring between 0 and 12 N every other step. Instead the gain in metres per newton
      // of force error adapts: it halves whenever the error changes sign (ringing) and grows
      // by a quarter while the error keeps its sign, starting from the contacts' one-step
      // stiffness. Where the drive may open (the close and settle) it also backs off an
      // overshoot, as a force-controlled drive does; otherwise it holds (not backdrivable).
      const double ramp_s = protocol_.squeeze_ramp_s;
      const double ramp = ramp_s > 0.0 ? std::min(1.0, squeeze_steps_ * dt_ / ramp_s) : 1.0;
      const double target = drive_force_ * ramp;
      const double error = target - force;
      const double contacts = std::max(1.0, 0.5 * (finger_contacts_[0] + finger_contacts_[1]));
      const double initial_gain =
          0.5 / (contacts * (contact_stiffness_ + contact_damping_ / dt_ + contact_stiffness_));
      if (squeeze_steps_ == 1 || drive_gain_ <= 0.0) {
        drive_gain_ = initial_gain;
      } else if (error * last_force_error_ < 0.0) {
        drive_gain_ *= 0.5;
      } else {
        drive_gain_ *= 1.25;
      }
      drive_gain_ = std::clamp(drive_gain_, 1e-3 * initial_gain, 1e3 * initial_gain);
      last_force_error_ = error;
      step = std::min(max_step, std::max(drive_may_open_ ? -max_step : 0.0, drive_gain_ * error));
      if (std::abs(error) < 0.01 * drive_force_) step = 0.0;  // within 1 %: hold
    }
    q_next = q - step;
  }
  half_span_ = std::min(max_half_span_, std::max(min_half_span_, q_next));
  theta_ = gripper_.AngleForHalfSpan(half_span_);
}

void TrialWorld::PlaceGripper(const Eigen::Isometry3d& X_WG, double theta) {
  // Kinematic bodies: Bullet derives each one's velocity for the step from its last and its
  // new transform, so contacts see the true motion of every link.
  gripper_.LinkPosesByIndex(theta, &X_GL_);
  for (LinkBody& link : links_)
    link.body->setWorldTransform(ToBullet(X_WG * X_GL_[link.link_index]));
}

int TrialWorld::SideOf(const btCollisionObject* body, bool* pad) const {
  for (const LinkBody& link : links_) {
    if (link.body.get() == body) {
      *pad = link.pad;
      return link.side;
    }
  }
  *pad = false;
  return -1;
}

void TrialWorld::MeasureFingerForces() {
  finger_force_ = {0.0, 0.0};
  finger_touching_ = {false, false};
  finger_contacts_ = {0, 0};
  if (!object_body_) return;
  for (int i = 0; i < dispatcher_->getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher_->getManifoldByIndexInternal(i);
    const btCollisionObject* other = m->getBody0() == object_body_.get()   ? m->getBody1()
                                     : m->getBody1() == object_body_.get() ? m->getBody0()
                                                                           : nullptr;
    bool pad = false;
    const int side = other ? SideOf(other, &pad) : -1;
    if (side < 0) continue;
    for (int k = 0; k < m->getNumContacts(); ++k) {
      const btManifoldPoint& pt = m->getContactPoint(k);
      finger_force_[side] += pt.getAppliedImpulse() / dt_;
      if (pt.getDistance() <= touch_distance_m_ || pt.getAppliedImpulse() > 0.0) {
        finger_touching_[side] = true;
        ++finger_contacts_[side];
      }
    }
  }
}

void TrialWorld::Step() {
  UpdateDrive();
  PlaceGripper(X_WG_next_, theta_);
  world_->stepSimulation(dt_, 0, dt_);
  X_WG_now_ = X_WG_next_;
  MeasureFingerForces();
}

void TrialWorld::StepBare() {
  UpdateDrive();
  PlaceGripper(X_WG_now_, theta_);
  world_->stepSimulation(dt_, 0, dt_);
  MeasureFingerForces();
}

void TrialWorld::ApplyObjectForce(const Eigen::Vector3d& f_W, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d p_WCm = ToEigen(object_body_->getCenterOfMassPosition());
  object_body_->applyForce(ToBullet(f_W), ToBullet(p_W - p_WCm));
}

double TrialWorld::GripperDistance(const std::vector<Eigen::Vector3d>& points_W) const {
  double nearest = std::numeric_limits<double>::infinity();
  for (const auto& [X_GB, size_m] : gripper_.CollisionBoxesInG(theta_)) {
    const Eigen::Isometry3d X_BW = (X_WG_now_ * X_GB).inverse();
    const Eigen::Vector3d half = 0.5 * size_m;
    for (const Eigen::Vector3d& p_W : points_W) {
      const Eigen::Vector3d p_B = X_BW * p_W;
      const Eigen::Vector3d outside = (p_B.cwiseAbs() - half).cwiseMax(0.0);
      nearest = std::min(nearest, outside.norm());
    }
  }
  return nearest;
}

Eigen::Isometry3d TrialWorld::X_WPad(int side) const {
  return X_WG_now_ * gripper_.X_GP(side, theta_);
}

Eigen::Isometry3d TrialWorld::X_WO() const {
  return ToEigen(object_body_->getWorldTransform()) * X_OB_.inverse();
}

Eigen::Vector3d TrialWorld::ObjectLinearVelocity() const {
  return ToEigen(object_body_->getLinearVelocity());
}
Eigen::Vector3d TrialWorld::ObjectAngularVelocity() const {
  return ToEigen(object_body_->getAngularVelocity());
}

void TrialWorld::SetObjectGravity(double g_m_s2) {
  object_body_->setGravity(btVector3(0, 0, -g_m_s2));
}

std::vector<Contact> TrialWorld::PadContacts() const {
  std::vector<Contact> contacts;
  if (!object_body_) return contacts;
  const Eigen::Isometry3d X_OW = X_WO().inverse();
  const int n = dispatcher_->getNumManifolds();
  for (int i = 0; i < n; ++i) {
    const btPersistentManifold* m = dispatcher_->getManifoldByIndexInternal(i);
    const bool object_is_a = m->getBody0() == object_body_.get();
    if (!object_is_a && m->getBody1() != object_body_.get()) continue;
    const btCollisionObject* other = object_is_a ? m->getBody1() : m->getBody0();
    bool is_pad = false;
    const int pad = SideOf(other, &is_pad);
    if (pad < 0 || !is_pad) continue;
    for (int k = 0; k < m->getNumContacts(); ++k) {
      const btManifoldPoint& pt = m->getContactPoint(k);
      if (pt.getDistance() > touch_distance_m_ && !(pt.getAppliedImpulse() > 0.0)) continue;
      Contact c;
      c.pad = pad;
      // m_normalWorldOnB points from B to A; we want it pointing into the object.
      const Eigen::Vector3d n_W = ToEigen(pt.m_normalWorldOnB) * (object_is_a ? 1.0 : -1.0);
      const Eigen::Vector3d p_W =
          ToEigen(object_is_a ? pt.getPositionWorldOnA() : pt.getPositionWorldOnB());
      c.p_O = X_OW * p_W;
      c.n_O = (X_OW.linear() * n_W).normalized();
      c.impulse = pt.getAppliedImpulse();
      contacts.push_back(c);
    }
  }
  return contacts;
}

std::array<bool, 2> TrialWorld::PadsTouching() const {
  std::array<bool, 2> touching{false, false};
  for (const Contact& c : PadContacts()) touching[c.pad] = true;
  return touching;
}

}  // namespace affordbench::physics
