#include "affordbench/sim/dataset_builder.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/parallel.h"
#include "affordbench/core/pose.h"
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/sim/dataset_build_steps.h"
#include "affordbench/sim/depth_camera.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/object_check.h"
#include "affordbench/sim/procedural.h"

namespace affordbench {

std::map<std::string, std::vector<std::string>> DefaultHeldoutPhrasings() {
  return {{"grasp", {"hold", "grip"}}, {"wrap grasp", {"wrap around"}}, {"cut", {"slice"}},
          {"pound", {"strike"}},       {"pour", {"pour out"}},          {"contain", {"store"}},
          {"open", {"unscrew"}}};
}

void CheckDatasetOptions(const DatasetBuildOptions& o) {
  if (o.out_dir.empty()) throw InputError("--out", "", "an output folder is required");
  if (o.objects < 0 || (o.objects == 0 && o.meshes.empty())) {
    throw InputError("--objects", "", "expected at least 1 object (0 only with --meshes)");
  }
  if (o.candidates < 0) throw InputError("--candidates", "", "expected a count >= 0");
  if (o.rotations < 0) throw InputError("--rotations", "", "expected a count >= 0");
  if (o.perturbed < 0) throw InputError("--perturbed", "", "expected a count >= 0");
  if (o.partial_views < 0 || o.partial_views > 100) {
    throw InputError("--partial-views", "", "expected a count in 0..100");
  }
  if (!(o.defects >= 0.0 && o.defects <= 1.0)) {
    throw InputError("--defects", "", "expected a share in [0, 1]");
  }
  if (o.threads < 0) throw InputError("--threads", "", "expected a count >= 0 (0 = all cores)");
  if (o.points_per_cloud < 1 || o.dense_samples < o.points_per_cloud) {
    throw InputError("points_per_cloud", "", "expected 1 <= points <= dense samples");
  }
  const auto& known = ProceduralCategories();
  for (const auto& c : o.heldout_categories) {
    if (std::find(known.begin(), known.end(), c) == known.end()) {
      throw InputError("heldout_categories", "", "unknown category '" + c + "'");
    }
  }
}

namespace {

// Appends options.perturbed hard negatives (DatasetBuildOptions::perturbed) drawn from the
// pre-check-passed candidates among `candidates`; returns how many were appended.
int AppendPerturbedCandidates(std::vector<GraspCandidate>* candidates, const SurfaceSamples& dense,
                              const GripperModel& gripper, const DatasetBuildOptions& options,
                              uint64_t seed) {
  std::vector<size_t> sources;
  for (size_t i = 0; i < candidates->size(); ++i) {
    if (!(*candidates)[i].precheck_collision) sources.push_back(i);
  }
  if (sources.empty() || options.perturbed <= 0) return 0;
  Rng rng(seed);
  // The turn is about the open pads' centre, so that it does not also move the grasp point by
  // the 13 cm lever of the fingers.
  const Eigen::Vector3d p_GC(0.0, 0.0, gripper.PadCentreDepth(gripper.min_angle()));
  for (int k = 0; k < options.perturbed; ++k) {
    GraspCandidate g = (*candidates)[sources[rng.UniformInt(sources.size())]];
    Eigen::Vector3d axis(rng.Normal(), rng.Normal(), rng.Normal());
    if (axis.norm() < 1e-9) axis = Eigen::Vector3d::UnitZ();
    const double angle = options.perturb_rotation_rad * rng.Normal();
    const Eigen::Vector3d shift(rng.Normal(), rng.Normal(), rng.Normal());
    Eigen::Isometry3d X_GG2 = Eigen::Isometry3d::Identity();
    X_GG2.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
    X_GG2.translation() = p_GC - X_GG2.linear() * p_GC;
    g.X_OG = g.X_OG * X_GG2;
    g.X_OG.translation() += options.perturb_translation_m * shift;
    g.precheck_collision =
        GripperOverlapsSurface(gripper, g.X_OG, dense.p_O, options.antipodal.precheck_margin_m);
    candidates->push_back(g);
  }
  return options.perturbed;
}

// Flags the last `perturbed` records (those AppendPerturbedCandidates appended).
void MarkPerturbed(int perturbed, ObjectGrasps* grasps) {
  const int n = static_cast<int>(grasps->candidates.size());
  for (int i = n - perturbed; i < n; ++i) grasps->candidates[i].perturbed = true;
}

bool IsMeshFile(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext == ".obj" || ext == ".ply" || ext == ".stl";
}

std::string SafeId(const std::string& stem) {
  std::string id = "mesh_";
  for (char ch : stem) {
    id += std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' ? ch : '_';
  }
  return id;
}

}  // namespace

std::string MeshCategoryFromStem(const std::string& stem) {
  const size_t underscore = stem.find_last_of('_');
  if (underscore == std::string::npos || underscore == 0 || underscore + 1 == stem.size()) {
    return stem;
  }
  for (size_t k = underscore + 1; k < stem.size(); ++k) {
    if (!std::isdigit(static_cast<unsigned char>(stem[k]))) return stem;
  }
  return stem.substr(0, underscore);
}

std::string MeshFileHash(const std::string& path) {
  return metrics::Digest().Add(ReadFileOrThrow(path)).Hex();
}

std::vector<MeshInput> ReadMeshInputs(const std::string& dir_or_list,
                                      const ObjectLoadOptions& defaults) {
  namespace fs = std::filesystem;
  std::vector<MeshInput> meshes;
  auto add = [&](const fs::path& file, const std::string& where) {
    MeshInput m;
    m.path = file.string();
    m.where = where;
    const std::string stem = file.stem().string();
    m.id = SafeId(stem);
    m.category = MeshCategoryFromStem(stem);
    m.load = defaults;
    meshes.push_back(m);
  };
  std::error_code error;
  if (fs::is_directory(dir_or_list, error)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir_or_list, error)) {
      if (e.is_regular_file() && IsMeshFile(e.path())) files.push_back(e.path());
    }
    if (error)
      throw InputError(dir_or_list, "--meshes", "cannot list the folder: " + error.message());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) add(f, dir_or_list);
    if (meshes.empty()) {
      throw InputError(dir_or_list, "--meshes", "the folder has no .obj, .ply or .stl file");
    }
  } else {
    const std::string text = ReadFileOrThrow(dir_or_list);
    const fs::path base = fs::path(dir_or_list).parent_path();
    std::istringstream lines(text);
    std::string line;
    for (int number = 1; std::getline(lines, line); ++number) {
      const std::string where = "line " + std::to_string(number);
      const size_t hash = line.find('#');
      if (hash != std::string::npos) line.resize(hash);
      std::istringstream words(line);
      std::string file;
      if (!(words >> file)) continue;
      fs::path path(file);
      if (path.is_relative()) path = base / path;
      if (!fs::is_regular_file(path, error)) {
        throw InputError(dir_or_list, where, "no such mesh file '" + path.string() + "'");
      }
      add(path, dir_or_list + ":" + std::to_string(number));
      MeshInput& m = meshes.back();
      std::string word;
      while (words >> word) {
        const size_t eq = word.find('=');
        const std::string key = word.substr(0, eq);
        const std::string value = eq == std::string::npos ? "" : word.substr(eq + 1);
        if (eq == std::string::npos || value.empty()) {
          throw InputError(dir_or_list, where,
                           "'" + word + "': expected key=value (category, scale, up, mass_kg)");
        }
        if (key == "category") {
          m.category = value;
        } else if (key == "scale") {
          m.load.scale = ParseScale(value, dir_or_list + ":" + std::to_string(number));
        } else if (key == "up") {
          UpAxisRotation(value, dir_or_list + ":" + std::to_string(number));
          m.load.up = value;
        } else if (key == "mass_kg") {
          char* end = nullptr;
          const double mass = std::strtod(value.c_str(), &end);
          if (end == value.c_str() || *end != '\0' || !(mass > 0.0) || !std::isfinite(mass)) {
            throw InputError(dir_or_list, where + " mass_kg", "expected a mass in kg > 0");
          }
          m.load.mass_kg = mass;
        } else {
          throw InputError(dir_or_list, where,
                           "unknown key '" + key + "'; expected category, scale, up or mass_kg");
        }
      }
    }
    if (meshes.empty()) throw InputError(dir_or_list, "--meshes", "the list names no mesh file");
  }
  std::map<std::string, std::string> seen;  // id -> path
  for (const MeshInput& m : meshes) {
    const auto [it, inserted] = seen.emplace(m.id, m.path);
    if (!inserted) {
      throw InputError(m.where, "--meshes",
                       "'" + m.path + "' and '" + it->second + "' have the same file-name stem (" +
                           m.id + "); rename one");
    }
  }
  return meshes;
}

