// `affordbench dataset build`, `dataset stats` and `dataset label` (the importer lives in
// cmd_import.cpp and adds itself to the same `dataset` subcommand).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "affordbench/core/dataset.h"
#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/parallel.h"
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object_check.h"
#include "affordbench/sim/trial.h"
#include "commands.h"
#include "mpi_dataset.h"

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
  std::printf(
      "\n  rotated copies %d, partial-view copies %d (their candidates are their sources')\n  "
      "origins:",
      s.rotated_copies, s.partial_views);
  for (const auto& [kind, n] : s.origin_objects) {
    std::printf(" %s %d", kind.empty() ? "unrecorded" : kind.c_str(), n);
  }
  if (!s.shape_objects.empty()) {
    std::printf("\n  procedural shape families:");
    for (const auto& [family, n] : s.shape_objects) std::printf(" %s %d", family.c_str(), n);
  }
  std::printf("\n\n  %-12s %7s %10s %7s %9s %8s %7s %11s  %s\n", "category", "objects",
              "candidates", "trials", "successes", "success%", "poses", "size cm",
              "poses per affordance");
  for (const auto& [category, c] : s.by_category) {
    std::string per;
    for (const auto& [text, n] : c.poses_by_affordance) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "%s%s %.1f", per.empty() ? "" : ", ", text.c_str(),
                    c.objects ? static_cast<double>(n) / c.objects : 0.0);
      per += buf;
    }
    char size[32];
    std::snprintf(size, sizeof(size), "%.1f-%.1f", 100.0 * c.extent_min_m, 100.0 * c.extent_max_m);
    std::printf("  %-12s %7d %10ld %7ld %9ld %7.1f%% %7ld %11s  %s\n", category.c_str(), c.objects,
                c.candidates, c.trials, c.successes,
                c.trials ? 100.0 * c.successes / c.trials : 0.0, c.poses, size, per.c_str());
  }
  std::printf(
      "\n  (success%% = successes / trials; size = smallest-largest longest side of the clouds' "
      "bounds; poses per affordance = mean per object)\n");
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
  nlohmann::json origins = nlohmann::json::object();
  for (const auto& [kind, n] : s.origin_objects) origins[kind.empty() ? "unrecorded" : kind] = n;
  j["origins"] = std::move(origins);
  j["shape_families"] = s.shape_objects;
  j["rotated_copies"] = s.rotated_copies;
  j["partial_views"] = s.partial_views;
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
        {"poses_by_affordance", c.poses_by_affordance},
        {"extent_m",
         {{"min", c.extent_min_m},
          {"max", c.extent_max_m},
          {"mean", c.sized ? c.extent_sum_m / c.sized : 0.0}}}};
  }
  j["by_category"] = std::move(categories);
  nlohmann::json per = nlohmann::json::object();
  for (const auto& [key, n] : s.poses_per_object_affordance) per[key.first][key.second] = n;
  j["poses_per_object_affordance"] = std::move(per);
  return j;
}

// The load options of `--meshes` entries that do not set their own (--mesh-scale, --mesh-up;
// checked here, so that a message names the flag).
ObjectLoadOptions MeshLoadDefaults(const std::string& scale, const std::string& up) {
  ObjectLoadOptions load;
  load.scale = ParseScale(scale, "--mesh-scale");
  UpAxisRotation(up, "--mesh-up");
  load.up = up;
  return load;
}

}  // namespace

