// Internals of the objects component: mesh clean-up, mass properties, hulls, decomposition.
// Not a public API; tests may include it (tests/objects) to check the pieces directly.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "affordbench/sim/object.h"

namespace affordbench {
namespace objects_internal {

// A surface part before assembly, in O.
struct PartMesh {
  std::string name;
  TriangleMesh mesh;
};

// Reads a PLY file (ascii or binary) as one part; throws InputError naming the file.
std::vector<PartMesh> ReadPly(const std::string& path);

// Welds vertices closer than `weld_tolerance_m` (grid hashing), drops triangles with repeated
// vertices or (near-)zero area, removes duplicated triangles (an opposite-winding pair cancels:
// both go), and drops unreferenced vertices. Returns the number of triangles removed.
int CleanMesh(TriangleMesh& mesh, double weld_tolerance_m);

// Makes the winding consistent across manifold edges (BFS per connected component; each
// component keeps the orientation of the majority of its faces) and flips the whole mesh if
// its signed volume is negative. Returns the number of triangles flipped.
int OrientConsistently(TriangleMesh& mesh);

struct EdgeCounts {
  int boundary = 0;     // edges used by one triangle
  int nonmanifold = 0;  // edges used by more than two
};
EdgeCounts CountEdges(const TriangleMesh& mesh);

double SurfaceArea(const TriangleMesh& mesh);

// Volume integrals of a solid of uniform unit density.
struct VolumeIntegrals {
  double volume = 0.0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();       // in O
  Eigen::Matrix3d second_moment = Eigen::Matrix3d::Zero();  // ∫ r r^T dV about centroid, O axes
};

// Signed-tetrahedra integrals of the closed surface (divergence theorem), taken about the
// bounding-box centre. `closure_error` is the relative volume uncertainty from openings:
// |Σ A_i n_i| · (half the bbox diagonal) / 3 / |V| (0 for a closed surface).
VolumeIntegrals SurfaceIntegrals(const TriangleMesh& mesh, double* closure_error);

// Sums solids (parallel-axis theorem).
VolumeIntegrals Combine(const std::vector<VolumeIntegrals>& solids);

// Inertia tensor about the centroid for density rho.
Eigen::Matrix3d InertiaFromSecondMoment(const Eigen::Matrix3d& second_moment, double rho);

struct ConvexHull {
  std::vector<Eigen::Vector3d> vertices;
  TriangleMesh mesh;  // closed, outward triangles over `vertices`
  double volume = 0.0;
};

// Convex hull (Bullet's btConvexHullComputer). With max_vertices > 0 and more hull vertices
// than that, keeps a farthest-point subset of the hull vertices and re-hulls. A flat or
// degenerate input gives a hull with volume 0.
ConvexHull ComputeHull(const std::vector<Eigen::Vector3d>& points, int max_vertices = 0);

// The same cap applied to an already computed hull.
ConvexHull CapHull(ConvexHull hull, int max_vertices);

VolumeIntegrals HullIntegrals(const ConvexHull& hull);

struct DecompositionParams {
  int max_hulls = 32;
  int max_hull_vertices = 64;
  // Stop splitting when no piece's hull exceeds the solid inside it by more than this
  // fraction of the whole solid's volume.
  double max_excess_fraction = 0.02;
  int voxels_along_longest_side = 40;  // guidance grid resolution
  int max_candidate_planes_per_axis = 12;
};

// Approximate convex decomposition of one closed, outward-oriented surface: recursive
// axis-aligned bisection of its bounding box, the split planes chosen on a voxelisation of
// the solid (the cut minimising the pieces' voxel-hull volumes), each piece's hull computed
// exactly from the surface clipped to the piece's box (plus box corners inside the solid).
// Always returns at least one hull and at most params.max_hulls. See README.
std::vector<ConvexHull> DecomposeConcave(const TriangleMesh& mesh,
                                         const DecompositionParams& params);

// Greedily merges the pair of hulls whose merged hull adds the least volume until at most
// max_hulls remain.
void MergeHullsToCap(std::vector<ConvexHull>& hulls, int max_hulls, int max_hull_vertices);

// Distances from points to one convex polytope (a hull's closed triangle mesh).
class PolytopeQuery {
 public:
  explicit PolytopeQuery(const ConvexHull& hull);
  // max over face planes of n.p - d: <= 0 inside (then minus the exact depth below the
  // surface), > 0 outside (a lower bound of the distance; exact only in front of a face).
  double SignedPlaneDistance(const Eigen::Vector3d& p) const;
  // Exact signed distance: minus the depth inside, the point-to-polytope distance outside.
  double SignedDistance(const Eigen::Vector3d& p) const;
  // Distance to the polytope's bounding box (0 inside it): a lower bound of SignedDistance.
  double BoxDistance(const Eigen::Vector3d& p) const;
  const Eigen::AlignedBox3d& box() const { return box_; }

 private:
  TriangleMesh mesh_;
  std::vector<Eigen::Vector3d> normals_;  // unit outward normal per (non-degenerate) triangle
  std::vector<double> offsets_;
  Eigen::AlignedBox3d box_;
};

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

struct SurfaceSample {
  Eigen::Vector3d p;
  int triangle = 0;
};
// `n` area-weighted samples on the mesh (deterministic for a seed).
std::vector<SurfaceSample> SampleSurface(const TriangleMesh& mesh, int n, uint64_t seed);

// Shared by LoadObjectMesh and ObjectFromParts. `mode` is "auto", "hull", "decompose" or
// "parts" (one hull per part; decompose concave parts when `decompose_concave`).
ObjectAsset BuildAsset(const std::string& name, std::vector<PartMesh> parts,
                       const ObjectLoadOptions& options, const std::string& mode,
                       bool decompose_concave);

}  // namespace objects_internal
}  // namespace affordbench