LabelledCloud MeshObjectCloud(const std::string& id, const std::string& category,
                              const TriangleMesh& mesh_O, uint64_t seed, int dense_samples,
                              int points, bool part_labels, SurfaceSamples* dense_out,
                              MeshPartLabels* labels_out) {
  const ObjectSolid solid(id, category, mesh_O);
  SurfaceSamples dense = SampleSurface(solid, static_cast<size_t>(dense_samples), seed);
  MeshPartLabels labels = part_labels ? LabelMeshParts(id, category, dense)
                                      : LabelMeshParts(id, category, SurfaceSamples{});
  if (!part_labels) labels.part.assign(dense.p_O.size(), 0);
  dense.part = labels.part;
  LabelledCloud cloud = MakeLabelledCloud(labels.object, dense, static_cast<size_t>(points));
  if (dense_out) *dense_out = std::move(dense);
  if (labels_out) *labels_out = std::move(labels);
  return cloud;
}

std::vector<PlannedObject> PlanDataset(const DatasetBuildOptions& options) {
  const auto& categories = ProceduralCategories();
  const std::set<std::string> heldout(options.heldout_categories.begin(),
                                      options.heldout_categories.end());
  std::vector<PlannedObject> plan(options.objects);
  std::map<std::string, std::vector<int>> by_category;
  for (int i = 0; i < options.objects; ++i) {
    PlannedObject& p = plan[i];
    p.entry.category = categories[i % categories.size()];
    char id[64];
    std::snprintf(id, sizeof(id), "%s_%04d", p.entry.category.c_str(), i);
    p.entry.id = id;
    SetObjectFiles(p.entry);
    p.seed = DeriveSeed(options.seed, {static_cast<uint64_t>(i)});
    p.entry.origin.kind = "procedural";
    p.entry.origin.generator = ProceduralGeneratorName(p.entry.category, options.shapes);
    p.entry.origin.seed = DeriveSeed(p.seed, {1});  // BuildDatasetObject's generator seed
    if (heldout.count(p.entry.category)) {
      p.entry.split = "heldout_category";
    } else {
      by_category[p.entry.category].push_back(i);
    }
  }
  // 7:1:2 by object within each category (so every split sees every seen category).
  for (auto& [category, indices] : by_category) {
    Rng rng(DeriveSeed(options.seed, {HashString("split"), HashString(category)}));
    for (size_t k = indices.size(); k > 1; --k) {
      std::swap(indices[k - 1], indices[rng.UniformInt(k)]);
    }
    const size_t m = indices.size();
    const size_t n_train = static_cast<size_t>(std::lround(0.7 * m));
    const size_t n_val = std::min(m - n_train, static_cast<size_t>(std::lround(0.1 * m)));
    for (size_t k = 0; k < m; ++k) {
      plan[indices[k]].entry.split = k < n_train ? "train" : (k < n_train + n_val ? "val" : "test");
    }
  }
  // Meshes: for training (the dev scans are labelled by `dataset label`, never built here).
  for (size_t k = 0; k < options.meshes.size(); ++k) {
    const MeshInput& m = options.meshes[k];
    PlannedObject p;
    p.mesh = static_cast<int>(k);
    p.entry.id = m.id;
    p.entry.category = m.category;
    p.entry.split = heldout.count(m.category) ? "heldout_category" : "train";
    SetObjectFiles(p.entry);
    p.entry.origin.kind = "mesh";
    p.entry.origin.path = m.path;
    p.entry.origin.hash_algorithm = kMeshHashAlgorithm;
    p.seed = DeriveSeed(options.seed, {HashString("mesh"), HashString(m.id)});
    plan.push_back(std::move(p));
  }
  return plan;
}

