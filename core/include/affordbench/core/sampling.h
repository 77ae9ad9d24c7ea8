// Surface sampling shared by every cloud AffordBench makes (dataset clouds, clouds of user
// meshes), so that they are sampled and thinned the same way: area-weighted random points on
// triangles, then farthest-point thinning.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace affordbench {

class Rng;

/// Area-weighted random points on a set of triangles: each draw picks a triangle with
/// probability proportional to its area, then a uniform point in it. A draw takes three
/// Rng::Uniform() values, in this order: the triangle, then two barycentric coordinates.
class AreaWeightedSampler {
 public:
  // Triangles below this area (m^2) are skipped: they cannot be hit and have no normal.
  static constexpr double kMinArea = 1e-14;

  // Adds triangle (a, b, c); returns false, and skips it, if its area is below kMinArea.
  // Triangle indices count the added triangles only.
  bool Add(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c);

  size_t size() const { return triangles_.size(); }
  double total_area() const { return total_; }
  // Unit normal of triangle i by the right-hand rule (a, b, c).
  Eigen::Vector3d Normal(size_t i) const;

  struct Sample {
    size_t triangle = 0;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
  };
  // One point. Requires size() > 0.
  Sample Draw(Rng& rng) const;

 private:
  std::vector<std::array<Eigen::Vector3d, 3>> triangles_;
  std::vector<double> cumulative_;  // running sum of the areas
  double total_ = 0.0;
};

// Indices of `n` points chosen by iterative farthest-point sampling on squared Euclidean
// distance, starting at index 0 (deterministic). If `points` has at most `n` entries, all
// indices in order.
std::vector<size_t> FarthestPointIndices(const std::vector<Eigen::Vector3d>& points, size_t n);

}  // namespace affordbench
