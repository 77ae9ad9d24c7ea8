#include "affordbench/metrics/store.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <map>

#include "affordbench/core/error.h"
#include "affordbench/metrics/digest.h"
#include "metrics/test_fixtures.h"

namespace affordbench::metrics {
namespace {

using testing::TempDir;
using testing::TestRun;
using testing::TestTrial;

TEST(ResultsStore, TrialsAndContactsRoundTrip) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  const int64_t run = store.OpenRun(TestRun());
  const TrialRecord t = TestTrial(run, "mug_1", "grasp the handle", 2);
  ASSERT_TRUE(store.InsertTrial(t));
  const std::vector<TrialRecord> back = store.LoadTrials(run);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].key, t.key);
  EXPECT_EQ(back[0].category, "mug");
  EXPECT_EQ(back[0].outcome, "success");
  EXPECT_EQ(back[0].X_OG, t.X_OG);
  ASSERT_EQ(back[0].contacts_after_close.size(), 3u);
  EXPECT_EQ(back[0].contacts_final.size(), 3u);
  EXPECT_EQ(back[0].contacts_after_close[2].pad, 0);
  EXPECT_DOUBLE_EQ(back[0].contacts_after_close[2].impulse, 2.5);
  EXPECT_DOUBLE_EQ(back[0].contacts_after_close[2].p_O.x(), 0.002);
  EXPECT_EQ(back[0].steps, 600);
}

TEST(ResultsStore, ADuplicateTrialIsNeverCountedTwice) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  const int64_t run = store.OpenRun(TestRun());
  EXPECT_TRUE(store.InsertTrial(TestTrial(run, "o", "grasp", 0)));
  EXPECT_FALSE(store.InsertTrial(TestTrial(run, "o", "grasp", 0)));
  EXPECT_TRUE(store.InsertTrial(TestTrial(run, "o", "grasp", 1)));
  EXPECT_EQ(store.TrialCount(run), 2);
  const std::set<TrialKey> done = store.DoneTrialKeys(run);
  EXPECT_EQ(done.size(), 2u);
  EXPECT_TRUE(done.count({run, "o", "grasp", 1}));
  EXPECT_FALSE(done.count({run, "o", "grasp", 2}));
  EXPECT_EQ(store.LoadTrials(run)[0].contacts_after_close.size(), 1u);  // not doubled
}

TEST(ResultsStore, ReopeningARunByNameResumesIt) {
  TempDir dir;
  int64_t first = 0;
  {
    ResultsStore store(dir / "r.sqlite");
    first = store.OpenRun(TestRun());
    store.InsertTrial(TestTrial(first, "o", "grasp", 0));
  }
  ResultsStore store(dir / "r.sqlite");
  EXPECT_EQ(store.OpenRun(TestRun()), first);
  EXPECT_NE(store.OpenRun(TestRun("run-b")), first);
  EXPECT_EQ(store.Runs().size(), 2u);
  EXPECT_EQ(store.FindRun("").info.name, "run-b");  // latest
  EXPECT_EQ(store.FindRun("run-a").trials, 1);
  EXPECT_THROW(store.FindRun("nope"), InputError);
}

TEST(ResultsStore, ResumingWithADifferentCheckpointIsRefused) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  store.OpenRun(TestRun());
  RunInfo other = TestRun();
  other.checkpoint_hash = "ckpt-2";
  EXPECT_THROW(store.OpenRun(other), InputError);
}

TEST(ResultsStore, CloudsAndMapsRoundTrip) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  const int64_t run = store.OpenRun(TestRun());
  store.PutObjectCloud(run, {"mug_1", "mug", {{0, 0, 0}, {0.01f, 0.02f, 0.03f}}});
  AffordanceMapRecord m;
  m.object_id = "mug_1";
  m.text = "pour";
  m.kind = AffordanceKind::kFunction;
  m.predicted = {1, 0};
  m.scores = {0.9f, 0.1f};
  m.gt_region = {1, 1};
  m.gt_grasp_region = {0, 1};
  m.gt_poses = {{0, 0, 0, 1, 0.1, 0.2, 0.3}};
  store.PutAffordanceMap(run, m);
  store.PutAffordanceMap(run, m);  // replace, not duplicate
  const auto clouds = store.LoadObjectClouds(run);
  ASSERT_EQ(clouds.size(), 1u);
  EXPECT_EQ(clouds[0].points[1], Eigen::Vector3f(0.01f, 0.02f, 0.03f));
  const auto maps = store.LoadAffordanceMaps(run);
  ASSERT_EQ(maps.size(), 1u);
  EXPECT_EQ(maps[0].kind, AffordanceKind::kFunction);
  EXPECT_EQ(maps[0].predicted, m.predicted);
  EXPECT_EQ(maps[0].scores, m.scores);
  EXPECT_EQ(maps[0].gt_grasp_region, m.gt_grasp_region);
  EXPECT_EQ(maps[0].gt_poses, m.gt_poses);
  EXPECT_TRUE(maps[0].predicted_poses.empty());
}