std::vector<std::string> AffordancesServedBy(const GraspCandidateRecord& record,
                                             const LabelledCloud& cloud,
                                             const metrics::CloudIndex& index, double tolerance_m) {
  std::vector<std::string> served;
  if (record.outcome != "success") return served;
  const std::vector<PadContact>& after_close = record.contacts_after_close;
  const std::vector<PadContact>& final_contacts = record.contacts_final;
  const std::vector<int> near_close = metrics::MatchContacts(after_close, index, tolerance_m);
  const std::vector<int> near_final = metrics::MatchContacts(final_contacts, index, tolerance_m);
  for (const auto& a : cloud.affordances) {
    if (metrics::BothPadsInRegion(after_close, near_close, a.grasp_region,
                                  metrics::kCurationPadRule) &&
        metrics::BothPadsInRegion(final_contacts, near_final, a.grasp_region,
                                  metrics::kCurationPadRule)) {
      served.push_back(a.text);
    }
  }
  return served;
}

void ApplyScanDefects(SurfaceSamples* samples, const std::vector<std::string>& kinds,
                      uint64_t seed) {
  SurfaceSamples& s = *samples;
  if (s.p_O.empty()) return;
  Rng rng(seed);
  auto has = [&](const char* kind) {
    return std::find(kinds.begin(), kinds.end(), kind) != kinds.end();
  };
  auto random_sample = [&] { return static_cast<size_t>(rng.UniformInt(s.p_O.size())); };
  if (has("bumps")) {  // 1-3 smooth dents or bulges of 1-4 mm over 10-25 mm
    const int n = 1 + static_cast<int>(rng.UniformInt(3));
    for (int b = 0; b < n; ++b) {
      const Eigen::Vector3d c = s.p_O[random_sample()];
      const double radius = rng.Uniform(0.010, 0.025);
      const double height = rng.Uniform(0.001, 0.004) * (rng.Uniform() < 0.5 ? -1.0 : 1.0);
      for (size_t i = 0; i < s.p_O.size(); ++i) {
        const double d = (s.p_O[i] - c).norm() / radius;
        if (d < 1.0) s.p_O[i] += height * 0.5 * (1.0 + std::cos(3.14159265358979 * d)) * s.n_O[i];
      }
    }
  }
  if (has("facets")) {  // 2-4 patches of 15-30 mm flattened onto one plane (coarse triangles)
    const int n = 2 + static_cast<int>(rng.UniformInt(3));
    for (int f = 0; f < n; ++f) {
      const size_t k = random_sample();
      const Eigen::Vector3d c = s.p_O[k], normal = s.n_O[k];
      const double radius = rng.Uniform(0.015, 0.030);
      for (size_t i = 0; i < s.p_O.size(); ++i) {
        if ((s.p_O[i] - c).norm() >= radius || s.n_O[i].dot(normal) < 0.7) continue;
        const double off = (s.p_O[i] - c).dot(normal);
        if (std::abs(off) < 0.003) s.p_O[i] -= off * normal, s.n_O[i] = normal;
      }
    }
  }
  if (has("noise")) {  // sensor noise: 0.5-1.5 mm along the normal, a third of it across
    const double sigma = rng.Uniform(0.0005, 0.0015);
    for (size_t i = 0; i < s.p_O.size(); ++i) {
      const Eigen::Vector3d jitter(rng.Normal(), rng.Normal(), rng.Normal());
      s.p_O[i] += sigma * (rng.Normal() * s.n_O[i] + jitter / 3.0);
    }
  }
  if (has("holes")) {  // 1-3 unseen patches of 8-20 mm radius (occlusion, dark or shiny spots)
    const int n = 1 + static_cast<int>(rng.UniformInt(3));
    std::vector<std::pair<Eigen::Vector3d, double>> holes;
    for (int h = 0; h < n; ++h)
      holes.push_back({s.p_O[random_sample()], rng.Uniform(0.008, 0.020)});
    SurfaceSamples kept;
    for (size_t i = 0; i < s.p_O.size(); ++i) {
      bool inside = false;
      for (const auto& [c, r] : holes) inside = inside || (s.p_O[i] - c).norm() < r;
      // Never remove so much that the cloud cannot be thinned from what is left.
      if (inside && kept.p_O.size() + (s.p_O.size() - i) > s.p_O.size() / 2) continue;
      kept.p_O.push_back(s.p_O[i]), kept.n_O.push_back(s.n_O[i]), kept.part.push_back(s.part[i]);
    }
    s = std::move(kept);
  }
}

