// The shake-v2 trial: spawn check, close, settle, contacts, lift, shake, hold, decide.
#include "affordbench/sim/trial.h"

#include <time.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <functional>

#include "affordbench/core/error.h"
#include "affordbench/sim/gripper.h"
#include "trial_world.h"

namespace affordbench {
namespace {

using physics::TrialWorld;
constexpr double kPi = 3.14159265358979323846;
// An object further than this from G has been flung away; angular speeds above this are
// numerical blow-ups, not physics.
constexpr double kUnstableAngularSpeed = 500.0;

double Elapsed(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// 0 -> 1 with zero velocity at both ends.
double SmoothStep(double u) {
  u = std::min(1.0, std::max(0.0, u));
  return 0.5 - 0.5 * std::cos(kPi * u);
}

// A Hann-windowed sine: `cycles` periods, zero displacement and velocity at both ends.
double WindowedSine(double t, double frequency_hz, int cycles) {
  const double duration = cycles / frequency_hz;
  if (t <= 0.0 || t >= duration) return 0.0;
  const double window = std::sin(kPi * t / duration);
  return std::sin(2.0 * kPi * frequency_hz * t) * window * window;
}

double RotationAngle(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle(); }

bool Unstable(const TrialWorld& world, const ProtocolParams& protocol) {
  const Eigen::Vector3d p = world.X_WO().translation();
  const Eigen::Vector3d v = world.ObjectLinearVelocity();
  const Eigen::Vector3d w = world.ObjectAngularVelocity();
  if (!p.allFinite() || !v.allFinite() || !w.allFinite()) return true;
  if (v.norm() > protocol.unstable_speed_m_s || w.norm() > kUnstableAngularSpeed) return true;
  return false;
}

// Rotation by `angle` about the world-frame line through p_W along unit `axis`.
Eigen::Isometry3d RotationAboutLine(const Eigen::Vector3d& p_W, const Eigen::Vector3d& axis,
                                    double angle) {
  return Eigen::Translation3d(p_W) * Eigen::AngleAxisd(angle, axis) * Eigen::Translation3d(-p_W);
}

// The region's centroid and principal axes in O (columns by decreasing spread).
void RegionFrame(const std::vector<Eigen::Vector3d>& points_O, Eigen::Vector3d* centroid_O,
                 Eigen::Matrix3d* axes_O) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points_O) mean += p;
  mean /= static_cast<double>(points_O.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points_O) covariance += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  *centroid_O = mean;
  axes_O->col(0) = solver.eigenvectors().col(2);
  axes_O->col(1) = solver.eigenvectors().col(1);
  axes_O->col(2) = solver.eigenvectors().col(0);
}

// function-v1 after a held grasp (physics README, "Functional test"). `step` advances the
// world one step and returns false on a numerical blow-up.
FunctionalOutcome RunFunctionTest(TrialWorld& world, const ObjectAsset& object,
                                  const ProtocolParams& protocol, const FunctionTask& task,
                                  const std::function<bool()>& step, double* clearance_m) {
  const FunctionProtocol& f = protocol.function;
  const double dt = protocol.time_step_s;
  std::vector<Eigen::Vector3d> region_W;
  region_W.reserve(task.region_points_O.size());
  const Eigen::Isometry3d X_WO0 = world.X_WO();
  for (const Eigen::Vector3d& p_O : task.region_points_O) region_W.push_back(X_WO0 * p_O);
  *clearance_m = world.GripperDistance(region_W);
  const bool opening = task.kind == FunctionKind::kPour || task.kind == FunctionKind::kContain;
  const bool blade = task.kind == FunctionKind::kCut || task.kind == FunctionKind::kStab;
  if ((opening && *clearance_m < f.opening_clearance_m) ||
      (blade && *clearance_m < f.blade_clearance_m)) {
    return FunctionalOutcome::kFailObstructed;
  }

  const Eigen::Isometry3d X_WG0 = world.X_WG();
  const Eigen::Isometry3d X_GO_start = X_WG0.inverse() * X_WO0;
  const Eigen::Vector3d p_WT = X_WG0 * Eigen::Vector3d(0.0, 0.0, world.Depth());
  Eigen::Vector3d centroid_O;
  Eigen::Matrix3d axes_O;
  RegionFrame(task.region_points_O, &centroid_O, &axes_O);
  const Eigen::Vector3d centroid_W0 = X_WO0 * centroid_O;
  auto run_for = [&](double duration_s, const std::function<void(double)>& each) {
    const long steps = static_cast<long>(std::llround(duration_s / dt));
    for (long i = 1; i <= steps; ++i) {
      each(i * dt);
      if (!step()) return false;
    }
    return true;
  };
  bool stable = true;
  switch (task.kind) {
    case FunctionKind::kPour: {
      // About the horizontal axis that tips the region away from the grasp, through the
      // pads' centre: a mug held by its handle pours over the far rim.
      Eigen::Vector3d away = centroid_W0 - p_WT;
      away.z() = 0.0;
      if (away.norm() < 1e-3) away = X_WG0.linear().col(0);
      away.z() = 0.0;
      if (away.norm() < 1e-6) away = Eigen::Vector3d::UnitX();
      const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ().cross(away.normalized()).normalized();
      stable = run_for(f.pour_tilt_s, [&](double t) {
        const double angle = f.pour_tilt_rad * SmoothStep(t / f.pour_tilt_s);
        world.SetBaseTarget(RotationAboutLine(p_WT, axis, angle) * X_WG0);
      });
      const Eigen::Isometry3d X_WG_tilted = world.X_WG();
      stable = stable && run_for(f.pour_hold_s, [&](double) { world.SetBaseTarget(X_WG_tilted); });
      break;
    }
    case FunctionKind::kContain: {
      // Along world x, upright: displacement amplitude a / (2 pi f)^2 gives peak acceleration a.
      const double w = 2.0 * kPi * f.contain_frequency_hz;
      const double amplitude = f.contain_acceleration_m_s2 / (w * w);
      stable = run_for(f.contain_cycles / f.contain_frequency_hz, [&](double t) {
        const double x = amplitude * WindowedSine(t, f.contain_frequency_hz, f.contain_cycles);
        world.SetBaseTarget(Eigen::Translation3d(x, 0.0, 0.0) * X_WG0);
      });
      break;
    }
    case FunctionKind::kCut:
    case FunctionKind::kStab:
    case FunctionKind::kPound: {
      // Directions fixed in O at the start. cut: across the blade (its middle axis), pushing
      // it up as the material does under a downward cut; stab: along the blade towards the
      // grasp; pound: along the head's long axis, pushing it up as a nail does.
      Eigen::Vector3d direction_O = task.kind == FunctionKind::kCut ? axes_O.col(1) : axes_O.col(0);
      const Eigen::Vector3d direction_W = X_WO0.linear() * direction_O;
      const bool flip = task.kind == FunctionKind::kStab ? direction_W.dot(p_WT - centroid_W0) < 0.0
                                                         : direction_W.z() < 0.0;
      if (flip) direction_O = -direction_O;
      const bool pound = task.kind == FunctionKind::kPound;
      const double duration = pound ? f.pound_duration_s : f.task_force_s;
      const double magnitude = pound ? f.pound_force_n : f.task_force_n;
      stable = run_for(duration, [&](double t) {
        // The task force ramps over its first fifth (a pound is a flat pulse).
        const double ramp = pound ? 1.0 : SmoothStep(t / (0.2 * duration));
        const Eigen::Isometry3d X_WO = world.X_WO();
        world.ApplyObjectForce(X_WO.linear() * direction_O * (magnitude * ramp), X_WO * centroid_O);
      });
      break;
    }
    default:
      return FunctionalOutcome::kNotTested;
  }
  const Eigen::Isometry3d X_WG_end = world.X_WG();
  stable = stable && run_for(f.settle_after_s, [&](double) { world.SetBaseTarget(X_WG_end); });
  // A blow-up during the function is counted as a drop: the grasp did not carry the task.
  if (!stable) return FunctionalOutcome::kFailDropped;
  const Eigen::Isometry3d X_GO_end = world.X_WG().inverse() * world.X_WO();
  const double translation = (X_GO_end * object.p_OCm - X_GO_start * object.p_OCm).norm();
  const double rotation = RotationAngle(X_GO_start.linear().transpose() * X_GO_end.linear());
  const std::array<bool, 2> holding = world.PadsTouching();
  return DecideHeldOutcome(protocol, holding[0], holding[1], translation, rotation) ==
                 Outcome::kSuccess
             ? FunctionalOutcome::kPass
             : FunctionalOutcome::kFailDropped;
}

}  // namespace

