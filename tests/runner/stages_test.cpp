// Specs of the runner's stages (affordbench_runner_core, no LibTorch), one group per stage in
// the order RunScenario calls them. The detect stage and RunScenario itself are specified in
// tests/runner_engine/ (they need the engine).
#include "affordbench/runner/stages.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>

#include "affordbench/core/error.h"
#include "affordbench/core/pose.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/grasp_stats.h"
#include "affordbench/metrics/report.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/report_files.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/trial.h"
#include "runner/runner_fixtures.h"

namespace affordbench::runner {
namespace {

using testing::BoxMesh;
using ::testing::HasSubstr;
using testing::TempDir;
using testing::TestScenario;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::shared_ptr<const GripperModel> Gripper() {
  static const auto gripper = GripperModel::Load(std::string(AFFORDBENCH_SOURCE_DIR) +
                                                 "/assets/grippers/robotiq_2f85/robotiq_2f85.urdf");
  return gripper;
}

// --- MaterializeObjects ---

TEST(MaterializeObjects, GeneratedBlocksGetSeededIdsAndPhysicsBodies) {
  const Scenario s = TestScenario(
      "objects:\n  - generated: {category: mug, count: 2, seed: 5}\n"
      "  - mesh: {file: " +
      BoxMesh() + ", id: box}\nqueries: [grasp]\n");
  const std::vector<RunObject> objects = MaterializeObjects(s);
  ASSERT_EQ(objects.size(), 3u);
  EXPECT_EQ(objects[0].id, "mug_s5_00");
  EXPECT_EQ(objects[1].id, "mug_s5_01");
  EXPECT_EQ(objects[2].id, "box");
  EXPECT_TRUE(objects[0].procedural.has_value());
  EXPECT_FALSE(objects[2].procedural.has_value());
  for (const RunObject& o : objects) {
    EXPECT_GT(o.asset.mass_kg, 0.0) << o.id;
    EXPECT_FALSE(o.asset.parts.empty()) << o.id;
    EXPECT_TRUE(o.cloud.points.empty()) << o.id << ": clouds are the next stage's";
  }
  EXPECT_NE(objects[0].cloud_seed, objects[1].cloud_seed);
  // A mesh without mass_kg or density: the areal default over its 6 faces of 40 x 40 mm.
  EXPECT_NEAR(objects[2].asset.mass_kg, kDefaultArealDensity_kg_m2 * 6 * 0.04 * 0.04, 1e-6);
  EXPECT_EQ(objects[2].source, BoxMesh());
  EXPECT_EQ(objects[0].source, "generated mug");
  for (const RunObject& o : objects) {
    EXPECT_GT(o.check.fit.samples, 0) << o.id << ": every object is checked";
    EXPECT_TRUE(o.check.fit.MeetsGoal()) << o.id;
  }
}

TEST(MaterializeObjects, TheResultDoesNotDependOnTheThreadCount) {
  const Scenario s = TestScenario(
      "objects:\n  - generated: {category: mug, count: 3, seed: 2}\n"
      "  - mesh: {file: " +
      BoxMesh() + ", id: box, mass_kg: 0.05}\nqueries: [grasp]\n");
  const std::vector<RunObject> one = MaterializeObjects(s, 1), two = MaterializeObjects(s, 2);
  ASSERT_EQ(one.size(), two.size());
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].id, two[i].id);
    EXPECT_EQ(one[i].asset.mass_kg, two[i].asset.mass_kg) << one[i].id;
    EXPECT_EQ(one[i].asset.parts.size(), two[i].asset.parts.size()) << one[i].id;
    EXPECT_EQ(one[i].check.fit.outside_share, two[i].check.fit.outside_share) << one[i].id;
  }
  EXPECT_DOUBLE_EQ(one[3].asset.mass_kg, 0.05);  // mass_kg overrides the default
}

TEST(ReportObjectChecks, CountsObjectsWithWarningsAndStrictMakesThemAnError) {
  // A 40 mm box read as if its file were in millimetres' worth of metres: 40 m across.
  const std::string objects = "objects:\n  - mesh: {file: " + BoxMesh() +
                              ", id: huge, scale: 1000}\n  - mesh: {file: " + BoxMesh() +
                              ", id: box}\nqueries: [grasp]\n";
  const std::vector<RunObject> lenient = MaterializeObjects(TestScenario(objects));
  EXPECT_EQ(ReportObjectChecks(TestScenario(objects), lenient, false), 1);
  const Scenario strict = TestScenario("strict: true\n" + objects);
  const std::string error = ErrorOf([&] { ReportObjectChecks(strict, lenient, false); });
  EXPECT_THAT(error, HasSubstr("strict"));
  EXPECT_THAT(error, HasSubstr("box_40mm.obj"));
  EXPECT_THAT(error, HasSubstr("m across"));
  const metrics::ObjectCheckRecord record = ObjectCheckRecordOf(lenient[0]);
  EXPECT_EQ(record.object_id, "huge");
  EXPECT_EQ(record.warnings(), lenient[0].check.Warnings());
  EXPECT_NEAR(record.extent_m, 40.0, 1e-6);
}

