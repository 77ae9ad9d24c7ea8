#include "convex_geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace affordbench {
namespace dataset_internal {

void OrientOutward(TriangleMesh& mesh) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& v : mesh.vertices) centroid += v;
  centroid /= static_cast<double>(std::max<size_t>(1, mesh.vertices.size()));
  for (auto& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d& b = mesh.vertices[t[1]];
    const Eigen::Vector3d& c = mesh.vertices[t[2]];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.dot((a + b + c) / 3.0 - centroid) < 0) std::swap(t[1], t[2]);
  }
}

void Transform(TriangleMesh& mesh, const Eigen::Isometry3d& X) {
  for (auto& v : mesh.vertices) v = X * v;
}

namespace {
// Adds a polygon face (vertex indices in order) as a triangle fan.
void AddFan(TriangleMesh& mesh, const std::vector<int>& ring) {
  for (size_t i = 1; i + 1 < ring.size(); ++i) {
    mesh.triangles.emplace_back(ring[0], ring[i], ring[i + 1]);
  }
}

// Two rings of equal size (bottom, top) joined by quads, plus caps.
TriangleMesh Loft(const std::vector<Eigen::Vector3d>& bottom,
                  const std::vector<Eigen::Vector3d>& top) {
  TriangleMesh mesh;
  const int n = static_cast<int>(bottom.size());
  mesh.vertices = bottom;
  mesh.vertices.insert(mesh.vertices.end(), top.begin(), top.end());
  std::vector<int> ring_b, ring_t;
  for (int i = 0; i < n; ++i) {
    ring_b.push_back(i);
    ring_t.push_back(n + i);
    const int j = (i + 1) % n;
    mesh.triangles.emplace_back(i, j, n + j);
    mesh.triangles.emplace_back(i, n + j, n + i);
  }
  AddFan(mesh, ring_b);
  AddFan(mesh, ring_t);
  OrientOutward(mesh);
  return mesh;
}
}  // namespace

TriangleMesh Frustum(double r0, double r1, double z0, double z1, int segments,
                     const Eigen::Isometry3d& X) {
  std::vector<Eigen::Vector3d> bottom, top;
  for (int i = 0; i < segments; ++i) {
    const double a = 2.0 * M_PI * i / segments;
    bottom.emplace_back(r0 * std::cos(a), r0 * std::sin(a), z0);
    top.emplace_back(r1 * std::cos(a), r1 * std::sin(a), z1);
  }
  TriangleMesh mesh = Loft(bottom, top);
  Transform(mesh, X);
  return mesh;
}

TriangleMesh ExtrudedPolygon(const std::vector<Eigen::Vector2d>& polygon, double z0, double z1,
                             const Eigen::Isometry3d& X) {
  std::vector<Eigen::Vector3d> bottom, top;
  for (const auto& p : polygon) {
    bottom.emplace_back(p.x(), p.y(), z0);
    top.emplace_back(p.x(), p.y(), z1);
  }
  TriangleMesh mesh = Loft(bottom, top);
  Transform(mesh, X);
  return mesh;
}

TriangleMesh TaperedPolygon(const std::vector<Eigen::Vector2d>& polygon, double s0, double s1,
                            double z0, double z1, const Eigen::Isometry3d& X) {
  std::vector<Eigen::Vector3d> bottom, top;
  for (const auto& p : polygon) {
    bottom.emplace_back(s0 * p.x(), s0 * p.y(), z0);
    top.emplace_back(s1 * p.x(), s1 * p.y(), z1);
  }
  TriangleMesh mesh = Loft(bottom, top);
  Transform(mesh, X);
  return mesh;
}

TriangleMesh Box(const Eigen::Vector3d& h, const Eigen::Isometry3d& X) {
  return ExtrudedPolygon({{-h.x(), -h.y()}, {h.x(), -h.y()}, {h.x(), h.y()}, {-h.x(), h.y()}},
                         -h.z(), h.z(), X);
}

TriangleMesh Bar(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, double width_a,
                 double width_b, const Eigen::Vector3d& side, double extend) {
  const Eigen::Vector3d axis = (p1 - p0).normalized();
  const Eigen::Vector3d a = (side - side.dot(axis) * axis).normalized();
  const Eigen::Vector3d b = axis.cross(a);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear().col(0) = a;
  X.linear().col(1) = b;
  X.linear().col(2) = axis;
  X.translation() = 0.5 * (p0 + p1);
  const double half_length = 0.5 * (p1 - p0).norm() + extend;
  return Box(Eigen::Vector3d(0.5 * width_a, 0.5 * width_b, half_length), X);
}

