// The grasp trial: a floating Robotiq 2F-85 and one object in a Bullet world, run through a
// protocol (default shake-v2, docs/design.md §4). Inputs are immutable and shared; each call builds
// its own world, so trials run in parallel threads and are deterministic.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "affordbench/core/contact.h"
#include "affordbench/sim/object.h"

namespace YAML {
class Node;
}

namespace affordbench {

class GripperModel;  // gripper.h

// The version of the Bullet realisation (gripper, contacts, solver) that turns a protocol into
// verdicts. Stored with every run: verdicts of different physics versions are not comparable.
//   1: force-driven prismatic fingers on a multibody (superseded).
//   2: kinematic gripper links on the URDF linkage, compliant contacts relative to the object's
//      mass, friction anchors, force-regulated drive (sim/src/physics/README.md).
//   3: version 2 with the adaptive-gain grip-force drive (version 2's secant drive could stall
//      at 0 N and let the lift load the contacts beyond the protocol's force).
constexpr int kPhysicsVersion = 3;

// The functional test run after a held grasp (protocol extension `function-v1`, off unless
// enabled; physics README "Functional test"). Each affordance word maps to one kind
// (FunctionKindOf); every parameter is a YAML key of the protocol's `function:` block.
struct FunctionProtocol {
  std::string name = "function-v1";
  bool enabled = false;
  // Region points closer than this to any gripper box obstruct the function (pour, contain).
  double opening_clearance_m = 0.005;
  // cut / stab: the blade region must stay this far from every gripper box.
  double blade_clearance_m = 0.010;
  // pour: tilt about the horizontal axis that turns the region away from the grasp, through
  // the pads' centre, to this angle over the tilt time, then hold.
  double pour_tilt_rad = 2.0943951023931953;  // 120 degrees
  double pour_tilt_s = 0.6;
  double pour_hold_s = 1.0;
  // contain: a Hann-windowed horizontal shake of this peak acceleration, upright.
  double contain_acceleration_m_s2 = 5.0;
  double contain_frequency_hz = 2.0;
  int contain_cycles = 2;
  // cut / stab: a task force at the region's centroid (cut: across the blade, pushing it up;
  // stab: along the blade towards the grasp), ramped up and held. Small because the
  // procedural knives weigh about 5 g at the default density: 1 N already drops them in
  // Bullet while a 50 g knife holds 3 N (physics README, open problems).
  double task_force_n = 0.3;
  double task_force_s = 0.5;
  // pound: a force pulse at the head region's centroid along the head's long axis.
  double pound_force_n = 2.0;
  double pound_duration_s = 0.02;
  double settle_after_s = 0.2;  // still, after the task, before the held check
};

// Every parameter of the protocol, with the documented defaults (physics README). The YAML
// keys are the member names. Timeline: spawn check, close (gravity off), settle, record
// contacts, gravity on, lift, shake along the approach, shake about the closing axis, hold,
// record contacts, decide. The defaults are `shake-v2`; ShakeV1() gives the superseded
// `shake-v1` values (a protocol block naming it starts from those).
struct ProtocolParams {
  std::string name = "shake-v2";
  double time_step_s = 0.0008;
  int solver_iterations = 40;
  double gravity_m_s2 = 9.81;  // world -z; applies to the object
  double friction = 1.0;       // pad-object Coulomb friction (pads carry 1.0)
  double spawn_penetration_tolerance_m = 0.001;
  double close_speed_m_s = 0.1;  // per finger, along the closing axis
  double close_force_n = 80.0;   // grip force per finger (the drive's target)
  double close_timeout_s = 1.0;
  double stall_speed_m_s = 0.004;  // the fingers closing slower than this are stalled ...
  double stall_time_s = 0.04;      // ... for this long ends the close
  double squeeze_ramp_s = 0.05;    // grip force rises 0 -> target over this once both pads touch
  double settle_s = 0.1;
  double lift_height_m = 0.10;  // along world +z
  double lift_duration_s = 0.4;
  double shake_translation_m = 0.03;  // amplitude along the approach axis
  double shake_rotation_rad = 0.5;    // amplitude about the closing axis through the pads
  double shake_frequency_hz = 4.0;
  int shake_cycles = 2;                     // per axis, Hann-windowed
  double hold_s = 0.1;                      // still, before the final contacts are read
  double success_max_translation_m = 0.02;  // object motion relative to G during disturbance
  double success_max_rotation_rad = 0.35;
  double unstable_speed_m_s = 20.0;  // object faster than this: `unstable`
  // Contact compliance of the gripper's surfaces, per contact point (Bullet's implicit
  // spring-damper contact): the stiffness is the object's mass / (regularization * dt^2),
  // capped at the pads' physical stiffness, so every object's squeeze is equally well
  // conditioned for the solver; damping as a ratio of critical for the object's mass.
  double contact_stiffness_n_m = 1e5;  // cap (silicone pad)
  double contact_regularization = 0.02;
  double contact_damping_ratio = 5.0;
  // The pads' torsional friction coefficient (m: largest torque about the contact normal per
  // newton of normal force); 0 = none beyond what the contact patch's points give.
  double torsional_friction_m = 0.0;
  FunctionProtocol function;  // the functional test (off by default)