ObjectBuildResult RotatedCopy(const ObjectBuildResult& built, uint64_t object_seed, int k) {
  Rng rng(DeriveSeed(object_seed, {4, static_cast<uint64_t>(k)}));
  Eigen::Quaterniond q(rng.Normal(), rng.Normal(), rng.Normal(), rng.Normal());  // w, x, y, z
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  const Eigen::Matrix3d R = q.toRotationMatrix();
  const Eigen::Matrix3f Rf = R.cast<float>();
  ObjectBuildResult out = built;
  const std::string suffix = "_r" + std::to_string(k);
  out.entry.id += suffix;
  SetObjectFiles(out.entry);
  out.entry.origin.rotated_from = built.entry.id;
  out.entry.origin.rotation_xyzw = {q.x(), q.y(), q.z(), q.w()};
  for (Eigen::Vector3f& p : out.cloud.points) p = Rf * p;
  for (Eigen::Vector3f& n : out.cloud.normals) n = Rf * n;
  out.grasps.object_id = out.entry.id;
  Eigen::Isometry3d X_RO = Eigen::Isometry3d::Identity();
  X_RO.linear() = R;
  for (GraspCandidateRecord& c : out.grasps.candidates) {
    c.pose = XyzwXyzFromPose(X_RO * PoseFromXyzwXyz(c.pose));
    for (auto* contacts : {&c.contacts_after_close, &c.contacts_final}) {
      for (PadContact& contact : *contacts) {
        contact.p_O = R * contact.p_O;
        contact.n_O = R * contact.n_O;
      }
    }
  }
  return out;
}

ObjectBuildResult PartialViewCopy(const ObjectBuildResult& built, const TriangleMesh& mesh_O,
                                  uint64_t object_seed, int k) {
  ObjectBuildResult out = built;
  out.entry.id += "_v" + std::to_string(k);
  SetObjectFiles(out.entry);
  out.grasps.object_id = out.entry.id;
  Rng rng(DeriveSeed(object_seed, {5, static_cast<uint64_t>(k)}));
  for (int attempt = 0; attempt < 8; ++attempt) {
    render::PartialViewOptions options;
    options.pose.azimuth_deg = rng.Uniform(0.0, 360.0);
    options.pose.elevation_deg = rng.Uniform(10.0, 60.0);
    options.pose.distance_m = rng.Uniform(0.35, 0.7);
    options.noise.enabled = true;
    options.noise.seed = DeriveSeed(object_seed, {6, static_cast<uint64_t>(k), uint64_t(attempt)});
    options.seed = DeriveSeed(object_seed, {7, static_cast<uint64_t>(k), uint64_t(attempt)});
    options.n_points = built.cloud.size();
    options.where = built.entry.id + " partial view " + std::to_string(k);
    render::PartialView view;
    try {
      view = render::RenderPartialView(mesh_O, options);
    } catch (const InputError&) {
      continue;  // this draw sees nothing: draw again
    }
    out.cloud = render::TransferLabels(built.cloud, view.points);
    out.entry.origin.view_of = built.entry.id;
    out.entry.origin.view_X_OC = XyzwXyzFromPose(view.X_OC);
    out.entry.origin.view_seen_points = view.seen_points;
    return out;
  }
  throw InputError(built.entry.id, "--partial-views",
                   "no random camera pose of 8 sees the object; expected an object 1 cm - 1 m "
                   "across at the origin of its frame");
}

