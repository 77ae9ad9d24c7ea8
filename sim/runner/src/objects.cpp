// Stages 1 and 2: the scenario's objects, and the cloud of each.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <set>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/random.h"
#include "affordbench/core/sampling.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/gripper.h"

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

std::vector<RunObject> MaterializeObjects(const Scenario& scenario) {
  std::vector<RunObject> objects;
  std::set<std::string> ids;
  for (const ObjectSpec& spec : scenario.objects) {
    if (spec.kind == ObjectSpec::Kind::kGenerated) {
      CheckCategory(spec);
      const GeneratedObjectsSpec& g = spec.generated;
      for (int i = 0; i < g.count; ++i) {
        const uint64_t seed =
            DeriveSeed(g.seed, {HashString(g.category), static_cast<uint64_t>(i)});
        char id[160];
        std::snprintf(id, sizeof(id), "%s_s%llu_%02d", g.category.c_str(),
                      static_cast<unsigned long long>(g.seed), i);
        if (!ids.insert(id).second) {
          throw InputError(spec.where, "generated",
                           std::string("object id '") + id +
                               "' repeats: give each block of the "
                               "same category its own seed");
        }
        RunObject object;
        object.id = id;
        object.category = g.category;
        object.procedural = GenerateProceduralObject(g.category, seed, id);
        object.asset = ObjectFromParts(id, object.procedural->AllPieces(), 150.0, false);
        object.cloud_seed = DeriveSeed(seed, {HashString("cloud")});
        object.asset_hash = ObjectAssetHash(object.asset);
        objects.push_back(std::move(object));
      }
    } else {
      const MeshObjectSpec& m = spec.mesh;
      if (!ids.insert(m.id).second) {
        throw InputError(spec.where, "mesh.id", "object id '" + m.id + "' repeats");
      }
      RunObject object;
      object.id = m.id;
      object.category = m.category;
      ObjectLoadOptions load;
      load.scale = m.scale;
      load.density_kg_m3 = m.density_kg_m3;
      object.asset = LoadObjectMesh(m.file, load);
      object.labels_file = m.labels;
      object.cloud_seed = DeriveSeed(scenario.seed, {HashString(m.id)});
      object.asset_hash = ObjectAssetHash(object.asset);
      objects.push_back(std::move(object));
    }
  }
  return objects;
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
      object.labelled = !object.cloud.affordances.empty();
    } else {
      object.cloud = LabelledCloud{};
      object.cloud.points = SampleMeshCloud(object.asset.mesh, kCloudPoints, object.cloud_seed);
      object.labelled = false;
    }
  }
}

}  // namespace affordbench::runner
