// Stages 1 and 2: the scenario's objects, and the cloud of each.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/parallel.h"
#include "affordbench/core/random.h"
#include "affordbench/core/sampling.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/depth_camera.h"
#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object_check.h"

namespace affordbench::runner {
namespace {

void CheckCategory(const ObjectSpec& spec) {
  const auto& categories = ProceduralCategories();
  const std::string& category = spec.generated.category;
  if (std::find(categories.begin(), categories.end(), category) != categories.end()) return;
  std::string known;
  for (const auto& c : categories) known += (known.empty() ? "" : ", ") + c;
  throw InputError(spec.where, "generated.category",
                   "unknown category '" + category + "'; expected one of: " + known);
}

// `n_points` points on `mesh` (O frame): area-weighted surface samples thinned by farthest-point
// sampling, the recipe of the dataset's clouds. Throws InputError if the mesh has no area.
std::vector<Eigen::Vector3f> SampleMeshCloud(const TriangleMesh& mesh, size_t n_points,
                                             uint64_t seed) {
  AreaWeightedSampler triangles;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    triangles.Add(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]);
  }
  if (triangles.size() == 0) throw InputError("mesh has no surface area to sample a cloud from");
  Rng rng(seed);
  std::vector<Eigen::Vector3d> dense(std::max<size_t>(kDenseSamples, n_points));
  for (Eigen::Vector3d& p : dense) p = triangles.Draw(rng).p;
  std::vector<Eigen::Vector3f> out;
  out.reserve(n_points);
  for (size_t i : FarthestPointIndices(dense, n_points)) out.push_back(dense[i].cast<float>());
  return out;
}

void AddVector(metrics::Digest& d, const Eigen::Vector3d& v) {
  for (int i = 0; i < 3; ++i) d.Add(v[i]);
}

}  // namespace

std::string ObjectAssetHash(const ObjectAsset& a) {
  metrics::Digest d;
  d.Add(static_cast<int64_t>(a.mesh.vertices.size()));
  for (const Eigen::Vector3d& v : a.mesh.vertices) AddVector(d, v);
  d.Add(static_cast<int64_t>(a.mesh.triangles.size()));
  for (const Eigen::Vector3i& t : a.mesh.triangles) {
    for (int i = 0; i < 3; ++i) d.Add(static_cast<int64_t>(t[i]));
  }
  d.Add(static_cast<int64_t>(a.parts.size()));
  for (const ConvexPart& part : a.parts) {
    d.Add(static_cast<int64_t>(part.source_part))
        .Add(static_cast<int64_t>(part.hull_vertices.size()));
    for (const Eigen::Vector3d& v : part.hull_vertices) AddVector(d, v);
  }
  d.Add(a.scale).Add(a.density_kg_m3).Add(a.volume_m3).Add(a.mass_kg).Add(a.collision_margin_m);
  AddVector(d, a.p_OCm);
  for (int i = 0; i < 9; ++i) d.Add(a.I_Cm_O.data()[i]);
  return d.Hex();
}

std::string GripperHash(const GripperModel& gripper) {
  std::error_code error;
  const std::string text = std::filesystem::is_regular_file(gripper.source(), error)
                               ? ReadFileOrThrow(gripper.source())
                               : gripper.source();
  return metrics::Digest().Add(text).Hex();
}

