// Training (joint affordance NLL + diffusion MSE, Adam) and evaluation.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "affordbench/core/error.h"
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "affordbench/metrics/affordance_metrics.h"
#include "affordbench/metrics/pose_metrics.h"
#include "affordbench/metrics/ranking_metrics.h"
#include "network.h"

namespace affordbench::engine {
namespace {

using Clock = std::chrono::steady_clock;

// One (object, affordance text) training pair, pre-normalised (centred, / length_scale).
struct Pair {
  size_t sample = 0;
  int text = 0;                 // index into the text table
  std::vector<float> xyz;       // (N x 3)
  std::vector<int64_t> labels;  // (N) 0/1
  std::vector<float> poses;     // (P x 7), qw >= 0, normalised translation
  int num_poses = 0;
};

// Adam with coupled L2 weight decay (torch.optim.Adam semantics), state kept here so that it
// can be checkpointed by name.
class Adam {
 public:
  Adam(std::vector<std::pair<std::string, torch::Tensor>> params, double lr, double wd,
       std::string prefix = "optim/")
      : params_(std::move(params)), lr_(lr), wd_(wd), prefix_(std::move(prefix)) {
    for (auto& [name, p] : params_) {
      m_.push_back(torch::zeros_like(p));
      v_.push_back(torch::zeros_like(p));
    }
  }
  void ZeroGrad() {
    for (auto& [name, p] : params_) {
      if (p.grad().defined()) p.mutable_grad().zero_();
    }
  }
  void Step() {
    torch::NoGradGuard no_grad;
    ++step_;
    const double bc1 = 1.0 - std::pow(kBeta1, step_), bc2 = 1.0 - std::pow(kBeta2, step_);
    for (size_t i = 0; i < params_.size(); ++i) {
      torch::Tensor& p = params_[i].second;
      if (!p.grad().defined()) continue;
      torch::Tensor g = p.grad();
      if (wd_ != 0) g = g + p * wd_;
      m_[i].mul_(kBeta1).add_(g, 1.0 - kBeta1);
      v_[i].mul_(kBeta2).addcmul_(g, g, 1.0 - kBeta2);
      const torch::Tensor denom = (v_[i] / bc2).sqrt_().add_(kEps);
      p.addcdiv_(m_[i], denom, -lr_ / bc1);
    }
  }
  void AppendState(std::vector<std::pair<std::string, torch::Tensor>>* out) const {
    for (size_t i = 0; i < params_.size(); ++i) {
      out->emplace_back(prefix_ + "m/" + params_[i].first, m_[i]);
      out->emplace_back(prefix_ + "v/" + params_[i].first, v_[i]);
    }
  }
  void LoadState(const std::vector<std::pair<std::string, torch::Tensor>>& tensors, int64_t step,
                 const std::string& path) {
    std::map<std::string, torch::Tensor> by_name(tensors.begin(), tensors.end());
    torch::NoGradGuard no_grad;
    for (size_t i = 0; i < params_.size(); ++i) {
      for (auto [kind, state] : {std::pair{"m/", &m_[i]}, std::pair{"v/", &v_[i]}}) {
        const std::string name = prefix_ + kind + params_[i].first;
        auto it = by_name.find(name);
        if (it == by_name.end() || it->second.sizes() != state->sizes()) {
          throw InputError(path, name,
                           "optimizer state missing or of the wrong shape; cannot --resume");
        }
        state->copy_(it->second);
      }
    }
    step_ = step;
  }
  int64_t step() const { return step_; }
  void set_lr(double lr) { lr_ = lr; }

