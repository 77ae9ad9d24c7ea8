// Hull fit (surface samples against the collision hulls), plausibility checks, hull export.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/random.h"
#include "affordbench/sim/object_check.h"
#include "objects_internal.h"

namespace affordbench {

using objects_internal::ConvexHull;
using objects_internal::PolytopeQuery;
using objects_internal::WindingIndex;

HullFit MeasureHullFit(const ObjectAsset& asset, const HullFitOptions& options) {
  HullFit fit;
  fit.tolerance_m = options.tolerance_m;
  std::vector<ConvexHull> hulls;
  std::vector<PolytopeQuery> queries;
  hulls.reserve(asset.parts.size());
  for (const ConvexPart& part : asset.parts) {
    hulls.push_back(objects_internal::ComputeHull(part.hull_vertices));
  }
  for (const ConvexHull& h : hulls) queries.emplace_back(h);

  // Per source part: its triangles, and an inside test if it is closed.
  const int n_parts = std::max<int>(1, static_cast<int>(asset.part_names.size()));
  std::vector<TriangleMesh> part_meshes(n_parts);
  for (auto& m : part_meshes) m.vertices = asset.mesh.vertices;
  for (size_t t = 0; t < asset.mesh.triangles.size(); ++t) {
    const int part = t < asset.triangle_part.size() ? asset.triangle_part[t] : 0;
    part_meshes[std::clamp(part, 0, n_parts - 1)].triangles.push_back(asset.mesh.triangles[t]);
  }
  std::vector<std::unique_ptr<WindingIndex>> solids(n_parts);
  std::vector<Eigen::AlignedBox3d> part_boxes(n_parts);
  int non_empty = 0;
  for (int part = 0; part < n_parts; ++part) {
    const TriangleMesh& m = part_meshes[part];
    if (m.triangles.empty()) continue;
    ++non_empty;
    std::vector<Eigen::Vector3d> used;
    for (const auto& t : m.triangles) {
      for (int k = 0; k < 3; ++k) {
        used.push_back(m.vertices[t[k]]);
        part_boxes[part].extend(m.vertices[t[k]]);
      }
    }
    double closure = 0.0;
    const double volume = objects_internal::SurfaceIntegrals(m, &closure).volume;
    if (objects_internal::ClosedEnough(closure, volume,
                                       objects_internal::ComputeHull(used).volume)) {
      solids[part] = std::make_unique<WindingIndex>(m);
    }
  }
  auto inside_solid = [&](const Eigen::Vector3d& p, int except_part) {
    for (int part = 0; part < n_parts; ++part) {
      if (part == except_part || !solids[part] || !part_boxes[part].contains(p)) continue;
      if (solids[part]->Inside(p)) return true;
    }
    return false;
  };

  // Surface samples: missed (outside every hull) and buried (deep inside one).
  int outside = 0, buried = 0;
  std::vector<std::pair<double, size_t>> order(queries.size());
  for (const auto& sample :
       objects_internal::SampleSurface(asset.mesh, options.samples, options.seed)) {
    const Eigen::Vector3d& p = sample.p;
    if (non_empty > 1) {
      const int own = sample.triangle < static_cast<int>(asset.triangle_part.size())
                          ? asset.triangle_part[sample.triangle]
                          : 0;
      if (inside_solid(p, own)) {
        ++fit.samples_interior;
        continue;
      }
    }
    ++fit.samples;
    double depth = 0.0;
    bool inside = false;
    for (size_t h = 0; h < queries.size(); ++h) {
      order[h] = {queries[h].BoxDistance(p), h};
      if (order[h].first > 0.0) continue;
      const double s = queries[h].SignedPlaneDistance(p);
      if (s <= 0.0) {
        inside = true;
        depth = std::max(depth, -s);
      }
    }
    if (depth > options.tolerance_m) ++buried;
    fit.max_buried_m = std::max(fit.max_buried_m, depth);
    if (inside) continue;
    std::sort(order.begin(), order.end());
    double nearest = std::numeric_limits<double>::infinity();
    for (const auto& [box_distance, h] : order) {
      if (box_distance >= nearest) break;
      nearest = std::min(nearest, queries[h].SignedDistance(p));
    }
    if (nearest > options.tolerance_m) ++outside;
    fit.max_outside_m = std::max(fit.max_outside_m, nearest);
  }
  if (fit.samples > 0) {
    fit.outside_share = double(outside) / fit.samples;
    fit.buried_share = double(buried) / fit.samples;
  }

  // Collision-surface samples: hull faces that bound the collision geometry (not inside the
  // object, not inside another hull), and how far they are from the object's surface.
  {
    TriangleMesh all_hulls;
    std::vector<int> triangle_hull;
    for (size_t h = 0; h < hulls.size(); ++h) {
      const int offset = static_cast<int>(all_hulls.vertices.size());
      all_hulls.vertices.insert(all_hulls.vertices.end(), hulls[h].mesh.vertices.begin(),
                                hulls[h].mesh.vertices.end());
      for (const auto& t : hulls[h].mesh.triangles) {
        all_hulls.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
        triangle_hull.push_back(static_cast<int>(h));
      }
    }
    const objects_internal::SurfaceDistance surface(asset.mesh);
    const double inside_margin = 1e-6 * asset.bounds_O.diagonal().norm();
    constexpr double kOverhangLimit_m = 0.05;
    int overhang = 0;
    // Most of the hulls' area may be cuts inside the object: draw batches until enough samples
    // land on the collision surface (or 20 batches are spent).
    std::vector<objects_internal::SurfaceSample> batch;
    for (int round = 0; round < 20 && fit.collision_samples < options.samples; ++round) {
      batch = objects_internal::SampleSurface(all_hulls, options.samples,
                                              DeriveSeed(options.seed, {uint64_t(round)}));
      for (const auto& sample : batch) {
        if (fit.collision_samples >= options.samples) break;
        const Eigen::Vector3d& p = sample.p;
        const int own = triangle_hull[sample.triangle];
        bool covered = false;
        for (size_t h = 0; h < queries.size() && !covered; ++h) {
          if (static_cast<int>(h) == own || queries[h].BoxDistance(p) > 0.0) continue;
          covered = queries[h].SignedPlaneDistance(p) < -inside_margin;
        }
        if (covered) continue;  // a face between hulls
        if (inside_solid(p, -1)) {
          // Inside the material: a cut between hulls if it is away from the surface, else
          // the collision surface just beneath the object's (a hull's face chords the surface).
          if (surface.Distance(p, options.tolerance_m) < options.tolerance_m) {
            ++fit.collision_samples;
          }
          continue;
        }
        ++fit.collision_samples;
        const double d = surface.Distance(p, kOverhangLimit_m);
        // An open surface has no inside: its hulls reach the shell thickness behind it.
        const int source = std::clamp(asset.parts[own].source_part, 0, n_parts - 1);
        const double allowance = solids[source] ? 0.0 : asset.shell_thickness_m;
        if (d > options.tolerance_m + allowance) ++overhang;
        fit.max_overhang_m = std::max(fit.max_overhang_m, d);
      }
    }
    if (fit.collision_samples > 0) fit.overhang_share = double(overhang) / fit.collision_samples;
  }

  if (options.union_volume && !hulls.empty()) {
    // Cell centres on a regular grid over the hulls' bounds; each hull marks the cells of its
    // own box that it contains.
    Eigen::AlignedBox3d box;
    for (const auto& q : queries) box.extend(q.box());
    const double h = std::max(box.sizes().maxCoeff() / 160.0, 1e-9);
    int n[3];
    for (int a = 0; a < 3; ++a) n[a] = std::max(1, int(std::ceil(box.sizes()[a] / h)));
    std::vector<uint8_t> marked(static_cast<size_t>(n[0]) * n[1] * n[2], 0);
    for (const auto& q : queries) {
      int lo[3], hi[3];
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(0, int(std::floor((q.box().min()[a] - box.min()[a]) / h - 0.5)));
        hi[a] = std::min(n[a] - 1, int(std::ceil((q.box().max()[a] - box.min()[a]) / h)));
      }
      for (int k = lo[2]; k <= hi[2]; ++k) {
        for (int j = lo[1]; j <= hi[1]; ++j) {
          for (int i = lo[0]; i <= hi[0]; ++i) {
            uint8_t& cell = marked[(size_t(k) * n[1] + j) * n[0] + i];
            if (cell) continue;
            const Eigen::Vector3d c = box.min() + h * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
            if (q.SignedPlaneDistance(c) <= 0.0) cell = 1;
          }
        }
      }
    }
    size_t count = 0;
    for (uint8_t m : marked) count += m;
    fit.union_volume_m3 = double(count) * h * h * h;
  }
  return fit;
}

