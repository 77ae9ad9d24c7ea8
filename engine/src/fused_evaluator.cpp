// The fused evaluator's neighbour search (fused_evaluator.h). Compiled with the baseline flags
// only (no FMA contraction): the crop centre and the squared distances round exactly as the
// element-wise float operations of GraspEvaluatorImpl::forward, so the neighbour sets agree
// with torch's topk except where the K-th and (K+1)-th distances are within one rounding.
#include "fused_evaluator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

namespace affordbench::engine::fused {

namespace {

// The crop centre p_OG + crop_depth * (third column of R_OG) of candidate g (q x y z w, p).
std::array<float, 3> CropCentre(const EvaluatorWeights& w, const float* gr) {
  float x = gr[0], y = gr[1], z = gr[2], qw = gr[3];
  const float qn = std::max(std::sqrt(x * x + y * y + z * z + qw * qw), 1e-12f);
  x = x / qn, y = y / qn, z = z / qn, qw = qw / qn;
  const float r02 = 2 * (x * z + y * qw), r12 = 2 * (y * z - x * qw), r22 = 1 - 2 * (x * x + y * y);
  return {gr[4] + w.crop_depth * r02, gr[5] + w.crop_depth * r12, gr[6] + w.crop_depth * r22};
}

float SquaredDistance(const std::array<float, 3>& c, const float* p) {
  const float dx = c[0] - p[0], dy = c[1] - p[1], dz = c[2] - p[2];
  return dx * dx + dy * dy + dz * dz;
}

// The K smallest (d2, index) pairs of every point: a max-heap of K, in index order, so that an
// equal distance never displaces a lower index.
void NearestByScan(const std::array<float, 3>& c, const float* xyz, int n, int K,
                   std::vector<std::pair<float, int32_t>>& heap, int32_t* out) {
  heap.clear();
  for (int32_t i = 0; i < K; ++i) heap.emplace_back(SquaredDistance(c, xyz + 3 * i), i);
  std::make_heap(heap.begin(), heap.end());
  for (int32_t i = K; i < n; ++i) {
    const float d2 = SquaredDistance(c, xyz + 3 * i);
    if (d2 < heap.front().first) {
      std::pop_heap(heap.begin(), heap.end());
      heap.back() = {d2, i};
      std::push_heap(heap.begin(), heap.end());
    }
  }
  for (int k = 0; k < K; ++k) out[k] = heap[k].second;
}

// The same K smallest (d2, index) pairs, visiting the grid's cells in rings (Chebyshev distance
// R = 0, 1, ...) around the centre's cell, clamped into the grid. After ring R every point not
// visited lies beyond one of the visited block's faces that has cells behind it, so at least
// `bound` from the centre; once K visited points lie strictly inside the bound (less a margin
// for rounding), the K smallest pairs are among them and no other point can enter or tie.
void NearestByGrid(const std::array<float, 3>& c, const float* xyz, const PointGrid& grid, int K,
                   std::vector<std::pair<float, int32_t>>& found, int32_t* out) {
  std::array<int, 3> origin;
  for (int k = 0; k < 3; ++k) {
    const double f = std::floor((static_cast<double>(c[k]) - grid.lo[k]) / grid.cell);
    origin[k] = static_cast<int>(std::clamp(f, 0.0, static_cast<double>(grid.dims[k] - 1)));
  }
  const int max_ring = std::max({grid.dims[0], grid.dims[1], grid.dims[2]});
  found.clear();
  float inside = std::numeric_limits<float>::infinity();
  for (int R = 0; R <= max_ring; ++R) {
    std::array<int, 3> first, last;
    for (int k = 0; k < 3; ++k) {
      first[k] = std::max(0, origin[k] - R);
      last[k] = std::min(grid.dims[k] - 1, origin[k] + R);
    }
    for (int i = first[0]; i <= last[0]; ++i) {
      for (int j = first[1]; j <= last[1]; ++j) {
        for (int l = first[2]; l <= last[2]; ++l) {
          const int ring =
              std::max({std::abs(i - origin[0]), std::abs(j - origin[1]), std::abs(l - origin[2])});
          if (ring != R) continue;
          const int cell = (i * grid.dims[1] + j) * grid.dims[2] + l;
          for (int e = grid.start[cell]; e < grid.start[cell + 1]; ++e) {
            const int32_t p = grid.order[e];
            found.emplace_back(SquaredDistance(c, xyz + 3 * p), p);
          }
        }
      }
    }
    // The distance from the centre to the nearest face of the visited block with cells behind.
    double bound = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      if (first[k] > 0) {
        bound = std::min(bound, c[k] - (grid.lo[k] + static_cast<double>(first[k]) * grid.cell));
      }
      if (last[k] < grid.dims[k] - 1) {
        bound = std::min(bound, grid.lo[k] + static_cast<double>(last[k] + 1) * grid.cell - c[k]);
      }
    }
    if (static_cast<int>(found.size()) < K) continue;
    if (std::isinf(bound)) break;  // every cell visited
    bound -= 1e-3 * grid.cell;     // points rounded into a neighbouring cell
    if (bound <= 0) continue;
    // Done when K points lie strictly inside the bound: the K smallest pairs are among them.
    const float limit = static_cast<float>(bound * bound * (1 - 1e-5));
    int count = 0;
    for (const auto& [d2, p] : found) count += d2 < limit;
    if (count >= K) {
      inside = limit;
      break;
    }
  }
  // Only the points inside can be among the K smallest: select among those.
  const auto end = std::partition(found.begin(), found.end(),
                                  [inside](const auto& pair) { return pair.first < inside; });
  std::nth_element(found.begin(), found.begin() + (K - 1), end);
  for (int k = 0; k < K; ++k) out[k] = found[k].second;
}

}  // namespace

