// Stage: the shake-v2 trials of the planned jobs, on worker threads.
#include <chrono>
#include <map>
#include <mutex>
#include <tuple>

#include "affordbench/core/parallel.h"
#include "affordbench/core/progress.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/trial.h"

namespace affordbench::runner {
namespace {

metrics::TrialRecord ToRecord(const TrialResult& result, const metrics::TrialKey& key,
                              const RunObject& object, metrics::AffordanceKind kind,
                              const Pose7& pose) {
  metrics::TrialRecord record;
  record.key = key;
  record.category = object.category;
  record.kind = kind;
  record.X_OG = pose;
  record.outcome = OutcomeName(result.outcome);
  record.spawn_penetration_m = result.spawn_penetration_m;
  record.opening_after_close_m = result.opening_after_close_m;
  record.object_translation_m = result.object_translation_m;
  record.object_rotation_rad = result.object_rotation_rad;
  record.contacts_after_close = result.contacts_after_close;
  record.contacts_final = result.contacts_final;
  record.sim_time_s = result.sim_time_s;
  record.wall_time_s = result.wall_time_s;
  record.steps = result.steps;
  return record;
}

// FunctionTestOf's kind.
FunctionKind KindOfJob(const TrialJob& job) {
  const FunctionKind kind = FunctionKindOf(job.text);
  return kind == FunctionKind::kUnknown ? FunctionKindOf(job.ground_truth) : kind;
}

// The functional test of each (object, ground-truth affordance, kind): the points of the
// word's region (the labelled cloud's `region`, O frame). Built once, shared by the workers.
using TaskKey = std::tuple<int, int, FunctionKind>;
std::map<TaskKey, FunctionTask> FunctionTasks(const std::vector<RunObject>& objects,
                                              const std::vector<TrialJob>& jobs) {
  std::map<TaskKey, FunctionTask> tasks;
  for (const TrialJob& job : jobs) {
    const FunctionKind kind = KindOfJob(job);
    const TaskKey key{job.object, job.gt_affordance, kind};
    if (tasks.count(key)) continue;
    FunctionTask& task = tasks[key];
    task.kind = kind;
    const LabelledCloud& cloud = objects[job.object].TruthCloud();  // full, whatever the view
    if (job.gt_affordance < 0 || job.gt_affordance >= static_cast<int>(cloud.affordances.size())) {
      continue;  // no ground truth: no region, not tested
    }
    const std::vector<uint8_t>& region = cloud.affordances[job.gt_affordance].region;
    for (size_t i = 0; i < region.size() && i < cloud.points.size(); ++i) {
      if (region[i]) task.region_points_O.push_back(cloud.points[i].cast<double>());
    }
  }
  return tasks;
}

double WallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

std::string FunctionTestOf(const TrialJob& job) { return FunctionKindName(KindOfJob(job)); }

CalibrationTime RunBulletCalibration(const GripperModel& gripper) {
  static const ObjectAsset box = BoxObject(Eigen::Vector3d(0.04, 0.04, 0.04));
  Eigen::Isometry3d X_OG = Eigen::Isometry3d::Identity();
  X_OG.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  X_OG.translation() = Eigen::Vector3d(0, 0, 0.13);
  const double start = WallSeconds();
  CalibrationTime time;
  // The frozen shake-v1 settings (1 ms steps, 20 solver iterations), not the current
  // defaults: the calibration must not change when the protocol does.
  static const ProtocolParams settings = ProtocolParams::ShakeV1();
  time.cpu_s = RunBareStepping(gripper, box, X_OG, settings, kCalibrationSteps);
  time.wall_s = WallSeconds() - start;
  return time;
}

void RunTrials(const GripperModel& gripper, const ProtocolParams& protocol,
               const std::vector<RunObject>& objects, const std::vector<TrialJob>& jobs,
               int64_t run_id, int threads, const TrialSink& sink, bool progress,
               TrialTimings* timings) {
  const std::string gripper_hash = GripperHash(gripper);
  const std::string protocol_text = ProtocolToYaml(protocol);
  std::mutex timings_mutex;
  const bool function_enabled = protocol.function.enabled;
  const std::map<TaskKey, FunctionTask> tasks =
      function_enabled ? FunctionTasks(objects, jobs) : std::map<TaskKey, FunctionTask>();
  ProgressBar bar("trials", jobs.size(), "trials", progress);
  // An error is rethrown as is: an InputError (disk full) stays exit 2.
  ParallelFor(
      jobs.size(), threads,
      [&](size_t j) {
        const TrialJob& job = jobs[j];
        const RunObject& object = objects[job.object];
        const double wall_start = WallSeconds(), cpu_start = ThreadCpuSeconds();
        const FunctionTask* task = nullptr;
        if (function_enabled) task = &tasks.at({job.object, job.gt_affordance, KindOfJob(job)});
        const TrialResult result =
            RunTrial(gripper, object.asset, PoseFromXyzwXyz(job.X_OG, "sampled pose"), protocol,
                     nullptr, task);
        const double wall_s = WallSeconds() - wall_start, cpu_s = ThreadCpuSeconds() - cpu_start;
        metrics::TrialRecord record =
            ToRecord(result, {run_id, object.id, job.text, job.pose_index, job.selection}, object,
                     job.kind, job.X_OG);
        if (task) {
          record.function_test = FunctionKindName(task->kind);
          record.functional_outcome = FunctionalOutcomeName(result.functional_outcome);
          record.function_clearance_m = result.function_clearance_m;
        }
        record.input_digest =
            metrics::TrialInputDigest(object.asset_hash, gripper_hash, protocol_text, job.X_OG);
        record.output_digest = metrics::TrialOutputDigest(record);
        if (timings) {
          const CalibrationTime calibration = RunBulletCalibration(gripper);
          std::lock_guard<std::mutex> lock(timings_mutex);
          timings->trial_wall_s.push_back(wall_s);
          timings->trial_cpu_s.push_back(cpu_s);
          timings->calibration_wall_s.push_back(calibration.wall_s);
          timings->calibration_cpu_s.push_back(calibration.cpu_s);
        }
        sink(record);
      },
      [&] { bar.Advance(); });
}

}  // namespace affordbench::runner
