// Plain records that the metrics module computes on and the results store keeps. They mirror
// sim's TrialResult (sim/include/affordbench/sim/trial.h) without depending on it: the runner
// converts. Metrics never sees Bullet or LibTorch (docs/design.md §1).
//
// Frames: O is the object (point-cloud) frame, G the 2F-85 base. Poses are X_OG as
// [qx, qy, qz, qw, tx, ty, tz] (quaternion scalar LAST, translation in metres).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include "affordbench/core/contact.h"
#include "affordbench/core/pose.h"

namespace affordbench::metrics {

/// The outcome strings, as sim's OutcomeName() writes them.
inline constexpr const char* kOutcomeSuccess = "success";
inline constexpr const char* kOutcomeSlipped = "slipped";
inline constexpr const char* kOutcomeEmpty = "empty";
inline constexpr const char* kOutcomeCollisionAtSpawn = "collision_at_spawn";
inline constexpr const char* kOutcomeUnstable = "unstable";
/// All outcomes in report order.
const std::vector<std::string>& KnownOutcomes();

/// The colour an outcome is drawn in, in the report's charts and in its pictures (8-bit sRGB):
/// success green, slipped orange, empty grey, collision_at_spawn red, unstable purple; anything
/// else dark grey.
struct Rgb8 {
  uint8_t r = 0, g = 0, b = 0;
};
Rgb8 OutcomeColour(const std::string& outcome);

/// The functional test of a trial (protocol extension function-v1; sim's FunctionKindName and
/// FunctionalOutcomeName write these strings). `function_test` is kFunctionTestNone when the
/// run's protocol did not enable function-v1 (every trial of such a run, and every trial of a
/// store older than schema v5); otherwise the word's kind: "grasp-type" (no extra test:
/// functional success is affordance-consistent success), "unknown" (no test, never guessed),
/// or a tested kind ("pour", "contain", "cut", "stab", "pound").
inline constexpr const char* kFunctionTestNone = "none";
inline constexpr const char* kFunctionTestGraspType = "grasp-type";
inline constexpr const char* kFunctionTestUnknown = "unknown";
inline constexpr const char* kFunctionalNotTested = "not_tested";
inline constexpr const char* kFunctionalPass = "pass";
inline constexpr const char* kFunctionalFailDropped = "fail_dropped";
inline constexpr const char* kFunctionalFailObstructed = "fail_obstructed";
/// The stored functional outcomes, in report order.
const std::vector<std::string>& KnownFunctionalOutcomes();

/// "grasp": the text *is* a grasp (grasp, wrap grasp, open, lift); "function": it names what a
/// part does (cut, pour, contain), and the pads should hold another part (docs/design.md §5).
enum class AffordanceKind { kGrasp, kFunction };
const char* AffordanceKindName(AffordanceKind kind);  // "grasp" / "function"
/// Parses "grasp" / "function"; throws InputError(source, "kind", ...) otherwise.
AffordanceKind ParseAffordanceKind(const std::string& text, const std::string& source);

/// One pad contact: the same type as sim's Contact (core/contact.h).
using ContactRecord = PadContact;

/// How the engine picked a pair's poses (engine::SelectionName's strings): "raw", the sampler's
/// first draws (every trial and map of a store older than schema v7), or "evaluator".
inline constexpr const char* kSelectionRaw = "raw";
inline constexpr const char* kSelectionEvaluator = "evaluator";

/// What makes a trial unique inside a store: a resumed run skips keys that are done.
struct TrialKey {
  int64_t run_id = 0;
  std::string object_id;
  std::string affordance;  // the queried text
  int pose_index = 0;      // index of the pose among those sampled for (object, affordance)
  std::string selection = kSelectionRaw;  // whose poses (schema v7; older stores: raw)

