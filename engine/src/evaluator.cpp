// The grasp evaluator (engine.h, EvaluatorConfig), the cloud-collision filter and the evaluator
// selection of Model::Detect (engine/README.md, "Grasp evaluator").
#include "evaluator.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <new>
#include <numeric>
#include <thread>

#include "fused_from_torch.h"
#include "fused_threads.h"

namespace affordbench::engine {
namespace net {

torch::Tensor QuaternionToRotation(const torch::Tensor& q_in) {
  const torch::Tensor q = q_in / q_in.norm(2, -1, true).clamp_min(1e-12);
  const torch::Tensor x = q.select(-1, 0), y = q.select(-1, 1), z = q.select(-1, 2),
                      w = q.select(-1, 3);
  const torch::Tensor R =
      torch::stack({1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                    2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                    2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)},
                   -1);
  std::vector<int64_t> shape = q.sizes().vec();
  shape.back() = 3;
  shape.push_back(3);
  return R.view(shape);
}

GraspEvaluatorImpl::GraspEvaluatorImpl(const ModelConfig& c) {
  const EvaluatorConfig& e = c.evaluator;
  crop_depth = e.crop_depth_m / c.length_scale;
  neighbours = e.neighbours;
  feature_proj =
      register_module("feature_proj", torch::nn::Linear(c.point_feature_dim, e.feature_dim));
  text_proj = register_module("text_proj", torch::nn::Linear(c.text_dim, e.text_dim));
  point_mlp = register_module("point_mlp", SharedMlp(3 + e.feature_dim, e.point_mlp, false));
  head_mlp =
      register_module("head_mlp", SharedMlp(e.point_mlp.back() + e.text_dim, e.head_mlp, false));
  out = register_module("out", torch::nn::Linear(e.head_mlp.back(), 1));
}

torch::Tensor GraspEvaluatorImpl::ProjectFeatures(const torch::Tensor& point_features) {
  return feature_proj->forward(point_features);
}

torch::Tensor GraspEvaluatorImpl::forward(const torch::Tensor& xyz, const torch::Tensor& fp,
                                          const torch::Tensor& g, const torch::Tensor& text) {
  const int64_t B = g.size(0), R = g.size(1), N = xyz.size(1);
  const torch::Tensor R_OG = QuaternionToRotation(g.slice(-1, 0, 4));  // [B,R,3,3]
  const torch::Tensor p_OG = g.slice(-1, 4, 7);                        // [B,R,3]
  const int64_t K = std::min<int64_t>(neighbours, N);
  torch::Tensor idx;
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor centre = p_OG + crop_depth * R_OG.select(-1, 2);               // [B,R,3]
    const torch::Tensor d2 = (centre.unsqueeze(2) - xyz.unsqueeze(1)).pow(2).sum(-1);  // [B,R,N]
    idx = std::get<1>(d2.topk(K, -1, /*largest=*/false, /*sorted=*/true));             // [B,R,K]
  }
  const torch::Tensor p = GatherPoints(xyz, idx);  // [B,R,K,3]
  const torch::Tensor f = GatherPoints(fp, idx);   // [B,R,K,Fd]
  // p_G = R_OG^T (p_O - p_OG), as rows: (p_O - p_OG)^T R_OG.
  const torch::Tensor p_G = torch::matmul(p - p_OG.unsqueeze(2), R_OG);
  torch::Tensor x = point_mlp->forward(torch::cat({p_G, f}, -1));  // [B,R,K,C]
  x = std::get<0>(x.max(2));                                       // [B,R,C]
  const torch::Tensor h = head_mlp->forward(torch::cat({x, text_proj->forward(text)}, -1));
  return out->forward(h).view({B, R});
}

}  // namespace net

