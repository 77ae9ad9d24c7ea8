// ExpandViews: one run object per (object, view).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "affordbench/core/error.h"
#include "affordbench/runner/stages.h"
#include "runner/runner_fixtures.h"

namespace affordbench::runner {
namespace {

using testing::TestScenario;

std::vector<RunObject> Expanded(const std::string& yaml) {
  const Scenario s = TestScenario(yaml);
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  return ExpandViews(std::move(objects));
}

TEST(ExpandViews, WithoutAViewKeyEveryObjectIsExactlyWhatMakeCloudsMade) {
  const std::string yaml = "objects: [{generated: {category: mug}}]\nqueries: [grasp]\n";
  const Scenario s = TestScenario(yaml);
  std::vector<RunObject> plain = MaterializeObjects(s);
  MakeClouds(plain);
  const std::vector<RunObject> expanded = Expanded(yaml);
  ASSERT_EQ(expanded.size(), 1u);
  EXPECT_EQ(expanded[0].id, plain[0].id);
  EXPECT_TRUE(expanded[0].view.full);
  EXPECT_TRUE(expanded[0].base_id.empty());
  EXPECT_EQ(expanded[0].cloud.points, plain[0].cloud.points);
  EXPECT_EQ(&expanded[0].TruthCloud(), &expanded[0].cloud);
}

TEST(ExpandViews, ASweepGivesOneObjectPerViewWithThePartialCloudLabelledFromTheFullOne) {
  const std::vector<RunObject> objects = Expanded(
      "objects:\n"
      "  - {generated: {category: mug}}\n"
      "  - {generated: {category: knife}, view: full}\n"
      "queries: [grasp]\n"
      "view: [full, {azimuth_deg: 30, elevation_deg: 30, distance_m: 0.5, noise: true}]\n");
  ASSERT_EQ(objects.size(), 3u);
  EXPECT_EQ(objects[0].id, "mug_s0_00");
  EXPECT_EQ(objects[1].id, "mug_s0_00@d435_az30_el30_d0.5_noise");
  EXPECT_EQ(objects[2].id, "knife_s0_00");  // its own `view: full`
  const RunObject& full = objects[0];
  const RunObject& view = objects[1];
  EXPECT_EQ(view.base_id, "mug_s0_00");
  EXPECT_FALSE(view.view.full);
  EXPECT_EQ(view.asset_hash, full.asset_hash);  // the same physics body
  ASSERT_EQ(view.cloud.points.size(), 2048u);
  EXPECT_GT(view.seen_points, 1000);
  EXPECT_EQ(view.full_cloud.points, full.cloud.points);
  EXPECT_EQ(&view.TruthCloud(), &view.full_cloud);
  ASSERT_TRUE(view.labelled);
  ASSERT_EQ(view.cloud.affordances.size(), full.cloud.affordances.size());
  // The camera at azimuth 30 deg sees the +x/+y side: the cloud's centroid leans that way.
  Eigen::Vector3f seen = Eigen::Vector3f::Zero(), all = Eigen::Vector3f::Zero();
  for (const auto& p : view.cloud.points) seen += p / 2048.0f;
  for (const auto& p : full.cloud.points) all += p / float(full.cloud.points.size());
  const Eigen::Vector3f toward(std::cos(0.5236f), std::sin(0.5236f), 0);
  EXPECT_GT((seen - all).dot(toward), 0.005f);
  // Every label is that of the nearest full-cloud point.
  const int k = view.cloud.FindAffordance("grasp");
  ASSERT_GE(k, 0);
  for (size_t i = 0; i < view.cloud.points.size(); i += 97) {
    size_t best = 0;
    for (size_t j = 1; j < full.cloud.points.size(); ++j) {
      if ((full.cloud.points[j] - view.cloud.points[i]).squaredNorm() <
          (full.cloud.points[best] - view.cloud.points[i]).squaredNorm()) {
        best = j;
      }
    }
    EXPECT_EQ(view.cloud.affordances[k].region[i], full.cloud.affordances[k].region[best]);
  }
  // The store's record: the view, the camera and the full cloud's labels of the planned texts.
  const metrics::ObjectViewRecord record = ObjectViewRecordOf(view, {{"grasp", k}});
  EXPECT_EQ(record.object_id, view.id);
  EXPECT_EQ(record.base_object_id, "mug_s0_00");
  EXPECT_EQ(record.view, "d435_az30_el30_d0.5_noise");
  EXPECT_EQ(record.seen_points, view.seen_points);
  EXPECT_EQ(record.gt_points.size(), full.cloud.points.size());
  ASSERT_EQ(record.gt_labels.size(), 1u);
  EXPECT_EQ(record.gt_labels[0].region, full.cloud.affordances[k].region);
  const nlohmann::json camera = nlohmann::json::parse(record.view_json);
  EXPECT_EQ(camera["intrinsics"]["fx"], 385.0);
  EXPECT_EQ(camera["azimuth_deg"], 30.0);
  EXPECT_EQ(camera["noise"], true);
  // Deterministic.
  const std::vector<RunObject> again = Expanded(
      "objects:\n"
      "  - {generated: {category: mug}}\n"
      "  - {generated: {category: knife}, view: full}\n"
      "queries: [grasp]\n"
      "view: [full, {azimuth_deg: 30, elevation_deg: 30, distance_m: 0.5, noise: true}]\n");
  EXPECT_EQ(again[1].cloud.points, view.cloud.points);
}

TEST(ExpandViews, AViewThatSeesNothingIsAnErrorNamingTheEntryAndTheView) {
  try {
    Expanded(
        "objects: [{generated: {category: mug}}]\nqueries: [grasp]\n"
        "view: {X_OC: [0, 0, 0, 1, 0, 0, 0.6], name: looking-up}\n");  // above, facing +z
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("objects[0] (mug_s0_00) view looking-up"), std::string::npos) << what;
    EXPECT_NE(what.find("sees no point"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace affordbench::runner
