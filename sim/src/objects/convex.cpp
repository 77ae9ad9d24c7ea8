// Convex hulls (Bullet's btConvexHullComputer), hull vertex capping and hull merging.
#include <LinearMath/btConvexHullComputer.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <unordered_map>

#include "objects_internal.h"

namespace affordbench {
namespace objects_internal {
namespace {

struct CellHash {
  size_t operator()(const std::array<int64_t, 3>& k) const {
    return static_cast<size_t>(k[0] * 73856093LL ^ k[1] * 19349663LL ^ k[2] * 83492791LL);
  }
};

ConvexHull HullOf(const std::vector<Eigen::Vector3d>& points) {
  ConvexHull hull;
  if (points.size() < 3) {
    hull.vertices = points;
    return hull;
  }
  btConvexHullComputer computer;
  computer.compute(points[0].data(), static_cast<int>(sizeof(Eigen::Vector3d)),
                   static_cast<int>(points.size()), 0.0, 0.0);
  // The computer works on quantised (and, here, single-precision) coordinates: snap each hull
  // vertex back to the input point it came from.
  Eigen::AlignedBox3d input_box;
  for (const auto& p : points) input_box.extend(p);
  const double cell = std::max(1e-4 * input_box.diagonal().norm(), 1e-15);
  auto key_of = [&](const Eigen::Vector3d& p) {
    std::array<int64_t, 3> k;
    for (int a = 0; a < 3; ++a) k[a] = static_cast<int64_t>(std::floor(p[a] / cell));
    return k;
  };
  std::unordered_map<std::array<int64_t, 3>, std::vector<int>, CellHash> grid;
  hull.vertices.reserve(computer.vertices.size());
  for (int i = 0; i < computer.vertices.size(); ++i) {
    const btVector3& v = computer.vertices[i];
    const Eigen::Vector3d q(v.x(), v.y(), v.z());
    if (grid.empty()) {
      for (size_t n = 0; n < points.size(); ++n) grid[key_of(points[n])].push_back(int(n));
    }
    const std::array<int64_t, 3> k = key_of(q);
    double best = std::numeric_limits<double>::infinity();
    Eigen::Vector3d snapped = q;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
          if (it == grid.end()) continue;
          for (int n : it->second) {
            const double d = (points[n] - q).squaredNorm();
            if (d < best) {
              best = d;
              snapped = points[n];
            }
          }
        }
      }
    }
    hull.vertices.push_back(snapped);
  }
  hull.mesh.vertices = hull.vertices;
  for (int f = 0; f < computer.faces.size(); ++f) {
    const btConvexHullComputer::Edge* start = &computer.edges[computer.faces[f]];
    std::vector<int> polygon;
    const btConvexHullComputer::Edge* e = start;
    do {
      polygon.push_back(e->getSourceVertex());
      e = e->getNextEdgeOfFace();
    } while (e != start && polygon.size() <= static_cast<size_t>(computer.vertices.size()));
    for (size_t k = 1; k + 1 < polygon.size(); ++k) {
      hull.mesh.triangles.emplace_back(polygon[0], polygon[k], polygon[k + 1]);
    }
  }
  double closure = 0.0;
  const double volume = SurfaceIntegrals(hull.mesh, &closure).volume;
  if (volume < 0) {
    for (auto& t : hull.mesh.triangles) std::swap(t[1], t[2]);
  }
  hull.volume = std::abs(volume);
  // A flat point set gives a two-sided polygon: no volume.
  const Eigen::AlignedBox3d box = [&] {
    Eigen::AlignedBox3d b;
    for (const auto& v : hull.vertices) b.extend(v);
    return b;
  }();
  const double diag = box.diagonal().norm();
  if (hull.volume <= 1e-9 * diag * diag * diag) hull.volume = 0.0;
  return hull;
}

// Farthest-point subset of `points` of size `count`, starting from the point farthest from the
// centroid. Deterministic (ties go to the lowest index).
std::vector<Eigen::Vector3d> FarthestPointSubset(const std::vector<Eigen::Vector3d>& points,
                                                 int count) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= static_cast<double>(points.size());
  std::vector<double> min_distance(points.size());
  size_t next = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    min_distance[i] = (points[i] - centroid).squaredNorm();
    if (min_distance[i] > min_distance[next]) next = i;
  }
  std::fill(min_distance.begin(), min_distance.end(), std::numeric_limits<double>::infinity());
  std::vector<Eigen::Vector3d> subset;
  subset.reserve(count);
  for (int k = 0; k < count; ++k) {
    subset.push_back(points[next]);
    size_t best = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      min_distance[i] = std::min(min_distance[i], (points[i] - points[next]).squaredNorm());
      if (min_distance[i] > min_distance[best]) best = i;
    }
    next = best;
  }
  return subset;
}

