// Scenario files: what `affordbench run` executes and `affordbench bench` regresses on.
// Schema and examples: scenarios/README.md. Every key is checked: an unknown key, a wrong type,
// an out-of-range value or a missing file is an InputError naming the file, the line and the
// key path (e.g. "scenarios/x.yaml:7: objects[1].mesh.scale: expected a number > 0, got -1").
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "affordbench/sim/trial.h"

namespace affordbench {

/// `n` procedural instances of a category (sim/src/dataset), seeded.
struct GeneratedObjectsSpec {
  std::string category;
  int count = 1;
  uint64_t seed = 0;
  std::string shapes = "v1";  // the generator's shape family (procedural.h): "v1" or "v2"
};

/// A user mesh. O is the mesh's own frame after `scale`. `labels` optionally names a labelled
/// PLY cloud in O (core/README.md) that supplies ground-truth regions; without it, metrics that
/// need ground truth are reported as missing for this object.
struct MeshObjectSpec {
  std::string id;              // defaults to the file's stem
  std::string file;            // resolved path
  double scale = 1.0;          // `scale`: m, cm, mm, in or a number (ParseScale)
  std::string up = "z";        // the file's up axis (UpAxisRotation); applied to mesh and labels
  double mass_kg = 0.0;        // > 0: the object's mass (ObjectLoadOptions::mass_kg)
  double density_kg_m3 = 0.0;  // > 0: a solid of this density; 0: the areal default
  std::string labels;          // resolved path or empty
  std::string category;        // free text for grouping; defaults to "mesh"
};

/// What the engine is shown of an object (`view`): the full 2048-point cloud (today's default)
/// or a partial view of a virtual depth camera (sim/depth_camera.h). Plain data: the runner
/// renders it.
struct ViewSpec {
  bool full = true;
  std::string camera = "d435";  // the only camera model so far
  double azimuth_deg = 0.0;     // about +z of O, from +x
  double elevation_deg = 30.0;  // above the xy plane of O
  double distance_m = 0.5;      // from the centre of the object's bounds
  bool noise = false;           // the D435 noise model (seeded per object and view)
  bool has_X_OC = false;        // `X_OC` given: the camera pose instead of the orbit
  std::array<double, 7> X_OC{0, 0, 0, 1, 0, 0, 0};  // [qx,qy,qz,qw,tx,ty,tz], scalar last
  std::string name = "full";  // "full", or `name`, or d435_az<a>_el<e>_d<d>[_noise] / d435_xoc<i>
};

/// One `objects` entry: generated instances or a mesh.
struct ObjectSpec {
  enum class Kind { kGenerated, kMesh };
  Kind kind = Kind::kGenerated;
  GeneratedObjectsSpec generated;
  MeshObjectSpec mesh;
  std::vector<ViewSpec> views;  // `view` of this entry; empty: the scenario's
  std::string where;  // "file:line objects[i]", for errors found later (e.g. unknown category)
};

/// A free-text query. `ground_truth` names the object's labelled affordance that the text means
/// (default: the text itself), so that unseen phrasings ("grip") are scored against "grasp".
struct QuerySpec {
  std::string text;
  std::string ground_truth;
};

/// Default `sampler.steps` of the `fast` sampler (engine::DefaultSamplerSteps; sim/ does not
/// include the engine).
inline constexpr int kFastSamplerDefaultSteps = 10;

/// Default `sampler.pool_steps` for `steps`: 60 %, rounded up (engine::PoolSamplerSteps).
inline constexpr int DefaultPoolSteps(int steps) { return (3 * steps + 4) / 5; }

/// The engine's pose sampler settings (`sampler`).
struct SamplerSpec {
  // "fast" (the default: DPM-Solver++ 2M on the fused denoiser, `steps` steps, default 10),
  // "ddim" (deterministic, `steps` steps, default 50) or "ddpm" (1000 steps, the paper's).
  std::string name = "fast";
  int steps = kFastSamplerDefaultSteps;
  double guidance = 0.2;  // classifier-free guidance w: (w+1) eps_cond - w eps_uncond
  /// How the engine picks the poses it returns (engine::Selection's names): "raw" (the
  /// sampler's first draws, the paper's method) or "evaluator" (oversample, drop poses whose
  /// open gripper contains a cloud point, keep the best-scored). Several: one run trials every
  /// listed selection on the same objects, queries and detection seed. Unique, in file order.
  std::vector<std::string> select = {"raw"};
  int oversample = 4;    // evaluator: candidates drawn per returned pose (>= 1)
  int refine_steps = 0;  // evaluator: gradient-ascent steps on the evaluator's score (>= 0)
  /// evaluator: the oversampled draws' steps (default 60 % of `steps`, rounded up) and
  /// guidance (default 0: text-conditioned, unguided). The raw selection keeps steps/guidance.
  int pool_steps = DefaultPoolSteps(kFastSamplerDefaultSteps);
  double pool_guidance = 0.0;
};

/// A parsed, validated scenario file: everything a run needs to be reproduced.
struct Scenario {
  std::string name;    // defaults to the file's stem
  std::string source;  // the file it was read from
  uint64_t seed = 0;
  int threads = 0;    // 0: all cores
  std::string model;  // checkpoint path (default: the shipped model)
  std::vector<ObjectSpec> objects;
  /// `view`: the views every object is run under (a list sweeps them; each (object, view) is
  /// its own run object, id "<object>@<view name>" unless the view is full). Default: full.
  std::vector<ViewSpec> views{ViewSpec{}};
  std::vector<QuerySpec> queries;
  int poses_per_query = 8;
  /// Antipodal candidates per (labelled object, ground-truth affordance) that the dataset
  /// builder's verification trials to give the run ground-truth poses (for mCR and mESM);
  /// 0: none, the pose metrics stay n/a.
  int ground_truth_candidates = 0;
  SamplerSpec sampler;
  ProtocolParams protocol;
  std::string out_dir;  // default "runs/<name>"
  bool report = true;   // write DIR/report/ at the end
  bool strict = false;  // `strict`: an object's plausibility warning stops the run (exit 2)
};

/// Relative paths in a scenario are resolved against the scenario file's folder, then against
/// the data root (DataRoot(), which holds assets/); the first that exists wins.
Scenario LoadScenario(const std::string& path);
Scenario ParseScenario(const std::string& yaml_text, const std::string& source,
                       const std::string& base_dir);

}  // namespace affordbench