namespace {

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

// "121 m", "12.1 cm", "0.40 mm": the size in the unit that reads best.
std::string Length(double m) {
  if (m >= 1.0) return Format("%.3g m", m);
  if (m >= 0.01) return Format("%.3g cm", m * 100);
  return Format("%.3g mm", m * 1000);
}

std::string Mass(double kg) {
  if (kg >= 1.0) return Format("%.4g kg", kg);
  if (kg >= 0.001) return Format("%.3g g", kg * 1000);
  return Format("%.3g mg", kg * 1e6);
}

struct Unit {
  const char* name;
  const char* words;
  double metres;
};
constexpr Unit kUnits[] = {{"m", "metres", 1.0},
                           {"cm", "centimetres", 0.01},
                           {"mm", "millimetres", 0.001},
                           {"in", "inches", 0.0254}};

// The unit that makes the file's raw extent a plausible size (nearest 10 cm in log), or null.
const Unit* LikelyUnit(double raw_extent) {
  const Unit* best = nullptr;
  double best_error = std::numeric_limits<double>::infinity();
  for (const Unit& u : kUnits) {
    const double e = raw_extent * u.metres;
    if (e < kPlausibleMinExtent_m || e > kPlausibleMaxExtent_m) continue;
    const double error = std::abs(std::log(e / 0.1));
    if (error < best_error) {
      best_error = error;
      best = &u;
    }
  }
  return best;
}

}  // namespace