FunctionKind FunctionKindOf(const std::string& affordance) {
  // The one table of functional tests (physics README). Grasp-type words need no test.
  static const std::pair<const char*, FunctionKind> kTable[] = {
      {"pour", FunctionKind::kPour},
      {"pour out", FunctionKind::kPour},
      {"contain", FunctionKind::kContain},
      {"store", FunctionKind::kContain},
      {"cut", FunctionKind::kCut},
      {"slice", FunctionKind::kCut},
      {"stab", FunctionKind::kStab},
      {"pound", FunctionKind::kPound},
      {"strike", FunctionKind::kPound},
      {"grasp", FunctionKind::kGraspType},
      {"grip", FunctionKind::kGraspType},
      {"wrap grasp", FunctionKind::kGraspType},
      {"open", FunctionKind::kGraspType},
      {"hold the handle", FunctionKind::kGraspType},
      {"lift", FunctionKind::kGraspType},
      {"hold", FunctionKind::kGraspType},
      {"grasp to cut", FunctionKind::kGraspType},
  };
  for (const auto& [word, kind] : kTable) {
    if (affordance == word) return kind;
  }
  return FunctionKind::kUnknown;
}

const char* FunctionKindName(FunctionKind kind) {
  switch (kind) {
    case FunctionKind::kGraspType:
      return "grasp-type";
    case FunctionKind::kUnknown:
      return "unknown";
    case FunctionKind::kPour:
      return "pour";
    case FunctionKind::kContain:
      return "contain";
    case FunctionKind::kCut:
      return "cut";
    case FunctionKind::kStab:
      return "stab";
    case FunctionKind::kPound:
      return "pound";
  }
  return "unknown";
}

