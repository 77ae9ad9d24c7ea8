// `affordbench trial` (one grasp trial) and `affordbench bench-trial` (trial cost vs bare
// Bullet stepping).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/pose.h"
#include "affordbench/core/stats.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/object_check.h"
#include "affordbench/sim/trial.h"
#include "commands.h"

namespace affordbench::cli {
namespace {

nlohmann::json ContactsJson(const std::vector<Contact>& contacts) {
  nlohmann::json out = nlohmann::json::array();
  for (const Contact& c : contacts) {
    out.push_back({{"pad", c.pad == 0 ? "left" : "right"},
                   {"p_O", {c.p_O.x(), c.p_O.y(), c.p_O.z()}},
                   {"n_O", {c.n_O.x(), c.n_O.y(), c.n_O.z()}},
                   {"impulse", c.impulse}});
  }
  return out;
}

}  // namespace

void AddTrialCommands(CLI::App& app, int& exit_code) {
  // --- trial ---
  struct TrialOptions {
    std::string object, pose, protocol, gripper, trace;
    MeshFlags mesh;
    double friction = -1.0;
    bool json = false;
  };
  auto opt = std::make_shared<TrialOptions>();
  CLI::App* trial = app.add_subcommand(
      "trial",
      "Run one grasp trial (protocol shake-v2) of a floating Robotiq 2F-85 on a mesh object.\n"
      "The pose is X_OG: the gripper base G in the mesh file's frame after --scale (and "
      "rotated with the mesh when --up is not z, so the output is in the z-up object frame O), "
      "metres; G approaches along +z and closes along +-x. The mesh's plausibility warnings "
      "go to stderr. Exit 0 whatever the outcome; 2 on bad input (and on a warning with "
      "--strict).");
  trial->add_option("--object", opt->object, "object mesh (OBJ, STL, PLY, GLB, ...)")->required();
  trial
      ->add_option("--pose", opt->pose,
                   "X_OG as \"qx qy qz qw tx ty tz\" (quaternion x,y,z,w scalar-last, "
                   "normalised on input; translation in m, in the file's frame after --scale)")
      ->required();
  AddMeshFlags(*trial, opt->mesh);
  trial->add_option("--friction", opt->friction,
                    "pad-object friction coefficient (default: the protocol's, 1.0)");
  trial->add_option("--protocol", opt->protocol,
                    "protocol YAML file (the parameter mapping, or a `protocol:` block); "
                    "unset keys keep the documented defaults");
  trial->add_option("--gripper", opt->gripper, "gripper URDF (default: the shipped 2F-85)");
  trial->add_flag("--json", opt->json, "print one JSON object instead of the human summary");
  trial->add_option("--trace", opt->trace,
                    "write the state after every step to this CSV file (time, phase, pad "
                    "half span, finger forces, object centre of mass in G, speeds, contacts)");
  trial->callback([opt, &exit_code]() {
    const Pose7 pose7 = ParsePose7(opt->pose, "--pose");
    const Eigen::Isometry3d X_FG = PoseFromXyzwXyz(pose7, "--pose");
    ProtocolParams protocol =
        opt->protocol.empty() ? ProtocolParams() : LoadProtocolFile(opt->protocol);
    if (opt->friction >= 0.0) protocol.friction = opt->friction;
    const auto gripper =
        GripperModel::Load(opt->gripper.empty() ? GripperModel::DefaultUrdfPath() : opt->gripper);
    const CheckedObject checked =
        LoadCheckedObject(opt->object, LoadOptionsFromFlags(opt->mesh), opt->mesh.strict);
    PrintObjectNotes(checked.check, stderr);
    const ObjectAsset& object = checked.asset;
    // The pose was given in the file's frame: rotate it with the mesh into O.
    Eigen::Isometry3d X_OG = Eigen::Isometry3d::Identity();
    X_OG.linear() = object.R_OF * X_FG.linear();
    X_OG.translation() = object.R_OF * X_FG.translation();
    std::vector<TrialTraceRow> trace;
    const TrialResult r =
        RunTrial(*gripper, object, X_OG, protocol, opt->trace.empty() ? nullptr : &trace);
    if (!opt->trace.empty()) {
      std::string csv =
          "t_s,phase,half_span_m,force_left_n,force_right_n,p_GCm_x_m,p_GCm_y_m,p_GCm_z_m,"
          "speed_m_s,angular_speed_rad_s,pad_contacts\n";
      const char* phases[] = {"close", "settle", "disturb", "function"};
      char line[512];
      for (const TrialTraceRow& t : trace) {
        std::snprintf(line, sizeof(line), "%.4f,%s,%.7g,%.6g,%.6g,%.7g,%.7g,%.7g,%.6g,%.6g,%d\n",
                      t.t_s, phases[static_cast<int>(t.phase)], t.half_span_m, t.finger_force_n[0],
                      t.finger_force_n[1], t.p_GCm.x(), t.p_GCm.y(), t.p_GCm.z(), t.v_WCm.norm(),
                      t.w_WO.norm(), t.contacts);
        csv += line;
      }
      WriteFileAtomic(opt->trace, csv);
    }
    if (opt->json) {
      nlohmann::json out = {{"outcome", OutcomeName(r.outcome)},
                            {"object", opt->object},
                            {"up", object.up},
                            {"pose_X_OG_xyzw_xyz", XyzwXyzFromPose(X_OG)},
                            {"object_mass_kg", object.mass_kg},
                            {"object_mass_model", object.mass_model},
                            {"object_warnings", checked.check.Warnings()},
                            {"contacts", ContactsJson(r.contacts_after_close)},
                            {"contacts_final", ContactsJson(r.contacts_final)},
                            {"spawn_penetration_m", r.spawn_penetration_m},
                            {"opening_after_close_m", r.opening_after_close_m},
                            {"object_translation_m", r.object_translation_m},
                            {"object_rotation_rad", r.object_rotation_rad},
                            {"steps", r.steps},
                            {"sim_time_s", r.sim_time_s},
                            {"wall_time_s", r.wall_time_s},
                            {"protocol", ProtocolToYaml(protocol)}};
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      std::printf("outcome: %s\n", OutcomeName(r.outcome));
      std::printf("object: %s (%.4g g, %s; %zu hulls; up %s)\n", opt->object.c_str(),
                  object.mass_kg * 1e3, object.mass_model.c_str(), object.parts.size(),
                  object.up.c_str());
      std::printf("spawn penetration: %.2f mm\n", r.spawn_penetration_m * 1e3);
      if (r.outcome != Outcome::kCollisionAtSpawn) {
        std::printf("opening after close: %.2f mm\n", r.opening_after_close_m * 1e3);
        std::printf("contacts after close: %zu, at the end: %zu\n", r.contacts_after_close.size(),
                    r.contacts_final.size());
        for (const Contact& c : r.contacts_after_close) {
          std::printf("  %-5s p_O (%+.4f %+.4f %+.4f) m  n_O (%+.3f %+.3f %+.3f)  %.4f N s\n",
                      c.pad == 0 ? "left" : "right", c.p_O.x(), c.p_O.y(), c.p_O.z(), c.n_O.x(),
                      c.n_O.y(), c.n_O.z(), c.impulse);
        }
        std::printf("object motion relative to G: %.2f mm, %.3f rad\n",
                    r.object_translation_m * 1e3, r.object_rotation_rad);
      }
      std::printf("simulated %.3f s in %ld steps, wall %.2f ms\n", r.sim_time_s, r.steps,
                  r.wall_time_s * 1e3);
    }
    exit_code = kExitOk;
  });

  // --- bench-trial ---
  auto bench_trials = std::make_shared<int>(200);
  auto bench_threads = std::make_shared<int>(2);
  CLI::App* bench = app.add_subcommand(
      "bench-trial",
      "Benchmark: median thread-CPU time of the 40 mm box trial on one thread, next to the "
      "bare Bullet stepping of the same scene (same bodies and number of steps, no protocol "
      "logic), and trials/s with several threads (wall clock, so it shows machine load).");
  bench->add_option("--trials", *bench_trials, "trials per measurement (default 200)");
  bench->add_option("--threads", *bench_threads, "threads for the throughput run (default 2)");
  bench->callback([bench_trials, bench_threads, &exit_code]() {
    if (*bench_trials < 1) throw InputError("--trials", "", "expected an integer >= 1");
    if (*bench_threads < 1) throw InputError("--threads", "", "expected an integer >= 1");
    const auto gripper = GripperModel::Load(GripperModel::DefaultUrdfPath());
    const ObjectAsset box = BoxObject(Eigen::Vector3d(0.04, 0.04, 0.04));
    Eigen::Isometry3d X_OG = Eigen::Isometry3d::Identity();
    X_OG.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    X_OG.translation() = Eigen::Vector3d(0, 0, 0.13);
    const ProtocolParams protocol;
    std::vector<double> trial_s, bare_s;
    TrialResult first;
    for (int i = 0; i < *bench_trials; ++i) {
      const double cpu_start = ThreadCpuSeconds();
      const TrialResult r = RunTrial(*gripper, box, X_OG, protocol);
      trial_s.push_back(ThreadCpuSeconds() - cpu_start);
      if (i == 0) first = r;
      bare_s.push_back(RunBareStepping(*gripper, box, X_OG, protocol, r.steps));
    }
    const auto start = std::chrono::steady_clock::now();
    std::vector<std::thread> workers;
    const int per_thread = *bench_trials;
    for (int t = 0; t < *bench_threads; ++t) {
      workers.emplace_back([&]() {
        for (int i = 0; i < per_thread; ++i) RunTrial(*gripper, box, X_OG, protocol);
      });
    }
    for (std::thread& w : workers) w.join();
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double trial_median = Median(trial_s), bare_median = Median(bare_s);
    std::printf("box trial: outcome %s, %ld steps (%.3f s simulated at dt %.5f s)\n",
                OutcomeName(first.outcome), first.steps, first.sim_time_s, protocol.time_step_s);
    std::printf("trial, 1 thread:         median %.3f ms CPU  (%.0f trials/s per core)\n",
                trial_median * 1e3, 1.0 / trial_median);
    std::printf("bare stepping, 1 thread: median %.3f ms CPU\n", bare_median * 1e3);
    std::printf("ratio trial / bare:      %.2f\n", trial_median / bare_median);
    std::printf(
        "throughput, %d threads:   %.0f trials/s wall (CPU-bound estimate on %d idle "
        "cores: %.0f)\n",
        *bench_threads, *bench_threads * per_thread / elapsed, *bench_threads,
        *bench_threads / trial_median);
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