PointGrid BuildPointGrid(const float* xyz, int n, int cells_per_axis) {
  PointGrid grid;
  if (n <= 0) {
    grid.start = {0, 0};
    return grid;
  }
  std::array<float, 3> hi;
  for (int k = 0; k < 3; ++k) grid.lo[k] = hi[k] = xyz[k];
  for (int i = 1; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      grid.lo[k] = std::min(grid.lo[k], xyz[3 * i + k]);
      hi[k] = std::max(hi[k], xyz[3 * i + k]);
    }
  }
  const float longest = std::max({hi[0] - grid.lo[0], hi[1] - grid.lo[1], hi[2] - grid.lo[2]});
  grid.cell = std::max(longest / static_cast<float>(std::max(1, cells_per_axis)), 1e-6f);
  for (int k = 0; k < 3; ++k) {
    grid.dims[k] = static_cast<int>((hi[k] - grid.lo[k]) / grid.cell) + 1;
  }
  const int cells = grid.dims[0] * grid.dims[1] * grid.dims[2];
  std::vector<int32_t> cell_of(n);
  grid.start.assign(cells + 1, 0);
  for (int i = 0; i < n; ++i) {
    int index = 0;
    for (int k = 0; k < 3; ++k) {
      const double f = std::floor((static_cast<double>(xyz[3 * i + k]) - grid.lo[k]) / grid.cell);
      index = index * grid.dims[k] +
              static_cast<int>(std::clamp(f, 0.0, static_cast<double>(grid.dims[k] - 1)));
    }
    cell_of[i] = index;
    ++grid.start[index + 1];
  }
  for (int e = 0; e < cells; ++e) grid.start[e + 1] += grid.start[e];
  grid.order.resize(n);
  std::vector<int32_t> next(grid.start.begin(), grid.start.end() - 1);
  for (int i = 0; i < n; ++i) grid.order[next[cell_of[i]]++] = i;
  return grid;
}

void EvaluatorNeighbours(const EvaluatorWeights& w, const float* xyz, int n, const float* g,
                         int rows, int32_t* idx, const PointGrid* grid) {
  const int K = std::min(w.neighbours, n);
  if (K <= 0) return;
  std::vector<std::pair<float, int32_t>> scratch;
  scratch.reserve(std::max(K, 4 * K));
  for (int r = 0; r < rows; ++r) {
    const std::array<float, 3> c = CropCentre(w, g + static_cast<size_t>(r) * 7);
    int32_t* out = idx + static_cast<size_t>(r) * K;
    if (K == n) {  // every point
      std::iota(out, out + K, 0);
      continue;
    }
    const bool finite = std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]);
    if (grid && finite) {
      NearestByGrid(c, xyz, *grid, K, scratch, out);
    } else {
      NearestByScan(c, xyz, n, K, scratch, out);
    }
    std::sort(out, out + K);
  }
}

}  // namespace affordbench::engine::fused
