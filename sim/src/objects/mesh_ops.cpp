// Mesh clean-up, orientation and volume integrals.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <unordered_map>

#include "objects_internal.h"

namespace affordbench {
namespace objects_internal {
namespace {

struct GridKeyHash {
  size_t operator()(const std::array<int64_t, 3>& k) const {
    uint64_t h = 1469598103934665603ull;
    for (int64_t v : k) {
      h ^= static_cast<uint64_t>(v) + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    }
    return static_cast<size_t>(h);
  }
};

uint64_t EdgeKey(int a, int b) {
  const uint64_t lo = static_cast<uint32_t>(std::min(a, b));
  const uint64_t hi = static_cast<uint32_t>(std::max(a, b));
  return (hi << 32) | lo;
}

Eigen::AlignedBox3d Bounds(const std::vector<Eigen::Vector3d>& vertices) {
  Eigen::AlignedBox3d box;
  for (const auto& v : vertices) box.extend(v);
  return box;
}

}  // namespace

int CleanMesh(TriangleMesh& mesh, double weld_tolerance_m) {
  const size_t n_in = mesh.triangles.size();
  // 1. Weld vertices on a grid (exact duplicates always merge; near ones mostly).
  std::vector<int> remap(mesh.vertices.size());
  std::vector<Eigen::Vector3d> welded;
  welded.reserve(mesh.vertices.size());
  std::unordered_map<std::array<int64_t, 3>, int, GridKeyHash> cell_to_index;
  cell_to_index.reserve(mesh.vertices.size() * 2);
  const double inv = weld_tolerance_m > 0 ? 1.0 / weld_tolerance_m : 0.0;
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d& v = mesh.vertices[i];
    std::array<int64_t, 3> key;
    for (int k = 0; k < 3; ++k) key[k] = static_cast<int64_t>(std::llround(v[k] * inv));
    auto [it, inserted] = cell_to_index.emplace(key, static_cast<int>(welded.size()));
    if (inserted) welded.push_back(v);
    remap[i] = it->second;
  }

  // 2. Drop degenerate triangles; collect by vertex set to find duplicates.
  const double diag = Bounds(welded).diagonal().norm();
  const double min_double_area = 1e-14 * diag * diag;
  struct Candidate {
    Eigen::Vector3i tri;
    int winding_sign;  // +1 if the sorted triple is an even permutation of tri
  };
  std::vector<Candidate> candidates;
  candidates.reserve(mesh.triangles.size());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3i w(remap[t[0]], remap[t[1]], remap[t[2]]);
    if (w[0] == w[1] || w[1] == w[2] || w[0] == w[2]) continue;
    const double double_area =
        (welded[w[1]] - welded[w[0]]).cross(welded[w[2]] - welded[w[0]]).norm();
    if (!(double_area > min_double_area)) continue;
    // Rotate so the smallest index is first; the winding is then (lo, x, y) with x<y or x>y.
    int r = 0;
    if (w[1] < w[r]) r = 1;
    if (w[2] < w[r]) r = 2;
    const Eigen::Vector3i rot(w[r], w[(r + 1) % 3], w[(r + 2) % 3]);
    candidates.push_back({rot, rot[1] < rot[2] ? 1 : -1});
  }
  std::map<std::array<int, 3>, std::pair<int, size_t>> by_set;  // sorted triple -> (sum, first)
  std::vector<bool> keep(candidates.size(), false);
  for (size_t i = 0; i < candidates.size(); ++i) {
    const Eigen::Vector3i& t = candidates[i].tri;
    const std::array<int, 3> key{t[0], std::min(t[1], t[2]), std::max(t[1], t[2])};
    auto [it, inserted] = by_set.emplace(key, std::make_pair(0, i));
    it->second.first += candidates[i].winding_sign;
    (void)inserted;
  }
  // Keep one triangle per vertex set, with the net winding; a net of zero drops them all.
  for (const auto& [key, entry] : by_set) {
    const auto& [sum, first] = entry;
    if (sum == 0) continue;
    Candidate& c = candidates[first];
    if (c.winding_sign != (sum > 0 ? 1 : -1)) c.tri = Eigen::Vector3i(c.tri[0], c.tri[2], c.tri[1]);
    keep[first] = true;
  }
  // 3. Compact vertices.
  std::vector<int> used(welded.size(), -1);
  TriangleMesh out;
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (!keep[i]) continue;
    Eigen::Vector3i t = candidates[i].tri;
    for (int k = 0; k < 3; ++k) {
      if (used[t[k]] < 0) {
        used[t[k]] = static_cast<int>(out.vertices.size());
        out.vertices.push_back(welded[t[k]]);
      }
      t[k] = used[t[k]];
    }
    out.triangles.push_back(t);
  }
  mesh = std::move(out);
  return static_cast<int>(n_in - mesh.triangles.size());
}

