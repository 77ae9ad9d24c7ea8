// Stage: the shake-v2 trials of the planned jobs, on worker threads.
#include "affordbench/core/parallel.h"
#include "affordbench/core/progress.h"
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

}  // namespace

void RunTrials(const GripperModel& gripper, const ProtocolParams& protocol,
               const std::vector<RunObject>& objects, const std::vector<TrialJob>& jobs,
               int64_t run_id, int threads, const TrialSink& sink, bool progress) {
  ProgressBar bar("trials", jobs.size(), "trials", progress);
  // An error is rethrown as is: an InputError (disk full) stays exit 2.
  ParallelFor(
      jobs.size(), threads,
      [&](size_t j) {
        const TrialJob& job = jobs[j];
        const RunObject& object = objects[job.object];
        const TrialResult result =
            RunTrial(gripper, object.asset, PoseFromXyzwXyz(job.X_OG, "sampled pose"), protocol);
        sink(ToRecord(result, {run_id, object.id, job.text, job.pose_index}, object, job.kind,
                      job.X_OG));
      },
      [&] { bar.Advance(); });
}

}  // namespace affordbench::runner
