// `affordbench object MESH`: what the physics will see of a mesh (collision hulls, volumes,
// mass) and how well the hulls fit its surface, plus the plausibility checks of a first run.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>

#include "affordbench/core/error.h"
#include "commands.h"

namespace affordbench::cli {
namespace {

const char* LevelName(ObjectNote::Level level) {
  return level == ObjectNote::Level::kWarning ? "warning" : "info";
}

}  // namespace

void AddMeshFlags(CLI::App& command, MeshFlags& flags) {
  command.add_option("--scale", flags.scale,
                     "the file's unit: m, cm, mm, in, or a factor to metres (default 1)");
  command.add_option("--up", flags.up,
                     "the file's up axis: z (default), y, x, -z, -y, -x; the mesh (and poses "
                     "given with it) are rotated by the smallest rotation taking it to +z");
  command.add_option("--mass", flags.mass_kg,
                     "the object's mass, kg (overrides the density; inertia scaled with it)");
  command.add_option("--density", flags.density_kg_m3,
                     "make the object a solid of this density, kg/m^3 (default: 3 kg per m^2 "
                     "of surface, see the objects README)");
  command.add_flag("--strict", flags.strict,
                   "plausibility warnings (size, mass, hull fit) are errors (exit 2)");
}

ObjectLoadOptions LoadOptionsFromFlags(const MeshFlags& flags) {
  ObjectLoadOptions load;
  load.scale = ParseScale(flags.scale, "--scale");
  load.up = flags.up;
  UpAxisRotation(load.up, "--up");  // checked here, so the message names the flag
  if (!(flags.mass_kg >= 0.0)) throw InputError("--mass", "", "expected a mass in kg > 0");
  if (!(flags.density_kg_m3 >= 0.0)) throw InputError("--density", "", "expected kg/m^3 > 0");
  load.mass_kg = flags.mass_kg;
  load.density_kg_m3 = flags.density_kg_m3;
  return load;
}

void PrintObjectNotes(const ObjectCheck& check, std::FILE* out) {
  for (const ObjectNote& n : check.notes) {
    std::fprintf(out, "%s: %s\n", LevelName(n.level), n.message.c_str());
  }
}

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
          {"up", asset.up},
          {"extent_m", {size.x(), size.y(), size.z()}},
          {"triangles", asset.mesh.triangles.size()},
          {"vertices", asset.mesh.vertices.size()},
          {"boundary_edges", asset.boundary_edges},
          {"nonmanifold_edges", asset.nonmanifold_edges},
          {"surface_area_m2", asset.surface_area_m2},
          {"volume_m3", asset.volume_m3},
          {"volume_method", asset.volume_method},
          {"hull_union_volume_m3", check.fit.union_volume_m3},
          {"hull_sum_volume_m3", asset.collision_volume_m3},
          {"convex_hull_volume_m3", asset.hull_volume_m3},
          {"mass_kg", asset.mass_kg},
          {"mass_model", asset.mass_model},
          {"density_kg_m3", asset.density_kg_m3},
          {"p_OCm", {asset.p_OCm.x(), asset.p_OCm.y(), asset.p_OCm.z()}},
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
            {"collision_samples", check.fit.collision_samples},
            {"overhang_share", check.fit.overhang_share},
            {"max_overhang_m", check.fit.max_overhang_m},
            {"goal_share", kHullFitGoalShare},
            {"meets_goal", check.fit.MeetsGoal()}}},
          {"warnings", check.Warnings()},
          {"notes", notes}};
}