void AddDatasetCommands(CLI::App& app, int& exit_code) {
  CLI::App* dataset = DatasetCommand(app);

  struct BuildArgs {
    DatasetBuildOptions options;
    std::string protocol_file;
    std::string meshes, mesh_scale = "m", mesh_up = "z";
    std::string shapes = "v1";
    bool no_part_labels = false;
    bool quiet = false;
  };
  auto build_args = std::make_shared<BuildArgs>();
  CLI::App* build = dataset->add_subcommand(
      "build",
      "Generate procedural objects (and load --meshes), sample labelled 2048-point clouds and "
      "antipodal candidates, verify them with shake-v2 trials, and keep per affordance the poses "
      "whose contacts on both pads lie on its grasp region. Deterministic for a seed, whatever "
      "--threads. Under mpirun the ranks share the objects and write the same folder.");
  build->add_option("--out", build_args->options.out_dir, "Output folder (created)")->required();
  build
      ->add_option("--objects", build_args->options.objects,
                   "Number of procedural objects (0: only --meshes)")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  build->add_option(
      "--meshes", build_args->meshes,
      "Mesh files to build beside the procedural objects (split train): a folder of "
      ".obj/.ply/.stl, or a text file with one `PATH [category=C] [scale=S] [up=A] [mass_kg=M]` "
      "a line. Category: the file-name stem without a trailing _N (mug_2.obj -> mug). Each is "
      "loaded and checked as a scenario's mesh: entry; the manifest records its path and hash");
  build
      ->add_option("--mesh-scale", build_args->mesh_scale,
                   "the meshes' unit: m, cm, mm, in or a factor (a list's scale= overrides)")
      ->capture_default_str();
  build
      ->add_option("--mesh-up", build_args->mesh_up,
                   "the meshes' up axis: z, y, x, -z, -y, -x (a list's up= overrides)")
      ->capture_default_str();
  build->add_flag("--strict", build_args->options.strict_meshes,
                  "a mesh's plausibility warning (size, mass, hull fit) is an error (exit 2)");
  build
      ->add_option("--rotations", build_args->options.rotations,
                   "Rotation augmentation: K random rotations of every object's cloud together "
                   "with its poses (extra objects <id>_r<k>, same split; trials stay upright)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  build
      ->add_option("--partial-views", build_args->options.partial_views,
                   "Partial-view augmentation: K clouds per object as a RealSense D435 would see "
                   "it (virtual depth camera, noise on, random orbit: azimuth 0-360 deg, "
                   "elevation 10-60 deg, distance 0.35-0.7 m), labelled from the nearest point "
                   "of its full cloud, with its poses (extra objects <id>_v<k>, same split)")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  build
      ->add_option("--defects", build_args->options.defects,
                   "Share of procedural objects whose cloud gets scan-like defects (noise, holes, "
                   "bumps, facets); the physics stays on the clean object")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  build
      ->add_option("--perturbed", build_args->options.perturbed,
                   "Hard negatives for the grasp evaluator: per object, K copies of antipodal "
                   "candidates moved by random noise (1.5 cm, 15 deg), trialled and stored "
                   "flagged `perturbed`")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  build
      ->add_option("--shapes", build_args->shapes,
                   "Procedural shape family: v1 (the original generator) or v2 (more sub-shapes "
                   "per category, sizes across 5-30 cm); recorded as each object's "
                   "origin.generator")
      ->capture_default_str();
  build->add_flag("--no-part-labels", build_args->no_part_labels,
                  "do not label mesh objects' parts by the geometric rules (grasp only)");
  build
      ->add_option("--candidates", build_args->options.candidates,
                   "Antipodal candidates per object (pre-check survivors are trialled)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  build->add_option("--seed", build_args->options.seed, "Dataset seed")->capture_default_str();
  build
      ->add_option("--threads", build_args->options.threads,
                   "Worker threads (0 = all cores; under mpirun, per rank: 0 = the machine's "
                   "cores over its ranks)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  build
      ->add_option("--protocol", build_args->protocol_file,
                   "Protocol YAML (default: the built-in shake-v2 defaults)")
      ->check(CLI::ExistingFile);
  build->add_flag("--quiet", build_args->quiet, "No progress bar");
  build->callback([build_args, &exit_code] {
    auto read_options = [build_args] {
      DatasetBuildOptions options = build_args->options;
      options.progress = !build_args->quiet;
      options.part_labels = !build_args->no_part_labels;
      options.shapes = ParseShapeFamily(build_args->shapes, "--shapes", "");
      if (!build_args->protocol_file.empty()) {
        options.protocol = LoadProtocolFile(build_args->protocol_file);
      }
      if (!build_args->meshes.empty()) {
        options.meshes = ReadMeshInputs(
            build_args->meshes, MeshLoadDefaults(build_args->mesh_scale, build_args->mesh_up));
      }
      return options;
    };
    const int launched = MpiLaunchSize();
    if (launched > 1) {  // under mpirun: the ranks share the objects (mpi_dataset.cpp)
      if (!MpiBuilt()) {
        throw InputError("mpirun", "",
                         "this affordbench was built without MPI (libopenmpi-dev missing at "
                         "configure time, or AFFORDBENCH_WITH_MPI=OFF): " +
                             std::to_string(launched) +
                             " processes would each build the whole dataset. Rebuild after "
                             "scripts/setup.sh, or build on one machine");
      }
      exit_code = RunMpiDatasetBuild({read_options, build_args->quiet});
      return;
    }
    const DatasetBuildOptions options = read_options();
    const auto gripper = GripperModel::Load(GripperModel::DefaultUrdfPath());
    const DatasetBuildSummary s = BuildDataset(options, *gripper);
    std::fprintf(stderr,
                 "dataset build: %d objects (%d from meshes, %d rotated copies, %d partial "
                 "views), %ld "
                 "candidates, %ld trials, %ld successes (%.1f%%), %ld verified "
                 "affordance-specific poses in %.1f s -> %s\n",
                 s.objects, s.mesh_objects, s.rotated_copies, s.partial_views, s.candidates,
                 s.trials, s.successes, s.trials ? 100.0 * s.successes / s.trials : 0.0, s.poses,
                 s.seconds, options.out_dir.c_str());
    exit_code = kExitOk;
  });

  struct LabelArgs {
    std::string meshes, out, mesh_scale = "m", mesh_up = "z";
    uint64_t seed = 1;
    int threads = 0;
    bool quiet = false;
  };
  auto label_args = std::make_shared<LabelArgs>();
  CLI::App* label = dataset->add_subcommand(
      "label",
      "Label meshes for evaluation only (never added to a dataset): for each mesh a 2048-point "
      "cloud with the geometric part rules' affordance labels, OUT/<stem>.ply in the file's axes "
      "(a scenario mesh: entry's `labels:`), and OUT/labels.json naming the rule and the parts "
      "each mesh got. A mesh no rule fits gets `grasp` on the whole object.");
  label
      ->add_option("--meshes", label_args->meshes,
                   "A folder of .obj/.ply/.stl or a list file "
                   "(as for `dataset build --meshes`)")
      ->required();
  label->add_option("--out", label_args->out, "Output folder (created)")->required();
  label->add_option("--mesh-scale", label_args->mesh_scale, "the meshes' unit")
      ->capture_default_str();
  label->add_option("--mesh-up", label_args->mesh_up, "the meshes' up axis")->capture_default_str();
  label->add_option("--seed", label_args->seed, "Cloud sampling seed")->capture_default_str();
  label->add_option("--threads", label_args->threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  label->add_flag("--quiet", label_args->quiet, "No progress bar");
  label->callback([label_args, &exit_code] {
    const std::vector<MeshInput> meshes = ReadMeshInputs(
        label_args->meshes, MeshLoadDefaults(label_args->mesh_scale, label_args->mesh_up));
    struct Labelled {
      LabelledCloud cloud;
      MeshPartLabels labels;
      std::string hash;
    };
    std::vector<Labelled> out(meshes.size());
    ProgressBar bar("dataset label", meshes.size(), "meshes", !label_args->quiet);
    ParallelFor(
        meshes.size(),
        label_args->threads > 0 ? label_args->threads
                                : static_cast<int>(std::thread::hardware_concurrency()),
        [&](size_t k) {
          const MeshInput& m = meshes[k];
          out[k].hash = MeshFileHash(m.path);
          const ObjectAsset asset = LoadObjectMesh(m.path, m.load);
          DatasetBuildOptions defaults;
          out[k].cloud = MeshObjectCloud(
              m.id, m.category, asset.mesh,
              DeriveSeed(label_args->seed, {HashString("label"), HashString(m.id)}),
              defaults.dense_samples, defaults.points_per_cloud, true, nullptr, &out[k].labels);
          // Back to the file's axes (metres), as a scenario's `labels:` is read.
          const Eigen::Matrix3f R_FO = asset.R_OF.transpose().cast<float>();
          for (Eigen::Vector3f& p : out[k].cloud.points) p = R_FO * p;
          for (Eigen::Vector3f& n : out[k].cloud.normals) n = R_FO * n;
        },
        [&] { bar.Advance(); });
    bar.Finish();
    CreateDirectories(label_args->out, "--out");
    nlohmann::json summary;
    summary["format"] = "affordbench-mesh-labels";
    summary["version"] = 1;
    summary["seed"] = label_args->seed;
    summary["note"] = "evaluation data: never train on these meshes";
    nlohmann::json objects = nlohmann::json::array();
    for (size_t k = 0; k < meshes.size(); ++k) {
      const std::string stem = std::filesystem::path(meshes[k].path).stem().string();
      const std::string cloud_file = stem + ".ply";
      WriteCloudPly(label_args->out + "/" + cloud_file, out[k].cloud);
      // Share of the surface samples per part.
      const MeshPartLabels& labels = out[k].labels;
      std::vector<long> per_part(labels.object.parts.size(), 0);
      for (int p : labels.part) ++per_part[p];
      nlohmann::json parts = nlohmann::json::object();
      for (size_t p = 0; p < per_part.size(); ++p) {
        parts[labels.object.parts[p].name] =
            labels.part.empty() ? 0.0 : static_cast<double>(per_part[p]) / labels.part.size();
      }
      nlohmann::json affordances = nlohmann::json::object();
      for (const AffordanceLabels& a : out[k].cloud.affordances) {
        long region = 0, grasp_region = 0;
        for (uint8_t v : a.region) region += v;
        for (uint8_t v : a.grasp_region) grasp_region += v;
        affordances[a.text] = {{"region_points", region}, {"grasp_region_points", grasp_region}};
      }
      objects.push_back({{"mesh", meshes[k].path},
                         {"content_hash", out[k].hash},
                         {"hash_algorithm", kMeshHashAlgorithm},
                         {"id", meshes[k].id},
                         {"category", meshes[k].category},
                         {"rule", out[k].labels.rule},
                         {"part_share", parts},
                         {"labels", cloud_file},
                         {"affordances", affordances}});
      std::fprintf(stderr, "%s: %s %s\n", meshes[k].path.c_str(), labels.rule.c_str(),
                   parts.dump().c_str());
    }
    summary["objects"] = std::move(objects);
    WriteFileAtomic(label_args->out + "/labels.json", summary.dump(1) + "\n");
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
