// `affordbench dataset build`: procedural objects and mesh files -> labelled clouds ->
// antipodal candidates -> geometric pre-check -> shake-v2 trials -> per affordance the verified
// poses whose contacts on both pads lie on the affordance's grasp region. Output layout:
// core/README.md (dataset.h).
//
// Determinism: procedural object i gets category ProceduralCategories()[i % n] and seed
// DeriveSeed(seed, {i}); mesh object `id` gets DeriveSeed(seed, {HashString("mesh"),
// HashString(id)}); everything about an object derives from its seed, and per-object files are
// written atomically, so the output is byte-identical for any thread count.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "affordbench/core/cloud.h"
#include "affordbench/core/dataset.h"
#include "affordbench/metrics/grasp_stats.h"
#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/mesh_parts.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/trial.h"

namespace affordbench {

class GripperModel;

/// Phrasings never used as training texts, for open-vocabulary tests (canonical -> synonyms).
std::map<std::string, std::vector<std::string>> DefaultHeldoutPhrasings();

/// One mesh file of `--meshes` (a folder of .obj/.ply/.stl, or a list file).
struct MeshInput {
  std::string path;      // the file (a list's relative paths resolved against its folder)
  std::string where;     // for messages: "LIST:line N" or the folder
  std::string id;        // "mesh_<stem>", file-name safe
  std::string category;  // MeshCategoryFromStem(stem), or the list's category=
  ObjectLoadOptions load;
};

/// "mug_2" -> "mug", "book_12" -> "book", "green_cup" -> "green_cup": the stem without a
/// trailing _<digits>.
std::string MeshCategoryFromStem(const std::string& stem);

/// Reads `--meshes`: a folder (its .obj, .ply and .stl files, case-insensitive, sorted by name;
/// not recursive) or a text file with one mesh a line, `PATH [category=C] [scale=S] [up=A]
/// [mass_kg=M]` (`#` starts a comment; relative paths against the list's folder). `defaults`
/// are the load options of entries that do not set them. Throws InputError naming the folder or
/// the list's line (missing file, unknown key, bad value, two meshes with the same id, none).
std::vector<MeshInput> ReadMeshInputs(const std::string& dir_or_list,
                                      const ObjectLoadOptions& defaults = {});

/// A mesh file's content hash as the manifest and `dataset label` record it (16 hex digits of
/// metrics::Digest over the file's bytes), and the name they record for that algorithm.
inline constexpr const char* kMeshHashAlgorithm = "affordbench-digest64";
std::string MeshFileHash(const std::string& path);

/// A mesh object's cloud, as the builder makes it: `dense_samples` surface samples of the mesh
/// (seed), the geometric part rules (LabelMeshParts; with `part_labels` false, none), and the
/// farthest-point thinning to `points`. `dense` and `labels` receive the samples (parts
/// relabelled) and the labels.
LabelledCloud MeshObjectCloud(const std::string& id, const std::string& category,
                              const TriangleMesh& mesh_O, uint64_t seed, int dense_samples,
                              int points, bool part_labels, SurfaceSamples* dense = nullptr,
                              MeshPartLabels* labels = nullptr);

struct DatasetBuildOptions {
  std::string out_dir;
  int objects = 330;  // procedural objects (0 with meshes: meshes only)
  // --shapes: the procedural generator's shape family (procedural.h; README, "Shape families"),
  // recorded as each object's origin.generator ("procedural/<c>" for v1, "procedural-v2/<c>").
  ShapeFamily shapes = kDefaultShapeFamily;
  std::vector<MeshInput> meshes;  // --meshes: built beside the procedural objects, split train
  bool strict_meshes = false;     // a mesh's plausibility warning is an error
  bool part_labels = true;        // label mesh objects' parts by the geometric rules
  // Augmentation (sim/src/dataset/README.md, "Augmentation"): `rotations` random rotations of
  // every object's cloud together with its poses and contacts (extra objects <id>_r<k>, same
  // split; the trials are the upright object's), and the share `defects` of procedural objects
  // whose cloud gets scan-like defects (noise, holes, bumps, facets; physics stays clean).
  int rotations = 0;
  double defects = 0.0;
  // `partial_views` extra objects <id>_v<k> per object: the cloud a virtual D435 depth camera
  // sees of it from a random orbit (sim/depth_camera.h, noise on), labelled from the nearest
  // point of its full cloud, with the object's poses and trials (README, "Augmentation").
  int partial_views = 0;
  int candidates = 500;  // antipodal candidates per object (pre-check survivors are tried)
  // Hard negatives for the grasp evaluator (README, "Perturbed candidates"): per object this
  // many copies of random pre-check-passed antipodal candidates, shifted by N(0, sigma_t) per
  // axis and turned by N(0, sigma_r) about a random axis through the open pads' centre, then
  // pre-checked and trialled like the others; stored flagged `perturbed`. Most fail (what the
  // evaluator must learn to reject); those that hold on a grasp region are verified poses like
  // any other.
  int perturbed = 0;
  double perturb_translation_m = 0.015;
  double perturb_rotation_rad = 0.26;  // 15 degrees
  uint64_t seed = 1;
  int threads = 0;  // 0: std::thread::hardware_concurrency()
  int points_per_cloud = 2048;
  int dense_samples = 16384;  // surface samples before farthest-point thinning
  double contact_tolerance_m = 0.005;
  std::vector<std::string> heldout_categories = {"kettle"};
  std::map<std::string, std::vector<std::string>> heldout_phrasings = DefaultHeldoutPhrasings();
  ProtocolParams protocol;  // shake-v2 defaults
  AntipodalOptions antipodal;
  bool progress = true;
};

/// One object, planned.
struct PlannedObject {
  DatasetObjectEntry entry;  // id, category, split, relative file names, origin (but the hash)
  uint64_t seed = 0;
  int mesh = -1;  // index into options.meshes, or -1 for a procedural object
};

/// Categories, seeds and splits for a build: procedural objects first (7:1:2 per category,
/// held-out categories apart), then the meshes in order (split `train`, or `heldout_category`
/// if their category is held out).
std::vector<PlannedObject> PlanDataset(const DatasetBuildOptions& options);

struct ObjectBuildResult {
  DatasetObjectEntry entry;
  LabelledCloud cloud;
  ObjectGrasps grasps;
  SamplerCounts sampler;
  int trials = 0;
  int successes = 0;
};

/// Scan-like defects on surface samples (in place; labels travel with the samples): `kinds`
/// is a subset of "noise", "holes", "bumps", "facets" (README, "Augmentation").
void ApplyScanDefects(SurfaceSamples* samples, const std::vector<std::string>& kinds,
                      uint64_t seed);

/// The k-th (1-based) rotated copy of a built object: cloud points and normals, poses and
/// contacts rotated by a uniformly random rotation drawn from (object seed, k); id <id>_r<k>.
ObjectBuildResult RotatedCopy(const ObjectBuildResult& built, uint64_t object_seed, int k);

/// The k-th (1-based) partial-view copy of a built object whose surface is `mesh_O`: the cloud
/// a virtual D435 (noise on) sees from azimuth U[0, 360) deg, elevation U[10, 60] deg, distance
/// U[0.35, 0.7] m around the centre of the mesh's bounds, drawn from (object seed, k) (redrawn,
/// at most 8 times, while a draw sees nothing), thinned or filled to the cloud's size and
/// labelled from the nearest point of the full cloud; poses and trials are the object's. Id
/// <id>_v<k>. Throws InputError naming the object if no draw sees it.
ObjectBuildResult PartialViewCopy(const ObjectBuildResult& built, const TriangleMesh& mesh_O,
                                  uint64_t object_seed, int k);

/// Builds one procedural object end to end in memory (no files). Thread-safe; deterministic.
ObjectBuildResult BuildDatasetObject(const PlannedObject& planned, const GripperModel& gripper,
                                     const DatasetBuildOptions& options);

/// Builds one mesh object from its loaded asset (LoadCheckedObject): cloud and part labels
/// (MeshObjectCloud), candidates and verification as for procedural objects, starting 80 % of
/// attempts on the grasp regions (and half of the candidates on `grasp`'s region when a part
/// rule made it a handle). Thread-safe; deterministic.
ObjectBuildResult BuildMeshDatasetObject(const PlannedObject& planned, const ObjectAsset& asset,
                                         const GripperModel& gripper,
                                         const DatasetBuildOptions& options);

/// The affordances (texts) whose grasp region a trial's contacts lie on, after the close and
/// after the shake, by the pads-in-region rule at the curation threshold
/// (metrics::kCurationPadRule: every contact of both pads matched within `tolerance_m` to a
/// grasp-region point); empty unless the outcome is "success". `index` is built on
/// `cloud.points`.
std::vector<std::string> AffordancesServedBy(const GraspCandidateRecord& record,
                                             const LabelledCloud& cloud,
                                             const metrics::CloudIndex& index, double tolerance_m);

/// The dataset's verification of one object's candidates, shared by the builder and the
/// runner's ground-truth poses: every candidate the pre-check passed is trialled from its 7-D
/// pose (so re-running a recorded pose reproduces the trial), and each success is listed under
/// every affordance of `cloud` it serves (AffordancesServedBy). `affordance_poses` has an entry,
/// possibly empty, for every affordance of `cloud`. Trials run on `threads` threads; the result
/// does not depend on it.
struct VerifiedCandidates {
  std::vector<GraspCandidateRecord> candidates;              // one per input candidate, in order
  std::map<std::string, std::vector<int>> affordance_poses;  // text -> indices into candidates
  int trials = 0;
  int successes = 0;
};
VerifiedCandidates VerifyCandidates(const std::vector<GraspCandidate>& candidates,
                                    const ObjectAsset& asset, const LabelledCloud& cloud,
                                    const GripperModel& gripper, const ProtocolParams& protocol,
                                    double tolerance_m, int threads = 1);

struct DatasetBuildSummary {
  int objects = 0;
  int mesh_objects = 0;    // of `objects`, built from meshes (not counting rotated copies)
  int rotated_copies = 0;  // of `objects`, rotation augmentation
  int partial_views = 0;   // of `objects`, partial-view augmentation
  long candidates = 0;
  long trials = 0;
  long successes = 0;
  long poses = 0;  // verified affordance-specific poses, summed over (object, affordance)
  double seconds = 0.0;
};

/// Builds the whole dataset into options.out_dir (created if missing). Throws InputError for
/// bad options or an unwritable folder.
DatasetBuildSummary BuildDataset(const DatasetBuildOptions& options, const GripperModel& gripper);

/// `affordbench dataset stats`.
struct CategoryStats {
  int objects = 0;
  long candidates = 0;
  long trials = 0;  // candidates that passed the pre-check and were run
  long successes = 0;
  long poses = 0;
  std::map<std::string, long> outcomes;             // outcome -> count (incl. precheck_collision)
  std::map<std::string, long> poses_by_affordance;  // text -> poses summed over objects
  // The longest side of each object's cloud bounds (rotated and partial-view copies not
  // counted), metres: smallest, largest and sum over `sized` objects.
  int sized = 0;
  double extent_min_m = 0.0, extent_max_m = 0.0, extent_sum_m = 0.0;
};

struct DatasetStats {
  int objects = 0;
  std::map<std::string, int> origin_objects;  // origin kind ("" for version 1/2) -> objects
  std::map<std::string, int> shape_objects;   // procedural objects per shape family ("v1", "v2")
  int rotated_copies = 0;  // objects that are rotated copies (their candidates not counted)
  int partial_views = 0;   // objects that are partial-view copies (neither counted)
  int categories = 0;
  int affordances = 0;
  long poses = 0;
  int points_per_cloud = 0;
  std::string gripper;                       // the gripper the poses are for
  std::map<std::string, int> split_objects;  // split -> objects
  std::map<std::string, CategoryStats> by_category;
  /// (object id, affordance text) -> verified poses, for every affordance the object has.
  std::map<std::pair<std::string, std::string>, long> poses_per_object_affordance;
};

/// Reads every object's files (validating them) and counts.
DatasetStats ComputeDatasetStats(const DatasetManifest& manifest);

}  // namespace affordbench
