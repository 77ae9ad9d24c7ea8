// `affordbench dataset import-3dap FILE.pkl --out DIR`: the official 3DAP release into the
// AffordBench dataset format, through the restricted unpickler (nothing in the file runs).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/import_3dap.h"
#include "commands.h"

namespace affordbench::cli {

void AddImport3dapCommand(CLI::App& dataset, int& exit_code) {
  CLI::App* cmd = dataset.add_subcommand(
      "import-3dap",
      "Import the official 3DAP release (full_shape_release.pkl, 3DAPNet ICRA 2024) into the "
      "AffordBench dataset format. The pickle is read by a restricted unpickler that accepts "
      "only plain data and numpy arrays: any other global (os.system, eval, ...) is refused and "
      "nothing in the file is ever executed. 4x4 poses of the Franka hand become 2F-85 poses "
      "[qx,qy,qz,qw,tx,ty,tz] (qw >= 0; same orientation, base 26.9 mm back along the approach "
      "so the grasp centre stays); "
      "affordance names are normalised (wrap_grasp -> wrap grasp, displaY -> display; originals "
      "kept in DIR/import_report.json); objects are split 7:1:2 by a seeded shuffle. The dataset "
      "is written to a temporary folder and moved to DIR only when complete.");
  struct Args {
    std::string pkl;
    std::string out;
    Import3dapOptions options;
    bool quiet = false;
    bool json = false;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("FILE", args->pkl, "the 3DAP pickle (full_shape_release.pkl)")->required();
  cmd->add_option("--out", args->out, "output dataset folder (must not exist, or be empty)")
      ->required();
  cmd->add_option("--seed", args->options.seed, "seed of the 7:1:2 split shuffle")
      ->capture_default_str();
  cmd->add_option("--splits", args->options.splits_file,
                  "text file of '<shape_id> <train|val|test>' lines fixing every object's split "
                  "(e.g. exported from the official code); overrides the shuffle");
  cmd->add_option("--rotation-tolerance", args->options.rotation_tolerance,
                  "max |R^T R - I| entry and |det R - 1| accepted for a pose's rotation")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--binarize-threshold", args->options.binarize_threshold,
                  "binarise fractional labels at this value (label = value >= T) instead of "
                  "refusing them")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("--keep-franka-poses", args->options.keep_franka_poses,
                "keep the release's Franka-hand poses instead of converting them to the 2F-85 "
                "(the dataset records gripper franka-hand; train and evaluate refuse it)");
  cmd->add_flag("--quiet", args->quiet, "no progress bar");
  cmd->add_flag("--json", args->json, "print the summary as JSON");
  cmd->callback([args, &exit_code]() {
    args->options.progress = !args->quiet && !args->json;
    const Import3dapReport r = ImportThreeDap(args->pkl, args->out, args->options);
    if (args->json) {
      nlohmann::json j;
      j["out"] = r.out_dir;
      j["objects"] = r.objects;
      j["categories"] = r.categories;
      j["affordances"] = r.affordances;
      j["poses"] = r.poses;
      j["points_per_cloud"] = r.points_per_cloud;
      j["gripper"] = r.gripper;
      j["splits"] = r.split_objects;
      j["renamed_affordances"] = r.renamed_affordances;
      j["binarised_labels"] = r.binarised_labels;
      j["notes"] = r.notes;
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf(
          "imported %d objects (%d categories, %d affordances, %ld poses for the %s, %d points "
          "per cloud) into %s\n",
          r.objects, r.categories, r.affordances, static_cast<long>(r.poses), r.gripper.c_str(),
          r.points_per_cloud, r.out_dir.c_str());
      std::printf("  splits:");
      for (const auto& [split, n] : r.split_objects) std::printf(" %s %d", split.c_str(), n);
      std::printf("\n");
      for (const auto& [from, to] : r.renamed_affordances) {
        std::printf("  affordance '%s' -> '%s'\n", from.c_str(), to.c_str());
      }
      for (const std::string& note : r.notes) std::printf("  note: %s\n", note.c_str());
    }
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
