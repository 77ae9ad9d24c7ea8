// Farthest-point thinning, shared by every cloud AffordBench makes (dataset clouds, clouds of
// user meshes), so that they are thinned the same way.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace affordbench {

// Indices of `n` points chosen by iterative farthest-point sampling on squared Euclidean
// distance, starting at index 0 (deterministic). If `points` has at most `n` entries, all
// indices in order.
std::vector<size_t> FarthestPointIndices(const std::vector<Eigen::Vector3d>& points, size_t n);

}  // namespace affordbench
