#include "affordbench/core/sampling.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <limits>

#include "affordbench/core/random.h"

namespace affordbench {

bool AreaWeightedSampler::Add(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                              const Eigen::Vector3d& c) {
  const double area = 0.5 * (b - a).cross(c - a).norm();
  if (area < kMinArea) return false;
  triangles_.push_back({a, b, c});
  total_ += area;
  cumulative_.push_back(total_);
  return true;
}

Eigen::Vector3d AreaWeightedSampler::Normal(size_t i) const {
  const auto& t = triangles_[i];
  return (t[1] - t[0]).cross(t[2] - t[0]).normalized();
}

AreaWeightedSampler::Sample AreaWeightedSampler::Draw(Rng& rng) const {
  const double r = rng.Uniform() * total_;
  Sample s;
  s.triangle = std::min<size_t>(
      std::upper_bound(cumulative_.begin(), cumulative_.end(), r) - cumulative_.begin(),
      triangles_.size() - 1);
  const auto& t = triangles_[s.triangle];
  double u = rng.Uniform(), v = rng.Uniform();
  if (u + v > 1.0) {  // fold the far half of the parallelogram back onto the triangle
    u = 1.0 - u;
    v = 1.0 - v;
  }
  s.p = t[0] + u * (t[1] - t[0]) + v * (t[2] - t[0]);
  return s;
}

std::vector<size_t> FarthestPointIndices(const std::vector<Eigen::Vector3d>& points, size_t n) {
  std::vector<size_t> chosen;
  if (points.size() <= n) {
    for (size_t i = 0; i < points.size(); ++i) chosen.push_back(i);
    return chosen;
  }
  chosen.reserve(n);
  std::vector<double> nearest(points.size(), std::numeric_limits<double>::infinity());
  size_t current = 0;
  for (size_t k = 0; k < n; ++k) {
    chosen.push_back(current);
    const Eigen::Vector3d& c = points[current];
    size_t farthest = 0;
    double farthest_d = -1.0;
    for (size_t i = 0; i < points.size(); ++i) {
      const double d = (points[i] - c).squaredNorm();
      if (d < nearest[i]) nearest[i] = d;
      if (nearest[i] > farthest_d) {
        farthest_d = nearest[i];
        farthest = i;
      }
    }
    current = farthest;
  }
  return chosen;
}

}  // namespace affordbench