std::vector<uint8_t> GripperCloudCollisions(const std::vector<Eigen::Vector3f>& points_O,
                                            const std::vector<Pose7>& X_OG,
                                            const std::vector<GripperBoxG>& boxes,
                                            double margin_m) {
  std::vector<uint8_t> collides(X_OG.size(), 0);
  if (boxes.empty() || points_O.empty()) return collides;
  // Per box: p_B = R_BG (p_G - p_GB), inside iff |p_B| <= half extents (+ margin). A first test
  // against the boxes' common bounding box in G skips most points; only the points in the grid
  // cells that a box's bounding box in O overlaps are tested at all.
  struct Box {
    Eigen::Matrix3f R_BG;
    Eigen::Vector3f p_GB, half;
  };
  std::vector<Box> local;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
  for (const GripperBoxG& b : boxes) {
    Box box;
    box.R_BG = b.X_GB.linear().transpose().cast<float>();
    box.p_GB = b.X_GB.translation().cast<float>();
    box.half = (0.5 * b.size_m + Eigen::Vector3d::Constant(margin_m)).cast<float>();
    const Eigen::Vector3f extent = box.R_BG.transpose().cwiseAbs() * box.half;
    lo = lo.cwiseMin(box.p_GB - extent);
    hi = hi.cwiseMax(box.p_GB + extent);
    local.push_back(box);
  }
  // A uniform grid over the cloud (counting sort; up to 16 cells per axis).
  const int n = static_cast<int>(points_O.size());
  Eigen::Vector3f c_lo = points_O[0], c_hi = points_O[0];
  for (const Eigen::Vector3f& p : points_O) {
    c_lo = c_lo.cwiseMin(p);
    c_hi = c_hi.cwiseMax(p);
  }
  const double cell = std::max(1e-6, static_cast<double>((c_hi - c_lo).maxCoeff()) / 16.0);
  std::array<int, 3> dims;
  for (int k = 0; k < 3; ++k) dims[k] = static_cast<int>((c_hi[k] - c_lo[k]) / cell) + 1;
  auto cell_of = [&](int k, double v) {
    return std::clamp(static_cast<int>(std::floor((v - c_lo[k]) / cell)), 0, dims[k] - 1);
  };
  std::vector<int> start(static_cast<size_t>(dims[0]) * dims[1] * dims[2] + 1, 0), order(n);
  std::vector<int> cell_index(n);
  for (int i = 0; i < n; ++i) {
    cell_index[i] =
        (cell_of(0, points_O[i].x()) * dims[1] + cell_of(1, points_O[i].y())) * dims[2] +
        cell_of(2, points_O[i].z());
    ++start[cell_index[i] + 1];
  }
  for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < n; ++i) order[fill[cell_index[i]]++] = i;
  }
  for (size_t c = 0; c < X_OG.size(); ++c) {
    const Pose7& g = X_OG[c];
    const Eigen::Quaternionf q(static_cast<float>(g[3]), static_cast<float>(g[0]),
                               static_cast<float>(g[1]), static_cast<float>(g[2]));
    const Eigen::Matrix3f R_GO = q.normalized().toRotationMatrix().transpose();
    const Eigen::Vector3f p_OG(static_cast<float>(g[4]), static_cast<float>(g[5]),
                               static_cast<float>(g[6]));
    const Eigen::Matrix3d R_OG = R_GO.transpose().cast<double>();
    auto inside = [&](int i) {
      const Eigen::Vector3f p = R_GO * (points_O[i] - p_OG);
      if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) return false;
      for (const Box& box : local) {
        const Eigen::Vector3f p_B = box.R_BG * (p - box.p_GB);
        if ((p_B.cwiseAbs().array() <= box.half.array()).all()) return true;
      }
      return false;
    };
    for (const Box& box : local) {
      // The box's bounding box in O, grown by 0.1 mm against rounding.
      const Eigen::Vector3d centre = R_OG * box.p_GB.cast<double>() + p_OG.cast<double>();
      const Eigen::Vector3d extent =
          (R_OG * box.R_BG.transpose().cast<double>()).cwiseAbs() * box.half.cast<double>() +
          Eigen::Vector3d::Constant(1e-4);
      std::array<int, 3> a, b;
      bool empty = false;
      for (int k = 0; k < 3; ++k) {
        if (centre[k] + extent[k] < c_lo[k] || centre[k] - extent[k] > c_hi[k]) empty = true;
        a[k] = cell_of(k, centre[k] - extent[k]);
        b[k] = cell_of(k, centre[k] + extent[k]);
      }
      if (empty) continue;
      for (int x = a[0]; x <= b[0] && !collides[c]; ++x) {
        for (int y = a[1]; y <= b[1] && !collides[c]; ++y) {
          const int row = (x * dims[1] + y) * dims[2];
          for (int j = start[row + a[2]]; j < start[row + b[2] + 1]; ++j) {
            if (inside(order[j])) {
              collides[c] = 1;
              break;
            }
          }
        }
      }
      if (collides[c]) break;
    }
  }
  return collides;
}

