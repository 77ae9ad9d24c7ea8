// `affordbench train | detect | evaluate` as a user runs them, on the shared tiny world (a
// 4-object dataset and a 2-epoch tiny checkpoint; cli_fixtures.h).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <vector>

#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

using clitest::Result;
using clitest::RunAffordbench;
using clitest::Slurp;
using clitest::WriteBytes;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::StartsWith;

class EngineCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { world_ = &clitest::SharedTinyWorld(); }

  void SetUp() override {
    ASSERT_TRUE(world_->ok) << world_->error;
    dir_ = clitest::MakeTempDir("enginecli");
  }
  void TearDown() override { clitest::fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  Result Run(const std::vector<std::string>& args) const {
    return RunAffordbench(args, dir_ + "/capture");
  }

  // detect with the fast sampler and few poses (model: the tiny one unless given); extra args
  // appended.
  Result Detect(const std::string& cloud, const std::vector<std::string>& texts,
                const std::string& out, std::vector<std::string> extra = {},
                const std::string& model = "") const {
    std::vector<std::string> args = {
        "detect",    "--model",   model.empty() ? world_->model : model,
        "--cloud",   cloud,       "--out",
        out,         "--poses",   "5",
        "--sampler", "ddim",      "--steps",
        "3",         "--threads", "1"};
    for (const std::string& t : texts) args.insert(args.end(), {"--text", t});
    args.insert(args.end(), extra.begin(), extra.end());
    return Run(args);
  }

  // Exit 2 with exactly one error line that names `file` and says `what`; nothing at `out`.
  static void ExpectRefused(const Result& r, const std::string& file, const std::string& what,
                            const std::string& out = "") {
    EXPECT_EQ(r.exit_code, 2) << r.Describe();
    const auto errors = r.ErrorLines();
    ASSERT_EQ(errors.size(), 1u) << r.Describe();
    EXPECT_THAT(errors[0], StartsWith("affordbench: error: " + file));
    EXPECT_THAT(errors[0], HasSubstr(what));
    if (!out.empty()) {
      EXPECT_FALSE(clitest::fs::exists(out)) << out;
    }
  }

  static const clitest::TinyWorld* world_;
  std::string dir_;
};

const clitest::TinyWorld* EngineCli::world_ = nullptr;

// An ascii PLY cloud of n points on a 5 cm sphere-ish shell (no labels).
std::string AsciiCloud(int n) {
  std::string ply = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(n) +
                    "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  for (int i = 0; i < n; ++i) {
    const double a = 0.37 * i, b = 0.11 * i;
    ply += std::to_string(0.05 * std::cos(a) * std::sin(b)) + " " +
           std::to_string(0.05 * std::sin(a) * std::sin(b)) + " " +
           std::to_string(0.05 * std::cos(b)) + "\n";
  }
  return ply;
}

TEST_F(EngineCli, DetectFastSamplerTakesTenStepsByDefaultAndRepeatsItself) {
  const std::string cloud = Path("cloud.ply");
  WriteBytes(cloud, AsciiCloud(300));
  std::vector<json> outs;
  for (const char* threads : {"1", "2"}) {
    const std::string out = Path(std::string("fast") + threads + ".json");
    const Result r =
        Run({"detect", "--model", world_->model, "--cloud", cloud, "--text", "grasp", "--poses",
             "70", "--sampler", "fast", "--threads", threads, "--out", out});
    ASSERT_EQ(r.exit_code, 0) << r.Describe();
    outs.push_back(json::parse(Slurp(out)));
  }
  EXPECT_EQ(outs[0]["sampler"]["name"], "fast");
  EXPECT_EQ(outs[0]["sampler"]["steps"], 10);
  ASSERT_EQ(outs[0]["poses"][0]["poses"].size(), 70u);
  EXPECT_EQ(outs[0]["poses"], outs[1]["poses"]);  // same seed; the thread count does not matter
}

