// LibTorch internals of the engine: PointNet++, affordance head, denoiser, diffusion schedule,
// samplers and the model container. Included only by engine/src/*.cpp and tests/engine.
// Layout is channel-last throughout: points [B,N,3], features [B,N,C]; shared 1x1 "convs" are
// Linear layers on the last dimension (the same maths and parameter count as Conv2d 1x1).
#pragma once

#include <torch/torch.h>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "affordbench/engine/engine.h"

namespace affordbench::engine {
namespace net {

// --- geometry (no gradients; CPU float tensors) ----------------------------------------------
// Iterative farthest-point sampling on squared distance, starting at start[b].
torch::Tensor FarthestPointSample(const torch::Tensor& xyz,                        // [B,N,3]
                                  int npoint, const std::vector<int64_t>& start);  // -> [B,S]
// First `nsample` point indices (in index order) within `radius`; missing slots repeat the
// first found index.
torch::Tensor BallQuery(const torch::Tensor& xyz,      // [B,N,3]
                        const torch::Tensor& new_xyz,  // [B,S,3]
                        float radius, int nsample);    // -> [B,S,K] int64
// 3 nearest sources per target and weights 1/(d^2 + 1e-8), normalised.
void ThreeNearest(const torch::Tensor& target,  // [B,N,3]
                  const torch::Tensor& source,  // [B,S,3]
                  torch::Tensor* index,         // -> [B,N,3] int64
                  torch::Tensor* weight);       // -> [B,N,3] float
// x [B,N,C] gathered at idx [B,...] -> [B,...,C] (differentiable in x).
torch::Tensor GatherPoints(const torch::Tensor& x, const torch::Tensor& idx);

// --- modules ---------------------------------------------------------------------------------
// Linear + BatchNorm + ReLU per width, applied to the last dimension.
struct SharedMlpImpl : torch::nn::Module {
  SharedMlpImpl(int in, const std::vector<int>& widths, bool xavier, bool last_relu = true);
  torch::Tensor forward(torch::Tensor x);  // [..., in] -> [..., widths.back()]
  std::vector<torch::nn::Linear> linear;
  std::vector<torch::nn::BatchNorm1d> norm;
  bool last_relu;
};
TORCH_MODULE(SharedMlp);

struct SetAbstractionMsgImpl : torch::nn::Module {
  SetAbstractionMsgImpl(const SetAbstractionConfig& config, int in_features);
  // -> new_xyz [B,S,3], features [B,S,sum of last widths]
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& xyz,
                                                  const torch::Tensor& features,
                                                  const std::vector<int64_t>& fps_start);
  SetAbstractionConfig config;
  std::vector<SharedMlp> mlps;
  int out_features = 0;
};
TORCH_MODULE(SetAbstractionMsg);

struct PointNetOutput {
  torch::Tensor point_features;  // F [B,N,point_feature_dim]
  torch::Tensor global_feature;  // c [B,sa3_mlp.back()]
};

struct PointNet2Impl : torch::nn::Module {
  explicit PointNet2Impl(const ModelConfig& config);
  PointNetOutput forward(const torch::Tensor& xyz,  // [B,N,3], normalised
                         const std::vector<int64_t>& fps_start);
  SetAbstractionMsg sa1{nullptr}, sa2{nullptr};
  SharedMlp sa3{nullptr}, fp3{nullptr}, fp2{nullptr}, fp1{nullptr}, head{nullptr};
};
TORCH_MODULE(PointNet2);

struct AffordanceHeadImpl : torch::nn::Module {
  explicit AffordanceHeadImpl(const ModelConfig& config);
  // Logits [B,N,2] = eta * cos(F, {t_none, t_text}).
  torch::Tensor forward(const torch::Tensor& features,  // [B,N,D]
                        const torch::Tensor& text_fg,   // [B,Dt]
                        const torch::Tensor& text_bg);  // [B,Dt]
  torch::Tensor eta;
  torch::nn::Linear projection{nullptr};  // only if text_dim != point_feature_dim
};
TORCH_MODULE(AffordanceHead);

// Linear, GELU, Linear.
struct Mlp2Impl : torch::nn::Module {
  Mlp2Impl(int in, int hidden, int out);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Linear l1{nullptr}, l2{nullptr};
};
TORCH_MODULE(Mlp2);

struct DenoiserImpl : torch::nn::Module {
  explicit DenoiserImpl(const ModelConfig& config);
  // Context width d_k of decoder stage k (the paper's 2, 4, 6): denoiser_widths reversed.
  std::array<int, 3> context_dims{};
  struct Context {
    std::array<torch::Tensor, 3> cloud, text;  // c_k, t_k: [R, d_k]
  };
  Context ContextFeatures(const torch::Tensor& c,                       // [R,Cdim] (already masked)
                          const torch::Tensor& text);                   // [R,Dt]
  std::array<torch::Tensor, 3> TimeFeatures(const torch::Tensor& tau);  // [R,1] -> [R,d_k]
  torch::Tensor Epsilon(const torch::Tensor& g, const Context& context,
                        const std::array<torch::Tensor, 3>& time);  // -> [R,7]
  // eps_theta(g_t, c*mask, t*mask, tau): g [R,7], c [R,Cdim], text [R,Dt], mask/tau [R,1].
  torch::Tensor forward(const torch::Tensor& g, const torch::Tensor& c, const torch::Tensor& text,
                        const torch::Tensor& mask, const torch::Tensor& tau);

