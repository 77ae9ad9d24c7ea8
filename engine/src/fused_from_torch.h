// Torch tensors to the fused kernels' plain buffers (fused_denoiser.h's Linear), shared by the
// fused denoiser's and the fused evaluator's weight regrouping.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "fused_denoiser.h"

namespace affordbench::engine {

// The tensor's values as floats, row-major.
inline std::vector<float> Floats(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

// A Linear from torch's weight [out, in] and bias [out] (undefined: no bias).
inline fused::Linear FromTorch(const torch::Tensor& w, const torch::Tensor& b) {
  fused::Linear l;
  l.out = static_cast<int>(w.size(0));
  l.in = static_cast<int>(w.size(1));
  l.w = Floats(w);
  if (b.defined()) l.b = Floats(b);
  return l;
}

}  // namespace affordbench::engine
