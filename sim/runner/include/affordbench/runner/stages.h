// The stages of a run, in the order RunScenario (runner.h) calls them. Each stage is a function
// with its own inputs and outputs and a test of its own (tests/runner/):
//
//   MaterializeObjects  scenario objects -> RunObject: id, category, physics asset, its check
//   ReportObjectChecks  plausibility warnings printed (or, `strict`, an error)
//   MakeClouds          each RunObject's 2048-point cloud in O (labelled when ground truth exists)
//   PlanQueries         objects x queries -> the (object, query) pairs that get trials
//   OpenRunStore        the results store and this run's row (refuses to mix or overwrite runs)
//   VerifyGroundTruthPoses  the dataset builder's verification on the run's labelled instances:
//                       ground-truth poses per pair (scenario key ground_truth_candidates)
//   DetectAffordances   the engine: predicted maps and poses per pair, stored before any trial
//   PlanTrials          pairs x sampled poses, minus the trials already stored -> jobs
//   RunTrials           jobs -> shake-v2 trials on worker threads -> records, to a sink
//   SummariseRun        the stored run's report -> the per-affordance rows printed and benched
//   WriteRunReport      the report files with pictures (report_files.h)
//
// Everything here but DetectAffordances is in the torch-free library affordbench_runner_core
// (so that the sanitizer builds can run the trial stage without LibTorch); DetectAffordances and
// RunScenario are in affordbench_runner, which adds the engine.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "affordbench/core/cloud.h"
#include "affordbench/core/pose.h"
#include "affordbench/metrics/records.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/object_check.h"
#include "affordbench/sim/procedural.h"
#include "affordbench/sim/scenario.h"

namespace affordbench {
class GripperModel;
namespace engine {
class Model;
}
namespace metrics {
class ResultsStore;
struct Report;
}  // namespace metrics
}  // namespace affordbench

