// Each `affordbench` subcommand lives in its own cli/cmd_*.cpp and registers itself here.
// A command's callback sets `exit_code`; library errors (InputError) propagate to main(),
// which prints one message and exits 2.
#pragma once

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "affordbench/sim/object.h"
#include "affordbench/sim/object_check.h"

namespace CLI {
class App;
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

}  // namespace affordbench::cli
