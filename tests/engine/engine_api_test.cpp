// Specs of the public engine API: text encoder, checkpoints, training and evaluation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "../../engine/src/network.h"
#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/engine/engine.h"
#include "engine_fixtures.h"

namespace affordbench::engine {
namespace {

std::shared_ptr<const TextEncoder> Encoder() {
  static auto encoder = MakeWordNetTextEncoder(256);
  return encoder;
}

double Cos(const std::string& a, const std::string& b) {
  const auto e = Encoder()->Encode({a, b});
  return CosineSimilarity(e[0], e[1]);
}

TEST(WordNetTextEncoder, PutsGripAndHoldCloserToGraspThanToPour) {
  EXPECT_GT(Cos("grip", "grasp"), Cos("grip", "pour"));
  EXPECT_GT(Cos("hold", "grasp"), Cos("hold", "pour"));
  EXPECT_GT(Cos("grip", "grasp"), 0.3);
  EXPECT_GT(Cos("gripping", "grasp"), Cos("gripping", "pour"));  // morphology
}

TEST(WordNetTextEncoder, CombinesPhrasesAroundTheirHead) {
  EXPECT_GT(Cos("hold the handle", "grasp"), Cos("hold the handle", "pour"));
  EXPECT_GT(Cos("grasp to pour", "pour"), Cos("grasp to pour", "cut"));
  EXPECT_GT(Cos("wrap grasp", "grasp"), Cos("wrap grasp", "stab"));
  EXPECT_NEAR(Cos("wrap_grasp", "wrap grasp"), 1.0, 1e-6);
  EXPECT_NEAR(Cos("Grasp", "grasp"), 1.0, 1e-6);
}

TEST(WordNetTextEncoder, IsDeterministicUnitLengthAndHandlesUnknownWords) {
  const auto a = Encoder()->Encode({"zorblatt", "grasp", ""});
  const auto b = MakeWordNetTextEncoder(256)->Encode({"zorblatt", "grasp", ""});
  EXPECT_EQ(a, b);
  for (const auto& v : a) {
    ASSERT_EQ(v.size(), 256u);
    double n = 0;
    for (float x : v) n += x * x;
    EXPECT_NEAR(n, 1.0, 1e-5);
  }
  EXPECT_GT(Cos("zorblatt", "zorblatts"), 0.5);  // character n-grams
  EXPECT_EQ(Encoder()->id(), "wordnet-v1-d256");
  EXPECT_THROW(MakeTextEncoder("clip-vit-b32", "m.abck"), InputError);
}

class EngineCheckpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    ModelConfig c = TinyConfig();
    c.diffusion_steps = 50;
    model_ = Model::Create(c, Encoder(), 3);
    path_ = testing::TempPath("roundtrip.abck");
    model_->Save(path_);
  }
  std::string Bytes() const { return ReadFileOrThrow(path_); }
  void Write(const std::string& p, const std::string& bytes) const {
    std::ofstream(p, std::ios::binary) << bytes;
  }
  std::string ErrorOf(const std::string& p) const {
    try {
      Model::Load(p);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }
  std::shared_ptr<Model> model_;
  std::string path_;
};

TEST_F(EngineCheckpoint, SaveLoadGivesIdenticalOutputs) {
  const auto loaded = Model::Load(path_);
  const auto cloud = testing::MakeBoxSample(2, 128, 5).cloud.points;
  DetectOptions o;
  o.num_poses = 16;
  o.seed = 4;
  const Detection a = model_->Detect(cloud, {"grasp"}, o);
  const Detection b = loaded->Detect(cloud, {"grasp"}, o);
  EXPECT_EQ(a.affordance[0].scores, b.affordance[0].scores);
  EXPECT_EQ(a.poses[0], b.poses[0]);
  EXPECT_EQ(loaded->encoder().id(), "wordnet-v1-d256");
  EXPECT_EQ(loaded->NumParameters(), model_->NumParameters());
}

TEST_F(EngineCheckpoint, TruncatedCorruptedAndForeignFilesAreRefused) {
  const std::string bytes = Bytes();
  const std::string p = testing::TempPath("bad.abck");
  Write(p, bytes.substr(0, bytes.size() / 2));
  EXPECT_NE(ErrorOf(p).find("truncated"), std::string::npos) << ErrorOf(p);
  EXPECT_NE(ErrorOf(p).find(p), std::string::npos);

  std::string flipped = bytes;
  flipped[flipped.size() - 100] ^= 0x5A;
  Write(p, flipped);
  EXPECT_NE(ErrorOf(p).find("checksum"), std::string::npos) << ErrorOf(p);

  Write(p, "PK\x03\x04 not a checkpoint at all");
  EXPECT_NE(ErrorOf(p).find("magic"), std::string::npos) << ErrorOf(p);

  std::string other_version = bytes;
  other_version[8] = 9;
  Write(p, other_version);
  EXPECT_NE(ErrorOf(p).find("version 9"), std::string::npos) << ErrorOf(p);

  EXPECT_NE(ErrorOf(testing::TempPath("missing.abck")).find("missing.abck"), std::string::npos);
}

TEST_F(EngineCheckpoint, OtherEncoderOrWrongShapesAreRefused) {
  const std::string p = testing::TempPath("mismatch.abck");
  CheckpointContents contents = ReadCheckpoint(path_);
  contents.encoder_id = "clip-vit-b32";
  WriteCheckpoint(p, contents);
  EXPECT_NE(ErrorOf(p).find("unknown text encoder 'clip-vit-b32'"), std::string::npos)
      << ErrorOf(p);

  contents = ReadCheckpoint(path_);
  contents.config.point_feature_dim = 40;
  WriteCheckpoint(p, contents);
  EXPECT_NE(ErrorOf(p).find("shape"), std::string::npos) << ErrorOf(p);
}

TEST(EngineTraining, TinyDatasetIsOverfittedAndTrainingResumes) {
  const auto data = testing::MakeBoxDataset(4, 256, 21);
  TrainOptions o;
  o.config = TinyConfig();
  o.config.diffusion_steps = 100;
  o.encoder_id = "wordnet-v1-d256";
  o.epochs = 200;
  o.batch = 4;
  o.poses_per_pair = 32;
  o.lr = 3e-3;
  o.rotate_z = false;
  o.val_every = 0;
  o.progress = false;
  o.out_path = testing::TempPath("overfit.abck");
  std::filesystem::remove(o.out_path);
  o.log = [](const std::string&) {};
  const TrainResult r = Train(data, {}, o);
  ASSERT_EQ(r.epochs.size(), 200u);
  if (std::getenv("ENGINE_TEST_VERBOSE"))
    for (const auto& e : r.epochs)
      std::printf("epoch %d aff %.4f pose %.4f\n", e.epoch, e.loss_affordance, e.loss_pose);
  // Losses averaged over the first and the last 10 epochs (single epochs are noisy).
  auto mean = [&](size_t from, size_t to, bool pose) {
    double s = 0;
    for (size_t i = from; i < to; ++i)
      s += pose ? r.epochs[i].loss_pose : r.epochs[i].loss_affordance;
    return s / (to - from);
  };
  EXPECT_LT(mean(190, 200, false), mean(0, 10, false) / 5);
  EXPECT_LT(mean(190, 200, true), mean(0, 10, true) / 3);

  EvaluateOptions eo;
  eo.num_poses = 50;
  eo.sampler = Sampler::kDdim;
  eo.steps = 20;
  eo.progress = false;
  const EvaluationMetrics m = Evaluate(*r.model, data, eo);
  if (std::getenv("ENGINE_TEST_VERBOSE"))
    std::printf("acc %.4f miou %.4f mesm %.4f mcr %.4f\n", *m.affordance.acc,
                *m.affordance.miou_texts, *m.poses.mesm, *m.poses.mcr);
  ASSERT_TRUE(m.affordance.acc && m.affordance.miou_texts && m.poses.mcr && m.poses.mesm);
  EXPECT_GT(*m.affordance.acc, 0.95);
  EXPECT_GT(*m.affordance.miou_texts, 0.90);
  EXPECT_EQ(m.affordance.pairs, 8);
  EXPECT_EQ(m.poses.pairs_with_truth, 8);
  // The sampler reproduces the memorised poses (measured: mCR 71.9 %, mESM 0.109).
  EXPECT_GT(*m.poses.mcr, 0.50);
  EXPECT_LT(*m.poses.mesm, 0.2);

  // Resume: two more epochs continue from the saved state.
  TrainOptions more = o;
  more.epochs = 202;
  more.resume = true;
  const TrainResult r2 = Train(data, {}, more);
  EXPECT_EQ(r2.epochs.size(), 2u);
  EXPECT_EQ(r2.epochs_done, 202);
  EXPECT_NO_THROW(Model::Load(o.out_path));
}

// The pose stage: only denoiser tensors change, its loss falls, and a run stopped by the time
// limit and resumed ends bit-identical to an uninterrupted one. --init-from copies the
// backbone and head.
TEST(EngineTraining, PoseStageTrainsOnlyTheDenoiserAndResumesExactly) {
  const auto data = testing::MakeBoxDataset(4, 256, 21);
  TrainOptions o;
  o.config = TinyConfig();
  o.config.diffusion_steps = 100;
  o.config.denoiser_widths = {32, 16, 8};
  o.epochs = 2;
  o.batch = 4;
  o.val_every = 0;
  o.progress = false;
  o.log = [](const std::string&) {};
  o.out_path = testing::TempPath("pose_base.abck");
  std::filesystem::remove(o.out_path);
  Train(data, {}, o);
  const CheckpointContents base = ReadCheckpoint(o.out_path);

  auto copy_base = [&](const std::string& name) {
    const std::string p = testing::TempPath(name);
    std::filesystem::copy_file(o.out_path, p, std::filesystem::copy_options::overwrite_existing);
    return p;
  };
  TrainOptions pose = o;
  pose.resume = true;
  pose.pose_steps = 300;
  pose.pose_batch = 256;
  pose.pose_rotations = 4;
  pose.pose_val_every = 100;
  pose.out_path = copy_base("pose_full.abck");
  const TrainResult full = Train(data, {}, pose);
  EXPECT_EQ(full.pose_steps_done, 300);
  const CheckpointContents after = ReadCheckpoint(pose.out_path);
  std::map<std::string, torch::Tensor> before(base.tensors.begin(), base.tensors.end());
  int denoiser_changed = 0;
  for (const auto& [name, t] : after.tensors) {
    if (name.rfind("backbone.", 0) == 0 || name.rfind("head.", 0) == 0) {
      EXPECT_TRUE(torch::equal(t, before.at(name))) << name;
    } else if (name.rfind("denoiser.", 0) == 0) {
      denoiser_changed += !torch::equal(t, before.at(name));
    }
  }
  EXPECT_GT(denoiser_changed, 20);
  std::vector<double> window_loss;
  const nlohmann::json state = nlohmann::json::parse(after.training_state_json);
  for (const auto& e : state.at("history")) {
    if (e.contains("pose_step")) window_loss.push_back(e.at("loss_pose").get<double>());
  }
  ASSERT_EQ(window_loss.size(), 3u);
  EXPECT_LT(window_loss[2], 0.8 * window_loss[0]);

  TrainOptions stopped = pose;
  stopped.out_path = copy_base("pose_resumed.abck");
  stopped.time_limit_s = 1e-9;  // already out of time: one step, saved, stopped
  EXPECT_EQ(Train(data, {}, stopped).pose_steps_done, 1);
  stopped.time_limit_s = 0;
  EXPECT_EQ(Train(data, {}, stopped).pose_steps_done, 300);
  const CheckpointContents resumed = ReadCheckpoint(stopped.out_path);
  ASSERT_EQ(resumed.tensors.size(), after.tensors.size());
  for (size_t i = 0; i < after.tensors.size(); ++i) {
    EXPECT_EQ(resumed.tensors[i].first, after.tensors[i].first);
    EXPECT_TRUE(torch::equal(resumed.tensors[i].second, after.tensors[i].second))
        << after.tensors[i].first;
  }

  TrainOptions init = o;
  init.epochs = 0;
  init.init_from = pose.out_path;
  init.out_path.clear();
  const TrainResult fresh = Train(data, {}, init);
  std::map<std::string, torch::Tensor> trained(after.tensors.begin(), after.tensors.end());
  for (const auto& [name, t] : NamedModelTensors(*fresh.model->impl().network)) {
    if (name.rfind("backbone.", 0) == 0 || name.rfind("head.", 0) == 0) {
      EXPECT_TRUE(torch::equal(t, trained.at(name))) << name;
    }
  }
}

// Found by fuzzing (tests/fuzz/README.md): a float in an integer config field was cast with
// undefined behaviour, and a shape whose element count overflows int64 passed the size check.
TEST_F(EngineCheckpoint, HostileHeadersAreRefusedBeforeTheyAreUsed) {
  const std::string bytes = Bytes();
  uint64_t header_len = 0;
  std::memcpy(&header_len, bytes.data() + 16, 8);
  const std::string header = bytes.substr(24, header_len);
  auto with_header = [&](const std::string& from, const std::string& to) {
    std::string h = header;
    const size_t at = h.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    h.replace(at, from.size(), to);
    std::string out = bytes.substr(0, 16);
    const uint64_t n = h.size();
    out.append(reinterpret_cast<const char*>(&n), 8);
    out += h;
    out += bytes.substr(24 + header_len, bytes.size() - 24 - header_len - 4);
    const uint32_t crc = CheckpointCrc32(out.data(), out.size());
    out.append(reinterpret_cast<const char*>(&crc), 4);
    const std::string p = testing::TempPath("hostile.abck");
    Write(p, out);
    return ErrorOf(p);
  };
  EXPECT_NE(with_header("\"npoint\":32", "\"npoint\":1e300").find("expected an integer"),
            std::string::npos);
  const std::string first_shape = "\"shape\":[";
  EXPECT_NE(
      with_header(first_shape, first_shape + "4294967296,4294967296,4294967296,").find("bad shape"),
      std::string::npos);
}

// Both shipped checkpoints (assets/models/README.md) load, carry a grasp evaluator and give
// finite, unit-quaternion poses on a box, with the evaluator selection, for a seen and an unseen
// phrasing.
TEST(ShippedCheckpoints, LoadWithAnEvaluatorAndDetectOnABox) {
  const DatasetSample box = testing::MakeBoxSample(0, 2048, 5);
  for (const char* name : {"3dapnet-default.abck", "3dapnet-scans.abck"}) {
    SCOPED_TRACE(name);
    const auto model = Model::Load(std::string(AFFORDBENCH_SOURCE_DIR) + "/assets/models/" + name);
    ASSERT_TRUE(model->has_evaluator());
    DetectOptions options;
    options.num_poses = 4;
    options.sampler = Sampler::kFast;
    options.select = Selection::kEvaluator;
    options.oversample = 2;
    const Detection d = model->Detect(box.cloud.points, {"grasp", "hold the handle"}, options);
    ASSERT_EQ(d.poses.size(), 2u);
    for (size_t t = 0; t < d.poses.size(); ++t) {
      ASSERT_EQ(d.poses[t].size(), 4u);
      ASSERT_EQ(d.pose_scores[t].size(), 4u);
      EXPECT_EQ(d.candidates[t], 8);
      for (size_t k = 0; k < d.poses[t].size(); ++k) {
        const Pose7& g = d.poses[t][k];
        double norm2 = 0;
        for (int i = 0; i < 7; ++i) EXPECT_TRUE(std::isfinite(g[i]));
        for (int i = 0; i < 4; ++i) norm2 += g[i] * g[i];
        EXPECT_NEAR(norm2, 1.0, 1e-6);
        // The selection returns the best first, scores in [0, 1].
        EXPECT_GE(d.pose_scores[t][k], 0.0f);
        EXPECT_LE(d.pose_scores[t][k], 1.0f);
        if (k > 0 && d.pose_collides[t][k] == d.pose_collides[t][k - 1]) {
          EXPECT_LE(d.pose_scores[t][k], d.pose_scores[t][k - 1]);
        }
      }
      // Within 30 cm of the box: the poses are about the object, not anywhere.
      for (const Pose7& g : d.poses[t]) {
        EXPECT_LT(std::hypot(g[4], g[5], g[6] - 0.1), 0.3);
      }
    }
  }
}

}  // namespace
}  // namespace affordbench::engine
