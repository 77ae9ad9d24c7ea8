// Import of the official 3DAP release (`full_shape_release.pkl`, 3DAPNet ICRA 2024) into the
// AffordBench dataset format (core/dataset.h, core/cloud.h).
//
// Input layout (docs/3dapnet.md, "Data"): a pickled list of dicts
//   "shape_id"        str (or int)
//   "semantic class"  str, e.g. "Mug"
//   "affordance"      list of str: the affordances present (only these are imported)
//   "full_shape"      {"coordinate": (N, 3) float array, O frame,
//                      "label": {affordance: (N,) or (N, 1) array of exactly 0/1}}
//   "pose"            {affordance: list of 4x4 arrays, or a (K, 4, 4) array}; X_OG of a Franka
//                     hand (approach +z of G, fingers along +-x, TCP 0.1034 m along +z)
// read with the restricted unpickler (sim/src/dataset/pickle.h): nothing in the file is executed.
//
// Output: DIR/manifest.json (source "3dap-import", gripper "robotiq-2f85"), DIR/objects/<id>.ply
// and DIR/objects/<id>.grasps.json (poses as [qx,qy,qz,qw,tx,ty,tz], qw >= 0, outcome
// "imported", protocol "none"), and DIR/import_report.json (original names, split method,
// notes). The Franka-hand poses are converted to the 2F-85 base (FrankaToRobotiq2f85: the same
// orientation, the base 26.9 mm further back along the approach, so both grippers' grasp
// centres coincide) unless keep_franka_poses, which records gripper "franka-hand" instead (a
// dataset train and evaluate refuse: the 2F-85 would execute those poses 26.9 mm off). Everything
// is written into a temporary folder beside DIR and renamed into place at the end, so a failure
// leaves no partial dataset.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace affordbench {

struct Import3dapOptions {
  // Seeds the 7:1:2 by-object split shuffle (DeriveSeed + Rng of core/random.h). This is not
  // Python's random.shuffle, so it cannot reproduce the official code's split; see
  // `splits_file` for that.
  uint64_t seed = 1;
  // Optional "shape_id split" lines (split = train, val or test) that fix every object's split,
  // e.g. exported once from the official code; overrides the shuffle.
  std::string splits_file;
  // A pose's rotation must satisfy max|R^T R - I| <= tol and |det R - 1| <= tol, and its last
  // row must be (0, 0, 0, 1) within tol.
  double rotation_tolerance = 1e-3;
  // < 0: labels must be exactly 0 or 1 (the official code treats anything else as neither).
  // >= 0: binarise instead (label = value >= threshold), and say so in the report.
  double binarize_threshold = -1.0;
  // Keep the release's Franka-hand poses as they are (manifest gripper "franka-hand") instead
  // of converting them to the 2F-85.
  bool keep_franka_poses = false;
  bool progress = true;  // progress bar on stderr while writing
};

struct Import3dapReport {
  std::string out_dir;
  int objects = 0;
  int categories = 0;
  int affordances = 0;  // distinct normalised texts
  int64_t poses = 0;    // all imported (object, affordance) poses
  int points_per_cloud = 0;
  std::string gripper;  // the gripper the written poses are for (manifest "gripper")
  std::map<std::string, int> split_objects;                // split -> objects
  std::map<std::string, std::string> renamed_affordances;  // original -> normalised text
  std::map<std::string, std::string> renamed_categories;   // original -> normalised
  std::map<std::string, std::string> renamed_ids;          // original shape_id -> object id
  int64_t binarised_labels = 0;    // fractional label values binarised (binarize_threshold >= 0)
  std::vector<std::string> notes;  // non-fatal observations (ignored extra labels, ...)
};

// Reads `pkl_path` and writes the dataset to `out_dir`, which must not exist or be an empty
// folder. Throws InputError naming the file and the field (e.g. "[3] shape_id '1a2b'
// pose['grasp'][7]") on anything malformed; nothing is left at `out_dir` then.
Import3dapReport ImportThreeDap(const std::string& pkl_path, const std::string& out_dir,
                                const Import3dapOptions& options = {});

// 3DAP label -> AffordBench text: trimmed, lower case, '_' as a space, single spaces
// ("wrap_grasp" -> "wrap grasp", "displaY" -> "display").
std::string NormaliseAffordanceText(const std::string& original);

}  // namespace affordbench
