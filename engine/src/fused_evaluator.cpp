// The fused evaluator's neighbour search (fused_evaluator.h). Compiled with the baseline flags
// only (no FMA contraction): the crop centre and the squared distances round exactly as the
// element-wise float operations of GraspEvaluatorImpl::forward, so the neighbour sets agree
// with torch's topk except where the K-th and (K+1)-th distances are within one rounding.
#include "fused_evaluator.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>

namespace affordbench::engine::fused {

void EvaluatorNeighbours(const EvaluatorWeights& w, const float* xyz, int n, const float* g,
                         int rows, int32_t* idx) {
  const int K = std::min(w.neighbours, n);
  if (K <= 0) return;
  std::vector<float> d2(n);
  std::vector<std::pair<float, int32_t>> heap;
  heap.reserve(K);
  for (int r = 0; r < rows; ++r) {
    const float* gr = g + static_cast<size_t>(r) * 7;
    float x = gr[0], y = gr[1], z = gr[2], qw = gr[3];
    const float qn = std::max(std::sqrt(x * x + y * y + z * z + qw * qw), 1e-12f);
    x = x / qn, y = y / qn, z = z / qn, qw = qw / qn;
    // centre = p_OG + crop_depth * (third column of R_OG).
    const float r02 = 2 * (x * z + y * qw), r12 = 2 * (y * z - x * qw),
                r22 = 1 - 2 * (x * x + y * y);
    const float c0 = gr[4] + w.crop_depth * r02, c1 = gr[5] + w.crop_depth * r12,
                c2 = gr[6] + w.crop_depth * r22;
    int32_t* out = idx + static_cast<size_t>(r) * K;
    if (K == n) {  // every point
      std::iota(out, out + K, 0);
      continue;
    }
    for (int i = 0; i < n; ++i) {
      const float dx = c0 - xyz[3 * i], dy = c1 - xyz[3 * i + 1], dz = c2 - xyz[3 * i + 2];
      d2[i] = dx * dx + dy * dy + dz * dz;
    }
    // The K smallest (d2, index) pairs: a max-heap of K, in index order, so that an equal
    // distance never displaces a lower index.
    heap.clear();
    for (int32_t i = 0; i < K; ++i) heap.emplace_back(d2[i], i);
    std::make_heap(heap.begin(), heap.end());
    for (int32_t i = K; i < n; ++i) {
      if (d2[i] < heap.front().first) {
        std::pop_heap(heap.begin(), heap.end());
        heap.back() = {d2[i], i};
        std::push_heap(heap.begin(), heap.end());
      }
    }
    for (int k = 0; k < K; ++k) out[k] = heap[k].second;
    std::sort(out, out + K);
  }
}

}  // namespace affordbench::engine::fused
