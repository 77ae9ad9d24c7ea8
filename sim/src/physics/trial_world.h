// Internal: one trial's Bullet world (physics version 2).
//
// The floating 2F-85 is a set of *kinematic* bodies, one per URDF link that has collision boxes,
// placed every step by forward kinematics at the current drive angle theta on top of the
// scripted base pose: every link (pads, inner fingers, knuckles, outer fingers, body, palm)
// collides with the object during the dynamics, both fingers follow one theta (the mimic is
// exact by construction) and the pads follow the URDF's linkage path. The only dynamic body is
// the object. The grip force is regulated outside the solver: the drive closes at the set speed
// until the measured pad normal force reaches the cap, never opens (the 2F-85 is not
// backdrivable), and closes again if the force drops. Pad contacts are compliant (stiffness
// and damping, like the silicone pads), which keeps a squeeze between two kinematic pads
// well-posed. See the physics README for why each choice was made.
//
// Everything here is owned by the TrialWorld; nothing is shared between worlds except the
// per-thread cache of polyhedral face lists (identical copies; see trial_world.cpp).
#pragma once

#include <btBulletDynamicsCommon.h>

#include <Eigen/Geometry>
#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/trial.h"

namespace affordbench::physics {

Eigen::Isometry3d ToEigen(const btTransform& X);
btTransform ToBullet(const Eigen::Isometry3d& X);

class TrialWorld {
 public:
  // `object` may be null (gripper alone). The object frame O is the world frame W at spawn.
  TrialWorld(const GripperModel& gripper, const ObjectAsset* object, const Eigen::Isometry3d& X_WG,
             const ProtocolParams& protocol);
  ~TrialWorld();
  TrialWorld(const TrialWorld&) = delete;
  TrialWorld& operator=(const TrialWorld&) = delete;

  // Deepest penetration (m, >= 0) between the object and any URDF collision box of the open
  // gripper at its spawn pose, from Bullet contact queries; nothing is moved.
  double SpawnPenetration() const;

  // Pose of G at the end of the next step.
  void SetBaseTarget(const Eigen::Isometry3d& X_WG_next);
  // The drive: close at `speed_m_s` per pad (pad-centre |x| per second; 0 = hold) until the
  // grip force (the mean of the two fingers' normal forces on the object) reaches `force_n`.
  // With `may_open` it also opens (at most as fast) to bring an overshoot back to the
  // target; without, it holds (the 2F-85 is not backdrivable).
  void CommandDrive(double speed_m_s, double force_n, bool may_open);
  // Drive straight to a pad-centre half span (no force limit), at most `speed_m_s` per step
  // (diagnostics: the gripper alone).
  void CommandHalfSpan(double half_span_m, double speed_m_s);
  // One physics step.
  void Step();
  // The benchmark baseline: the same drive law and stepSimulation, no base trajectory.
  void StepBare();

  double theta() const { return theta_; }
  double HalfSpan() const { return half_span_; }  // pad-centre |x| in G (both sides equal)
  double HalfSpanVelocity() const {               // d|x|/dt over the last step (< 0 closing)
    return (half_span_ - half_span_previous_) / dt_;
  }
  double Depth() const { return gripper_.DepthForHalfSpan(half_span_); }  // pad-centre z in G
  double min_half_span() const { return min_half_span_; }
  // Normal force of each finger (every link of that side: pad assembly, knuckles, outer
  // finger) on the object over the last step (N), and their mean: the drive's feedback.
  double GripForce() const { return 0.5 * (finger_force_[0] + finger_force_[1]); }
  double FingerForce(int side) const { return finger_force_[side]; }
  Eigen::Isometry3d X_WG() const { return X_WG_now_; }
  Eigen::Isometry3d X_WPad(int side) const;  // pad frame (G axes, origin = pad-box centre)

  bool has_object() const { return object_body_ != nullptr; }
  Eigen::Isometry3d X_WO() const;  // object frame O in W
  Eigen::Vector3d ObjectLinearVelocity() const;
  Eigen::Vector3d ObjectAngularVelocity() const;
  void SetObjectGravity(double g_m_s2);  // along world -z
  // An external force on the object (world frame, N) at the point p_W, applied through the
  // next Step() only (Bullet clears forces after each step).
  void ApplyObjectForce(const Eigen::Vector3d& f_W, const Eigen::Vector3d& p_W);
  // The smallest distance (m) from any of the points (world frame) to any gripper box at the
  // current pose and drive angle; 0 for a point inside a box.
  double GripperDistance(const std::vector<Eigen::Vector3d>& points_W) const;

  // Pad-object contacts of the last step closer than `touch_distance_m`, in O.
  std::vector<Contact> PadContacts() const;
  std::array<bool, 2> PadsTouching() const;

  double time_step() const { return dt_; }

 private:
  struct LinkBody {
    std::string link;
    int link_index = 0;  // in GripperModel::links()
    int side = -1;     // finger (0 left, 1 right) the link belongs to; -1 = base (body, palm)
    bool pad = false;  // part of the pad assembly: its contacts are the reported pad contacts
    std::unique_ptr<btCompoundShape> shape;
    std::unique_ptr<btRigidBody> body;
  };
  void AddGripper();
  void AddObject(const ObjectAsset& object);
  void PlaceGripper(const Eigen::Isometry3d& X_WG, double theta);
  void UpdateDrive();
  void MeasureFingerForces();
  // The finger side of a collision object (-1: base or not a gripper link), and whether it
  // is part of a pad assembly.
  int SideOf(const btCollisionObject* body, bool* pad) const;

  const GripperModel& gripper_;
  const ProtocolParams& protocol_;
  double dt_;
  double touch_distance_m_ = 0.0005;
  double contact_stiffness_ = 0.0, contact_damping_ = 0.0;  // per contact point
  double min_half_span_ = 0.0, max_half_span_ = 0.0;

  std::unique_ptr<btDefaultCollisionConfiguration> config_;
  std::unique_ptr<btCollisionDispatcher> dispatcher_;
  std::unique_ptr<btBroadphaseInterface> broadphase_;
  std::unique_ptr<btConstraintSolver> solver_;
  std::unique_ptr<btDiscreteDynamicsWorld> world_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<LinkBody> links_;

  // Drive state: theta and the commands.
  double theta_ = 0.0;
  double half_span_ = 0.0, half_span_previous_ = 0.0;
  std::vector<Eigen::Isometry3d> X_GL_;  // scratch: link poses in G
  double drive_speed_ = 0.0;             // commanded closing speed per pad (m/s, >= 0)
  double drive_force_ = 0.0;             // grip force target (N)
  double target_half_span_ = -1.0;       // CommandHalfSpan target, < 0 when force-driven
  long squeeze_steps_ = 0;               // consecutive steps with both pads touching
  double drive_gain_ = 0.0;        // closure per newton of force error, m/N (adaptive)
  double last_force_error_ = 0.0;  // target - grip force at the last drive update, N
  std::array<double, 2> finger_force_{};
  std::array<bool, 2> finger_touching_{};
  std::array<int, 2> finger_contacts_{};  // touching contact points per side, this step
  bool drive_may_open_ = false;

  std::unique_ptr<btRigidBody> object_body_;
  Eigen::Isometry3d X_OB_ = Eigen::Isometry3d::Identity();  // object body (COM) frame in O
  Eigen::Isometry3d X_WG_spawn_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_WG_now_ = Eigen::Isometry3d::Identity();   // base pose on the trajectory
  Eigen::Isometry3d X_WG_next_ = Eigen::Isometry3d::Identity();  // its pose after the next step
};

}  // namespace affordbench::physics