namespace {

// Scores [M] in [0, 1] of normalised poses g [M,7] for one text.
torch::Tensor Scores(ModelImpl& model, const torch::Tensor& xyz, const torch::Tensor& fp,
                     const torch::Tensor& text, const torch::Tensor& g) {
  const int64_t M = g.size(0);
  return torch::sigmoid(model.network->evaluator->forward(xyz, fp, g.unsqueeze(0),
                                                          text.view({1, 1, -1}).expand({1, M, -1})))
      .view({M});
}

// A few steps of normalised gradient ascent on the evaluator's logit (6-DOF GraspNet's
// refinement): translation 2 mm and quaternion 0.02 per step, along the gradient's direction.
torch::Tensor Refine(ModelImpl& model, const torch::Tensor& xyz, const torch::Tensor& fp,
                     const torch::Tensor& text, torch::Tensor g, int steps) {
  torch::AutoGradMode enable(true);
  const double t_step = 0.002 / model.config.length_scale, q_step = 0.02;
  for (int s = 0; s < steps; ++s) {
    torch::Tensor x = g.detach().clone().set_requires_grad(true);
    const int64_t M = x.size(0);
    const torch::Tensor logit = model.network->evaluator->forward(
        xyz, fp, x.unsqueeze(0), text.view({1, 1, -1}).expand({1, M, -1}));
    logit.sum().backward();
    torch::NoGradGuard no_grad;
    const torch::Tensor grad = x.grad();
    const torch::Tensor gq = grad.slice(1, 0, 4), gt = grad.slice(1, 4, 7);
    torch::Tensor next = x.detach().clone();
    next.slice(1, 0, 4).add_(q_step * gq / gq.norm(2, 1, true).clamp_min(1e-12));
    next.slice(1, 4, 7).add_(t_step * gt / gt.norm(2, 1, true).clamp_min(1e-12));
    next.slice(1, 0, 4).div_(next.slice(1, 0, 4).norm(2, 1, true).clamp_min(1e-12));
    g = next;
  }
  return g.detach();
}

}  // namespace

// --- the fused evaluator -----------------------------------------------------------------