void AddObjectCommand(CLI::App& app, int& exit_code) {
  struct ObjectOptions {
    std::string mesh, hulls_out;
    MeshFlags flags;
    bool json = false;
  };
  auto opt = std::make_shared<ObjectOptions>();
  CLI::App* cmd = app.add_subcommand(
      "object",
      "Check a mesh before a run: what the physics will see of it (collision hulls, volumes, "
      "mass) and how well the hulls fit its surface. Of 10,000 area-weighted surface samples: "
      "the share more than 1 mm outside every hull (missed material) and more than 1 mm inside "
      "some hull (phantom material); of as many samples on the hulls' outer faces: the share "
      "more than 1 mm off the surface (hulls spanning empty space). Goal <= 1 % each. "
      "Plausibility warnings (size, mass, fit) name the likely fix. Exit 0; 2 on bad input, "
      "and with --strict on any warning.");
  cmd->add_option("mesh", opt->mesh, "mesh file (OBJ, STL, PLY, GLB, ...)")->required();
  AddMeshFlags(*cmd, opt->flags);
  cmd->add_option("--hulls-out", opt->hulls_out,
                  "write the collision hulls to this OBJ, one `o` block per hull");
  cmd->add_flag("--json", opt->json, "print one JSON object instead of the summary");
  cmd->callback([opt, &exit_code]() {
    const auto fit_start = std::chrono::steady_clock::now();
    // Strictness is applied after printing, so that the figures are shown either way.
    const CheckedObject checked =
        LoadCheckedObject(opt->mesh, LoadOptionsFromFlags(opt->flags), false);
    const double total_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - fit_start)
            .count();
    const ObjectAsset& asset = checked.asset;
    const ObjectCheck& check = checked.check;
    if (!opt->hulls_out.empty()) WriteHullsObj(asset, opt->hulls_out);

    if (opt->json) {
      nlohmann::json out = ObjectCheckJson(asset, check);
      out["load_ms"] = checked.load_ms;
      out["fit_ms"] = total_ms - checked.load_ms;
      if (!opt->hulls_out.empty()) out["hulls_out"] = opt->hulls_out;
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      const Eigen::Vector3d size = asset.bounds_O.sizes() * 1e3;
      int max_vertices = 0;
      for (const ConvexPart& p : asset.parts) {
        max_vertices = std::max(max_vertices, static_cast<int>(p.hull_vertices.size()));
      }
      const HullFit& fit = check.fit;
      const double tol_mm = 1e3 * fit.tolerance_m;
      std::printf("object:    %s (scale %g, up %s)\n", asset.name.c_str(), asset.scale,
                  asset.up.c_str());
      std::printf("extent:    %.1f x %.1f x %.1f mm\n", size.x(), size.y(), size.z());
      std::printf(
          "surface:   %zu triangles, %zu vertices, %.1f cm^2, %d boundary edges, %d "
          "non-manifold\n",
          asset.mesh.triangles.size(), asset.mesh.vertices.size(), asset.surface_area_m2 * 1e4,
          asset.boundary_edges, asset.nonmanifold_edges);
      std::printf(
          "volumes:   mesh %.2f cm^3 (from %s), hull union %.2f cm^3, convex hull %.2f cm^3\n",
          asset.volume_m3 * 1e6, asset.volume_method.c_str(), fit.union_volume_m3 * 1e6,
          asset.hull_volume_m3 * 1e6);
      std::printf("mass:      %.4g g (%s)\n", asset.mass_kg * 1e3, asset.mass_model.c_str());
      std::printf("collision: %zu convex hulls, up to %d vertices each\n", asset.parts.size(),
                  max_vertices);
      std::printf(
          "hull fit:  surface %d samples: %.2f %% > %g mm outside (max %.2f mm), %.2f "
          "%% > %g mm inside (max %.2f mm);\n"
          "           collision surface %d samples: %.2f %% > %g mm off the surface "
          "(max %.2f mm); goal <= %g %% each: %s\n",
          fit.samples, 100 * fit.outside_share, tol_mm, 1e3 * fit.max_outside_m,
          100 * fit.buried_share, tol_mm, 1e3 * fit.max_buried_m, fit.collision_samples,
          100 * fit.overhang_share, tol_mm, 1e3 * fit.max_overhang_m, 100 * kHullFitGoalShare,
          fit.MeetsGoal() ? "met" : "NOT met");
      std::printf("time:      load %.0f ms, check %.0f ms\n", checked.load_ms,
                  total_ms - checked.load_ms);
      if (!opt->hulls_out.empty()) std::printf("hulls:     %s\n", opt->hulls_out.c_str());
      PrintObjectNotes(check, stdout);
    }
    if (opt->flags.strict) ThrowIfWarnings(check, "--strict");
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
