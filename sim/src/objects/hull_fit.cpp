// Hull fit (surface samples against the collision hulls), plausibility checks, hull export.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/random.h"
#include "affordbench/sim/object_check.h"
#include "objects_internal.h"

namespace affordbench {
namespace objects_internal {

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  // Ericson, Real-Time Collision Detection, 5.1.5: Voronoi regions of the triangle.
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

PolytopeQuery::PolytopeQuery(const ConvexHull& hull) : mesh_(hull.mesh) {
  for (const auto& v : mesh_.vertices) box_.extend(v);
  for (const auto& t : mesh_.triangles) {
    const Eigen::Vector3d& a = mesh_.vertices[t[0]];
    Eigen::Vector3d n = (mesh_.vertices[t[1]] - a).cross(mesh_.vertices[t[2]] - a);
    const double norm = n.norm();
    if (!(norm > 0)) continue;
    n /= norm;
    normals_.push_back(n);
    offsets_.push_back(n.dot(a));
  }
}

double PolytopeQuery::SignedPlaneDistance(const Eigen::Vector3d& p) const {
  double s = -std::numeric_limits<double>::infinity();
  for (size_t f = 0; f < normals_.size(); ++f) s = std::max(s, normals_[f].dot(p) - offsets_[f]);
  return s;
}

double PolytopeQuery::SignedDistance(const Eigen::Vector3d& p) const {
  const double s = SignedPlaneDistance(p);
  if (s <= 0.0) return s;  // inside: the nearest face plane is the exact depth
  double best = std::numeric_limits<double>::infinity();
  for (const auto& t : mesh_.triangles) {
    const Eigen::Vector3d q =
        ClosestPointOnTriangle(p, mesh_.vertices[t[0]], mesh_.vertices[t[1]], mesh_.vertices[t[2]]);
    best = std::min(best, (q - p).squaredNorm());
  }
  return std::sqrt(best);
}

double PolytopeQuery::BoxDistance(const Eigen::Vector3d& p) const {
  return (p - p.cwiseMax(box_.min()).cwiseMin(box_.max())).norm();
}

std::vector<SurfaceSample> SampleSurface(const TriangleMesh& mesh, int n, uint64_t seed) {
  std::vector<double> cumulative;
  cumulative.reserve(mesh.triangles.size());
  double total = 0.0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    total += 0.5 * (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a).norm();
    cumulative.push_back(total);
  }
  std::vector<SurfaceSample> samples;
  if (!(total > 0.0) || n <= 0) return samples;
  Rng rng(seed);
  samples.reserve(n);
  for (int i = 0; i < n; ++i) {
    const double pick = rng.Uniform() * total;
    const int tri = static_cast<int>(std::min<size_t>(
        std::lower_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin(),
        cumulative.size() - 1));
    const Eigen::Vector3i& t = mesh.triangles[tri];
    double u = rng.Uniform(), v = rng.Uniform();
    if (u + v > 1.0) {
      u = 1.0 - u;
      v = 1.0 - v;
    }
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    samples.push_back({a + u * (mesh.vertices[t[1]] - a) + v * (mesh.vertices[t[2]] - a), tri});
  }
  return samples;
}

namespace {

// Winding number test by a ray along +z (jittered off grid-aligned edges), over a subset of
// the mesh's triangles (one part). > 0 inside.
int Winding(const TriangleMesh& mesh, const std::vector<int>& triangles, const Eigen::Vector3d& p) {
  const double qx = p.x() + 1.234567e-9, qy = p.y() + 2.345678e-9;
  int winding = 0;
  for (int t : triangles) {
    const Eigen::Vector3d& a = mesh.vertices[mesh.triangles[t][0]];
    const Eigen::Vector3d& b = mesh.vertices[mesh.triangles[t][1]];
    const Eigen::Vector3d& c = mesh.vertices[mesh.triangles[t][2]];
    const double d = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (d == 0.0) continue;
    const double u = ((b.x() - qx) * (c.y() - qy) - (c.x() - qx) * (b.y() - qy)) / d;
    const double v = ((c.x() - qx) * (a.y() - qy) - (a.x() - qx) * (c.y() - qy)) / d;
    const double s = 1.0 - u - v;
    if (u < 0 || v < 0 || s < 0) continue;
    const double z = u * a.z() + v * b.z() + s * c.z();
    if (z > p.z()) winding += d > 0 ? 1 : -1;  // crossing an outward-up face going up: leaving
  }
  return winding;
}

}  // namespace
}  // namespace objects_internal

using objects_internal::ConvexHull;
using objects_internal::PolytopeQuery;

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

  // Parts whose closed surface can tell inside from outside (for the interior samples).
  const int n_parts = static_cast<int>(asset.part_names.size());
  std::vector<std::vector<int>> part_triangles(std::max(n_parts, 1));
  std::vector<Eigen::AlignedBox3d> part_boxes(part_triangles.size());
  for (size_t t = 0; t < asset.mesh.triangles.size(); ++t) {
    const int part = t < asset.triangle_part.size() ? asset.triangle_part[t] : 0;
    part_triangles[part].push_back(static_cast<int>(t));
    for (int k = 0; k < 3; ++k)
      part_boxes[part].extend(asset.mesh.vertices[asset.mesh.triangles[t][k]]);
  }
  const bool several_parts =
      std::count_if(part_triangles.begin(), part_triangles.end(),
                    [](const std::vector<int>& t) { return !t.empty(); }) > 1;

  const std::vector<objects_internal::SurfaceSample> samples =
      objects_internal::SampleSurface(asset.mesh, options.samples, options.seed);
  int outside = 0, buried = 0;
  std::vector<std::pair<double, size_t>> order(queries.size());
  for (const auto& sample : samples) {
    const Eigen::Vector3d& p = sample.p;
    if (several_parts) {
      const int own = sample.triangle < static_cast<int>(asset.triangle_part.size())
                          ? asset.triangle_part[sample.triangle]
                          : 0;
      bool interior = false;
      for (int part = 0; part < static_cast<int>(part_triangles.size()) && !interior; ++part) {
        if (part == own || part_triangles[part].empty()) continue;
        if (!part_boxes[part].contains(p)) continue;
        interior = objects_internal::Winding(asset.mesh, part_triangles[part], p) > 0;
      }
      if (interior) {
        ++fit.samples_interior;
        continue;
      }
    }
    ++fit.samples;
    // Deepest containing hull, and the distance to the nearest hull when in none.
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
  if (!check.fit.MeetsGoal()) {
    add(Level::kWarning, "hull_fit",
        "collision hulls miss " + Format("%.1f", 100 * check.fit.outside_share) +
            " % and overshoot " + Format("%.1f", 100 * check.fit.buried_share) +
            " % of the surface by more than " + Format("%g", 1000 * check.fit.tolerance_m) +
            " mm (goal <= " + Format("%g", 100 * kHullFitGoalShare) +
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