 private:
  static constexpr double kBeta1 = 0.9, kBeta2 = 0.999, kEps = 1e-8;
  std::vector<std::pair<std::string, torch::Tensor>> params_;
  std::vector<torch::Tensor> m_, v_;
  double lr_, wd_;
  std::string prefix_;
  int64_t step_ = 0;
};

void SetBatchNormMomentum(torch::nn::Module& module, double momentum) {
  for (auto& m : module.modules()) {
    if (auto* bn = m->as<torch::nn::BatchNorm1d>()) bn->options.momentum(momentum);
  }
}

std::vector<Pair> MakePairs(const std::vector<DatasetSample>& samples, double length_scale,
                            std::map<std::string, int>* text_index,
                            std::vector<std::string>* texts) {
  std::vector<Pair> pairs;
  int64_t n_points = -1;
  for (size_t s = 0; s < samples.size(); ++s) {
    const DatasetSample& sample = samples[s];
    const auto& pts = sample.cloud.points;
    if (n_points < 0) n_points = static_cast<int64_t>(pts.size());
    if (static_cast<int64_t>(pts.size()) != n_points || pts.size() < 16) {
      throw InputError(sample.entry.cloud_file.empty() ? sample.entry.id : sample.entry.cloud_file,
                       "points",
                       "every training cloud must have the same number of points (>= 16); got " +
                           std::to_string(pts.size()) + " vs " + std::to_string(n_points));
    }
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& p : pts) centroid += p.cast<double>();
    centroid /= static_cast<double>(pts.size());
    std::vector<float> xyz(pts.size() * 3);
    for (size_t i = 0; i < pts.size(); ++i)
      for (int k = 0; k < 3; ++k)
        xyz[i * 3 + k] = static_cast<float>((pts[i][k] - centroid[k]) / length_scale);
    for (const AffordanceLabels& label : sample.cloud.affordances) {
      if (label.region.size() != pts.size()) {
        throw InputError(sample.entry.cloud_file, "labels." + label.text,
                         "label count differs from the point count");
      }
      Pair pair;
      pair.sample = s;
      auto [it, inserted] = text_index->emplace(label.text, static_cast<int>(texts->size()));
      if (inserted) texts->push_back(label.text);
      pair.text = it->second;
      pair.xyz = xyz;
      pair.labels.assign(label.region.begin(), label.region.end());
      auto poses = sample.poses.find(label.text);
      if (poses != sample.poses.end() && !poses->second.empty()) {
        const torch::Tensor g = NormalisePoses(poses->second, centroid, length_scale);
        pair.poses.assign(g.data_ptr<float>(), g.data_ptr<float>() + g.numel());
        pair.num_poses = static_cast<int>(poses->second.size());
      }
      pairs.push_back(std::move(pair));
    }
  }
  return pairs;
}

// Rotates normalised points and poses about z (through the centroid, i.e. the origin here).
void RotateZ(double angle, float* xyz, int64_t n_points, float* pose) {
  const float c = static_cast<float>(std::cos(angle)), s = static_cast<float>(std::sin(angle));
  if (xyz) {
    for (int64_t i = 0; i < n_points; ++i) {
      const float x = xyz[i * 3], y = xyz[i * 3 + 1];
      xyz[i * 3] = c * x - s * y;
      xyz[i * 3 + 1] = s * x + c * y;
    }
  }
  if (pose) {
    const float sz = static_cast<float>(std::sin(angle / 2)),
                cz = static_cast<float>(std::cos(angle / 2));
    const float x = pose[0], y = pose[1], z = pose[2], w = pose[3];
    float q[4] = {cz * x - sz * y, cz * y + sz * x, cz * z + sz * w, cz * w - sz * z};
    if (q[3] < 0)
      for (float& v : q) v = -v;
    for (int k = 0; k < 4; ++k) pose[k] = q[k];
    const float tx = pose[4], ty = pose[5];
    pose[4] = c * tx - s * ty;
    pose[5] = s * tx + c * ty;
  }
}

void Log(const TrainOptions& o, const std::string& line) {
  if (o.log) {
    o.log(line);
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
}

std::string Fmt(const char* format, double a, double b = 0, double c = 0, double d = 0,
                double e = 0, double f = 0) {
  char buf[512];
  std::snprintf(buf, sizeof(buf), format, a, b, c, d, e, f);
  return buf;
}

// Per-row diffusion draws: t ~ U{1..T} (as sqrt(alpha_bar_t), sqrt(1 - alpha_bar_t), t/T) and the
// classifier-free-guidance keep mask (0 with p_uncond), in that order from `rng`.
struct NoiseLevels {
  explicit NoiseLevels(int64_t n) : a(n), s(n), tau(n), mask(n) {}
  void Draw(int64_t r, Rng& rng, const net::Schedule& sched, double p_uncond) {
    const int t = 1 + static_cast<int>(rng.UniformInt(static_cast<uint64_t>(sched.T)));
    a[r] = static_cast<float>(std::sqrt(sched.alpha_bar[t]));
    s[r] = static_cast<float>(std::sqrt(1.0 - sched.alpha_bar[t]));
    tau[r] = static_cast<float>(t / double(sched.T));
    mask[r] = rng.Uniform() < p_uncond ? 0.0f : 1.0f;
  }
  std::vector<float> a, s, tau, mask;
};

// The denoiser's loss ||eps - eps_theta(a g + s eps, c, text, mask, tau)||^2 on rows g [R,7],
// eps ~ N(0, I) from a generator seeded with noise_seed.
torch::Tensor DiffusionLoss(net::DenoiserImpl& denoiser, const torch::Tensor& g,
                            const torch::Tensor& c, const torch::Tensor& text, NoiseLevels& noise,
                            uint64_t noise_seed) {
  const int64_t R = g.size(0);
  auto col = [R](std::vector<float>& v) {
    return torch::from_blob(v.data(), {R, 1}, torch::kFloat).clone();
  };
  at::Generator gen = at::detail::createCPUGenerator(noise_seed);
  const torch::Tensor eps = torch::randn({R, 7}, gen);
  const torch::Tensor g_t = col(noise.a) * g + col(noise.s) * eps;
  return torch::mse_loss(denoiser.forward(g_t, c, text, col(noise.mask), col(noise.tau)), eps);
}

// A metric as the training log and history show it: in percent (or as is), NaN when undefined
// (the history's JSON writes NaN as null).
double Percent(const std::optional<double>& v) { return v ? 100.0 * *v : std::nan(""); }
double Value(const std::optional<double>& v) { return v ? *v : std::nan(""); }

EvaluationMetrics Validate(const Model& model, const std::vector<DatasetSample>& val,
                           const TrainOptions& options) {
  EvaluateOptions eo;
  eo.num_poses = options.val_poses;
  eo.sampler = Sampler::kDdim;
  eo.steps = 20;
  eo.seed = options.seed;
  eo.progress = false;
  // The joint and pose stages do not change the evaluator; its stage validates it itself.
  eo.score_evaluator = false;
  return Evaluate(model, val, eo);
}

// Per sample, its training pairs in pairs' order (empty for a sample without labels); the
// first one's normalised cloud is the sample's.
std::vector<std::vector<const Pair*>> PairsBySample(size_t samples,
                                                    const std::vector<Pair>& pairs) {
  std::vector<std::vector<const Pair*>> out(samples);
  for (const Pair& p : pairs) out[p.sample].push_back(&p);
  return out;
}

// A normalised cloud (N x 3) rotated by 2 pi r / R about z, r = 0..R-1: [R,N,3].
torch::Tensor RotatedClouds(const std::vector<float>& xyz0, int R) {
  const int64_t N = static_cast<int64_t>(xyz0.size() / 3);
  torch::Tensor xyz = torch::empty({R, N, 3});
  for (int r = 0; r < R; ++r) {
    float* x = xyz.data_ptr<float>() + r * N * 3;
    std::copy(xyz0.begin(), xyz0.end(), x);
    if (r != 0) RotateZ(2.0 * M_PI * r / R, x, N, nullptr);
  }
  return xyz;
}

// Global features c [samples * R, C] of the frozen backbone (eval mode, FPS from point 0 as in
// Detect) for every training cloud rotated by 2 pi r / R about z, r = 0..R-1.
torch::Tensor CacheGlobalFeatures(ModelImpl& impl, const std::vector<DatasetSample>& samples,
                                  const std::vector<Pair>& pairs, int R, bool progress) {
  torch::NoGradGuard no_grad;
  impl.network->eval();
  const auto pairs_of = PairsBySample(samples.size(), pairs);
  const int64_t C = impl.config.sa3_mlp.back();
  torch::Tensor out = torch::zeros({static_cast<int64_t>(samples.size()) * R, C});
  ProgressBar bar("features", samples.size(), "clouds", progress);
  for (size_t s = 0; s < samples.size(); ++s) {
    if (!pairs_of[s].empty()) {
      const torch::Tensor xyz = RotatedClouds(pairs_of[s].front()->xyz, R);
      const std::vector<int64_t> starts(R, 0);
      out.slice(0, static_cast<int64_t>(s) * R, static_cast<int64_t>(s + 1) * R)
          .copy_(impl.network->backbone->forward(xyz, starts).global_feature);
    }
    bar.Advance();
  }
  bar.Finish();
  return out;
}

// Copies the backbone's and head's tensors (and with `denoiser` the denoiser's) from another
// checkpoint of the same shapes.
void InitFromCheckpoint(ModelImpl& impl, const std::string& path, bool denoiser) {
  const CheckpointContents contents = ReadCheckpoint(path);
  std::map<std::string, torch::Tensor> by_name(contents.tensors.begin(), contents.tensors.end());
  torch::NoGradGuard no_grad;
  for (auto& [name, tensor] : NamedModelTensors(*impl.network)) {
    if (name.rfind("backbone.", 0) != 0 && name.rfind("head.", 0) != 0 &&
        !(denoiser && name.rfind("denoiser.", 0) == 0))
      continue;
    auto it = by_name.find(name);
    if (it == by_name.end() || it->second.sizes() != tensor.sizes()) {
      throw InputError(path, name,
                       "missing or of another shape; --init-from needs the same "
                       "backbone, head (and with --init-denoiser denoiser) configuration");
    }
    tensor.copy_(it->second);
  }
}

// A training run: the model, its two optimizers, the training pairs and text table, and the
// progress a checkpoint stores, shared by the two stages Run() takes in turn (joint epochs of
// affordance + diffusion loss, then the denoiser alone on cached backbone features).
class Trainer {
 public:
  Trainer(const std::vector<DatasetSample>& train, const std::vector<DatasetSample>& val,
          const TrainOptions& options)
      : train_(train), val_(val), options_(options) {
    if (train.empty()) throw InputError("", "--data", "no training samples");
    if (options.batch < 1) throw InputError("", "--batch", "expected >= 1");
    if (options.epochs < 0) throw InputError("", "--epochs", "expected >= 0");
    CreateOrResumeModel();
    std::map<std::string, int> text_index;
    std::vector<std::string> texts;
    pairs_ = MakePairs(train, config_.length_scale, &text_index, &texts);
    text_names_ = texts;
    std::vector<std::string> table = texts;
    table.push_back("none");
    text_table_ = impl_->EncodeTexts(table);  // [K+1, Dt], frozen
    none_index_ = static_cast<int>(texts.size());
    n_points_ = static_cast<int64_t>(pairs_.front().labels.size());
    poses_per_pair_ = std::max(1, options.poses_per_pair);
    steps_per_epoch_ = (static_cast<int64_t>(pairs_.size()) + options.batch - 1) / options.batch;
    start_ = Clock::now();
  }

  TrainResult Run() {
    TrainResult result;
    result.model = model_;
    ProgressBar bar(
        "train",
        static_cast<uint64_t>(std::max(0, options_.epochs - epochs_done_)) * steps_per_epoch_,
        "steps", options_.progress);
    for (int epoch = epochs_done_ + 1; epoch <= options_.epochs; ++epoch) {
      bool out_of_time = false;
      result.epochs.push_back(RunEpoch(epoch, bar, &out_of_time));
      if (out_of_time && epoch != options_.epochs) {
        Log(options_,
            "time limit reached after epoch " + std::to_string(epoch) + "; resume with --resume");
        break;
      }
    }
    bar.Finish();
    impl_->network->eval();
    result.epochs_done = epochs_done_;
    // A time limit that has already passed still runs (and saves) one pose step.
    if (epochs_done_ >= options_.epochs && pose_steps_done_ < options_.pose_steps) {
      RunPoseStage(&result);
    }
    impl_->network->eval();
    if (impl_->network->evaluator && epochs_done_ >= options_.epochs &&
        pose_steps_done_ >= options_.pose_steps &&
        evaluator_steps_done_ < options_.evaluator_steps) {
      RunEvaluatorStage();
    }
    impl_->network->eval();
    result.pose_steps_done = pose_steps_done_;
    result.evaluator_steps_done = evaluator_steps_done_;
    return result;
  }

 private:
  // A fresh model (optionally with another checkpoint's backbone and head), or the one in
  // --out with its optimizer state and progress (--resume).
  void CreateOrResumeModel() {
    config_ = options_.config;
    // A fresh model has an evaluator only if this run trains it.
    if (options_.evaluator_steps <= 0) config_.evaluator.enabled = false;
    std::string encoder_id = options_.encoder_id;
    CheckpointContents resumed;
    const bool resuming =
        options_.resume && !options_.out_path.empty() && std::filesystem::exists(options_.out_path);
    if (resuming) {
      resumed = ReadCheckpoint(options_.out_path);
      if (resumed.training_state_json.empty()) {
        throw InputError(options_.out_path, "training_state",
                         "has no training state (a weights-only checkpoint); cannot --resume");
      }
      config_ = resumed.config;
      encoder_id = resumed.encoder_id;
    }
    if (!resuming && !options_.init_from.empty()) {
      // The network is the one being initialised from; only the evaluator is this run's.
      const EvaluatorConfig evaluator = config_.evaluator;
      const CheckpointContents init = ReadCheckpoint(options_.init_from);
      config_ = init.config;
      config_.evaluator = evaluator;
      encoder_id = init.encoder_id;
    }
    auto encoder = MakeTextEncoder(encoder_id, options_.out_path);
    model_ = Model::Create(config_, encoder, DeriveSeed(options_.seed, {1}));
    impl_ = &model_->impl();
    config_ = impl_->config;
    std::vector<std::pair<std::string, torch::Tensor>> params;
    for (const auto& item : impl_->network->named_parameters()) {
      // The evaluator has its own stage and optimizer, on the frozen backbone.
      if (item.key().rfind("evaluator.", 0) == 0) continue;
      params.emplace_back(item.key(), item.value());
    }
    adam_ = std::make_unique<Adam>(params, options_.lr, options_.weight_decay);
    if (impl_->network->evaluator) {
      std::vector<std::pair<std::string, torch::Tensor>> evaluator_params;
      for (const auto& item : impl_->network->evaluator->named_parameters()) {
        evaluator_params.emplace_back("evaluator." + item.key(), item.value());
      }
      evaluator_adam_ = std::make_unique<Adam>(evaluator_params, options_.evaluator_lr,
                                               options_.weight_decay, "optim_evaluator/");
    }
    std::vector<std::pair<std::string, torch::Tensor>> denoiser_params;
    for (const auto& item : impl_->network->denoiser->named_parameters()) {
      denoiser_params.emplace_back("denoiser." + item.key(), item.value());
    }
    pose_adam_ = std::make_unique<Adam>(denoiser_params, options_.pose_lr, options_.weight_decay,
                                        "optim_pose/");
    if (!resuming) {
      if (!options_.init_from.empty()) {
        InitFromCheckpoint(*impl_, options_.init_from, options_.init_denoiser);
      }
      return;
    }
    LoadModelTensors(*impl_->network, resumed.tensors, options_.out_path);
    const nlohmann::json state = nlohmann::json::parse(resumed.training_state_json);
    adam_->LoadState(resumed.tensors, state.at("adam_step").get<int64_t>(), options_.out_path);
    epochs_done_ = state.at("epochs_done").get<int>();
    pose_steps_done_ = state.value("pose_steps_done", 0);
    if (pose_steps_done_ > 0) {
      pose_adam_->LoadState(resumed.tensors, pose_steps_done_, options_.out_path);
    }
    evaluator_steps_done_ = state.value("evaluator_steps_done", 0);
    if (evaluator_steps_done_ > 0 && evaluator_adam_) {
      evaluator_adam_->LoadState(resumed.tensors, evaluator_steps_done_, options_.out_path);
    }
    history_ = state.value("history", nlohmann::json::array());
    Log(options_, "resuming " + options_.out_path + " after epoch " + std::to_string(epochs_done_));
  }

  void SaveCheckpoint() const {
    if (options_.out_path.empty()) return;
    CheckpointContents contents;
    contents.config = config_;
    contents.encoder_id = impl_->encoder->id();
    contents.tensors = NamedModelTensors(*impl_->network);
    adam_->AppendState(&contents.tensors);
    if (pose_steps_done_ > 0) pose_adam_->AppendState(&contents.tensors);
    if (evaluator_steps_done_ > 0) evaluator_adam_->AppendState(&contents.tensors);
    nlohmann::json state = {{"epochs_done", epochs_done_},
                            {"adam_step", adam_->step()},
                            {"pose_steps_done", pose_steps_done_},
                            {"evaluator_steps_done", evaluator_steps_done_},
                            {"seed", options_.seed},
                            {"batch", options_.batch},
                            {"poses_per_pair", poses_per_pair_},
                            {"history", history_}};
    contents.training_state_json = state.dump();
    WriteCheckpoint(options_.out_path, contents);
  }

  bool OutOfTime() const {
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    return options_.time_limit_s > 0 && elapsed >= options_.time_limit_s;
  }

  // One pass over the pairs in a seeded order (joint loss, Adam on every parameter), then
  // validation when due (also when the time limit has passed: the run stops after this epoch),
  // the history entry and the checkpoint.
  EpochStats RunEpoch(int epoch, ProgressBar& bar, bool* out_of_time) {
    const auto epoch_start = Clock::now();
    const int64_t N = n_points_;
    const int B = options_.batch, P = poses_per_pair_;
    impl_->network->train();
    SetBatchNormMomentum(*impl_->network, std::max(0.1 * std::pow(0.5, (epoch - 1) / 20), 0.01));
    Rng rng(DeriveSeed(options_.seed, {2, static_cast<uint64_t>(epoch)}));
    std::vector<size_t> order(pairs_.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.UniformInt(i)]);

    double sum_aff = 0, sum_pose = 0;
    int64_t n_aff = 0, n_pose = 0, seen = 0;
    for (int64_t step = 0; step < steps_per_epoch_; ++step) {
      const int64_t begin = step * B;
      const int64_t count = std::min<int64_t>(B, static_cast<int64_t>(pairs_.size()) - begin);
      torch::Tensor xyz = torch::empty({count, N, 3});
      torch::Tensor labels = torch::empty({count, N}, torch::kLong);
      std::vector<int64_t> fg(count), fps_start(count), row_pair;
      std::vector<float> g0;
      for (int64_t b = 0; b < count; ++b) {
        const Pair& pair = pairs_[order[begin + b]];
        float* x = xyz.data_ptr<float>() + b * N * 3;
        std::copy(pair.xyz.begin(), pair.xyz.end(), x);
        std::copy(pair.labels.begin(), pair.labels.end(), labels.data_ptr<int64_t>() + b * N);
        fg[b] = pair.text;
        fps_start[b] = static_cast<int64_t>(rng.UniformInt(static_cast<uint64_t>(N)));
        const double angle = options_.rotate_z ? rng.Uniform(0.0, 2.0 * M_PI) : 0.0;
        if (angle != 0.0) RotateZ(angle, x, N, nullptr);
        for (int k = 0; k < (pair.num_poses > 0 ? P : 0); ++k) {
          const size_t j = rng.UniformInt(static_cast<uint64_t>(pair.num_poses));
          float pose[7];
          std::copy(pair.poses.begin() + j * 7, pair.poses.begin() + j * 7 + 7, pose);
          if (angle != 0.0) RotateZ(angle, nullptr, 0, pose);
          g0.insert(g0.end(), pose, pose + 7);
          row_pair.push_back(b);
        }
      }
      const torch::Tensor fg_index = torch::tensor(fg, torch::kLong);
      const torch::Tensor text_fg = text_table_.index_select(0, fg_index);
      const torch::Tensor text_bg = text_table_[none_index_].unsqueeze(0).expand({count, -1});

      adam_->ZeroGrad();
      const net::PointNetOutput feats = impl_->network->backbone->forward(xyz, fps_start);
      const torch::Tensor logits =
          impl_->network->head->forward(feats.point_features, text_fg, text_bg);
      const torch::Tensor loss_aff =
          torch::nll_loss(torch::log_softmax(logits, -1).reshape({-1, 2}), labels.reshape({-1}));
      torch::Tensor loss = loss_aff;
      const int64_t R = static_cast<int64_t>(row_pair.size());
      if (R > 0) {
        const torch::Tensor rows = torch::tensor(row_pair, torch::kLong);
        const torch::Tensor g = torch::from_blob(g0.data(), {R, 7}, torch::kFloat).clone();
        NoiseLevels noise(R);
        for (int64_t r = 0; r < R; ++r) noise.Draw(r, rng, impl_->schedule, config_.p_uncond);
        const torch::Tensor loss_pose = DiffusionLoss(
            *impl_->network->denoiser, g, feats.global_feature.index_select(0, rows),
            text_fg.index_select(0, rows), noise,
            DeriveSeed(options_.seed,
                       {3, static_cast<uint64_t>(epoch), static_cast<uint64_t>(step)}));
        loss = loss + loss_pose;
        sum_pose += loss_pose.item<double>() * R;
        n_pose += R;
      }
      loss.backward();
      adam_->Step();
      sum_aff += loss_aff.item<double>() * count;
      n_aff += count;
      seen += count;
      bar.SetStatus(Fmt("epoch %.0f  aff %.4f  pose %.4f", epoch, sum_aff / n_aff,
                        n_pose ? sum_pose / n_pose : 0.0));
      bar.Advance();
    }
    EpochStats stats;
    stats.epoch = epoch;
    stats.loss_affordance = n_aff ? sum_aff / n_aff : 0;
    stats.loss_pose = n_pose ? sum_pose / n_pose : 0;
    stats.seconds = std::chrono::duration<double>(Clock::now() - epoch_start).count();
    stats.samples_per_s = stats.seconds > 0 ? seen / stats.seconds : 0;
    epochs_done_ = epoch;
    impl_->network->eval();
    nlohmann::json entry = {{"epoch", epoch},
                            {"loss_affordance", stats.loss_affordance},
                            {"loss_pose", stats.loss_pose},
                            {"seconds", stats.seconds}};
    *out_of_time = OutOfTime();
    if (!val_.empty() && options_.val_every > 0 &&
        (epoch % options_.val_every == 0 || epoch == options_.epochs || *out_of_time)) {
      const EvaluationMetrics m = Validate(*model_, val_, options_);
      entry["val"] = {{"acc", Percent(m.affordance.acc)},
                      {"macc", Percent(m.affordance.macc)},
                      {"miou_texts", Percent(m.affordance.miou_texts)},
                      {"mesm", Value(m.poses.mesm)},
                      {"mcr", Percent(m.poses.mcr)}};
      Log(options_, Fmt("epoch %.0f  loss aff %.4f pose %.4f  val acc %.1f miou %.1f", epoch,
                        stats.loss_affordance, stats.loss_pose, Percent(m.affordance.acc),
                        Percent(m.affordance.miou_texts)) +
                        Fmt(" mesm %.3f mcr %.1f (DDIM-20, %.0f poses)", Value(m.poses.mesm),
                            Percent(m.poses.mcr), options_.val_poses));
    }
    history_.push_back(entry);
    SaveCheckpoint();
    return stats;
  }

  // The denoiser alone (its own Adam, cosine-decayed rate) on cached global features of the
  // frozen backbone at `pose_rotations` azimuths; validation and a checkpoint every
  // `pose_val_every` steps.
  void RunPoseStage(TrainResult* result) {
    const auto stage_start = Clock::now();
    const int R = std::max(1, options_.pose_rotations);
    const torch::Tensor features =
        CacheGlobalFeatures(*impl_, train_, pairs_, R, options_.progress);
    std::vector<size_t> with_poses;
    for (size_t i = 0; i < pairs_.size(); ++i) {
      if (pairs_[i].num_poses > 0) with_poses.push_back(i);
    }
    if (with_poses.empty()) throw InputError("", "--data", "no training pair has GT poses");
    Log(options_, Fmt("pose stage: %.0f pairs with poses, %.0f azimuths, %.0f rows per step",
                      with_poses.size(), R, options_.pose_batch));
    ProgressBar pose_bar("pose", options_.pose_steps - pose_steps_done_, "steps",
                         options_.progress);
    const int64_t rows = std::max(1, options_.pose_batch);
    double window_loss = 0;
    int64_t window_n = 0;
    while (pose_steps_done_ < options_.pose_steps) {
      Rng rng(DeriveSeed(options_.seed, {4, static_cast<uint64_t>(pose_steps_done_)}));
      std::vector<int64_t> feature_row(rows), text_row(rows);
      std::vector<float> g0(rows * 7);
      NoiseLevels noise(rows);
      for (int64_t r = 0; r < rows; ++r) {
        const Pair& pair = pairs_[with_poses[rng.UniformInt(with_poses.size())]];
        const int azimuth = static_cast<int>(rng.UniformInt(static_cast<uint64_t>(R)));
        const size_t j = rng.UniformInt(static_cast<uint64_t>(pair.num_poses));
        float* pose = g0.data() + r * 7;
        std::copy(pair.poses.begin() + j * 7, pair.poses.begin() + j * 7 + 7, pose);
        if (azimuth != 0) RotateZ(2.0 * M_PI * azimuth / R, nullptr, 0, pose);
        feature_row[r] = static_cast<int64_t>(pair.sample) * R + azimuth;
        text_row[r] = pair.text;
        noise.Draw(r, rng, impl_->schedule, config_.p_uncond);
      }
      const torch::Tensor g = torch::from_blob(g0.data(), {rows, 7}, torch::kFloat).clone();
      const torch::Tensor c = features.index_select(0, torch::tensor(feature_row, torch::kLong));
      const torch::Tensor text = text_table_.index_select(0, torch::tensor(text_row, torch::kLong));
      pose_adam_->ZeroGrad();
      const torch::Tensor loss =
          DiffusionLoss(*impl_->network->denoiser, g, c, text, noise,
                        DeriveSeed(options_.seed, {5, static_cast<uint64_t>(pose_steps_done_)}));
      loss.backward();
      const double progress = double(pose_steps_done_) / options_.pose_steps;
      pose_adam_->set_lr(options_.pose_lr *
                         (0.01 + 0.99 * 0.5 * (1.0 + std::cos(M_PI * progress))));
      pose_adam_->Step();
      ++pose_steps_done_;
      window_loss += loss.item<double>();
      ++window_n;
      pose_bar.SetStatus(Fmt("loss %.4f", window_loss / window_n));
      pose_bar.Advance();
      const bool done = pose_steps_done_ == options_.pose_steps;
      const bool out_of_time = OutOfTime();
      if (pose_steps_done_ % std::max(1, options_.pose_val_every) == 0 || done || out_of_time) {
        impl_->network->eval();
        nlohmann::json entry = {{"pose_step", pose_steps_done_},
                                {"loss_pose", window_loss / window_n}};
        result->pose_stage_loss = window_loss / window_n;
        if (!val_.empty() && options_.val_every > 0) {
          const EvaluationMetrics m = Validate(*model_, val_, options_);
          entry["val"] = {{"mesm", Value(m.poses.mesm)}, {"mcr", Percent(m.poses.mcr)}};
          Log(options_,
              Fmt("pose step %.0f  loss %.4f  val mesm %.3f mcr %.1f (DDIM-20, %.0f poses)",
                  pose_steps_done_, window_loss / window_n, Value(m.poses.mesm),
                  Percent(m.poses.mcr), options_.val_poses));
        }
        history_.push_back(entry);
        window_loss = 0;
        window_n = 0;
        SaveCheckpoint();
        if (out_of_time && !done) {
          Log(options_, "time limit reached after pose step " + std::to_string(pose_steps_done_) +
                            "; resume with --resume");
          break;
        }
      }
    }
    pose_bar.Finish();
    result->pose_stage_seconds = std::chrono::duration<double>(Clock::now() - stage_start).count();
  }

  // The evaluator alone (its own Adam, cosine-decayed rate, BCE on logits) on point features of
  // the frozen backbone cached at `evaluator_rotations` azimuths; rows are (text, candidate) of
  // the dataset's candidates, failures included, labelled 1 iff the candidate is a verified pose
  // of the text. Validation (AP on the val split's candidates) and a checkpoint every
  // `evaluator_val_every` steps.
  void RunEvaluatorStage() {
    torch::NoGradGuard outer_no_grad;
    const int R = std::max(1, options_.evaluator_rotations);
    // Per training sample with candidates: its labelled texts (indices into the text table) and
    // per text the candidate labels; the normalised candidate poses.
    struct EvalObject {
      size_t sample = 0;
      std::vector<int> texts;
      std::vector<std::vector<uint8_t>> labels;  // per text, per candidate
      std::vector<float> poses;                  // (C x 7) normalised
      int64_t candidates = 0;
    };
    std::vector<EvalObject> objects;
    const auto pairs_of = PairsBySample(train_.size(), pairs_);
    long rows_total = 0, positives_total = 0;
    for (size_t si = 0; si < train_.size(); ++si) {
      const DatasetSample& sample = train_[si];
      if (pairs_of[si].empty() || sample.candidate_poses.empty()) continue;
      EvalObject o;
      o.sample = si;
      o.candidates = static_cast<int64_t>(sample.candidate_poses.size());
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
      for (const auto& q : sample.cloud.points) centroid += q.cast<double>();
      centroid /= static_cast<double>(sample.cloud.points.size());
      const torch::Tensor g =
          NormalisePoses(sample.candidate_poses, centroid, config_.length_scale);
      o.poses.assign(g.data_ptr<float>(), g.data_ptr<float>() + g.numel());
      for (const Pair* p : pairs_of[si]) {
        o.texts.push_back(p->text);
        std::vector<uint8_t> label(o.candidates, 0);
        const auto served = sample.candidate_served.find(text_names_[p->text]);
        if (served != sample.candidate_served.end()) {
          for (int i : served->second) label[i] = 1;
        }
        for (uint8_t l : label) positives_total += l;
        rows_total += o.candidates;
        o.labels.push_back(std::move(label));
      }
      objects.push_back(std::move(o));
    }
    if (objects.empty()) {
      throw InputError("", "--data",
                       "no training object has candidates (the evaluator stage needs the grasps "
                       "files' candidates)");
    }
    Log(options_,
        Fmt("evaluator stage: %.0f objects, %.0f (text, candidate) rows, %.1f %% "
            "positive, %.0f azimuths",
            objects.size(), rows_total, 100.0 * positives_total / std::max(1L, rows_total), R));
    // Point features F of the frozen backbone per (object, azimuth), and the rotated clouds.
    impl_->network->eval();
    const int64_t N = n_points_, D = config_.point_feature_dim;
    const int64_t n_cached = static_cast<int64_t>(objects.size()) * R;
    torch::Tensor cached_xyz = torch::empty({n_cached, N, 3});
    torch::Tensor cached_features = torch::empty({n_cached, N, D});
    {
      ProgressBar bar("features", objects.size(), "clouds", options_.progress);
      for (size_t k = 0; k < objects.size(); ++k) {
        cached_xyz.slice(0, k * R, (k + 1) * R)
            .copy_(RotatedClouds(pairs_of[objects[k].sample].front()->xyz, R));
        const std::vector<int64_t> starts(R, 0);
        cached_features.slice(0, k * R, (k + 1) * R)
            .copy_(
                impl_->network->backbone->forward(cached_xyz.slice(0, k * R, (k + 1) * R), starts)
                    .point_features);
        bar.Advance();
      }
      bar.Finish();
    }
    net::GraspEvaluatorImpl& evaluator = *impl_->network->evaluator;
    const int B = std::max(1, options_.evaluator_objects);
    const int64_t rows = std::max(1, options_.evaluator_rows);
    ProgressBar bar("evaluator", options_.evaluator_steps - evaluator_steps_done_, "steps",
                    options_.progress);
    double window_loss = 0;
    int64_t window_n = 0;
    while (evaluator_steps_done_ < options_.evaluator_steps) {
      Rng rng(DeriveSeed(options_.seed, {6, static_cast<uint64_t>(evaluator_steps_done_)}));
      std::vector<int64_t> cache_row(B), text_row(B * rows);
      std::vector<float> g0(B * rows * 7), target(B * rows);
      for (int b = 0; b < B; ++b) {
        const EvalObject& o = objects[rng.UniformInt(objects.size())];
        const int azimuth = static_cast<int>(rng.UniformInt(static_cast<uint64_t>(R)));
        const size_t k = &o - objects.data();
        cache_row[b] = static_cast<int64_t>(k) * R + azimuth;
        for (int64_t r = 0; r < rows; ++r) {
          const size_t t = rng.UniformInt(o.texts.size());
          const size_t c = rng.UniformInt(static_cast<uint64_t>(o.candidates));
          float* pose = g0.data() + (b * rows + r) * 7;
          std::copy(o.poses.begin() + c * 7, o.poses.begin() + c * 7 + 7, pose);
          if (azimuth != 0) RotateZ(2.0 * M_PI * azimuth / R, nullptr, 0, pose);
          text_row[b * rows + r] = o.texts[t];
          target[b * rows + r] = o.labels[t][c];
        }
      }
      const torch::Tensor index = torch::tensor(cache_row, torch::kLong);
      const torch::Tensor xyz = cached_xyz.index_select(0, index);
      const torch::Tensor features = cached_features.index_select(0, index);
      const torch::Tensor g = torch::from_blob(g0.data(), {B, rows, 7}, torch::kFloat).clone();
      const torch::Tensor text =
          text_table_.index_select(0, torch::tensor(text_row, torch::kLong)).view({B, rows, -1});
      const torch::Tensor y = torch::from_blob(target.data(), {B, rows}, torch::kFloat).clone();
      double loss_value = 0;
      {
        torch::AutoGradMode enable(true);
        evaluator.train();
        evaluator_adam_->ZeroGrad();
        const torch::Tensor logits =
            evaluator.forward(xyz, evaluator.ProjectFeatures(features), g, text);
        const torch::Tensor loss = torch::binary_cross_entropy_with_logits(logits, y);
        loss.backward();
        loss_value = loss.item<double>();
      }
      const double progress = double(evaluator_steps_done_) / options_.evaluator_steps;
      evaluator_adam_->set_lr(options_.evaluator_lr *
                              (0.01 + 0.99 * 0.5 * (1.0 + std::cos(M_PI * progress))));
      evaluator_adam_->Step();
      ++evaluator_steps_done_;
      window_loss += loss_value;
      ++window_n;
      bar.SetStatus(Fmt("bce %.4f", window_loss / window_n));
      bar.Advance();
      const bool done = evaluator_steps_done_ == options_.evaluator_steps;
      const bool out_of_time = OutOfTime();
      if (evaluator_steps_done_ % std::max(1, options_.evaluator_val_every) == 0 || done ||
          out_of_time) {
        impl_->network->eval();
        nlohmann::json entry = {{"evaluator_step", evaluator_steps_done_},
                                {"loss_evaluator", window_loss / window_n}};
        if (!val_.empty()) {
          const EvaluatorMetrics m = EvaluateGraspEvaluator(*model_, val_);
          entry["val"] = {{"evaluator_ap", 100.0 * m.average_precision},
                          {"evaluator_accuracy", 100.0 * m.accuracy},
                          {"evaluator_base_rate", 100.0 * m.base_rate}};
          Log(options_, Fmt("evaluator step %.0f  bce %.4f  val AP %.1f %% (base rate %.1f %%), "
                            "accuracy %.1f %%",
                            evaluator_steps_done_, window_loss / window_n,
                            100.0 * m.average_precision, 100.0 * m.base_rate, 100.0 * m.accuracy));
        }
        history_.push_back(entry);
        window_loss = 0;
        window_n = 0;
        SaveCheckpoint();
        if (out_of_time && !done) {
          Log(options_, "time limit reached after evaluator step " +
                            std::to_string(evaluator_steps_done_) + "; resume with --resume");
          break;
        }
      }
    }
    bar.Finish();
    impl_->network->eval();
  }

  const std::vector<DatasetSample>& train_;
  const std::vector<DatasetSample>& val_;
  const TrainOptions& options_;
  ModelConfig config_;
  std::shared_ptr<Model> model_;
  ModelImpl* impl_ = nullptr;
  std::unique_ptr<Adam> adam_, pose_adam_, evaluator_adam_;
  int epochs_done_ = 0, pose_steps_done_ = 0, evaluator_steps_done_ = 0;
  std::vector<std::string> text_names_;  // the text table's texts (without "none")
  nlohmann::json history_ = nlohmann::json::array();
  std::vector<Pair> pairs_;
  torch::Tensor text_table_;  // the pairs' texts, then "none"
  int none_index_ = 0;
  int64_t n_points_ = 0;
  int poses_per_pair_ = 1;
  int64_t steps_per_epoch_ = 0;
  Clock::time_point start_;
};

}  // namespace