namespace {

// Linear then eval-mode BatchNorm as one Linear: W' = a W, b' = a (b - mean) + beta.
std::pair<torch::Tensor, torch::Tensor> Folded(const torch::nn::Linear& linear,
                                               const torch::nn::BatchNorm1d& norm) {
  const torch::Tensor a = norm->weight / torch::sqrt(norm->running_var + norm->options.eps());
  return {linear->weight * a.unsqueeze(1), (linear->bias - norm->running_mean) * a + norm->bias};
}

fused::EvaluatorWeights ExtractWeights(net::GraspEvaluatorImpl& e) {
  fused::EvaluatorWeights w;
  w.crop_depth = static_cast<float>(e.crop_depth);
  w.neighbours = e.neighbours;
  w.feature_proj = FromTorch(e.feature_proj->weight, e.feature_proj->bias);
  w.text_proj = FromTorch(e.text_proj->weight, e.text_proj->bias);
  const net::SharedMlpImpl& pm = *e.point_mlp;
  const net::SharedMlpImpl& hm = *e.head_mlp;
  // ReLU after every layer of both MLPs (built with last_relu = true).
  if (!pm.last_relu || !hm.last_relu) throw std::logic_error("evaluator MLPs end without ReLU");
  {
    const auto [W, b] = Folded(pm.linear[0], pm.norm[0]);  // [C0, 3 + Fd]
    w.point_p = FromTorch(W.slice(1, 0, 3), torch::Tensor());
    w.point_f = FromTorch(W.slice(1, 3, W.size(1)), b);
  }
  for (size_t i = 1; i < pm.linear.size(); ++i) {
    const auto [W, b] = Folded(pm.linear[i], pm.norm[i]);
    w.point_rest.push_back(FromTorch(W, b));
  }
  {
    const auto [W, b] = Folded(hm.linear[0], hm.norm[0]);  // [H0, C + Dt']
    const int64_t C = w.pooled_width();
    w.head_x = FromTorch(W.slice(1, 0, C), torch::Tensor());
    w.head_t = FromTorch(W.slice(1, C, W.size(1)), b);
  }
  for (size_t i = 1; i < hm.linear.size(); ++i) {
    const auto [W, b] = Folded(hm.linear[i], hm.norm[i]);
    w.head_rest.push_back(FromTorch(W, b));
  }
  w.out = FromTorch(e.out->weight, e.out->bias);
  return w;
}

// Candidates of one text per neighbour task.
constexpr int64_t kNeighbourChunk = 64;
// Feature rows per EvaluatorPointRows task.
constexpr int64_t kPointRowChunk = 256;

}  // namespace

FusedEvaluator::FusedEvaluator(ModelImpl& model, const torch::Tensor& xyz,
                               const torch::Tensor& point_features) {
  torch::NoGradGuard no_grad;
  w_ = ExtractWeights(*model.network->evaluator);
  const torch::Tensor x = xyz.reshape({-1, 3}).to(torch::kFloat).contiguous();
  cloud_.n = static_cast<int>(x.size(0));
  cloud_.xyz.assign(x.data_ptr<float>(), x.data_ptr<float>() + x.numel());
  cloud_.grid = fused::BuildPointGrid(cloud_.xyz.data(), cloud_.n);
  cloud_.row.assign(cloud_.n, -1);
  features_ = point_features.reshape({cloud_.n, -1}).to(torch::kFloat).contiguous();
}

bool FusedEvaluator::Usable(const ModelImpl& model) {
  return model.network->evaluator && !model.network->evaluator->is_training();
}

std::vector<int32_t> FusedEvaluator::Neighbours(const torch::Tensor& g_in) const {
  const torch::Tensor g = g_in.reshape({-1, 7}).to(torch::kFloat).contiguous();
  const int64_t M = g.size(0), K = std::min(w_.neighbours, cloud_.n);
  std::vector<int32_t> idx(M * K);
  fused::EvaluatorNeighbours(w_, cloud_.xyz.data(), cloud_.n, g.data_ptr<float>(),
                             static_cast<int>(M), idx.data(), &cloud_.grid);
  return idx;
}

// The first layer's per-point rows of every point in idx not computed yet, appended to cloud_.a
// in ascending point order.
void FusedEvaluator::EnsureRows(const std::vector<int32_t>& idx) {
  std::vector<uint8_t> wanted(cloud_.n, 0);
  for (int32_t i : idx) wanted[i] = cloud_.row[i] < 0;
  std::vector<int32_t> fresh;
  for (int32_t i = 0; i < cloud_.n; ++i) {
    if (wanted[i]) fresh.push_back(i);
  }
  if (fresh.empty()) return;
  const int64_t P = features_.size(1), C0 = w_.point_width();
  const int64_t first = static_cast<int64_t>(cloud_.a.size()) / C0;
  std::vector<float> rows(fresh.size() * P);
  const float* F = features_.data_ptr<float>();
  for (size_t r = 0; r < fresh.size(); ++r) {
    std::copy(F + fresh[r] * P, F + (fresh[r] + 1) * P, rows.begin() + r * P);
    cloud_.row[fresh[r]] = static_cast<int>(first + r);
  }
  cloud_.a.resize((first + fresh.size()) * C0);
  const int64_t count = static_cast<int64_t>(fresh.size());
  const int64_t tasks = (count + kPointRowChunk - 1) / kPointRowChunk;
  ParallelTasks(tasks, [&](int64_t t) {
    const int64_t begin = t * kPointRowChunk, end = std::min(count, begin + kPointRowChunk);
    fused::EvaluatorPointRows(w_, rows.data() + begin * P, static_cast<int>(end - begin),
                              cloud_.a.data() + (first + begin) * C0);
  });
}

