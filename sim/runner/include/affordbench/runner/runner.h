// The runner: one scenario end to end. Objects -> 2048-point clouds -> the embedded 3DAPNet
// engine (affordance maps + poses) -> shake-v1 trials on worker threads -> the SQLite results
// store -> the report. This is the only code that composes engine, sim and metrics; the CLI
// (`affordbench run`, `bench`, `report`) is a thin layer over it. RunScenario is the sequence
// of stages in stages.h, each callable and tested alone.
//
// Determinism: object instances, engine sampling seeds and trial inputs derive from the
// scenario seed; trials are independent (each builds its own Bullet world) and keyed by
// (run, object, affordance, pose index), so the store's contents do not depend on the thread
// count, and a resumed run (--resume) skips exactly the trials already stored. Predicted poses
// are stored before any trial runs, so a resumed run re-uses them instead of re-sampling.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "affordbench/metrics/store.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/scenario.h"

namespace affordbench::runner {

/// What the command line may override of a scenario.
struct RunOptions {
  std::string out_dir;  // overrides the scenario's `out`
  int threads = -1;     // overrides the scenario's `threads` (0 = all cores)
  bool resume = false;
  bool progress = true;
  bool report = true;  // write DIR/report/ (the scenario may also turn it off)
  // A shard of the run (metrics/merge.h merges them): only some objects, into a store marked as
  // shard `shard` (schema v6), without report or summary table. Without `next_object` the
  // objects are the static partition: positions p of PlanObjectIds with p % count == index
  // (`run --shard K/N`). With it (MPI's dynamic hand-out) the objects come one at a time: it
  // returns the next position, or -1 when there is no more work.
  std::optional<metrics::ShardInfo> shard;
  std::function<int()> next_object;
  // A shard's finished objects (their done marks stored), on the runner's thread, with the
  // runner's own store connection: MPI ranks pack them for the streaming merge (mpi_run.cpp).
  std::function<void(const metrics::ResultsStore& store, int64_t run_id,
                     const std::vector<std::string>& object_ids)>
      on_objects_done;
  std::string store_path;  // overrides DIR/results.sqlite (MPI ranks: DIR/shards/rank-K.sqlite)
};

/// The positions (in PlanObjectIds order) of shard `index` of `count`: p % count == index.
std::vector<int> StaticShardObjects(int object_count, int index, int count);

/// What a run did, for the summary table and `bench`.
struct RunSummary {
  std::string out_dir;
  std::string store_path;   // empty if the store was a scratch file, since removed
  std::string report_dir;   // empty if no report was written
  long trials_total = 0;    // in the run, after this call
  long trials_run_now = 0;  // executed by this call (the rest were resumed)
  long pairs_skipped = 0;   // (object, query) pairs whose object lacks the ground-truth label
  long objects = 0;
  long objects_with_warnings = 0;  // plausibility warnings (sim/object_check.h)
  double trials_per_s = 0;         // of the trials executed by this call
  double detect_ms_median = 0;     // engine latency per (object, all queries) call
  /// Runs with several selections: per selection (in the scenario's order) the median engine
  /// latency per object of this call's detections (0: none detected now).
  std::vector<std::pair<std::string, double>> detect_ms_by_selection;
  double wall_s = 0;
  std::vector<AffordanceRow> affordances;
  std::vector<ViewRow> views;  // empty unless the scenario has a partial view
  // Replay (store schema v3): the run's digest over every trial, map and cloud in the store
  // (so a resumed run has the digest of the whole run), and the machine fingerprint.
  std::string run_digest;
  std::string fingerprint_json;
  // Speed relative to calibrations run interleaved with the measurement (stages.h): the
  // median trial's wall time over the median Bullet calibration slice's, and the median
  // detection's over the median matrix-product calibration's. 0 when nothing was measured.
  double trial_cost_ratio = 0;
  double trial_cpu_cost_ratio = 0;  // the same on thread-CPU time
  double detect_cost_ratio = 0;
  double detect_cpu_cost_ratio = 0;  // the same on thread-CPU time
  double bullet_calibration_ms = 0;  // medians
  double matmul_calibration_ms = 0;
  std::string performance_json;             // all of the above as stored in run_replay
  std::optional<metrics::ShardInfo> shard;  // a shard's run (no report, no table)
};

/// Runs (or, with options.resume, continues) the scenario. Throws InputError on bad input before
/// anything is written; a failure later leaves the trials already stored intact.
RunSummary RunScenario(const Scenario& scenario, const RunOptions& options);

/// Prints the per-affordance table (stdout).
void PrintAffordanceTable(const RunSummary& summary);

}  // namespace affordbench::runner