  // The superseded shake-v1 values (physics version 1's time step and solver, the weaker
  // rotation shake it could run).
  static ProtocolParams ShakeV1();
};

// Parses a protocol block (YAML mapping); unknown keys, wrong types and out-of-range values
// throw InputError naming `source` and the key path (`key_prefix`.key). Missing keys keep
// their defaults.
ProtocolParams ParseProtocol(const YAML::Node& node, const std::string& source,
                             const std::string& key_prefix = "protocol");
// A protocol file: either the mapping itself or a mapping with one `protocol:` block.
// Malformed YAML throws InputError naming the file and line.
ProtocolParams LoadProtocolFile(const std::string& path);
// The parameters as a YAML mapping text (every key), for records and --help.
std::string ProtocolToYaml(const ProtocolParams& protocol);

enum class Outcome { kSuccess, kSlipped, kEmpty, kCollisionAtSpawn, kUnstable };
const char* OutcomeName(Outcome outcome);  // "success", "slipped", "empty", ...

// One pad contact: the same type the store and the datasets record (core/contact.h).
using Contact = PadContact;

// What the functional test exercises for an affordance word (one table: FunctionKindOf).
//   kGraspType: the word is a grasp (grasp, wrap grasp, open, ...): no extra test, functional
//               success is affordance-consistent success.
//   kUnknown:   a word the table does not know: reported as not tested, never guessed.
enum class FunctionKind { kGraspType, kUnknown, kPour, kContain, kCut, kStab, kPound };
FunctionKind FunctionKindOf(const std::string& affordance);
const char* FunctionKindName(FunctionKind kind);  // "grasp-type", "unknown", "pour", ...

enum class FunctionalOutcome { kNotTested, kPass, kFailDropped, kFailObstructed };
const char* FunctionalOutcomeName(FunctionalOutcome outcome);  // "not_tested", "pass", ...
// The inverse; throws InputError naming `source` for other text.
FunctionalOutcome ParseFunctionalOutcome(const std::string& text, const std::string& source);

// The input of the functional test: the kind and the points of the word's region (the ground
// truth: the rim for pour, the blade for cut) in the object frame O.
struct FunctionTask {
  FunctionKind kind = FunctionKind::kUnknown;
  std::vector<Eigen::Vector3d> region_points_O;
};

struct TrialResult {
  Outcome outcome = Outcome::kEmpty;
  double spawn_penetration_m = 0.0;    // deepest gripper-object penetration at spawn
  double opening_after_close_m = 0.0;  // pad face gap after the close settles
  std::vector<Contact> contacts_after_close;
  std::vector<Contact> contacts_final;  // after lift + shake
  double object_translation_m = 0.0;    // object motion relative to G during disturbance
  double object_rotation_rad = 0.0;
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  long steps = 0;
  // The functional test (run only when enabled, the grasp held and the kind has a test):
  // its outcome, and the smallest distance between the region's points and the gripper's
  // boxes (m; NaN when not measured).
  FunctionalOutcome functional_outcome = FunctionalOutcome::kNotTested;
  double function_clearance_m = std::numeric_limits<double>::quiet_NaN();
};

// The disturbance timeline, shared by every engine that runs the protocol (Bullet here, the
// MuJoCo referee of `affordbench crosscheck`): the pose of G at time t (s) after the
// disturbance begins, for a trial that closed at X_WG0 with the tool centre point p_GT (in G,
// the mean pad centre after the close). Lift along world +z (cosine profile), then a
// Hann-windowed shake along G's approach axis, then one about G's closing axis (x) through
// p_GT, then hold. DisturbanceDuration is the whole timeline's length (s).
Eigen::Isometry3d DisturbedBasePose(const ProtocolParams& protocol, const Eigen::Isometry3d& X_WG0,
                                    const Eigen::Vector3d& p_GT, double t);
double DisturbanceDuration(const ProtocolParams& protocol);

// The protocol's verdict once the disturbance is over: success when both pads touch and the
// object moved less than both thresholds relative to G; otherwise slipped.
Outcome DecideHeldOutcome(const ProtocolParams& protocol, bool left_pad_touching,
                          bool right_pad_touching, double object_translation_m,
                          double object_rotation_rad);

// Runs one trial of `object` at pose X_OG (gripper base G in object frame O). Thread-safe:
// builds its own Bullet world; same inputs give a bit-identical result.
TrialResult RunTrial(const GripperModel& gripper, const ObjectAsset& object,
                     const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol);

// The state after every step, for diagnosing a trial (`affordbench trial --trace`).
enum class TrialPhase { kClose, kSettle, kDisturb, kFunction };
struct TrialTraceRow {
  double t_s = 0.0;  // simulated time at the end of the step
  TrialPhase phase = TrialPhase::kClose;
  double half_span_m = 0.0;                         // pad-centre |x| in G
  std::array<double, 2> finger_force_n{};           // normal force of each finger on the object
  Eigen::Vector3d p_GCm = Eigen::Vector3d::Zero();  // object centre of mass, G frame
  Eigen::Vector3d v_WCm = Eigen::Vector3d::Zero();  // its velocity, world frame
  Eigen::Vector3d w_WO = Eigen::Vector3d::Zero();   // object angular velocity, world frame
  int contacts = 0;                                 // pad-object contact points
};
// The same trial, recording a row per step into `trace` (may be null).
TrialResult RunTrial(const GripperModel& gripper, const ObjectAsset& object,
                     const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol,
                     std::vector<TrialTraceRow>* trace);
// The same trial followed, when `protocol.function.enabled`, the grasp held and `function`
// (may be null) names a testable kind with region points, by the functional test.
TrialResult RunTrial(const GripperModel& gripper, const ObjectAsset& object,
                     const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol,
                     std::vector<TrialTraceRow>* trace, const FunctionTask* function);

// A solid box centred on O with edges along O's axes (full sizes in m), one convex part and
// analytic mass properties: the benchmark object and a test fixture.
ObjectAsset BoxObject(const Eigen::Vector3d& size_m, double density_kg_m3 = 150.0);

// --- Diagnostics and benchmark baselines (same Bullet realisation as RunTrial) ---

// The simulated gripper alone (no object): the fingers are driven by their motors (at the
// protocol's speed and force cap) to drive angle `theta`, then held; the pad-box centres are
// read back from Bullet's link transforms, in G.
struct SimulatedPads {
  Eigen::Vector3d p_G_left = Eigen::Vector3d::Zero();
  Eigen::Vector3d p_G_right = Eigen::Vector3d::Zero();
  double opening_m = 0.0;  // gap between the pad inner faces along x
  double depth_m = 0.0;    // mean pad-centre z
};
SimulatedPads DriveSimulatedGripper(const GripperModel& gripper, double theta,
                                    const ProtocolParams& protocol);

// CPU time consumed so far by the calling thread (s), for benchmarks.
double ThreadCpuSeconds();

// The bare stepping cost of a trial's scene: builds the same world (same bodies, shapes and
// solver settings), commands the fingers closed once, and calls stepSimulation `steps` times
// with no protocol logic (no spawn check, trajectory, stall test or contact read-out).
// Returns the CPU time of the calling thread spent in the stepping loop alone (s): on a
// loaded machine wall time mostly measures the other processes.
double RunBareStepping(const GripperModel& gripper, const ObjectAsset& object,
                       const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol, long steps);

}  // namespace affordbench