int OrientConsistently(TriangleMesh& mesh) {
  const size_t n = mesh.triangles.size();
  std::unordered_map<uint64_t, std::vector<int>> edge_faces;
  edge_faces.reserve(n * 2);
  for (size_t f = 0; f < n; ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    for (int k = 0; k < 3; ++k) edge_faces[EdgeKey(t[k], t[(k + 1) % 3])].push_back(int(f));
  }
  // Does face f traverse the directed edge a->b?
  auto has_directed = [&](int f, int a, int b) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    for (int k = 0; k < 3; ++k) {
      if (t[k] == a && t[(k + 1) % 3] == b) return true;
    }
    return false;
  };
  std::vector<int8_t> flip(n, -1);  // -1 unvisited, 0 keep, 1 flip (relative to seed)
  int total_flipped = 0;
  for (size_t seed = 0; seed < n; ++seed) {
    if (flip[seed] >= 0) continue;
    std::vector<int> component;
    std::deque<int> queue{int(seed)};
    flip[seed] = 0;
    while (!queue.empty()) {
      const int f = queue.front();
      queue.pop_front();
      component.push_back(f);
      const Eigen::Vector3i& t = mesh.triangles[f];
      for (int k = 0; k < 3; ++k) {
        int a = t[k], b = t[(k + 1) % 3];
        if (flip[f]) std::swap(a, b);  // the edge as f will be traversed after its flip
        const auto& faces = edge_faces[EdgeKey(a, b)];
        if (faces.size() != 2) continue;  // boundary or non-manifold: do not propagate
        const int g = faces[0] == f ? faces[1] : faces[0];
        if (flip[g] >= 0) continue;
        // Consistent neighbours traverse the shared edge in opposite directions.
        flip[g] = has_directed(g, a, b) ? 1 : 0;
        queue.push_back(g);
      }
    }
    int n_flip = 0;
    for (int f : component) n_flip += flip[f];
    const bool invert = 2 * n_flip > static_cast<int>(component.size());
    for (int f : component) {
      const bool do_flip = (flip[f] != 0) != invert;
      if (do_flip) {
        std::swap(mesh.triangles[f][1], mesh.triangles[f][2]);
        ++total_flipped;
      }
    }
  }
  double closure = 0.0;
  if (SurfaceIntegrals(mesh, &closure).volume < 0) {
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
    total_flipped = static_cast<int>(n) - total_flipped;
  }
  return total_flipped;
}

EdgeCounts CountEdges(const TriangleMesh& mesh) {
  std::unordered_map<uint64_t, int> uses;
  uses.reserve(mesh.triangles.size() * 2);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) ++uses[EdgeKey(t[k], t[(k + 1) % 3])];
  }
  EdgeCounts counts;
  for (const auto& [edge, n] : uses) {
    if (n == 1) ++counts.boundary;
    if (n > 2) ++counts.nonmanifold;
  }
  return counts;
}

