// Internal: one trial's Bullet world. The floating 2F-85 is a btMultiBody with a scripted base
// (G) and, per side, one prismatic link along the closing axis that carries the pad assembly
// (pad + inner finger), driven by a force-capped motor; after every step the link's pivot is
// moved along the approach axis to the URDF pad path z(x), so the pads stay parallel and
// follow the real linkage. The object is a dynamic rigid body with a compound of convex hulls.
// Everything here is owned by the TrialWorld; nothing is shared between worlds except the
// per-thread cache of polyhedral face lists (identical copies; see trial_world.cpp). See the
// physics README for why each choice was made.
#pragma once

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <vector>

#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/trial.h"

namespace affordbench::physics {

Eigen::Isometry3d ToEigen(const btTransform& X);
btTransform ToBullet(const Eigen::Isometry3d& X);

// A joint motor whose impulse is confined to [lower, upper] per step instead of the stock
// symmetric +-max. The closing drive uses it as a speed governor that may only push outward.
class BoundedJointMotor : public btMultiBodyJointMotor {
 public:
  BoundedJointMotor(btMultiBody* body, int link) : btMultiBodyJointMotor(body, link, 0.0, 0.0) {}
  void SetImpulseBounds(double lower, double upper) {
    lower_ = lower;
    upper_ = upper;
    setMaxAppliedImpulse(std::max(std::abs(lower), std::abs(upper)));
  }
  void createConstraintRows(btMultiBodyConstraintArray& rows, btMultiBodyJacobianData& data,
                            const btContactSolverInfo& info) override {
    const int first = rows.size();
    btMultiBodyJointMotor::createConstraintRows(rows, data, info);
    for (int i = first; i < rows.size(); ++i) {
      rows[i].m_lowerLimit = lower_;
      rows[i].m_upperLimit = upper_;
    }
  }

 private:
  double lower_ = 0.0, upper_ = 0.0;
};

class TrialWorld {
 public:
  // `object` may be null (gripper alone). The object frame O is the world frame W.
  TrialWorld(const GripperModel& gripper, const ObjectAsset* object, const Eigen::Isometry3d& X_WG,
             const ProtocolParams& protocol);
  ~TrialWorld();
  TrialWorld(const TrialWorld&) = delete;
  TrialWorld& operator=(const TrialWorld&) = delete;

  // Deepest penetration (m, >= 0) between the object and any URDF collision box of the open
  // gripper at its spawn pose, from Bullet contact queries; nothing is moved.
  double SpawnPenetration() const;

  // Pose of G at the end of the next step (the kinematic base's velocity follows from it).
  void SetBaseTarget(const Eigen::Isometry3d& X_WG_next);
  // Finger drive, per side (the protocol gives both sides the same command: the mimic):
  // close at `velocity_m_s` along |x| (negative = closing; 0 = hold) with the force cap
  // `force_n`; a finger blocked by the object presses with the cap.
  void CommandFingerVelocity(int side, double velocity_m_s, double force_n);
  // One physics step; first re-targets the approach motors to the pad path.
  void Step();
  // The benchmark baseline: the finger drive (part of the gripper model, so that the same
  // contacts arise) and stepSimulation; no base trajectory, no protocol logic.
  void StepBare() {
    ApplyDrive();
    world_->stepSimulation(dt_, 0, dt_);
    LimitFingerMotion();
  }

  double HalfSpan(int side) const;          // pad-centre |x| in G (joint position)
  double HalfSpanVelocity(int side) const;  // d|x|/dt
  double Depth(int side) const;             // pad-centre z in G (joint position)
  double min_half_span() const { return min_half_span_; }
  Eigen::Isometry3d X_WG() const;
  Eigen::Isometry3d X_WPad(int side) const;  // pad link frame (G axes, origin = pad centre)

  bool has_object() const { return object_body_ != nullptr; }
  Eigen::Isometry3d X_WO() const;  // object frame O in W
  Eigen::Vector3d ObjectLinearVelocity() const;
  Eigen::Vector3d ObjectAngularVelocity() const;
  void SetObjectGravity(double g_m_s2);  // along world -z

  // Pad-object contacts of the last step closer than `touch_distance_m`, in O.
  std::vector<Contact> PadContacts() const;
  std::array<bool, 2> PadsTouching() const;

  double time_step() const { return dt_; }

 private:
  void AddGripper(const Eigen::Isometry3d& X_WG);
  void AddObject(const ObjectAsset& object);
  void ApplyBaseMotion();
  void ApplyDrive();
  void LimitFingerMotion();
  void UpdateGripperTransforms();

  const GripperModel& gripper_;
  const ProtocolParams& protocol_;
  const ObjectAsset* object_ = nullptr;
  double dt_;
  double touch_distance_m_ = 0.0005;
  double min_half_span_ = 0.0, max_half_span_ = 0.0;

  std::unique_ptr<btDefaultCollisionConfiguration> config_;
  std::unique_ptr<btCollisionDispatcher> dispatcher_;
  std::unique_ptr<btBroadphaseInterface> broadphase_;
  std::unique_ptr<btMultiBodyConstraintSolver> solver_;
  std::unique_ptr<btMultiBodyDynamicsWorld> world_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;

  std::unique_ptr<btMultiBody> gripper_body_;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders_;
  std::vector<std::unique_ptr<btMultiBodyConstraint>> constraints_;
  std::array<BoundedJointMotor*, 2> closing_motors_{};
  std::array<double, 2> finger_velocity_{};  // commanded d|x|/dt
  std::array<double, 2> finger_force_{};     // closing force cap (N)
  std::array<double, 2> q_previous_{};       // pad-centre |x| after the last step
  long squeeze_steps_ = 0;                   // consecutive steps with both pads touching
  std::array<btMultiBodyLinkCollider*, 2> pad_colliders_{};

  std::unique_ptr<btRigidBody> object_body_;
  Eigen::Isometry3d X_OB_ = Eigen::Isometry3d::Identity();  // object body (COM) frame in O
  Eigen::Isometry3d X_WG_spawn_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_WG_now_ = Eigen::Isometry3d::Identity();   // base pose on the trajectory
  Eigen::Isometry3d X_WG_next_ = Eigen::Isometry3d::Identity();  // its pose after the next step
};

}  // namespace affordbench::physics
