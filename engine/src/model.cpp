// engine::Model: construction, detection and the pose samplers.
#include <chrono>
#include <cmath>

#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "evaluator.h"
#include "network.h"

namespace affordbench::engine {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

at::Generator MakeGenerator(uint64_t seed) { return at::detail::createCPUGenerator(seed); }

}  // namespace

// --- ModelImpl -------------------------------------------------------------------------------

ModelImpl::ModelImpl(const ModelConfig& c, std::shared_ptr<const TextEncoder> enc)
    : config(c), encoder(std::move(enc)), schedule(c) {
  if (!encoder) throw InputError("", "text_encoder", "no text encoder given");
  if (encoder->dim() != config.text_dim) {
    throw InputError("", "text_encoder",
                     "encoder '" + encoder->id() + "' has width " + std::to_string(encoder->dim()) +
                         " but the model expects " + std::to_string(config.text_dim));
  }
  network = net::Network(config);
}

torch::Tensor ModelImpl::EncodeTexts(const std::vector<std::string>& texts) const {
  const auto embeddings = encoder->Encode(texts);
  torch::Tensor out = torch::empty({static_cast<int64_t>(texts.size()), config.text_dim});
  float* p = out.data_ptr<float>();
  for (size_t i = 0; i < embeddings.size(); ++i) {
    std::copy(embeddings[i].begin(), embeddings[i].end(), p + i * config.text_dim);
  }
  return out;
}

torch::Tensor ModelImpl::NormalisedCloud(const std::vector<Eigen::Vector3f>& points_O,
                                         Eigen::Vector3d* centroid) const {
  if (points_O.size() < 16) {
    throw InputError("", "cloud",
                     "expected at least 16 points, got " + std::to_string(points_O.size()));
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points_O) {
    if (!p.allFinite()) throw InputError("", "cloud", "non-finite point coordinate");
    mean += p.cast<double>();
  }
  mean /= static_cast<double>(points_O.size());
  torch::Tensor xyz = torch::empty({1, static_cast<int64_t>(points_O.size()), 3});
  float* q = xyz.data_ptr<float>();
  for (size_t i = 0; i < points_O.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      q[i * 3 + k] = static_cast<float>((points_O[i][k] - mean[k]) / config.length_scale);
    }
  }
  if (centroid) *centroid = mean;
  return xyz;
}

std::vector<Pose7> DenormalisePoses(const torch::Tensor& g_in, const Eigen::Vector3d& centroid,
                                    double length_scale) {
  const torch::Tensor g = g_in.to(torch::kDouble).contiguous();
  const double* p = g.data_ptr<double>();
  std::vector<Pose7> out(g.size(0));
  for (int64_t i = 0; i < g.size(0); ++i) {
    Pose7 pose;
    const double* r = p + i * 7;
    const double qn = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    for (int k = 0; k < 4; ++k) pose[k] = qn > 1e-12 ? r[k] / qn : (k == 3 ? 1.0 : 0.0);
    for (int k = 0; k < 3; ++k) pose[4 + k] = r[4 + k] * length_scale + centroid[k];
    out[i] = CanonicalizePose7(pose);
  }
  return out;
}

torch::Tensor NormalisePoses(const std::vector<Pose7>& poses, const Eigen::Vector3d& centroid,
                             double length_scale) {
  torch::Tensor g = torch::empty({static_cast<int64_t>(poses.size()), 7});
  float* p = g.data_ptr<float>();
  for (size_t i = 0; i < poses.size(); ++i) {
    const Pose7 c = CanonicalizePose7(poses[i]);
    for (int k = 0; k < 4; ++k) p[i * 7 + k] = static_cast<float>(c[k]);
    for (int k = 0; k < 3; ++k) {
      p[i * 7 + 4 + k] = static_cast<float>((c[4 + k] - centroid[k]) / length_scale);
    }
  }
  return g;
}

// --- samplers --------------------------------------------------------------------------------