const char* FunctionalOutcomeName(FunctionalOutcome outcome) {
  switch (outcome) {
    case FunctionalOutcome::kNotTested:
      return "not_tested";
    case FunctionalOutcome::kPass:
      return "pass";
    case FunctionalOutcome::kFailDropped:
      return "fail_dropped";
    case FunctionalOutcome::kFailObstructed:
      return "fail_obstructed";
  }
  return "not_tested";
}

FunctionalOutcome ParseFunctionalOutcome(const std::string& text, const std::string& source) {
  for (FunctionalOutcome o :
       {FunctionalOutcome::kNotTested, FunctionalOutcome::kPass, FunctionalOutcome::kFailDropped,
        FunctionalOutcome::kFailObstructed}) {
    if (text == FunctionalOutcomeName(o)) return o;
  }
  throw InputError(source, "functional_outcome",
                   "'" + text +
                       "' is not a functional outcome; expected not_tested, pass, "
                       "fail_dropped or fail_obstructed");
}

TrialResult RunTrial(const GripperModel& gripper, const ObjectAsset& object,
                     const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol) {
  return RunTrial(gripper, object, X_OG, protocol, nullptr, nullptr);
}

TrialResult RunTrial(const GripperModel& gripper, const ObjectAsset& object,
                     const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol,
                     std::vector<TrialTraceRow>* trace) {
  return RunTrial(gripper, object, X_OG, protocol, trace, nullptr);
}