std::vector<std::vector<float>> FusedEvaluator::Scores(const torch::Tensor& texts,
                                                       const std::vector<torch::Tensor>& g_in) {
  torch::NoGradGuard no_grad;
  const int64_t m = static_cast<int64_t>(g_in.size());
  const int64_t K = std::min(w_.neighbours, cloud_.n);
  std::vector<torch::Tensor> g(m);
  std::vector<int64_t> offset(m + 1, 0);  // first candidate of text j
  for (int64_t j = 0; j < m; ++j) {
    g[j] = g_in[j].defined() ? g_in[j].reshape({-1, 7}).to(torch::kFloat).contiguous()
                             : torch::empty({0, 7});
    offset[j + 1] = offset[j] + g[j].size(0);
  }
  // Neighbours of every candidate (text-independent), then the point rows they need.
  std::vector<int32_t> idx(offset[m] * K);
  std::vector<std::pair<int64_t, int64_t>> chunks;  // (text, first candidate)
  for (int64_t j = 0; j < m; ++j) {
    for (int64_t first = 0; first < g[j].size(0); first += kNeighbourChunk) {
      chunks.emplace_back(j, first);
    }
  }
  ParallelTasks(static_cast<int64_t>(chunks.size()), [&](int64_t t) {
    const auto [j, first] = chunks[t];
    const int rows = static_cast<int>(std::min(kNeighbourChunk, g[j].size(0) - first));
    fused::EvaluatorNeighbours(w_, cloud_.xyz.data(), cloud_.n, g[j].data_ptr<float>() + first * 7,
                               rows, idx.data() + (offset[j] + first) * K, &cloud_.grid);
  });
  EnsureRows(idx);
  // Per text: the head's constant W_t text_proj(t) + b.
  std::vector<std::vector<float>> constant(m);
  const torch::Tensor t_all = texts.reshape({m, -1}).to(torch::kFloat).contiguous();
  for (int64_t j = 0; j < m; ++j) {
    const float* t = t_all.data_ptr<float>() + j * t_all.size(1);
    const fused::Linear& tp = w_.text_proj;
    std::vector<float> projected(tp.out);
    for (int o = 0; o < tp.out; ++o) {
      float s = 0;
      for (int i = 0; i < tp.in; ++i) s += tp.w[static_cast<size_t>(o) * tp.in + i] * t[i];
      projected[o] = s + tp.b[o];
    }
    const fused::Linear& ht = w_.head_t;
    constant[j].resize(ht.out);
    for (int o = 0; o < ht.out; ++o) {
      float s = 0;
      for (int i = 0; i < ht.in; ++i) s += ht.w[static_cast<size_t>(o) * ht.in + i] * projected[i];
      constant[j][o] = s + ht.b[o];
    }
  }
  // Logits per chunk of kEvaluatorChunk candidates, then the sigmoid.
  std::vector<std::vector<float>> out(m);
  chunks.clear();
  for (int64_t j = 0; j < m; ++j) {
    out[j].resize(g[j].size(0));
    for (int64_t first = 0; first < g[j].size(0); first += fused::kEvaluatorChunk) {
      chunks.emplace_back(j, first);
    }
  }
  ParallelTasks(static_cast<int64_t>(chunks.size()), [&](int64_t t) {
    const auto [j, first] = chunks[t];
    const int rows =
        static_cast<int>(std::min<int64_t>(fused::kEvaluatorChunk, g[j].size(0) - first));
    fused::EvaluatorLogits(w_, cloud_, constant[j].data(), g[j].data_ptr<float>() + first * 7,
                           idx.data() + (offset[j] + first) * K, rows, out[j].data() + first);
    for (int r = 0; r < rows; ++r) {
      float& s = out[j][first + r];
      s = 1.0f / (1.0f + std::exp(-s));
    }
  });
  return out;
}

