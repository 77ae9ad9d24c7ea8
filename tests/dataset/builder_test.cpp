#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>

#include "affordbench/core/files.h"
#include "affordbench/core/pose.h"
#include "affordbench/core/random.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/procedural.h"

namespace affordbench {
namespace {

std::shared_ptr<const GripperModel> Gripper() {
  static const auto model = GripperModel::Load(std::string(AFFORDBENCH_SOURCE_DIR) +
                                               "/assets/grippers/robotiq_2f85/robotiq_2f85.urdf");
  return model;
}

std::string TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("affordbench_builder_" + std::to_string(getpid()) + "_" + name);
  std::filesystem::remove_all(dir);
  return dir.string();
}

std::map<std::string, std::string> ReadTree(const std::string& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) {
      files[std::filesystem::relative(e.path(), dir).string()] = ReadFileOrThrow(e.path());
    }
  }
  return files;
}

TEST(Plan, SplitsSevenOneTwoPerCategoryAndHoldsOutKettles) {
  DatasetBuildOptions options;
  options.objects = 110;  // 10 per category
  const auto plan = PlanDataset(options);
  std::map<std::string, std::map<std::string, int>> counts;
  for (const auto& p : plan) ++counts[p.entry.category][p.entry.split];
  EXPECT_EQ(counts.size(), ProceduralCategories().size());
  EXPECT_EQ(counts["kettle"]["heldout_category"], 10);
  for (const auto& [category, splits] : counts) {
    if (category == "kettle") continue;
    EXPECT_EQ(splits.at("train"), 7) << category;
    EXPECT_EQ(splits.at("val"), 1) << category;
    EXPECT_EQ(splits.at("test"), 2) << category;
  }
  // Deterministic, and a different seed gives a different assignment.
  EXPECT_EQ(PlanDataset(options)[5].entry.split, plan[5].entry.split);
  options.seed = 2;
  const auto other = PlanDataset(options);
  int differ = 0;
  for (size_t i = 0; i < plan.size(); ++i) differ += other[i].entry.split != plan[i].entry.split;
  EXPECT_GT(differ, 0);
}

// mug_0000 of the train split, seed 5.
PlannedObject PlannedMug() {
  PlannedObject planned;
  planned.entry = {
      "mug_0000", "mug", "train", "objects/mug_0000.ply", "objects/mug_0000.grasps.json", {}};
  planned.seed = 5;
  return planned;
}

TEST(Builder, VerifiedPosesReproduceTheirOutcomeWhenReRun) {
  const auto gripper = Gripper();
  DatasetBuildOptions options;
  options.candidates = 12;
  const PlannedObject planned = PlannedMug();
  const ObjectBuildResult r = BuildDatasetObject(planned, *gripper, options);
  ASSERT_EQ(r.cloud.size(), 2048u);
  ASSERT_EQ(r.grasps.candidates.size(), 12u);
  const ProceduralObject mug = GenerateProceduralObject("mug", DeriveSeed(5, {1}), "mug_0000");
  const ObjectAsset asset = ObjectFromParts(mug.id, mug.AllPieces(), 150.0, false);
  int rerun = 0;
  for (const auto& c : r.grasps.candidates) {
    if (c.outcome == "precheck_collision") continue;
    const TrialResult again = RunTrial(*gripper, asset, PoseFromXyzwXyz(c.pose), options.protocol);
    EXPECT_EQ(OutcomeName(again.outcome), c.outcome);
    ++rerun;
  }
  EXPECT_GT(rerun, 0);
  // Every selected pose is a success whose pads lie on the affordance's grasp region.
  const metrics::CloudIndex index(r.cloud.points);
  for (const auto& [text, indices] : r.grasps.affordance_poses) {
    const int k = r.cloud.FindAffordance(text);
    ASSERT_GE(k, 0);
    for (int i : indices) {
      EXPECT_EQ(r.grasps.candidates[i].outcome, "success");
      for (const auto* phase :
           {&r.grasps.candidates[i].contacts_after_close, &r.grasps.candidates[i].contacts_final}) {
        const std::vector<PadContact>& contacts = *phase;
        EXPECT_TRUE(metrics::BothPadsInRegion(contacts, metrics::MatchContacts(contacts, index),
                                              r.cloud.affordances[k].grasp_region,
                                              metrics::kCurationPadRule))
            << text << " " << i;
      }
    }
  }
}

