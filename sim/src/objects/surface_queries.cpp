// Geometric queries shared by the decomposition and the hull-fit check: point-to-polytope and
// point-to-surface distances, inside tests, surface sampling.
#include <algorithm>
#include <cmath>
#include <limits>

#include "affordbench/core/random.h"
#include "affordbench/core/sampling.h"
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
  for (const Eigen::Vector4d& plane : hull.planes) {
    normals_.push_back(plane.head<3>());
    offsets_.push_back(plane.w());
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
  AreaWeightedSampler sampler;
  std::vector<int> mesh_triangle;  // of each triangle the sampler kept
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    if (sampler.Add(mesh.vertices[f[0]], mesh.vertices[f[1]], mesh.vertices[f[2]])) {
      mesh_triangle.push_back(static_cast<int>(t));
    }
  }
  std::vector<SurfaceSample> samples;
  if (sampler.size() == 0 || n <= 0) return samples;
  Rng rng(seed);
  samples.reserve(n);
  for (int i = 0; i < n; ++i) {
    const AreaWeightedSampler::Sample s = sampler.Draw(rng);
    samples.push_back({s.p, mesh_triangle[s.triangle]});
  }
  return samples;
}

WindingIndex::WindingIndex(const TriangleMesh& mesh) : mesh_(mesh) {
  for (const auto& v : mesh.vertices) box_.extend(v.head<2>());
  const Eigen::Vector2d size = box_.sizes();
  cell_ = std::max(size.maxCoeff() / 64.0, 1e-12);
  n_[0] = std::max(1, static_cast<int>(std::ceil(size.x() / cell_)));
  n_[1] = std::max(1, static_cast<int>(std::ceil(size.y() / cell_)));
  bins_.resize(static_cast<size_t>(n_[0]) * n_[1]);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    Eigen::AlignedBox2d tb;
    for (int k = 0; k < 3; ++k) tb.extend(mesh.vertices[mesh.triangles[t][k]].head<2>());
    const auto lo = Cell(tb.min().x(), tb.min().y()), hi = Cell(tb.max().x(), tb.max().y());
    for (int j = lo[1]; j <= hi[1]; ++j) {
      for (int i = lo[0]; i <= hi[0]; ++i) bins_[size_t(j) * n_[0] + i].push_back(int(t));
    }
  }
}

std::array<int, 2> WindingIndex::Cell(double x, double y) const {
  const double q[2] = {x, y};
  std::array<int, 2> c;
  for (int a = 0; a < 2; ++a) {
    c[a] = std::clamp(static_cast<int>(std::floor((q[a] - box_.min()[a]) / cell_)), 0, n_[a] - 1);
  }
  return c;
}

bool WindingIndex::Inside(const Eigen::Vector3d& p) const {
  // The ray is nudged off the grid that CAD meshes' vertices and edges lie on.
  const double qx = p.x() + 1.3e-6 * cell_ * std::acos(-1.0);
  const double qy = p.y() + 1.7e-6 * cell_ * std::exp(1.0);
  if (!box_.contains(Eigen::Vector2d(qx, qy))) return false;
  const auto c = Cell(qx, qy);
  int winding = 0;
  for (int t : bins_[size_t(c[1]) * n_[0] + c[0]]) {
    const Eigen::Vector3i& tri = mesh_.triangles[t];
    const Eigen::Vector3d& a = mesh_.vertices[tri[0]];
    const Eigen::Vector3d& b = mesh_.vertices[tri[1]];
    const Eigen::Vector3d& d = mesh_.vertices[tri[2]];
    const double det = (b.x() - a.x()) * (d.y() - a.y()) - (d.x() - a.x()) * (b.y() - a.y());
    if (det == 0.0) continue;
    const double u = ((b.x() - qx) * (d.y() - qy) - (d.x() - qx) * (b.y() - qy)) / det;
    const double v = ((d.x() - qx) * (a.y() - qy) - (a.x() - qx) * (d.y() - qy)) / det;
    const double w = 1.0 - u - v;
    if (u < 0 || v < 0 || w < 0) continue;
    // Above p: a face whose normal points up is where the ray leaves the solid.
    if (u * a.z() + v * b.z() + w * d.z() > p.z()) winding += det > 0 ? 1 : -1;
  }
  return winding > 0;
}