ObjectBuildResult BuildDatasetObject(const PlannedObject& planned, const GripperModel& gripper,
                                     const DatasetBuildOptions& options) {
  ObjectBuildResult result;
  result.entry = planned.entry;
  const ProceduralObject object = GenerateProceduralObject(
      planned.entry.category, DeriveSeed(planned.seed, {1}), planned.entry.id, options.shapes);
  const ObjectSolid solid(object);
  const SurfaceSamples dense = SampleSurface(solid, static_cast<size_t>(options.dense_samples),
                                             DeriveSeed(planned.seed, {2}));
  result.cloud = MakeLabelledCloud(object, dense, static_cast<size_t>(options.points_per_cloud));
  const std::vector<uint8_t> preferred = GraspRegionMask(object, dense);
  std::vector<GraspCandidate> candidates = SampleAntipodalCandidates(
      solid, dense, gripper, options.candidates, DeriveSeed(planned.seed, {3}), options.antipodal,
      &result.sampler, &preferred);
  const int perturbed = AppendPerturbedCandidates(&candidates, dense, gripper, options,
                                                  DeriveSeed(planned.seed, {8}));

  const ObjectAsset asset = ObjectFromParts(object.id, object.AllPieces(), 150.0, false);
  VerifiedCandidates verified = VerifyCandidates(candidates, asset, result.cloud, gripper,
                                                 options.protocol, options.contact_tolerance_m);
  ObjectGrasps& grasps = result.grasps;
  grasps.object_id = object.id;
  grasps.category = object.category;
  grasps.protocol = options.protocol.name;
  grasps.candidates = std::move(verified.candidates);
  grasps.affordance_poses = std::move(verified.affordance_poses);
  MarkPerturbed(perturbed, &grasps);
  result.trials = verified.trials;
  result.successes = verified.successes;
  // Scan-like defects touch the cloud only, after the poses were selected on the clean one (the
  // physics' surface): the engine sees the scanned cloud.
  Rng defect_rng(DeriveSeed(planned.seed, {5}));
  std::vector<std::string> defects;
  if (options.defects > 0.0 && defect_rng.Uniform() < options.defects) {
    for (const char* kind : {"noise", "holes", "bumps", "facets"}) {
      if (defect_rng.Uniform() < 0.5) defects.push_back(kind);
    }
    if (defects.empty()) defects.push_back("noise");
  }
  if (!defects.empty()) {
    SurfaceSamples scanned = dense;
    ApplyScanDefects(&scanned, defects, DeriveSeed(planned.seed, {6}));
    result.cloud =
        MakeLabelledCloud(object, scanned, static_cast<size_t>(options.points_per_cloud));
    for (const std::string& kind : defects) {
      result.entry.origin.defects += (result.entry.origin.defects.empty() ? "" : ",") + kind;
    }
  }
  return result;
}

ObjectBuildResult BuildMeshDatasetObject(const PlannedObject& planned, const ObjectAsset& asset,
                                         const GripperModel& gripper,
                                         const DatasetBuildOptions& options) {
  ObjectBuildResult result;
  result.entry = planned.entry;
  SurfaceSamples dense;
  MeshPartLabels labels;
  result.cloud = MeshObjectCloud(planned.entry.id, planned.entry.category, asset.mesh,
                                 DeriveSeed(planned.seed, {2}), options.dense_samples,
                                 options.points_per_cloud, options.part_labels, &dense, &labels);
  result.entry.origin.parts_rule = labels.rule;
  const ObjectSolid solid(planned.entry.id, planned.entry.category, asset.mesh);
  const std::vector<uint8_t> preferred = GraspRegionMask(labels.object, dense);
  std::vector<GraspCandidate> candidates;
  // A part-labelled `grasp` (a handle) is small: half of the candidates start on it, so that it
  // gets poses; the other half on the union of the grasp regions.
  ProceduralObject grasp_only = labels.object;
  grasp_only.affordances.clear();
  for (const AffordanceSpec& a : labels.object.affordances) {
    if (a.text == "grasp") grasp_only.affordances.push_back(a);
  }
  const std::vector<uint8_t> on_grasp = GraspRegionMask(grasp_only, dense);
  const int handle_share =
      on_grasp != preferred && !grasp_only.affordances.empty() ? options.candidates / 2 : 0;
  if (handle_share > 0) {
    candidates = SampleAntipodalCandidates(solid, dense, gripper, handle_share,
                                           DeriveSeed(planned.seed, {7}), options.antipodal,
                                           &result.sampler, &on_grasp);
  }
  const std::vector<GraspCandidate> rest = SampleAntipodalCandidates(
      solid, dense, gripper, options.candidates - handle_share, DeriveSeed(planned.seed, {3}),
      options.antipodal, &result.sampler, &preferred);
  candidates.insert(candidates.end(), rest.begin(), rest.end());
  const int perturbed = AppendPerturbedCandidates(&candidates, dense, gripper, options,
                                                  DeriveSeed(planned.seed, {8}));
  VerifiedCandidates verified = VerifyCandidates(candidates, asset, result.cloud, gripper,
                                                 options.protocol, options.contact_tolerance_m);
  ObjectGrasps& grasps = result.grasps;
  grasps.object_id = planned.entry.id;
  grasps.category = planned.entry.category;
  grasps.protocol = options.protocol.name;
  grasps.candidates = std::move(verified.candidates);
  grasps.affordance_poses = std::move(verified.affordance_poses);
  MarkPerturbed(perturbed, &grasps);
  result.trials = verified.trials;
  result.successes = verified.successes;
  return result;
}