std::vector<int> SamplerTimesteps(const net::Schedule& schedule, Sampler sampler, int steps) {
  std::vector<int> ts;
  if (sampler == Sampler::kDdpm) {
    for (int t = schedule.T; t >= 1; --t) ts.push_back(t);
    return ts;
  }
  if (sampler == Sampler::kFast) {
    // steps + 1 points from T to 1, evenly spaced in lambda = log(alpha/sigma) (DPM-Solver's
    // "logSNR" spacing): each t is the time index whose lambda is nearest. The denoiser is
    // evaluated at all but the last. Evenly spaced in t instead, the last evaluation of 10 steps
    // is at t = 101 (sigma 0.33, 3 cm of noise on translations) and a quickstart run's success
    // fell from 84.6 % (DDIM 50) to 63.2 %.
    const int s = std::max(1, steps <= 0 ? DefaultSamplerSteps(sampler) : steps);
    auto lambda = [&](int t) {
      return 0.5 * std::log(schedule.alpha_bar[t] / (1.0 - schedule.alpha_bar[t]));
    };
    const double first = lambda(schedule.T), last = lambda(1);
    for (int i = 0; i <= s; ++i) {
      const double target = first + (last - first) * i / s;
      int best = schedule.T;
      for (int t = schedule.T; t >= 1; --t) {
        if (std::abs(lambda(t) - target) < std::abs(lambda(best) - target)) best = t;
      }
      if (ts.empty() || best < ts.back()) ts.push_back(best);
    }
    if (ts.size() > 1) ts.pop_back();
    return ts;
  }
  const int s = std::max(1, std::min(steps <= 0 ? 50 : steps, schedule.T));
  for (int i = 0; i < s; ++i) {
    const int t =
        s == 1 ? schedule.T
               : static_cast<int>(std::lround(schedule.T - (schedule.T - 1.0) * i / (s - 1)));
    if (ts.empty() || t < ts.back()) ts.push_back(t);
  }
  return ts;
}

namespace {

constexpr double kTranslationClip = 6.0;  // normalised units (0.6 m at length_scale 0.1)

// One reverse step from g_t with predicted noise eps to the next time (ts[i + 1] or 0).
torch::Tensor ReverseStep(const net::Schedule& s, Sampler sampler, const std::vector<int>& ts,
                          size_t i, const torch::Tensor& g, const torch::Tensor& eps,
                          at::Generator& gen) {
  const int t = ts[i];
  if (sampler == Sampler::kDdpm) {
    const double c1 = 1.0 / std::sqrt(s.alpha[t]);
    const double c2 = s.beta[t] / std::sqrt(1.0 - s.alpha_bar[t]);
    torch::Tensor next = (g - eps * c2) * c1;
    if (t > 1) next = next + torch::randn(g.sizes(), gen) * std::sqrt(s.beta[t]);
    return next;
  }
  const double ab = s.alpha_bar[t];
  const double ab_prev = i + 1 < ts.size() ? s.alpha_bar[ts[i + 1]] : 1.0;
  // x0 is clipped to the data's range (unit quaternion components; translations within
  // kTranslationClip normalised units): at t = T, 1/sqrt(alpha_bar) ~ 158 amplifies any error
  // of an imperfect eps prediction into metres. eps is re-derived from the clipped x0.
  torch::Tensor x0 = (g - eps * std::sqrt(1.0 - ab)) / std::sqrt(ab);
  x0 = torch::cat({x0.narrow(1, 0, 4).clamp(-1.0, 1.0),
                   x0.narrow(1, 4, 3).clamp(-kTranslationClip, kTranslationClip)},
                  1);
  const torch::Tensor eps_clipped = (g - x0 * std::sqrt(ab)) / std::sqrt(1.0 - ab);
  return x0 * std::sqrt(ab_prev) + eps_clipped * std::sqrt(1.0 - ab_prev);
}

}  // namespace

