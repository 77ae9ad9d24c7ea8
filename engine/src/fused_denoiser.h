// The fused denoiser (torch-free): the U-Net of net::DenoiserImpl evaluated with Eigen matrix
// products on buffers allocated once per chunk of rows, and the deterministic samplers (DDIM,
// DPM-Solver++ 2M) that drive it. Built by fast_sampler.cpp from a model's weights; the kernels
// are compiled twice (generic SSE2 and AVX2+FMA) and chosen at run time.
//
// A chunk is a fixed number of rows (kChunkRows; the last one may be shorter) that goes through
// every sampling step on one thread: rows never interact, so the result of a row depends only on
// its chunk, never on the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace affordbench::engine::fused {

inline constexpr int kChunkRows = 64;

// y = x W^T + b; W [out, in] row-major (torch's layout), b [out] (empty: no bias).
struct Linear {
  int in = 0, out = 0;
  std::vector<float> w, b;
};

// The call-independent weights, regrouped for fused evaluation.
struct DenoiserWeights {
  std::array<int, 3> d{};              // context width of decoder stage k
  std::array<Linear, 3> down1, down2;  // down[k] = l2(gelu(l1(x)))
  Linear influence_g;                  // g columns of all six influence nets' first Linear,
                                       // rows c1 t1 c2 t2 c3 t3 (width W = 2(d0+d1+d2)), no bias
  std::array<Linear, 6> influence2;    // their second Linears (same order)
  std::array<Linear, 3> up_x, up_skip, up2;  // up[k].l1 split into the x columns (no bias) and
                                             // the skip columns (with l1's bias); up[k].l2
  int width() const { return 2 * (d[0] + d[1] + d[2]); }
  int offset(int net) const {  // first column of influence net 0..5 in the W-wide block
    int o = 0;
    for (int k = 0; k < net / 2; ++k) o += 2 * d[k];
    return o + (net % 2) * d[net / 2];
  }
};

// The per-call constants: context features of each branch (0 = conditional, 1 = null), the
// constant part of the influence nets' first Linear and the per-step time tables.
struct Conditioning {
  int branches = 1;
  float guidance = 0;                             // eps = (1+w) eps_cond - w eps_null
  std::array<std::vector<float>, 3> cloud, text;  // [branches][d_k]
  std::vector<float> influence_constant;          // [branches][W]: ctx W_ctx^T + b1
  int steps = 0;
  std::array<std::vector<float>, 3> time;  // [steps][d_k]: TimeNet_k(t_i / T)
  std::vector<float> influence_time;       // [steps][W]: time_k W_tau^T
};

enum class Solver { kDdim, kDpmSolver2M };

struct SolverSpec {
  Solver solver = Solver::kDpmSolver2M;
  // alpha_bar at each evaluated step (size steps) and at the end point (size steps + 1; 1.0 =
  // t = 0, the data itself).
  std::vector<double> alpha_bar;
  bool lower_order_final = true;  // DPM-Solver++: first order on the last step
  double clip_quaternion = 1.0, clip_translation = 6.0;  // x0 clipping (engine/README.md 9)
};

// Runs every step on rows g [rows, 7] (in: initial noise; out: samples), rows <= kChunkRows.
void SampleChunk(const DenoiserWeights& w, const Conditioning& c, const SolverSpec& s, float* g,
                 int rows);
// The raw network output of every branch at step `step`: eps [branches][rows][7] (for tests).
void EpsilonChunk(const DenoiserWeights& w, const Conditioning& c, int step, const float* g,
                  int rows, float* eps);

// The kernels, one set per instruction set (fused_kernels_*.cpp).
namespace generic {
void SampleChunk(const DenoiserWeights&, const Conditioning&, const SolverSpec&, float*, int);
void EpsilonChunk(const DenoiserWeights&, const Conditioning&, int, const float*, int, float*);
}  // namespace generic
namespace avx2 {
void SampleChunk(const DenoiserWeights&, const Conditioning&, const SolverSpec&, float*, int);
void EpsilonChunk(const DenoiserWeights&, const Conditioning&, int, const float*, int, float*);
}  // namespace avx2
// "avx2" (AVX2 + FMA) or "generic": what SampleChunk dispatches to on this CPU.
const char* KernelName();
// Tests and benchmarks: run the generic kernels even where AVX2 + FMA exist (process-wide).
void ForceGenericKernels(bool force);

}  // namespace affordbench::engine::fused