SurfaceDistance::SurfaceDistance(const TriangleMesh& mesh) : mesh_(mesh) {
  for (const auto& v : mesh.vertices) box_.extend(v);
  // Cells of at least 1.5 mm, at most 128 along the longest side.
  cell_ = std::max({box_.sizes().maxCoeff() / 128.0, 0.0015, 1e-12});
  for (int a = 0; a < 3; ++a) {
    n_[a] = std::max(1, static_cast<int>(std::ceil(box_.sizes()[a] / cell_)));
  }
  // Compressed rows: triangles of cell c are triangles_[offsets_[c] .. offsets_[c + 1]).
  std::vector<std::array<int, 6>> ranges(mesh.triangles.size());
  offsets_.assign(static_cast<size_t>(n_[0]) * n_[1] * n_[2] + 1, 0);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    Eigen::AlignedBox3d tb;
    for (int k = 0; k < 3; ++k) tb.extend(mesh.vertices[mesh.triangles[t][k]]);
    for (int a = 0; a < 3; ++a) {
      ranges[t][a] = CellIndex(tb.min()[a], a);
      ranges[t][3 + a] = CellIndex(tb.max()[a], a);
    }
    ForCells(ranges[t], [&](size_t c) { ++offsets_[c + 1]; });
  }
  for (size_t c = 1; c < offsets_.size(); ++c) offsets_[c] += offsets_[c - 1];
  triangles_.resize(offsets_.back());
  std::vector<int> fill(offsets_.begin(), offsets_.end() - 1);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    ForCells(ranges[t], [&](size_t c) { triangles_[fill[c]++] = static_cast<int>(t); });
  }
}

int SurfaceDistance::CellIndex(double x, int axis) const {
  return std::clamp(static_cast<int>(std::floor((x - box_.min()[axis]) / cell_)), 0, n_[axis] - 1);
}

double SurfaceDistance::Distance(const Eigen::Vector3d& p, double limit_m) const {
  const Eigen::Vector3d clamped = p.cwiseMax(box_.min()).cwiseMin(box_.max());
  const double to_box = (clamped - p).norm();
  if (to_box >= limit_m) return limit_m;
  // Search the cells within radius r of p, doubling r until the nearest triangle found is
  // within r (a triangle in no visited cell is farther than r) or r reaches the limit.
  double r = std::min(limit_m, std::max(cell_, to_box + cell_));
  while (true) {
    double best2 = r * r;
    std::array<int, 6> range;
    for (int a = 0; a < 3; ++a) {
      range[a] = CellIndex(p[a] - r, a);
      range[3 + a] = CellIndex(p[a] + r, a);
    }
    ForCells(range, [&](size_t c) {
      for (int n = offsets_[c]; n < offsets_[c + 1]; ++n) {
        const Eigen::Vector3i& t = mesh_.triangles[triangles_[n]];
        const Eigen::Vector3d q = ClosestPointOnTriangle(
            p, mesh_.vertices[t[0]], mesh_.vertices[t[1]], mesh_.vertices[t[2]]);
        best2 = std::min(best2, (q - p).squaredNorm());
      }
    });
    if (best2 < r * r || r >= limit_m) return std::min(std::sqrt(best2), limit_m);
    r = std::min(limit_m, 2.0 * r);
  }
}

bool ClosedEnough(double closure_error, double volume, double hull_volume) {
  return closure_error < 0.01 && volume > 0.0 && volume <= 1.02 * hull_volume;
}

}  // namespace objects_internal
}  // namespace affordbench
