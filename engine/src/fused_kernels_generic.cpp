// The fused denoiser and evaluator kernels for any x86-64 (SSE2), and the run-time dispatch.
#define FUSED_KERNEL_NAMESPACE generic
#include <atomic>

#include "fused_evaluator_kernels.inc"
#include "fused_kernels.inc"

namespace affordbench::engine::fused {
namespace {
std::atomic<bool> force_generic{false};

bool HasAvx2Fma() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has && !force_generic.load(std::memory_order_relaxed);
#else
  return false;
#endif
}
}  // namespace

void ForceGenericKernels(bool force) { force_generic = force; }

const char* KernelName() { return HasAvx2Fma() ? "avx2" : "generic"; }

void SampleChunk(const DenoiserWeights& w, const Conditioning& c, const SolverSpec& s, float* g,
                 int rows) {
  if (HasAvx2Fma()) return avx2::SampleChunk(w, c, s, g, rows);
  generic::SampleChunk(w, c, s, g, rows);
}

void EpsilonChunk(const DenoiserWeights& w, const Conditioning& c, int step, const float* g,
                  int rows, float* eps) {
  if (HasAvx2Fma()) return avx2::EpsilonChunk(w, c, step, g, rows, eps);
  generic::EpsilonChunk(w, c, step, g, rows, eps);
}

void EvaluatorPointRows(const EvaluatorWeights& w, const float* features, int rows, float* a) {
  if (HasAvx2Fma()) return avx2::EvaluatorPointRows(w, features, rows, a);
  generic::EvaluatorPointRows(w, features, rows, a);
}

void EvaluatorLogits(const EvaluatorWeights& w, const EvaluatorCloud& cloud,
                     const float* head_constant, const float* g, const int32_t* idx, int rows,
                     float* logits) {
  if (HasAvx2Fma()) return avx2::EvaluatorLogits(w, cloud, head_constant, g, idx, rows, logits);
  generic::EvaluatorLogits(w, cloud, head_constant, g, idx, rows, logits);
}

}  // namespace affordbench::engine::fused