TEST(MaterializeObjects, RepeatedIdsAndUnknownCategoriesAreErrorsNamingTheEntry) {
  const std::string twice =
      "objects:\n  - generated: {category: knife, seed: 1}\n"
      "  - generated: {category: knife, seed: 1}\nqueries: [cut]\n";
  EXPECT_THAT(ErrorOf([&] { MaterializeObjects(TestScenario(twice)); }),
              HasSubstr("'knife_s1_00' repeats"));
  const std::string unknown = "objects:\n  - generated: {category: teapot}\nqueries: [grasp]\n";
  const std::string error = ErrorOf([&] { MaterializeObjects(TestScenario(unknown)); });
  EXPECT_THAT(error, HasSubstr("test.yaml"));
  EXPECT_THAT(error, HasSubstr("unknown category 'teapot'"));
}

// --- MakeClouds ---

TEST(MakeClouds, GeneratedObjectsGetALabelledCloudOfTheirPartsTheSameEachTime) {
  const Scenario s =
      TestScenario("objects:\n  - generated: {category: mug, seed: 3}\nqueries: [grasp]\n");
  std::vector<RunObject> a = MaterializeObjects(s), b = MaterializeObjects(s);
  MakeClouds(a);
  MakeClouds(b);
  ASSERT_EQ(a[0].cloud.size(), static_cast<size_t>(kCloudPoints));
  EXPECT_TRUE(a[0].labelled);
  EXPECT_GE(a[0].cloud.FindAffordance("grasp"), 0);
  EXPECT_GE(a[0].cloud.FindAffordance("pour"), 0);
  EXPECT_EQ(a[0].cloud.points, b[0].cloud.points);
  const AffordanceLabels& grasp = a[0].cloud.affordances[a[0].cloud.FindAffordance("grasp")];
  const long handle_points = std::count(grasp.region.begin(), grasp.region.end(), 1);
  EXPECT_GT(handle_points, 50);  // the mug's handle
  EXPECT_LT(handle_points, kCloudPoints / 2);
}

TEST(MakeClouds, AMeshWithoutLabelsGetsAnUnlabelledCloudOnItsSurface) {
  const Scenario s =
      TestScenario("objects:\n  - mesh: {file: " + BoxMesh() + "}\nqueries: [grasp]\n");
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  const LabelledCloud& cloud = objects[0].cloud;
  ASSERT_EQ(cloud.size(), static_cast<size_t>(kCloudPoints));
  EXPECT_FALSE(objects[0].labelled);
  EXPECT_TRUE(cloud.affordances.empty());
  for (const Eigen::Vector3f& p : cloud.points) {  // on the surface of the 40 mm box
    EXPECT_LE(p.cwiseAbs().maxCoeff(), 0.020f + 1e-6f);
    EXPECT_GE(p.cwiseAbs().maxCoeff(), 0.020f - 1e-6f);
  }
}

TEST(MakeClouds, AnUpAxisRotatesTheLabelledCloudWithTheMesh) {
  TempDir dir;
  LabelledCloud cloud;
  for (int i = 0; i < 16; ++i) cloud.points.emplace_back(0.001f * i, 0.02f, 0.003f);
  cloud.affordances.push_back(
      {"grasp", true, std::vector<uint8_t>(16, 1), std::vector<uint8_t>(16, 1)});
  WriteCloudPly(dir / "labels.ply", cloud);
  const Scenario s = TestScenario("objects:\n  - mesh: {file: " + BoxMesh() + ", up: y, labels: " +
                                  (dir / "labels.ply") + "}\nqueries: [grasp]\n");
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  ASSERT_EQ(objects[0].cloud.size(), 16u);
  // up: y is 90 degrees about +x: (x, y, z) -> (x, -z, y).
  for (size_t i = 0; i < 16; ++i) {
    const Eigen::Vector3f& p = cloud.points[i];
    EXPECT_EQ(objects[0].cloud.points[i], Eigen::Vector3f(p.x(), -p.z(), p.y())) << i;
  }
}