  torch::nn::Sequential cloud_net0{nullptr}, text_net0{nullptr};
  std::array<torch::nn::Sequential, 3> cloud_net = {nullptr, nullptr, nullptr};
  std::array<torch::nn::Sequential, 3> text_net = {nullptr, nullptr, nullptr};
  std::array<Mlp2, 3> time_net = {nullptr, nullptr, nullptr};
  std::array<Mlp2, 3> cloud_influence = {nullptr, nullptr, nullptr};
  std::array<Mlp2, 3> text_influence = {nullptr, nullptr, nullptr};
  std::array<Mlp2, 3> down = {nullptr, nullptr, nullptr};
  std::array<Mlp2, 3> up = {nullptr, nullptr, nullptr};
};
TORCH_MODULE(Denoiser);

// The grasp evaluator (engine.h, EvaluatorConfig; evaluator.cpp).
struct GraspEvaluatorImpl : torch::nn::Module {
  explicit GraspEvaluatorImpl(const ModelConfig& config);
  // F [..., N, point_feature_dim] -> [..., N, feature_dim]: once per cloud.
  torch::Tensor ProjectFeatures(const torch::Tensor& point_features);
  // Logits [B,R] for normalised poses g [B,R,7] (q xyzw, need not be unit) on normalised clouds
  // xyz [B,N,3] with projected features fp [B,N,feature_dim]; text [B,R,Dt]. Differentiable in g
  // (the neighbour choice itself is not).
  torch::Tensor forward(const torch::Tensor& xyz, const torch::Tensor& fp, const torch::Tensor& g,
                        const torch::Tensor& text);
  torch::nn::Linear feature_proj{nullptr}, text_proj{nullptr}, out{nullptr};
  SharedMlp point_mlp{nullptr}, head_mlp{nullptr};
  double crop_depth = 1.2;  // normalised units (crop_depth_m / length_scale)
  int neighbours = 64;
};
TORCH_MODULE(GraspEvaluator);

// Rotation matrices [...,3,3] of quaternions q [...,4] (x, y, z, w; normalised here).
torch::Tensor QuaternionToRotation(const torch::Tensor& q);

struct NetworkImpl : torch::nn::Module {
  explicit NetworkImpl(const ModelConfig& config);
  PointNet2 backbone{nullptr};
  AffordanceHead head{nullptr};
  Denoiser denoiser{nullptr};
  GraspEvaluator evaluator{nullptr};  // only if config.evaluator.enabled
};
TORCH_MODULE(Network);

// Xavier-normal weights, zero bias on the SA MLPs and every denoiser Linear (as the official
// default_init); FP layers and the head keep PyTorch defaults.
void InitWeights(NetworkImpl& network);

// --- diffusion -------------------------------------------------------------------------------
// Index t = 1..T, used identically in training and sampling (the official off-by-one fixed).
struct Schedule {
  explicit Schedule(const ModelConfig& config);
  int T;
  std::vector<double> beta, alpha, alpha_bar;  // size T+1; [0] = (0, 1, 1)
};

}  // namespace net

// The immutable model behind engine::Model.
struct ModelImpl {
  ModelImpl(const ModelConfig& config, std::shared_ptr<const TextEncoder> encoder);
  ModelConfig config;
  std::shared_ptr<const TextEncoder> encoder;
  net::Network network{nullptr};
  net::Schedule schedule;

  // Embeddings [n, text_dim] of texts.
  torch::Tensor EncodeTexts(const std::vector<std::string>& texts) const;
  // Centroid (metres) and the normalised cloud [1,N,3].
  torch::Tensor NormalisedCloud(const std::vector<Eigen::Vector3f>& points_O,
                                Eigen::Vector3d* centroid) const;
};

// Normalised poses [n,7] <-> X_OG in metres (quaternion normalised, qw >= 0).
std::vector<Pose7> DenormalisePoses(const torch::Tensor& g, const Eigen::Vector3d& centroid,
                                    double length_scale);
