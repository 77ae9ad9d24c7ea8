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

ConvexHull HullOf(const std::vector<Eigen::Vector3d>& points) {
  ConvexHull hull;
  if (points.size() < 3) {
    hull.vertices = points;
    return hull;
  }
  btConvexHullComputer computer;
  computer.compute(points[0].data(), static_cast<int>(sizeof(Eigen::Vector3d)),
                   static_cast<int>(points.size()), 0.0, 0.0);
  // The computer works on quantised coordinates: take each hull vertex from the input point it
  // came from.
  hull.vertices.reserve(computer.vertices.size());
  for (int i = 0; i < computer.vertices.size(); ++i) {
    hull.vertices.push_back(points[computer.original_vertex_index[i]]);
  }
  hull.mesh.vertices = hull.vertices;
  std::vector<std::vector<int>> polygons;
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
    polygons.push_back(std::move(polygon));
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
  // Face planes from whole faces (Newell's normal), not from their fan triangles: a sliver
  // triangle's normal points anywhere. The offset is the largest over the face's vertices; a
  // face too small for its normal to be trusted takes it over all vertices, so that it stays
  // a supporting plane of the hull (at worst a redundant one).
  for (const std::vector<int>& polygon : polygons) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < polygon.size(); ++k) {
      const Eigen::Vector3d& a = hull.vertices[polygon[k]];
      const Eigen::Vector3d& b = hull.vertices[polygon[(k + 1) % polygon.size()]];
      n += a.cross(b);
    }
    if (volume < 0) n = -n;
    const double twice_area = n.norm();
    if (!(twice_area > 1e-12 * diag * diag)) continue;
    n /= twice_area;
    double offset = -std::numeric_limits<double>::infinity();
    if (twice_area > 1e-6 * diag * diag) {
      for (int i : polygon) offset = std::max(offset, n.dot(hull.vertices[i]));
    } else {
      for (const auto& v : hull.vertices) offset = std::max(offset, n.dot(v));
    }
    hull.planes.emplace_back(n.x(), n.y(), n.z(), offset);
  }
  return hull;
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
  const int n = static_cast<int>(hull.vertices.size());
  if (max_vertices <= 0 || n <= max_vertices) return hull;
  // Inner approximation by quickhull-like rounds: start from the extreme vertices along the
  // axes, then add, per face of the current hull, the vertex farthest outside it (farthest
  // first when the cap cuts a round short). Every kept vertex is a hull vertex, so the result
  // lies inside the hull and misses at most the largest distance still outside it.
  std::vector<bool> kept(n, false);
  std::vector<int> subset;
  auto keep = [&](int i) {
    if (!kept[i]) {
      kept[i] = true;
      subset.push_back(i);
    }
  };
  for (int a = 0; a < 3; ++a) {
    int lo = 0, hi = 0;
    for (int i = 1; i < n; ++i) {
      if (hull.vertices[i][a] < hull.vertices[lo][a]) lo = i;
      if (hull.vertices[i][a] > hull.vertices[hi][a]) hi = i;
    }
    keep(lo);
    keep(hi);
  }
  auto points_of = [&] {
    std::vector<Eigen::Vector3d> points;
    for (int i : subset) points.push_back(hull.vertices[i]);
    return points;
  };
  ConvexHull inner = HullOf(points_of());
  const double box_diagonal = [&] {
    Eigen::AlignedBox3d box;
    for (const auto& v : hull.vertices) box.extend(v);
    return box.diagonal().norm();
  }();
  const double enough = 1e-6 * box_diagonal;  // nothing visible is left outside
  while (static_cast<int>(subset.size()) < max_vertices) {
    // Per face of `inner`, the farthest vertex outside it.
    std::vector<Eigen::Vector3d> normals;
    std::vector<double> offsets;
    for (const Eigen::Vector4d& plane : inner.planes) {
      normals.push_back(plane.head<3>());
      offsets.push_back(plane.w());
    }
    std::vector<std::pair<double, int>> farthest(normals.size(), {enough, -1});
    for (int i = 0; i < n; ++i) {
      if (kept[i]) continue;
      int face = -1;
      double best = -std::numeric_limits<double>::infinity();
      for (size_t f = 0; f < normals.size(); ++f) {
        const double d = normals[f].dot(hull.vertices[i]) - offsets[f];
        if (d > best) {
          best = d;
          face = static_cast<int>(f);
        }
      }
      if (face >= 0 && best > farthest[face].first) farthest[face] = {best, i};
    }
    std::vector<std::pair<double, int>> candidates;
    for (const auto& [d, i] : farthest) {
      if (i >= 0) candidates.push_back({-d, i});
    }
    if (candidates.empty()) break;
    std::sort(candidates.begin(), candidates.end());
    for (const auto& [minus_d, i] : candidates) {
      if (static_cast<int>(subset.size()) >= max_vertices) break;
      keep(i);
    }
    inner = HullOf(points_of());
  }
  return inner;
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
