// The evaluator selection's fused scoring (evaluator.cpp, fused_evaluator.h): included by the
// engine's torch translation units that select with the evaluator, and by tests/engine.
#pragma once

#include <vector>

#include "fused_evaluator.h"
#include "network.h"

namespace affordbench::engine {

// The fused evaluator of one Detect call: the weights regrouped (BatchNorm folded), the cloud and
// its point features; immutable once built except for the per-point rows of the first layer,
// filled on first use. Needs the evaluator in eval mode (Usable()).
class FusedEvaluator {
 public:
  // xyz [1,N,3] normalised cloud, point_features F [1,N,point_feature_dim].
  FusedEvaluator(ModelImpl& model, const torch::Tensor& xyz, const torch::Tensor& point_features);
  // False if the evaluator is in training mode (BatchNorm on batch statistics): use the module.
  static bool Usable(const ModelImpl& model);
  // P(success) [M_j] of normalised poses g[j] [M_j,7] for text j (texts [m,Dt]). The chunks of
  // candidates run on `torch::get_num_threads()` threads; results do not depend on that number.
  std::vector<std::vector<float>> Scores(const torch::Tensor& texts,
                                         const std::vector<torch::Tensor>& g);
  // The neighbour indices [M,K] of each pose's crop (ascending), for tests.
  std::vector<int32_t> Neighbours(const torch::Tensor& g) const;
  const fused::EvaluatorWeights& weights() const { return w_; }

 private:
  void EnsureRows(const std::vector<int32_t>& idx);
  fused::EvaluatorWeights w_;
  fused::EvaluatorCloud cloud_;
  torch::Tensor features_;  // [N, point_feature_dim], contiguous
};

// Detect's evaluator selection for all texts at once (texts [m,Dt], candidates g[j] [M_j,7]):
// SelectWithEvaluator's result per text, scored by the fused evaluator (the module for the
// refinement's gradients; refined poses rescored fused). Falls back to SelectWithEvaluator when
// the evaluator is in training mode.
std::vector<SelectedPoses> SelectWithEvaluatorFused(ModelImpl& model, const torch::Tensor& xyz,
                                                    const torch::Tensor& point_features,
                                                    const torch::Tensor& texts,
                                                    const std::vector<torch::Tensor>& g,
                                                    const Eigen::Vector3d& centroid,
                                                    const std::vector<Eigen::Vector3f>& points_O,
                                                    int n, const DetectOptions& options);

}  // namespace affordbench::engine