TEST(MakeClouds, ALabelledCloudOfFewerThan16PointsIsRefusedNamingTheFile) {
  TempDir dir;
  LabelledCloud tiny;
  for (int i = 0; i < 8; ++i) tiny.points.emplace_back(0.001f * i, 0, 0);
  tiny.affordances.push_back(
      {"grasp", true, std::vector<uint8_t>(8, 1), std::vector<uint8_t>(8, 1)});
  WriteCloudPly(dir / "tiny.ply", tiny);
  const Scenario s = TestScenario("objects:\n  - mesh: {file: " + BoxMesh() +
                                  ", labels: " + (dir / "tiny.ply") + "}\nqueries: [grasp]\n");
  std::vector<RunObject> objects = MaterializeObjects(s);
  const std::string error = ErrorOf([&] { MakeClouds(objects); });
  EXPECT_THAT(error, HasSubstr(dir / "tiny.ply"));
  EXPECT_THAT(error, HasSubstr("at least 16 points"));
}

// --- PlanQueries ---

TEST(PlanQueries, LabelledObjectsSkipQueriesTheyHaveNoGroundTruthFor) {
  const Scenario s =
      TestScenario("objects:\n  - generated: {category: mug}\n  - mesh: {file: " + BoxMesh() +
                   "}\nqueries: [cut, {text: grip, ground_truth: grasp}]\n");
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  const QueryPlan plan = PlanQueries(s, objects);
  EXPECT_EQ(plan.skipped, 1);  // the mug has no "cut"
  ASSERT_EQ(plan.pairs.size(), 3u);
  EXPECT_EQ(plan.pairs[0].object, 0);
  EXPECT_EQ(plan.pairs[0].query, 1);
  EXPECT_EQ(plan.pairs[0].gt_affordance, objects[0].cloud.FindAffordance("grasp"));
  EXPECT_EQ(plan.pairs[1].object, 1);  // the unlabelled box gets every query
  EXPECT_EQ(plan.pairs[1].gt_affordance, -1);
  EXPECT_EQ(plan.pairs[2].query, 1);
}

// --- MakeRunInfo, OpenRunStore ---

TEST(OpenRunStore, CreatesTheFolderAndRefusesASecondRunOfTheSameNameWithoutResume) {
  TempDir dir;
  const Scenario s = TestScenario(
      "name: r\nobjects:\n  - generated: {category: mug}\n"
      "queries: [grasp]\n");
  const metrics::RunInfo info = MakeRunInfo(s, "scenario text", "checkpoint bytes");
  EXPECT_EQ(info.name, "r");
  EXPECT_EQ(info.scenario_hash.size(), 16u);
  EXPECT_NE(info.scenario_hash, info.checkpoint_hash);
  const std::string path = dir / "a/b/results.sqlite";
  int64_t id = 0;
  {
    const OpenedRun run = OpenRunStore(path, info, false);
    id = run.run_id;
    EXPECT_TRUE(std::filesystem::exists(path));
  }
  EXPECT_THAT(ErrorOf([&] { OpenRunStore(path, info, false); }),
              HasSubstr("already holds run 'r'"));
  EXPECT_EQ(OpenRunStore(path, info, true).run_id, id);
}

TEST(OpenRunStore, ResumingARunMadeFromADifferentScenarioIsRefused) {
  TempDir dir;
  const Scenario s = TestScenario(
      "name: r\nobjects:\n  - generated: {category: mug}\n"
      "queries: [grasp]\n");
  const std::string path = dir / "results.sqlite";
  OpenRunStore(path, MakeRunInfo(s, "version 1", "ckpt"), false);
  EXPECT_THAT(ErrorOf([&] { OpenRunStore(path, MakeRunInfo(s, "version 2", "ckpt"), true); }),
              HasSubstr("different version"));
}

// --- VerifyGroundTruthPoses ---

