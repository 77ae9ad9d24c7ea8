// Module-level specs of the engine internals: geometry ops, shapes, gradients, samplers.
#include "../../engine/src/network.h"

#include <gtest/gtest.h>

#include "../../engine/src/fused_denoiser.h"
#include "affordbench/core/error.h"
#include "engine_fixtures.h"

namespace affordbench::engine {
namespace {

ModelConfig TestConfig(int text_dim) {
  ModelConfig c = TinyConfig();
  c.text_dim = text_dim;
  c.diffusion_steps = 50;  // keeps DDPM tests fast; the schedule maths is the same
  return c;
}

std::shared_ptr<const TextEncoder> Encoder() {
  static auto encoder = MakeWordNetTextEncoder(256);
  return encoder;
}

TEST(EngineGeometry, FarthestPointSamplingSpreadsOutFromTheStart) {
  // Four points on a line: starting at 0 the farthest is 3, then the middle ones.
  torch::Tensor xyz =
      torch::tensor({0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 2.f, 0.f, 0.f, 10.f, 0.f, 0.f}).view({1, 4, 3});
  const torch::Tensor idx = net::FarthestPointSample(xyz, 3, {0});
  EXPECT_EQ(idx[0][0].item<int64_t>(), 0);
  EXPECT_EQ(idx[0][1].item<int64_t>(), 3);
  EXPECT_EQ(idx[0][2].item<int64_t>(), 2);
}

TEST(EngineGeometry, BallQueryKeepsIndexOrderAndPadsWithTheFirstFound) {
  torch::Tensor xyz =
      torch::tensor({5.f, 0.f, 0.f, 0.3f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.1f, 0.f, 0.f}).view({1, 4, 3});
  torch::Tensor centre = torch::zeros({1, 1, 3});
  const torch::Tensor idx = net::BallQuery(xyz, centre, 0.5f, 4);
  ASSERT_EQ(idx.sizes(), (std::vector<int64_t>{1, 1, 4}));
  // Points 1, 2, 3 are inside (index order, not distance order); slot 4 repeats index 1.
  EXPECT_EQ(idx[0][0][0].item<int64_t>(), 1);
  EXPECT_EQ(idx[0][0][1].item<int64_t>(), 2);
  EXPECT_EQ(idx[0][0][2].item<int64_t>(), 3);
  EXPECT_EQ(idx[0][0][3].item<int64_t>(), 1);
}

TEST(EngineGeometry, ThreeNearestWeightsAreInverseSquaredDistanceAndSumToOne) {
  torch::Tensor source =
      torch::tensor({1.f, 0.f, 0.f, 2.f, 0.f, 0.f, 4.f, 0.f, 0.f, 9.f, 0.f, 0.f}).view({1, 4, 3});
  torch::Tensor target = torch::zeros({1, 1, 3});
  torch::Tensor idx, w;
  net::ThreeNearest(target, source, &idx, &w);
  EXPECT_EQ(idx[0][0][0].item<int64_t>(), 0);
  EXPECT_EQ(idx[0][0][2].item<int64_t>(), 2);
  const double w0 = 1.0, w1 = 1.0 / 4, w2 = 1.0 / 16, sum = w0 + w1 + w2;
  EXPECT_NEAR(w[0][0][0].item<float>(), w0 / sum, 1e-5);
  EXPECT_NEAR(w[0][0][1].item<float>(), w1 / sum, 1e-5);
  EXPECT_NEAR(w.sum().item<float>(), 1.0, 1e-5);
}

TEST(EngineNetwork, TensorShapesThroughEveryModule) {
  const ModelConfig config = TestConfig(256);
  net::Network network(config);
  const int64_t B = 2, N = 128;
  const torch::Tensor xyz = torch::randn({B, N, 3});
  auto [xyz1, f1] = network->backbone->sa1->forward(xyz, xyz, {0, 5});
  EXPECT_EQ(xyz1.sizes(), (std::vector<int64_t>{B, 32, 3}));
  EXPECT_EQ(f1.sizes(), (std::vector<int64_t>{B, 32, 16 + 16}));
  auto [xyz2, f2] = network->backbone->sa2->forward(xyz1, f1, {});
  EXPECT_EQ(f2.sizes(), (std::vector<int64_t>{B, 8, 32}));
  const net::PointNetOutput out = network->backbone->forward(xyz, {0, 5});
  EXPECT_EQ(out.point_features.sizes(), (std::vector<int64_t>{B, N, 32}));
  EXPECT_EQ(out.global_feature.sizes(), (std::vector<int64_t>{B, 64}));
  const torch::Tensor text = torch::randn({B, 256});
  ASSERT_TRUE(network->head->projection);  // 256 != 32: projected
  const torch::Tensor logits = network->head->forward(out.point_features, text, text * 0.5);
  EXPECT_EQ(logits.sizes(), (std::vector<int64_t>{B, N, 2}));
  const int64_t R = 5;
  const auto ctx =
      network->denoiser->ContextFeatures(torch::randn({R, 64}), torch::randn({R, 256}));
  const auto time = network->denoiser->TimeFeatures(torch::rand({R, 1}));
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(ctx.cloud[k].sizes(), (std::vector<int64_t>{R, network->denoiser->context_dims[k]}));
    EXPECT_EQ(ctx.text[k].sizes(), (std::vector<int64_t>{R, network->denoiser->context_dims[k]}));
    EXPECT_EQ(time[k].sizes(), (std::vector<int64_t>{R, network->denoiser->context_dims[k]}));
  }
  const torch::Tensor eps = network->denoiser->Epsilon(torch::randn({R, 7}), ctx, time);
  EXPECT_EQ(eps.sizes(), (std::vector<int64_t>{R, 7}));
  EXPECT_NEAR(network->head->eta.item<float>(), 2.65926, 1e-5);
}

TEST(EngineNetwork, PaperConfigHasTheOfficialPointNetParameterCount) {
  ModelConfig c = PaperConfig();
  c.text_dim = 512;  // CLIP's width: no projection, as the official model
  net::Network network(c);
  int64_t backbone = 0, denoiser = 0;
  for (const auto& p : network->backbone->parameters()) backbone += p.numel();
  for (const auto& p : network->denoiser->parameters()) denoiser += p.numel();
  EXPECT_EQ(backbone, 1782764);  // the official PointNet++ (docs/3dapnet.md, "Network")
  EXPECT_EQ(denoiser, 769356);   // the official denoiser (docs/3dapnet.md, "Network")
  EXPECT_FALSE(network->head->projection);
}

TEST(EngineNetwork, GradientsReachPointNetFromBothLosses) {
  const ModelConfig config = TestConfig(256);
  net::Network network(config);
  network->train();
  const torch::Tensor xyz = torch::randn({2, 96, 3});
  const torch::Tensor first_sa = network->backbone->sa1->mlps[0]->linear[0]->weight;
  const torch::Tensor text = torch::randn({2, 256});

  auto out = network->backbone->forward(xyz, {0, 1});
  const torch::Tensor labels = (xyz.select(2, 2) > 0).to(torch::kLong);
  torch::nll_loss(torch::log_softmax(network->head->forward(out.point_features, text, -text), -1)
                      .reshape({-1, 2}),
                  labels.reshape({-1}))
      .backward();
  ASSERT_TRUE(first_sa.grad().defined());
  EXPECT_GT(first_sa.grad().abs().sum().item<double>(), 0.0);

  first_sa.mutable_grad().zero_();
  out = network->backbone->forward(xyz, {0, 1});
  const torch::Tensor g = torch::randn({2, 7});
  const torch::Tensor eps = network->denoiser->forward(g, out.global_feature, text,
                                                       torch::ones({2, 1}), torch::rand({2, 1}));
  torch::mse_loss(eps, torch::randn({2, 7})).backward();
  EXPECT_GT(first_sa.grad().abs().sum().item<double>(), 0.0);
}

TEST(EngineDiffusion, ScheduleIsLinearInBetaAndIndexedFromOne) {
  ModelConfig c = PaperConfig();
  const net::Schedule s(c);
  EXPECT_NEAR(s.beta[1], 1e-4, 1e-12);
  EXPECT_NEAR(s.beta[1000], 0.02, 1e-12);
  EXPECT_NEAR(s.alpha_bar[1], 0.9999, 1e-12);
  EXPECT_NEAR(s.alpha_bar[1000], 4.04e-5, 0.05e-5);
  const auto ddim = SamplerTimesteps(s, Sampler::kDdim, 50);
  EXPECT_EQ(ddim.size(), 50u);
  EXPECT_EQ(ddim.front(), 1000);
  EXPECT_EQ(ddim.back(), 1);
  EXPECT_EQ(SamplerTimesteps(s, Sampler::kDdpm, 0).size(), 1000u);
}

class EngineSampler : public ::testing::Test {
 protected:
  void SetUp() override {
    model_ = Model::Create(TestConfig(256), Encoder(), 7);
    c_ = torch::randn({64});
    text_ = model_->impl().EncodeTexts({"grasp"})[0];
  }
  std::shared_ptr<Model> model_;
  torch::Tensor c_, text_;
};

TEST_F(EngineSampler, FastPathEqualsTheStraightforwardSamplerForBothSamplers) {
  for (Sampler s : {Sampler::kDdpm, Sampler::kDdim}) {
    const torch::Tensor fast = SamplePoses(model_->impl(), c_, text_, 20, s, 10, 0.2, 3);
    const torch::Tensor ref = SamplePosesReference(model_->impl(), c_, text_, 20, s, 10, 0.2, 3);
    EXPECT_LT((fast - ref).abs().max().item<double>(), 1e-4);
  }
}

TEST_F(EngineSampler, GuidanceZeroEqualsTheConditionalModel) {
  // w = 0: (1+w) eps_cond - w eps_uncond is eps_cond; compare with a conditional-only run.
  const torch::Tensor fast = SamplePoses(model_->impl(), c_, text_, 16, Sampler::kDdim, 10, 0.0, 9);
  const torch::Tensor cond =
      SamplePosesReference(model_->impl(), c_, text_, 16, Sampler::kDdim, 10, 0.0, 9);
  EXPECT_LT((fast - cond).abs().max().item<double>(), 1e-5);
  const torch::Tensor guided =
      SamplePoses(model_->impl(), c_, text_, 16, Sampler::kDdim, 10, 2.0, 9);
  EXPECT_GT((fast - guided).abs().max().item<double>(), 1e-4);
}

TEST_F(EngineSampler, SameSeedGivesSamePosesAndOtherSeedsDiffer) {
  const auto cloud = testing::MakeBoxSample(0, 128, 1).cloud.points;
  DetectOptions o;
  o.num_poses = 32;
  o.seed = 11;
  const Detection a = model_->Detect(cloud, {"grasp"}, o);
  const Detection b = model_->Detect(cloud, {"grasp"}, o);
  o.seed = 12;
  const Detection c = model_->Detect(cloud, {"grasp"}, o);
  ASSERT_EQ(a.poses[0].size(), 32u);
  EXPECT_EQ(a.poses[0], b.poses[0]);
  EXPECT_NE(a.poses[0], c.poses[0]);
  EXPECT_EQ(a.affordance[0].mask, b.affordance[0].mask);
}

TEST_F(EngineSampler, SampledQuaternionsAreUnitWithNonNegativeW) {
  const auto cloud = testing::MakeBoxSample(1, 128, 1).cloud.points;
  DetectOptions o;
  o.num_poses = 64;
  o.sampler = Sampler::kDdim;
  o.steps = 8;
  const Detection d = model_->Detect(cloud, {"grasp", "wrap grasp"}, o);
  ASSERT_EQ(d.poses.size(), 2u);
  for (const auto& poses : d.poses) {
    for (const Pose7& p : poses) {
      EXPECT_NEAR(std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]), 1.0, 1e-9);
      EXPECT_GE(p[3], 0.0);
    }
  }
  EXPECT_EQ(d.affordance[0].scores.size(), 128u);
}