torch::Tensor SamplePoses(const ModelImpl& model, const torch::Tensor& c, const torch::Tensor& text,
                          int n, Sampler sampler, int steps, double guidance, uint64_t seed) {
  if (sampler == Sampler::kFast) {
    return SamplePosesFused(model, c, text.reshape({1, -1}), n, sampler, steps, guidance,
                            {seed})[0];
  }
  torch::NoGradGuard no_grad;
  net::Network network = model.network;  // shallow handle copy (non-const access)
  net::DenoiserImpl& d = *network->denoiser;
  const bool guided = guidance != 0.0;
  const int64_t branches = guided ? 2 : 1;

  // Condition and (for guidance) the zero-vector null condition, computed once.
  torch::Tensor cb = c.reshape({1, -1}), tb = text.reshape({1, -1});
  if (guided) {
    cb = torch::cat({cb, torch::zeros_like(cb)});
    tb = torch::cat({tb, torch::zeros_like(tb)});
  }
  const net::DenoiserImpl::Context ctx = d.ContextFeatures(cb, tb);  // [branches, d_k]

  // Influence nets: first Linear on [ctx_k, g, tau_k] split into a per-branch constant, a g
  // part shared by both branches (one GEMM for all six nets) and a per-step tau part. Their
  // second Linears are fused into one block-diagonal GEMM. Columns: c1 t1 c2 t2 c3 t3.
  std::vector<torch::Tensor> w_g, constant, w_tau;
  std::array<int64_t, 3> offset{};
  int64_t width = 0;
  for (int k = 0; k < 3; ++k) {
    offset[k] = width;
    width += 2 * d.context_dims[k];
  }
  torch::Tensor w2 = torch::zeros({width, width});
  torch::Tensor b2 = torch::zeros({width});
  for (int k = 0; k < 3; ++k) {
    const int64_t dk = d.context_dims[k];
    const std::array<net::Mlp2, 2> nets = {d.cloud_influence[k], d.text_influence[k]};
    const std::array<torch::Tensor, 2> feats = {ctx.cloud[k], ctx.text[k]};
    for (int m = 0; m < 2; ++m) {
      const torch::Tensor w1 = nets[m]->l1->weight;  // [dk, 2dk+7]
      constant.push_back(feats[m].matmul(w1.slice(1, 0, dk).t()) + nets[m]->l1->bias);
      w_g.push_back(w1.slice(1, dk, dk + 7));
      w_tau.push_back(w1.slice(1, dk + 7, 2 * dk + 7));
      const int64_t o = offset[k] + m * dk;
      w2.slice(0, o, o + dk).slice(1, o, o + dk).copy_(nets[m]->l2->weight);
      b2.slice(0, o, o + dk).copy_(nets[m]->l2->bias);
    }
  }
  const torch::Tensor w_g_all = torch::cat(w_g, 0).t().contiguous();  // [7, width]
  const torch::Tensor w2_t = w2.t().contiguous();
  const torch::Tensor constant_all = torch::cat(constant, 1).unsqueeze(1);  // [br,1,width]

  // Time tables for every step taken.
  const std::vector<int> ts = SamplerTimesteps(model.schedule, sampler, steps);
  const int64_t S = static_cast<int64_t>(ts.size());
  torch::Tensor tau = torch::empty({S, 1});
  for (int64_t i = 0; i < S; ++i) tau[i][0] = ts[i] / double(model.schedule.T);
  const std::array<torch::Tensor, 3> time = d.TimeFeatures(tau);  // [S, d_k]
  std::vector<torch::Tensor> tau_parts;
  for (int k = 0; k < 3; ++k) {
    tau_parts.push_back(time[k].matmul(w_tau[2 * k].t()));
    tau_parts.push_back(time[k].matmul(w_tau[2 * k + 1].t()));
  }
  const torch::Tensor tau_part = torch::cat(tau_parts, 1);  // [S, width]
  std::array<torch::Tensor, 3> cloud_k, text_k;
  for (int k = 0; k < 3; ++k) {
    cloud_k[k] = ctx.cloud[k].unsqueeze(1);  // [br,1,dk]
    text_k[k] = ctx.text[k].unsqueeze(1);
  }

  at::Generator gen = MakeGenerator(seed);
  torch::Tensor g = torch::randn({n, 7}, gen);
  for (int64_t i = 0; i < S; ++i) {
    const torch::Tensor d1 = d.down[0]->forward(g);
    const torch::Tensor d2 = d.down[1]->forward(d1);
    const torch::Tensor d3 = d.down[2]->forward(d2);
    const torch::Tensor pre = g.matmul(w_g_all).unsqueeze(0) + (constant_all + tau_part[i]);
    const torch::Tensor masks = torch::gelu(pre).matmul(w2_t) + b2;  // [br,n,width]
    const std::array<torch::Tensor, 3> skips = {d2, d1, g};
    torch::Tensor x = d3.unsqueeze(0);
    for (int k = 0; k < 3; ++k) {
      const int64_t dk = d.context_dims[k];
      const torch::Tensor mc = masks.narrow(2, offset[k], dk);
      const torch::Tensor mt = masks.narrow(2, offset[k] + dk, dk);
      const torch::Tensor wc = torch::sigmoid(mc - mt);  // softmax over {cloud, text}
      const torch::Tensor u = text_k[k] + wc * (cloud_k[k] - text_k[k]);
      const torch::Tensor skip = skips[k].unsqueeze(0).expand({branches, n, skips[k].size(1)});
      x = d.up[k]->forward(torch::cat({x * u + time[k][i], skip}, 2));
    }
    const torch::Tensor eps = guided ? x[0] * (1.0 + guidance) - x[1] * guidance : x[0];
    g = ReverseStep(model.schedule, sampler, ts, i, g, eps, gen);
  }
  return g;
}

