// `affordbench dataset build` and `affordbench dataset stats` (the importer lives in
// cmd_import.cpp and adds itself to the same `dataset` subcommand).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "affordbench/core/dataset.h"
#include "affordbench/core/error.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/trial.h"
#include "commands.h"

namespace affordbench::cli {
namespace {

CLI::App* DatasetCommand(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    if (sub->get_name() == "dataset") return sub;
  }
  CLI::App* dataset = app.add_subcommand(
      "dataset", "Build, inspect or import 3DAP-style datasets (clouds + verified poses)");
  dataset->require_subcommand(1);
  return dataset;
}

void PrintStatsText(const DatasetStats& s, const std::string& dir) {
  std::printf("dataset %s\n", dir.c_str());
  std::printf("  objects %d, categories %d, affordances %d, points per cloud %d\n", s.objects,
              s.categories, s.affordances, s.points_per_cloud);
  std::printf("  verified affordance-specific poses %ld (X_OG of the %s)\n", s.poses,
              s.gripper.c_str());
  std::printf("  splits:");
  for (const auto& [split, n] : s.split_objects) std::printf(" %s %d", split.c_str(), n);
  std::printf("\n\n  %-12s %7s %10s %7s %9s %8s %7s  %s\n", "category", "objects", "candidates",
              "trials", "successes", "success%", "poses", "poses per affordance");
  for (const auto& [category, c] : s.by_category) {
    std::string per;
    for (const auto& [text, n] : c.poses_by_affordance) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "%s%s %.1f", per.empty() ? "" : ", ", text.c_str(),
                    c.objects ? static_cast<double>(n) / c.objects : 0.0);
      per += buf;
    }
    std::printf("  %-12s %7d %10ld %7ld %9ld %7.1f%% %7ld  %s\n", category.c_str(), c.objects,
                c.candidates, c.trials, c.successes,
                c.trials ? 100.0 * c.successes / c.trials : 0.0, c.poses, per.c_str());
  }
  std::printf("\n  (success%% = successes / trials; poses per affordance = mean per object)\n");
}

nlohmann::json StatsJson(const DatasetStats& s) {
  nlohmann::json j;
  j["objects"] = s.objects;
  j["categories"] = s.categories;
  j["affordances"] = s.affordances;
  j["poses"] = s.poses;
  j["points_per_cloud"] = s.points_per_cloud;
  j["gripper"] = s.gripper;
  j["splits"] = s.split_objects;
  nlohmann::json categories = nlohmann::json::object();
  for (const auto& [name, c] : s.by_category) {
    categories[name] = {
        {"objects", c.objects},
        {"candidates", c.candidates},
        {"trials", c.trials},
        {"successes", c.successes},
        {"success_rate", c.trials ? static_cast<double>(c.successes) / c.trials : 0.0},
        {"poses", c.poses},
        {"outcomes", c.outcomes},
        {"poses_by_affordance", c.poses_by_affordance}};
  }
  j["by_category"] = std::move(categories);
  nlohmann::json per = nlohmann::json::object();
  for (const auto& [key, n] : s.poses_per_object_affordance) per[key.first][key.second] = n;
  j["poses_per_object_affordance"] = std::move(per);
  return j;
}

}  // namespace

void AddDatasetCommands(CLI::App& app, int& exit_code) {
  CLI::App* dataset = DatasetCommand(app);

  struct BuildArgs {
    DatasetBuildOptions options;
    std::string protocol_file;
    bool quiet = false;
  };
  auto build_args = std::make_shared<BuildArgs>();
  CLI::App* build = dataset->add_subcommand(
      "build",
      "Generate procedural objects, sample labelled 2048-point clouds and antipodal candidates, "
      "verify them with shake-v2 trials, and keep per affordance the poses whose contacts on both "
      "pads lie on its grasp region. Deterministic for a seed, whatever --threads.");
  build->add_option("--out", build_args->options.out_dir, "Output folder (created)")->required();
  build->add_option("--objects", build_args->options.objects, "Number of objects")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  build
      ->add_option("--candidates", build_args->options.candidates,
                   "Antipodal candidates per object (pre-check survivors are trialled)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  build->add_option("--seed", build_args->options.seed, "Dataset seed")->capture_default_str();
  build->add_option("--threads", build_args->options.threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  build
      ->add_option("--protocol", build_args->protocol_file,
                   "Protocol YAML (default: the built-in shake-v2 defaults)")
      ->check(CLI::ExistingFile);
  build->add_flag("--quiet", build_args->quiet, "No progress bar");
  build->callback([build_args, &exit_code] {
    DatasetBuildOptions options = build_args->options;
    options.progress = !build_args->quiet;
    if (!build_args->protocol_file.empty()) {
      options.protocol = LoadProtocolFile(build_args->protocol_file);
    }
    const auto gripper = GripperModel::Load(GripperModel::DefaultUrdfPath());
    const DatasetBuildSummary s = BuildDataset(options, *gripper);
    std::fprintf(stderr,
                 "dataset build: %d objects, %ld candidates, %ld trials, %ld successes (%.1f%%), "
                 "%ld verified affordance-specific poses in %.1f s -> %s\n",
                 s.objects, s.candidates, s.trials, s.successes,
                 s.trials ? 100.0 * s.successes / s.trials : 0.0, s.poses, s.seconds,
                 options.out_dir.c_str());
    exit_code = kExitOk;
  });

  struct StatsArgs {
    std::string dir;
    bool json = false;
  };
  auto stats_args = std::make_shared<StatsArgs>();
  CLI::App* stats = dataset->add_subcommand(
      "stats",
      "Counts of a dataset: categories, objects, affordances, points, poses per (object, "
      "affordance), candidate success rate per category");
  stats->add_option("dir", stats_args->dir, "Dataset folder (holds manifest.json)")->required();
  stats->add_flag("--json", stats_args->json, "Print JSON instead of a table");
  stats->callback([stats_args, &exit_code] {
    const DatasetManifest manifest = LoadDatasetManifest(stats_args->dir);
    const DatasetStats s = ComputeDatasetStats(manifest);
    if (stats_args->json) {
      std::cout << StatsJson(s).dump(1) << "\n";
    } else {
      PrintStatsText(s, stats_args->dir);
    }
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