// --- the fused path (fast_sampler.cpp, fused_denoiser.h) ------------------------------------

// A small random model: the tiny config with a given U-Net width, every denoiser weight and bias
// perturbed so that no term is zero.
std::shared_ptr<Model> RandomDenoiserModel(std::vector<int> widths, uint64_t seed) {
  ModelConfig c = TestConfig(256);
  c.denoiser_widths = std::move(widths);
  auto model = Model::Create(c, Encoder(), seed);
  torch::NoGradGuard no_grad;
  torch::manual_seed(seed + 1);
  for (auto& p : model->impl().network->denoiser->parameters()) {
    p.add_(torch::randn_like(p) * 0.3);
  }
  return model;
}

TEST(EngineFused, DenoiserOutputEqualsLibTorchForBothBranchesAndBothKernelSets) {
  for (const auto& [widths, generic] :
       {std::pair{std::vector<int>{6, 4, 2}, false}, std::pair{std::vector<int>{24, 12, 8}, false},
        std::pair{std::vector<int>{24, 12, 8}, true}}) {
    fused::ForceGenericKernels(generic);
    const auto model = RandomDenoiserModel(widths, 5);
    torch::manual_seed(3);
    const torch::Tensor c = torch::randn({64});
    const torch::Tensor text = model->impl().EncodeTexts({"grasp"})[0];
    const int64_t R = 100;  // two chunks, the second partial
    const torch::Tensor g = torch::randn({R, 7}) * 1.5;
    for (int t : {1, 17, 50}) {  // TestConfig's T = 50
      const torch::Tensor fused = FusedEpsilon(model->impl(), c, text, g, t, 0.2);
      ASSERT_EQ(fused.sizes(), (std::vector<int64_t>{2, R, 7}));
      torch::NoGradGuard no_grad;
      torch::Tensor mask = torch::ones({2 * R, 1});
      mask.slice(0, R, 2 * R).zero_();
      const torch::Tensor ref = model->impl().network->denoiser->forward(
          torch::cat({g, g}), c.reshape({1, -1}).expand({2 * R, -1}),
          text.reshape({1, -1}).expand({2 * R, -1}), mask,
          torch::full({2 * R, 1}, t / double(model->config().diffusion_steps)));
      const double scale = ref.abs().max().item<double>();
      EXPECT_GT(scale, 0.1);  // a real output, not zeros on both sides
      EXPECT_LT((fused.reshape({2 * R, 7}) - ref).abs().max().item<double>(), 1e-5 * scale)
          << "widths " << widths[0] << " t " << t << (generic ? " generic" : "");
      // Unguided: only the conditional branch.
      const torch::Tensor cond = FusedEpsilon(model->impl(), c, text, g, t, 0.0);
      ASSERT_EQ(cond.size(0), 1);
      EXPECT_LT((cond[0] - ref.slice(0, 0, R)).abs().max().item<double>(), 1e-5 * scale);
    }
  }
  fused::ForceGenericKernels(false);
}