namespace {

// One object of the scenario, in scenario order (generated blocks expanded).
struct ObjectJob {
  const ObjectSpec* spec;
  std::string id;
  uint64_t seed = 0;  // generated instances
};

// Ids and categories are checked here, in scenario order.
std::vector<ObjectJob> PlanObjectJobs(const Scenario& scenario) {
  std::vector<ObjectJob> jobs;
  std::set<std::string> ids;
  for (const ObjectSpec& spec : scenario.objects) {
    if (spec.kind == ObjectSpec::Kind::kGenerated) {
      CheckCategory(spec);
      const GeneratedObjectsSpec& g = spec.generated;
      for (int i = 0; i < g.count; ++i) {
        char id[160];
        // v2 instances carry the family in their id, so that a v1 and a v2 block of one
        // category and seed do not collide (v1 ids are as before shape families).
        std::snprintf(id, sizeof(id), "%s%s_s%llu_%02d", g.category.c_str(),
                      g.shapes == "v1" ? "" : ("_" + g.shapes).c_str(),
                      static_cast<unsigned long long>(g.seed), i);
        if (!ids.insert(id).second) {
          throw InputError(spec.where, "generated",
                           std::string("object id '") + id +
                               "' repeats: give each block of the "
                               "same category its own seed");
        }
        jobs.push_back({&spec, id, DeriveSeed(g.seed, {HashString(g.category), uint64_t(i)})});
      }
    } else {
      if (!ids.insert(spec.mesh.id).second) {
        throw InputError(spec.where, "mesh.id", "object id '" + spec.mesh.id + "' repeats");
      }
      jobs.push_back({&spec, spec.mesh.id, 0});
    }
  }
  return jobs;
}

}  // namespace

std::vector<std::string> PlanObjectIds(const Scenario& scenario) {
  std::vector<std::string> ids;
  for (const ObjectJob& job : PlanObjectJobs(scenario)) ids.push_back(job.id);
  return ids;
}

std::vector<RunObject> MaterializeObjects(const Scenario& scenario, int threads,
                                          const std::vector<int>* only) {
  // Ids and categories are checked first, in scenario order; then every object is built on
  // `threads` threads (each is independent, so the result does not depend on the count).
  using Job = ObjectJob;
  std::vector<Job> jobs = PlanObjectJobs(scenario);
  if (only) {
    std::vector<Job> chosen;
    for (int position : *only) chosen.push_back(jobs.at(static_cast<size_t>(position)));
    jobs = std::move(chosen);
  }

  std::vector<RunObject> objects(jobs.size());
  ParallelFor(jobs.size(), threads, [&](size_t j) {
    const Job& job = jobs[j];
    const ObjectSpec& spec = *job.spec;
    RunObject& object = objects[j];
    object.id = job.id;
    object.views = spec.views.empty() ? scenario.views : spec.views;
    object.where = spec.where + " (" + job.id + ")";
    if (spec.kind == ObjectSpec::Kind::kGenerated) {
      object.category = spec.generated.category;
      const ShapeFamily shapes =
          ParseShapeFamily(spec.generated.shapes, spec.where, "generated.shapes");
      object.source = "generated " + spec.generated.category +
                      (shapes == ShapeFamily::kV1 ? "" : std::string(" (shapes v2)"));
      object.procedural =
          GenerateProceduralObject(spec.generated.category, job.seed, job.id, shapes);
      const auto start = std::chrono::steady_clock::now();
      object.asset =
          ObjectFromParts(job.id, object.procedural->AllPieces(), kProceduralDensity_kg_m3, false);
      object.load_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
              .count();
      object.check = CheckObject(object.asset);
      object.asset_hash = ObjectAssetHash(object.asset);
      object.cloud_seed = DeriveSeed(job.seed, {HashString("cloud")});
      return;
    }
    const MeshObjectSpec& m = spec.mesh;
    object.category = m.category;
    object.source = m.file;
    ObjectLoadOptions load;
    load.scale = m.scale;
    load.up = m.up;
    load.mass_kg = m.mass_kg;
    load.density_kg_m3 = m.density_kg_m3;
    CheckedObject checked = LoadCheckedObject(m.file, load, false);
    object.asset = std::move(checked.asset);
    object.check = std::move(checked.check);
    object.load_ms = checked.load_ms;
    object.asset_hash = ObjectAssetHash(object.asset);
    object.labels_file = m.labels;
    object.cloud_seed = DeriveSeed(scenario.seed, {HashString(m.id)});
  });
  return objects;
}