namespace affordbench::runner {

inline constexpr int kCloudPoints = 2048;    // the engine's cloud size (the paper's)
inline constexpr int kDenseSamples = 16384;  // surface samples thinned to kCloudPoints

/// An object as the run sees it: filled by MaterializeObjects, then MakeClouds; immutable
/// afterwards and shared read-only by the trial threads.
struct RunObject {
  /// MaterializeObjects.
  std::string id;                              // unique within the run
  std::string category;                        // for grouping in reports
  std::string source;                          // mesh file or "generated <category>"
  ObjectAsset asset;                           // the physics body, O frame
  ObjectCheck check;                           // hull fit and plausibility (stored, reported)
  double load_ms = 0.0;                        // building `asset` (mesh load, decomposition)
  std::optional<ProceduralObject> procedural;  // generated objects: parts and affordance specs
  std::string labels_file;                     // mesh objects: labelled PLY cloud in O, or empty
  uint64_t cloud_seed = 0;                     // seeds the cloud's surface samples
  std::string asset_hash;                      ///< ObjectAssetHash(asset): enters input digests
  std::vector<ViewSpec> views;                 // the views to run it under (scenario or entry)
  std::string where;                           // the scenario entry, for errors
  /// MakeClouds.
  LabelledCloud cloud;    // what the engine sees and the contact check matches against (O)
  bool labelled = false;  // the cloud carries ground-truth affordances
  /// ExpandViews: a partial view's object (id "<base_id>@<view name>"); a full view keeps the
  /// object as it was (view.full, base_id empty).
  ViewSpec view;
  std::string base_id;
  LabelledCloud full_cloud;  // the object's full labelled cloud (partial views only)
  int64_t seen_points = 0;   // depth pixels on the object (partial views)
  int64_t distinct_points = 0;
  double render_ms = 0;
  Eigen::Isometry3d X_OC = Eigen::Isometry3d::Identity();
  /// The cloud ground truth lives on: the full labelled cloud, whatever the engine saw.
  const LabelledCloud& TruthCloud() const { return view.full ? cloud : full_cloud; }
};

/// Builds and checks (CheckObject) every scenario object (procedural instances, meshes) on
/// `threads` threads; the result does not depend on the count. Throws InputError naming the
/// scenario entry for an unknown category, a repeated id or a bad mesh.
/// With `only`, just the objects at those positions of PlanObjectIds' order (a shard's; each
/// object is built exactly as in the whole run: its seeds derive from its id).
std::vector<RunObject> MaterializeObjects(const Scenario& scenario, int threads = 1,
                                          const std::vector<int>* only = nullptr);

/// The ids of every scenario object in run order (generated blocks expanded), without building
/// any: what a shard plan partitions. Throws InputError like MaterializeObjects.
std::vector<std::string> PlanObjectIds(const Scenario& scenario);

// Prints every object's plausibility warnings (and with `verbose` its information notes) to
// stderr, one line each; with the scenario's `strict`, throws InputError on the first object
// with a warning. Returns how many objects had warnings.
int ReportObjectChecks(const Scenario& scenario, const std::vector<RunObject>& objects,
                       bool verbose);

// What the store keeps of an object's check (the object_checks table).
metrics::ObjectCheckRecord ObjectCheckRecordOf(const RunObject& object);

// The hash of everything of an asset the trial uses: surface mesh, collision hulls, scale,
// density, mass properties, collision margin (bits of every double).
std::string ObjectAssetHash(const ObjectAsset& asset);
// The hash of a gripper model: the URDF text it was read from (its source file; the source
// label itself for a model made from a string that is no file).
std::string GripperHash(const GripperModel& gripper);

/// Fills `cloud` and `labelled` of every object: generated objects get a labelled cloud of their
/// parts, meshes with `labels` read it (>= 16 points), other meshes an unlabelled cloud sampled
/// from their surface. Deterministic (seeded by `cloud_seed`).
void MakeClouds(std::vector<RunObject>& objects);

/// Replaces every object by one object per view (RunObject::views, in order): a full view keeps
/// the object unchanged; a partial view renders the virtual depth camera's cloud of the object's
/// mesh (sim/depth_camera.h; the noise and refill seeded by the object's cloud seed and the
/// view's name), labelled from the nearest point of the full cloud, with id
/// "<id>@<view name>". Throws InputError naming the scenario entry and the view when the camera
/// sees no point of the object. Deterministic.
std::vector<RunObject> ExpandViews(std::vector<RunObject> objects);

/// The store's record of a partial view's object (metrics::ObjectViewRecord): the view, what the
/// camera saw, and the full cloud with the ground-truth labels of each of the object's planned
/// query texts (the query text -> its ground-truth affordance of the plan).
metrics::ObjectViewRecord ObjectViewRecordOf(const RunObject& object,
                                             const std::map<std::string, int>& gt_of_text);

/// One (object, query) pair that gets trials.
struct QueryPair {
  int object = 0;          // index into the objects
  int query = 0;           // index into scenario.queries
  int gt_affordance = -1;  // index into the object's cloud.affordances, -1 = no ground truth
};

/// PlanQueries' output: the pairs that get trials and how many were skipped.
struct QueryPlan {
  std::vector<QueryPair> pairs;
  long skipped = 0;  // labelled objects without the query's ground-truth affordance
};

/// Every (object, query), except those of labelled objects that lack the query's ground-truth
/// affordance (counted in `skipped`); unlabelled objects get every query.
QueryPlan PlanQueries(const Scenario& scenario, const std::vector<RunObject>& objects);

/// The hash of a scenario file's text that a run stores (runs.scenario_hash), to tell whether
/// a scenario file is still the one a stored run was made from (affordbench crosscheck --store).
std::string ScenarioHash(const std::string& scenario_text);

/// The run's identity as the store keeps it (hashes of the scenario file and the checkpoint).
metrics::RunInfo MakeRunInfo(const Scenario& scenario, const std::string& scenario_text,
                             const std::string& checkpoint_bytes);

/// OpenRunStore's output: the open store and this run's row id.
struct OpenedRun {
  std::unique_ptr<metrics::ResultsStore> store;
  int64_t run_id = 0;
};

/// Opens (creating folders and file) the store at `store_path` and this run's row. Without
/// `resume`, a store that already holds a run of this name is refused; with it, a run made from
/// a different scenario file content is refused (resuming would mix incomparable trials); the
/// store itself refuses other checkpoints, protocols and seeds.
OpenedRun OpenRunStore(const std::string& store_path, const metrics::RunInfo& info, bool resume);

// The time a calibration took: wall seconds around it and thread-CPU seconds of its work.
struct CalibrationTime {
  double wall_s = 0;
  double cpu_s = 0;
};

// Predicted maps and poses, per (object id, query text) and, for the maps, pose selection.
using MapKey = std::pair<std::string, std::string>;
struct SelectedMapKey {
  std::string object_id;
  std::string text;
  std::string selection = metrics::kSelectionRaw;  // scenario.sampler.select's names
  bool operator<(const SelectedMapKey& o) const {
    return std::tie(object_id, text, selection) < std::tie(o.object_id, o.text, o.selection);
  }
};
using AffordanceMaps = std::map<SelectedMapKey, metrics::AffordanceMapRecord>;
using PosesByPair = std::map<MapKey, std::vector<Pose7>>;  // X_OG [qx,qy,qz,qw,tx,ty,tz]

/// Ground-truth poses of every planned pair with ground truth whose key is not in `stored` (a
/// resumed run keeps the stored ones): per (object, ground-truth affordance),
/// scenario.ground_truth_candidates antipodal candidates started on that affordance's grasp
/// region (seeded by the object's cloud seed and the text) go through the dataset builder's
/// verification (VerifyCandidates, sim/dataset_builder.h) with the run's gripper and protocol,
/// and the successes whose pads lie on the grasp region are the pair's poses (possibly none).
/// Empty when the key is 0. Deterministic, whatever `threads` (the trials' worker threads).
PosesByPair VerifyGroundTruthPoses(const Scenario& scenario, const std::vector<RunObject>& objects,
                                   const QueryPlan& plan, const GripperModel& gripper,
                                   const std::set<MapKey>& stored, int threads, bool progress);

/// DetectAffordances' output.
struct Detections {
  AffordanceMaps maps;                        // every (pair of the plan, selection of the scenario)
  std::vector<double> detect_ms;              // engine latency per (object, selection) detected now
  std::vector<double> detect_cpu_ms;          // the same in thread-CPU time
  std::vector<std::string> detect_selection;  // the selection of each of those detections
  // The matrix-product calibration (RunMatmulCalibration) run just before each of those
  // detections, on the same thread: detection latency as a ratio to it does not depend on how
  // fast or how loaded the machine is.
  std::vector<double> calibration_wall_ms, calibration_cpu_ms;
};

/// (affordbench_runner only: needs the engine.) Re-uses the maps already in the store (resume)
/// and runs the engine once per (object, selection of scenario.sampler.select) for the pairs
/// still missing, storing the object's cloud, every new map (with its `ground_truth` poses, if
/// any) and the detection's time per selection (object_detections) before returning, so a
/// resumed run trials the same poses. Every selection of an object uses the same detection seed,
/// so a selection's poses do not depend on which other selections the scenario lists; the maps
/// are the first selection's (the same network pass for every selection). The evaluator
/// selection gets `gripper`'s open collision boxes (CollisionBoxesInG(0)) for the engine's
/// cloud-collision filter (nullptr: no filter).
Detections DetectAffordances(const engine::Model& model, const Scenario& scenario,
                             const std::vector<RunObject>& objects, const QueryPlan& plan,
                             const PosesByPair& ground_truth, metrics::ResultsStore& store,
                             int64_t run_id, bool progress, const GripperModel* gripper = nullptr);

// (affordbench_runner only.) The detection calibration: a fixed LibTorch float matrix-product
// chain (128 x 128, 40 products) on the calling thread; wall and thread-CPU seconds.
CalibrationTime RunMatmulCalibration();

// (affordbench_runner only.) What decides whether another machine can replay a run bit for bit,
// as JSON: CPU model and SIMD flags (and a digest of all flags), the BLAS and OpenMP libraries
// loaded and OpenBLAS's kernel choice, LibTorch's version and its operators' kernel choice
// (ATen CPU capability), the Bullet and glibc versions, the compiler.
std::string MachineFingerprintJson(const std::string& bullet_version);

// One trial to run: a sampled pose of an (object, query) pair.
struct TrialJob {
  int object = 0;    // index into the objects
  std::string text;  // the query text (the trial key's)
  metrics::AffordanceKind kind = metrics::AffordanceKind::kGrasp;
  int pose_index = 0;               // among the pair's sampled poses
  Pose7 X_OG{0, 0, 0, 1, 0, 0, 0};  // [qx,qy,qz,qw,tx,ty,tz], scalar last
  /// The functional test's inputs (function-v1): the query's ground-truth word (the query's
  /// `ground_truth`) and its index in the object's cloud.affordances (-1: no ground truth).
  std::string ground_truth;
  int gt_affordance = -1;
  std::string selection = metrics::kSelectionRaw;  // whose poses (the trial key's)
};

/// Every sampled pose of every planned pair and selection (scenario.sampler.select, in its
/// order) whose key is not in `done`, in plan order.
std::vector<TrialJob> PlanTrials(const Scenario& scenario, const std::vector<RunObject>& objects,
                                 const QueryPlan& plan, const AffordanceMaps& maps, int64_t run_id,
                                 const std::set<metrics::TrialKey>& done);

// Wall and thread-CPU seconds of each trial run by RunTrials, and of the Bullet calibration
// slice (RunBulletCalibration) each worker runs right after each of its trials.
struct TrialTimings {
  std::vector<double> trial_wall_s, trial_cpu_s;
  std::vector<double> calibration_wall_s, calibration_cpu_s;
};

// The fixed Bullet calibration: bare stepping (no protocol logic) of one fixed scene (a 40 mm
// box under a top-down 2F-85, the frozen shake-v1 settings) for kCalibrationSteps steps (thread-CPU
// time: of the stepping loop alone).
inline constexpr long kCalibrationSteps = 300;
CalibrationTime RunBulletCalibration(const GripperModel& gripper);

// Receives each finished trial; called concurrently from the worker threads, so it must be
// thread-safe (ResultsStore::InsertTrial is).
using TrialSink = std::function<void(const metrics::TrialRecord&)>;

// Runs the jobs on `threads` worker threads (each trial builds its own Bullet world, so the
// records do not depend on the thread count or order). With the protocol's function-v1 enabled,
// each trial gets its functional test (FunctionTaskOf) and its record the test's kind,
// outcome and clearance; otherwise the record's function_test is "none". Each record carries its
// input digest (object asset_hash, GripperHash, ProtocolToYaml, pose) and output digest
// (metrics/digest.h). With `timings`, every trial is timed and followed by a Bullet calibration
// slice on the same worker (interleaved, so both see the same machine load). The first exception
// stops the workers and is rethrown as is (an InputError such as a full disk stays an InputError).
void RunTrials(const GripperModel& gripper, const ProtocolParams& protocol,
               const std::vector<RunObject>& objects, const std::vector<TrialJob>& jobs,
               int64_t run_id, int threads, const TrialSink& sink, bool progress,
               TrialTimings* timings = nullptr);

/// The functional test's kind for a job, as sim's FunctionKindName writes it: the kind of the
/// query text (FunctionKindOf), or, for a text the table does not know, of its ground-truth
/// word (the scenario says what the text means; nothing is guessed). "unknown" when neither is
/// in the table.
std::string FunctionTestOf(const TrialJob& job);

/// A row of the per-affordance summary printed at the end of a run and compared by `bench`.
struct AffordanceRow {
  std::string text;
  std::string selection = metrics::kSelectionRaw;  // whose poses (runs with several: one row each)
  std::string kind;                                // "grasp" / "function"
  long trials = 0;
  long successes = 0;
  long consistent = 0;                    // success and both pads in the ground-truth grasp region
  double success_lo = 0, success_hi = 1;  // Wilson 95 %
  double consistent_lo = 0, consistent_hi = 1;
  /// Functional success (function-v1): verdict pass over the trials with a functional test;
  /// function_tested == 0 when the run had function-v1 off or the word has no test.
  long function_trials = 0;  // trials run with function-v1 enabled (0: the run had it off)
  long function_tested = 0;
  long functional = 0;
  double functional_lo = 0, functional_hi = 1;
  std::map<std::string, long> functional_outcomes;  // verdict -> count (metrics' names)
  /// Foreground IoU of the predicted map vs the ground-truth region, pooled over the
  /// affordance's (object, query) pairs; < 0 when undefined (no ground truth).
  double map_iou = -1;
};

/// The rows of a computed report (one per affordance; a run with several selections: one per
/// affordance and selection, the selections of an affordance next to each other, each from that
/// selection's trials), from the same numbers as the report.
std::vector<AffordanceRow> SummariseRun(const metrics::Report& report);

/// A row of the per-view table (runs with a partial view): the report's ViewStats.
struct ViewRow {
  std::string view;
  long objects = 0;
  long trials = 0;
  long successes = 0;
  long consistent = 0;
  double success_lo = 0, success_hi = 1;
  double consistent_lo = 0, consistent_hi = 1;
  double map_iou = -1;  // mIoU over texts; < 0 when undefined
  bool has_drop = false;
  double success_drop = 0;  // full minus this view, rate
  double seen_points_median = -1;
  double render_ms_median = -1;
};
std::vector<ViewRow> SummariseViews(const metrics::Report& report);

}  // namespace affordbench::runner
