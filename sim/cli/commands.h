// Each `affordbench` subcommand lives in its own cli/cmd_*.cpp and registers itself here.
// A command's callback sets `exit_code`; library errors (InputError) propagate to main(),
// which prints one message and exits 2.
#pragma once

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "affordbench/sim/object.h"
#include "affordbench/sim/object_check.h"

namespace CLI {
class App;
}

namespace affordbench::metrics {
class StreamMerge;
}

namespace affordbench::cli {

void AddTrialCommands(CLI::App& app, int& exit_code);  // trial, bench-trial
void AddObjectCommand(CLI::App& app, int& exit_code);  // object (cmd_object.cpp)

// The mesh flags of `object` and `trial` (cmd_object.cpp): --scale, --up, --mass, --density,
// --strict.
struct MeshFlags {
  std::string scale = "1";
  std::string up = "z";
  double mass_kg = 0.0;
  double density_kg_m3 = 0.0;
  bool strict = false;
};
void AddMeshFlags(CLI::App& command, MeshFlags& flags);
ObjectLoadOptions LoadOptionsFromFlags(const MeshFlags& flags);
// One line per note: "warning: ..." / "info: ...".
void PrintObjectNotes(const ObjectCheck& check, std::FILE* out);
nlohmann::json ObjectCheckJson(const ObjectAsset& asset, const ObjectCheck& check);
// dataset build, dataset stats. Creates the `dataset` subcommand if it does not exist yet (find
// it with app.get_subcommand("dataset") after this call to add more, e.g. import-3dap).
void AddDatasetCommands(CLI::App& app, int& exit_code);
// dataset import-3dap (cmd_import.cpp); `dataset` is the subcommand AddDatasetCommands made.
void AddImport3dapCommand(CLI::App& dataset, int& exit_code);
void AddReportCommands(CLI::App& app, int& exit_code);  // report
void AddEngineCommands(CLI::App& app, int& exit_code);  // train, detect, evaluate (cmd_engine.cpp)
void AddRunCommands(CLI::App& app, int& exit_code);     // run, bench (cmd_run.cpp)
void AddCrosscheckCommand(CLI::App& app, int& exit_code);  // crosscheck (cmd_crosscheck.cpp)
void AddMergeCommand(CLI::App& app, int& exit_code);       // merge (cmd_merge.cpp)
// Merges shard stores into OUT/results.sqlite (metrics/merge.h), prints the per-affordance table
// and (with `report`) writes OUT/report/. `replace`: an existing OUT/results.sqlite is replaced.
// With `stream` (the MPI job's streaming merge, metrics/merge.h), its Finish instead of
// MergeShardStores. Returns the seconds until OUT/results.sqlite was in place (before the report).
double MergeAndReport(const std::vector<std::string>& stores, const std::string& out_dir,
                      bool replace, bool report, metrics::StreamMerge* stream = nullptr);

// `affordbench run` under mpirun (mpi_run.cpp, the only MPI code): rank 0 plans the objects and
// hands them out one at a time, every rank runs its objects into DIR/shards/rank-K.sqlite, rank 0
// merges them into DIR/results.sqlite and writes the report.
struct MpiRunRequest {
  std::string scenario;
  std::string out;
  int threads = -1;  // per rank; -1: the cores over the ranks on this machine
  bool resume = false;
  bool no_report = false;
  bool quiet = false;
  bool merge_at_end = false;  // no streaming merge: the shards merged after the run (as before)
};
// How many processes mpirun started, from its environment (0 when not started by mpirun), and
// whether this binary was built with MPI.
int MpiLaunchSize();
bool MpiBuilt();
int RunMpiJob(const MpiRunRequest& request);         // the exit code
void AddViewCommand(CLI::App& app, int& exit_code);  // view (cmd_view.cpp)

}  // namespace affordbench::cli
