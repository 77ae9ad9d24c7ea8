// Approximate convex decomposition by recursive axis-aligned bisection (see objects_internal.h
// and README.md). Why not HACD (libbullet-extras-dev): measured on a 40 mm L (exact answer:
// two boxes) subdivided to 320 / 1280 triangles, HACD needed 0.2-0.4 s / 1.6-7.4 s and its
// hulls overshot the L's volume by 8-38 % (often as much as the plain hull); this method
// gives the two boxes at any tessellation and is deterministic by construction.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "objects_internal.h"

namespace affordbench {
namespace objects_internal {
namespace {

using Index3 = std::array<int, 3>;

// Solid occupancy on a regular grid, from z-ray winding numbers.
class Voxels {
 public:
  Voxels(const TriangleMesh& mesh, int voxels_along_longest_side) : mesh_(mesh) {
    Eigen::AlignedBox3d box;
    for (const auto& v : mesh.vertices) box.extend(v);
    const Eigen::Vector3d size = box.sizes();
    h_ = std::max(size.maxCoeff() / voxels_along_longest_side, 1e-12);
    for (int a = 0; a < 3; ++a) {
      n_[a] = std::max(1, static_cast<int>(std::ceil(size[a] / h_ - 1e-9)));
    }
    // Centre the grid on the box so that boundary voxels are cut symmetrically.
    const Eigen::Vector3d extent(n_[0] * h_, n_[1] * h_, n_[2] * h_);
    origin_ = box.center() - 0.5 * extent;
    occupied_.assign(static_cast<size_t>(n_[0]) * n_[1] * n_[2], 0);
    Fill();
  }

