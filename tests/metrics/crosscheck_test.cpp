// The crosscheck summary (confusion matrix, agreement) and its store tables (schema version 2,
// version-1 stores still read and upgraded in place).
#include "affordbench/metrics/crosscheck.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include "affordbench/core/error.h"
#include "affordbench/metrics/store.h"
#include "metrics/test_fixtures.h"

namespace affordbench::metrics {
namespace {

using testing::TempDir;
using testing::UserVersion;
using testing::TestRun;
using testing::TestTrial;

CrosscheckTrialRecord Judged(const std::string& object, int pose, const std::string& bullet,
                             const std::string& mujoco) {
  CrosscheckTrialRecord t;
  t.object_id = object;
  t.category = object.substr(0, object.find('_'));
  t.pose_index = pose;
  t.bullet_outcome = bullet;
  t.mujoco_outcome = mujoco;
  t.mujoco_cpu_time_s = 0.001 * (pose + 1);
  return t;
}

TEST(Crosscheck, ConfusionMatrixAndAgreementHandCounted) {
  const std::vector<CrosscheckTrialRecord> trials = {
      Judged("box_a", 0, "success", "success"),
      Judged("box_a", 1, "slipped", "empty"),  // both failures: agree
      Judged("box_a", 2, "unstable", "success"),
      Judged("fork_1", 0, "collision_at_spawn", "collision_at_spawn"),
      Judged("fork_1", 1, "success", "slipped"),
  };
  const CrosscheckSummary s = SummarizeCrosscheck(trials);
  EXPECT_EQ(s.trials, 5);
  EXPECT_EQ(s.confusion[0][0], 1);  // success, success
  EXPECT_EQ(s.confusion[1][2], 1);  // slipped, empty
  EXPECT_EQ(s.confusion[4][0], 1);  // unstable, success
  EXPECT_EQ(s.confusion[3][3], 1);
  EXPECT_EQ(s.confusion[0][1], 1);
  EXPECT_EQ(s.agreement.k, 3);
  EXPECT_EQ(s.agreement.n, 5);
  EXPECT_NEAR(*s.agreement.rate, 0.6, 1e-12);
  EXPECT_LT(s.agreement.lo, 0.6);
  EXPECT_GT(s.agreement.hi, 0.6);
  EXPECT_EQ(s.agreement_stepped.k, 2);  // the spawn collision both call is left out
  EXPECT_EQ(s.agreement_stepped.n, 4);
  EXPECT_EQ(s.bullet_unstable, 1);
  EXPECT_EQ(s.mujoco_unstable, 0);
  EXPECT_EQ(s.bullet_success, 2);
  EXPECT_EQ(s.mujoco_success, 2);
  ASSERT_EQ(s.per_object.size(), 2u);
  EXPECT_EQ(s.per_object[0].name, "box_a");
  EXPECT_EQ(s.per_object[0].agreement.k, 2);
  EXPECT_EQ(s.per_object[1].agreement.k, 1);
  ASSERT_EQ(s.per_category.size(), 2u);
  EXPECT_EQ(s.per_category[1].name, "fork");
  EXPECT_NEAR(s.mujoco_cpu_ms_median, 2.0, 1e-9) << "over the 4 stepped MuJoCo trials: 1,2,3,2";

  const std::string text = FormatCrosscheck(s, trials);
  EXPECT_NE(text.find("disagreeing trials (2)"), std::string::npos);
  EXPECT_NE(text.find("Bullet unstable"), std::string::npos);
  EXPECT_NE(text.find("60.0%"), std::string::npos);
}

TEST(Crosscheck, UnknownOutcomeIsAnInputError) {
  EXPECT_THROW(SummarizeCrosscheck({Judged("o", 0, "held", "success")}), InputError);
}

TEST(Crosscheck, StoredCrosscheckRoundTrips) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  const int64_t run = store.OpenRun(TestRun());
  ASSERT_TRUE(store.InsertTrial(TestTrial(run, "mug_1", "grasp", 0)));
  CrosscheckInfo info{
      "MuJoCo 2.2.2", "{\"time_step_s\": 0.001}", "name: shake-v1\n", "stored", "test", ""};
  CrosscheckTrialRecord t = Judged("mug_1", 0, "success", "slipped");
  t.affordance = "grasp";
  t.X_OG = {0, 0, 0, 1, 0.01, 0.02, 0.13};
  t.mujoco_object_translation_m = 0.031;
  t.mujoco_steps = 1900;
  const int64_t id = store.InsertCrosscheck(run, info, {t});
  const std::vector<StoredCrosscheck> back = store.LoadCrosschecks(run);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].id, id);
  EXPECT_EQ(back[0].info.engine, "MuJoCo 2.2.2");
  EXPECT_EQ(back[0].info.bullet_source, "stored");
  EXPECT_FALSE(back[0].info.created_utc.empty());
  ASSERT_EQ(back[0].trials.size(), 1u);
  EXPECT_EQ(back[0].trials[0].affordance, "grasp");
  EXPECT_EQ(back[0].trials[0].X_OG, t.X_OG);
  EXPECT_EQ(back[0].trials[0].mujoco_outcome, "slipped");
  EXPECT_DOUBLE_EQ(back[0].trials[0].mujoco_object_translation_m, 0.031);
  EXPECT_EQ(back[0].trials[0].mujoco_steps, 1900);
}

// A version-1 store (the schema before the crosscheck tables), made from a current one.
void MakeVersionOneStore(const std::string& path) {
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    ASSERT_TRUE(store.InsertTrial(TestTrial(run, "mug_1", "grasp", 0)));
  }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "DROP TABLE crosscheck_trials; DROP TABLE crosschecks; "
                         "DROP TABLE trial_digests; DROP TABLE object_assets; "
                         "DROP TABLE run_replay; PRAGMA user_version = 1;",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
}

TEST(Crosscheck, VersionOneStoreReadsAsBeforeAndIsUpgradedWhenWritten) {
  TempDir dir;
  const std::string path = dir / "v1.sqlite";
  MakeVersionOneStore(path);
  ASSERT_EQ(UserVersion(path), 1);
  {
    const ResultsStore read_only(path, ResultsStore::Mode::kReadOnly);
    const StoredRun run = read_only.FindRun("");
    EXPECT_EQ(read_only.LoadTrials(run.id).size(), 1u);
    EXPECT_TRUE(read_only.LoadCrosschecks(run.id).empty());
  }
  EXPECT_EQ(UserVersion(path), 1) << "reading never changes the file";
  {
    ResultsStore store(path);
    const StoredRun run = store.FindRun("");
    EXPECT_EQ(store.LoadTrials(run.id).size(), 1u);
    CrosscheckTrialRecord t = Judged("mug_1", 0, "success", "success");
    t.affordance = "grasp";
    store.InsertCrosscheck(run.id, {"MuJoCo 2.2.2", "{}", "", "stored", "test", ""}, {t});
    EXPECT_EQ(store.LoadCrosschecks(run.id).size(), 1u);
  }
  EXPECT_EQ(UserVersion(path), kStoreSchemaVersion);
}

}  // namespace
}  // namespace affordbench::metrics