int ObjectCheck::Warnings() const {
  return static_cast<int>(std::count_if(notes.begin(), notes.end(), [](const ObjectNote& n) {
    return n.level == ObjectNote::Level::kWarning;
  }));
}

std::string ObjectCheck::WarningText() const {
  std::string text;
  for (const ObjectNote& n : notes) {
    if (n.level != ObjectNote::Level::kWarning) continue;
    text += (text.empty() ? "" : "\n") + n.message;
  }
  return text;
}

ObjectCheck CheckObject(const ObjectAsset& asset, const HullFitOptions& options) {
  ObjectCheck check;
  check.name = asset.name;
  check.fit = MeasureHullFit(asset, options);
  check.extent_m = asset.bounds_O.isEmpty() ? 0.0 : asset.bounds_O.sizes().maxCoeff();
  auto add = [&](ObjectNote::Level level, const std::string& code, const std::string& text) {
    check.notes.push_back({level, code, asset.name + ": " + text});
  };
  using Level = ObjectNote::Level;

  const double extent = check.extent_m;
  if (extent < kPlausibleMinExtent_m || extent > kPlausibleMaxExtent_m) {
    const double raw = extent / asset.scale;
    const Unit* unit = LikelyUnit(raw);
    std::string fix;
    if (unit != nullptr && unit->metres != asset.scale) {
      fix = std::string("is the file in ") + unit->words + "? use --scale " +
            Format("%g", unit->metres) + " or `scale: " + unit->name + "`";
    } else {
      fix =
          "check the file's unit and give it with --scale (m, cm, mm, in or a number) or "
          "`scale:`";
    }
    add(Level::kWarning, "extent",
        Length(extent) + " across (expected " + Length(kPlausibleMinExtent_m) + " to " +
            Length(kPlausibleMaxExtent_m) + "): " + fix);
  }
  if (asset.mass_kg < kPlausibleMinMass_kg || asset.mass_kg > kPlausibleMaxMass_kg) {
    add(Level::kWarning, "mass",
        "mass " + Mass(asset.mass_kg) + " (expected " + Mass(kPlausibleMinMass_kg) + " to " +
            Mass(kPlausibleMaxMass_kg) + "): check the scale, or give the real mass with " +
            "--mass KG or `mass_kg:`");
  }
  const bool plausible_size = extent >= kPlausibleMinExtent_m && extent <= kPlausibleMaxExtent_m;
  if (!plausible_size) {
    add(Level::kInfo, "hull_fit", "hull fit not judged at this size (fix the scale first)");
  } else if (!check.fit.MeetsGoal()) {
    add(Level::kWarning, "hull_fit",
        "collision hulls miss " + Format("%.1f", 100 * check.fit.outside_share) + " % and bury " +
            Format("%.1f", 100 * check.fit.buried_share) + " % of the surface by more than " +
            Format("%g", 1000 * check.fit.tolerance_m) + " mm, and " +
            Format("%.1f", 100 * check.fit.overhang_share) +
            " % of the collision surface lies farther than that from it (goal <= " +
            Format("%g", 100 * kHullFitGoalShare) +
            " % each): grasp outcomes near those parts are unreliable; look at the hulls with "
            "`affordbench object FILE --hulls-out hulls.obj`");
  }
  if (asset.boundary_edges > 0) {
    add(Level::kInfo, "open_surface",
        "open surface (" + std::to_string(asset.boundary_edges) + " boundary edges)" +
            (asset.volume_method == "surface"
                 ? std::string("; small enough that the enclosed volume is still used")
                 : std::string("; mass from the collision hulls (volume_method ") +
                       asset.volume_method + ")"));
  }
  if (asset.nonmanifold_edges > 0) {
    add(Level::kInfo, "non_manifold",
        "non-manifold surface (" + std::to_string(asset.nonmanifold_edges) +
            " edges shared by more than two triangles)");
  }
  return check;
}