// Schema v5: each trial's functional test (function-v1) round-trips; a trial run without it
// reads back with the test off.
TEST(ResultsStore, FunctionalOutcomesRoundTripAndATrialWithoutTheTestReadsOff) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  EXPECT_EQ(testing::UserVersion(dir / "r.sqlite"), kStoreSchemaVersion);
  const int64_t run = store.OpenRun(TestRun());
  TrialRecord pour = TestTrial(run, "mug_1", "pour", 0);
  pour.function_test = "pour";
  pour.functional_outcome = kFunctionalFailObstructed;
  pour.function_clearance_m = 0.0031;
  pour.output_digest = TrialOutputDigest(pour);
  TrialRecord grasp = TestTrial(run, "mug_1", "grasp", 1);
  grasp.function_test = kFunctionTestGraspType;  // not tested: clearance not measured (NaN)
  grasp.output_digest = TrialOutputDigest(grasp);
  const TrialRecord off = TestTrial(run, "mug_1", "open", 2);
  ASSERT_TRUE(store.InsertTrial(pour));
  ASSERT_TRUE(store.InsertTrial(grasp));
  ASSERT_TRUE(store.InsertTrial(off));
  std::map<std::string, TrialRecord> back;
  for (const TrialRecord& t : store.LoadTrials(run)) back[t.key.affordance] = t;
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(back["pour"].function_test, "pour");
  EXPECT_EQ(back["pour"].functional_outcome, "fail_obstructed");
  EXPECT_DOUBLE_EQ(back["pour"].function_clearance_m, 0.0031);
  EXPECT_EQ(back["pour"].output_digest, TrialOutputDigest(back["pour"]));
  EXPECT_EQ(back["pour"].output_digest, pour.output_digest);
  EXPECT_EQ(back["grasp"].function_test, "grasp-type");
  EXPECT_EQ(back["grasp"].functional_outcome, "not_tested");
  EXPECT_TRUE(std::isnan(back["grasp"].function_clearance_m));
  EXPECT_EQ(back["grasp"].output_digest, grasp.output_digest);
  EXPECT_FALSE(back["open"].function_enabled());
  EXPECT_EQ(back["open"].functional_outcome, "not_tested");
  // The verdict enters the output digest only when the test ran.
  TrialRecord stripped = pour;
  stripped.function_test = kFunctionTestNone;
  EXPECT_NE(TrialOutputDigest(stripped), pour.output_digest);
  stripped.functional_outcome = kFunctionalPass;
  EXPECT_EQ(TrialOutputDigest(stripped), TrialOutputDigest(TestTrial(run, "mug_1", "pour", 0)));
}

// A schema-v4 store (before trial_functions) reads with every trial's function test off, and
// opened for writing gains the table without touching its trials.
TEST(ResultsStore, AVersion4StoreReadsWithEveryFunctionTestOff) {
  TempDir dir;
  const std::string path = dir / "v4.sqlite";
  std::string digest;
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    const TrialRecord t = TestTrial(run, "mug_1", "pour", 0);
    digest = TrialOutputDigest(t);
    ASSERT_TRUE(store.InsertTrial(t));
  }
  // What a version-4 binary wrote: the same tables but trial_functions, user_version 4.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "DROP TABLE trial_functions; PRAGMA user_version = 4", nullptr,
                         nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  {
    ResultsStore store(path, ResultsStore::Mode::kReadOnly);
    const std::vector<TrialRecord> trials = store.LoadTrials(store.FindRun("").id);
    ASSERT_EQ(trials.size(), 1u);
    EXPECT_EQ(trials[0].function_test, kFunctionTestNone);
    EXPECT_EQ(trials[0].functional_outcome, kFunctionalNotTested);
    EXPECT_TRUE(std::isnan(trials[0].function_clearance_m));
    EXPECT_EQ(trials[0].output_digest, digest);
  }
  EXPECT_EQ(testing::UserVersion(path), 4);
  {
    ResultsStore store(path);  // upgraded in place
    const int64_t run = store.FindRun("").id;
    TrialRecord t = TestTrial(run, "mug_1", "pour", 1);
    t.function_test = "pour";
    t.functional_outcome = kFunctionalPass;
    t.function_clearance_m = 0.02;
    ASSERT_TRUE(store.InsertTrial(t));
    const std::vector<TrialRecord> trials = store.LoadTrials(run);
    ASSERT_EQ(trials.size(), 2u);
    EXPECT_FALSE(trials[0].function_enabled());
    EXPECT_EQ(trials[0].output_digest, digest);
    EXPECT_EQ(trials[1].functional_outcome, kFunctionalPass);
  }
  EXPECT_EQ(testing::UserVersion(path), kStoreSchemaVersion);
}