TEST(VerifyGroundTruthPoses, LabelledPairsGetVerifiedSuccessesOnTheirGraspRegionAtAnyThreadCount) {
  const Scenario s = TestScenario(
      "objects:\n  - generated: {category: mug, seed: 3}\n  - mesh: {file: " + BoxMesh() +
      ", id: box}\nqueries: [grasp, {text: grip, ground_truth: grasp}]\n"
      "ground_truth_candidates: 12\n");
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  const QueryPlan plan = PlanQueries(s, objects);
  const PosesByPair one = VerifyGroundTruthPoses(s, objects, plan, *Gripper(), {}, 1, false);
  const PosesByPair two = VerifyGroundTruthPoses(s, objects, plan, *Gripper(), {}, 2, false);
  EXPECT_EQ(one, two);
  // The unlabelled box has no ground truth; both phrasings of the mug's grasp get its poses.
  EXPECT_EQ(one.size(), 2u);
  const std::vector<Pose7>& grasp = one.at({"mug_s3_00", "grasp"});
  EXPECT_EQ(one.at({"mug_s3_00", "grip"}), grasp);
  ASSERT_FALSE(grasp.empty());
  EXPECT_LE(grasp.size(), 12u);
  // Each pose, trialled again, succeeds with both pads on the handle by the curation rule.
  const RunObject& mug = objects[0];
  const metrics::CloudIndex index(mug.cloud.points);
  const AffordanceLabels& labels = mug.cloud.affordances[mug.cloud.FindAffordance("grasp")];
  for (const Pose7& pose : grasp) {
    const TrialResult trial = RunTrial(*Gripper(), mug.asset, PoseFromXyzwXyz(pose), s.protocol);
    ASSERT_EQ(trial.outcome, Outcome::kSuccess);
    const std::vector<int> nearest = metrics::MatchContacts(trial.contacts_final, index, 0.005);
    EXPECT_TRUE(metrics::BothPadsInRegion(trial.contacts_final, nearest, labels.grasp_region,
                                          metrics::kCurationPadRule));
  }
}

TEST(VerifyGroundTruthPoses, NothingWithoutTheKeyAndNothingForStoredPairs) {
  const std::string objects_and_queries =
      "objects:\n  - generated: {category: mug, seed: 3}\nqueries: [grasp]\n";
  const Scenario off = TestScenario(objects_and_queries);
  EXPECT_EQ(off.ground_truth_candidates, 0);
  std::vector<RunObject> objects = MaterializeObjects(off);
  MakeClouds(objects);
  const QueryPlan plan = PlanQueries(off, objects);
  EXPECT_TRUE(VerifyGroundTruthPoses(off, objects, plan, *Gripper(), {}, 1, false).empty());
  const Scenario on = TestScenario(objects_and_queries + "ground_truth_candidates: 10\n");
  EXPECT_TRUE(
      VerifyGroundTruthPoses(on, objects, plan, *Gripper(), {{"mug_s3_00", "grasp"}}, 1, false)
          .empty());
}

// --- PlanTrials ---

// With select: [raw, evaluator] every pair gets the poses of each selection, keyed apart, and a
// done key of one selection does not hide the other's trial.
TEST(PlanTrials, EverySelectionOfEveryPairGetsItsOwnTrials) {
  const Scenario s = TestScenario("objects:\n  - mesh: {file: " + BoxMesh() +
                                  ", id: box}\nqueries: [grasp]\n"
                                  "sampler: {select: [raw, evaluator]}\n");
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  const QueryPlan plan = PlanQueries(s, objects);
  AffordanceMaps maps;
  for (const char* selection : {"raw", "evaluator"}) {
    metrics::AffordanceMapRecord& m = maps[{"box", "grasp", selection}];
    m.selection = selection;
    const double z = std::string(selection) == "raw" ? 0.1 : 0.2;
    for (int i = 0; i < 2; ++i) m.predicted_poses.push_back({0, 0, 0, 1, 0.01 * i, 0, z});
  }
  const std::vector<TrialJob> jobs =
      PlanTrials(s, objects, plan, maps, 4, {{4, "box", "grasp", 1, "raw"}});
  ASSERT_EQ(jobs.size(), 3u);  // raw 0, evaluator 0 and 1
  EXPECT_EQ(jobs[0].selection, "raw");
  EXPECT_EQ(jobs[0].pose_index, 0);
  EXPECT_DOUBLE_EQ(jobs[0].X_OG[6], 0.1);
  EXPECT_EQ(jobs[1].selection, "evaluator");
  EXPECT_EQ(jobs[2].selection, "evaluator");
  EXPECT_EQ(jobs[2].pose_index, 1);
  EXPECT_DOUBLE_EQ(jobs[2].X_OG[6], 0.2);
  // Their records carry the selection in the trial key.
  std::vector<metrics::TrialRecord> records;
  std::mutex mutex;
  RunTrials(
      *Gripper(), s.protocol, objects, {jobs[0], jobs[1]}, 4, 1,
      [&](const metrics::TrialRecord& r) {
        std::lock_guard<std::mutex> lock(mutex);
        records.push_back(r);
      },
      false);
  ASSERT_EQ(records.size(), 2u);
  EXPECT_EQ(records[0].key.selection, "raw");
  EXPECT_EQ(records[1].key.selection, "evaluator");
  EXPECT_FALSE(records[0].key == records[1].key);
}