  const Index3& dims() const { return n_; }
  double h() const { return h_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  bool at(int i, int j, int k) const { return occupied_[Flat(i, j, k)] != 0; }
  Eigen::Vector3d Centre(int i, int j, int k) const {
    return origin_ + h_ * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
  }

  // Winding number of the surface around p (> 0 inside), by a vertical ray.
  bool Inside(const Eigen::Vector3d& p) const {
    const Eigen::Vector2d q = Jittered(p.x(), p.y());
    int winding = 0;
    for (const auto& t : mesh_.triangles) {
      double z = 0.0;
      int w = 0;
      if (Crossing(t, q, &z, &w) && z < p.z()) winding += w;
    }
    return winding > 0;
  }

 private:
  size_t Flat(int i, int j, int k) const {
    return (static_cast<size_t>(k) * n_[1] + j) * n_[0] + i;
  }

  // Rays avoid passing exactly through mesh vertices and edges of grid-aligned (CAD) meshes.
  Eigen::Vector2d Jittered(double x, double y) const {
    return {x + 1.3e-4 * h_ * std::acos(-1.0), y + 1.7e-4 * h_ * std::exp(1.0)};
  }

  // Does the vertical line through q cross triangle t? Then z of the crossing and w = +1 if
  // the ray enters the solid going up (outward normal pointing down), else -1.
  bool Crossing(const Eigen::Vector3i& t, const Eigen::Vector2d& q, double* z, int* w) const {
    const Eigen::Vector3d& a = mesh_.vertices[t[0]];
    const Eigen::Vector3d& b = mesh_.vertices[t[1]];
    const Eigen::Vector3d& c = mesh_.vertices[t[2]];
    const double d = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (d == 0.0) return false;  // vertical triangle
    const double u = ((b.x() - q.x()) * (c.y() - q.y()) - (c.x() - q.x()) * (b.y() - q.y())) / d;
    const double v = ((c.x() - q.x()) * (a.y() - q.y()) - (a.x() - q.x()) * (c.y() - q.y())) / d;
    const double s = 1.0 - u - v;
    if (u < 0 || v < 0 || s < 0) return false;
    *z = u * a.z() + v * b.z() + s * c.z();
    *w = d < 0 ? 1 : -1;  // d is twice the projected area: its sign is the normal's z sign
    return true;
  }

  void Fill() {
    std::vector<std::vector<std::pair<double, int>>> columns(static_cast<size_t>(n_[0]) * n_[1]);
    for (const auto& t : mesh_.triangles) {
      Eigen::AlignedBox2d tb;
      for (int k = 0; k < 3; ++k) tb.extend(mesh_.vertices[t[k]].head<2>());
      const int i0 = std::max(0, int(std::floor((tb.min().x() - origin_.x()) / h_ - 0.5)));
      const int i1 = std::min(n_[0] - 1, int(std::ceil((tb.max().x() - origin_.x()) / h_)));
      const int j0 = std::max(0, int(std::floor((tb.min().y() - origin_.y()) / h_ - 0.5)));
      const int j1 = std::min(n_[1] - 1, int(std::ceil((tb.max().y() - origin_.y()) / h_)));
      for (int j = j0; j <= j1; ++j) {
        for (int i = i0; i <= i1; ++i) {
          const Eigen::Vector3d c = Centre(i, j, 0);
          double z = 0.0;
          int w = 0;
          if (Crossing(t, Jittered(c.x(), c.y()), &z, &w)) {
            columns[static_cast<size_t>(j) * n_[0] + i].emplace_back(z, w);
          }
        }
      }
    }
    for (int j = 0; j < n_[1]; ++j) {
      for (int i = 0; i < n_[0]; ++i) {
        auto& crossings = columns[static_cast<size_t>(j) * n_[0] + i];
        std::sort(crossings.begin(), crossings.end());
        size_t next = 0;
        int winding = 0;
        for (int k = 0; k < n_[2]; ++k) {
          const double z = Centre(i, j, k).z();
          while (next < crossings.size() && crossings[next].first < z) {
            winding += crossings[next++].second;
          }
          occupied_[Flat(i, j, k)] = winding > 0 ? 1 : 0;
        }
      }
    }
  }

  const TriangleMesh& mesh_;
  double h_ = 0.0;
  Index3 n_{1, 1, 1};
  Eigen::Vector3d origin_;
  std::vector<uint8_t> occupied_;
};

// A piece: the solid inside the voxel-aligned box [lo, hi).
struct Piece {
  Index3 lo, hi;
  int voxel_count = 0;
  ConvexHull hull;      // exact hull of solid ∩ box (uncapped)
  double excess = 0.0;  // hull volume minus the solid's (voxel) volume in the box
};

// Sutherland-Hodgman clip of a polygon against one axis-aligned half-space.
std::vector<Eigen::Vector3d> Clip(const std::vector<Eigen::Vector3d>& polygon, int axis,
                                  double bound, bool keep_above) {
  std::vector<Eigen::Vector3d> out;
  const size_t n = polygon.size();
  for (size_t e = 0; e < n; ++e) {
    const Eigen::Vector3d& p = polygon[e];
    const Eigen::Vector3d& q = polygon[(e + 1) % n];
    const double dp = keep_above ? p[axis] - bound : bound - p[axis];
    const double dq = keep_above ? q[axis] - bound : bound - q[axis];
    if (dp >= 0) out.push_back(p);
    if ((dp >= 0) != (dq >= 0)) {
      const double t = dp / (dp - dq);
      Eigen::Vector3d x = p + t * (q - p);
      x[axis] = bound;
      out.push_back(x);
    }
  }
  return out;
}

class Decomposer {
 public:
  Decomposer(const TriangleMesh& mesh, const DecompositionParams& params)
      : mesh_(mesh), params_(params), voxels_(mesh, params.voxels_along_longest_side) {
    double closure = 0.0;
    total_volume_ = SurfaceIntegrals(mesh, &closure).volume;
    for (const auto& t : mesh.triangles) {
      Eigen::AlignedBox3d b;
      for (int k = 0; k < 3; ++k) b.extend(mesh.vertices[t[k]]);
      triangle_boxes_.push_back(b);
    }
  }

  std::vector<ConvexHull> Run() {
    std::vector<Piece> pieces;
    pieces.push_back(MakePiece({0, 0, 0}, voxels_.dims()));
    std::vector<bool> final(1, false);
    const double tolerance = params_.max_excess_fraction * total_volume_;
    while (static_cast<int>(pieces.size()) < params_.max_hulls) {
      int worst = -1;
      for (size_t p = 0; p < pieces.size(); ++p) {
        if (final[p] || pieces[p].excess <= tolerance) continue;
        if (worst < 0 || pieces[p].excess > pieces[worst].excess) worst = static_cast<int>(p);
      }
      if (worst < 0) break;
      Piece left, right;
      if (!Split(pieces[worst], &left, &right)) {
        final[worst] = true;
        continue;
      }
      pieces[worst] = std::move(left);
      final[worst] = false;
      if (right.hull.volume > 0.0 || right.voxel_count > 0) {
        pieces.push_back(std::move(right));
        final.push_back(false);
      }
      if (pieces[worst].hull.volume <= 0.0 && pieces[worst].voxel_count == 0) {
        pieces.erase(pieces.begin() + worst);
        final.erase(final.begin() + worst);
      }
    }
    std::vector<ConvexHull> hulls;
    for (const Piece& p : pieces) {
      if (p.hull.volume <= 0.0) continue;
      hulls.push_back(ComputeHull(p.hull.vertices, params_.max_hull_vertices));
    }
    return hulls;
  }