int ReportObjectChecks(const Scenario& scenario, const std::vector<RunObject>& objects,
                       bool verbose) {
  int warned = 0;
  for (const RunObject& object : objects) {
    for (const ObjectNote& n : object.check.notes) {
      const bool warning = n.level == ObjectNote::Level::kWarning;
      if (warning || verbose) {
        std::fprintf(stderr, "%s: %s\n", warning ? "warning" : "info", n.message.c_str());
      }
    }
    warned += object.check.Warnings() > 0;
  }
  if (scenario.strict) {
    for (const RunObject& object : objects) {
      ThrowIfWarnings(object.check, scenario.source + ": strict");
    }
  }
  return warned;
}

metrics::ObjectCheckRecord ObjectCheckRecordOf(const RunObject& object) {
  metrics::ObjectCheckRecord r;
  r.object_id = object.id;
  r.source = object.source;
  r.scale = object.asset.scale;
  r.up = object.asset.up;
  r.extent_m = object.check.extent_m;
  r.mass_kg = object.asset.mass_kg;
  r.mass_model = object.asset.mass_model;
  r.hulls = static_cast<int>(object.asset.parts.size());
  const HullFit& fit = object.check.fit;
  r.samples = fit.samples;
  r.tolerance_m = fit.tolerance_m;
  r.outside_share = fit.outside_share;
  r.buried_share = fit.buried_share;
  r.overhang_share = fit.overhang_share;
  r.max_outside_m = fit.max_outside_m;
  r.max_buried_m = fit.max_buried_m;
  r.max_overhang_m = fit.max_overhang_m;
  r.meets_goal = fit.MeetsGoal();
  r.load_ms = object.load_ms;
  for (const ObjectNote& n : object.check.notes) {
    r.notes.push_back(
        {n.level == ObjectNote::Level::kWarning ? "warning" : "info", n.code, n.message});
  }
  return r;
}

void MakeClouds(std::vector<RunObject>& objects) {
  for (RunObject& object : objects) {
    if (object.procedural) {
      const ObjectSolid solid(*object.procedural);
      const SurfaceSamples dense = SampleSurface(solid, kDenseSamples, object.cloud_seed);
      object.cloud = MakeLabelledCloud(*object.procedural, dense, kCloudPoints);
      object.labelled = true;
    } else if (!object.labels_file.empty()) {
      object.cloud = ReadCloudPly(object.labels_file);
      if (object.cloud.size() < 16) {
        throw InputError(object.labels_file, "", "a labelled cloud needs at least 16 points");
      }
      // The labels are in the file's frame, like the mesh: rotate them with it.
      const Eigen::Matrix3f R_OF = object.asset.R_OF.cast<float>();
      for (Eigen::Vector3f& p : object.cloud.points) p = R_OF * p;
      object.labelled = !object.cloud.affordances.empty();
    } else {
      object.cloud = LabelledCloud{};
      object.cloud.points = SampleMeshCloud(object.asset.mesh, kCloudPoints, object.cloud_seed);
      object.labelled = false;
    }
  }
}