TEST(EngineFused, FusedDdimEqualsTheLibTorchDdim) {
  const auto model = RandomDenoiserModel({24, 12, 8}, 6);
  torch::manual_seed(4);
  const torch::Tensor c = torch::randn({64});
  const torch::Tensor text = model->impl().EncodeTexts({"grasp"})[0];
  const torch::Tensor fused = SamplePosesFused(model->impl(), c, text.reshape({1, -1}), 70,
                                               Sampler::kDdim, 10, 0.2, {3})[0];
  const torch::Tensor ref =
      SamplePosesReference(model->impl(), c, text, 70, Sampler::kDdim, 10, 0.2, 3);
  EXPECT_LT((fused - ref).abs().max().item<double>(), 1e-4);
}

TEST(EngineFused, FastSamplerTimestepsAreEvenInLogSnrAndEndAtLowNoise) {
  const net::Schedule s(PaperConfig());
  const auto ts = SamplerTimesteps(s, Sampler::kFast, 10);
  ASSERT_EQ(ts.size(), 10u);
  EXPECT_EQ(ts.front(), 1000);
  for (size_t i = 1; i < ts.size(); ++i) EXPECT_LT(ts[i], ts[i - 1]);
  // The last evaluation is at sigma < 0.03 (the 11th point, t = 1, only sets the spacing); evenly
  // spaced in t it would be at t = 101, sigma 0.33.
  EXPECT_GT(s.alpha_bar[ts.back()], 0.999);
  EXPECT_LT(ts[5], 400);  // half the steps below lambda's midpoint, not t = 500
  EXPECT_EQ(SamplerTimesteps(s, Sampler::kFast, 0).size(), 10u);  // the default
  const auto many = SamplerTimesteps(s, Sampler::kFast, 5000);    // at most T - 1 distinct
  EXPECT_LE(many.size(), 999u);
  EXPECT_GT(many.size(), 100u);
}