torch::Tensor SamplePosesReference(const ModelImpl& model, const torch::Tensor& c,
                                   const torch::Tensor& text, int n, Sampler sampler, int steps,
                                   double guidance, uint64_t seed) {
  torch::NoGradGuard no_grad;
  net::Network network = model.network;  // shallow handle copy (non-const access)
  net::DenoiserImpl& d = *network->denoiser;
  const bool guided = guidance != 0.0;
  const int64_t rows = guided ? 2 * n : n;
  const torch::Tensor cc = c.reshape({1, -1}).expand({rows, -1});
  const torch::Tensor tt = text.reshape({1, -1}).expand({rows, -1});
  torch::Tensor mask = torch::ones({rows, 1});
  if (guided) mask.slice(0, n, rows).zero_();
  const std::vector<int> ts = SamplerTimesteps(model.schedule, sampler, steps);
  at::Generator gen = MakeGenerator(seed);
  torch::Tensor g = torch::randn({n, 7}, gen);
  for (size_t i = 0; i < ts.size(); ++i) {
    const torch::Tensor tau = torch::full({rows, 1}, ts[i] / double(model.schedule.T));
    const torch::Tensor gg = guided ? torch::cat({g, g}) : g;
    const torch::Tensor e = d.forward(gg, cc, tt, mask, tau);
    const torch::Tensor eps =
        guided ? e.slice(0, 0, n) * (1.0 + guidance) - e.slice(0, n, rows) * guidance : e;
    g = ReverseStep(model.schedule, sampler, ts, i, g, eps, gen);
  }
  return g;
}

void SetNumThreads(int threads) {
  if (threads < 1) throw InputError("", "--threads", "expected >= 1");
  torch::set_num_threads(threads);
}

// --- Model -----------------------------------------------------------------------------------

Model::Model() = default;
Model::~Model() = default;

