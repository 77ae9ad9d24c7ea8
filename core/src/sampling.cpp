#include "affordbench/core/sampling.h"

#include <limits>

namespace affordbench {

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
