// The grasp evaluator: the cloud-collision filter, the evaluator selection of Detect, the
// checkpoint format (version 1 files have no evaluator), the evaluator training stage and the
// fused evaluator against the torch module.
#include "../../engine/src/evaluator.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "../../engine/src/network.h"
#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/random.h"
#include "affordbench/engine/engine.h"
#include "engine_fixtures.h"

namespace affordbench::engine {
namespace {

std::shared_ptr<const TextEncoder> Encoder() {
  static auto encoder = MakeWordNetTextEncoder(256);
  return encoder;
}

GripperBoxG Box(const Eigen::Vector3d& p_GB, const Eigen::Vector3d& size_m) {
  GripperBoxG box;
  box.X_GB.translation() = p_GB;
  box.size_m = size_m;
  return box;
}

TEST(GripperCloudCollisions, FindsPointsInsideTheBoxesInTheGrippersFrame) {
  const std::vector<GripperBoxG> boxes = {
      Box({0, 0, 0.1}, {0.02, 0.02, 0.02}),  // +-1 cm around (0, 0, 10 cm) in G
  };
  const Pose7 identity = {0, 0, 0, 1, 0, 0, 0};
  const Pose7 shifted = {0, 0, 0, 1, 1.0, 0, 0};  // G 1 m along +x of O
  const Pose7 flipped = {1, 0, 0, 0, 0, 0, 0};    // 180 deg about x: +z of G = -z of O
  const std::vector<Pose7> poses = {identity, shifted, flipped};
  EXPECT_EQ(GripperCloudCollisions({{0.f, 0.f, 0.1f}}, poses, boxes, 0.0),
            (std::vector<uint8_t>{1, 0, 0}));
  EXPECT_EQ(GripperCloudCollisions({{1.f, 0.f, 0.1f}}, poses, boxes, 0.0),
            (std::vector<uint8_t>{0, 1, 0}));
  EXPECT_EQ(GripperCloudCollisions({{0.f, 0.f, -0.1f}}, poses, boxes, 0.0),
            (std::vector<uint8_t>{0, 0, 1}));
  // 0.5 mm outside the face: clear without a margin, a collision with 1 mm.
  EXPECT_EQ(GripperCloudCollisions({{0.0105f, 0.f, 0.1f}}, {identity}, boxes, 0.0),
            (std::vector<uint8_t>{0}));
  EXPECT_EQ(GripperCloudCollisions({{0.0105f, 0.f, 0.1f}}, {identity}, boxes, 0.001),
            (std::vector<uint8_t>{1}));
  // A rotated box: 45 deg about z, so the point at (1.2 cm, 0) lies inside its diagonal.
  GripperBoxG turned = Box({0, 0, 0.1}, {0.02, 0.02, 0.02});
  turned.X_GB.linear() = Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_EQ(GripperCloudCollisions({{0.012f, 0.f, 0.1f}}, {identity}, {turned}, 0.0),
            (std::vector<uint8_t>{1}));
  EXPECT_EQ(GripperCloudCollisions({{0.012f, 0.f, 0.1f}}, {identity}, boxes, 0.0),
            (std::vector<uint8_t>{0}));
  // No boxes: nothing collides.
  EXPECT_EQ(GripperCloudCollisions({{0.f, 0.f, 0.1f}}, {identity}, {}, 0.0),
            (std::vector<uint8_t>{0}));
}

// The filter (a grid over the cloud, points tested only in the cells a box overlaps) agrees with
// testing every point against every box, on a random cloud and random poses around it.
TEST(GripperCloudCollisions, AgreesWithTestingEveryPoint) {
  Rng rng(3);
  std::vector<Eigen::Vector3f> cloud;
  for (int i = 0; i < 600; ++i) {
    cloud.emplace_back(static_cast<float>(rng.Uniform(-0.05, 0.05)),
                       static_cast<float>(rng.Uniform(-0.03, 0.03)),
                       static_cast<float>(rng.Uniform(0.0, 0.15)));
  }
  GripperBoxG turned = Box({0.01, 0, 0.08}, {0.01, 0.02, 0.05});
  turned.X_GB.linear() =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const std::vector<GripperBoxG> boxes = {Box({0, 0, 0.02}, {0.08, 0.02, 0.03}),
                                          Box({0.045, 0, 0.1}, {0.01, 0.02, 0.05}), turned};
  std::vector<Pose7> poses;
  for (int i = 0; i < 300; ++i) {
    Eigen::Quaterniond q(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                         rng.Uniform(-1, 1));
    q.normalize();
    poses.push_back({q.x(), q.y(), q.z(), q.w(), rng.Uniform(-0.15, 0.15), rng.Uniform(-0.15, 0.15),
                     rng.Uniform(-0.1, 0.25)});
  }
  const double margin = 0.002;
  std::vector<uint8_t> expected;
  for (const Pose7& g : poses) {
    const Eigen::Quaterniond q(g[3], g[0], g[1], g[2]);
    const Eigen::Isometry3d X_GO = (Eigen::Translation3d(g[4], g[5], g[6]) * q).inverse();
    bool hit = false;
    for (const Eigen::Vector3f& p : cloud) {
      for (const GripperBoxG& b : boxes) {
        const Eigen::Vector3d p_B = b.X_GB.inverse() * (X_GO * p.cast<double>());
        hit = hit || (p_B.cwiseAbs().array() <= (0.5 * b.size_m.array() + margin)).all();
      }
    }
    expected.push_back(hit);
  }
  const std::vector<uint8_t> got = GripperCloudCollisions(cloud, poses, boxes, margin);
  int hits = 0;
  for (uint8_t h : expected) hits += h;
  EXPECT_GT(hits, 30);
  EXPECT_LT(hits, 270);
  EXPECT_EQ(got, expected);
}

class EvaluatorSelection : public ::testing::Test {
 protected:
  void SetUp() override {
    ModelConfig c = TinyConfig();
    c.diffusion_steps = 50;
    model_ = Model::Create(c, Encoder(), 5);
    sample_ = testing::MakeBoxSample(0, 256, 9);
  }
  DetectOptions Options(Selection select, int num_poses) const {
    DetectOptions d;
    d.num_poses = num_poses;
    d.sampler = Sampler::kFast;
    d.seed = 11;
    d.select = select;
    d.oversample = 4;
    // A palm-sized box 5 cm ahead of G: the untrained model's draws hit the box cloud often.
    d.gripper_boxes_G = {Box({0, 0, 0.05}, {0.08, 0.04, 0.06})};
    return d;
  }
  std::shared_ptr<Model> model_;
  DatasetSample sample_;
};

// The evaluator's candidates are the draws of a raw detection with the same seed and the pool's
// steps and guidance: by default 60 % of the steps (fast: 6) unguided; pool_guidance < 0 and
// pool_steps = steps give the raw selection's own draws.
TEST_F(EvaluatorSelection, DrawsThePoolWithItsOwnStepsAndGuidance) {
  EXPECT_EQ(PoolSamplerSteps(Sampler::kFast, 0, 0), 6);
  EXPECT_EQ(PoolSamplerSteps(Sampler::kDdim, 0, 0), 30);
  EXPECT_EQ(PoolSamplerSteps(Sampler::kFast, 5, 0), 3);
  EXPECT_EQ(PoolSamplerSteps(Sampler::kFast, 10, 4), 4);
  // oversample 1 without a filter: the pool is the returned set, in score order.
  auto pool_as_set = [&](const DetectOptions& evaluator) {
    DetectOptions d = evaluator;
    d.oversample = 1;
    d.gripper_boxes_G.clear();
    std::vector<Pose7> poses = model_->Detect(sample_.cloud.points, {"grasp"}, d).poses[0];
    std::sort(poses.begin(), poses.end());
    return poses;
  };
  auto raw_as_set = [&](int steps, double guidance) {
    DetectOptions d = Options(Selection::kRaw, 8);
    d.steps = steps;
    d.guidance = guidance;
    std::vector<Pose7> poses = model_->Detect(sample_.cloud.points, {"grasp"}, d).poses[0];
    std::sort(poses.begin(), poses.end());
    return poses;
  };
  // The same poses up to the selection's quaternion renormalisation (last bits).
  auto same = [](const std::vector<Pose7>& a, const std::vector<Pose7>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
      for (int k = 0; k < 7; ++k) {
        if (std::abs(a[i][k] - b[i][k]) > 1e-5) return false;
      }
    }
    return true;
  };
  DetectOptions e = Options(Selection::kEvaluator, 8);
  const std::vector<Pose7> by_default = pool_as_set(e);
  EXPECT_TRUE(same(by_default, raw_as_set(6, 0.0)));
  EXPECT_FALSE(same(by_default, raw_as_set(0, -1)));
  e.pool_steps = 10;
  e.pool_guidance = -1;
  EXPECT_TRUE(same(pool_as_set(e), raw_as_set(0, -1)));
  e.pool_guidance = 0.7;
  EXPECT_TRUE(same(pool_as_set(e), raw_as_set(10, 0.7)));
  EXPECT_FALSE(same(pool_as_set(e), raw_as_set(10, 0.0)));
}

TEST_F(EvaluatorSelection, ReturnsTheBestCollisionFreeDrawsOfTheOversampledSet) {
  ASSERT_TRUE(model_->has_evaluator());
  const DetectOptions evaluator = Options(Selection::kEvaluator, 8);
  DetectOptions pool = Options(Selection::kRaw, 32);  // the pool's draws (test above)
  pool.steps = PoolSamplerSteps(pool.sampler, pool.steps, evaluator.pool_steps);
  pool.guidance = evaluator.pool_guidance;
  const Detection raw = model_->Detect(sample_.cloud.points, {"grasp"}, pool);
  const Detection best = model_->Detect(sample_.cloud.points, {"grasp"}, evaluator);
  ASSERT_EQ(best.poses[0].size(), 8u);
  ASSERT_EQ(best.pose_scores[0].size(), 8u);
  ASSERT_EQ(best.candidates, std::vector<int>{32});
  EXPECT_TRUE(raw.pose_scores.empty());
  // The 32 candidates are the pool's 32 draws (same seed): every returned pose is one.
  for (const Pose7& pose : best.poses[0]) {
    bool found = false;
    for (const Pose7& draw : raw.poses[0]) {
      double d = 0;
      for (int k = 0; k < 7; ++k) d = std::max(d, std::abs(pose[k] - draw[k]));
      found = found || d < 1e-5;
    }
    EXPECT_TRUE(found);
  }
  // Collision flags are the filter's on the returned poses; collision-free ones come first,
  // each group by descending score; the dropped count is the filter's on all 32 draws.
  const std::vector<uint8_t> flags =
      GripperCloudCollisions(sample_.cloud.points, best.poses[0],
                             Options(Selection::kEvaluator, 8).gripper_boxes_G, 0.002);
  EXPECT_EQ(best.pose_collides[0], flags);
  const std::vector<uint8_t> all = GripperCloudCollisions(
      sample_.cloud.points, raw.poses[0], Options(Selection::kEvaluator, 8).gripper_boxes_G, 0.002);
  int dropped = 0;
  for (uint8_t f : all) dropped += f;
  EXPECT_EQ(best.collision_dropped, std::vector<int>{dropped});
  EXPECT_GT(dropped, 0);
  EXPECT_LT(dropped, 32);
  const int free_count = std::min(8, 32 - dropped);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(best.pose_collides[0][i], i < free_count ? 0 : 1) << i;
  for (int i = 1; i < free_count; ++i) {
    EXPECT_GE(best.pose_scores[0][i - 1], best.pose_scores[0][i]);
  }
  for (float s : best.pose_scores[0]) {
    EXPECT_GE(s, 0.f);
    EXPECT_LE(s, 1.f);
  }
}

TEST_F(EvaluatorSelection, RefinementNeverLowersAScoreAndIsDeterministic) {
  DetectOptions d = Options(Selection::kEvaluator, 8);
  const Detection plain = model_->Detect(sample_.cloud.points, {"grasp"}, d);
  d.refine_steps = 3;
  const Detection refined = model_->Detect(sample_.cloud.points, {"grasp"}, d);
  const Detection again = model_->Detect(sample_.cloud.points, {"grasp"}, d);
  ASSERT_EQ(refined.pose_scores[0].size(), 8u);
  for (int i = 0; i < 8; ++i) {
    EXPECT_GE(refined.pose_scores[0][i], plain.pose_scores[0][i]) << i;
    EXPECT_LE(refined.pose_collides[0][i], plain.pose_collides[0][i]) << i;
  }
  EXPECT_EQ(refined.poses, again.poses);
}

TEST_F(EvaluatorSelection, BadSelectionOptionsAreInputErrors) {
  DetectOptions d = Options(Selection::kEvaluator, 8);
  d.oversample = 0;
  EXPECT_THROW(model_->Detect(sample_.cloud.points, {"grasp"}, d), InputError);
  d.oversample = 2;
  d.refine_steps = -1;
  EXPECT_THROW(model_->Detect(sample_.cloud.points, {"grasp"}, d), InputError);
  d.refine_steps = 0;
  d.pool_steps = -1;
  EXPECT_THROW(model_->Detect(sample_.cloud.points, {"grasp"}, d), InputError);
  d.pool_steps = 51;  // T = 50
  EXPECT_THROW(model_->Detect(sample_.cloud.points, {"grasp"}, d), InputError);
  d.pool_steps = 0;
  d.pool_guidance = std::nan("");
  EXPECT_THROW(model_->Detect(sample_.cloud.points, {"grasp"}, d), InputError);
  EXPECT_EQ(ParseSelection("raw"), Selection::kRaw);
  EXPECT_EQ(ParseSelection("evaluator"), Selection::kEvaluator);
  EXPECT_STREQ(SelectionName(Selection::kEvaluator), "evaluator");
  EXPECT_THROW(ParseSelection("best"), InputError);
}

TEST(EvaluatorCheckpoint, RoundTripsAndAVersionOneFileHasNoEvaluator) {
  ModelConfig c = TinyConfig();
  c.diffusion_steps = 50;
  const auto model = Model::Create(c, Encoder(), 7);
  const std::string path = testing::TempPath("with_evaluator.abck");
  model->Save(path);
  const auto loaded = Model::Load(path);
  ASSERT_TRUE(loaded->has_evaluator());
  const DatasetSample sample = testing::MakeBoxSample(1, 256, 9);
  DetectOptions d;
  d.num_poses = 4;
  d.sampler = Sampler::kFast;
  d.select = Selection::kEvaluator;
  EXPECT_EQ(model->Detect(sample.cloud.points, {"grasp"}, d).pose_scores,
            loaded->Detect(sample.cloud.points, {"grasp"}, d).pose_scores);

  // A format-1 file: a model without the evaluator, its version field set to 1, CRC fixed up.
  c.evaluator.enabled = false;
  const std::string v1 = testing::TempPath("version1.abck");
  Model::Create(c, Encoder(), 7)->Save(v1);
  std::string bytes = ReadFileOrThrow(v1);
  const uint32_t version = 1;
  std::memcpy(&bytes[8], &version, 4);
  const uint32_t crc = CheckpointCrc32(bytes.data(), bytes.size() - 4);
  std::memcpy(&bytes[bytes.size() - 4], &crc, 4);
  WriteFileAtomic(v1, bytes);
  const auto old = Model::Load(v1);
  EXPECT_FALSE(old->has_evaluator());
  try {
    old->Detect(sample.cloud.points, {"grasp"}, d);
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no grasp evaluator"), std::string::npos) << e.what();
  }
  d.select = Selection::kRaw;
  EXPECT_EQ(old->Detect(sample.cloud.points, {"grasp"}, d).poses[0].size(), 4u);
}

// The evaluator stage: only evaluator tensors change, the model learns to rank the verified
// poses above the misses (val AP well above the base rate), and a run stopped by the time limit
// and resumed ends bit-identical to an uninterrupted one.
TEST(EngineTraining, EvaluatorStageTrainsOnlyTheEvaluatorAndResumesExactly) {
  const auto data = testing::MakeBoxDataset(4, 256, 21);
  const auto val = testing::MakeBoxDataset(2, 256, 22);
  TrainOptions o;
  o.config = TinyConfig();
  o.config.diffusion_steps = 50;
  o.epochs = 1;
  o.batch = 4;
  o.val_every = 0;
  o.progress = false;
  o.log = [](const std::string&) {};
  o.evaluator_steps = 1;  // a model with an evaluator, trained for one step
  o.out_path = testing::TempPath("evaluator_base.abck");
  std::filesystem::remove(o.out_path);
  Train(data, {}, o);
  const CheckpointContents base = ReadCheckpoint(o.out_path);
  const auto before_model = Model::Load(o.out_path);
  const EvaluatorMetrics before = EvaluateGraspEvaluator(*before_model, val);

  auto copy_base = [&](const std::string& name) {
    const std::string p = testing::TempPath(name);
    std::filesystem::copy_file(o.out_path, p, std::filesystem::copy_options::overwrite_existing);
    return p;
  };
  TrainOptions more = o;
  more.resume = true;
  more.evaluator_steps = 150;
  more.evaluator_objects = 4;
  more.evaluator_rows = 32;
  more.evaluator_rotations = 2;
  more.evaluator_val_every = 50;
  more.evaluator_lr = 3e-3;
  more.out_path = copy_base("evaluator_full.abck");
  const TrainResult full = Train(data, val, more);
  EXPECT_EQ(full.evaluator_steps_done, 150);
  const CheckpointContents after = ReadCheckpoint(more.out_path);
  std::map<std::string, torch::Tensor> base_tensors(base.tensors.begin(), base.tensors.end());
  int evaluator_changed = 0;
  for (const auto& [name, t] : after.tensors) {
    if (name.rfind("optim", 0) == 0) continue;
    if (name.rfind("evaluator.", 0) == 0) {
      evaluator_changed += !torch::equal(t, base_tensors.at(name));
    } else {
      EXPECT_TRUE(torch::equal(t, base_tensors.at(name))) << name;
    }
  }
  EXPECT_GT(evaluator_changed, 5);
  const EvaluatorMetrics trained = EvaluateGraspEvaluator(*full.model, val);
  ASSERT_TRUE(trained.available);
  // 2 objects x 2 texts x 24 candidates, 8 positives per (object, text).
  EXPECT_EQ(trained.rows, 96);
  EXPECT_EQ(trained.positives, 32);
  EXPECT_NEAR(trained.base_rate, 1.0 / 3, 1e-9);
  EXPECT_GT(trained.average_precision, before.average_precision);
  EXPECT_GT(trained.average_precision, 0.6);

  TrainOptions stopped = more;
  stopped.out_path = copy_base("evaluator_resumed.abck");
  stopped.time_limit_s = 1e-9;  // already out of time: one step, saved, stopped
  const TrainResult first = Train(data, val, stopped);
  EXPECT_LT(first.evaluator_steps_done, 150);
  stopped.time_limit_s = 0;
  Train(data, val, stopped);
  const CheckpointContents resumed = ReadCheckpoint(stopped.out_path);
  ASSERT_EQ(resumed.tensors.size(), after.tensors.size());
  for (size_t i = 0; i < after.tensors.size(); ++i) {
    EXPECT_TRUE(torch::equal(resumed.tensors[i].second, after.tensors[i].second))
        << after.tensors[i].first;
  }
}

// --- the fused evaluator against the module ---------------------------------------------------

// A model whose evaluator has three point layers and two head layers, every weight, bias and
// BatchNorm statistic random (so the folding is exercised), in eval mode.
std::shared_ptr<Model> RandomEvaluatorModel() {
  ModelConfig c = TinyConfig();
  c.diffusion_steps = 50;
  c.evaluator = {true, 8, 8, 24, 0.12, {16, 12, 16}, {16, 8}};
  const auto model = Model::Create(c, Encoder(), 13);
  torch::NoGradGuard no_grad;
  torch::manual_seed(17);
  net::GraspEvaluatorImpl& e = *model->impl().network->evaluator;
  for (auto& p : e.parameters()) p.copy_(torch::randn(p.sizes()) * 0.4);
  for (auto& item : e.named_buffers()) {
    torch::Tensor b = item.value();
    if (item.key().find("running_mean") != std::string::npos)
      b.copy_(torch::randn(b.sizes()) * 0.2);
    if (item.key().find("running_var") != std::string::npos) b.copy_(torch::rand(b.sizes()) + 0.5);
  }
  return model;
}

struct ModuleResult {
  std::vector<float> scores;
  std::vector<std::set<int64_t>> neighbours;
};

// The module's probabilities and neighbour sets (the topk of its forward) for poses g [M,7].
ModuleResult ModuleScores(ModelImpl& impl, const torch::Tensor& xyz, const torch::Tensor& F,
                          const torch::Tensor& text, const torch::Tensor& g) {
  torch::NoGradGuard no_grad;
  net::GraspEvaluatorImpl& e = *impl.network->evaluator;
  const int64_t M = g.size(0), N = xyz.size(1), K = std::min<int64_t>(e.neighbours, N);
  ModuleResult r;
  const torch::Tensor p = torch::sigmoid(e.forward(xyz, e.ProjectFeatures(F), g.unsqueeze(0),
                                                   text.view({1, 1, -1}).expand({1, M, -1})))
                              .view({M})
                              .contiguous();
  r.scores.assign(p.data_ptr<float>(), p.data_ptr<float>() + M);
  const torch::Tensor R = net::QuaternionToRotation(g.slice(-1, 0, 4));
  const torch::Tensor centre = g.slice(-1, 4, 7) + e.crop_depth * R.select(-1, 2);  // [M,3]
  const torch::Tensor d2 = (centre.unsqueeze(1) - xyz).pow(2).sum(-1);              // [M,N]
  const torch::Tensor idx =
      std::get<1>(d2.topk(K, -1, /*largest=*/false, /*sorted=*/true)).contiguous();
  for (int64_t i = 0; i < M; ++i) {
    const int64_t* q = idx.data_ptr<int64_t>() + i * K;
    r.neighbours.emplace_back(q, q + K);
  }
  return r;
}

void ExpectSameScores(const ModuleResult& module, const std::vector<float>& fused) {
  ASSERT_EQ(module.scores.size(), fused.size());
  float worst = 0;
  for (size_t i = 0; i < fused.size(); ++i) {
    worst = std::max(worst, std::abs(module.scores[i] - fused[i]));
  }
  EXPECT_LE(worst, 1e-5f);
  // Same ranking wherever the module's scores differ by more than the tolerance.
  for (size_t a = 0; a < fused.size(); ++a) {
    for (size_t b = 0; b < fused.size(); ++b) {
      if (module.scores[a] > module.scores[b] + 1e-5f) {
        EXPECT_GT(fused[a], fused[b]) << a << " " << b;
      }
    }
  }
}

TEST(FusedEvaluator, MatchesTheModuleOnARandomModelAndCloud) {
  const auto model = RandomEvaluatorModel();
  ModelImpl& impl = model->impl();
  torch::manual_seed(23);
  const int64_t N = 300, M = 70;  // 70 poses: four full chunks of 16 and a short one
  const torch::Tensor xyz = torch::randn({1, N, 3});
  const torch::Tensor F = torch::randn({1, N, impl.config.point_feature_dim});
  const torch::Tensor text = torch::randn({impl.config.text_dim});
  torch::Tensor g = torch::randn({M, 7});
  g.slice(1, 0, 4).mul_(1.7);  // quaternions need not be unit
  const ModuleResult module = ModuleScores(impl, xyz, F, text, g);

  torch::set_num_threads(1);
  FusedEvaluator fused(impl, xyz, F);
  const std::vector<float> one = fused.Scores(text.view({1, -1}), {g})[0];
  ExpectSameScores(module, one);
  // The neighbour sets are the module's topk sets (no ties at the 24th distance here).
  const std::vector<int32_t> idx = fused.Neighbours(g);
  ASSERT_EQ(idx.size(), static_cast<size_t>(M * 24));
  for (int64_t i = 0; i < M; ++i) {
    const std::set<int64_t> set(idx.begin() + i * 24, idx.begin() + (i + 1) * 24);
    EXPECT_EQ(set, module.neighbours[i]) << i;
  }
  // Independent of the thread count and of a second text in the same call (fresh evaluator).
  torch::set_num_threads(2);
  FusedEvaluator fused2(impl, xyz, F);
  const torch::Tensor other = torch::randn({impl.config.text_dim});
  const auto both = fused2.Scores(torch::stack({other, text}), {g.slice(0, 0, 20), g});
  torch::set_num_threads(1);
  EXPECT_EQ(both[1], one);
  ExpectSameScores(ModuleScores(impl, xyz, F, other, g.slice(0, 0, 20)), both[0]);
}

TEST(FusedEvaluator, ACloudWithFewerPointsThanNeighboursUsesThemAll) {
  const auto model = RandomEvaluatorModel();
  ModelImpl& impl = model->impl();
  torch::manual_seed(29);
  const int64_t N = 10, M = 9;  // neighbours = 24 > N
  const torch::Tensor xyz = torch::randn({1, N, 3});
  const torch::Tensor F = torch::randn({1, N, impl.config.point_feature_dim});
  const torch::Tensor text = torch::randn({impl.config.text_dim});
  const torch::Tensor g = torch::randn({M, 7});
  FusedEvaluator fused(impl, xyz, F);
  ExpectSameScores(ModuleScores(impl, xyz, F, text, g), fused.Scores(text.view({1, -1}), {g})[0]);
  const std::vector<int32_t> idx = fused.Neighbours(g);
  ASSERT_EQ(idx.size(), static_cast<size_t>(M * N));
  for (int64_t i = 0; i < M; ++i) {
    for (int64_t k = 0; k < N; ++k) EXPECT_EQ(idx[i * N + k], k);
  }
}

// The grid search returns the scan's neighbour sets, ties included: a cloud on a sphere's cap
// with every point repeated (equal distances at the K-th place), on a thin sheet (one cell
// thick) and in one cell; centres inside, on and far outside the cloud.
TEST(FusedEvaluator, GridNeighboursEqualTheScansIncludingTiesAndFarCentres) {
  fused::EvaluatorWeights w;
  w.neighbours = 24;
  w.crop_depth = 0.3f;
  std::mt19937 rng(31);
  std::normal_distribution<float> normal;
  std::uniform_real_distribution<float> uniform(-1, 1);
  std::vector<std::vector<float>> clouds(3);
  for (int i = 0; i < 400; ++i) {  // cap, each point twice
    float x = normal(rng), y = normal(rng), z = std::abs(normal(rng));
    const float r = std::sqrt(x * x + y * y + z * z);
    for (int copy = 0; copy < 2; ++copy) clouds[0].insert(clouds[0].end(), {x / r, y / r, z / r});
  }
  for (int i = 0; i < 500; ++i) clouds[1].insert(clouds[1].end(), {uniform(rng), uniform(rng), 0});
  for (int i = 0; i < 60; ++i) clouds[2].insert(clouds[2].end(), {1e-7f * i, 0, 0});
  for (const std::vector<float>& xyz : clouds) {
    const int n = static_cast<int>(xyz.size() / 3), K = std::min(w.neighbours, n);
    std::vector<float> g;
    for (int r = 0; r < 300; ++r) {
      const float spread = r < 100 ? 0.5f : r < 200 ? 2.0f : 40.0f;
      g.insert(g.end(), {normal(rng), normal(rng), normal(rng), normal(rng), spread * normal(rng),
                         spread * normal(rng), spread * normal(rng)});
    }
    g.insert(g.end(), {0, 0, 0, 1, xyz[0], xyz[1], xyz[2] - w.crop_depth});  // centre on a point
    const int rows = static_cast<int>(g.size() / 7);
    std::vector<int32_t> scan(static_cast<size_t>(rows) * K), grid(scan.size());
    fused::EvaluatorNeighbours(w, xyz.data(), n, g.data(), rows, scan.data());
    for (int cells : {1, 5, 12, 40}) {
      const fused::PointGrid point_grid = fused::BuildPointGrid(xyz.data(), n, cells);
      fused::EvaluatorNeighbours(w, xyz.data(), n, g.data(), rows, grid.data(), &point_grid);
      EXPECT_EQ(grid, scan) << n << " points, " << cells << " cells";
    }
  }
}

// Detect's fused selection returns the module's selection (same poses, scores within 1e-5).
TEST_F(EvaluatorSelection, FusedSelectionMatchesTheModulesSelection) {
  torch::NoGradGuard no_grad;
  ModelImpl& impl = model_->impl();
  const DetectOptions d = Options(Selection::kEvaluator, 8);
  const Detection det = model_->Detect(sample_.cloud.points, {"grasp"}, d);
  Eigen::Vector3d centroid;
  const torch::Tensor xyz = impl.NormalisedCloud(sample_.cloud.points, &centroid);
  const net::PointNetOutput feats = impl.network->backbone->forward(xyz, {0});
  const torch::Tensor text = impl.EncodeTexts({"grasp"})[0];
  const torch::Tensor g =
      SamplePosesFused(impl, feats.global_feature[0], text.view({1, -1}), 32, d.sampler,
                       PoolSamplerSteps(d.sampler, d.steps, d.pool_steps), d.pool_guidance,
                       {DeriveSeed(d.seed, {HashString("grasp")})})[0];
  const SelectedPoses module =
      SelectWithEvaluator(impl, xyz, impl.network->evaluator->ProjectFeatures(feats.point_features),
                          text, g, centroid, sample_.cloud.points, 8, d);
  ASSERT_EQ(module.scores.size(), det.pose_scores[0].size());
  const std::vector<float>& s = module.scores;
  for (size_t i = 0; i < s.size(); ++i) {
    EXPECT_NEAR(s[i], det.pose_scores[0][i], 1e-5) << i;
    // The same pose unless the module's score ties a neighbour's within the tolerance.
    const bool tie = (i > 0 && std::abs(s[i - 1] - s[i]) <= 1e-5f) ||
                     (i + 1 < s.size() && std::abs(s[i] - s[i + 1]) <= 1e-5f);
    if (!tie) {
      EXPECT_EQ(module.poses[i], det.poses[0][i]) << i;
    }
  }
  EXPECT_EQ(module.collides, det.pose_collides[0]);
  EXPECT_EQ(module.collision_dropped, det.collision_dropped[0]);
}

}  // namespace
}  // namespace affordbench::engine