 private:
  Piece MakePiece(const Index3& lo, const Index3& hi) const {
    Piece piece;
    piece.lo = lo;
    piece.hi = hi;
    for (int k = lo[2]; k < hi[2]; ++k) {
      for (int j = lo[1]; j < hi[1]; ++j) {
        for (int i = lo[0]; i < hi[0]; ++i) piece.voxel_count += voxels_.at(i, j, k);
      }
    }
    piece.hull = ComputeHull(ClippedPoints(lo, hi));
    const double h = voxels_.h();
    piece.excess = piece.hull.volume - piece.voxel_count * h * h * h;
    return piece;
  }

  Eigen::AlignedBox3d GeometricBox(const Index3& lo, const Index3& hi) const {
    const double h = voxels_.h();
    const Eigen::Vector3d o = voxels_.origin();
    Eigen::Vector3d min = o + h * Eigen::Vector3d(lo[0], lo[1], lo[2]);
    Eigen::Vector3d max = o + h * Eigen::Vector3d(hi[0], hi[1], hi[2]);
    // The outermost faces of the grid enclose the whole surface.
    for (int a = 0; a < 3; ++a) {
      if (lo[a] == 0) min[a] = -std::numeric_limits<double>::infinity();
      if (hi[a] == voxels_.dims()[a]) max[a] = std::numeric_limits<double>::infinity();
    }
    return Eigen::AlignedBox3d(min, max);
  }

  // Vertices of conv(solid ∩ box): the surface clipped to the box, plus box corners inside.
  std::vector<Eigen::Vector3d> ClippedPoints(const Index3& lo, const Index3& hi) const {
    const Eigen::AlignedBox3d box = GeometricBox(lo, hi);
    std::vector<Eigen::Vector3d> points;
    for (size_t t = 0; t < mesh_.triangles.size(); ++t) {
      if (!box.intersects(triangle_boxes_[t])) continue;
      std::vector<Eigen::Vector3d> polygon;
      for (int k = 0; k < 3; ++k) polygon.push_back(mesh_.vertices[mesh_.triangles[t][k]]);
      if (!FacesIntoBox(polygon, box)) continue;
      if (!box.contains(triangle_boxes_[t])) {
        for (int a = 0; a < 3 && !polygon.empty(); ++a) {
          if (std::isfinite(box.min()[a])) polygon = Clip(polygon, a, box.min()[a], true);
          if (!polygon.empty() && std::isfinite(box.max()[a])) {
            polygon = Clip(polygon, a, box.max()[a], false);
          }
        }
      }
      // A triangle that only touches the box (along an edge or a vertex) adds nothing of the
      // solid's interior: drop clipped polygons without area.
      if (polygon.size() < 3) continue;
      Eigen::Vector3d area = Eigen::Vector3d::Zero();
      for (size_t k = 1; k + 1 < polygon.size(); ++k) {
        area += (polygon[k] - polygon[0]).cross(polygon[k + 1] - polygon[0]);
      }
      const double scale = voxels_.h() * voxels_.dims()[0];
      if (area.norm() <= 1e-12 * scale * scale) continue;
      points.insert(points.end(), polygon.begin(), polygon.end());
    }
    for (int c = 0; c < 8; ++c) {
      Eigen::Vector3d corner;
      bool finite = true;
      for (int a = 0; a < 3; ++a) {
        corner[a] = (c >> a) & 1 ? box.max()[a] : box.min()[a];
        finite = finite && std::isfinite(corner[a]);
      }
      if (finite && voxels_.Inside(corner)) points.push_back(corner);
    }
    return points;
  }

  // A triangle lying in one of the box's faces bounds the solid on one side only: it belongs
  // to the box only if the solid is inside (outward normal pointing out of the box).
  bool FacesIntoBox(const std::vector<Eigen::Vector3d>& tri, const Eigen::AlignedBox3d& box) const {
    const double eps = 1e-9 * voxels_.h() * voxels_.dims()[0];
    const Eigen::Vector3d n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    for (int a = 0; a < 3; ++a) {
      for (int side = 0; side < 2; ++side) {
        const double bound = side == 0 ? box.min()[a] : box.max()[a];
        if (!std::isfinite(bound)) continue;
        bool in_plane = true;
        for (const auto& v : tri) in_plane = in_plane && std::abs(v[a] - bound) <= eps;
        if (in_plane) return side == 0 ? n[a] < 0 : n[a] > 0;
      }
    }
    return true;
  }