VerifiedCandidates VerifyCandidates(const std::vector<GraspCandidate>& candidates,
                                    const ObjectAsset& asset, const LabelledCloud& cloud,
                                    const GripperModel& gripper, const ProtocolParams& protocol,
                                    double tolerance_m, int threads) {
  VerifiedCandidates out;
  out.candidates.resize(candidates.size());
  std::vector<std::vector<std::string>> served(candidates.size());
  const metrics::CloudIndex cloud_index(cloud.points);
  ParallelFor(candidates.size(), threads, [&](size_t i) {
    GraspCandidateRecord& record = out.candidates[i];
    record.pose = XyzwXyzFromPose(candidates[i].X_OG);
    if (candidates[i].precheck_collision) {
      record.outcome = "precheck_collision";
    } else {
      // Run from the stored 7-D pose so re-running a recorded pose reproduces this trial.
      const TrialResult trial = RunTrial(gripper, asset, PoseFromXyzwXyz(record.pose), protocol);
      record.outcome = OutcomeName(trial.outcome);
      record.contacts_after_close = trial.contacts_after_close;
      record.contacts_final = trial.contacts_final;
    }
    served[i] = AffordancesServedBy(record, cloud, cloud_index, tolerance_m);
  });
  for (const auto& a : cloud.affordances) out.affordance_poses[a.text];
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (out.candidates[i].outcome != "precheck_collision") ++out.trials;
    if (out.candidates[i].outcome == "success") ++out.successes;
    for (const std::string& text : served[i]) {
      out.affordance_poses[text].push_back(static_cast<int>(i));
    }
  }
  return out;
}

LoadedDatasetMesh LoadDatasetMesh(const MeshInput& mesh) {
  LoadedDatasetMesh loaded;
  loaded.hash = MeshFileHash(mesh.path);
  loaded.object = LoadCheckedObject(mesh.path, mesh.load, false);
  return loaded;
}

MeshCheckReport SummarizeMeshCheck(const ObjectCheck& check, const DatasetBuildOptions& options) {
  MeshCheckReport report;
  for (const ObjectNote& n : check.notes) {
    if (n.level == ObjectNote::Level::kWarning) report.warnings.push_back(n.message);
  }
  if (options.strict_meshes) {
    try {
      ThrowIfWarnings(check, "--strict");
    } catch (const InputError& e) {
      report.strict_error = e.what();
    }
  }
  return report;
}

