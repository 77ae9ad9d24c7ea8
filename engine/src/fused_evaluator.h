// The fused grasp evaluator (torch-free): net::GraspEvaluatorImpl::forward in eval mode,
// evaluated with Eigen on buffers allocated once per chunk of candidates. Built by
// evaluator.cpp from a model's weights (BatchNorm folded into the Linears); the MLP kernels are
// compiled twice (generic SSE2 and AVX2+FMA, chosen at run time as the fused denoiser's), the
// neighbour search only once, without FMA, so that its squared distances round as torch's.
//
// The algebra: the point MLP's first Linear on cat(p_G, f) splits into W_p p_G + (W_f f + b),
// and W_f f + b is a property of the cloud point, computed once per cloud point (only for the
// points some candidate's crop uses); W_p p_G = (W_p R_OG^T)(p_O - p_OG) is a 3-column product
// per neighbour. The max over neighbours commutes with the last point layer's bias and ReLU, so
// those apply once per candidate. The head's first Linear on cat(x, text_proj(t)) splits into
// W_x x + (W_t text_proj(t) + b), the second term once per text.
//
// A candidate's result depends only on its own pose and the cloud: candidates never interact and
// chunks are fixed ranges of candidates, so scores do not depend on the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "fused_denoiser.h"  // fused::Linear

namespace affordbench::engine::fused {

inline constexpr int kEvaluatorChunk = 16;  // candidates per task

// The call-independent weights, BatchNorm (eval mode) folded into each Linear: W' = a W,
// b' = a (b - mean) + beta, a = gamma / sqrt(var + eps). ReLU follows every layer of both MLPs.
struct EvaluatorWeights {
  float crop_depth = 0;  // normalised units
  int neighbours = 0;
  Linear feature_proj;             // fp = F W^T + b: [Fd, point_feature_dim]
  Linear point_p;                  // the p_G columns of point layer 0 [C0, 3], no bias
  Linear point_f;                  // its feature columns [C0, Fd], with the folded bias
  std::vector<Linear> point_rest;  // point layers 1.. (folded)
  Linear text_proj;                // [Dt', Dt]
  Linear head_x;                   // the x columns of head layer 0 [H0, C], no bias
  Linear head_t;                   // its text columns [H0, Dt'], with the folded bias
  std::vector<Linear> head_rest;   // head layers 1.. (folded)
  Linear out;                      // [1, H]
  int point_width() const { return point_p.out; }
  int pooled_width() const { return point_rest.empty() ? point_p.out : point_rest.back().out; }
};

// A uniform grid over a cloud's points (a counting sort by cell), so that a crop's neighbour
// search visits the cells around its centre instead of every point.
struct PointGrid {
  std::array<float, 3> lo{};  // the cloud's lower corner
  float cell = 1;             // cell edge (normalised units)
  std::array<int, 3> dims{1, 1, 1};
  std::vector<int32_t> start;  // [cells + 1]: first entry of each cell in `order`
  std::vector<int32_t> order;  // [n]: point indices, by cell, ascending within a cell
};
// `cells_per_axis` along the cloud's longest side (the others proportionally, at least 1).
PointGrid BuildPointGrid(const float* xyz, int n, int cells_per_axis = 12);

// One cloud: normalised points and, for the points used by some crop, the per-point part of
// point layer 0 (W_f fp + b).
struct EvaluatorCloud {
  int n = 0;
  std::vector<float> xyz;  // [n, 3]
  PointGrid grid;          // of xyz
  std::vector<int> row;    // [n]: row of `a` for a used point, -1 otherwise
  std::vector<float> a;    // [used, C0]
};

// Neighbours of `rows` candidates g [rows, 7] (normalised, q x y z w, need not be unit):
// idx [rows, K], K = min(neighbours, n), the K points nearest to each crop centre
// p_OG + crop_depth * z_G, in ascending index order. Distances tie to the lower index (the
// max-pool makes the order within the set irrelevant; only the set at a tie on the K-th
// distance is a choice). Not dispatched: compiled without FMA (fused_evaluator.cpp).
// With a grid (of xyz), the cells are visited in rings around the centre's cell until the K-th
// distance is below the distance to every cell not visited: the same sets as without (tested).
void EvaluatorNeighbours(const EvaluatorWeights& w, const float* xyz, int n, const float* g,
                         int rows, int32_t* idx, const PointGrid* grid = nullptr);
// a [rows, C0] = W_f (F W_proj^T + b_proj) + b for feature rows F [rows, point_feature_dim].
void EvaluatorPointRows(const EvaluatorWeights& w, const float* features, int rows, float* a);
// logits [rows] of candidates g [rows, 7] with neighbours idx [rows, K] (EvaluatorNeighbours) and
// one text's head constant [H0] (W_t text_proj(t) + b). rows <= kEvaluatorChunk.
void EvaluatorLogits(const EvaluatorWeights& w, const EvaluatorCloud& cloud,
                     const float* head_constant, const float* g, const int32_t* idx, int rows,
                     float* logits);

namespace generic {
void EvaluatorPointRows(const EvaluatorWeights&, const float*, int, float*);
void EvaluatorLogits(const EvaluatorWeights&, const EvaluatorCloud&, const float*, const float*,
                     const int32_t*, int, float*);
}  // namespace generic
namespace avx2 {
void EvaluatorPointRows(const EvaluatorWeights&, const float*, int, float*);
void EvaluatorLogits(const EvaluatorWeights&, const EvaluatorCloud&, const float*, const float*,
                     const int32_t*, int, float*);
}  // namespace avx2

}  // namespace affordbench::engine::fused
