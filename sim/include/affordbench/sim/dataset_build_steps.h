// `affordbench dataset build` in steps, so that one build can be spread over processes
// (`mpirun -np N affordbench dataset build`, sim/cli/mpi_run.cpp) and still write the same
// folder as BuildDataset (dataset_builder.h), which is these steps on one process' threads:
//   1. CheckDatasetOptions, PlanDataset;
//   2. every mesh loaded and checked (LoadDatasetMesh), then SummarizeMeshCheck,
//      ReportMeshChecks and SetMeshHashes, before anything is written (a bad mesh leaves no
//      output);
//   3. every planned object built and its files written (BuildAndWriteObject), in any order and
//      on any process: each object's output depends only on its plan entry and the options;
//   4. the manifest from every object's BuiltObjectFiles in plan order (WriteBuildManifest).
// A separate header from dataset_builder.h, which the runner's stages include.
#pragma once

#include <string>
#include <vector>

#include "affordbench/core/dataset.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/object_check.h"

namespace affordbench {

/// Throws InputError naming the flag for bad build options (no output folder, no objects, ...).
void CheckDatasetOptions(const DatasetBuildOptions& options);

/// One `--meshes` entry loaded and checked as a scenario's `mesh:` entry (LoadCheckedObject),
/// with its file's content hash. Throws InputError naming the file.
struct LoadedDatasetMesh {
  CheckedObject object;
  std::string hash;
};
LoadedDatasetMesh LoadDatasetMesh(const MeshInput& mesh);

/// What a mesh's check says to the user: its plausibility warnings, and with
/// options.strict_meshes the --strict refusal they make ("" when none). Plain text, so that it
/// can travel between processes.
struct MeshCheckReport {
  std::vector<std::string> warnings;
  std::string strict_error;
};
MeshCheckReport SummarizeMeshCheck(const ObjectCheck& check, const DatasetBuildOptions& options);

/// Prints every mesh's warnings to stderr (`warning: ...`, in mesh order, even with --quiet),
/// then throws the first mesh's strict refusal as an InputError, if any.
void ReportMeshChecks(const std::vector<MeshCheckReport>& reports);

/// Records each mesh object's content hash (hashes[k] of options.meshes[k]) in its plan entry.
void SetMeshHashes(std::vector<PlannedObject>& plan, const std::vector<std::string>& hashes);

/// What one built object adds to the manifest and to the summary.
struct BuiltObjectFiles {
  DatasetObjectEntry entry;                // with what the build found (parts rule, defects)
  std::vector<DatasetObjectEntry> copies;  // its rotated copies, then its partial views
  int views = 0;                           // of `copies`, partial views
  std::vector<std::string> affordances;    // its cloud's affordance texts
  int trials = 0, successes = 0;
  long candidates = 0;
  long poses = 0;       // verified poses of the object, summed over its affordances
  long copy_poses = 0;  // the same over its rotated copies
};

/// Builds a planned object (`asset`: its loaded mesh, or null for a procedural object), its
/// rotated copies and its partial views, and writes their clouds and grasps files into
/// options.out_dir/objects/ (each atomically). Thread-safe; deterministic.
BuiltObjectFiles BuildAndWriteObject(const PlannedObject& planned, const ObjectAsset* asset,
                                     const GripperModel& gripper,
                                     const DatasetBuildOptions& options);

/// The manifest of a build (`built[i]` of `plan[i]`, every one present), written atomically to
/// options.out_dir/manifest.json, and the build's counts (`seconds` left 0).
DatasetBuildSummary WriteBuildManifest(const DatasetBuildOptions& options,
                                       const std::vector<PlannedObject>& plan,
                                       const std::vector<BuiltObjectFiles>& built);

/// A BuiltObjectFiles as JSON and back, exactly (between the processes of one build).
std::string BuiltObjectFilesToJson(const BuiltObjectFiles& built);
BuiltObjectFiles BuiltObjectFilesFromJson(const std::string& json);

}  // namespace affordbench