TEST(PlanTrials, EverySampledPoseOfEveryPairExceptTheStoredOnes) {
  const Scenario s = TestScenario("objects:\n  - mesh: {file: " + BoxMesh() +
                                  ", id: box}\nqueries: [grasp, cut]\n");
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  const QueryPlan plan = PlanQueries(s, objects);
  AffordanceMaps maps;
  for (const char* text : {"grasp", "cut"}) {
    metrics::AffordanceMapRecord& m = maps[{"box", text}];
    m.kind = std::string(text) == "cut" ? metrics::AffordanceKind::kFunction
                                        : metrics::AffordanceKind::kGrasp;
    for (int i = 0; i < 3; ++i) m.predicted_poses.push_back({0, 0, 0, 1, 0.01 * i, 0, 0.1});
  }
  const std::vector<TrialJob> jobs =
      PlanTrials(s, objects, plan, maps, 4, {{4, "box", "grasp", 1}, {9, "box", "cut", 0}});
  ASSERT_EQ(jobs.size(), 5u);  // grasp 0, 2 and cut 0, 1, 2 (the done cut key is another run's)
  EXPECT_EQ(jobs[0].text, "grasp");
  EXPECT_EQ(jobs[0].pose_index, 0);
  EXPECT_EQ(jobs[1].pose_index, 2);
  EXPECT_DOUBLE_EQ(jobs[1].X_OG[4], 0.02);
  EXPECT_EQ(jobs[2].text, "cut");
  EXPECT_EQ(jobs[2].kind, metrics::AffordanceKind::kFunction);
}

// --- RunTrials ---

// Four top-down grasps of a 40 mm box (X_OG: G's +z pointing down, base 13 cm above O), two of
// them too far off to touch it.
std::vector<TrialJob> BoxJobs() {
  std::vector<TrialJob> jobs;
  const double offsets[] = {0.0, 0.004, 0.09, -0.09};
  for (int i = 0; i < 4; ++i) {
    jobs.push_back({0, "grasp", metrics::AffordanceKind::kGrasp, i,
                    Pose7{1, 0, 0, 0, offsets[i], 0, 0.13}, "grasp", -1});
  }
  return jobs;
}

std::vector<RunObject> BoxObjects() {
  RunObject box;
  box.id = "box";
  box.category = "box";
  box.asset = BoxObject(Eigen::Vector3d(0.04, 0.04, 0.04));
  return {box};
}

std::map<int, metrics::TrialRecord> RunBoxTrials(int threads) {
  std::mutex mutex;
  std::map<int, metrics::TrialRecord> records;
  RunTrials(
      *Gripper(), ProtocolParams(), BoxObjects(), BoxJobs(), 7, threads,
      [&](const metrics::TrialRecord& r) {
        std::lock_guard<std::mutex> lock(mutex);
        records[r.key.pose_index] = r;
      },
      false);
  return records;
}

TEST(RunTrials, RecordsDoNotDependOnTheThreadCount) {
  const auto one = RunBoxTrials(1), three = RunBoxTrials(3);
  ASSERT_EQ(one.size(), 4u);
  ASSERT_EQ(three.size(), 4u);
  EXPECT_EQ(one.at(0).outcome, "success");
  EXPECT_EQ(one.at(2).outcome, "empty");
  for (const auto& [i, a] : one) {
    const metrics::TrialRecord& b = three.at(i);
    EXPECT_EQ(a.key, b.key);
    EXPECT_EQ(a.key.run_id, 7);
    EXPECT_EQ(a.category, "box");
    EXPECT_EQ(a.outcome, b.outcome) << i;
    EXPECT_EQ(a.steps, b.steps) << i;
    EXPECT_EQ(a.input_digest.size(), 16u);
    EXPECT_EQ(a.input_digest, b.input_digest) << i;
    EXPECT_EQ(a.output_digest, b.output_digest) << i;
    EXPECT_EQ(a.output_digest, metrics::TrialOutputDigest(a)) << i;
    EXPECT_EQ(a.object_translation_m, b.object_translation_m) << i;
    ASSERT_EQ(a.contacts_after_close.size(), b.contacts_after_close.size()) << i;
    for (size_t k = 0; k < a.contacts_after_close.size(); ++k) {
      EXPECT_EQ(a.contacts_after_close[k].p_O, b.contacts_after_close[k].p_O);
      EXPECT_EQ(a.contacts_after_close[k].impulse, b.contacts_after_close[k].impulse);
    }
  }
}