TrainResult Train(const std::vector<DatasetSample>& train, const std::vector<DatasetSample>& val,
                  const TrainOptions& options) {
  return Trainer(train, val, options).Run();
}

EvaluationMetrics Evaluate(const Model& model, const std::vector<DatasetSample>& samples,
                           const EvaluateOptions& options) {
  std::vector<metrics::MaskPair> masks;
  std::vector<metrics::PosePair> poses;
  ProgressBar bar("evaluate", samples.size(), "objects", options.progress);
  for (size_t s = 0; s < samples.size(); ++s) {
    const DatasetSample& sample = samples[s];
    std::vector<std::string> texts;
    for (const auto& label : sample.cloud.affordances) texts.push_back(label.text);
    if (texts.empty()) {
      bar.Advance();
      continue;
    }
    DetectOptions d;
    d.num_poses = options.num_poses;
    d.sampler = options.sampler;
    d.steps = options.steps;
    d.guidance = options.guidance;
    d.seed = DeriveSeed(options.seed, {HashString(sample.entry.id)});
    Detection det = model.Detect(sample.cloud.points, texts, d);
    for (size_t j = 0; j < texts.size(); ++j) {
      masks.push_back(
          {texts[j], std::move(det.affordance[j].mask), sample.cloud.affordances[j].region});
      auto gt = sample.poses.find(texts[j]);
      if (gt != sample.poses.end()) {
        poses.push_back({sample.entry.id, texts[j], gt->second, std::move(det.poses[j])});
      }
    }
    bar.Advance();
  }
  bar.Finish();
  EvaluationMetrics m;
  m.affordance = metrics::ComputeAffordanceMetrics(masks);
  m.poses = metrics::ComputePoseMetrics(poses);
  if (options.score_evaluator) m.evaluator = EvaluateGraspEvaluator(model, samples);
  return m;
}