double SurfaceArea(const TriangleMesh& mesh) {
  double area = 0.0;
  for (const auto& t : mesh.triangles) {
    const auto& a = mesh.vertices[t[0]];
    area += 0.5 * (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a).norm();
  }
  return area;
}

VolumeIntegrals SurfaceIntegrals(const TriangleMesh& mesh, double* closure_error) {
  const Eigen::AlignedBox3d box = Bounds(mesh.vertices);
  const Eigen::Vector3d r0 =
      box.isEmpty() ? Eigen::Vector3d(Eigen::Vector3d::Zero()) : Eigen::Vector3d(box.center());
  double volume = 0.0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  Eigen::Vector3d vector_area = Eigen::Vector3d::Zero();
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]] - r0;
    const Eigen::Vector3d b = mesh.vertices[t[1]] - r0;
    const Eigen::Vector3d c = mesh.vertices[t[2]] - r0;
    const double v = a.dot(b.cross(c)) / 6.0;  // signed tetrahedron (r0, a, b, c)
    const Eigen::Vector3d s = a + b + c;
    volume += v;
    first += v * s / 4.0;
    // ∫ r r^T over the tetrahedron with a vertex at the origin.
    second += (v / 20.0) *
              (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
    vector_area += 0.5 * (b - a).cross(c - a);
  }
  VolumeIntegrals out;
  out.volume = volume;
  if (volume != 0.0) {
    const Eigen::Vector3d d = first / volume;
    out.centroid = r0 + d;
    out.second_moment = second - volume * d * d.transpose();
  } else {
    out.centroid = r0;
  }
  if (closure_error != nullptr) {
    const double lever = 0.5 * box.diagonal().norm();
    *closure_error = volume != 0.0 ? vector_area.norm() * lever / 3.0 / std::abs(volume)
                                   : std::numeric_limits<double>::infinity();
  }
  return out;
}

VolumeIntegrals ShellIntegrals(const TriangleMesh& mesh) {
  const Eigen::AlignedBox3d box = Bounds(mesh.vertices);
  const Eigen::Vector3d r0 =
      box.isEmpty() ? Eigen::Vector3d(Eigen::Vector3d::Zero()) : Eigen::Vector3d(box.center());
  double area = 0.0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]] - r0;
    const Eigen::Vector3d b = mesh.vertices[t[1]] - r0;
    const Eigen::Vector3d c = mesh.vertices[t[2]] - r0;
    const double w = 0.5 * (b - a).cross(c - a).norm();
    const Eigen::Vector3d s = a + b + c;
    area += w;
    first += w * s / 3.0;
    // ∫ r r^T dA over a triangle = A/12 (a a^T + b b^T + c c^T + s s^T).
    second += (w / 12.0) *
              (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  VolumeIntegrals out;
  out.volume = area;
  out.centroid = r0;
  if (area > 0.0) {
    const Eigen::Vector3d d = first / area;
    out.centroid = r0 + d;
    out.second_moment = second - area * d * d.transpose();
  }
  return out;
}

VolumeIntegrals Scaled(VolumeIntegrals integrals, double factor) {
  integrals.volume *= factor;
  integrals.second_moment *= factor;
  return integrals;
}

VolumeIntegrals Combine(const std::vector<VolumeIntegrals>& solids) {
  VolumeIntegrals out;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  for (const auto& s : solids) {
    out.volume += s.volume;
    first += s.volume * s.centroid;
  }
  if (out.volume == 0.0) return out;
  out.centroid = first / out.volume;
  for (const auto& s : solids) {
    const Eigen::Vector3d d = s.centroid - out.centroid;
    out.second_moment += s.second_moment + s.volume * d * d.transpose();
  }
  return out;
}

Eigen::Matrix3d InertiaFromSecondMoment(const Eigen::Matrix3d& second_moment, double rho) {
  return rho * (second_moment.trace() * Eigen::Matrix3d::Identity() - second_moment);
}

}  // namespace objects_internal
}  // namespace affordbench