TEST(RunTrials, DifferentPosesHaveDifferentDigestsAndEveryTrialIsTimedNextToItsCalibration) {
  const auto records = RunBoxTrials(1);
  std::set<std::string> inputs;
  for (const auto& [i, r] : records) inputs.insert(r.input_digest);
  EXPECT_EQ(inputs.size(), records.size());
  TrialTimings timings;
  RunTrials(
      *Gripper(), ProtocolParams(), BoxObjects(), BoxJobs(), 7, 2,
      [](const metrics::TrialRecord&) {}, false, &timings);
  ASSERT_EQ(timings.trial_wall_s.size(), 4u);
  ASSERT_EQ(timings.calibration_cpu_s.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_GT(timings.trial_cpu_s[i], 0.0);
    EXPECT_GE(timings.trial_wall_s[i], timings.trial_cpu_s[i] * 0.9);
    EXPECT_GT(timings.calibration_cpu_s[i], 0.0);
    EXPECT_GE(timings.calibration_wall_s[i], timings.calibration_cpu_s[i] * 0.9);
  }
}

TEST(RunTrials, TrialsGoStraightIntoTheStoreFromSeveralThreads) {
  TempDir dir;
  metrics::ResultsStore store(dir / "results.sqlite");
  metrics::RunInfo info;
  info.name = "trials";
  const int64_t run = store.OpenRun(info);
  RunTrials(
      *Gripper(), ProtocolParams(), BoxObjects(), BoxJobs(), run, 2,
      [&store](const metrics::TrialRecord& r) { store.InsertTrial(r); }, false);
  const auto done = store.DoneTrialKeys(run);
  EXPECT_EQ(done.size(), 4u);
  const auto trials = store.LoadTrials(run);
  ASSERT_EQ(trials.size(), 4u);
  const auto in_memory = RunBoxTrials(1);
  for (const metrics::TrialRecord& t : trials) {
    EXPECT_EQ(t.outcome, in_memory.at(t.key.pose_index).outcome);
    EXPECT_EQ(t.contacts_after_close.size(),
              in_memory.at(t.key.pose_index).contacts_after_close.size());
  }
}

TEST(RunTrials, TheFirstErrorStopsTheWorkersAndIsRethrownAsIs) {
  int calls = 0;
  std::mutex mutex;
  try {
    RunTrials(
        *Gripper(), ProtocolParams(), BoxObjects(), BoxJobs(), 1, 1,
        [&](const metrics::TrialRecord&) {
          std::lock_guard<std::mutex> lock(mutex);
          ++calls;
          throw InputError("results.sqlite", "", "disk full");
        },
        false);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("disk full"));
  }
  EXPECT_EQ(calls, 1);
}