TEST_F(EngineCli, DetectWritesTheDocumentedJsonInCloudOrder) {
  // 1000 points (not the network's 2048): scores and masks must still come one per input point.
  const std::string cloud = Path("cloud.ply");
  WriteBytes(cloud, AsciiCloud(1000));
  const Result r = Detect(cloud, {"grasp", "wrap grasp"}, Path("d.json"));
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  const json j = json::parse(Slurp(Path("d.json")));

  ASSERT_EQ(j["texts"], json({"grasp", "wrap grasp"}));
  ASSERT_EQ(j["affordance"].size(), 2u);
  ASSERT_EQ(j["poses"].size(), 2u);
  for (size_t t = 0; t < 2; ++t) {
    const json& a = j["affordance"][t];
    EXPECT_EQ(a["text"], j["texts"][t]);
    ASSERT_EQ(a["scores"].size(), 1000u);
    ASSERT_EQ(a["mask"].size(), 1000u);
    for (size_t i = 0; i < 1000; ++i) {
      const double score = a["scores"][i].get<double>();
      const int mask = a["mask"][i].get<int>();
      ASSERT_TRUE(score >= 0.0 && score <= 1.0) << "score " << i << " = " << score;
      ASSERT_TRUE(mask == 0 || mask == 1);
      // mask = argmax over {none, text}, scores = softmax: they agree away from the tie.
      if (std::abs(score - 0.5) > 1e-6) {
        ASSERT_EQ(mask, score > 0.5 ? 1 : 0) << "point " << i;
      }
    }
    const json& p = j["poses"][t];
    EXPECT_EQ(p["text"], j["texts"][t]);
    ASSERT_EQ(p["poses"].size(), 5u);
    for (const json& pose : p["poses"]) {
      ASSERT_EQ(pose.size(), 7u);
      const double qx = pose[0], qy = pose[1], qz = pose[2], qw = pose[3];
      EXPECT_NEAR(qx * qx + qy * qy + qz * qz + qw * qw, 1.0, 1e-9);
      EXPECT_GE(qw, 0.0);
      for (int k = 4; k < 7; ++k) EXPECT_TRUE(std::isfinite(pose[k].get<double>()));
    }
  }
  const json& timing = j["timing_ms"];
  for (const char* key : {"text", "points", "affordance", "sampling", "total"}) {
    ASSERT_TRUE(timing.contains(key) && timing[key].is_number()) << key;
    EXPECT_GE(timing[key].get<double>(), 0.0) << key;
  }
  EXPECT_GE(timing["total"].get<double>(), timing["sampling"].get<double>());
  EXPECT_THAT(r.out, HasSubstr("2 texts, 1000 points, 5 poses each"));
}

TEST_F(EngineCli, SameSeedGivesIdenticalJsonAndAnotherSeedOtherPoses) {
  ASSERT_EQ(Detect(world_->cloud, {"grasp"}, Path("a.json"), {"--seed", "7"}).exit_code, 0);
  ASSERT_EQ(Detect(world_->cloud, {"grasp"}, Path("b.json"), {"--seed", "7"}).exit_code, 0);
  ASSERT_EQ(Detect(world_->cloud, {"grasp"}, Path("c.json"), {"--seed", "8"}).exit_code, 0);
  json a = json::parse(Slurp(Path("a.json"))), b = json::parse(Slurp(Path("b.json"))),
       c = json::parse(Slurp(Path("c.json")));
  for (json* j : {&a, &b, &c}) j->erase("timing_ms");  // wall times, measured in-process
  EXPECT_EQ(a, b);
  EXPECT_EQ(a["affordance"], c["affordance"]);  // the map does not depend on the sampling seed
  EXPECT_NE(a["poses"], c["poses"]);
}

