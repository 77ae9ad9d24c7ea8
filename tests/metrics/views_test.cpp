// Partial views in the store (schema v6) and the report's per-view figures.
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <nlohmann/json.hpp>

#include "affordbench/core/error.h"
#include "affordbench/metrics/report.h"
#include "affordbench/metrics/store.h"
#include "metrics/test_fixtures.h"

namespace affordbench::metrics {
namespace {

using testing::TempDir;
using testing::TestRun;

ObjectViewRecord TestView() {
  ObjectViewRecord v;
  v.object_id = "mug_1@cam";
  v.base_object_id = "mug_1";
  v.view = "cam";
  v.view_json = R"({"camera":"d435","azimuth_deg":30})";
  v.seen_points = 3210;
  v.distinct_points = 2048;
  v.render_ms = 12.5;
  v.gt_points = {{0, 0, 0}, {0.01f, 0, 0}, {0.02f, 0, 0}, {0.03f, 0, 0}};
  v.gt_labels.push_back({"grasp", {1, 1, 1, 1}, {1, 1, 1, 1}});
  return v;
}

TEST(StoreViews, AViewRoundTripsAndAVersion7StoreReadsWithoutViews) {
  TempDir dir;
  const std::string path = dir / "r.sqlite";
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    store.PutObjectView(run, TestView());
    const std::vector<ObjectViewRecord> views = store.LoadObjectViews(run);
    ASSERT_EQ(views.size(), 1u);
    const ObjectViewRecord& v = views[0];
    EXPECT_EQ(v.object_id, "mug_1@cam");
    EXPECT_EQ(v.base_object_id, "mug_1");
    EXPECT_EQ(v.view, "cam");
    EXPECT_EQ(v.view_json, TestView().view_json);
    EXPECT_EQ(v.seen_points, 3210);
    EXPECT_EQ(v.distinct_points, 2048);
    EXPECT_DOUBLE_EQ(v.render_ms, 12.5);
    EXPECT_EQ(v.gt_points, TestView().gt_points);
    ASSERT_EQ(v.gt_labels.size(), 1u);
    EXPECT_EQ(v.gt_labels[0].text, "grasp");
    EXPECT_EQ(v.gt_labels[0].region, (std::vector<uint8_t>{1, 1, 1, 1}));
    ObjectViewRecord bad = TestView();
    bad.gt_labels[0].region.pop_back();
    EXPECT_THROW(store.PutObjectView(run, bad), InputError);
  }
  EXPECT_EQ(testing::UserVersion(path), kStoreSchemaVersion);
  // What a version-7 binary wrote (selections, no views): no view tables.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "DROP TABLE object_views; DROP TABLE object_view_labels; PRAGMA "
                         "user_version = 7",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  {
    ResultsStore store(path, ResultsStore::Mode::kReadOnly);
    EXPECT_TRUE(store.LoadObjectViews(store.FindRun("").id).empty());
  }
  {
    ResultsStore store(path);  // upgraded in place
    const int64_t run = store.FindRun("").id;
    EXPECT_TRUE(store.LoadObjectViews(run).empty());
    store.PutObjectView(run, TestView());
    EXPECT_EQ(store.LoadObjectViews(run).size(), 1u);
  }
  EXPECT_EQ(testing::UserVersion(path), kStoreSchemaVersion);
}

// One full object and its partial view: the view's cloud holds only the two points the camera
// saw (x = 0, 0.01); each trial has pad 0 at x = 0 and pad 1 at x = 0.03, on the unseen side.
std::string MakeViewStore(const TempDir& dir) {
  const std::string path = dir / "results.sqlite";
  ResultsStore store(path);
  const int64_t run = store.OpenRun(TestRun());
  const std::vector<Eigen::Vector3f> full = TestView().gt_points;
  const std::vector<Eigen::Vector3f> seen = {{0, 0, 0}, {0.01f, 0, 0}};
  store.PutObjectCloud(run, {"mug_1", "mug", full});
  store.PutObjectCloud(run, {"mug_1@cam", "mug", seen});
  AffordanceMapRecord m_full{"mug_1",      "grasp", AffordanceKind::kGrasp,
                             {1, 1, 1, 1}, {},      {1, 1, 1, 1},
                             {1, 1, 1, 1}, {},      {}};
  AffordanceMapRecord m_cam{
      "mug_1@cam", "grasp", AffordanceKind::kGrasp, {1, 0}, {}, {1, 1}, {1, 1}, {}, {}};
  store.PutAffordanceMap(run, m_full);
  store.PutAffordanceMap(run, m_cam);
  store.PutObjectView(run, TestView());
  auto trial = [&](const std::string& object, int i, const std::string& outcome) {
    TrialRecord t;
    t.key = {run, object, "grasp", i};
    t.category = "mug";
    t.outcome = outcome;
    ContactRecord a, b;
    a.pad = 0;
    a.p_O = Eigen::Vector3d(0, 0, 0);
    a.impulse = 1;
    b.pad = 1;
    b.p_O = Eigen::Vector3d(0.03, 0, 0);
    b.impulse = 1;
    t.contacts_after_close = {a, b};
    t.contacts_final = t.contacts_after_close;
    ASSERT_TRUE(store.InsertTrial(t));
  };
  trial("mug_1", 0, kOutcomeSuccess);
  trial("mug_1", 1, kOutcomeSuccess);
  trial("mug_1@cam", 0, kOutcomeSuccess);
  trial("mug_1@cam", 1, kOutcomeSlipped);
  return path;
}

TEST(ReportViews, GroundTruthIsJudgedOnTheFullCloudAndEachViewGetsItsRow) {
  TempDir dir;
  const Report r = ComputeReport(LoadReportInputs(MakeViewStore(dir)));
  ASSERT_EQ(r.by_view.size(), 2u);
  EXPECT_EQ(r.by_view[0].view, "full");
  EXPECT_EQ(r.by_view[1].view, "cam");
  EXPECT_EQ(r.by_view[0].stats.trials, 2);
  EXPECT_EQ(r.by_view[0].stats.success.k, 2);
  EXPECT_EQ(r.by_view[0].stats.consistent_success.k, 2);
  // The held view trial is consistent although pad 1 touched what the camera did not see.
  EXPECT_EQ(r.by_view[1].stats.trials, 2);
  EXPECT_EQ(r.by_view[1].stats.success.k, 1);
  EXPECT_EQ(r.by_view[1].stats.consistent_success.k, 1);
  // Predicted region over the view's cloud: pad 0's point is predicted, pad 1 is unmatched.
  EXPECT_FALSE(r.checked[2].check.both_pads_in_pred);
  EXPECT_TRUE(r.checked[2].check.both_pads_in_gt);
  ASSERT_TRUE(r.by_view[1].success_drop.has_value());
  EXPECT_DOUBLE_EQ(*r.by_view[1].success_drop, 0.5);
  EXPECT_DOUBLE_EQ(*r.by_view[1].consistent_drop, 0.5);
  EXPECT_FALSE(r.by_view[0].success_drop.has_value());
  // Map IoU per view: full 1.0; the view predicts 1 of its 2 region points.
  EXPECT_DOUBLE_EQ(*r.by_view[0].affordance.miou_texts, 1.0);
  EXPECT_DOUBLE_EQ(*r.by_view[1].affordance.miou_texts, 0.5);
  EXPECT_DOUBLE_EQ(*r.by_view[1].seen_points_median, 3210);
  EXPECT_FALSE(r.by_view[0].seen_points_median.has_value());
  ASSERT_EQ(r.by_view[1].by_category.size(), 1u);
  EXPECT_EQ(r.by_view[1].by_category[0].name, "mug");

  const nlohmann::json j = nlohmann::json::parse(ReportJson(r));
  EXPECT_EQ(j["version"], 3);
  ASSERT_EQ(j["views"].size(), 2u);
  EXPECT_EQ(j["views"][1]["view"], "cam");
  EXPECT_DOUBLE_EQ(j["views"][1]["success_drop_vs_full"].get<double>(), 0.5);
  EXPECT_EQ(j["object_views"][0]["camera"]["azimuth_deg"], 30);
  EXPECT_NE(SummaryMarkdown(r).find("## Per view"), std::string::npos);
  EXPECT_NE(ReportHtml(r, {}).find("id='views'"), std::string::npos);
}

TEST(ReportViews, AFullCloudRunHasNoViewSection) {
  TempDir dir;
  const std::string path = dir / "results.sqlite";
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    store.PutObjectCloud(run, {"mug_1", "mug", TestView().gt_points});
    ASSERT_TRUE(store.InsertTrial(testing::TestTrial(run, "mug_1", "grasp", 0)));
  }
  const Report r = ComputeReport(LoadReportInputs(path));
  EXPECT_TRUE(r.by_view.empty());
  EXPECT_FALSE(nlohmann::json::parse(ReportJson(r)).contains("views"));
  EXPECT_EQ(SummaryMarkdown(r).find("Per view"), std::string::npos);
}

}  // namespace
}  // namespace affordbench::metrics