// function-v1 end to end through the trial stage: a mug's verified handle grasps (the ground
// truth of pour and grasp) trialled for `pour` and `grasp` with the test enabled, stored, read
// back and reported.
TEST(RunTrials, WithFunctionV1EveryRecordCarriesItsTestAndTheStatsAddUp) {
  Scenario s = TestScenario(
      "objects:\n  - generated: {category: mug, seed: 3}\nqueries: [grasp, pour]\n"
      "ground_truth_candidates: 12\nprotocol: {function: {enabled: true}}\n");
  ASSERT_TRUE(s.protocol.function.enabled);
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  const QueryPlan plan = PlanQueries(s, objects);
  const PosesByPair truth = VerifyGroundTruthPoses(s, objects, plan, *Gripper(), {}, 2, false);
  AffordanceMaps maps;
  for (const QueryPair& pair : plan.pairs) {
    const std::string& text = s.queries[pair.query].text;
    metrics::AffordanceMapRecord& m = maps[{objects[pair.object].id, text}];
    m.kind = text == "pour" ? metrics::AffordanceKind::kFunction : metrics::AffordanceKind::kGrasp;
    m.predicted_poses = truth.at({objects[pair.object].id, text});
    ASSERT_FALSE(m.predicted_poses.empty()) << text;
  }
  const std::vector<TrialJob> jobs = PlanTrials(s, objects, plan, maps, 1, {});
  EXPECT_EQ(FunctionTestOf(jobs.front()), "grasp-type");
  EXPECT_EQ(FunctionTestOf(jobs.back()), "pour");

  TempDir dir;
  const std::string path = dir / "results.sqlite";
  {
    metrics::ResultsStore store(path);
    const int64_t run = store.OpenRun(MakeRunInfo(s, "function", "ckpt"));
    for (const RunObject& object : objects) {
      store.PutObjectCloud(run, {object.id, object.category, object.cloud.points});
    }
    for (const QueryPair& pair : plan.pairs) {
      const std::string& text = s.queries[pair.query].text;
      metrics::AffordanceMapRecord m = maps.at({objects[pair.object].id, text});
      m.object_id = objects[pair.object].id;
      m.text = text;
      const AffordanceLabels& labels = objects[pair.object].cloud.affordances[pair.gt_affordance];
      m.predicted = m.gt_region = labels.region;
      m.gt_grasp_region = labels.grasp_region;
      store.PutAffordanceMap(run, m);
    }
    RunTrials(
        *Gripper(), s.protocol, objects, jobs, run, 2,
        [&store](const metrics::TrialRecord& r) { store.InsertTrial(r); }, false);
  }
  const metrics::Report report = metrics::ComputeReport(metrics::LoadReportInputs(path));
  ASSERT_EQ(report.inputs.trials.size(), jobs.size());
  EXPECT_TRUE(report.function_enabled);
  int pour_tested = 0;
  for (const metrics::TrialRecord& t : report.inputs.trials) {
    EXPECT_EQ(t.function_test, t.key.affordance == "pour" ? "pour" : "grasp-type");
    if (t.key.affordance == "grasp" || !t.success()) {
      EXPECT_EQ(t.functional_outcome, metrics::kFunctionalNotTested);
    } else {
      ++pour_tested;  // held pour grasps ran the test and measured the clearance
      EXPECT_NE(t.functional_outcome, metrics::kFunctionalNotTested);
      EXPECT_TRUE(std::isfinite(t.function_clearance_m));
    }
  }
  EXPECT_GT(pour_tested, 0);
  ASSERT_EQ(report.by_affordance.size(), 2u);
  for (const metrics::GroupStats& g : report.by_affordance) {
    EXPECT_EQ(g.function_trials, g.trials) << g.name;
    EXPECT_EQ(g.functional_success.n, g.trials) << g.name;  // both words have a test
    EXPECT_LE(g.functional_success.k, g.success.k) << g.name;
    int64_t verdicts = 0;
    for (const auto& [verdict, count] : g.functional_outcomes) verdicts += count;
    EXPECT_EQ(verdicts, g.trials) << g.name;
    EXPECT_EQ(g.functional_outcomes.at(metrics::kFunctionalNotTested), g.trials - g.success.k)
        << g.name;
  }
  // Grasp-type: functional success is affordance-consistent success.
  EXPECT_EQ(report.by_affordance[0].name, "grasp");
  EXPECT_EQ(report.by_affordance[0].functional_success.k,
            report.by_affordance[0].consistent_success.k);
  // Handle grasps leave the rim free: most held ones pour.
  const metrics::GroupStats& pour = report.by_affordance[1];
  EXPECT_GT(pour.functional_outcomes.at(metrics::kFunctionalPass), 0);
  const std::vector<AffordanceRow> rows = SummariseRun(report);
  EXPECT_EQ(rows[1].functional, pour.functional_success.k);
  EXPECT_EQ(rows[1].function_tested, pour.trials);

  // The same jobs with the test off: no function test on any record, and the shake's verdicts
  // and every other output unchanged.
  Scenario off = s;
  off.protocol.function.enabled = false;
  std::map<metrics::TrialKey, metrics::TrialRecord> off_records;
  std::mutex mutex;
  RunTrials(
      *Gripper(), off.protocol, objects, jobs, 1, 2,
      [&](const metrics::TrialRecord& r) {
        std::lock_guard<std::mutex> lock(mutex);
        off_records[r.key] = r;
      },
      false);
  for (const metrics::TrialRecord& on : report.inputs.trials) {
    const metrics::TrialRecord& r = off_records.at(on.key);
    EXPECT_EQ(r.function_test, metrics::kFunctionTestNone);
    EXPECT_EQ(r.outcome, on.outcome);
    EXPECT_EQ(r.contacts_final.size(), on.contacts_final.size());
    EXPECT_EQ(r.object_translation_m, on.object_translation_m);
    EXPECT_EQ(r.output_digest, metrics::TrialOutputDigest(r));
    EXPECT_NE(r.output_digest, on.output_digest);  // the verdict enters only when enabled
  }
}

// --- SummariseRun and WriteRunReport ---