TEST_F(EngineCli, UnicodeAndJsonSpecialTextsRoundTripExactly) {
  // Any phrase is a valid query (unknown words fall back to character n-grams); the JSON must
  // carry it back byte for byte.
  const std::vector<std::string> texts = {"держать ручку", "把手", "grasp \"the\" \\handle\\ 🍵"};
  const Result r = Detect(world_->cloud, texts, Path("u.json"));
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  const json j = json::parse(Slurp(Path("u.json")));
  ASSERT_EQ(j["texts"].size(), 3u);
  for (size_t t = 0; t < texts.size(); ++t) {
    EXPECT_EQ(j["texts"][t].get<std::string>(), texts[t]);
    EXPECT_EQ(j["affordance"][t]["text"].get<std::string>(), texts[t]);
    EXPECT_EQ(j["poses"][t]["text"].get<std::string>(), texts[t]);
    EXPECT_EQ(j["affordance"][t]["scores"].size(), 2048u);
  }
}

TEST_F(EngineCli, BlankTextIsRefused) {
  // An empty query asks for nothing: the encoder would return an arbitrary embedding and the
  // map and poses would be noise presented as an answer. Refuse it, naming the option (the
  // empty string itself is the catalogue's detect_EmptyAffordanceText).
  ExpectRefused(Detect(world_->cloud, {"grasp", " \t "}, Path("e.json")), "--text", "empty",
                Path("e.json"));
}