  bool operator<(const TrialKey& o) const {
    return std::tie(run_id, object_id, affordance, selection, pose_index) <
           std::tie(o.run_id, o.object_id, o.affordance, o.selection, o.pose_index);
  }
  bool operator==(const TrialKey& o) const {
    return std::tie(run_id, object_id, affordance, selection, pose_index) ==
           std::tie(o.run_id, o.object_id, o.affordance, o.selection, o.pose_index);
  }
};

/// One executed grasp (sim's TrialResult plus what identifies it).
struct TrialRecord {
  TrialKey key;
  std::string category;  // object category, e.g. "mug"
  AffordanceKind kind = AffordanceKind::kGrasp;
  Pose7 X_OG{0, 0, 0, 1, 0, 0, 0};      // [qx,qy,qz,qw,tx,ty,tz], scalar last
  std::string outcome = kOutcomeEmpty;  // one of KnownOutcomes()
  double spawn_penetration_m = 0.0;
  double opening_after_close_m = 0.0;
  double object_translation_m = 0.0;  // object motion relative to G during disturbance
  double object_rotation_rad = 0.0;
  std::vector<ContactRecord> contacts_after_close;  // the grasp contacts (used by the check)
  std::vector<ContactRecord> contacts_final;        // after lift + shake
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  int64_t steps = 0;
  // Replay digests (digest.h; store schema v3, empty in older stores' trials).
  std::string input_digest;   // TrialInputDigest: object, gripper, protocol, pose bits
  std::string output_digest;  // TrialOutputDigest: every deterministic output
  // The functional test (store schema v5, table trial_functions; older stores: off).
  std::string function_test = kFunctionTestNone;          // the word's kind, or "none" (off)
  std::string functional_outcome = kFunctionalNotTested;  // one of KnownFunctionalOutcomes()
  double function_clearance_m = std::numeric_limits<double>::quiet_NaN();  // NaN: not measured

  bool success() const { return outcome == kOutcomeSuccess; }
  bool function_enabled() const { return function_test != kFunctionTestNone; }
};

/// An object's point cloud as the model saw it (what the pictures and the contact check need).
struct ObjectCloudRecord {
  std::string object_id;
  std::string category;
  std::vector<Eigen::Vector3f> points;  // (n_points) O frame, metres
};

/// Per (object, queried text): the predicted map, its ground truth and the poses.
struct AffordanceMapRecord {
  std::string object_id;
  std::string text;
  AffordanceKind kind = AffordanceKind::kGrasp;
  std::vector<uint8_t> predicted;        // (n_points) 0/1: the model's map (argmax)
  std::vector<float> scores;             // (n_points) model score in [0,1], or empty
  std::vector<uint8_t> gt_region;        // (n_points) 0/1: what the text refers to, or empty
  std::vector<uint8_t> gt_grasp_region;  // (n_points) 0/1: where the pads should touch, or empty
  std::vector<Pose7> gt_poses;           // ground-truth X_OG poses (may be empty)
  std::vector<Pose7> predicted_poses;    // every sampled X_OG (trialled or not)
  /// Which selection gave `predicted_poses` (schema v7; older stores: raw). A run with several
  /// selections stores one record per (object, text, selection), with the same map.
  std::string selection = kSelectionRaw;
  /// Evaluator selection only (empty / 0 for raw): per predicted pose the evaluator's score in
  /// [0, 1] and whether the open gripper contains a cloud point; the candidates drawn and those
  /// the cloud-collision filter dropped.
  std::vector<float> pose_scores;
  std::vector<uint8_t> pose_collides;
  int64_t candidates = 0;
  int64_t collision_dropped = 0;
};

/// One object's detection time for one selection (schema v7, table object_detections): the
/// engine's wall time and the calling thread's CPU time, milliseconds. Timed, so in no digest.
struct DetectionTimeRecord {
  std::string object_id;
  std::string selection = kSelectionRaw;
  double detect_ms = 0.0;
  double detect_cpu_ms = 0.0;
};

/// What a run object is a partial view of (store schema v8, table object_views; metrics/README.md
/// §4): the engine saw `object_id`'s cloud, which a virtual depth camera took of
/// `base_object_id`. A run object without a record was shown its full cloud (every object of a
/// store older than v6). The ground truth of its trials' contacts is the full labelled cloud
/// (`gt_points` and, per text, `gt_labels`): a pad on the side the camera did not see is still
/// on the handle.
struct ViewLabelsRecord {
  std::string text;
  std::vector<uint8_t> region;        // (gt_points) 0/1
  std::vector<uint8_t> grasp_region;  // (gt_points) 0/1
};
struct ObjectViewRecord {
  std::string object_id;        // the run object (e.g. "mug_s0_00@d435_az30_el20_d0.5")
  std::string base_object_id;   // the object it is a view of
  std::string view;             // the view's name
  std::string view_json;        // camera model, intrinsics, X_OC, noise (JSON text)
  int64_t seen_points = 0;      // depth pixels on the object (after noise)
  int64_t distinct_points = 0;  // distinct points of the engine's cloud (fewer: refilled)
  double render_ms = 0.0;       // render + noise + back-projection + thinning, wall
  std::vector<Eigen::Vector3f> gt_points;   // the full labelled cloud, O frame (may be empty)
  std::vector<ViewLabelsRecord> gt_labels;  // per ground-truth text, over gt_points
};

// How an object was loaded and how well its collision hulls fit it (sim's ObjectCheck, which
// defines the shares; the runner converts). One per object of a run.
struct ObjectNoteRecord {
  std::string level;  // "warning" or "info"
  std::string code;   // "extent", "mass", "hull_fit", "open_surface", "non_manifold"
  std::string message;
};
struct ObjectCheckRecord {
  std::string object_id;
  std::string source;     // mesh file, or "generated <category>"
  double scale = 1.0;     // applied to the file's coordinates
  std::string up = "z";   // the file's axis rotated to +z
  double extent_m = 0.0;  // longest side of the bounds, O frame
  double mass_kg = 0.0;
  std::string mass_model;  // "areal", "density", "... , mass_kg"
  int hulls = 0;
  int samples = 0;  // surface samples of the fit
  double tolerance_m = 0.001;
  double outside_share = 0.0;   // samples farther than the tolerance outside every hull
  double buried_share = 0.0;    // samples deeper than the tolerance inside a hull
  double overhang_share = 0.0;  // collision surface farther than the tolerance off the object
  double max_outside_m = 0.0, max_buried_m = 0.0, max_overhang_m = 0.0;
  bool meets_goal = true;  // every share within the hull-fit goal (sim's kHullFitGoalShare)
  double load_ms = 0.0;
  std::vector<ObjectNoteRecord> notes;

