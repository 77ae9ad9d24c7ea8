// The fused evaluator's MLP kernels (fused_evaluator.h), included once per instruction set by
// fused_kernels_generic.cpp and fused_kernels_avx2.cpp after fused_kernels.inc, with
// FUSED_KERNEL_NAMESPACE defined. Activations are row-major Eigen matrices in per-thread buffers
// that are reused from call to call (no fresh allocation, so no page faults, per chunk).
#ifndef FUSED_KERNEL_NAMESPACE
#error "define FUSED_KERNEL_NAMESPACE before including fused_evaluator_kernels.inc"
#endif
#define EIGEN_DONT_PARALLELIZE
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "fused_evaluator.h"

namespace affordbench::engine::fused::FUSED_KERNEL_NAMESPACE {
namespace evaluator_kernels {

using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstMap = Eigen::Map<const Mat>;
using RowMap = Eigen::Map<const Eigen::Matrix<float, 1, Eigen::Dynamic>>;

inline ConstMap Weight(const Linear& l) { return ConstMap(l.w.data(), l.out, l.in); }

// y = x W^T (+ b).
template <typename X, typename Y>
void Apply(const Linear& l, const X& x, Y&& y, bool bias = true) {
  y.noalias() = x * Weight(l).transpose();
  if (bias && !l.b.empty()) y.rowwise() += RowMap(l.b.data(), l.out);
}

template <typename M>
void Relu(M&& m) {
  m = m.cwiseMax(0.0f);
}

struct Buffers {
  Mat h[2], pooled, head[2], rows, fp;
};

// Per thread, reused: the sizes repeat from call to call.
Buffers& ThreadBuffers() {
  thread_local Buffers buffers;
  return buffers;
}

}  // namespace evaluator_kernels

void EvaluatorPointRows(const EvaluatorWeights& w, const float* features, int rows, float* a) {
  using namespace evaluator_kernels;
  if (rows <= 0) return;
  Buffers& b = ThreadBuffers();
  const ConstMap F(features, rows, w.feature_proj.in);
  b.fp.resize(rows, w.feature_proj.out);
  Apply(w.feature_proj, F, b.fp);
  Eigen::Map<Mat> out(a, rows, w.point_f.out);
  Apply(w.point_f, b.fp, out);
}

void EvaluatorLogits(const EvaluatorWeights& w, const EvaluatorCloud& cloud,
                     const float* head_constant, const float* g, const int32_t* idx, int rows,
                     float* logits) {
  using namespace evaluator_kernels;
  if (rows <= 0) return;
  const int K = std::min(w.neighbours, cloud.n), C0 = w.point_width();
  Buffers& b = ThreadBuffers();
  Mat& h0 = b.h[0];
  h0.resize(static_cast<Eigen::Index>(rows) * K, C0);
  const ConstMap Wp = Weight(w.point_p);  // [C0, 3]
  for (int r = 0; r < rows; ++r) {
    const float* gr = g + static_cast<size_t>(r) * 7;
    float x = gr[0], y = gr[1], z = gr[2], qw = gr[3];
    const float qn = std::max(std::sqrt(x * x + y * y + z * z + qw * qw), 1e-12f);
    x /= qn, y /= qn, z /= qn, qw /= qn;
    Eigen::Matrix3f R;  // R_OG, as QuaternionToRotation
    R << 1 - 2 * (y * y + z * z), 2 * (x * y - z * qw), 2 * (x * z + y * qw),  //
        2 * (x * y + z * qw), 1 - 2 * (x * x + z * z), 2 * (y * z - x * qw),   //
        2 * (x * z - y * qw), 2 * (y * z + x * qw), 1 - 2 * (x * x + y * y);
    // W_p p_G = W_p R_OG^T (p_O - p_OG): M = W_p R_OG^T [C0, 3].
    const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> M = Wp * R.transpose();
    const Eigen::Vector3f p_OG(gr[4], gr[5], gr[6]);
    const int32_t* ir = idx + static_cast<size_t>(r) * K;
    for (int k = 0; k < K; ++k) {
      const int32_t i = ir[k];
      const Eigen::Vector3f v = Eigen::Map<const Eigen::Vector3f>(&cloud.xyz[3 * i]) - p_OG;
      h0.row(static_cast<Eigen::Index>(r) * K + k) =
          RowMap(&cloud.a[static_cast<size_t>(cloud.row[i]) * C0], C0) + (M * v).transpose();
    }
  }
  // Point layers; the last one's bias and ReLU after the max over each candidate's neighbours.
  const int layers = 1 + static_cast<int>(w.point_rest.size());
  int cur = 0;
  if (layers > 1) Relu(b.h[0]);
  for (int l = 1; l < layers; ++l) {
    const Linear& lin = w.point_rest[l - 1];
    b.h[1 - cur].resize(b.h[cur].rows(), lin.out);
    Apply(lin, b.h[cur], b.h[1 - cur], /*bias=*/l + 1 < layers);
    cur = 1 - cur;
    if (l + 1 < layers) Relu(b.h[cur]);
  }
  const Mat& h = b.h[cur];
  const int C = static_cast<int>(h.cols());
  b.pooled.resize(rows, C);
  for (int r = 0; r < rows; ++r) {
    b.pooled.row(r) = h.middleRows(static_cast<Eigen::Index>(r) * K, K).colwise().maxCoeff();
  }
  if (layers > 1 && !w.point_rest.back().b.empty()) {
    b.pooled.rowwise() += RowMap(w.point_rest.back().b.data(), C);
  }
  Relu(b.pooled);
  // Head: layer 0 = W_x x + the text's constant; then the rest, ReLU after each; then out.
  b.head[0].resize(rows, w.head_x.out);
  Apply(w.head_x, b.pooled, b.head[0], /*bias=*/false);
  b.head[0].rowwise() += RowMap(head_constant, w.head_x.out);
  Relu(b.head[0]);
  int hc = 0;
  for (const Linear& lin : w.head_rest) {
    b.head[1 - hc].resize(rows, lin.out);
    Apply(lin, b.head[hc], b.head[1 - hc]);
    hc = 1 - hc;
    Relu(b.head[hc]);
  }
  Eigen::Map<Eigen::VectorXf> out(logits, rows);
  out.noalias() = b.head[hc] * RowMap(w.out.w.data(), w.out.in).transpose();
  out.array() += w.out.b.empty() ? 0.0f : w.out.b[0];
}

}  // namespace affordbench::engine::fused::FUSED_KERNEL_NAMESPACE