namespace {

// The candidates of one text as scored: unit quaternions (the poses returned are the ones scored
// and collision-checked), denormalised, filtered, renormalised.
struct Candidates {
  torch::Tensor g;  // [M,7] normalised
  std::vector<Pose7> poses;
  std::vector<uint8_t> collides;
};

Candidates Prepare(const ModelImpl& model, const torch::Tensor& g_in,
                   const Eigen::Vector3d& centroid, const std::vector<Eigen::Vector3f>& points_O,
                   const DetectOptions& options) {
  Candidates c;
  torch::Tensor g = g_in.clone();
  g.slice(1, 0, 4).div_(g.slice(1, 0, 4).norm(2, 1, true).clamp_min(1e-12));
  const double scale = model.config.length_scale;
  c.poses = DenormalisePoses(g, centroid, scale);
  c.collides = GripperCloudCollisions(points_O, c.poses, options.gripper_boxes_G,
                                      options.collision_margin_m);
  c.g = NormalisePoses(c.poses, centroid, scale);
  return c;
}

// The best n of scored candidates (collision-free first, then by score; the draw index breaks
// ties), then the optional refinement: refine(best [n,7]) -> refined [n,7] and rescore(poses
// [n,7] normalised) -> scores.
template <typename RefineFn, typename ScoreFn>
SelectedPoses Finish(const ModelImpl& model, const Candidates& c, const std::vector<float>& score,
                     const Eigen::Vector3d& centroid, const std::vector<Eigen::Vector3f>& points_O,
                     int n, const DetectOptions& options, RefineFn&& refine, ScoreFn&& rescore) {
  SelectedPoses out;
  const int64_t M = c.g.size(0);
  for (uint8_t f : c.collides) out.collision_dropped += f;
  std::vector<int64_t> order(M);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
    if (c.collides[a] != c.collides[b]) return c.collides[a] < c.collides[b];
    return score[a] > score[b];
  });
  order.resize(std::min<int64_t>(n, M));
  std::vector<Pose7> best_poses;
  std::vector<float> best_scores;
  std::vector<uint8_t> best_collides;
  for (int64_t i : order) {
    best_poses.push_back(c.poses[i]);
    best_scores.push_back(score[i]);
    best_collides.push_back(c.collides[i]);
  }
  if (options.refine_steps > 0) {
    // A refined pose replaces its candidate only if it scores higher and stays collision-free
    // (or the candidate collided anyway).
    const double scale = model.config.length_scale;
    const torch::Tensor best = c.g.index_select(0, torch::tensor(order, torch::kLong));
    const std::vector<Pose7> refined_poses = DenormalisePoses(refine(best), centroid, scale);
    const std::vector<uint8_t> refined_collides = GripperCloudCollisions(
        points_O, refined_poses, options.gripper_boxes_G, options.collision_margin_m);
    const std::vector<float> refined_score =
        rescore(NormalisePoses(refined_poses, centroid, scale));
    for (size_t i = 0; i < best_poses.size(); ++i) {
      if (refined_score[i] > best_scores[i] && refined_collides[i] <= best_collides[i]) {
        best_poses[i] = refined_poses[i];
        best_scores[i] = refined_score[i];
        best_collides[i] = refined_collides[i];
      }
    }
  }
  out.poses = std::move(best_poses);
  out.scores = std::move(best_scores);
  out.collides = std::move(best_collides);
  return out;
}