// --perturbed: K copies of the object's own pre-check-passed candidates, moved by noise, come
// after them, flagged; the antipodal candidates are those of a build without copies; each copy
// is a bounded move of some antipodal candidate, re-pre-checked and trialled.
TEST(Builder, PerturbedCandidatesAreFlaggedCopiesMovedByNoise) {
  const auto gripper = Gripper();
  DatasetBuildOptions options;
  options.candidates = 12;
  const PlannedObject planned = PlannedMug();
  const ObjectBuildResult plain = BuildDatasetObject(planned, *gripper, options);
  options.perturbed = 6;
  const ObjectBuildResult r = BuildDatasetObject(planned, *gripper, options);
  ASSERT_EQ(r.grasps.candidates.size(), 18u);
  for (int i = 0; i < 12; ++i) {
    EXPECT_FALSE(r.grasps.candidates[i].perturbed) << i;
    EXPECT_EQ(r.grasps.candidates[i].pose, plain.grasps.candidates[i].pose) << i;
    EXPECT_EQ(r.grasps.candidates[i].outcome, plain.grasps.candidates[i].outcome) << i;
  }
  int trialled = 0;
  for (int i = 12; i < 18; ++i) {
    const GraspCandidateRecord& copy = r.grasps.candidates[i];
    EXPECT_TRUE(copy.perturbed) << i;
    trialled += copy.outcome != "precheck_collision";
    // The nearest antipodal candidate that passed the pre-check is a few centimetres away.
    double nearest = 1e9;
    for (int j = 0; j < 12; ++j) {
      if (plain.grasps.candidates[j].outcome == "precheck_collision") continue;
      const Eigen::Vector3d a(copy.pose[4], copy.pose[5], copy.pose[6]);
      const Eigen::Vector3d b(plain.grasps.candidates[j].pose[4],
                              plain.grasps.candidates[j].pose[5],
                              plain.grasps.candidates[j].pose[6]);
      nearest = std::min(nearest, (a - b).norm());
    }
    EXPECT_GT(nearest, 1e-6) << i;
    EXPECT_LT(nearest, 0.15) << i;
  }
  EXPECT_GT(trialled, 0);
  EXPECT_EQ(r.trials, plain.trials + trialled);
  // Deterministic.
  const ObjectBuildResult again = BuildDatasetObject(planned, *gripper, options);
  for (int i = 0; i < 18; ++i)
    EXPECT_EQ(again.grasps.candidates[i].pose, r.grasps.candidates[i].pose);
}

TEST(Builder, SameSeedGivesByteIdenticalDatasetsAtOneAndTwoThreads) {
  const auto gripper = Gripper();
  DatasetBuildOptions options;
  options.objects = 3;
  options.candidates = 3;
  options.seed = 17;
  options.progress = false;
  options.out_dir = TempDir("t1");
  options.threads = 1;
  const DatasetBuildSummary one = BuildDataset(options, *gripper);
  const std::string dir1 = options.out_dir;
  options.out_dir = TempDir("t2");
  options.threads = 2;
  BuildDataset(options, *gripper);
  const auto a = ReadTree(dir1);
  const auto b = ReadTree(options.out_dir);
  EXPECT_EQ(a.size(), 1u + 2u * 3u);  // manifest + cloud and grasps per object
  EXPECT_TRUE(a == b) << "outputs differ between 1 and 2 threads";
  EXPECT_EQ(one.objects, 3);
  const DatasetManifest m = LoadDatasetManifest(dir1);
  const DatasetStats stats = ComputeDatasetStats(m);
  EXPECT_EQ(stats.objects, 3);
  EXPECT_EQ(stats.points_per_cloud, 2048);
  EXPECT_EQ(stats.poses, one.poses);
  std::filesystem::remove_all(dir1);
  std::filesystem::remove_all(options.out_dir);
}

}  // namespace
}  // namespace affordbench
