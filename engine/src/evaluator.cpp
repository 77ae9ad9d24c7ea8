// The grasp evaluator (engine.h, EvaluatorConfig), the cloud-collision filter and the evaluator
// selection of Model::Detect (engine/README.md, "Grasp evaluator").
#include <algorithm>
#include <cmath>
#include <numeric>

#include "network.h"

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
  // against the boxes' common bounding box in G skips the points far from the gripper.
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
  Eigen::Matrix3Xf P(3, points_O.size());
  for (size_t i = 0; i < points_O.size(); ++i) P.col(i) = points_O[i];
  for (size_t c = 0; c < X_OG.size(); ++c) {
    const Pose7& g = X_OG[c];
    const Eigen::Quaternionf q(static_cast<float>(g[3]), static_cast<float>(g[0]),
                               static_cast<float>(g[1]), static_cast<float>(g[2]));
    const Eigen::Matrix3f R_GO = q.normalized().toRotationMatrix().transpose();
    const Eigen::Vector3f p_OG(static_cast<float>(g[4]), static_cast<float>(g[5]),
                               static_cast<float>(g[6]));
    const Eigen::Matrix3Xf P_G = R_GO * (P.colwise() - p_OG);
    for (Eigen::Index i = 0; i < P_G.cols() && !collides[c]; ++i) {
      const Eigen::Vector3f p = P_G.col(i);
      if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
      for (const Box& box : local) {
        const Eigen::Vector3f p_B = box.R_BG * (p - box.p_GB);
        if ((p_B.cwiseAbs().array() <= box.half.array()).all()) {
          collides[c] = 1;
          break;
        }
      }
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

SelectedPoses SelectWithEvaluator(ModelImpl& model, const torch::Tensor& xyz,
                                  const torch::Tensor& fp, const torch::Tensor& text,
                                  const torch::Tensor& g_in, const Eigen::Vector3d& centroid,
                                  const std::vector<Eigen::Vector3f>& points_O, int n,
                                  const DetectOptions& options) {
  SelectedPoses out;
  const int64_t M = g_in.size(0);
  if (M == 0 || n == 0) return out;
  // Unit quaternions first: the poses returned are the ones scored and collision-checked.
  torch::Tensor g = g_in.clone();
  g.slice(1, 0, 4).div_(g.slice(1, 0, 4).norm(2, 1, true).clamp_min(1e-12));
  const double scale = model.config.length_scale;
  std::vector<Pose7> poses = DenormalisePoses(g, centroid, scale);
  std::vector<uint8_t> collides =
      GripperCloudCollisions(points_O, poses, options.gripper_boxes_G, options.collision_margin_m);
  g = NormalisePoses(poses, centroid, scale);
  torch::Tensor score_t = Scores(model, xyz, fp, text, g).contiguous();
  std::vector<float> score(score_t.data_ptr<float>(), score_t.data_ptr<float>() + M);
  for (uint8_t c : collides) out.collision_dropped += c;
  // Collision-free first, then by score; the draw index breaks ties (deterministic).
  std::vector<int64_t> order(M);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
    if (collides[a] != collides[b]) return collides[a] < collides[b];
    return score[a] > score[b];
  });
  order.resize(std::min<int64_t>(n, M));
  const torch::Tensor picked = torch::tensor(order, torch::kLong);
  torch::Tensor best = g.index_select(0, picked);
  std::vector<Pose7> best_poses;
  std::vector<float> best_scores;
  std::vector<uint8_t> best_collides;
  for (int64_t i : order) {
    best_poses.push_back(poses[i]);
    best_scores.push_back(score[i]);
    best_collides.push_back(collides[i]);
  }
  if (options.refine_steps > 0) {
    // A refined pose replaces its candidate only if it scores higher and stays collision-free
    // (or the candidate collided anyway).
    const torch::Tensor refined = Refine(model, xyz, fp, text, best, options.refine_steps);
    const std::vector<Pose7> refined_poses = DenormalisePoses(refined, centroid, scale);
    const std::vector<uint8_t> refined_collides = GripperCloudCollisions(
        points_O, refined_poses, options.gripper_boxes_G, options.collision_margin_m);
    const torch::Tensor refined_score =
        Scores(model, xyz, fp, text, NormalisePoses(refined_poses, centroid, scale)).contiguous();
    for (size_t i = 0; i < best_poses.size(); ++i) {
      const float s = refined_score.data_ptr<float>()[i];
      if (s > best_scores[i] && refined_collides[i] <= best_collides[i]) {
        best_poses[i] = refined_poses[i];
        best_scores[i] = s;
        best_collides[i] = refined_collides[i];
      }
    }
  }
  out.poses = std::move(best_poses);
  out.scores = std::move(best_scores);
  out.collides = std::move(best_collides);
  return out;
}

}  // namespace affordbench::engine