TEST(EngineFused, FastSamplerIsDeterministicAndIndependentOfTheThreadCount) {
  const auto model = RandomDenoiserModel({24, 12, 8}, 8);
  torch::manual_seed(5);
  const torch::Tensor c = torch::randn({64});
  const torch::Tensor texts = model->impl().EncodeTexts({"grasp", "pour"});
  const int threads = torch::get_num_threads();
  auto sample = [&](int n_threads, uint64_t seed) {
    torch::set_num_threads(n_threads);
    return SamplePosesFused(model->impl(), c, texts, 150, Sampler::kFast, 8, 0.2, {seed, seed + 1});
  };
  const auto a = sample(1, 7), b = sample(1, 7), two = sample(2, 7), other = sample(2, 9);
  torch::set_num_threads(threads);
  for (int j = 0; j < 2; ++j) {
    EXPECT_TRUE(torch::equal(a[j], b[j]));
    EXPECT_TRUE(torch::equal(a[j], two[j]));  // bit for bit
    EXPECT_FALSE(torch::equal(a[j], other[j]));
    EXPECT_TRUE(torch::isfinite(a[j]).all().item<bool>());
  }
  EXPECT_FALSE(torch::equal(a[0], a[1]));  // each text has its own seed and condition
}

TEST(EngineFused, FastDetectionGivesFiniteUnitQuaternionsAndRefusesBadSteps) {
  const auto model = RandomDenoiserModel({24, 12, 8}, 9);
  const auto cloud = testing::MakeBoxSample(2, 128, 1).cloud.points;
  DetectOptions o;
  o.num_poses = 40;
  o.sampler = Sampler::kFast;
  o.seed = 3;
  const Detection d = model->Detect(cloud, {"grasp", "wrap grasp"}, o);
  const Detection again = model->Detect(cloud, {"grasp", "wrap grasp"}, o);
  ASSERT_EQ(d.poses.size(), 2u);
  for (size_t j = 0; j < d.poses.size(); ++j) {
    ASSERT_EQ(d.poses[j].size(), 40u);
    EXPECT_EQ(d.poses[j], again.poses[j]);
    for (const Pose7& p : d.poses[j]) {
      for (double v : p) EXPECT_TRUE(std::isfinite(v));
      EXPECT_NEAR(std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]), 1.0, 1e-9);
      EXPECT_GE(p[3], 0.0);
    }
  }
  for (int steps : {-1, model->config().diffusion_steps + 1}) {
    o.steps = steps;
    EXPECT_THROW(model->Detect(cloud, {"grasp"}, o), InputError) << steps;
  }
  EXPECT_EQ(ParseSampler("fast"), Sampler::kFast);
  EXPECT_STREQ(SamplerName(Sampler::kFast), "fast");
  EXPECT_THROW(ParseSampler("dpm"), InputError);
}

}  // namespace
}  // namespace affordbench::engine