TrialResult RunTrial(const GripperModel& gripper, const ObjectAsset& object,
                     const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol,
                     std::vector<TrialTraceRow>* trace, const FunctionTask* function) {
  const auto start = std::chrono::steady_clock::now();
  TrialResult result;
  // The object sits at the world origin: W = O at spawn.
  const Eigen::Isometry3d X_WG0 = X_OG;
  TrialWorld world(gripper, &object, X_WG0, protocol);
  const double dt = protocol.time_step_s;
  auto finish = [&](Outcome outcome) {
    result.outcome = outcome;
    result.sim_time_s = result.steps * dt;
    result.wall_time_s = Elapsed(start);
    return result;
  };
  TrialPhase phase = TrialPhase::kClose;
  auto step = [&]() {
    world.Step();
    ++result.steps;
    if (trace) {
      TrialTraceRow row;
      row.t_s = result.steps * dt;
      row.phase = phase;
      row.half_span_m = world.HalfSpan();
      row.finger_force_n = {world.FingerForce(0), world.FingerForce(1)};
      const Eigen::Isometry3d X_GW = world.X_WG().inverse();
      row.p_GCm = X_GW * world.X_WO() * object.p_OCm;
      row.v_WCm = world.ObjectLinearVelocity();
      row.w_WO = world.ObjectAngularVelocity();
      row.contacts = static_cast<int>(world.PadContacts().size());
      trace->push_back(row);
    }
    return !Unstable(world, protocol);
  };

  // 1. Spawn check, before any step: never let the solver push the bodies apart.
  result.spawn_penetration_m = world.SpawnPenetration();
  if (result.spawn_penetration_m > protocol.spawn_penetration_tolerance_m) {
    return finish(Outcome::kCollisionAtSpawn);
  }

  // 2. Close, gravity off: one drive for both fingers (the mimic), force-regulated.
  world.CommandDrive(protocol.close_speed_m_s, protocol.close_force_n, /*may_open=*/true);
  const long close_steps = static_cast<long>(std::ceil(protocol.close_timeout_s / dt));
  const long stall_steps = std::max(1L, static_cast<long>(std::ceil(protocol.stall_time_s / dt)));
  long stalled_for = 0;
  for (long i = 0; i < close_steps; ++i) {
    if (!step()) return finish(Outcome::kUnstable);
    const bool at_limit = world.HalfSpan() <= world.min_half_span() + 1e-4;
    const bool stalled = at_limit || std::abs(world.HalfSpanVelocity()) < protocol.stall_speed_m_s;
    stalled_for = stalled ? stalled_for + 1 : 0;
    if (stalled_for >= stall_steps) break;
  }
  phase = TrialPhase::kSettle;
  const long settle_steps = static_cast<long>(std::llround(protocol.settle_s / dt));
  for (long i = 0; i < settle_steps; ++i) {
    if (!step()) return finish(Outcome::kUnstable);
  }
  result.opening_after_close_m = 2.0 * world.HalfSpan() - gripper.pad_size_m().x();
  result.contacts_after_close = world.PadContacts();
  const std::array<bool, 2> touching = world.PadsTouching();
  if (!touching[0] && !touching[1]) return finish(Outcome::kEmpty);

  // Through the disturbance the drive holds its position at the grip force and closes further
  // (at the set speed) when the object gives way, as the real 2F-85 does after object
  // detection; it never opens (not backdrivable).
  world.CommandDrive(protocol.close_speed_m_s, protocol.close_force_n, /*may_open=*/false);
  // 3. Disturb, gravity on: lift along world +z, shake along the approach, then about the
  //    closing axis through the pad centres.
  world.SetObjectGravity(protocol.gravity_m_s2);
  phase = TrialPhase::kDisturb;
  const Eigen::Isometry3d X_GO_start = world.X_WG().inverse() * world.X_WO();
  const Eigen::Vector3d p_GT(0.0, 0.0, world.Depth());
  const long disturb_steps = static_cast<long>(std::llround(DisturbanceDuration(protocol) / dt));
  long t_index = 0;  // steps since the disturbance began
  for (long i = 0; i < disturb_steps; ++i) {
    ++t_index;
    world.SetBaseTarget(DisturbedBasePose(protocol, X_WG0, p_GT, t_index * dt));
    if (!step()) return finish(Outcome::kUnstable);
  }

  // 4. Decide.
  result.contacts_final = world.PadContacts();
  const Eigen::Isometry3d X_GO_end = world.X_WG().inverse() * world.X_WO();
  const Eigen::Vector3d p_G_start = X_GO_start * object.p_OCm;
  const Eigen::Vector3d p_G_end = X_GO_end * object.p_OCm;
  result.object_translation_m = (p_G_end - p_G_start).norm();
  result.object_rotation_rad = RotationAngle(X_GO_start.linear().transpose() * X_GO_end.linear());
  const std::array<bool, 2> holding = world.PadsTouching();
  const Outcome held = DecideHeldOutcome(protocol, holding[0], holding[1],
                                         result.object_translation_m, result.object_rotation_rad);

  // 5. The functional test (function-v1), on a grasp that held; the verdict above stands.
  const bool testable = function && !function->region_points_O.empty() &&
                        function->kind != FunctionKind::kGraspType &&
                        function->kind != FunctionKind::kUnknown;
  if (protocol.function.enabled && held == Outcome::kSuccess && testable) {
    phase = TrialPhase::kFunction;
    result.functional_outcome =
        RunFunctionTest(world, object, protocol, *function, step, &result.function_clearance_m);
  }
  return finish(held);
}