torch::Tensor NormalisePoses(const std::vector<Pose7>& poses, const Eigen::Vector3d& centroid,
                             double length_scale);

// Draws n normalised poses [n,7] (not yet quaternion-normalised) for one cloud and one text.
// c [Cdim], text [Dt]. The fast path: context features, the constant parts of the influence
// nets and time tables are computed once; each step costs two small GEMMs per U-Net stage.
torch::Tensor SamplePoses(const ModelImpl& model, const torch::Tensor& c, const torch::Tensor& text,
                          int n, Sampler sampler, int steps, double guidance, uint64_t seed);
// The straightforward sampler (Denoiser::forward on a doubled batch every step), for tests.
torch::Tensor SamplePosesReference(const ModelImpl& model, const torch::Tensor& c,
                                   const torch::Tensor& text, int n, Sampler sampler, int steps,
                                   double guidance, uint64_t seed);
// The time indices a sampler evaluates the denoiser at, descending from T. DDPM: T..1; DDIM:
// `steps` points from T to 1 (then to t = 0); fast: `steps` points of steps + 1 evenly spaced
// from T to 1, evenly spaced in lambda = log(alpha/sigma), all but the last (t = 1). DDIM and
// fast then take a last step to t = 0 (their data prediction).
std::vector<int> SamplerTimesteps(const net::Schedule& schedule, Sampler sampler, int steps);

// The fused path (fast_sampler.cpp, fused_denoiser.h): n normalised poses [n,7] for each row
// of `texts` [m,Dt] and the one cloud feature c [Cdim], seeds[j] for text j. Sampler kDdim or
// kFast (deterministic samplers only). Per-cloud and per-text context is computed once; chunks
// of rows run on `torch::get_num_threads()` threads, with results independent of that number.
std::vector<torch::Tensor> SamplePosesFused(const ModelImpl& model, const torch::Tensor& c,
                                            const torch::Tensor& texts, int n, Sampler sampler,
                                            int steps, double guidance,
                                            const std::vector<uint64_t>& seeds);
// The fused denoiser's raw output for rows g [R,7] at time index t: [branches, R, 7] (branch 0
// conditional, 1 the null condition if guidance != 0). For tests against Denoiser::forward.
torch::Tensor FusedEpsilon(const ModelImpl& model, const torch::Tensor& c,
                           const torch::Tensor& text, const torch::Tensor& g, int t,
                           double guidance);

// Which open-gripper placements X_OG put a cloud point inside one of `boxes` grown by margin_m
// (evaluator.cpp): 1 = collides. Pure geometry, deterministic, independent of thread count.
std::vector<uint8_t> GripperCloudCollisions(const std::vector<Eigen::Vector3f>& points_O,
                                            const std::vector<Pose7>& X_OG,
                                            const std::vector<GripperBoxG>& boxes,
                                            double margin_m);

// The evaluator selection of Detect (evaluator.cpp): from the candidates `g` [M,7] (normalised)
// of one text, the best n (collision-free first, then by score), optionally refined. xyz [1,N,3]
// normalised cloud, fp [1,N,Fd] projected features, text [Dt].
struct SelectedPoses {
  std::vector<Pose7> poses;
  std::vector<float> scores;
  std::vector<uint8_t> collides;
  int collision_dropped = 0;
};
SelectedPoses SelectWithEvaluator(ModelImpl& model, const torch::Tensor& xyz,
                                  const torch::Tensor& fp, const torch::Tensor& text,
                                  const torch::Tensor& g, const Eigen::Vector3d& centroid,
                                  const std::vector<Eigen::Vector3f>& points_O, int n,
                                  const DetectOptions& options);

// Checkpoint I/O (checkpoint.cpp). Extra tensors (optimizer state) and a JSON blob (training
// progress) ride along for training; Model::Save writes neither.
struct CheckpointContents {
  ModelConfig config;
  std::string encoder_id;
  std::vector<std::pair<std::string, torch::Tensor>> tensors;
  std::string training_state_json;  // "" if none
};
void WriteCheckpoint(const std::string& path, const CheckpointContents& contents);
// CRC-32 (IEEE, reflected, as zlib's) that closes every checkpoint file.
uint32_t CheckpointCrc32(const char* data, size_t size);
CheckpointContents ReadCheckpoint(const std::string& path);
// Named model tensors (parameters, then buffers) and loading them with shape checks.
std::vector<std::pair<std::string, torch::Tensor>> NamedModelTensors(net::NetworkImpl& network);
void LoadModelTensors(net::NetworkImpl& network,
                      const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                      const std::string& path);
std::string ConfigToJson(const ModelConfig& config);
ModelConfig ConfigFromJson(const std::string& json, const std::string& source);

}  // namespace affordbench::engine