std::shared_ptr<Model> Model::FromImpl(std::unique_ptr<ModelImpl> impl) {
  std::shared_ptr<Model> model(new Model());
  model->impl_ = std::move(impl);
  model->impl_->network->eval();
  return model;
}

std::shared_ptr<Model> Model::Create(const ModelConfig& config_in,
                                     std::shared_ptr<const TextEncoder> encoder, uint64_t seed) {
  if (!encoder) throw InputError("", "text_encoder", "no text encoder given");
  ModelConfig config = config_in;
  config.text_dim = encoder->dim();
  torch::manual_seed(seed);
  auto impl = std::make_unique<ModelImpl>(config, std::move(encoder));
  net::InitWeights(*impl->network);
  return FromImpl(std::move(impl));
}

std::shared_ptr<Model> Model::Load(const std::string& path) {
  CheckpointContents contents = ReadCheckpoint(path);
  auto encoder = MakeTextEncoder(contents.encoder_id, path);
  if (encoder->dim() != contents.config.text_dim) {
    throw InputError(path, "text_encoder",
                     "encoder '" + contents.encoder_id + "' has width " +
                         std::to_string(encoder->dim()) + " but config.text_dim is " +
                         std::to_string(contents.config.text_dim));
  }
  auto impl = std::make_unique<ModelImpl>(contents.config, std::move(encoder));
  LoadModelTensors(*impl->network, contents.tensors, path);
  return FromImpl(std::move(impl));
}

void Model::Save(const std::string& path) const {
  CheckpointContents contents;
  contents.config = impl_->config;
  contents.encoder_id = impl_->encoder->id();
  contents.tensors = NamedModelTensors(*impl_->network);
  WriteCheckpoint(path, contents);
}

const ModelConfig& Model::config() const { return impl_->config; }
const TextEncoder& Model::encoder() const { return *impl_->encoder; }

bool Model::has_evaluator() const { return static_cast<bool>(impl_->network->evaluator); }

int64_t Model::NumParameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->network->parameters()) n += p.numel();
  return n;
}

