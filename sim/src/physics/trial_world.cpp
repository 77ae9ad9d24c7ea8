#include "trial_world.h"

#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <BulletCollision/CollisionShapes/btConvexPolyhedron.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <vector>

namespace affordbench::physics {
namespace {

// Bullet's stock margins (4 cm) are far too big at grasp scale.
constexpr double kGripperMargin = 0.001;
constexpr double kBaseMass = 1000.0;
constexpr double kSolverLinkMass = 0.001;
constexpr double kLinkageForceCap = 500.0;
// One prismatic link per side: the pad assembly.
int PadLink(int side) { return side; }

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

// Polyhedral features (the face lists SAT and clipping need) cost more to build than a box
// trial's collision detection. They are a pure function of the shape's points and margin, so
// each thread keeps the ones it built (bounded) and copies them into new shapes: the result
// is identical to building them afresh, whatever the cache holds.
void InitPolyhedralFeatures(btPolyhedralConvexShape& shape, std::vector<btScalar> key) {
  constexpr size_t kMaxCached = 4096;
  thread_local std::map<std::vector<btScalar>, std::unique_ptr<btConvexPolyhedron>> cache;
  key.push_back(shape.getMargin());
  auto it = cache.find(key);
  if (it != cache.end()) {
    shape.setPolyhedralFeatures(*it->second);
    return;
  }
  shape.initializePolyhedralFeatures();
  if (cache.size() >= kMaxCached) cache.clear();
  cache.emplace(std::move(key), std::make_unique<btConvexPolyhedron>(*shape.getConvexPolyhedron()));
}

void InitBoxFeatures(btBoxShape& box) {
  const btVector3 h = box.getHalfExtentsWithMargin();
  InitPolyhedralFeatures(box, {btScalar(-1), h.x(), h.y(), h.z()});  // -1: box, not a hull
}

void InitHullFeatures(btConvexHullShape& hull) {
  std::vector<btScalar> key;
  key.reserve(3 * hull.getNumPoints() + 1);
  key.push_back(btScalar(hull.getNumPoints()));
  for (int i = 0; i < hull.getNumPoints(); ++i) {
    const btVector3& p = hull.getUnscaledPoints()[i];
    key.insert(key.end(), {p.x(), p.y(), p.z()});
  }
  InitPolyhedralFeatures(hull, std::move(key));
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
    : gripper_(gripper), protocol_(protocol), object_(object), dt_(protocol.time_step_s) {
  // Small pools: a trial has a handful of bodies, and the default 4096-entry pools cost more
  // to allocate than the whole trial's collision detection.
  btDefaultCollisionConstructionInfo info;
  info.m_defaultMaxPersistentManifoldPoolSize = 64;
  info.m_defaultMaxCollisionAlgorithmPoolSize = 64;
  config_ = std::make_unique<btDefaultCollisionConfiguration>(info);
  dispatcher_ = std::make_unique<btCollisionDispatcher>(config_.get());
  broadphase_ = std::make_unique<btSimpleBroadphase>(16);
  solver_ = std::make_unique<btMultiBodyConstraintSolver>();
  world_ = std::make_unique<btMultiBodyDynamicsWorld>(dispatcher_.get(), broadphase_.get(),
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
  // Stop iterating once the solve has converged (deterministic: same residuals, same exit).
  solver_info.m_leastSquaresResidualThreshold = 1e-7;
  // Two independent friction rows per contact (a friction pyramid) instead of the implicit
  // cone: 9 % fewer instructions per trial, same outcomes on the test objects (README).
  solver_info.m_solverMode |= SOLVER_DISABLE_IMPLICIT_CONE_FRICTION;

  min_half_span_ = gripper.PadCentreHalfSpan(gripper.max_angle());
  max_half_span_ = gripper.PadCentreHalfSpan(gripper.min_angle());
  X_WG_spawn_ = X_WG;
  X_WG_now_ = X_WG_next_ = X_WG;
  AddGripper(X_WG);
  if (object != nullptr) AddObject(*object);
}

TrialWorld::~TrialWorld() {
  for (auto& c : constraints_) world_->removeMultiBodyConstraint(c.get());
  if (gripper_body_) world_->removeMultiBody(gripper_body_.get());
  for (auto& c : colliders_) world_->removeCollisionObject(c.get());
  if (object_body_) world_->removeRigidBody(object_body_.get());
}

void TrialWorld::AddGripper(const Eigen::Isometry3d& X_WG) {
  const GripperModel& g = gripper_;
  const double theta0 = g.min_angle();
  const auto X_GL = g.LinkPoses(theta0);

  // Base: every link rigid with it (body, palm). Its mass properties do not matter for a
  // kinematic base; Bullet still wants them.
  auto base_shape = std::make_unique<btCompoundShape>(false, 4);
  std::array<std::unique_ptr<btCompoundShape>, 2> pad_shapes;
  for (int side = 0; side < 2; ++side) pad_shapes[side] = std::make_unique<btCompoundShape>();
  std::array<Eigen::Vector3d, 2> p_G_pad;
  for (int side = 0; side < 2; ++side) p_G_pad[side] = g.X_GP(side, theta0).translation();

  auto in_list = [](const std::vector<std::string>& list, const std::string& name) {
    return std::find(list.begin(), list.end(), name) != list.end();
  };
  for (const GripperBox& b : g.boxes()) {
    auto box = std::make_unique<btBoxShape>(ToBullet(Eigen::Vector3d(0.5 * b.size_m)));
    box->setMargin(kGripperMargin);
    InitBoxFeatures(*box);
    const Eigen::Isometry3d X_GB = X_GL.at(b.link) * b.X_LB;
    bool used = false;
    for (int side = 0; side < 2; ++side) {
      if (in_list(g.pad_assembly_links()[side], b.link)) {
        // Pad link frame: G axes, origin at the pad centre.
        Eigen::Isometry3d X_PB = X_GB;
        X_PB.translation() -= p_G_pad[side];
        pad_shapes[side]->addChildShape(ToBullet(X_PB), box.get());
        used = true;
      }
      // Swinging links (knuckles, outer fingers) take part in the spawn check only: a
      // prismatic realisation cannot carry their rotation.
      if (in_list(g.swinging_links()[side], b.link)) used = true;
    }
    if (!used) base_shape->addChildShape(ToBullet(X_GB), box.get());
    shapes_.push_back(std::move(box));
  }
  // The base stands for a robot flange: it follows the scripted trajectory exactly (reset
  // every step, see Step()). A large mass keeps the reactions of a step from moving it.
  const double base_mass = kBaseMass;
  btVector3 base_inertia(0, 0, 0);
  base_shape->calculateLocalInertia(base_mass, base_inertia);

  gripper_body_ = std::make_unique<btMultiBody>(2, base_mass, base_inertia, false, false);
  btMultiBody* mb = gripper_body_.get();
  mb->setBaseWorldTransform(ToBullet(X_WG));
  for (int side = 0; side < 2; ++side) {
    const double outward = side == GripperModel::kLeft ? -1.0 : 1.0;
    btVector3 pad_inertia(0, 0, 0);
    pad_shapes[side]->calculateLocalInertia(kSolverLinkMass, pad_inertia);
    // q = pad-centre |x|. The pivot offset (0, 0, z(q)) is moved along the URDF pad path
    // after every step (FollowPadPath); the link frame keeps G's axes.
    mb->setupPrismatic(PadLink(side), kSolverLinkMass, pad_inertia, -1, btQuaternion::getIdentity(),
                       btVector3(outward, 0, 0), btVector3(0, 0, p_G_pad[side].z()),
                       btVector3(0, 0, 0), true);
  }
  mb->setHasSelfCollision(false);
  mb->setCanSleep(false);
  mb->finalizeMultiDof();
  for (int side = 0; side < 2; ++side) {
    mb->setJointPos(PadLink(side), std::abs(p_G_pad[side].x()));
    q_previous_[side] = std::abs(p_G_pad[side].x());
  }
  // No damping: the drive and the contact solver set the motion.
  mb->setLinearDamping(0);
  mb->setAngularDamping(0);
  // The drive force gives the 1 g pad F dt / m of velocity before the contacts cancel it;
  // Bullet clamps joint speeds to this before the solve, which would cap the grip force.
  mb->setMaxCoordinateVelocity(1e6);

  auto base_collider = std::make_unique<btMultiBodyLinkCollider>(mb, -1);
  base_collider->setCollisionShape(base_shape.get());
  base_collider->setFriction(1.0);
  mb->setBaseCollider(base_collider.get());
  world_->addCollisionObject(base_collider.get(), kGripperGroup, kObjectGroup);
  colliders_.push_back(std::move(base_collider));
  shapes_.push_back(std::move(base_shape));
  for (int side = 0; side < 2; ++side) {
    auto collider = std::make_unique<btMultiBodyLinkCollider>(mb, PadLink(side));
    collider->setCollisionShape(pad_shapes[side].get());
    collider->setFriction(1.0);  // the protocol's mu sits on the object (Bullet multiplies)
    mb->getLink(PadLink(side)).m_collider = collider.get();
    world_->addCollisionObject(collider.get(), kGripperGroup, kObjectGroup);
    pad_colliders_[side] = collider.get();
    colliders_.push_back(std::move(collider));
    shapes_.push_back(std::move(pad_shapes[side]));
  }
  world_->addMultiBody(mb, kGripperGroup, kObjectGroup);
  UpdateGripperTransforms();

  for (int side = 0; side < 2; ++side) {
    auto closing = std::make_unique<BoundedJointMotor>(mb, PadLink(side));
    closing_motors_[side] = closing.get();
    world_->addMultiBodyConstraint(closing.get());
    constraints_.push_back(std::move(closing));
  }
}

void TrialWorld::UpdateGripperTransforms() {
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_v;
  gripper_body_->forwardKinematics(scratch_q, scratch_v);
  gripper_body_->updateCollisionObjectWorldTransforms(scratch_q, scratch_v);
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

  auto compound = std::make_unique<btCompoundShape>(false, static_cast<int>(object.parts.size()));
  for (const ConvexPart& part : object.parts) {
    auto hull = std::make_unique<btConvexHullShape>();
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
  // Sleeping would freeze a held object mid-shake.
  object_body_->setActivationState(DISABLE_DEACTIVATION);
  world_->addRigidBody(object_body_.get(), kObjectGroup, kGripperGroup);
  object_body_->setGravity(btVector3(0, 0, 0));
  shapes_.push_back(std::move(compound));
}

double TrialWorld::SpawnPenetration() const {
  if (!object_body_) return 0.0;
  PenetrationCallback callback;
  // Every URDF collision box at the open configuration, including the swinging links that
  // the dynamic model leaves out.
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

void TrialWorld::ApplyBaseMotion() {
  // Put the base exactly on the trajectory and give it the velocity that reaches the next
  // target in one step: contacts see the true base velocity, and no drift accumulates.
  btMultiBody* mb = gripper_body_.get();
  mb->setBaseWorldTransform(ToBullet(X_WG_now_));
  const Eigen::Vector3d v = (X_WG_next_.translation() - X_WG_now_.translation()) / dt_;
  const Eigen::AngleAxisd turn(X_WG_next_.linear() * X_WG_now_.linear().transpose());
  const Eigen::Vector3d w = turn.axis() * (turn.angle() / dt_);
  mb->setBaseVel(ToBullet(v));
  mb->setBaseOmega(ToBullet(w));
  X_WG_now_ = X_WG_next_;
}

void TrialWorld::CommandFingerVelocity(int side, double velocity_m_s, double force_n) {
  finger_velocity_[side] = velocity_m_s;
  finger_force_[side] = force_n;
}

void TrialWorld::ApplyDrive() {
  // While the object is squeezed from both sides, each finger presses with exactly its force
  // cap, applied as a joint force: a force-capped velocity motor would not reach its cap
  // within the solver's iterations (the sequential-impulse solver adds only one finger
  // momentum per iteration), so the grip force would depend on the iteration count. A finger
  // that is free, or touches alone, is driven by its velocity motor at the set speed, which
  // pushes the free object along. The speed limit and the stroke are enforced after the step
  // (LimitFingerMotion).
  const std::array<bool, 2> touching = PadsTouching();
  const bool squeezing = touching[0] && touching[1];
  squeeze_steps_ = squeezing ? squeeze_steps_ + 1 : 0;
  // The grip force builds up over `squeeze_ramp_s` (a real gripper's force does too): a full
  // step of force on first contact, before the contact patch has formed, flings light objects
  // held at an edge.
  const double ramp_s = protocol_.squeeze_ramp_s;
  const double ramp = ramp_s > 0.0 ? std::min(1.0, squeeze_steps_ * dt_ / ramp_s) : 1.0;
  for (int side = 0; side < 2; ++side) {
    if (squeezing) {
      closing_motors_[side]->SetImpulseBounds(0.0, 0.0);
      gripper_body_->addJointTorque(PadLink(side), -finger_force_[side] * ramp);
    } else {
      closing_motors_[side]->SetImpulseBounds(-finger_force_[side] * dt_,
                                              finger_force_[side] * dt_);
      closing_motors_[side]->setVelocityTarget(finger_velocity_[side], 1.0);
    }
  }
}

void TrialWorld::LimitFingerMotion() {
  // The drive closes no faster than commanded, never opens (the 2F-85's drive is not
  // backdrivable: a load does not push the fingers apart) and stays in its stroke. Then the
  // mimic: both fingers take one joint position (the mean) and velocity, as the 2F-85's
  // linkage does; without it the two force-driven fingers walk sideways together under any
  // side load. Finally the pads follow the linkage's path: depth is a function of opening.
  btMultiBody* mb = gripper_body_.get();
  std::array<double, 2> limited{};
  for (int side = 0; side < 2; ++side) {
    const double q = mb->getJointPos(PadLink(side));
    const double lowest =
        std::max(min_half_span_, q_previous_[side] + std::min(0.0, finger_velocity_[side]) * dt_);
    limited[side] = std::min(std::max(q, lowest), std::min(q_previous_[side], max_half_span_));
  }
  const double q = 0.5 * (limited[0] + limited[1]);
  const double v = 0.5 * ((limited[0] - q_previous_[0]) + (limited[1] - q_previous_[1])) / dt_;
  const double z = gripper_.DepthForHalfSpan(q);
  bool changed = false;
  for (int side = 0; side < 2; ++side) {
    btMultibodyLink& link = mb->getLink(PadLink(side));
    if (mb->getJointPos(PadLink(side)) != q || link.m_eVector.z() != z) {
      mb->setJointPos(PadLink(side), q);
      link.m_eVector.setZ(z);
      changed = true;
    }
    mb->setJointVel(PadLink(side), v);
    q_previous_[side] = q;
  }
  if (changed) UpdateGripperTransforms();
}

void TrialWorld::Step() {
  ApplyBaseMotion();
  ApplyDrive();
  world_->stepSimulation(dt_, 0, dt_);
  LimitFingerMotion();
}

double TrialWorld::HalfSpan(int side) const { return gripper_body_->getJointPos(PadLink(side)); }
double TrialWorld::HalfSpanVelocity(int side) const {
  return gripper_body_->getJointVel(PadLink(side));
}
double TrialWorld::Depth(int side) const {
  return gripper_body_->getLink(PadLink(side)).m_eVector.z();
}

Eigen::Isometry3d TrialWorld::X_WG() const { return X_WG_now_; }

Eigen::Isometry3d TrialWorld::X_WPad(int side) const {
  return ToEigen(pad_colliders_[side]->getWorldTransform());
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
    const btCollisionObject* other = object_is_a ? m->getBody1() : m->getBody0();
    if (!object_is_a && m->getBody1() != object_body_.get()) continue;
    int pad = -1;
    for (int side = 0; side < 2; ++side) {
      if (other == pad_colliders_[side]) pad = side;
    }
    if (pad < 0) continue;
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