void ReportMeshChecks(const std::vector<MeshCheckReport>& reports) {
  for (const MeshCheckReport& r : reports) {
    for (const std::string& w : r.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  }
  for (const MeshCheckReport& r : reports) {
    if (!r.strict_error.empty()) throw InputError(r.strict_error);
  }
}

void SetMeshHashes(std::vector<PlannedObject>& plan, const std::vector<std::string>& hashes) {
  for (PlannedObject& p : plan) {
    if (p.mesh >= 0) p.entry.origin.content_hash = hashes.at(p.mesh);
  }
}

BuiltObjectFiles BuildAndWriteObject(const PlannedObject& planned, const ObjectAsset* asset,
                                     const GripperModel& gripper,
                                     const DatasetBuildOptions& options) {
  const ObjectBuildResult r = planned.mesh >= 0
                                  ? BuildMeshDatasetObject(planned, *asset, gripper, options)
                                  : BuildDatasetObject(planned, gripper, options);
  WriteCloudPly(options.out_dir + "/" + r.entry.cloud_file, r.cloud);
  WriteObjectGrasps(options.out_dir + "/" + r.entry.grasps_file, r.grasps);
  BuiltObjectFiles d;
  d.entry = r.entry;
  for (int k = 1; k <= options.rotations; ++k) {
    const ObjectBuildResult copy = RotatedCopy(r, planned.seed, k);
    WriteCloudPly(options.out_dir + "/" + copy.entry.cloud_file, copy.cloud);
    WriteObjectGrasps(options.out_dir + "/" + copy.entry.grasps_file, copy.grasps);
    d.copies.push_back(copy.entry);
    for (const auto& [text, indices] : copy.grasps.affordance_poses) {
      d.copy_poses += static_cast<long>(indices.size());
    }
  }
  if (options.partial_views > 0) {
    TriangleMesh mesh_O;
    if (planned.mesh >= 0) {
      mesh_O = asset->mesh;
    } else {  // the surface BuildDatasetObject generated (same category, seed, id)
      const ProceduralObject object = GenerateProceduralObject(
          planned.entry.category, DeriveSeed(planned.seed, {1}), planned.entry.id, options.shapes);
      for (const TriangleMesh& piece : object.AllPieces()) {
        const int base = static_cast<int>(mesh_O.vertices.size());
        mesh_O.vertices.insert(mesh_O.vertices.end(), piece.vertices.begin(), piece.vertices.end());
        for (const Eigen::Vector3i& t : piece.triangles) {
          mesh_O.triangles.push_back(t + Eigen::Vector3i::Constant(base));
        }
      }
    }
    for (int k = 1; k <= options.partial_views; ++k) {
      const ObjectBuildResult copy = PartialViewCopy(r, mesh_O, planned.seed, k);
      WriteCloudPly(options.out_dir + "/" + copy.entry.cloud_file, copy.cloud);
      WriteObjectGrasps(options.out_dir + "/" + copy.entry.grasps_file, copy.grasps);
      d.copies.push_back(copy.entry);
      ++d.views;
      for (const auto& [text, indices] : copy.grasps.affordance_poses) {
        d.copy_poses += static_cast<long>(indices.size());
      }
    }
  }
  for (const auto& a : r.cloud.affordances) d.affordances.push_back(a.text);
  d.trials = r.trials;
  d.successes = r.successes;
  d.candidates = static_cast<long>(r.grasps.candidates.size());
  for (const auto& [text, indices] : r.grasps.affordance_poses) {
    d.poses += static_cast<long>(indices.size());
  }
  return d;
}

DatasetBuildSummary WriteBuildManifest(const DatasetBuildOptions& options,
                                       const std::vector<PlannedObject>& plan,
                                       const std::vector<BuiltObjectFiles>& done) {
  DatasetManifest manifest;
  manifest.dir = options.out_dir;
  manifest.seed = options.seed;
  manifest.source = options.meshes.empty() ? "procedural"
                    : options.objects > 0  ? "procedural+mesh"
                                           : "mesh";
  manifest.points_per_cloud = options.points_per_cloud;
  std::set<std::string> vocabulary;
  std::set<std::string> categories;
  DatasetBuildSummary summary;
  for (size_t i = 0; i < plan.size(); ++i) {
    manifest.objects.push_back(done[i].entry);
    manifest.objects.insert(manifest.objects.end(), done[i].copies.begin(), done[i].copies.end());
    summary.rotated_copies += static_cast<int>(done[i].copies.size()) - done[i].views;
    summary.partial_views += done[i].views;
    summary.poses += done[i].copy_poses;
    if (plan[i].mesh >= 0) ++summary.mesh_objects;
    categories.insert(plan[i].entry.category);
    vocabulary.insert(done[i].affordances.begin(), done[i].affordances.end());
    summary.candidates += done[i].candidates;
    summary.trials += done[i].trials;
    summary.successes += done[i].successes;
    summary.poses += done[i].poses;
  }
  manifest.affordances.assign(vocabulary.begin(), vocabulary.end());
  for (const auto& [text, phrasings] : options.heldout_phrasings) {
    if (vocabulary.count(text)) manifest.heldout_phrasings[text] = phrasings;
  }
  for (const auto& c : options.heldout_categories) {
    if (categories.count(c)) manifest.heldout_categories.push_back(c);
  }
  WriteDatasetManifest(manifest);
  summary.objects = static_cast<int>(manifest.objects.size());
  return summary;
}

namespace {

nlohmann::json EntryJson(const DatasetObjectEntry& e) {
  const ObjectOrigin& o = e.origin;
  return {{"id", e.id},
          {"category", e.category},
          {"split", e.split},
          {"cloud_file", e.cloud_file},
          {"grasps_file", e.grasps_file},
          {"kind", o.kind},
          {"generator", o.generator},
          {"seed", o.seed},
          {"path", o.path},
          {"content_hash", o.content_hash},
          {"hash_algorithm", o.hash_algorithm},
          {"parts_rule", o.parts_rule},
          {"defects", o.defects},
          {"rotated_from", o.rotated_from},
          {"rotation_xyzw", o.rotation_xyzw},
          {"view_of", o.view_of},
          {"view_X_OC", o.view_X_OC},
          {"view_seen_points", o.view_seen_points}};
}

DatasetObjectEntry EntryFromJson(const nlohmann::json& j) {
  DatasetObjectEntry e;
  e.id = j.at("id");
  e.category = j.at("category");
  e.split = j.at("split");
  e.cloud_file = j.at("cloud_file");
  e.grasps_file = j.at("grasps_file");
  ObjectOrigin& o = e.origin;
  o.kind = j.at("kind");
  o.generator = j.at("generator");
  o.seed = j.at("seed");
  o.path = j.at("path");
  o.content_hash = j.at("content_hash");
  o.hash_algorithm = j.at("hash_algorithm");
  o.parts_rule = j.at("parts_rule");
  o.defects = j.at("defects");
  o.rotated_from = j.at("rotated_from");
  o.rotation_xyzw = j.at("rotation_xyzw");
  o.view_of = j.at("view_of");
  o.view_X_OC = j.at("view_X_OC");
  o.view_seen_points = j.at("view_seen_points");
  return e;
}

}  // namespace

std::string BuiltObjectFilesToJson(const BuiltObjectFiles& d) {
  nlohmann::json copies = nlohmann::json::array();
  for (const DatasetObjectEntry& c : d.copies) copies.push_back(EntryJson(c));
  // Doubles are written shortest-round-trip, so the rotations come back bit for bit.
  return nlohmann::json{
      {"entry", EntryJson(d.entry)},  {"copies", copies},   {"views", d.views},
      {"affordances", d.affordances}, {"trials", d.trials}, {"successes", d.successes},
      {"candidates", d.candidates},   {"poses", d.poses},   {"copy_poses", d.copy_poses}}
      .dump();
}

BuiltObjectFiles BuiltObjectFilesFromJson(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text);
  BuiltObjectFiles d;
  d.entry = EntryFromJson(j.at("entry"));
  for (const nlohmann::json& c : j.at("copies")) d.copies.push_back(EntryFromJson(c));
  d.affordances = j.at("affordances").get<std::vector<std::string>>();
  d.trials = j.at("trials");
  d.successes = j.at("successes");
  d.candidates = j.at("candidates");
  d.poses = j.at("poses");
  d.copy_poses = j.at("copy_poses");
  d.views = j.at("views");
  return d;
}