// A computed report of one box with a 4-point cloud, one text and three trials. With
// `evaluator`, the run's selections are [raw, evaluator] and the evaluator's three trials (same
// contacts) all succeed.
metrics::Report SmallReport(bool evaluator = false) {
  metrics::ReportInputs in;
  in.store_path = "memory";
  in.run.info.name = "small";
  if (evaluator) in.run.info.selections = {"raw", "evaluator"};
  in.clouds.push_back({"box", "box", {{0, 0, 0}, {0.01f, 0, 0}, {0.02f, 0, 0}, {0.03f, 0, 0}}});
  metrics::AffordanceMapRecord map;
  map.object_id = "box";
  map.text = "grasp";
  map.predicted = {1, 1, 0, 0};
  map.gt_region = {1, 0, 0, 0};
  map.gt_grasp_region = {1, 0, 0, 0};
  in.maps.push_back(map);
  for (int i = 0; i < 3; ++i) {
    metrics::TrialRecord t;
    t.key = {1, "box", "grasp", i};
    t.category = "box";
    t.outcome = i < 2 ? metrics::kOutcomeSuccess : metrics::kOutcomeEmpty;
    t.X_OG = {1, 0, 0, 0, 0.01 * i, 0, 0.13};
    for (int pad = 0; pad < 2; ++pad) {
      metrics::ContactRecord c;
      c.pad = pad;
      c.p_O = Eigen::Vector3d(i == 0 ? 0.0 : 0.03, 0, 0);  // trial 0 inside the GT region
      c.impulse = 1.0;
      t.contacts_after_close.push_back(c);
    }
    in.trials.push_back(t);
    if (evaluator) {
      t.key.selection = "evaluator";
      t.outcome = metrics::kOutcomeSuccess;
      in.trials.push_back(t);
    }
  }
  if (evaluator) {
    map.selection = "evaluator";
    in.maps.push_back(map);
  }
  return metrics::ComputeReport(std::move(in));
}

TEST(SummariseRun, ARunWithTwoSelectionsHasARowPerAffordanceAndSelectionSideBySide) {
  const metrics::Report report = SmallReport(true);
  const std::vector<AffordanceRow> rows = SummariseRun(report);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].selection, "raw");
  EXPECT_EQ(rows[0].successes, 2);
  EXPECT_EQ(rows[0].trials, 3);
  EXPECT_EQ(rows[1].selection, "evaluator");
  EXPECT_EQ(rows[1].text, "grasp");
  EXPECT_EQ(rows[1].successes, 3);
  EXPECT_EQ(rows[1].consistent, 1);  // the same contacts: one trial inside the grasp region
  EXPECT_DOUBLE_EQ(rows[1].success_lo, report.by_selection[1].by_affordance[0].success.lo);
  EXPECT_DOUBLE_EQ(rows[1].map_iou, rows[0].map_iou);  // one map for both
  // The pictures show the first selection's trials only, as the main tables do.
  EXPECT_EQ(RenderReportPictures(report, {}).size(), 2u);
  EXPECT_EQ(report.by_affordance[0].trials, 3);
  EXPECT_EQ(SummariseRun(SmallReport())[0].selection, "raw");
}

TEST(SummariseRun, RowsCarryTheReportsCountsIntervalsAndMapIou) {
  const metrics::Report report = SmallReport();
  const std::vector<AffordanceRow> rows = SummariseRun(report);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].text, "grasp");
  EXPECT_EQ(rows[0].kind, "grasp");
  EXPECT_EQ(rows[0].trials, 3);
  EXPECT_EQ(rows[0].successes, 2);
  EXPECT_EQ(rows[0].consistent, 1);
  EXPECT_DOUBLE_EQ(rows[0].success_lo, report.by_affordance[0].success.lo);
  EXPECT_DOUBLE_EQ(rows[0].consistent_hi, report.by_affordance[0].consistent_success.hi);
  EXPECT_DOUBLE_EQ(rows[0].map_iou, 0.5);  // TP 1, FP 1, FN 0
}

TEST(WriteRunReport, WritesTheFourFilesWithAMapAndAGraspPicturePerAffordance) {
  TempDir dir;
  const metrics::Report report = SmallReport();
  WriteRunReport(report, dir / "with");
  ReportPictureOptions none;
  none.pictures = false;
  WriteRunReport(report, dir / "without", none);
  for (const char* file : {"report.json", "trials.csv", "summary.md", "report.html"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string("with/") + file))) << file;
  }
  auto count_pngs = [](const std::string& path) {
    std::ifstream in(path);
    const std::string html((std::istreambuf_iterator<char>(in)), {});
    size_t n = 0;
    for (size_t at = html.find("data:image/png"); at != std::string::npos;
         at = html.find("data:image/png", at + 1)) {
      ++n;
    }
    return n;
  };
  EXPECT_EQ(count_pngs(dir / "with/report.html"), 2u);
  EXPECT_EQ(count_pngs(dir / "without/report.html"), 0u);
  const std::vector<metrics::Picture> pictures = RenderReportPictures(report, {});
  ASSERT_EQ(pictures.size(), 2u);
  EXPECT_EQ(pictures[0].group, "Predicted affordance maps");
  EXPECT_EQ(pictures[1].group, "Sample grasps");
  EXPECT_THAT(pictures[1].caption, HasSubstr("3 of 3 trials: success 2 empty 1"));
}

}  // namespace
}  // namespace affordbench::runner