EvaluatorMetrics EvaluateGraspEvaluator(const Model& model,
                                        const std::vector<DatasetSample>& samples) {
  EvaluatorMetrics out;
  if (!model.has_evaluator()) return out;
  ModelImpl& impl = model.impl();
  torch::NoGradGuard no_grad;
  std::vector<float> scores;
  std::vector<uint8_t> labels;
  for (const DatasetSample& sample : samples) {
    if (sample.candidate_poses.empty() || sample.cloud.affordances.empty()) continue;
    std::vector<std::string> texts;
    for (const auto& label : sample.cloud.affordances) texts.push_back(label.text);
    Eigen::Vector3d centroid;
    const torch::Tensor xyz = impl.NormalisedCloud(sample.cloud.points, &centroid);
    const net::PointNetOutput feats = impl.network->backbone->forward(xyz, {0});
    const torch::Tensor fp = impl.network->evaluator->ProjectFeatures(feats.point_features);
    const torch::Tensor g =
        NormalisePoses(sample.candidate_poses, centroid, impl.config.length_scale);
    const int64_t C = g.size(0);
    const torch::Tensor emb = impl.EncodeTexts(texts);
    for (size_t j = 0; j < texts.size(); ++j) {
      const torch::Tensor s =
          torch::sigmoid(impl.network->evaluator->forward(
                             xyz, fp, g.unsqueeze(0),
                             emb[static_cast<int64_t>(j)].view({1, 1, -1}).expand({1, C, -1})))
              .contiguous();
      std::vector<uint8_t> label(C, 0);
      const auto served = sample.candidate_served.find(texts[j]);
      if (served != sample.candidate_served.end()) {
        for (int i : served->second) label[i] = 1;
      }
      scores.insert(scores.end(), s.data_ptr<float>(), s.data_ptr<float>() + C);
      labels.insert(labels.end(), label.begin(), label.end());
    }
  }
  if (scores.empty()) return out;
  out.available = true;
  out.rows = static_cast<long>(scores.size());
  for (uint8_t l : labels) out.positives += l;
  out.accuracy = metrics::ThresholdAccuracy(scores, labels, 0.5f);
  out.average_precision = metrics::AveragePrecision(scores, labels);
  out.base_rate = static_cast<double>(out.positives) / static_cast<double>(out.rows);
  return out;
}

}  // namespace affordbench::engine
