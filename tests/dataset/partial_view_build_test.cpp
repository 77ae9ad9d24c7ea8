// The dataset builder's partial-view augmentation (--partial-views).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "affordbench/core/dataset.h"
#include "affordbench/core/pose.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/gripper.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;

TEST(PartialViewBuild, ViewCopiesAreWhatACameraSeesWithTheObjectsPosesAndTrials) {
  const std::string dir =
      (fs::temp_directory_path() / ("affordbench_viewbuild_" + std::to_string(getpid()))).string();
  fs::remove_all(dir);
  const auto gripper = GripperModel::Load(std::string(AFFORDBENCH_SOURCE_DIR) +
                                          "/assets/grippers/robotiq_2f85/robotiq_2f85.urdf");
  DatasetBuildOptions options;
  options.out_dir = dir + "/ds";
  options.objects = 1;
  options.candidates = 8;
  options.partial_views = 2;
  options.threads = 1;
  options.progress = false;
  const DatasetBuildSummary summary = BuildDataset(options, *gripper);
  EXPECT_EQ(summary.objects, 3);
  EXPECT_EQ(summary.partial_views, 2);
  EXPECT_EQ(summary.rotated_copies, 0);
  const DatasetManifest m = LoadDatasetManifest(options.out_dir);
  ASSERT_EQ(m.objects.size(), 3u);
  EXPECT_EQ(m.version, 4);
  const DatasetObjectEntry& source = m.objects[0];
  for (int k = 1; k <= 2; ++k) {
    const DatasetObjectEntry& view = m.objects[k];
    EXPECT_EQ(view.id, source.id + "_v" + std::to_string(k));
    EXPECT_EQ(view.split, source.split);
    EXPECT_EQ(view.origin.view_of, source.id);
    EXPECT_GT(view.origin.view_seen_points, 100);
    // The camera is 0.35-0.7 m from the object, 10-60 degrees above it.
    const Eigen::Isometry3d X_OC = PoseFromXyzwXyz(view.origin.view_X_OC);
    const double d = X_OC.translation().norm();
    EXPECT_GT(d, 0.3);
    EXPECT_LT(d, 0.8);
    const LabelledCloud full = ReadCloudPly(options.out_dir + "/" + source.cloud_file);
    const LabelledCloud seen = ReadCloudPly(options.out_dir + "/" + view.cloud_file);
    ASSERT_EQ(seen.size(), full.size());
    ASSERT_EQ(seen.affordances.size(), full.affordances.size());
    // Seen points face the camera: their centroid is nearer to it than the full cloud's.
    Eigen::Vector3d c_seen = Eigen::Vector3d::Zero(), c_full = Eigen::Vector3d::Zero();
    for (const auto& p : seen.points) c_seen += p.cast<double>() / double(seen.size());
    for (const auto& p : full.points) c_full += p.cast<double>() / double(full.size());
    EXPECT_LT((c_seen - X_OC.translation()).norm(), (c_full - X_OC.translation()).norm());
    const ObjectGrasps a = ReadObjectGrasps(options.out_dir + "/" + source.grasps_file);
    const ObjectGrasps b = ReadObjectGrasps(options.out_dir + "/" + view.grasps_file);
    EXPECT_EQ(a.affordance_poses, b.affordance_poses);
    ASSERT_EQ(a.candidates.size(), b.candidates.size());
    for (size_t c = 0; c < a.candidates.size(); ++c) {
      EXPECT_EQ(a.candidates[c].pose, b.candidates[c].pose);  // same frame O
    }
  }
  EXPECT_NE(m.objects[1].origin.view_X_OC, m.objects[2].origin.view_X_OC);
  const DatasetStats stats = ComputeDatasetStats(m);
  EXPECT_EQ(stats.partial_views, 2);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace affordbench
