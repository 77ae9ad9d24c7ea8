// Replay digests, the two-sided statistics and the regression benchmark's comparison
// (metrics/bench.h) on small stores made here; each check is shown to fail when it must.
#include "affordbench/metrics/bench.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/grasp_stats.h"
#include "affordbench/metrics/store.h"
#include "test_fixtures.h"

namespace affordbench::metrics {
namespace {

using ::testing::HasSubstr;
using testing::TempDir;
using testing::TestRun;
using testing::TestTrial;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void Sql(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* error = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error);
  EXPECT_EQ(rc, SQLITE_OK) << (error ? error : "") << " in " << sql;
  sqlite3_free(error);
  sqlite3_close(db);
}

TEST(Digest, EveryBitOfADeterministicOutputCountsAndWallTimeDoesNot) {
  const TrialRecord a = TestTrial(1, "mug_1", "grasp", 2);
  const std::string digest = TrialOutputDigest(a);
  EXPECT_EQ(digest.size(), 16u);
  TrialRecord b = a;
  b.wall_time_s += 1.0;
  EXPECT_EQ(TrialOutputDigest(b), digest) << "wall time is not deterministic";
  b = a;
  b.object_translation_m = std::nextafter(a.object_translation_m, 1.0);
  EXPECT_NE(TrialOutputDigest(b), digest);
  b = a;
  b.contacts_final[0].impulse = std::nextafter(a.contacts_final[0].impulse, 0.0);
  EXPECT_NE(TrialOutputDigest(b), digest);
  b = a;
  b.outcome = kOutcomeSlipped == a.outcome ? kOutcomeSuccess : kOutcomeSlipped;
  EXPECT_NE(TrialOutputDigest(b), digest);
  // A contact moved from one phase to the other is a different output.
  b = a;
  b.contacts_final.push_back(b.contacts_after_close.back());
  b.contacts_after_close.pop_back();
  EXPECT_NE(TrialOutputDigest(b), digest);

  Pose7 pose = a.X_OG;
  const std::string input = TrialInputDigest("asset", "gripper", "protocol", pose);
  pose[4] = std::nextafter(pose[4], 1.0);
  EXPECT_NE(TrialInputDigest("asset", "gripper", "protocol", pose), input);
  EXPECT_NE(TrialInputDigest("asset2", "gripper", "protocol", a.X_OG), input);
  EXPECT_NE(TrialInputDigest("asset", "gripper", "protocol2", a.X_OG), input);
  // Length-prefixed strings: moving a character between fields changes the digest.
  EXPECT_NE(TrialInputDigest("asse", "tgripper", "protocol", a.X_OG), input);
}

TEST(Digest, TheRunDigestDoesNotDependOnTheOrderTrialsCameIn) {
  std::vector<TrialRecord> trials;
  for (int i = 0; i < 4; ++i) trials.push_back(TestTrial(1, "mug_1", "grasp", i));
  for (TrialRecord& t : trials) t.output_digest = TrialOutputDigest(t);
  const std::string digest = RunDigest(trials, {}, {});
  std::swap(trials[0], trials[3]);
  EXPECT_EQ(RunDigest(trials, {}, {}), digest);
  trials[1].outcome = "empty";
  trials[1].output_digest = TrialOutputDigest(trials[1]);
  EXPECT_NE(RunDigest(trials, {}, {}), digest);
}

TEST(Statistics, FisherExactTestMatchesHandComputedValues) {
  // Values from the hypergeometric law summed by hand (python, math.comb).
  EXPECT_NEAR(FisherExactTwoSided(3, 4, 1, 4), 0.4857142857142857, 1e-12);  // the tea tasting
  EXPECT_NEAR(FisherExactTwoSided(37, 48, 25, 48), 0.018260822389375785, 1e-12);
  EXPECT_NEAR(FisherExactTwoSided(12, 48, 7, 48), 0.305599461993214, 1e-12);
  EXPECT_NEAR(FisherExactTwoSided(0, 5, 5, 5), 0.007936507936507936, 1e-12);
  EXPECT_NEAR(FisherExactTwoSided(103, 128, 128, 128), 1.6271487403530033e-08, 1e-15);
  EXPECT_NEAR(FisherExactTwoSided(10, 20, 10, 20), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(FisherExactTwoSided(3, 4, 1, 4), FisherExactTwoSided(1, 4, 3, 4));
  EXPECT_DOUBLE_EQ(FisherExactTwoSided(3, 0, 1, 4), 1.0);
}

TEST(Statistics, HolmRejectsStepDown) {
  // Sorted 0.005 < 0.05/4 and 0.01 < 0.05/3 are rejected; 0.03 >= 0.05/2 stops.
  EXPECT_EQ(HolmReject({0.01, 0.04, 0.03, 0.005}, 0.05),
            (std::vector<bool>{true, false, false, true}));
  EXPECT_EQ(HolmReject({0.2, 0.3}, 0.05), (std::vector<bool>{false, false}));
  EXPECT_TRUE(HolmReject({}, 0.05).empty());
}

TEST(Statistics, SmallestDetectableChangeIsTheFirstSignificantCount) {
  DetectableCounts d = SmallestDetectableChange(24, 48, 0.05);
  EXPECT_EQ(d.k_down, 13);
  EXPECT_EQ(d.k_up, 35);
  d = SmallestDetectableChange(103, 128, 0.05 / 6);
  EXPECT_EQ(d.k_down, 83);
  EXPECT_EQ(d.k_up, 119);
  d = SmallestDetectableChange(2, 3, 0.05);  // too few trials to detect anything
  EXPECT_EQ(d.k_down, -1);
  EXPECT_EQ(d.k_up, 4);
}

constexpr const char* kGripperHash = "gripper-hash";

// A complete schema-v3 run: objects mug_1 and knife_1, texts grasp and cut, `poses` trials per
// pair (success on even pose indices), as the runner writes it. With `function` (function-v1
// on), cut's held trials pass their test on pose indices 0, 4, 8 and are dropped otherwise.
// With `evaluator`, the run trialled selections [raw, evaluator]: every map and trial again
// under the evaluator selection, whose trials all succeed.
void MakeBenchStore(const std::string& path, int poses = 10, bool function = false,
                    bool evaluator = false) {
  ResultsStore store(path);
  RunInfo info = TestRun();
  if (evaluator) info.selections = {kSelectionRaw, kSelectionEvaluator};
  const int64_t run = store.OpenRun(info);
  RunReplayInfo replay{kGripperHash,
                       "shake-v2",
                       2,
                       R"({"cpu_model": "Test CPU", "torch": "1"})",
                       "",
                       R"({"trials_measured": 40, "trial_cost_ratio": 40.0,
                       "trial_cpu_cost_ratio": 30.0, "detect_cost_ratio": 12.0,
                       "detect_cpu_cost_ratio": 9.0, "trials_per_s": 10.0})"};
  store.PutRunReplay(run, replay);
  for (const std::string object : {"knife_1", "mug_1"}) {
    store.PutObjectAssetHash(run, object, "asset-" + object);
    ObjectCloudRecord cloud{object, "mug", {}};
    for (int i = 0; i < 8; ++i) cloud.points.emplace_back(0.01f * i, 0, 0);
    store.PutObjectCloud(run, cloud);
    for (const std::string text : {"cut", "grasp"}) {
      AffordanceMapRecord map;
      map.object_id = object;
      map.text = text;
      map.predicted = {1, 1, 1, 1, 0, 0, 0, 0};
      map.scores = std::vector<float>(8, 0.5f);
      map.gt_region = {1, 1, 1, 0, 0, 0, 0, 0};
      map.gt_grasp_region = map.gt_region;
      store.PutAffordanceMap(run, map);
      if (evaluator) {
        AffordanceMapRecord e = map;
        e.selection = kSelectionEvaluator;
        e.pose_scores = {0.5f};
        e.pose_collides = {0};
        e.candidates = 4;
        store.PutAffordanceMap(run, e);
        for (int i = 0; i < poses; ++i) {
          TrialRecord t = TestTrial(run, object, text, i);
          t.key.selection = kSelectionEvaluator;
          t.outcome = kOutcomeSuccess;
          t.input_digest = TrialInputDigest("asset-" + object, kGripperHash, info.protocol, t.X_OG);
          t.output_digest = TrialOutputDigest(t);
          store.InsertTrial(t);
        }
      }
      for (int i = 0; i < poses; ++i) {
        TrialRecord t = TestTrial(run, object, text, i);
        if (function) {
          t.function_test = text == "cut" ? "cut" : kFunctionTestGraspType;
          if (text == "cut" && t.success()) {
            t.functional_outcome = i % 4 == 0 ? kFunctionalPass : kFunctionalFailDropped;
            t.function_clearance_m = 0.015;
          }
        }
        t.input_digest = TrialInputDigest("asset-" + object, kGripperHash, info.protocol, t.X_OG);
        t.output_digest = TrialOutputDigest(t);
        store.InsertTrial(t);
      }
    }
  }
  replay.run_digest =
      RunDigest(store.LoadTrials(run), store.LoadAffordanceMaps(run), store.LoadObjectClouds(run));
  store.PutRunReplay(run, replay);
}

TEST(Bench, ARunEqualsItselfBitForBitThroughItsBaselineFile) {
  TempDir dir;
  MakeBenchStore(dir / "a.sqlite");
  const BenchFacts facts = LoadBenchFacts(dir / "a.sqlite", "run-a");
  ASSERT_EQ(facts.trials.size(), 40u);
  ASSERT_EQ(facts.affordances.size(), 2u);
  EXPECT_EQ(facts.affordances[0].text, "cut");
  EXPECT_EQ(facts.affordances[0].trials, 20);
  EXPECT_EQ(facts.affordances[0].successes, 10);
  EXPECT_EQ(facts.protocol_name, "shake-v2");
  EXPECT_EQ(facts.fingerprint.at("cpu_model"), "Test CPU");
  const BenchFacts back = BenchFactsFromJson(BenchFactsToJson(facts), "baseline.json");
  EXPECT_EQ(back.run_digest, facts.run_digest);
  EXPECT_EQ(back.trials.size(), facts.trials.size());
  EXPECT_EQ(back.trials[5].output_digest, facts.trials[5].output_digest);
  EXPECT_EQ(BenchFactsToJson(back), BenchFactsToJson(facts));
  const BenchVerdict v = CompareBench(back, facts, {});
  EXPECT_TRUE(v.bit_identical);
  EXPECT_TRUE(v.digest_expected);
  EXPECT_TRUE(v.failures.empty()) << v.text;
  EXPECT_THAT(v.text, HasSubstr("bit-identical"));
  // A second store made the same way has the same digest.
  MakeBenchStore(dir / "b.sqlite");
  EXPECT_EQ(LoadBenchFacts(dir / "b.sqlite", "run-a").run_digest, facts.run_digest);
}

TEST(Bench, AStoreEditedAfterTheRunIsRefused) {
  TempDir dir;
  MakeBenchStore(dir / "a.sqlite");
  Sql(dir / "a.sqlite",
      "UPDATE trials SET outcome = 'success' WHERE object_id = 'mug_1' AND pose_index = 1 AND "
      "affordance = 'grasp'");
  EXPECT_THAT(ErrorOf([&] { LoadBenchFacts(dir / "a.sqlite", "run-a"); }),
              HasSubstr("trials[mug_1, grasp, pose 1]: stored output digest does not match"));
  MakeBenchStore(dir / "b.sqlite");
  Sql(dir / "b.sqlite", "UPDATE trials SET tx = tx + 1e-9 WHERE trial_id = 3");
  EXPECT_THAT(ErrorOf([&] { LoadBenchFacts(dir / "b.sqlite", "run-a"); }),
              HasSubstr("stored input digest does not match"));
  MakeBenchStore(dir / "c.sqlite");
  Sql(dir / "c.sqlite", "DELETE FROM contacts WHERE trial_id = 2 AND seq = 0");
  EXPECT_THAT(ErrorOf([&] { LoadBenchFacts(dir / "c.sqlite", "run-a"); }),
              HasSubstr("output digest does not match"));
}

// The comparisons of issue 14: each changed run fails with its own message.
class BenchChecks : public ::testing::Test {
 protected:
  void SetUp() override {
    MakeBenchStore(dir_ / "a.sqlite");
    base_ = LoadBenchFacts(dir_ / "a.sqlite", "run-a");
  }
  std::string Failures(const BenchFacts& now, const BenchOptions& options = {}) {
    const BenchVerdict v = CompareBench(base_, now, options);
    std::string all;
    for (const std::string& f : v.failures) all += f + "\n";
    return all;
  }
  TempDir dir_;
  BenchFacts base_;
};

TEST_F(BenchChecks, InflatedSuccessesFailAsBetterAndDeflatedAsWorse) {
  BenchFacts now = base_;
  now.run_digest = "other";
  now.affordances[1].successes = 20;  // grasp: 10/20 -> 20/20, p = 0.0002
  std::string failures = Failures(now);
  EXPECT_THAT(failures, HasSubstr("grasp success better: 10/20  50.0% -> 20/20 100.0%"));
  EXPECT_THAT(failures, HasSubstr("update the baseline with --update-baseline if intended"));
  now.affordances[1].successes = 0;
  now.affordances[1].consistent = 0;
  failures = Failures(now);
  EXPECT_THAT(failures, HasSubstr("grasp success worse"));
  // 10/20 -> 13/20 is within chance (p = 0.5): no failure.
  now = base_;
  now.affordances[1].successes = 13;
  EXPECT_EQ(Failures(now), "");
}

TEST_F(BenchChecks, AMissingPairAndFewerTrialsFail) {
  BenchFacts now = base_;
  std::vector<BenchTrial> kept;
  for (const BenchTrial& t : now.trials) {
    if (!(t.object == "mug_1" && t.query == "cut")) kept.push_back(t);
  }
  now.trials = kept;
  EXPECT_THAT(Failures(now), HasSubstr("pair missing: (mug_1, cut) had 10 trials in the baseline"));
  now = base_;
  now.trials.pop_back();
  EXPECT_THAT(Failures(now),
              HasSubstr("trial count differs: (mug_1, grasp) 10 in the baseline, 9 now"));
}

TEST_F(BenchChecks, ASlowerCalibratedTrialCostFailsAndMachineSpeedDoesNot) {
  BenchFacts now = base_;
  now.performance.trial_cost_ratio = 40.0 * 1.6;
  EXPECT_THAT(Failures(now), HasSubstr("trial cost (wall, trials/s) slower: 40.00 -> 64.00"));
  EXPECT_EQ(Failures(now, {0.05, 0.02, 2.0}), "") << "a looser --tolerance passes";
  now = base_;
  now.performance.trials_per_s = 1.0;  // a ten times slower machine, same calibrated cost
  EXPECT_EQ(Failures(now), "");
  now.performance.detect_cost_ratio = 12.0 * 2;  // shown, not gated: too noisy (bench.cpp)
  EXPECT_EQ(Failures(now), "");
  now.performance.detect_cpu_cost_ratio = 9.0 * 2;
  EXPECT_THAT(Failures(now), HasSubstr("detect cost (thread CPU) slower"));
  now = base_;
  now.performance.trial_cpu_cost_ratio = 30.0 * 1.6;
  EXPECT_THAT(Failures(now), HasSubstr("trial cost (thread CPU) slower"));
}

TEST_F(BenchChecks, MapIouIsCheckedBothWays) {
  BenchFacts now = base_;
  ASSERT_TRUE(base_.affordances[0].map_iou.has_value());
  now.affordances[0].map_iou = *base_.affordances[0].map_iou + 0.05;
  EXPECT_THAT(Failures(now), HasSubstr("cut map IoU better"));
  now.affordances[0].map_iou = *base_.affordances[0].map_iou - 0.05;
  EXPECT_THAT(Failures(now), HasSubstr("cut map IoU worse"));
}

TEST_F(BenchChecks, DifferingTrialsAreListedWithWhatChanged) {
  BenchFacts now = base_;
  now.run_digest = "changed";
  now.trials[2].outcome = "empty";
  now.trials[2].output_digest = "x";
  now.trials[3].pose_digest = now.trials[3].input_digest = "y";
  now.fingerprint["cpu_model"] = "Other CPU";
  const BenchVerdict v = CompareBench(base_, now, {});
  EXPECT_FALSE(v.bit_identical);
  EXPECT_FALSE(v.digest_expected);
  EXPECT_THAT(v.text, HasSubstr("2 of 40 trials (1 with another outcome) and 0 of 4 maps differ"));
  EXPECT_THAT(v.text, HasSubstr("knife_1 · cut · pose 2: same inputs, outputs changed; outcome "
                                "success -> empty"));
  EXPECT_THAT(v.text, HasSubstr("knife_1 · cut · pose 3: inputs changed (pose bits"));
  EXPECT_THAT(v.text, HasSubstr("cpu_model: \"Test CPU\" -> \"Other CPU\""));
  EXPECT_THAT(v.text, HasSubstr("the statistical checks decide"));
}

TEST_F(BenchChecks, AnotherProtocolOrPhysicsVersionIsRefused) {
  EXPECT_NO_THROW(CheckComparable(base_, "b.json", "shake-v2", 2));
  EXPECT_THAT(ErrorOf([&] { CheckComparable(base_, "b.json", "shake-v2", 3); }),
              HasSubstr("b.json: protocol: recorded with protocol shake-v2 on physics version 2; "
                        "this run is shake-v2 on physics version 3"));
  EXPECT_THAT(ErrorOf([&] { CheckComparable(base_, "b.json", "shake-v1", 2); }),
              HasSubstr("not comparable"));
}

TEST(Bench, FunctionalSuccessIsGuardedByTheSameFisherTest) {
  TempDir dir;
  MakeBenchStore(dir / "f.sqlite", 10, true);
  const BenchFacts base = LoadBenchFacts(dir / "f.sqlite", "run-a");
  EXPECT_TRUE(base.function_v1);
  ASSERT_EQ(base.affordances[0].text, "cut");
  EXPECT_EQ(base.affordances[0].function_tested, 20);
  EXPECT_EQ(base.affordances[0].functional, 6);  // poses 0, 4, 8 of both objects
  // grasp-type: functional success is consistent success.
  EXPECT_EQ(base.affordances[1].functional, base.affordances[1].consistent);
  const BenchFacts back = BenchFactsFromJson(BenchFactsToJson(base), "f.json");
  EXPECT_TRUE(back.function_v1);
  EXPECT_EQ(back.affordances[0].functional, 6);
  EXPECT_EQ(back.affordances[0].function_tested, 20);
  BenchVerdict v = CompareBench(back, base, {});
  EXPECT_TRUE(v.failures.empty()) << v.text;
  EXPECT_THAT(v.text, HasSubstr("cut                functional"));
  EXPECT_THAT(v.text, HasSubstr("shake-v2 + function-v1"));
  BenchFacts now = base;
  now.affordances[0].functional = 0;  // 6/20 -> 0/20, p = 0.02 alone; Holm over 6 tests
  now.affordances[0].successes = 10;
  now.affordances[0].function_tested = 20;
  v = CompareBench(base, now, {0.2});
  EXPECT_THAT(v.failures.empty() ? "" : v.failures[0],
              HasSubstr("cut functional worse: 6/20  30.0% -> 0/20   0.0%"));
  // The digests of a run with the test depend on its verdicts; without it they do not.
  MakeBenchStore(dir / "off.sqlite");
  EXPECT_NE(LoadBenchFacts(dir / "off.sqlite", "run-a").run_digest, base.run_digest);
}

TEST(Bench, ABaselineWithFunctionV1OnOneSideOnlyIsRefused) {
  TempDir dir;
  MakeBenchStore(dir / "on.sqlite", 4, true);
  MakeBenchStore(dir / "off.sqlite", 4);
  const BenchFacts on = LoadBenchFacts(dir / "on.sqlite", "run-a");
  const BenchFacts off = LoadBenchFacts(dir / "off.sqlite", "run-a");
  EXPECT_FALSE(off.function_v1);
  EXPECT_NO_THROW(CheckComparable(on, "on.json", "shake-v2", 2, true));
  EXPECT_NO_THROW(CheckComparable(off, "off.json", "shake-v2", 2, false));
  EXPECT_THAT(ErrorOf([&] { CheckComparable(on, "on.json", "shake-v2", 2, false); }),
              HasSubstr("on.json: protocol.function_v1: recorded with the functional test "
                        "(function-v1) enabled; this run has it off"));
  EXPECT_THAT(ErrorOf([&] { CheckComparable(off, "off.json", "shake-v2", 2, true); }),
              HasSubstr("recorded with the functional test (function-v1) off; this run has it "
                        "enabled"));
  // A version-2 baseline predates function-v1: read as off.
  nlohmann::json doc = nlohmann::json::parse(BenchFactsToJson(off));
  doc["version"] = 2;
  doc["protocol"].erase("function_v1");
  const BenchFacts v2 = BenchFactsFromJson(doc.dump(), "v2.json");
  EXPECT_FALSE(v2.function_v1);
  EXPECT_EQ(v2.run_digest, off.run_digest);
  EXPECT_THAT(ErrorOf([&] { CheckComparable(v2, "v2.json", "shake-v2", 2, true); }),
              HasSubstr("not comparable"));
}

// A run of [raw, evaluator] is benched per selection: each selection's rates against the same
// selection's in the baseline; a baseline of other selections is refused; a version-3 baseline
// (before selections) reads as raw only.
TEST(Bench, EachSelectionIsComparedWithTheSameSelectionOfTheBaseline) {
  TempDir dir;
  MakeBenchStore(dir / "both.sqlite", 10, false, true);
  MakeBenchStore(dir / "raw.sqlite", 10);
  const BenchFacts both = LoadBenchFacts(dir / "both.sqlite", "run-a");
  const BenchFacts raw = LoadBenchFacts(dir / "raw.sqlite", "run-a");
  EXPECT_EQ(both.selections, (std::vector<std::string>{"raw", "evaluator"}));
  EXPECT_EQ(raw.selections, std::vector<std::string>{"raw"});
  ASSERT_EQ(both.trials.size(), 80u);
  ASSERT_EQ(both.affordances.size(), 4u);
  EXPECT_EQ(both.affordances[0].selection, "raw");
  EXPECT_EQ(both.affordances[0].successes, 10);
  EXPECT_EQ(both.affordances[2].selection, "evaluator");
  EXPECT_EQ(both.affordances[2].text, "cut");
  EXPECT_EQ(both.affordances[2].successes, 20);
  EXPECT_NE(both.run_digest, raw.run_digest);
  // The raw half of the two-selection run is the raw-only run's, trial for trial.
  std::map<std::string, std::string> raw_outputs;
  for (const BenchTrial& t : raw.trials) {
    raw_outputs[t.object + t.query + std::to_string(t.pose_index)] = t.output_digest;
  }
  int raw_trials = 0;
  for (const BenchTrial& t : both.trials) {
    if (t.selection != "raw") continue;
    ++raw_trials;
    EXPECT_EQ(t.output_digest, raw_outputs.at(t.object + t.query + std::to_string(t.pose_index)));
  }
  EXPECT_EQ(raw_trials, 40);
  // Through the baseline file (version 4) and back.
  const BenchFacts back = BenchFactsFromJson(BenchFactsToJson(both), "both.json");
  EXPECT_EQ(back.selections, both.selections);
  EXPECT_EQ(back.affordances[3].selection, "evaluator");
  EXPECT_EQ(back.trials.size(), 80u);
  EXPECT_EQ(BenchFactsToJson(back), BenchFactsToJson(both));
  BenchVerdict v = CompareBench(back, both, {});
  EXPECT_TRUE(v.bit_identical);
  EXPECT_TRUE(v.failures.empty()) << v.text;
  EXPECT_THAT(v.text, HasSubstr("grasp [evaluator]"));
  // The evaluator's grasp rate falling fails as its own row; raw's is untouched.
  BenchFacts worse = both;
  for (BenchAffordance& a : worse.affordances) {
    if (a.selection == "evaluator" && a.text == "grasp") a.successes = a.consistent = 2;
  }
  v = CompareBench(both, worse, {});
  ASSERT_FALSE(v.failures.empty()) << v.text;
  EXPECT_THAT(v.failures[0], HasSubstr("grasp [evaluator] success worse: 20/20 100.0% -> 2/20"));
  for (const std::string& f : v.failures) EXPECT_THAT(f, HasSubstr("[evaluator]"));
  // Another selection list is refused before anything runs.
  EXPECT_NO_THROW(CheckComparable(both, "both.json", "shake-v2", 2, false, both.selections));
  EXPECT_THAT(ErrorOf([&] {
                CheckComparable(raw, "raw.json", "shake-v2", 2, false, {"raw", "evaluator"});
              }),
              HasSubstr("raw.json: selections: recorded with pose selections raw; this run has "
                        "raw, evaluator"));
  // A version-3 baseline predates selections: raw only, and compares with a raw-only run.
  nlohmann::json doc = nlohmann::json::parse(BenchFactsToJson(raw));
  doc["version"] = 3;
  doc.erase("selections");
  for (auto& a : doc["affordances"]) a.erase("selection");
  for (auto& m : doc["maps"]) m.erase(3);
  for (auto& t : doc["trials"]) t.erase(7);
  const BenchFacts v3 = BenchFactsFromJson(doc.dump(), "v3.json");
  EXPECT_EQ(v3.selections, std::vector<std::string>{"raw"});
  EXPECT_EQ(v3.trials[0].selection, "raw");
  EXPECT_EQ(v3.maps[0].selection, "raw");
  EXPECT_NO_THROW(CheckComparable(v3, "v3.json", "shake-v2", 2, false, {"raw"}));
  v = CompareBench(v3, raw, {});
  EXPECT_TRUE(v.bit_identical) << v.text;
  EXPECT_TRUE(v.failures.empty()) << v.text;
}

TEST(Bench, ABaselineOfTheOldFormatOrMalformedIsAClearError) {
  EXPECT_THAT(ErrorOf([] {
                BenchFactsFromJson(R"({"format": "affordbench-bench-baseline", "version": 1})",
                                   "old.json");
              }),
              HasSubstr("old.json: version: is 1, this affordbench reads version 4"));
  EXPECT_THAT(ErrorOf([] { BenchFactsFromJson("{\"format\": 3", "broken.json"); }),
              HasSubstr("broken.json"));
  EXPECT_THAT(ErrorOf([] {
                BenchFactsFromJson(R"({"format": "affordbench-bench-baseline", "version": 2})",
                                   "short.json");
              }),
              HasSubstr("short.json: scenario: missing"));
}

// A version-2 store (before the replay tables) made from a current one.
TEST(Bench, AVersionTwoStoreStillReadsAndIsUpgradedWhenWritten) {
  TempDir dir;
  const std::string path = dir / "v2.sqlite";
  MakeBenchStore(path);
  const TrialRecord original = ResultsStore(path, ResultsStore::Mode::kReadOnly).LoadTrials(1)[0];
  Sql(path,
      "DROP TABLE trial_digests; DROP TABLE object_assets; DROP TABLE run_replay; "
      "DROP TABLE object_checks; PRAGMA user_version = 2;");
  {
    const ResultsStore store(path, ResultsStore::Mode::kReadOnly);
    const std::vector<TrialRecord> trials = store.LoadTrials(1);
    ASSERT_EQ(trials.size(), 40u);
    EXPECT_EQ(trials[0].outcome, original.outcome);
    EXPECT_EQ(trials[0].input_digest, "");
    EXPECT_EQ(trials[0].output_digest, original.output_digest) << "recomputed from the columns";
    EXPECT_FALSE(store.LoadRunReplay(1).has_value());
    EXPECT_TRUE(store.LoadObjectAssetHashes(1).empty());
  }
  EXPECT_THAT(ErrorOf([&] { LoadBenchFacts(path, "run-a"); }),
              HasSubstr("older than schema version 4"));
  {
    ResultsStore store(path);
    EXPECT_EQ(store.LoadTrials(1).size(), 40u);
    store.PutRunReplay(1, {kGripperHash, "shake-v2", 2, "{}", "", "{}"});
    EXPECT_TRUE(store.LoadRunReplay(1).has_value());
  }
  Sql(path, "SELECT count(*) FROM trial_digests");  // the upgrade created the tables
}

}  // namespace
}  // namespace affordbench::metrics
