// The AffordBench dataset on disk (a 3DAP-style dataset built by `affordbench dataset build`
// or imported from the official pickle). Layout and rationale: core/README.md.
//
//   DIR/manifest.json          format id + version, seed, objects (id, category, split, files),
//                              affordance vocabulary, held-out phrasings and categories
//   DIR/objects/<id>.ply       the labelled 2048-point cloud (cloud.h)
//   DIR/objects/<id>.grasps.json  every candidate pose with outcome and contacts, and per
//                              affordance the indices of the verified affordance-specific poses
#pragma once

#include <Eigen/Core>
#include <array>
#include <map>
#include <string>
#include <vector>

#include "affordbench/core/cloud.h"
#include "affordbench/core/contact.h"
#include "affordbench/core/pose.h"

namespace affordbench {

inline constexpr const char* kDatasetFormat = "affordbench-dataset";
/// Version 2 added `gripper`. A version-1 manifest is still read: its poses are for the 2F-85,
/// except those of a 3DAP import (source "3dap-import"), which version 1 kept for the Franka hand.
/// Version 3 added each object's `origin` (ObjectOrigin); versions 1 and 2 still read, their
/// objects with an empty origin (kind "").
/// Version 4 added the partial-view copies' origin fields (`view_of`, `view_X_OC`,
/// `view_seen_points`); versions 1-3 still read (no object is a view).
inline constexpr int kDatasetFormatVersion = 4;

/// The gripper a dataset's poses X_OG place (docs/design.md §3). AffordBench executes every pose
/// with the 2F-85; Franka-hand poses (the official 3DAP release's) put the 2F-85 base 26.9 mm
/// too far forward along the approach unless converted (FrankaToRobotiq2f85, core/pose.h).
inline constexpr const char* kGripperRobotiq2f85 = "robotiq-2f85";
inline constexpr const char* kGripperFrankaHand = "franka-hand";

/// Where an object of a dataset came from (manifest version 3; core/README.md).
struct ObjectOrigin {
  std::string kind;          // "procedural", "mesh", "3dap-import", or "" (a version-1/2 manifest)
  std::string generator;     // procedural: the generator, "procedural/<category>"
  uint64_t seed = 0;         // procedural: the seed given to GenerateProceduralObject
  std::string path;          // mesh: the file as given to the build; 3dap-import: the shape id
  std::string content_hash;  // mesh: hash of the file's bytes (hash_algorithm), 16 hex digits
  std::string hash_algorithm;  // mesh: "fnv1a64-splitmix" (metrics::Digest over the bytes)
  std::string parts_rule;      // mesh: the geometric part-label rule that fired, or "none"
  std::string defects;         // procedural: the scan-like defects of its cloud, e.g.
                               // "noise,holes" ("" = none; sim/src/dataset/README.md)
  /// Rotation augmentation: the object this one is a rotated copy of ("" = not a copy), and
  /// the rotation R (quaternion [qx,qy,qz,qw]) taking the source's O to this object's frame:
  /// points p' = R p, poses X'_OG = R X_OG. Its trials are the source's (verified upright).
  std::string rotated_from;
  std::array<double, 4> rotation_xyzw{0, 0, 0, 1};
  /// Partial-view augmentation (version 4): the object this one is a virtual D435 depth view of
  /// ("" = not a view), the camera pose X_OC in the source's O ([qx,qy,qz,qw,tx,ty,tz], scalar
  /// last, metres) and the depth pixels it saw. Points are in the source's O; poses and trials
  /// are the source's.
  std::string view_of;
  std::array<double, 7> view_X_OC{0, 0, 0, 1, 0, 0, 0};
  int64_t view_seen_points = 0;
};

/// One object of a dataset manifest.
struct DatasetObjectEntry {
  std::string id;          // unique, file-name safe
  std::string category;    // e.g. "mug"
  std::string split;       // "train", "val", "test" or "heldout_category"
  std::string cloud_file;  // relative to DIR
  std::string grasps_file;
  ObjectOrigin origin;  // version 3; empty for older manifests
};

/// Sets the entry's files to where builders and the importer write them, from its id:
/// objects/<id>.ply and objects/<id>.grasps.json.
void SetObjectFiles(DatasetObjectEntry& entry);

/// A dataset folder's manifest.json (format in core/README.md).
struct DatasetManifest {
  std::string dir;
  int version = kDatasetFormatVersion;
  uint64_t seed = 0;
  std::string source;  // "procedural", "procedural+mesh", "mesh" or "3dap-import"
  std::vector<DatasetObjectEntry> objects;
  std::vector<std::string> affordances;  // vocabulary (texts), sorted
  /// canonical affordance text -> phrasings never used in training (e.g. "grasp" -> {"grip"})
  std::map<std::string, std::vector<std::string>> heldout_phrasings;
  std::vector<std::string> heldout_categories;
  int points_per_cloud = 2048;
  std::string gripper = kGripperRobotiq2f85;  // kGripperRobotiq2f85 or kGripperFrankaHand
};

/// What the engine trains on: one object's cloud and its verified poses per affordance text.
struct DatasetSample {
  DatasetObjectEntry entry;
  LabelledCloud cloud;
  std::map<std::string, std::vector<Pose7>> poses;  // text -> X_OG as [qx,qy,qz,qw,tx,ty,tz]
  // Every candidate of the grasps file, failures included (the grasp evaluator's training rows):
  // its pose, and per text the indices of the candidates that are its verified poses.
  std::vector<Pose7> candidate_poses;
  std::map<std::string, std::vector<int>> candidate_served;
};

/// One candidate pose and what happened to it.
struct GraspCandidateRecord {
  Pose7 pose{};         // X_OG as [qx,qy,qz,qw,tx,ty,tz], quaternion scalar-last
  std::string outcome;  // trial outcome ("success", "slipped", ...) or "imported"
  // A hard negative (grasps version 3): a copy of an antipodal candidate moved by random noise
  // (dataset build --perturbed), trialled like the others for the grasp evaluator's training.
  bool perturbed = false;
  std::vector<PadContact> contacts_after_close;
  std::vector<PadContact> contacts_final;  // after lift + shake
};

/// DIR/objects/<id>.grasps.json: every candidate of one object, and per affordance text the
/// indices (into `candidates`) of its verified affordance-specific poses.
struct ObjectGrasps {
  std::string object_id;
  std::string category;
  std::string protocol;  // "shake-v2" (or the superseded "shake-v1"), or "none" for imported poses
  std::vector<GraspCandidateRecord> candidates;
  std::map<std::string, std::vector<int>> affordance_poses;  // text -> candidate indices
};

inline constexpr const char* kGraspsFormat = "affordbench-grasps";
/// The grasps file has its own version, independent of the manifest's. Builds between the
/// manifest's version 2 and this split wrote "version": 2 on grasps files identical to version 1;
/// both read. Version 3 adds the optional per-candidate "perturbed" flag.
inline constexpr int kGraspsFormatVersion = 3;

/// Writes atomically; numbers are printed shortest-round-trip so output is byte-stable.
void WriteObjectGrasps(const std::string& path, const ObjectGrasps& grasps);
/// Throws InputError naming the file and field (bad JSON, wrong format id, index out of range).
ObjectGrasps ReadObjectGrasps(const std::string& path);

/// Reads and validates manifest.json. Throws InputError naming the file and field.
DatasetManifest LoadDatasetManifest(const std::string& dir);
void WriteDatasetManifest(const DatasetManifest& manifest);  // atomically, to manifest.dir

/// Throws InputError(manifest.json, "gripper", ...) unless the dataset's poses are for the 2F-85:
/// what the engine learns from them (train) or is scored against (evaluate) is executed by the
/// 2F-85, so poses of another gripper must not be mixed in.
void RequireRobotiq2f85Poses(const DatasetManifest& manifest);

/// Loads the objects of one split ("train", "val", "test", "heldout_category" or "all").
std::vector<DatasetSample> LoadDatasetSplit(const DatasetManifest& manifest,
                                            const std::string& split);

}  // namespace affordbench