Eigen::Isometry3d DisturbedBasePose(const ProtocolParams& protocol, const Eigen::Isometry3d& X_WG0,
                                    const Eigen::Vector3d& p_GT, double t) {
  Eigen::Isometry3d X_WG = X_WG0;
  double s = t;
  const double lift = protocol.lift_duration_s > 0.0 ? SmoothStep(s / protocol.lift_duration_s)
                                                     : (s >= 0.0 ? 1.0 : 0.0);
  X_WG.pretranslate(Eigen::Vector3d(0, 0, protocol.lift_height_m * lift));
  s -= protocol.lift_duration_s;
  const double shake_duration = protocol.shake_cycles / protocol.shake_frequency_hz;
  const double d = protocol.shake_translation_m *
                   WindowedSine(s, protocol.shake_frequency_hz, protocol.shake_cycles);
  X_WG.translate(Eigen::Vector3d(0, 0, d));  // along G's approach axis
  s -= shake_duration;
  const double phi = protocol.shake_rotation_rad *
                     WindowedSine(s, protocol.shake_frequency_hz, protocol.shake_cycles);
  return X_WG * Eigen::Translation3d(p_GT) * Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitX()) *
         Eigen::Translation3d(-p_GT);
}

double DisturbanceDuration(const ProtocolParams& protocol) {
  return protocol.lift_duration_s + 2.0 * protocol.shake_cycles / protocol.shake_frequency_hz +
         protocol.hold_s;
}

Outcome DecideHeldOutcome(const ProtocolParams& protocol, bool left_pad_touching,
                          bool right_pad_touching, double object_translation_m,
                          double object_rotation_rad) {
  const bool success = left_pad_touching && right_pad_touching &&
                       object_translation_m < protocol.success_max_translation_m &&
                       object_rotation_rad < protocol.success_max_rotation_rad;
  return success ? Outcome::kSuccess : Outcome::kSlipped;
}

ObjectAsset BoxObject(const Eigen::Vector3d& size_m, double density_kg_m3) {
  ObjectAsset a;
  a.name = "box";
  ConvexPart part;
  const Eigen::Vector3d h = 0.5 * size_m;
  for (int i = 0; i < 8; ++i) {
    part.hull_vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                                    (i & 4) ? h.z() : -h.z());
  }
  a.parts.push_back(part);
  a.density_kg_m3 = density_kg_m3;
  a.volume_m3 = size_m.prod();
  a.mass_kg = density_kg_m3 * a.volume_m3;
  const Eigen::Vector3d sq = size_m.cwiseProduct(size_m);
  a.I_Cm_O = (a.mass_kg / 12.0 * Eigen::Vector3d(sq.y() + sq.z(), sq.x() + sq.z(), sq.x() + sq.y()))
                 .asDiagonal();
  a.bounds_O = Eigen::AlignedBox3d(-h, h);
  return a;
}

SimulatedPads DriveSimulatedGripper(const GripperModel& gripper, double theta,
                                    const ProtocolParams& protocol) {
  const Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  TrialWorld world(gripper, nullptr, X_WG, protocol);
  const double target = gripper.PadCentreHalfSpan(theta);
  const double dt = protocol.time_step_s;
  const long max_steps = static_cast<long>(std::ceil(2.0 / dt));
  const long hold_steps = static_cast<long>(std::ceil(0.1 / dt));
  world.CommandHalfSpan(target, protocol.close_speed_m_s);
  long held = 0;
  for (long i = 0; i < max_steps && held < hold_steps; ++i) {
    world.Step();
    held = std::abs(target - world.HalfSpan()) < 1e-5 ? held + 1 : 0;
  }
  SimulatedPads pads;
  const Eigen::Isometry3d X_GW = world.X_WG().inverse();
  pads.p_G_left = X_GW * world.X_WPad(GripperModel::kLeft).translation();
  pads.p_G_right = X_GW * world.X_WPad(GripperModel::kRight).translation();
  pads.opening_m = pads.p_G_right.x() - pads.p_G_left.x() - gripper.pad_size_m().x();
  pads.depth_m = 0.5 * (pads.p_G_left.z() + pads.p_G_right.z());
  return pads;
}

double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double RunBareStepping(const GripperModel& gripper, const ObjectAsset& object,
                       const Eigen::Isometry3d& X_OG, const ProtocolParams& protocol, long steps) {
  TrialWorld world(gripper, &object, X_OG, protocol);
  world.CommandDrive(protocol.close_speed_m_s, protocol.close_force_n, /*may_open=*/true);
  const double start = ThreadCpuSeconds();
  for (long i = 0; i < steps; ++i) world.StepBare();
  return ThreadCpuSeconds() - start;
}

}  // namespace affordbench
