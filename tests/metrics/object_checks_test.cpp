// The object_checks table (schema version 3) and the report's objects and warnings sections.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <nlohmann/json.hpp>

#include "affordbench/metrics/report.h"
#include "affordbench/metrics/store.h"
#include "metrics/test_fixtures.h"

namespace affordbench::metrics {
namespace {

using ::testing::HasSubstr;
using testing::TempDir;
using testing::UserVersion;
using testing::TestRun;
using testing::TestTrial;

ObjectCheckRecord Check(const std::string& id, double buried, bool meets_goal) {
  ObjectCheckRecord c;
  c.object_id = id;
  c.source = "/scans/" + id + ".obj";
  c.scale = 0.001;
  c.up = "y";
  c.extent_m = 0.121;
  c.mass_kg = 0.0312;
  c.mass_model = "areal";
  c.hulls = 41;
  c.samples = 10000;
  c.tolerance_m = 0.001;
  c.outside_share = 0.0001;
  c.buried_share = buried;
  c.overhang_share = 0.002;
  c.max_outside_m = 0.0011;
  c.max_buried_m = 0.0042;
  c.max_overhang_m = 0.003;
  c.meets_goal = meets_goal;
  c.load_ms = 812.5;
  if (!meets_goal) {
    c.notes.push_back({"warning", "hull_fit", c.source + ": collision hulls miss 0.0 %"});
  }
  c.notes.push_back({"info", "open_surface", c.source + ": open surface (12 boundary edges)"});
  return c;
}

TEST(ObjectChecks, RoundTripThroughTheStore) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  const int64_t run = store.OpenRun(TestRun());
  store.PutObjectCheck(run, Check("fork", 0.034, false));
  store.PutObjectCheck(run, Check("bowl", 0.0, true));
  store.PutObjectCheck(run, Check("bowl", 0.001, true));  // replaces
  const std::vector<ObjectCheckRecord> back = store.LoadObjectChecks(run);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].object_id, "bowl");  // ordered by id
  EXPECT_DOUBLE_EQ(back[0].buried_share, 0.001);
  const ObjectCheckRecord& fork = back[1];
  const ObjectCheckRecord want = Check("fork", 0.034, false);
  EXPECT_EQ(fork.source, want.source);
  EXPECT_EQ(fork.up, "y");
  EXPECT_DOUBLE_EQ(fork.scale, 0.001);
  EXPECT_DOUBLE_EQ(fork.mass_kg, 0.0312);
  EXPECT_EQ(fork.mass_model, "areal");
  EXPECT_EQ(fork.hulls, 41);
  EXPECT_DOUBLE_EQ(fork.max_buried_m, 0.0042);
  EXPECT_FALSE(fork.meets_goal);
  ASSERT_EQ(fork.notes.size(), 2u);
  EXPECT_EQ(fork.notes[0].level, "warning");
  EXPECT_EQ(fork.notes[0].code, "hull_fit");
  EXPECT_EQ(fork.notes[0].message, want.notes[0].message);
  EXPECT_EQ(fork.warnings(), 1);
}

TEST(ObjectChecks, VersionTwoStoreReadsWithoutChecksAndIsUpgradedWhenWritten) {
  TempDir dir;
  const std::string path = dir / "v2.sqlite";
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    ASSERT_TRUE(store.InsertTrial(TestTrial(run, "mug_1", "grasp", 0)));
  }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "DROP TABLE object_checks; PRAGMA user_version = 2;", nullptr, nullptr,
                         nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  {
    const ResultsStore read_only(path, ResultsStore::Mode::kReadOnly);
    const StoredRun run = read_only.FindRun("");
    EXPECT_EQ(read_only.LoadTrials(run.id).size(), 1u);
    EXPECT_TRUE(read_only.LoadObjectChecks(run.id).empty());
    const Report r = ComputeReport(LoadReportInputs(path));
    EXPECT_EQ(SummaryMarkdown(r).find("## Warnings"), std::string::npos);
  }
  EXPECT_EQ(UserVersion(path), 2) << "reading never changes the file";
  {
    ResultsStore store(path);
    const StoredRun run = store.FindRun("");
    store.PutObjectCheck(run.id, Check("mug_1", 0.0, true));
    EXPECT_EQ(store.LoadObjectChecks(run.id).size(), 1u);
    EXPECT_EQ(store.LoadTrials(run.id).size(), 1u);
  }
  EXPECT_EQ(UserVersion(path), kStoreSchemaVersion);
}

TEST(ObjectChecks, ReportListsWarningsAndFlagsObjectsBelowTheGoal) {
  TempDir dir;
  const std::string path = dir / "r.sqlite";
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    ASSERT_TRUE(store.InsertTrial(TestTrial(run, "fork", "grasp", 0)));
    store.PutObjectCheck(run, Check("fork", 0.034, false));
    store.PutObjectCheck(run, Check("bowl", 0.0, true));
  }
  const Report r = ComputeReport(LoadReportInputs(path));
  const std::string md = SummaryMarkdown(r);
  EXPECT_THAT(md, HasSubstr("## Warnings"));
  EXPECT_THAT(md, HasSubstr("/scans/fork.obj: collision hulls miss"));
  EXPECT_THAT(md, HasSubstr("| fork | 41 | 0.01% | 3.40% | 0.20% | **below goal** |"));
  EXPECT_THAT(md, HasSubstr("| bowl | 41 | 0.01% | 0.00% | 0.20% | ok |"));
  const std::string html = ReportHtml(r, {});
  EXPECT_THAT(html, HasSubstr("<section id='warnings'>"));
  EXPECT_THAT(html, HasSubstr("<tr class='warn'><td class='name'>fork</td>"));
  EXPECT_THAT(html, HasSubstr("1 of 2 objects had warnings"));
  const nlohmann::json j = nlohmann::json::parse(ReportJson(r));
  EXPECT_EQ(j["objects_with_warnings"], 1);
  ASSERT_EQ(j["warnings"].size(), 1u);
  EXPECT_EQ(j["warnings"][0]["object"], "fork");
  EXPECT_EQ(j["object_checks"].size(), 2u);
}

}  // namespace
}  // namespace affordbench::metrics