Detection Model::Detect(const std::vector<Eigen::Vector3f>& points_O,
                        const std::vector<std::string>& texts, const DetectOptions& options) const {
  const auto start = Clock::now();
  torch::NoGradGuard no_grad;
  if (texts.empty()) throw InputError("", "--text", "expected at least one affordance text");
  if (options.num_poses < 0) throw InputError("", "--poses", "expected >= 0");
  if (options.steps < 0 || options.steps > impl_->config.diffusion_steps) {
    throw InputError("", "--steps",
                     "expected 1.." + std::to_string(impl_->config.diffusion_steps) +
                         " sampling steps (0: the sampler's default), got " +
                         std::to_string(options.steps));
  }
  if (options.select == Selection::kEvaluator) {
    if (!has_evaluator()) {
      throw InputError("", "--select",
                       "this checkpoint has no grasp evaluator (select 'raw', or use a checkpoint "
                       "trained with one)");
    }
    if (options.oversample < 1) throw InputError("", "--oversample", "expected >= 1");
    if (options.refine_steps < 0) throw InputError("", "--refine-steps", "expected >= 0");
    if (options.pool_steps < 0 || options.pool_steps > impl_->config.diffusion_steps) {
      throw InputError("", "--pool-steps",
                       "expected 1.." + std::to_string(impl_->config.diffusion_steps) +
                           " sampling steps (0: 60 % of --steps), got " +
                           std::to_string(options.pool_steps));
    }
    if (!std::isfinite(options.pool_guidance)) {
      throw InputError("", "--pool-guidance", "expected a finite number (< 0: --guidance)");
    }
  }
  Detection out;
  out.texts = texts;
  const int64_t m = static_cast<int64_t>(texts.size());

  auto t0 = Clock::now();
  std::vector<std::string> all = {"none"};
  all.insert(all.end(), texts.begin(), texts.end());
  const torch::Tensor emb = impl_->EncodeTexts(all);  // [1+m, Dt]
  out.timing.text = MsSince(t0);

  t0 = Clock::now();
  Eigen::Vector3d centroid;
  const torch::Tensor xyz = impl_->NormalisedCloud(points_O, &centroid);
  const net::PointNetOutput feats = impl_->network->backbone->forward(xyz, {0});
  out.timing.points = MsSince(t0);

  t0 = Clock::now();
  const int64_t N = xyz.size(1);
  const torch::Tensor logits =
      impl_->network->head->forward(feats.point_features.expand({m, N, -1}), emb.slice(0, 1, 1 + m),
                                    emb.slice(0, 0, 1).expand({m, -1}));  // [m,N,2]
  const torch::Tensor prob = torch::softmax(logits, -1).select(2, 1).contiguous();
  const torch::Tensor positive =
      (logits.select(2, 1) > logits.select(2, 0)).to(torch::kUInt8).contiguous();
  for (int64_t j = 0; j < m; ++j) {
    AffordanceMap map;
    map.text = texts[j];
    const float* p = prob[j].data_ptr<float>();
    const uint8_t* q = positive[j].data_ptr<uint8_t>();
    map.scores.assign(p, p + N);
    map.mask.assign(q, q + N);
    out.affordance.push_back(std::move(map));
  }
  out.timing.affordance = MsSince(t0);

  t0 = Clock::now();
  const bool evaluate = options.select == Selection::kEvaluator;
  const double raw_w = options.guidance < 0 ? impl_->config.guidance : options.guidance;
  // The evaluator selection draws oversample x as many, with its own steps and guidance; the raw
  // selection returns the draws.
  const double w = evaluate ? PoolSamplerGuidance(raw_w, options.pool_guidance) : raw_w;
  const int steps = evaluate ? PoolSamplerSteps(options.sampler, options.steps, options.pool_steps)
                             : options.steps;
  const int draws = evaluate ? options.num_poses * options.oversample : options.num_poses;
  std::vector<torch::Tensor> g(m);  // normalised draws per text
  if (options.sampler == Sampler::kFast && draws > 0) {
    std::vector<uint64_t> seeds;
    for (const std::string& text : texts)
      seeds.push_back(DeriveSeed(options.seed, {HashString(text)}));
    g = SamplePosesFused(*impl_, feats.global_feature[0], emb.slice(0, 1, 1 + m), draws,
                         options.sampler, steps, w, seeds);
  } else {
    for (int64_t j = 0; j < m; ++j) {
      g[j] = draws == 0
                 ? torch::empty({0, 7})
                 : SamplePoses(*impl_, feats.global_feature[0], emb[1 + j], draws, options.sampler,
                               steps, w, DeriveSeed(options.seed, {HashString(texts[j])}));
    }
  }
  out.timing.sampling = MsSince(t0);

  t0 = Clock::now();
  if (!evaluate) {
    for (const torch::Tensor& gj : g) {
      out.poses.push_back(DenormalisePoses(gj, centroid, impl_->config.length_scale));
    }
  } else {
    // All texts at once: the fused evaluator's per-cloud work is shared (evaluator.h).
    std::vector<SelectedPoses> all_selected =
        SelectWithEvaluatorFused(*impl_, xyz, feats.point_features, emb.slice(0, 1, 1 + m), g,
                                 centroid, points_O, options.num_poses, options);
    for (int64_t j = 0; j < m; ++j) {
      SelectedPoses& selected = all_selected[j];
      out.poses.push_back(std::move(selected.poses));
      out.pose_scores.push_back(std::move(selected.scores));
      out.pose_collides.push_back(std::move(selected.collides));
      out.candidates.push_back(static_cast<int>(g[j].size(0)));
      out.collision_dropped.push_back(selected.collision_dropped);
    }
  }
  out.timing.select = MsSince(t0);
  out.timing.total = MsSince(start);
  return out;
}

}  // namespace affordbench::engine
