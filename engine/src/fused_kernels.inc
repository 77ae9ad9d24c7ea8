// The fused denoiser kernels (fused_denoiser.h), included once per instruction set by
// fused_kernels_generic.cpp and fused_kernels_avx2.cpp with FUSED_KERNEL_NAMESPACE defined.
// Activations are row-major [rows, width] Eigen matrices allocated once per chunk; every Linear is
// one matrix product on them. Rows of both guidance branches are stacked ([cond; null]) so a
// branch-dependent Linear is one product; parts that depend on g only (down path, the g columns
// of the influence nets, the skip columns of the decoder) are computed once for both branches.
#ifndef FUSED_KERNEL_NAMESPACE
#error "define FUSED_KERNEL_NAMESPACE before including fused_kernels.inc"
#endif
#define EIGEN_DONT_PARALLELIZE  // one chunk = one thread; parallelism is over chunks
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <unsupported/Eigen/SpecialFunctions>

#include "fused_denoiser.h"

namespace affordbench::engine::fused::FUSED_KERNEL_NAMESPACE {
namespace {

using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstMap = Eigen::Map<const Mat>;
using RowMap = Eigen::Map<const Eigen::Matrix<float, 1, Eigen::Dynamic>>;

ConstMap Weight(const Linear& l) { return ConstMap(l.w.data(), l.out, l.in); }

// y = x W^T (+ b).
template <typename X, typename Y>
void Apply(const Linear& l, const X& x, Y&& y) {
  y.noalias() = x * Weight(l).transpose();
  if (!l.b.empty()) y.rowwise() += RowMap(l.b.data(), l.out);
}

// Exact (erf) GELU, in place.
template <typename M>
void Gelu(M&& m) {
  auto a = m.array();
  a = 0.5f * a * (1.0f + (a * static_cast<float>(M_SQRT1_2)).erf());
}

struct Workspace {
  int rows, branches;
  Mat g, h1, d1, h2, d2, h3, d3, p, pre, mask, sig;
  std::array<Mat, 3> in, skip, h, x;
  Mat eps, x0, x0_prev;

