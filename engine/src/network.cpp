// PointNet++ (MSG segmentation variant), affordance head, denoiser U-Net with ContextNets, and
// the diffusion schedule. Semantics follow the official code (docs/3dapnet.md, "Network").
#include "network.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "affordbench/core/error.h"

namespace affordbench::engine {

ModelConfig PaperConfig() {
  ModelConfig c;
  c.name = "paper";
  c.sa1 = {512, {0.1f, 0.2f, 0.4f}, {32, 64, 128}, {{32, 32, 64}, {64, 64, 128}, {64, 96, 128}}};
  c.sa2 = {128, {0.4f, 0.8f}, {64, 128}, {{128, 128, 256}, {128, 196, 256}}};
  c.sa3_mlp = {256, 512, 1024};
  c.fp3_mlp = {256, 256};
  c.fp2_mlp = {256, 128};
  c.fp1_mlp = {128, 128};
  c.point_feature_dim = 512;
  c.cloud_net0 = {512, 128, 32};
  c.text_net0 = {256, 128, 32};
  c.evaluator.enabled = true;
  return c;
}

ModelConfig LightConfig() {
  ModelConfig c;
  c.name = "light";
  c.sa1 = {256, {0.2f, 0.4f}, {16, 32}, {{16, 16, 32}, {32, 32, 64}}};
  c.sa2 = {64, {0.4f, 0.8f}, {16, 32}, {{64, 64, 128}, {64, 96, 128}}};
  c.sa3_mlp = {128, 256, 512};
  c.fp3_mlp = {256, 128};
  c.fp2_mlp = {128, 64};
  c.fp1_mlp = {64, 64};
  c.point_feature_dim = 128;
  c.denoiser_widths = {128, 64, 32};
  c.cloud_net0 = {256, 128, 32};
  c.text_net0 = {128, 64, 32};
  c.evaluator.enabled = true;
  return c;
}

ModelConfig TinyConfig() {
  ModelConfig c;
  c.name = "tiny";
  c.sa1 = {32, {0.3f, 0.6f}, {8, 16}, {{8, 16}, {16, 16}}};
  c.sa2 = {8, {0.8f}, {8}, {{32, 32}}};
  c.sa3_mlp = {32, 64};
  c.fp3_mlp = {32};
  c.fp2_mlp = {32};
  c.fp1_mlp = {32};
  c.point_feature_dim = 32;
  c.cloud_net0 = {64, 32, 32};
  c.text_net0 = {64, 32, 32};
  c.evaluator = {true, 8, 8, 16, 0.12, {16, 16}, {16}};
  return c;
}

Sampler ParseSampler(const std::string& name) {
  if (name == "ddpm") return Sampler::kDdpm;
  if (name == "ddim") return Sampler::kDdim;
  if (name == "fast") return Sampler::kFast;
  throw InputError("", "--sampler", "expected 'ddpm', 'ddim' or 'fast', got '" + name + "'");
}

const char* SamplerName(Sampler sampler) {
  switch (sampler) {
    case Sampler::kDdpm:
      return "ddpm";
    case Sampler::kDdim:
      return "ddim";
    case Sampler::kFast:
      return "fast";
  }
  return "?";
}

int DefaultSamplerSteps(Sampler sampler) { return sampler == Sampler::kFast ? 10 : 50; }

int PoolSamplerSteps(Sampler sampler, int steps, int pool_steps) {
  if (pool_steps > 0) return pool_steps;
  const int s = steps > 0 ? steps : DefaultSamplerSteps(sampler);
  return (3 * s + 4) / 5;  // 60 %, rounded up
}

double PoolSamplerGuidance(double guidance, double pool_guidance) {
  return pool_guidance >= 0 ? pool_guidance : guidance;
}

Selection ParseSelection(const std::string& name) {
  if (name == "raw") return Selection::kRaw;
  if (name == "evaluator") return Selection::kEvaluator;
  throw InputError("", "--select", "expected 'raw' or 'evaluator', got '" + name + "'");
}

const char* SelectionName(Selection selection) {
  return selection == Selection::kEvaluator ? "evaluator" : "raw";
}

namespace net {
namespace {

torch::Tensor Contiguous(const torch::Tensor& t) { return t.to(torch::kFloat).contiguous(); }

}  // namespace

torch::Tensor FarthestPointSample(const torch::Tensor& xyz_in, int npoint,
                                  const std::vector<int64_t>& start) {
  const torch::Tensor xyz = Contiguous(xyz_in);
  const int64_t B = xyz.size(0), N = xyz.size(1);
  torch::Tensor out = torch::empty({B, npoint}, torch::kLong);
  const float* p = xyz.data_ptr<float>();
  int64_t* o = out.data_ptr<int64_t>();
  std::vector<float> dist(N);
  for (int64_t b = 0; b < B; ++b) {
    const float* pb = p + b * N * 3;
    std::fill(dist.begin(), dist.end(), 1e10f);
    int64_t farthest = start.empty() ? 0 : start[b] % N;
    for (int i = 0; i < npoint; ++i) {
      o[b * npoint + i] = farthest;
      const float cx = pb[farthest * 3], cy = pb[farthest * 3 + 1], cz = pb[farthest * 3 + 2];
      float best = -1;
      int64_t best_j = 0;
      for (int64_t j = 0; j < N; ++j) {
        const float dx = pb[j * 3] - cx, dy = pb[j * 3 + 1] - cy, dz = pb[j * 3 + 2] - cz;
        const float d = dx * dx + dy * dy + dz * dz;
        if (d < dist[j]) dist[j] = d;
        if (dist[j] > best) {
          best = dist[j];
          best_j = j;
        }
      }
      farthest = best_j;
    }
  }
  return out;
}

torch::Tensor BallQuery(const torch::Tensor& xyz_in, const torch::Tensor& new_xyz_in, float radius,
                        int nsample) {
  const torch::Tensor xyz = Contiguous(xyz_in), new_xyz = Contiguous(new_xyz_in);
  const int64_t B = xyz.size(0), N = xyz.size(1), S = new_xyz.size(1);
  torch::Tensor out = torch::empty({B, S, nsample}, torch::kLong);
  const float* p = xyz.data_ptr<float>();
  const float* q = new_xyz.data_ptr<float>();
  int64_t* o = out.data_ptr<int64_t>();
  const float r2 = radius * radius;
  for (int64_t b = 0; b < B; ++b) {
    const float* pb = p + b * N * 3;
    for (int64_t s = 0; s < S; ++s) {
      const float* c = q + (b * S + s) * 3;
      int64_t* os = o + (b * S + s) * nsample;
      int found = 0;
      for (int64_t j = 0; j < N && found < nsample; ++j) {
        const float dx = pb[j * 3] - c[0], dy = pb[j * 3 + 1] - c[1], dz = pb[j * 3 + 2] - c[2];
        if (dx * dx + dy * dy + dz * dz <= r2) os[found++] = j;
      }
      // The centroid is a cloud point, so found >= 1 for FPS centroids; guard anyway.
      const int64_t first = found > 0 ? os[0] : 0;
      for (int k = found; k < nsample; ++k) os[k] = first;
    }
  }
  return out;
}

void ThreeNearest(const torch::Tensor& target_in, const torch::Tensor& source_in,
                  torch::Tensor* index, torch::Tensor* weight) {
  const torch::Tensor target = Contiguous(target_in), source = Contiguous(source_in);
  const int64_t B = target.size(0), N = target.size(1), S = source.size(1);
  *index = torch::zeros({B, N, 3}, torch::kLong);
  *weight = torch::zeros({B, N, 3}, torch::kFloat);
  const float* t = target.data_ptr<float>();
  const float* s = source.data_ptr<float>();
  int64_t* oi = index->data_ptr<int64_t>();
  float* ow = weight->data_ptr<float>();
  const int k = static_cast<int>(std::min<int64_t>(3, S));
  for (int64_t b = 0; b < B; ++b) {
    for (int64_t n = 0; n < N; ++n) {
      const float* tp = t + (b * N + n) * 3;
      float bd[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                     std::numeric_limits<float>::max()};
      int64_t bi[3] = {0, 0, 0};
      for (int64_t j = 0; j < S; ++j) {
        const float* sp = s + (b * S + j) * 3;
        const float dx = tp[0] - sp[0], dy = tp[1] - sp[1], dz = tp[2] - sp[2];
        float d = dx * dx + dy * dy + dz * dz;
        int64_t id = j;
        for (int m = 0; m < 3; ++m) {
          if (d < bd[m]) {
            std::swap(d, bd[m]);
            std::swap(id, bi[m]);
          }
        }
      }
      float sum = 0;
      float w[3] = {0, 0, 0};
      for (int m = 0; m < k; ++m) {
        w[m] = 1.0f / (bd[m] + 1e-8f);
        sum += w[m];
      }
      for (int m = 0; m < 3; ++m) {
        oi[(b * N + n) * 3 + m] = m < k ? bi[m] : bi[0];
        ow[(b * N + n) * 3 + m] = m < k ? w[m] / sum : 0.0f;
      }
    }
  }
}

torch::Tensor GatherPoints(const torch::Tensor& x, const torch::Tensor& idx) {
  const int64_t B = x.size(0), N = x.size(1), C = x.size(2);
  const torch::Tensor offset = (torch::arange(B, torch::kLong) * N).view({B, 1});
  const torch::Tensor flat = (idx.reshape({B, -1}) + offset).reshape({-1});
  std::vector<int64_t> shape = idx.sizes().vec();
  shape.push_back(C);
  return x.reshape({B * N, C}).index_select(0, flat).view(shape);
}

// --- SharedMlp -------------------------------------------------------------------------------

SharedMlpImpl::SharedMlpImpl(int in, const std::vector<int>& widths, bool /*xavier*/,
                             bool last_relu_in)
    : last_relu(last_relu_in) {
  int c = in;
  for (size_t i = 0; i < widths.size(); ++i) {
    linear.push_back(
        register_module("linear" + std::to_string(i), torch::nn::Linear(c, widths[i])));
    norm.push_back(register_module(
        "norm" + std::to_string(i),
        torch::nn::BatchNorm1d(torch::nn::BatchNorm1dOptions(widths[i]).eps(1e-5).momentum(0.1))));
    c = widths[i];
  }
}

torch::Tensor SharedMlpImpl::forward(torch::Tensor x) {
  const auto lead = x.sizes().vec();
  x = x.reshape({-1, x.size(-1)});
  for (size_t i = 0; i < linear.size(); ++i) {
    x = norm[i]->forward(linear[i]->forward(x));
    if (i + 1 < linear.size() || last_relu) x = torch::relu(x);
  }
  std::vector<int64_t> shape(lead.begin(), lead.end() - 1);
  shape.push_back(x.size(-1));
  return x.view(shape);
}

// --- SA MSG ----------------------------------------------------------------------------------

SetAbstractionMsgImpl::SetAbstractionMsgImpl(const SetAbstractionConfig& c, int in_features)
    : config(c) {
  for (size_t i = 0; i < c.mlps.size(); ++i) {
    mlps.push_back(
        register_module("scale" + std::to_string(i), SharedMlp(in_features + 3, c.mlps[i], true)));
    out_features += c.mlps[i].back();
  }
}

std::pair<torch::Tensor, torch::Tensor> SetAbstractionMsgImpl::forward(
    const torch::Tensor& xyz, const torch::Tensor& features,
    const std::vector<int64_t>& fps_start) {
  const int npoint = std::min<int>(config.npoint, static_cast<int>(xyz.size(1)));
  const torch::Tensor centroid_idx = FarthestPointSample(xyz, npoint, fps_start);
  const torch::Tensor new_xyz = GatherPoints(xyz, centroid_idx);  // [B,S,3]
  std::vector<torch::Tensor> outs;
  for (size_t i = 0; i < mlps.size(); ++i) {
    const torch::Tensor idx = BallQuery(xyz, new_xyz, config.radii[i], config.nsamples[i]);
    const torch::Tensor grouped_xyz = GatherPoints(xyz, idx) - new_xyz.unsqueeze(2);
    const torch::Tensor grouped = torch::cat({GatherPoints(features, idx), grouped_xyz}, -1);
    outs.push_back(std::get<0>(mlps[i]->forward(grouped).max(2)));  // [B,S,C]
  }
  return {new_xyz, torch::cat(outs, -1)};
}

// --- PointNet++ -------------------------------------------------------------------------------

PointNet2Impl::PointNet2Impl(const ModelConfig& c) {
  sa1 = register_module("sa1", SetAbstractionMsg(c.sa1, 3));
  const int c1 = sa1->out_features;
  sa2 = register_module("sa2", SetAbstractionMsg(c.sa2, c1));
  const int c2 = sa2->out_features;
  sa3 = register_module("sa3", SharedMlp(c2 + 3, c.sa3_mlp, true));
  const int c3 = c.sa3_mlp.back();
  fp3 = register_module("fp3", SharedMlp(c2 + c3, c.fp3_mlp, false));
  fp2 = register_module("fp2", SharedMlp(c1 + c.fp3_mlp.back(), c.fp2_mlp, false));
  fp1 = register_module("fp1", SharedMlp(6 + c.fp2_mlp.back(), c.fp1_mlp, false));
  head = register_module(
      "head", SharedMlp(c.fp1_mlp.back(), std::vector<int>{c.point_feature_dim}, false, false));
}

namespace {
torch::Tensor Interpolate(const torch::Tensor& target_xyz, const torch::Tensor& source_xyz,
                          const torch::Tensor& source_features) {
  const int64_t N = target_xyz.size(1);
  if (source_xyz.size(1) == 1) return source_features.expand({-1, N, -1});
  torch::Tensor idx, w;
  ThreeNearest(target_xyz, source_xyz, &idx, &w);
  return (GatherPoints(source_features, idx) * w.unsqueeze(-1)).sum(2);
}
}  // namespace

PointNetOutput PointNet2Impl::forward(const torch::Tensor& xyz,
                                      const std::vector<int64_t>& fps_start) {
  // Layer-0 features are the coordinates themselves (as the official model).
  auto [xyz1, f1] = sa1->forward(xyz, xyz, fps_start);
  auto [xyz2, f2] = sa2->forward(xyz1, f1, {});  // sa2's FPS starts at index 0 of sa1's set
  // Group-all: absolute xyz before the features, max over all centroids.
  const torch::Tensor c = std::get<0>(sa3->forward(torch::cat({xyz2, f2}, -1)).max(1));
  const torch::Tensor g3 = c.unsqueeze(1);  // [B,1,C3]
  const torch::Tensor u2 = fp3->forward(torch::cat({f2, g3.expand({-1, f2.size(1), -1})}, -1));
  const torch::Tensor u1 = fp2->forward(torch::cat({f1, Interpolate(xyz1, xyz2, u2)}, -1));
  const torch::Tensor u0 = fp1->forward(torch::cat({xyz, xyz, Interpolate(xyz, xyz1, u1)}, -1));
  return {head->forward(u0), c};
}

// --- affordance head -------------------------------------------------------------------------

AffordanceHeadImpl::AffordanceHeadImpl(const ModelConfig& c) {
  eta = register_parameter("eta", torch::full({1}, c.eta_init, torch::kFloat));
  if (c.text_dim != c.point_feature_dim) {
    projection = register_module("projection", torch::nn::Linear(c.text_dim, c.point_feature_dim));
  }
}

torch::Tensor AffordanceHeadImpl::forward(const torch::Tensor& features,
                                          const torch::Tensor& text_fg,
                                          const torch::Tensor& text_bg) {
  torch::Tensor t = torch::stack({text_bg, text_fg}, 1);  // [B,2,Dt]
  if (projection) t = projection->forward(t);
  const torch::Tensor tn = t / t.norm(2, -1, true).clamp_min(1e-8);
  const torch::Tensor fn = features / features.norm(2, -1, true).clamp_min(1e-8);
  return eta * torch::matmul(fn, tn.transpose(1, 2));  // [B,N,2]
}

// --- denoiser --------------------------------------------------------------------------------

Mlp2Impl::Mlp2Impl(int in, int hidden, int out) {
  l1 = register_module("l1", torch::nn::Linear(in, hidden));
  l2 = register_module("l2", torch::nn::Linear(hidden, out));
}

torch::Tensor Mlp2Impl::forward(const torch::Tensor& x) {
  return l2->forward(torch::gelu(l1->forward(x)));
}

namespace {
torch::nn::Sequential ContextNet0(int in, const std::vector<int>& w) {
  torch::nn::Sequential s;
  s->push_back(torch::nn::Linear(in, w[0]));
  s->push_back(torch::nn::GroupNorm(torch::nn::GroupNormOptions(8, w[0])));
  s->push_back(torch::nn::GELU());
  s->push_back(torch::nn::Linear(w[0], w[1]));
  s->push_back(torch::nn::GELU());
  s->push_back(torch::nn::Linear(w[1], w[2]));
  return s;
}
torch::nn::Sequential ContextNetK(int in, int out) {
  torch::nn::Sequential s;
  s->push_back(torch::nn::Linear(in, 16));
  s->push_back(torch::nn::GroupNorm(torch::nn::GroupNormOptions(4, 16)));
  s->push_back(torch::nn::GELU());
  s->push_back(torch::nn::Linear(16, out));
  return s;
}
}  // namespace

DenoiserImpl::DenoiserImpl(const ModelConfig& c) {
  if (c.cloud_net0.size() != 3 || c.text_net0.size() != 3 || c.cloud_net0[0] % 8 != 0 ||
      c.text_net0[0] % 8 != 0) {
    throw InputError("", "config.cloud_net0/text_net0",
                     "expected 3 widths each, the first divisible by 8 (GroupNorm(8))");
  }
  cloud_net0 = register_module("cloud_net0", ContextNet0(c.sa3_mlp.back(), c.cloud_net0));
  text_net0 = register_module("text_net0", ContextNet0(c.text_dim, c.text_net0));
  const std::vector<int>& w = c.denoiser_widths;
  if (w.size() != 3 || *std::min_element(w.begin(), w.end()) < 1) {
    throw InputError("", "config.denoiser_widths", "expected 3 positive widths");
  }
  const std::array<int, 4> widths = {7, w[0], w[1], w[2]};
  for (int k = 0; k < 3; ++k) {
    const int d = widths[3 - k];
    context_dims[k] = d;
    const int up_out = widths[2 - k];
    // Hidden width of the decoder MLPs: the paper's equals up_out (4, 6, 7); a wider U-Net
    // keeps at least the stage's context width so the last stage is not a 7-wide bottleneck.
    const int up_hidden = std::max(up_out, d);
    const std::string s = std::to_string(k + 1);
    cloud_net[k] = register_module("cloud_net" + s, ContextNetK(c.cloud_net0[2], d));
    text_net[k] = register_module("text_net" + s, ContextNetK(c.text_net0[2], d));
    time_net[k] = register_module("time_net" + s, Mlp2(1, d, d));
    cloud_influence[k] = register_module("cloud_influence" + s, Mlp2(2 * d + 7, d, d));
    text_influence[k] = register_module("text_influence" + s, Mlp2(2 * d + 7, d, d));
    down[k] = register_module("down" + s, Mlp2(widths[k], widths[k + 1], widths[k + 1]));
    up[k] = register_module("up" + s, Mlp2(d + up_out, up_hidden, up_out));
  }
}

DenoiserImpl::Context DenoiserImpl::ContextFeatures(const torch::Tensor& c,
                                                    const torch::Tensor& text) {
  const torch::Tensor c0 = cloud_net0->forward(c);
  const torch::Tensor t0 = text_net0->forward(text);
  Context ctx;
  for (int k = 0; k < 3; ++k) {
    ctx.cloud[k] = cloud_net[k]->forward(c0);
    ctx.text[k] = text_net[k]->forward(t0);
  }
  return ctx;
}

std::array<torch::Tensor, 3> DenoiserImpl::TimeFeatures(const torch::Tensor& tau) {
  return {time_net[0]->forward(tau), time_net[1]->forward(tau), time_net[2]->forward(tau)};
}

torch::Tensor DenoiserImpl::Epsilon(const torch::Tensor& g, const Context& ctx,
                                    const std::array<torch::Tensor, 3>& time) {
  const torch::Tensor d1 = down[0]->forward(g);
  const torch::Tensor d2 = down[1]->forward(d1);
  const torch::Tensor d3 = down[2]->forward(d2);
  const std::array<torch::Tensor, 3> skips = {d2, d1, g};
  torch::Tensor x = d3;
  for (int k = 0; k < 3; ++k) {
    const torch::Tensor mc = cloud_influence[k]->forward(torch::cat({ctx.cloud[k], g, time[k]}, 1));
    const torch::Tensor mt = text_influence[k]->forward(torch::cat({ctx.text[k], g, time[k]}, 1));
    const torch::Tensor w = torch::softmax(torch::stack({mc, mt}, 0), 0);  // per channel
    const torch::Tensor u = w[0] * ctx.cloud[k] + w[1] * ctx.text[k];
    x = up[k]->forward(torch::cat({x * u + time[k], skips[k]}, 1));
  }
  return x;
}

torch::Tensor DenoiserImpl::forward(const torch::Tensor& g, const torch::Tensor& c,
                                    const torch::Tensor& text, const torch::Tensor& mask,
                                    const torch::Tensor& tau) {
  return Epsilon(g, ContextFeatures(c * mask, text * mask), TimeFeatures(tau));
}

NetworkImpl::NetworkImpl(const ModelConfig& c) {
  backbone = register_module("backbone", PointNet2(c));
  head = register_module("head", AffordanceHead(c));
  denoiser = register_module("denoiser", Denoiser(c));
  if (c.evaluator.enabled) {
    // The evaluator's default initialisation draws from the global generator: restore its state
    // afterwards, so that InitWeights (Model::Create) gives the other modules the same weights
    // with and without an evaluator.
    at::Generator generator = at::detail::getDefaultCPUGenerator();
    const at::Tensor state = generator.get_state();
    evaluator = register_module("evaluator", GraspEvaluator(c));
    generator.set_state(state);
  }
}

void InitWeights(NetworkImpl& network) {
  torch::NoGradGuard no_grad;
  auto xavier = [](torch::nn::Module& m) {
    for (auto& child : m.modules(/*include_self=*/true)) {
      if (auto* lin = child->as<torch::nn::Linear>()) {
        torch::nn::init::xavier_normal_(lin->weight);
        if (lin->bias.defined()) lin->bias.zero_();
      }
    }
  };
  xavier(*network.backbone->sa1);
  xavier(*network.backbone->sa2);
  xavier(*network.backbone->sa3);
  xavier(*network.denoiser);
}

Schedule::Schedule(const ModelConfig& c) : T(c.diffusion_steps) {
  if (T < 1) throw InputError("", "config.diffusion_steps", "expected >= 1");
  beta.assign(T + 1, 0.0);
  alpha.assign(T + 1, 1.0);
  alpha_bar.assign(T + 1, 1.0);
  for (int t = 1; t <= T; ++t) {
    beta[t] = T == 1 ? c.beta_start
                     : c.beta_start + (c.beta_end - c.beta_start) * (t - 1) / double(T - 1);
    alpha[t] = 1.0 - beta[t];
    alpha_bar[t] = alpha_bar[t - 1] * alpha[t];
  }
}

}  // namespace net
}  // namespace affordbench::engine