void ThrowIfWarnings(const ObjectCheck& check, const std::string& where) {
  if (check.Warnings() == 0) return;
  std::string lines;
  for (const ObjectNote& n : check.notes) {
    if (n.level == ObjectNote::Level::kWarning) lines += "\n  " + n.message;
  }
  throw InputError(where, "",
                   "warnings are errors here; " + std::to_string(check.Warnings()) + " for " +
                       check.name + ":" + lines);
}

CheckedObject LoadCheckedObject(const std::string& path, const ObjectLoadOptions& options,
                                bool strict, const std::string& strict_where) {
  CheckedObject out;
  const auto start = std::chrono::steady_clock::now();
  out.asset = LoadObjectMesh(path, options);
  out.load_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  out.check = CheckObject(out.asset);
  if (strict) ThrowIfWarnings(out.check, strict_where);
  return out;
}

void WriteHullsObj(const ObjectAsset& asset, const std::string& path) {
  std::ostringstream out;
  out.precision(9);
  out << "# collision hulls of " << asset.name << " (" << asset.parts.size()
      << " convex parts, object frame O, metres)\n";
  int offset = 1;
  for (size_t k = 0; k < asset.parts.size(); ++k) {
    const ConvexHull hull = objects_internal::ComputeHull(asset.parts[k].hull_vertices);
    out << "o hull_" << k << "\n";
    for (const auto& v : hull.mesh.vertices) {
      out << "v " << v.x() << ' ' << v.y() << ' ' << v.z() << "\n";
    }
    for (const auto& t : hull.mesh.triangles) {
      out << "f " << t[0] + offset << ' ' << t[1] + offset << ' ' << t[2] + offset << "\n";
    }
    offset += static_cast<int>(hull.mesh.vertices.size());
  }
  WriteFileAtomic(path, out.str());
}

}  // namespace affordbench