Eigen::Vector3d Centroid(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points) c += p;
  return points.empty() ? c : Eigen::Vector3d(c / double(points.size()));
}

}  // namespace

ConvexHull ComputeHull(const std::vector<Eigen::Vector3d>& points, int max_vertices) {
  return CapHull(HullOf(points), max_vertices);
}

ConvexHull CapHull(ConvexHull hull, int max_vertices) {
  if (max_vertices > 0 && static_cast<int>(hull.vertices.size()) > max_vertices) {
    const double full_volume = hull.volume;
    hull = HullOf(FarthestPointSubset(hull.vertices, max_vertices));
    // The subset's hull lies inside the full one; inflate it about its centroid to the full
    // volume so the collision surface errs both ways (a few 0.1 mm) instead of only inwards.
    if (hull.volume > 0.0 && full_volume > hull.volume) {
      const double s = std::min(std::cbrt(full_volume / hull.volume), 1.1);
      const VolumeIntegrals integrals = SurfaceIntegrals(hull.mesh, nullptr);
      for (auto& v : hull.vertices) v = integrals.centroid + s * (v - integrals.centroid);
      hull.mesh.vertices = hull.vertices;
      hull.volume *= s * s * s;
    }
  }
  return hull;
}

VolumeIntegrals HullIntegrals(const ConvexHull& hull) {
  if (hull.volume <= 0.0) {
    VolumeIntegrals flat;
    flat.centroid = Centroid(hull.vertices);
    return flat;
  }
  return SurfaceIntegrals(hull.mesh, nullptr);
}

void MergeHullsToCap(std::vector<ConvexHull>& hulls, int max_hulls, int max_hull_vertices) {
  if (static_cast<int>(hulls.size()) <= max_hulls) return;
  constexpr int kNeighbours = 8;
  std::vector<bool> alive(hulls.size(), true);
  std::vector<Eigen::Vector3d> centroids;
  for (const auto& h : hulls) centroids.push_back(Centroid(h.vertices));
  // Cost of merging (i, j): added volume. Candidates: each hull's nearest centroids.
  std::map<std::pair<size_t, size_t>, double> cost;
  auto merged_points = [&](size_t i, size_t j) {
    std::vector<Eigen::Vector3d> points = hulls[i].vertices;
    points.insert(points.end(), hulls[j].vertices.begin(), hulls[j].vertices.end());
    return points;
  };
  auto add_candidates = [&](size_t i) {
    std::vector<std::pair<double, size_t>> near;
    for (size_t j = 0; j < hulls.size(); ++j) {
      if (j != i && alive[j]) near.emplace_back((centroids[i] - centroids[j]).squaredNorm(), j);
    }
    const size_t k = std::min<size_t>(kNeighbours, near.size());
    std::partial_sort(near.begin(), near.begin() + k, near.end());
    for (size_t n = 0; n < k; ++n) {
      const size_t j = near[n].second;
      const auto key = std::minmax(i, j);
      if (cost.count(key)) continue;
      const double merged = HullOf(merged_points(i, j)).volume;
      cost[key] = merged - hulls[i].volume - hulls[j].volume;
    }
  };
  for (size_t i = 0; i < hulls.size(); ++i) add_candidates(i);
  int remaining = static_cast<int>(hulls.size());
  while (remaining > max_hulls && !cost.empty()) {
    auto best = cost.begin();
    for (auto it = cost.begin(); it != cost.end(); ++it) {
      if (it->second < best->second) best = it;
    }
    const auto [i, j] = best->first;
    hulls[i] = ComputeHull(merged_points(i, j), max_hull_vertices);
    centroids[i] = Centroid(hulls[i].vertices);
    alive[j] = false;
    --remaining;
    for (auto it = cost.begin(); it != cost.end();) {
      const bool stale = it->first.first == i || it->first.second == i || it->first.first == j ||
                         it->first.second == j;
      it = stale ? cost.erase(it) : std::next(it);
    }
    add_candidates(i);
    // Hulls whose candidates all died need new ones.
    for (size_t m = 0; m < hulls.size(); ++m) {
      if (!alive[m] || m == i) continue;
      bool has = false;
      for (const auto& [key, c] : cost) {
        if (key.first == m || key.second == m) {
          has = true;
          break;
        }
      }
      if (!has) add_candidates(m);
    }
  }
  std::vector<ConvexHull> kept;
  for (size_t i = 0; i < hulls.size(); ++i) {
    if (alive[i]) kept.push_back(std::move(hulls[i]));
  }
  hulls = std::move(kept);
}

}  // namespace objects_internal
}  // namespace affordbench