  Workspace(const DenoiserWeights& w, int m, int b) : rows(m), branches(b) {
    g.resize(m, 7);
    h1.resize(m, w.down1[0].out);
    d1.resize(m, w.down2[0].out);
    h2.resize(m, w.down1[1].out);
    d2.resize(m, w.down2[1].out);
    h3.resize(m, w.down1[2].out);
    d3.resize(m, w.down2[2].out);
    p.resize(m, w.width());
    pre.resize(b * m, w.width());
    mask.resize(b * m, w.width());
    sig.resize(m, *std::max_element(w.d.begin(), w.d.end()));
    for (int k = 0; k < 3; ++k) {
      in[k].resize(b * m, w.d[k]);
      skip[k].resize(m, w.up_skip[k].out);
      h[k].resize(b * m, w.up_x[k].out);
      x[k].resize(b * m, w.up2[k].out);
    }
    eps.resize(m, 7);
    x0.resize(m, 7);
    x0_prev.resize(m, 7);
  }
};

// The network output of every branch for rows ws.g at step `step`: ws.x[2] [branches*rows, 7].
void Evaluate(const DenoiserWeights& w, const Conditioning& c, int step, Workspace& ws) {
  const int m = ws.rows, B = ws.branches, W = w.width();
  // Down path and the g-only parts, shared by both branches.
  Apply(w.down1[0], ws.g, ws.h1);
  Gelu(ws.h1);
  Apply(w.down2[0], ws.h1, ws.d1);
  Apply(w.down1[1], ws.d1, ws.h2);
  Gelu(ws.h2);
  Apply(w.down2[1], ws.h2, ws.d2);
  Apply(w.down1[2], ws.d2, ws.h3);
  Gelu(ws.h3);
  Apply(w.down2[2], ws.h3, ws.d3);
  Apply(w.influence_g, ws.g, ws.p);
  Apply(w.up_skip[0], ws.d2, ws.skip[0]);
  Apply(w.up_skip[1], ws.d1, ws.skip[1]);
  Apply(w.up_skip[2], ws.g, ws.skip[2]);

  // Influence nets of all six (k, cloud|text) and both branches: first Linear = g part + the
  // per-branch constant + the per-step time part; second Linears one product per net.
  const RowMap tau(c.influence_time.data() + static_cast<size_t>(step) * W, W);
  for (int b = 0; b < B; ++b) {
    const RowMap constant(c.influence_constant.data() + static_cast<size_t>(b) * W, W);
    ws.pre.middleRows(b * m, m) = ws.p.rowwise() + (constant + tau);
  }
  Gelu(ws.pre);
  for (int j = 0; j < 6; ++j) {
    const int o = w.offset(j), dk = w.d[j / 2];
    Apply(w.influence2[j], ws.pre.middleCols(o, dk), ws.mask.middleCols(o, dk));
  }

  // Decoder: in_k = x * u_k + time_k, u_k = t_k + sigmoid(m_c - m_t) (c_k - t_k).
  for (int k = 0; k < 3; ++k) {
    const int dk = w.d[k];
    const float* time = c.time[k].data() + static_cast<size_t>(step) * dk;
    for (int b = 0; b < B; ++b) {
      auto s = ws.sig.leftCols(dk);
      s = (ws.mask.block(b * m, w.offset(2 * k), m, dk) -
           ws.mask.block(b * m, w.offset(2 * k + 1), m, dk))
              .array()
              .logistic()
              .matrix();
      const float* ck = c.cloud[k].data() + static_cast<size_t>(b) * dk;
      const float* tk = c.text[k].data() + static_cast<size_t>(b) * dk;
      for (int r = 0; r < m; ++r) {
        const float* xr = k == 0 ? &ws.d3(r, 0) : &ws.x[k - 1](b * m + r, 0);
        const float* sr = &ws.sig(r, 0);
        float* out = &ws.in[k](b * m + r, 0);
        for (int i = 0; i < dk; ++i) {
          const float u = tk[i] + sr[i] * (ck[i] - tk[i]);
          out[i] = xr[i] * u + time[i];
        }
      }
    }
    ws.h[k].noalias() = ws.in[k] * Weight(w.up_x[k]).transpose();
    for (int b = 0; b < B; ++b) ws.h[k].middleRows(b * m, m) += ws.skip[k];
    Gelu(ws.h[k]);
    Apply(w.up2[k], ws.h[k], ws.x[k]);
  }
}

void GuidedEpsilon(const Conditioning& c, Workspace& ws) {
  const int m = ws.rows;
  if (ws.branches == 1) {
    ws.eps = ws.x[2];
  } else {
    ws.eps = (1.0f + c.guidance) * ws.x[2].topRows(m) - c.guidance * ws.x[2].bottomRows(m);
  }
}

}  // namespace

void SampleChunk(const DenoiserWeights& w, const Conditioning& c, const SolverSpec& s, float* g,
                 int rows) {
  if (rows <= 0) return;
  Workspace ws(w, rows, c.branches);
  Eigen::Map<Mat> out(g, rows, 7);
  ws.g = out;
  double h_prev = 0;
  for (int i = 0; i < c.steps; ++i) {
    Evaluate(w, c, i, ws);
    GuidedEpsilon(c, ws);
    const double ab = s.alpha_bar[i], ab_next = s.alpha_bar[i + 1];
    const double a_s = std::sqrt(ab), s_s = std::sqrt(1.0 - ab);
    // x0 prediction, clipped to the data's range.
    ws.x0 = (ws.g - static_cast<float>(s_s) * ws.eps) / static_cast<float>(a_s);
    const float cq = static_cast<float>(s.clip_quaternion);
    const float ct = static_cast<float>(s.clip_translation);
    ws.x0.leftCols(4) = ws.x0.leftCols(4).cwiseMax(-cq).cwiseMin(cq);
    ws.x0.rightCols(3) = ws.x0.rightCols(3).cwiseMax(-ct).cwiseMin(ct);
    const double a_t = std::sqrt(ab_next), s_t = std::sqrt(std::max(0.0, 1.0 - ab_next));
    if (s.solver == Solver::kDdim) {
      ws.eps = (ws.g - static_cast<float>(a_s) * ws.x0) / static_cast<float>(s_s);
      ws.g = static_cast<float>(a_t) * ws.x0 + static_cast<float>(s_t) * ws.eps;
    } else if (s_t <= 0.0) {  // to t = 0: the data prediction itself
      ws.g = ws.x0;
    } else {
      // DPM-Solver++ (2M), data prediction: x_t = (s_t/s_s) x_s + a_t (1 - e^-h) D, h the step
      // in lambda = log(a/s), D = x0 (first order) or its multistep extrapolation.
      const double h = std::log(a_t / s_t) - std::log(a_s / s_s);
      const bool first = i == 0 || (s.lower_order_final && i + 1 == c.steps);
      const double coef = -a_t * std::expm1(-h);
      if (first) {
        ws.g = static_cast<float>(s_t / s_s) * ws.g + static_cast<float>(coef) * ws.x0;
      } else {
        const double r = h_prev / h, k1 = 1.0 + 0.5 / r, k0 = -0.5 / r;
        ws.g = static_cast<float>(s_t / s_s) * ws.g +
               static_cast<float>(coef * k1) * ws.x0 + static_cast<float>(coef * k0) * ws.x0_prev;
      }
      h_prev = h;
    }
    std::swap(ws.x0, ws.x0_prev);
  }
  out = ws.g;
}

void EpsilonChunk(const DenoiserWeights& w, const Conditioning& c, int step, const float* g,
                  int rows, float* eps) {
  if (rows <= 0) return;
  Workspace ws(w, rows, c.branches);
  ws.g = Eigen::Map<const Mat>(g, rows, 7);
  Evaluate(w, c, step, ws);
  Eigen::Map<Mat>(eps, c.branches * rows, 7) = ws.x[2];
}

}  // namespace affordbench::engine::fused::FUSED_KERNEL_NAMESPACE