TEST(ResultsStore, NewerSchemaVersionIsAClearInputError) {
  TempDir dir;
  const std::string path = dir / "r.sqlite";
  { ResultsStore store(path); }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "PRAGMA user_version = 99", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  try {
    ResultsStore store(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("schema version 99"), std::string::npos) << e.what();
  }
}

TEST(ResultsStore, AFileThatIsNotAStoreIsAnInputError) {
  TempDir dir;
  std::ofstream(dir / "junk.sqlite") << "this is not sqlite at all, just some text padding padding";
  EXPECT_THROW(ResultsStore(dir / "junk.sqlite"), InputError);
  EXPECT_THROW(ResultsStore(dir / "missing.sqlite", ResultsStore::Mode::kReadOnly), InputError);
}

// A first run killed between SQLite creating the WAL file and the schema being written leaves a
// blank file: the runner treats it as absent (found by scripts/soak.sh).
TEST(ResultsStore, OnlyAnSqliteFileWithoutSchemaIsBlank) {
  TempDir dir;
  const std::string blank = dir / "blank.sqlite", real = dir / "real.sqlite",
                    junk = dir / "junk.sqlite";
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(blank.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "PRAGMA journal_mode = WAL", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  EXPECT_TRUE(ResultsStore::IsBlank(blank));
  { ResultsStore store(real); }
  EXPECT_FALSE(ResultsStore::IsBlank(real));
  std::ofstream(junk) << "this is not sqlite at all, just some text padding padding";
  EXPECT_FALSE(ResultsStore::IsBlank(junk));
  EXPECT_FALSE(ResultsStore::IsBlank(dir / "missing.sqlite"));
  { ResultsStore store(blank); }  // a read-write open writes the schema into it
  EXPECT_FALSE(ResultsStore::IsBlank(blank));
}

// The runner's loop, as a resumed run would do it: skip what is done, write the rest.
int WriteMissingTrials(ResultsStore& store, int64_t run, int total) {
  const std::set<TrialKey> done = store.DoneTrialKeys(run);
  int written = 0;
  for (int i = 0; i < total; ++i) {
    const TrialRecord t = TestTrial(run, "obj", "grasp", i);
    if (done.count(t.key)) continue;
    written += store.InsertTrial(t);
  }
  return written;
}

TEST(ResultsStore, AKilledWriterLeavesOnlyWholeTrialsAndResumeSkipsThem) {
  TempDir dir;
  const std::string path = dir / "r.sqlite";
  int64_t run = 0;
  {
    ResultsStore store(path);
    run = store.OpenRun(TestRun());
  }
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(ready[0]);
    ResultsStore store(path);            // the child's own connection
    for (int i = 0; i < 1000000; ++i) {  // writes until killed (bounded, in case nobody does)
      store.InsertTrial(TestTrial(run, "obj", "grasp", i));
      if (i == 20) (void)!write(ready[1], "x", 1);  // enough written: the parent may kill now
    }
    _exit(0);
  }
  // Whatever happens below, the child does not outlive the test.
  struct KillOnExit {
    pid_t pid;
    ~KillOnExit() {
      if (pid > 0) {
        kill(pid, SIGKILL);
        waitpid(pid, nullptr, 0);
      }
    }
  } guard{child};
  close(ready[1]);
  char byte = 0;
  ASSERT_EQ(read(ready[0], &byte, 1), 1);
  close(ready[0]);
  kill(child, SIGKILL);  // mid-run: between two trials or inside one's transaction
  int status = 0;
  waitpid(child, &status, 0);
  guard.pid = -1;
  ASSERT_TRUE(WIFSIGNALED(status));

  ResultsStore store(path);
  const std::vector<TrialRecord> survived = store.LoadTrials(run);
  const int n = static_cast<int>(survived.size());
  ASSERT_GE(n, 21);
  for (int i = 0; i < n; ++i) {  // whole trials only, in the order written, none missing
    const TrialRecord& t = survived[i];
    const size_t expected = static_cast<size_t>(t.key.pose_index % 3 + 1);
    EXPECT_EQ(t.contacts_after_close.size(), expected) << "trial " << t.key.pose_index;
    EXPECT_EQ(t.contacts_final.size(), expected) << "trial " << t.key.pose_index;
  }
  EXPECT_EQ(store.DoneTrialKeys(run).size(), static_cast<size_t>(n));
  EXPECT_TRUE(store.DoneTrialKeys(run).count({run, "obj", "grasp", n - 1}));
  const int total = n + 30;
  EXPECT_EQ(WriteMissingTrials(store, run, total), 30);  // resume writes only the missing ones
  EXPECT_EQ(store.TrialCount(run), total);
  EXPECT_EQ(WriteMissingTrials(store, run, total), 0);  // a second resume writes nothing
}

}  // namespace
}  // namespace affordbench::metrics