TriangleMesh AnnularSector(double r_in0, double r_out0, double r_in1, double r_out1, double a0,
                           double a1, double z0, double z1) {
  auto ring = [&](double r_in, double r_out, double z) {
    return std::vector<Eigen::Vector3d>{{r_in * std::cos(a0), r_in * std::sin(a0), z},
                                        {r_out * std::cos(a0), r_out * std::sin(a0), z},
                                        {r_out * std::cos(a1), r_out * std::sin(a1), z},
                                        {r_in * std::cos(a1), r_in * std::sin(a1), z}};
  };
  return Loft(ring(r_in0, r_out0, z0), ring(r_in1, r_out1, z1));
}

double ConvexPiece::SignedPlaneDistance(const Eigen::Vector3d& p) const {
  double worst = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < normals.size(); ++i) {
    worst = std::max(worst, normals[i].dot(p) - offsets[i]);
  }
  return worst;
}

ConvexPiece PieceFromMesh(const TriangleMesh& mesh) {
  ConvexPiece piece;
  for (const auto& v : mesh.vertices) piece.bounds.extend(v);
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d n = (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a);
    if (n.norm() < 1e-14) continue;
    const Eigen::Vector3d u = n.normalized();
    const double d = u.dot(a);
    bool duplicate = false;
    for (size_t i = 0; i < piece.normals.size(); ++i) {
      if (piece.normals[i].dot(u) > 1.0 - 1e-9 && std::abs(piece.offsets[i] - d) < 1e-9) {
        duplicate = true;
        break;
      }
    }
    if (!duplicate) {
      piece.normals.push_back(u);
      piece.offsets.push_back(d);
    }
  }
  return piece;
}

PieceUnion::PieceUnion(std::vector<ConvexPiece> pieces) : pieces_(std::move(pieces)) {}

bool PieceUnion::InsideOther(const Eigen::Vector3d& p, int except, double tolerance) const {
  for (size_t i = 0; i < pieces_.size(); ++i) {
    if (static_cast<int>(i) == except) continue;
    const ConvexPiece& piece = pieces_[i];
    if ((piece.bounds.min().array() - tolerance > p.array()).any() ||
        (piece.bounds.max().array() + tolerance < p.array()).any()) {
      continue;
    }
    if (piece.SignedPlaneDistance(p) < tolerance) return true;
  }
  return false;
}

bool PieceUnion::RayExit(const Eigen::Vector3d& p, const Eigen::Vector3d& d, double* t_exit,
                         Eigen::Vector3d* n_exit) const {
  std::vector<std::pair<double, Eigen::Vector3d>> exits;
  if (!RayExits(p, d, &exits)) return false;
  *t_exit = exits.front().first;
  *n_exit = exits.front().second;
  return true;
}

bool PieceUnion::RayExits(const Eigen::Vector3d& p, const Eigen::Vector3d& d,
                          std::vector<std::pair<double, Eigen::Vector3d>>* exits) const {
  // Clip the ray against each piece's half-spaces (Cyrus-Beck): interval [t0, t1].
  struct Interval {
    double t0, t1;
    Eigen::Vector3d n1;
  };
  std::vector<Interval> intervals;
  for (const ConvexPiece& piece : pieces_) {
    double t0 = -std::numeric_limits<double>::infinity();
    double t1 = std::numeric_limits<double>::infinity();
    Eigen::Vector3d n1 = Eigen::Vector3d::Zero();
    bool empty = false;
    for (size_t i = 0; i < piece.normals.size() && !empty; ++i) {
      const double denom = piece.normals[i].dot(d);
      const double dist = piece.offsets[i] - piece.normals[i].dot(p);  // >= 0 inside
      if (std::abs(denom) < 1e-12) {
        if (dist < -1e-9) empty = true;
      } else if (denom > 0) {
        const double t = dist / denom;
        if (t < t1) {
          t1 = t;
          n1 = piece.normals[i];
        }
      } else {
        t0 = std::max(t0, dist / denom);
      }
      if (t0 > t1) empty = true;
    }
    if (!empty && t1 > 1e-9) intervals.push_back({t0, t1, n1});
  }
  std::sort(intervals.begin(), intervals.end(),
            [](const Interval& a, const Interval& b) { return a.t0 < b.t0; });
  constexpr double kStartTolerance = 1e-5;
  constexpr double kJoinTolerance = 1e-6;
  exits->clear();
  if (intervals.empty() || intervals.front().t0 > kStartTolerance) return false;
  // Merge overlapping intervals (sorted by start); each merged run ends at an exit.
  double reach = intervals.front().t1;
  Eigen::Vector3d normal = intervals.front().n1;
  for (size_t k = 1; k < intervals.size(); ++k) {
    const Interval& iv = intervals[k];
    if (iv.t0 > reach + kJoinTolerance) {
      exits->emplace_back(reach, normal);
      reach = iv.t1;
      normal = iv.n1;
    } else if (iv.t1 > reach) {
      reach = iv.t1;
      normal = iv.n1;
    }
  }
  exits->emplace_back(reach, normal);
  return true;
}

}  // namespace dataset_internal
}  // namespace affordbench