  int warnings() const;
};

/// What a run is: enough to tell whether two runs are comparable and to resume one.
struct RunInfo {
  std::string name;               // unique in a store; reopening a run by name resumes it
  std::string scenario;           // scenario file path or id
  std::string scenario_hash;      // hash of the scenario file's content
  std::string checkpoint_hash;    // model checkpoint hash
  std::string protocol;           // protocol name + parameters (JSON text)
  uint64_t seed = 0;              // scenario seed (every trial seed derives from it)
  std::string seeds_json = "{}";  // any further seeds, JSON
  std::string bullet_version;
  std::string binary_version;
  std::string created_utc;  // ISO 8601; filled by the store if empty
  /// The pose selections the run trials, in the scenario's order (schema v7, table
  /// run_selections; runs of older stores: raw only).
  std::vector<std::string> selections = {kSelectionRaw};
};

/// Whether a run of these selections is the raw-only run every store before v7 holds (its
/// digests and reports are exactly what they were before selections existed).
bool IsRawOnly(const std::vector<std::string>& selections);

// What a run needs for an exact replay comparison (store schema v3, table run_replay; absent
// for runs of older stores). Written when the run opens; digest and performance when it ends.
struct RunReplayInfo {
  std::string gripper_hash;      // hash of the gripper model (URDF text)
  std::string protocol_name;     // e.g. "shake-v2"
  int physics_version = 0;       // sim's kPhysicsVersion
  std::string fingerprint_json;  // the machine and libraries (CPU, BLAS, OpenMP, LibTorch), JSON
  std::string run_digest;        // RunDigest over trials, maps, clouds; "" until the run ends
  std::string performance_json;  // speed and calibration figures, JSON; "{}" until the run ends
};

}  // namespace affordbench::metrics