namespace {

Eigen::Isometry3d ViewPose(const ViewSpec& v) {
  return PoseFromXyzwXyz(v.X_OC, "view " + v.name + " X_OC");
}

// The camera of a view as the store records it.
std::string ViewJson(const RunObject& object) {
  const ViewSpec& v = object.view;
  const render::DepthIntrinsics k = render::D435Depth640x480();
  const render::DepthNoise noise;
  const Eigen::Quaterniond q(object.X_OC.linear());
  const Eigen::Vector3d t = object.X_OC.translation();
  nlohmann::json j = {{"camera", v.camera},
                      {"intrinsics",
                       {{"width", k.width},
                        {"height", k.height},
                        {"fx", k.fx},
                        {"fy", k.fy},
                        {"cx", k.cx},
                        {"cy", k.cy},
                        {"min_depth_m", k.min_depth_m},
                        {"max_depth_m", k.max_depth_m}}},
                      {"X_OC", {q.x(), q.y(), q.z(), q.w(), t.x(), t.y(), t.z()}},
                      {"noise", v.noise},
                      {"points", kCloudPoints},
                      {"voxel_m", 0.001}};
  if (v.has_X_OC) {
    j["pose"] = "X_OC";
  } else {
    j["pose"] = "orbit";
    j["azimuth_deg"] = v.azimuth_deg;
    j["elevation_deg"] = v.elevation_deg;
    j["distance_m"] = v.distance_m;
  }
  if (v.noise) {
    j["noise_model"] = {{"depth_sigma_per_m", noise.depth_sigma_per_m},
                        {"edge_dropout", noise.edge_dropout},
                        {"edge_step_m", noise.edge_step_m}};
  }
  return j.dump();
}

}  // namespace

std::vector<RunObject> ExpandViews(std::vector<RunObject> objects) {
  std::vector<RunObject> out;
  for (RunObject& object : objects) {
    const std::vector<ViewSpec> views =
        object.views.empty() ? std::vector<ViewSpec>{ViewSpec{}} : object.views;
    for (size_t k = 0; k < views.size(); ++k) {
      const ViewSpec& v = views[k];
      if (v.full) {
        RunObject full = k + 1 == views.size() ? std::move(object) : object;
        full.view = v;
        out.push_back(std::move(full));
        continue;
      }
      const bool last = k + 1 == views.size();
      RunObject partial = last ? std::move(object) : object;
      // `object` may be moved from now: read everything from `partial`.
      render::PartialViewOptions options;
      options.n_points = kCloudPoints;
      options.voxel_m = 0.001;
      options.pose.azimuth_deg = v.azimuth_deg;
      options.pose.elevation_deg = v.elevation_deg;
      options.pose.distance_m = v.distance_m;
      if (v.has_X_OC) options.pose.X_OC = ViewPose(v);
      options.noise.enabled = v.noise;
      options.noise.seed =
          DeriveSeed(partial.cloud_seed, {HashString("view noise"), HashString(v.name)});
      options.seed =
          DeriveSeed(partial.cloud_seed, {HashString("view refill"), HashString(v.name)});
      options.where = partial.where + " view " + v.name;
      const render::PartialView seen = render::RenderPartialView(partial.asset.mesh, options);
      partial.base_id = partial.id;
      partial.id = partial.id + "@" + v.name;
      partial.view = v;
      partial.seen_points = seen.seen_points;
      partial.distinct_points = seen.distinct_points;
      partial.render_ms = seen.render_ms;
      partial.X_OC = seen.X_OC;
      partial.full_cloud = std::move(partial.cloud);
      partial.cloud = render::TransferLabels(partial.full_cloud, seen.points);
      partial.labelled = partial.labelled && !partial.cloud.affordances.empty();
      out.push_back(std::move(partial));
    }
  }
  return out;
}

metrics::ObjectViewRecord ObjectViewRecordOf(const RunObject& object,
                                             const std::map<std::string, int>& gt_of_text) {
  metrics::ObjectViewRecord r;
  r.object_id = object.id;
  r.base_object_id = object.base_id;
  r.view = object.view.name;
  r.view_json = ViewJson(object);
  r.seen_points = object.seen_points;
  r.distinct_points = object.distinct_points;
  r.render_ms = object.render_ms;
  if (!object.labelled) return r;
  r.gt_points = object.full_cloud.points;
  for (const auto& [text, k] : gt_of_text) {
    if (k < 0 || k >= static_cast<int>(object.full_cloud.affordances.size())) continue;
    const AffordanceLabels& a = object.full_cloud.affordances[k];
    r.gt_labels.push_back({text, a.region, a.grasp_region});
  }
  return r;
}

}  // namespace affordbench::runner
