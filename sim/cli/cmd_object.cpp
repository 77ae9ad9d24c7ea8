// `affordbench object MESH`: what the physics will see of a mesh (collision hulls, volumes,
// mass) and how well the hulls fit its surface, plus the plausibility checks of a first run.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/object_check.h"
#include "commands.h"

namespace affordbench::cli {
namespace {

struct ObjectOptions {
  std::string mesh, scale = "1", hulls_out;
  double density = 0.0;
  bool json = false, strict = false;
};

double Milliseconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since)
      .count();
}

const char* LevelName(ObjectNote::Level level) {
  return level == ObjectNote::Level::kWarning ? "warning" : "info";
}

}  // namespace

nlohmann::json ObjectCheckJson(const ObjectAsset& asset, const ObjectCheck& check) {
  nlohmann::json notes = nlohmann::json::array();
  for (const ObjectNote& n : check.notes) {
    notes.push_back({{"level", LevelName(n.level)}, {"code", n.code}, {"message", n.message}});
  }
  int min_vertices = 0, max_vertices = 0;
  for (size_t k = 0; k < asset.parts.size(); ++k) {
    const int n = static_cast<int>(asset.parts[k].hull_vertices.size());
    min_vertices = k == 0 ? n : std::min(min_vertices, n);
    max_vertices = std::max(max_vertices, n);
  }
  const Eigen::Vector3d size = asset.bounds_O.sizes();
  return {{"object", asset.name},
          {"scale", asset.scale},
          {"extent_m", {size.x(), size.y(), size.z()}},
          {"triangles", asset.mesh.triangles.size()},
          {"vertices", asset.mesh.vertices.size()},
          {"boundary_edges", asset.boundary_edges},
          {"nonmanifold_edges", asset.nonmanifold_edges},
          {"volume_m3", asset.volume_m3},
          {"volume_method", asset.volume_method},
          {"hull_union_volume_m3", check.fit.union_volume_m3},
          {"hull_sum_volume_m3", asset.collision_volume_m3},
          {"convex_hull_volume_m3", asset.hull_volume_m3},
          {"density_kg_m3", asset.density_kg_m3},
          {"mass_kg", asset.mass_kg},
          {"hulls", asset.parts.size()},
          {"hull_vertices_min", min_vertices},
          {"hull_vertices_max", max_vertices},
          {"fit",
           {{"samples", check.fit.samples},
            {"samples_interior", check.fit.samples_interior},
            {"tolerance_m", check.fit.tolerance_m},
            {"outside_share", check.fit.outside_share},
            {"max_outside_m", check.fit.max_outside_m},
            {"buried_share", check.fit.buried_share},
            {"max_buried_m", check.fit.max_buried_m},
            {"goal_share", kHullFitGoalShare},
            {"meets_goal", check.fit.MeetsGoal()}}},
          {"warnings", check.Warnings()},
          {"notes", notes}};
}

void AddObjectCommand(CLI::App& app, int& exit_code) {
  auto opt = std::make_shared<ObjectOptions>();
  CLI::App* cmd = app.add_subcommand(
      "object",
      "Check a mesh before a run: what the physics will see of it (collision hulls, volumes, "
      "mass) and how well the hulls fit its surface: of 10,000 area-weighted surface samples, "
      "the share more than 1 mm outside every hull (missed material) and more than 1 mm inside "
      "some hull (phantom material); goal <= 1 % each. Plausibility warnings (size, mass, fit) "
      "say the likely fix. Exit 0, or 2 on bad input (and on any warning with --strict).");
  cmd->add_option("mesh", opt->mesh, "mesh file (OBJ, STL, PLY, GLB, ...)")->required();
  cmd->add_option("--scale", opt->scale,
                  "the file's unit: m, cm, mm, in, or a factor to metres (default 1)");
  cmd->add_option("--density", opt->density,
                  "object density, kg/m^3 (default: see objects README)");
  cmd->add_option("--hulls-out", opt->hulls_out,
                  "write the collision hulls to this OBJ, one `o` block per hull");
  cmd->add_flag("--json", opt->json, "print one JSON object instead of the summary");
  cmd->add_flag("--strict", opt->strict, "treat warnings as errors (exit 2)");
  cmd->callback([opt, &exit_code]() {
    ObjectLoadOptions load;
    load.scale = ParseScale(opt->scale, "--scale");
    if (opt->density != 0.0) load.density_kg_m3 = opt->density;
    const auto load_start = std::chrono::steady_clock::now();
    const ObjectAsset asset = LoadObjectMesh(opt->mesh, load);
    const double load_ms = Milliseconds(load_start);
    const auto fit_start = std::chrono::steady_clock::now();
    const ObjectCheck check = CheckObject(asset);
    const double fit_ms = Milliseconds(fit_start);
    if (!opt->hulls_out.empty()) WriteHullsObj(asset, opt->hulls_out);

    if (opt->json) {
      nlohmann::json out = ObjectCheckJson(asset, check);
      out["load_ms"] = load_ms;
      out["fit_ms"] = fit_ms;
      if (!opt->hulls_out.empty()) out["hulls_out"] = opt->hulls_out;
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      const Eigen::Vector3d size = asset.bounds_O.sizes() * 1e3;
      int max_vertices = 0;
      for (const ConvexPart& p : asset.parts) {
        max_vertices = std::max(max_vertices, static_cast<int>(p.hull_vertices.size()));
      }
      std::printf("object:    %s (scale %g)\n", asset.name.c_str(), asset.scale);
      std::printf("extent:    %.1f x %.1f x %.1f mm\n", size.x(), size.y(), size.z());
      std::printf("surface:   %zu triangles, %zu vertices, %d boundary edges, %d non-manifold\n",
                  asset.mesh.triangles.size(), asset.mesh.vertices.size(), asset.boundary_edges,
                  asset.nonmanifold_edges);
      std::printf(
          "volumes:   mesh %.2f cm^3 (from %s), hull union %.2f cm^3, convex hull %.2f cm^3\n",
          asset.volume_m3 * 1e6, asset.volume_method.c_str(), check.fit.union_volume_m3 * 1e6,
          asset.hull_volume_m3 * 1e6);
      std::printf("mass:      %.4g g (density %g kg/m^3)\n", asset.mass_kg * 1e3,
                  asset.density_kg_m3);
      std::printf("collision: %zu convex hulls, up to %d vertices each\n", asset.parts.size(),
                  max_vertices);
      std::printf(
          "hull fit:  %d samples: %.2f %% more than %g mm outside (max %.2f mm), %.2f %% more "
          "than %g mm inside (max %.2f mm); goal <= %g %% each: %s\n",
          check.fit.samples, 100 * check.fit.outside_share, 1e3 * check.fit.tolerance_m,
          1e3 * check.fit.max_outside_m, 100 * check.fit.buried_share, 1e3 * check.fit.tolerance_m,
          1e3 * check.fit.max_buried_m, 100 * kHullFitGoalShare,
          check.fit.MeetsGoal() ? "met" : "NOT met");
      std::printf("time:      load %.0f ms, fit %.0f ms\n", load_ms, fit_ms);
      if (!opt->hulls_out.empty()) std::printf("hulls:     %s\n", opt->hulls_out.c_str());
      for (const ObjectNote& n : check.notes) {
        std::printf("%s: %s\n", LevelName(n.level), n.message.c_str());
      }
    }
    if (opt->strict && check.Warnings() > 0) {
      throw InputError(check.WarningText() + "\n(--strict: warnings are errors)");
    }
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