std::vector<float> ToVector(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

}  // namespace

// The torch module's selection (the reference of the fused one, and its fallback in training
// mode).
SelectedPoses SelectWithEvaluator(ModelImpl& model, const torch::Tensor& xyz,
                                  const torch::Tensor& fp, const torch::Tensor& text,
                                  const torch::Tensor& g_in, const Eigen::Vector3d& centroid,
                                  const std::vector<Eigen::Vector3f>& points_O, int n,
                                  const DetectOptions& options) {
  if (g_in.size(0) == 0 || n == 0) return {};
  const Candidates c = Prepare(model, g_in, centroid, points_O, options);
  return Finish(
      model, c, ToVector(Scores(model, xyz, fp, text, c.g)), centroid, points_O, n, options,
      [&](const torch::Tensor& best) {
        return Refine(model, xyz, fp, text, best, options.refine_steps);
      },
      [&](const torch::Tensor& g) { return ToVector(Scores(model, xyz, fp, text, g)); });
}

std::vector<SelectedPoses> SelectWithEvaluatorFused(ModelImpl& model, const torch::Tensor& xyz,
                                                    const torch::Tensor& point_features,
                                                    const torch::Tensor& texts,
                                                    const std::vector<torch::Tensor>& g,
                                                    const Eigen::Vector3d& centroid,
                                                    const std::vector<Eigen::Vector3f>& points_O,
                                                    int n, const DetectOptions& options) {
  const int64_t m = texts.size(0);
  std::vector<SelectedPoses> out(m);
  torch::Tensor fp;  // the module's projected features: refinement or the training-mode fallback
  auto projected = [&] {
    if (!fp.defined()) fp = model.network->evaluator->ProjectFeatures(point_features);
    return fp;
  };
  if (!FusedEvaluator::Usable(model)) {
    for (int64_t j = 0; j < m; ++j) {
      out[j] = SelectWithEvaluator(model, xyz, projected(), texts[j], g[j], centroid, points_O, n,
                                   options);
    }
    return out;
  }
  if (n == 0) return out;
  std::vector<Candidates> c(m);
  std::vector<torch::Tensor> scored(m);
  // Finish takes the collision-free candidates first: when at least n are free, a colliding
  // one is never returned, so only the free ones are scored (the same selection, for less).
  std::vector<std::vector<int64_t>> scored_rows(m);
  for (int64_t j = 0; j < m; ++j) {
    if (g[j].size(0) == 0) continue;
    c[j] = Prepare(model, g[j], centroid, points_O, options);
    std::vector<int64_t>& rows = scored_rows[j];
    for (int64_t i = 0; i < c[j].g.size(0); ++i) {
      if (!c[j].collides[i]) rows.push_back(i);
    }
    if (static_cast<int64_t>(rows.size()) >= n) {
      scored[j] = c[j].g.index_select(0, torch::tensor(rows, torch::kLong));
    } else {
      rows.resize(c[j].g.size(0));
      std::iota(rows.begin(), rows.end(), 0);
      scored[j] = c[j].g;
    }
  }
  FusedEvaluator fused(model, xyz, point_features);
  const std::vector<std::vector<float>> scored_score = fused.Scores(texts, scored);
  for (int64_t j = 0; j < m; ++j) {
    if (g[j].size(0) == 0) continue;
    std::vector<float> score(c[j].g.size(0), 0.0f);  // 0: a colliding candidate not scored
    for (size_t r = 0; r < scored_rows[j].size(); ++r) {
      score[scored_rows[j][r]] = scored_score[j][r];
    }
    out[j] = Finish(
        model, c[j], score, centroid, points_O, n, options,
        [&](const torch::Tensor& best) {
          return Refine(model, xyz, projected(), texts[j], best, options.refine_steps);
        },
        [&](const torch::Tensor& poses) {
          return fused.Scores(texts.slice(0, j, j + 1), {poses})[0];
        });
  }
  return out;
}

}  // namespace affordbench::engine
