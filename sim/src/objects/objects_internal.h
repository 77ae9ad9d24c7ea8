// Internals of the objects component: mesh clean-up, mass properties, hulls, decomposition.
// Not a public API; tests may include it (tests/objects) to check the pieces directly.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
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

// The same for a thin shell of unit areal density on the surface: `volume` is the area,
// `second_moment` is ∫ r r^T dA about the centroid.
VolumeIntegrals ShellIntegrals(const TriangleMesh& mesh);

// Integrals of `factor` times the density (volume and second moment scaled).
VolumeIntegrals Scaled(VolumeIntegrals integrals, double factor);

// Sums solids (parallel-axis theorem).
VolumeIntegrals Combine(const std::vector<VolumeIntegrals>& solids);

// Inertia tensor about the centroid for density rho.
Eigen::Matrix3d InertiaFromSecondMoment(const Eigen::Matrix3d& second_moment, double rho);

struct ConvexHull {
  std::vector<Eigen::Vector3d> vertices;
  TriangleMesh mesh;  // closed, outward triangles over `vertices`
  // One per face: unit outward normal n and offset d (n.v <= d for every vertex v).
  std::vector<Eigen::Vector4d> planes;
  double volume = 0.0;
};

// Convex hull (Bullet's btConvexHullComputer). With max_vertices > 0 and more hull vertices
// than that, an inner approximation by at most max_vertices of them (CapHull). A flat or
// degenerate input gives a hull with volume 0.
ConvexHull ComputeHull(const std::vector<Eigen::Vector3d>& points, int max_vertices = 0);

// The same cap applied to an already computed hull: quickhull-like rounds over its vertices
// (per face, the vertex farthest outside), so the capped hull misses as little as possible.
ConvexHull CapHull(ConvexHull hull, int max_vertices);

VolumeIntegrals HullIntegrals(const ConvexHull& hull);

struct DecompositionParams {
  int max_hulls = 1024;
  int max_split_pieces = 2048;  // the bisection's own cap, before merging back
  int max_hull_vertices = 64;
  // A piece is split again while any of its surface samples lies farther than this from its
  // hull, inside or outside (below the 1 mm of the hull-fit goal, for margin), or its hull's
  // surface farther than this off the object (plus the shell thickness, for an open surface).
  // Objects over 0.8 m across get 1/1000 of their diagonal.
  double tolerance_m = 0.0008;
  // Splitting stops once the misfitting area (surface off its piece's hull, hull surface off
  // the object) is at most this share of the surface.
  double misfit_budget = 0.003;
  int samples = 40000;                // evaluation samples over the part's surface
  int split_samples = 256;            // of a piece's samples, used to rank candidate cuts
  int hull_samples = 128;             // per piece hull, to find hull faces spanning empty space
  // ... and at least this many per the part's surface area (the density of the hull-fit check's
  // 10,000 samples), so that a large hull is sampled as finely as the check samples it.
  double hull_sample_density = 10000;
  int split_hull_samples = 32;        // the same per candidate half
  double min_piece_size_m = 0.0015;   // no cut closer than this to a piece's material bounds
  double shell_thickness_m = 0.0015;  // open surfaces: hulls extend this far inward
};

// Convex decomposition of one outward-oriented surface, driven by the hull fit: recursive
// axis-aligned bisection of its bounds; each piece's hull is exact (the surface clipped to the
// piece's box plus, for a `closed` surface, the box corners inside the solid; for an open one,
// the clipped surface moved inward by the shell thickness), vertex-capped; the piece with the
// most misfitting samples is cut next (the candidate cut that the sample hulls of its halves
// say fits best), until every piece fits or max_hulls is reached. Deterministic. See README.
std::vector<ConvexHull> DecomposeToFit(const TriangleMesh& mesh, bool closed,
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
  std::vector<Eigen::Vector3d> normals_;  // unit outward normal per face
  std::vector<double> offsets_;
  Eigen::AlignedBox3d box_;
};

// Inside/outside of a closed (or nearly closed) outward-oriented surface: winding numbers by
// vertical rays, the triangles binned on an xy grid. Keeps a reference to `mesh`.
class WindingIndex {
 public:
  explicit WindingIndex(const TriangleMesh& mesh);
  bool Inside(const Eigen::Vector3d& p) const;

 private:
  std::array<int, 2> Cell(double x, double y) const;
  const TriangleMesh& mesh_;
  Eigen::AlignedBox2d box_;
  double cell_ = 1.0;
  int n_[2] = {1, 1};
  std::vector<std::vector<int>> bins_;
};

// Distance from points to a triangle mesh, the triangles binned on a uniform grid. Keeps a
// reference to `mesh`.
class SurfaceDistance {
 public:
  explicit SurfaceDistance(const TriangleMesh& mesh);
  // min(distance to the surface, limit_m). Costs grow with limit_m / 1.5 mm cubed.
  double Distance(const Eigen::Vector3d& p, double limit_m) const;

 private:
  int CellIndex(double x, int axis) const;
  // Calls f(flat cell index) for the cells [lo, hi] (range = lo x, y, z, hi x, y, z).
  template <typename F>
  void ForCells(const std::array<int, 6>& range, F&& f) const {
    for (int k = range[2]; k <= range[5]; ++k) {
      for (int j = range[1]; j <= range[4]; ++j) {
        for (int i = range[0]; i <= range[3]; ++i) f((size_t(k) * n_[1] + j) * n_[0] + i);
      }
    }
  }
  const TriangleMesh& mesh_;
  Eigen::AlignedBox3d box_;
  double cell_ = 1.0;
  int n_[3] = {1, 1, 1};
  std::vector<int> offsets_;    // per cell, into triangles_ (one more entry than cells)
  std::vector<int> triangles_;  // triangle indices, grouped by cell
};

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

struct SurfaceSample {
  Eigen::Vector3d p;
  int triangle = 0;
};
// `n` area-weighted samples on the mesh (deterministic for a seed).
std::vector<SurfaceSample> SampleSurface(const TriangleMesh& mesh, int n, uint64_t seed);

// The closure rule of the mass properties (README): openings change the enclosed volume by
// less than 1 %, and 0 < volume <= 1.02 x its hull's. `closure_error` and `volume` as from
// SurfaceIntegrals.
bool ClosedEnough(double closure_error, double volume, double hull_volume);

// Shared by LoadObjectMesh and ObjectFromParts. `mode` is "auto", "hull", "decompose" or
// "parts" (one hull per part; decompose concave parts when `decompose_concave`).
ObjectAsset BuildAsset(const std::string& name, std::vector<PartMesh> parts,
                       const ObjectLoadOptions& options, const std::string& mode,
                       bool decompose_concave);

}  // namespace objects_internal
}  // namespace affordbench
