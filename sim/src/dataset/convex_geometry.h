// Internals of the dataset component: convex-piece primitives for procedural objects, and
// queries on a union of convex pieces (inside test, ray exit) used by cloud sampling and the
// antipodal sampler. Not a public API; tests/dataset may include it.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "affordbench/sim/object.h"

namespace affordbench {
namespace dataset_internal {

// Primitives: closed convex meshes with outward (counter-clockwise seen from outside)
// triangles, placed by X (default identity).
// Frustum along local z from z0 (radius r0) to z1 (radius r1), `segments` sides.
TriangleMesh Frustum(double r0, double r1, double z0, double z1, int segments,
                     const Eigen::Isometry3d& X = Eigen::Isometry3d::Identity());
// Convex polygon (local x, y; either winding) extruded along local z from z0 to z1.
TriangleMesh ExtrudedPolygon(const std::vector<Eigen::Vector2d>& polygon, double z0, double z1,
                             const Eigen::Isometry3d& X = Eigen::Isometry3d::Identity());
// Convex polygon (local x, y; either winding) scaled by s0 at z0 and by s1 at z1 about the local
// origin (a homothetic loft, so the piece stays convex), placed by X.
TriangleMesh TaperedPolygon(const std::vector<Eigen::Vector2d>& polygon, double s0, double s1,
                            double z0, double z1,
                            const Eigen::Isometry3d& X = Eigen::Isometry3d::Identity());
// Axis-aligned box (half extents) placed by X.
TriangleMesh Box(const Eigen::Vector3d& half_extents,
                 const Eigen::Isometry3d& X = Eigen::Isometry3d::Identity());
// Bar with a rectangular cross-section from p0 to p1 (extended by `extend` at both ends so
// chained bars overlap); `width_a` along `side` (made perpendicular), `width_b` along the third
// axis.
TriangleMesh Bar(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, double width_a,
                 double width_b, const Eigen::Vector3d& side, double extend);
// A sector of a tapered annulus about z: radii (inner, outer) at z0 and at z1, angles a0..a1.
TriangleMesh AnnularSector(double r_in0, double r_out0, double r_in1, double r_out1, double a0,
                           double a1, double z0, double z1);

// Re-orients every triangle of a convex mesh outward (away from the vertex centroid).
void OrientOutward(TriangleMesh& mesh);
void Transform(TriangleMesh& mesh, const Eigen::Isometry3d& X);

// A convex piece as half-spaces n.p <= d (n unit, outward), deduplicated.
struct ConvexPiece {
  std::vector<Eigen::Vector3d> normals;  // (n_planes) outward unit normals, O frame
  std::vector<double> offsets;           // (n_planes)
  Eigen::AlignedBox3d bounds;
  // max_i (n_i.p - d_i): < 0 inside, 0 on the surface, > 0 outside (a lower bound of the
  // distance outside).
  double SignedPlaneDistance(const Eigen::Vector3d& p) const;
};
ConvexPiece PieceFromMesh(const TriangleMesh& mesh);

// The union of convex pieces (a procedural object's solid).
class PieceUnion {
 public:
  explicit PieceUnion(std::vector<ConvexPiece> pieces);
  const std::vector<ConvexPiece>& pieces() const { return pieces_; }
  // True if p lies inside (or within `tolerance` of) any piece other than `except`.
  bool InsideOther(const Eigen::Vector3d& p, int except, double tolerance) const;
  // Casts a ray from p (on or inside the solid) along unit d and returns the distance to where
  // it leaves the union for good (following overlapping pieces), with the exit face's outward
  // normal. Returns false if the ray is not inside any piece at its start.
  bool RayExit(const Eigen::Vector3d& p, const Eigen::Vector3d& d, double* t_exit,
               Eigen::Vector3d* n_exit) const;
  // Every place the ray leaves the union (t ascending, with the exit face's outward normal):
  // through a hollow vessel, the inner wall face, then the far outer face.
  bool RayExits(const Eigen::Vector3d& p, const Eigen::Vector3d& d,
                std::vector<std::pair<double, Eigen::Vector3d>>* exits) const;

 private:
  std::vector<ConvexPiece> pieces_;
};

}  // namespace dataset_internal
}  // namespace affordbench