  // Hull volume of the occupied voxel centres in [lo, hi): per (i, j) column its lowest and
  // highest occupied voxel span the same hull as the whole column.
  double VoxelHullVolume(const Index3& lo, const Index3& hi) const {
    std::vector<Eigen::Vector3d> points;
    for (int j = lo[1]; j < hi[1]; ++j) {
      for (int i = lo[0]; i < hi[0]; ++i) {
        int k_min = -1, k_max = -1;
        for (int k = lo[2]; k < hi[2]; ++k) {
          if (!voxels_.at(i, j, k)) continue;
          if (k_min < 0) k_min = k;
          k_max = k;
        }
        if (k_min < 0) continue;
        points.push_back(voxels_.Centre(i, j, k_min));
        if (k_max != k_min) points.push_back(voxels_.Centre(i, j, k_max));
      }
    }
    return points.size() < 4 ? 0.0 : ComputeHull(points).volume;
  }

  bool Split(const Piece& piece, Piece* left, Piece* right) const {
    // Occupied extent of the piece (candidate planes cut through it).
    Index3 olo = piece.hi, ohi = piece.lo;
    for (int k = piece.lo[2]; k < piece.hi[2]; ++k) {
      for (int j = piece.lo[1]; j < piece.hi[1]; ++j) {
        for (int i = piece.lo[0]; i < piece.hi[0]; ++i) {
          if (!voxels_.at(i, j, k)) continue;
          const Index3 v{i, j, k};
          for (int a = 0; a < 3; ++a) {
            olo[a] = std::min(olo[a], v[a]);
            ohi[a] = std::max(ohi[a], v[a] + 1);
          }
        }
      }
    }
    double best_cost = std::numeric_limits<double>::infinity();
    int best_axis = -1, best_plane = 0;
    for (int a = 0; a < 3; ++a) {
      const int span = ohi[a] - olo[a];
      if (span < 2) continue;
      const int count = std::min(span - 1, params_.max_candidate_planes_per_axis);
      int previous = -1;
      for (int m = 1; m <= count; ++m) {
        const int plane = olo[a] + static_cast<int>(std::lround(double(span) * m / (count + 1)));
        if (plane == previous || plane <= olo[a] || plane >= ohi[a]) continue;
        previous = plane;
        Index3 left_hi = ohi, right_lo = olo;
        left_hi[a] = plane;
        right_lo[a] = plane;
        const double cost = VoxelHullVolume(olo, left_hi) + VoxelHullVolume(right_lo, ohi);
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = a;
          best_plane = plane;
        }
      }
    }
    if (best_axis < 0) return false;
    // Refine: every plane between the neighbours of the best coarse candidate (the concave
    // corner of a CAD shape rarely falls on the coarse spacing).
    {
      const int a = best_axis;
      const int step = (ohi[a] - olo[a]) / (params_.max_candidate_planes_per_axis + 1) + 1;
      const int coarse = best_plane;
      for (int plane = std::max(olo[a] + 1, coarse - step);
           plane <= std::min(ohi[a] - 1, coarse + step); ++plane) {
        if (plane == coarse) continue;
        Index3 left_hi = ohi, right_lo = olo;
        left_hi[a] = plane;
        right_lo[a] = plane;
        const double cost = VoxelHullVolume(olo, left_hi) + VoxelHullVolume(right_lo, ohi);
        if (cost < best_cost) {
          best_cost = cost;
          best_plane = plane;
        }
      }
    }
    Index3 left_hi = piece.hi, right_lo = piece.lo;
    left_hi[best_axis] = best_plane;
    right_lo[best_axis] = best_plane;
    *left = MakePiece(piece.lo, left_hi);
    *right = MakePiece(right_lo, piece.hi);
    return true;
  }

  const TriangleMesh& mesh_;
  DecompositionParams params_;
  Voxels voxels_;
  double total_volume_ = 0.0;
  std::vector<Eigen::AlignedBox3d> triangle_boxes_;
};

}  // namespace

std::vector<ConvexHull> DecomposeConcave(const TriangleMesh& mesh,
                                         const DecompositionParams& params) {
  std::vector<ConvexHull> hulls;
  if (mesh.triangles.size() >= 4) hulls = Decomposer(mesh, params).Run();
  if (hulls.empty()) hulls.push_back(ComputeHull(mesh.vertices, params.max_hull_vertices));
  MergeHullsToCap(hulls, params.max_hulls, params.max_hull_vertices);
  return hulls;
}

}  // namespace objects_internal
}  // namespace affordbench