DatasetBuildSummary BuildDataset(const DatasetBuildOptions& options, const GripperModel& gripper) {
  CheckDatasetOptions(options);
  const auto start = std::chrono::steady_clock::now();
  std::vector<PlannedObject> plan = PlanDataset(options);
  int threads =
      options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::max(1, std::min(threads, static_cast<int>(plan.size())));

  // Every mesh is loaded and checked as the runner loads a scenario's `mesh:` entry (units,
  // hull fit, mass) before anything is written, so a bad mesh leaves no output behind.
  std::vector<LoadedDatasetMesh> meshes(options.meshes.size());
  {
    ProgressBar load_bar("load meshes", meshes.size(), "meshes",
                         options.progress && !meshes.empty());
    ParallelFor(
        meshes.size(), threads, [&](size_t k) { meshes[k] = LoadDatasetMesh(options.meshes[k]); },
        [&] { load_bar.Advance(); });
    load_bar.Finish();
  }
  std::vector<MeshCheckReport> reports;
  std::vector<std::string> hashes;
  for (const LoadedDatasetMesh& m : meshes) {
    reports.push_back(SummarizeMeshCheck(m.object.check, options));
    hashes.push_back(m.hash);
  }
  ReportMeshChecks(reports);
  SetMeshHashes(plan, hashes);
  CreateDirectories(options.out_dir, "--out");
  CreateDirectories(options.out_dir + "/objects", "--out");

  std::vector<BuiltObjectFiles> done(plan.size());
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::mutex error_mutex;
  std::string first_error;
  bool first_error_is_input = false;
  std::atomic<long> total_poses{0};
  ProgressBar bar("dataset build", plan.size(), "objects", options.progress);
  auto worker = [&] {
    for (size_t i = next++; i < plan.size() && !failed; i = next++) {
      try {
        done[i] = BuildAndWriteObject(
            plan[i], plan[i].mesh >= 0 ? &meshes[plan[i].mesh].object.asset : nullptr, gripper,
            options);
        total_poses += done[i].poses;
        bar.SetStatus("poses " + std::to_string(total_poses.load()));
        bar.Advance();
      } catch (const InputError& e) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!failed.exchange(true)) {
          first_error = e.what();
          first_error_is_input = true;
        }
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!failed.exchange(true)) first_error = plan[i].entry.id + ": " + e.what();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  bar.Finish();
  if (failed) {
    if (first_error_is_input) throw InputError(first_error);
    throw std::runtime_error(first_error);
  }
  DatasetBuildSummary summary = WriteBuildManifest(options, plan, done);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

DatasetStats ComputeDatasetStats(const DatasetManifest& manifest) {
  DatasetStats stats;
  stats.objects = static_cast<int>(manifest.objects.size());
  stats.affordances = static_cast<int>(manifest.affordances.size());
  stats.points_per_cloud = manifest.points_per_cloud;
  stats.gripper = manifest.gripper;
  for (const auto& entry : manifest.objects) {
    ++stats.split_objects[entry.split];
    ++stats.origin_objects[entry.origin.kind];
    const bool copy = !entry.origin.rotated_from.empty() || !entry.origin.view_of.empty();
    if (entry.origin.kind == "procedural" && !copy) {
      ++stats.shape_objects[ShapeFamilyName(ShapeFamilyOfGenerator(entry.origin.generator))];
    }
    CategoryStats& c = stats.by_category[entry.category];
    ++c.objects;
    const LabelledCloud cloud = ReadCloudPly(manifest.dir + "/" + entry.cloud_file);
    if (!copy && cloud.size() > 0) {
      Eigen::AlignedBox3f bounds;
      for (const Eigen::Vector3f& p : cloud.points) bounds.extend(p);
      const double extent = bounds.sizes().maxCoeff();
      c.extent_min_m = c.sized ? std::min(c.extent_min_m, extent) : extent;
      c.extent_max_m = c.sized ? std::max(c.extent_max_m, extent) : extent;
      c.extent_sum_m += extent;
      ++c.sized;
    }
    if (static_cast<int>(cloud.size()) != manifest.points_per_cloud) {
      throw InputError(manifest.dir + "/" + entry.cloud_file, "element vertex",
                       "has " + std::to_string(cloud.size()) + " points; the manifest says " +
                           std::to_string(manifest.points_per_cloud));
    }
    const ObjectGrasps grasps = ReadObjectGrasps(manifest.dir + "/" + entry.grasps_file);
    // A rotated copy repeats its source's trials: its candidates are not counted again.
    if (!entry.origin.rotated_from.empty()) ++stats.rotated_copies;
    if (!entry.origin.view_of.empty()) ++stats.partial_views;  // likewise
    for (const auto& candidate : grasps.candidates) {
      if (!entry.origin.rotated_from.empty() || !entry.origin.view_of.empty()) break;
      ++c.candidates;
      ++c.outcomes[candidate.outcome];
      if (candidate.outcome != "precheck_collision") ++c.trials;
      if (candidate.outcome == "success") ++c.successes;
    }
    for (const auto& a : cloud.affordances)
      stats.poses_per_object_affordance[{entry.id, a.text}] = 0;
    for (const auto& [text, indices] : grasps.affordance_poses) {
      const long n = static_cast<long>(indices.size());
      stats.poses_per_object_affordance[{entry.id, text}] = n;
      c.poses += n;
      c.poses_by_affordance[text] += n;
      stats.poses += n;
    }
  }
  stats.categories = static_cast<int>(stats.by_category.size());
  return stats;
}

}  // namespace affordbench