TEST_F(EngineCli, EvaluateJsonHasThePaperMetrics) {
  const Result r =
      Run({"evaluate", "--model", world_->model, "--data", world_->dataset, "--split", "all",
           "--poses", "4", "--sampler", "ddim", "--steps", "2", "--threads", "1", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  const json j = json::parse(r.out);
  EXPECT_EQ(j["split"], "all");
  EXPECT_GT(j["pairs"].get<int>(), 0);
  for (const char* key : {"acc", "macc", "miou_texts", "miou_pairs", "mcr"}) {
    ASSERT_TRUE(j.contains(key) && j[key].is_number()) << key;
    EXPECT_GE(j[key].get<double>(), 0.0) << key;
    EXPECT_LE(j[key].get<double>(), 100.0) << key;  // percentages, as in the paper's table
  }
  ASSERT_TRUE(j.contains("mesm"));  // a distance; null when no pair has poses within 1.0
  EXPECT_TRUE(j["mesm"].is_null() || j["mesm"].get<double>() >= 0.0);
}

TEST_F(EngineCli, TrainResumeContinuesFromTheCheckpoint) {
  const std::string ckpt = Path("resume.abck"), weights = Path("weights.abck");
  clitest::fs::copy_file(world_->model, ckpt);  // 2 epochs done
  const Result r =
      Run({"train", "--data", world_->dataset, "--out", ckpt, "--config", "tiny", "--epochs", "3",
           "--threads", "1", "--val-every", "0", "--resume", "--export", weights});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  EXPECT_THAT(r.out, HasSubstr("trained 1 epochs (3 in total)"));
  EXPECT_THAT(r.err, HasSubstr("resuming " + ckpt + " after epoch 2"));
  EXPECT_NE(clitest::FileChecksum(ckpt), clitest::FileChecksum(world_->model));
  // Both the continued training checkpoint and the exported weights are valid models.
  EXPECT_EQ(Detect(world_->cloud, {"grasp"}, Path("r.json"), {}, ckpt).exit_code, 0);
  EXPECT_EQ(Detect(world_->cloud, {"grasp"}, Path("w.json"), {}, weights).exit_code, 0);
  EXPECT_LT(clitest::fs::file_size(weights), clitest::fs::file_size(ckpt));  // no Adam state

  // A weights-only checkpoint has nothing to resume from: refused by name, left unchanged.
  const uint64_t before = clitest::FileChecksum(weights);
  ExpectRefused(Run({"train", "--data", world_->dataset, "--out", weights, "--config", "tiny",
                     "--epochs", "4", "--threads", "1", "--resume"}),
                weights, "training_state");
  EXPECT_EQ(clitest::FileChecksum(weights), before);
}

// Truncated, corrupted and other-version checkpoints, a missing --model file, NaN/Inf and 0 or
// 10^6+1 points in the cloud, an empty --text and a full disk are cases of the bad-input
// catalogue (tests/cli/bad_inputs_test.cpp, detect_* / evaluate_* / train_*), which also checks
// that nothing is left behind; so is evaluate on an empty split (evaluate_EmptySplit: exit 2, the
// metrics of nothing are undefined, not 0 %).

// --select raw is the default (the same poses, no per-pose scores); --select evaluator writes a
// score and a collision flag per returned pose, or, on a checkpoint without a grasp evaluator,
// is refused naming --select with nothing written. --help documents the three flags.
TEST_F(EngineCli, DetectSelectRawIsTheDefaultAndEvaluatorAddsScoresAndCollisionFlags) {
  const std::string cloud = Path("cloud.ply");
  WriteBytes(cloud, AsciiCloud(300));
  ASSERT_EQ(Detect(cloud, {"grasp"}, Path("default.json")).exit_code, 0);
  const Result raw = Detect(cloud, {"grasp"}, Path("raw.json"), {"--select", "raw"});
  ASSERT_EQ(raw.exit_code, 0) << raw.Describe();
  const json d = json::parse(Slurp(Path("default.json")));
  const json r = json::parse(Slurp(Path("raw.json")));
  EXPECT_EQ(r["poses"], d["poses"]);
  EXPECT_EQ(r["selection"]["name"], "raw");
  EXPECT_FALSE(r["poses"][0].contains("scores"));
  EXPECT_TRUE(r["timing_ms"].contains("select"));

  const Result e = Detect(cloud, {"grasp", "pour"}, Path("e.json"),
                          {"--select", "evaluator", "--oversample", "3", "--refine-steps", "1"});
  if (e.exit_code == 0) {  // the checkpoint carries a grasp evaluator
    const json j = json::parse(Slurp(Path("e.json")));
    EXPECT_EQ(j["selection"]["name"], "evaluator");
    EXPECT_EQ(j["selection"]["oversample"], 3);
    EXPECT_EQ(j["selection"]["refine_steps"], 1);
    EXPECT_EQ(j["selection"]["pool_steps"], 6);  // 60 % of the fast sampler's 10
    EXPECT_EQ(j["selection"]["pool_guidance"], 0.0);
    EXPECT_GT(j["selection"]["collision_boxes"].get<int>(), 0);
    ASSERT_EQ(j["poses"].size(), 2u);
    for (const json& p : j["poses"]) {
      ASSERT_EQ(p["poses"].size(), 5u);
      ASSERT_EQ(p["scores"].size(), 5u);
      ASSERT_EQ(p["collides"].size(), 5u);
      EXPECT_EQ(p["candidates"], 15);
      for (const json& score : p["scores"]) {
        EXPECT_TRUE(score.get<double>() >= 0 && score.get<double>() <= 1) << score;
      }
    }
  } else {
    ExpectRefused(e, world_->model, "--select: this checkpoint has no grasp evaluator",
                  Path("e.json"));
  }
  const Result help = Run({"detect", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  for (const char* flag :
       {"--select", "--oversample", "--refine-steps", "--pool-steps", "--pool-guidance"}) {
    EXPECT_THAT(help.out, HasSubstr(flag)) << flag;
  }
}

TEST_F(EngineCli, EveryEngineCommandHasHelp) {
  for (const char* command : {"train", "detect", "evaluate"}) {
    const Result r = Run({command, "--help"});
    EXPECT_EQ(r.exit_code, 0) << command;
    EXPECT_THAT(r.out, HasSubstr("Usage: affordbench " + std::string(command))) << command;
  }
}

}  // namespace
}  // namespace affordbench
