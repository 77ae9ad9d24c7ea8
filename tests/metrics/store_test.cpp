#include "affordbench/metrics/store.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>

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

// Schema v7: a run's selections, trials and maps per selection (the same trial key under two
// selections is two trials), the evaluator's per-pose scores and collision flags, and each
// object's detection time per selection round-trip.
TEST(ResultsStore, SelectionsTrialsMapsAndDetectionTimesRoundTrip) {
  TempDir dir;
  const std::string path = dir / "r.sqlite";
  ResultsStore store(path);
  EXPECT_EQ(kStoreSchemaVersion, 8);
  RunInfo info = TestRun();
  info.selections = {kSelectionRaw, kSelectionEvaluator};
  const int64_t run = store.OpenRun(info);
  EXPECT_EQ(store.FindRun("").info.selections, info.selections);
  EXPECT_EQ(store.OpenRun(info), run);  // resume
  RunInfo other = info;
  other.selections = {kSelectionRaw};
  try {
    store.OpenRun(other);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("other pose selections (raw, evaluator, now raw)"),
              std::string::npos)
        << e.what();
  }
  TrialRecord raw = TestTrial(run, "mug_1", "grasp", 0);
  TrialRecord evaluated = TestTrial(run, "mug_1", "grasp", 0);
  evaluated.key.selection = kSelectionEvaluator;
  evaluated.outcome = kOutcomeSlipped;
  ASSERT_TRUE(store.InsertTrial(raw));
  ASSERT_TRUE(store.InsertTrial(evaluated));
  EXPECT_FALSE(store.InsertTrial(evaluated));  // never counted twice
  const std::set<TrialKey> done = store.DoneTrialKeys(run);
  EXPECT_EQ(done.size(), 2u);
  EXPECT_TRUE(done.count(evaluated.key));
  const std::vector<TrialRecord> trials = store.LoadTrials(run);
  ASSERT_EQ(trials.size(), 2u);
  EXPECT_EQ(trials[0].key.selection, kSelectionEvaluator);  // key order: evaluator < raw
  EXPECT_EQ(trials[0].outcome, kOutcomeSlipped);
  EXPECT_EQ(trials[0].contacts_after_close.size(), 1u);
  EXPECT_EQ(trials[1].key, raw.key);
  EXPECT_EQ(trials[1].outcome, kOutcomeSuccess);

  AffordanceMapRecord m;
  m.object_id = "mug_1";
  m.text = "grasp";
  m.predicted = {1, 0, 1};
  m.scores = {0.9f, 0.1f, 0.8f};
  m.predicted_poses = {Pose7{0, 0, 0, 1, 0.01, 0, 0.1}};
  store.PutAffordanceMap(run, m);
  m.selection = kSelectionEvaluator;
  m.predicted_poses = {Pose7{0, 0, 0, 1, 0.02, 0, 0.1}, Pose7{0, 0, 0, 1, 0.03, 0, 0.1}};
  m.pose_scores = {0.75f, 0.25f};
  m.pose_collides = {0, 1};
  m.candidates = 8;
  m.collision_dropped = 5;
  store.PutAffordanceMap(run, m);
  const std::vector<AffordanceMapRecord> maps = store.LoadAffordanceMaps(run);
  ASSERT_EQ(maps.size(), 2u);
  EXPECT_EQ(maps[0].selection, kSelectionEvaluator);
  EXPECT_EQ(maps[0].predicted_poses, m.predicted_poses);
  EXPECT_EQ(maps[0].pose_scores, m.pose_scores);
  EXPECT_EQ(maps[0].pose_collides, m.pose_collides);
  EXPECT_EQ(maps[0].candidates, 8);
  EXPECT_EQ(maps[0].collision_dropped, 5);
  EXPECT_EQ(maps[1].selection, kSelectionRaw);
  EXPECT_EQ(maps[1].predicted_poses.size(), 1u);
  EXPECT_TRUE(maps[1].pose_scores.empty());
  EXPECT_EQ(maps[1].candidates, 0);
  // The selection's outputs are in the map digest only for a non-raw map.
  AffordanceMapRecord as_raw = maps[0];
  as_raw.selection = kSelectionRaw;
  EXPECT_NE(MapDigest(as_raw), MapDigest(maps[0]));
  as_raw.pose_scores.clear();
  EXPECT_EQ(MapDigest(as_raw), MapDigest(AffordanceMapRecord(as_raw)));

  store.PutDetectionTime(run, {"mug_1", kSelectionRaw, 12.5, 11.0});
  store.PutDetectionTime(run, {"mug_1", kSelectionEvaluator, 30.25, 29.0});
  const std::vector<DetectionTimeRecord> times = store.LoadDetectionTimes(run);
  ASSERT_EQ(times.size(), 2u);
  EXPECT_EQ(times[0].selection, kSelectionEvaluator);
  EXPECT_DOUBLE_EQ(times[0].detect_ms, 30.25);
  EXPECT_DOUBLE_EQ(times[1].detect_cpu_ms, 11.0);

  // The run digest: a raw-only set of trials and maps never sees the selection; a run with
  // another selection does.
  const std::vector<ObjectCloudRecord> clouds;
  std::vector<TrialRecord> raw_trials = {trials[1]};
  std::vector<AffordanceMapRecord> raw_maps = {maps[1]};
  const std::string raw_digest = RunDigest(raw_trials, raw_maps, clouds);
  EXPECT_EQ(RunDigest(raw_trials, raw_maps, clouds), raw_digest);
  EXPECT_NE(RunDigest(trials, maps, clouds), raw_digest);
  std::vector<TrialRecord> relabelled = {trials[1]};
  relabelled[0].key.selection = kSelectionEvaluator;
  std::vector<AffordanceMapRecord> relabelled_maps = {maps[1]};
  relabelled_maps[0].selection = kSelectionEvaluator;
  EXPECT_NE(RunDigest(relabelled, relabelled_maps, clouds), raw_digest);
}

// A schema-v5 store (trials and maps without a selection) reads as raw: its runs have the raw
// selection only, no detection times; opened for writing it is rebuilt to v7 with every row
// and its trial id (contacts, digests) intact, and then takes evaluator trials of the same key.
TEST(ResultsStore, AVersion5StoreReadsAsRawAndIsRebuiltWhenWritten) {
  TempDir dir;
  const std::string path = dir / "v5.sqlite";
  std::string digest;
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    const TrialRecord t = TestTrial(run, "mug_1", "grasp", 2);
    digest = TrialOutputDigest(t);
    ASSERT_TRUE(store.InsertTrial(t));
    AffordanceMapRecord m;
    m.object_id = "mug_1";
    m.text = "grasp";
    m.predicted = {1, 0};
    m.predicted_poses = {Pose7{0, 0, 0, 1, 0.01, 0, 0.1}};
    store.PutAffordanceMap(run, m);
  }
  // What a version-5 binary wrote: trials and affordance_maps without the v7 columns (and the
  // v5 keys), no v6 (shard) or v7 tables, user_version 5.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  const char* downgrade = R"SQL(
    PRAGMA foreign_keys = OFF;
    CREATE TABLE t5(trial_id INTEGER PRIMARY KEY, run_id INTEGER NOT NULL, object_id TEXT NOT NULL,
      category TEXT NOT NULL, affordance TEXT NOT NULL, kind TEXT NOT NULL,
      pose_index INTEGER NOT NULL, qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL,
      qw REAL NOT NULL, tx REAL NOT NULL, ty REAL NOT NULL, tz REAL NOT NULL, outcome TEXT NOT NULL,
      spawn_penetration_m REAL NOT NULL, opening_after_close_m REAL NOT NULL,
      object_translation_m REAL NOT NULL, object_rotation_rad REAL NOT NULL,
      sim_time_s REAL NOT NULL, wall_time_s REAL NOT NULL, steps INTEGER NOT NULL,
      UNIQUE(run_id, object_id, affordance, pose_index));
    INSERT INTO t5 SELECT trial_id, run_id, object_id, category, affordance, kind, pose_index, qx,
      qy, qz, qw, tx, ty, tz, outcome, spawn_penetration_m, opening_after_close_m,
      object_translation_m, object_rotation_rad, sim_time_s, wall_time_s, steps FROM trials;
    DROP TABLE trials;
    ALTER TABLE t5 RENAME TO trials;
    CREATE TABLE m5(run_id INTEGER NOT NULL, object_id TEXT NOT NULL, text TEXT NOT NULL,
      kind TEXT NOT NULL, predicted BLOB NOT NULL, scores BLOB NOT NULL, gt_region BLOB NOT NULL,
      gt_grasp_region BLOB NOT NULL, gt_poses BLOB NOT NULL, predicted_poses BLOB NOT NULL,
      PRIMARY KEY(run_id, object_id, text));
    INSERT INTO m5 SELECT run_id, object_id, text, kind, predicted, scores, gt_region,
      gt_grasp_region, gt_poses, predicted_poses FROM affordance_maps;
    DROP TABLE affordance_maps;
    ALTER TABLE m5 RENAME TO affordance_maps;
    DROP TABLE run_selections;
    DROP TABLE object_detections;
    DROP TABLE run_shard;
    DROP TABLE shard_objects;
    PRAGMA user_version = 5;
  )SQL";
  ASSERT_EQ(sqlite3_exec(db, downgrade, nullptr, nullptr, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
  sqlite3_close(db);
  {
    ResultsStore store(path, ResultsStore::Mode::kReadOnly);
    const StoredRun run = store.FindRun("");
    EXPECT_EQ(run.info.selections, std::vector<std::string>{kSelectionRaw});
    const std::vector<TrialRecord> trials = store.LoadTrials(run.id);
    ASSERT_EQ(trials.size(), 1u);
    EXPECT_EQ(trials[0].key.selection, kSelectionRaw);
    EXPECT_EQ(trials[0].output_digest, digest);
    EXPECT_EQ(store.DoneTrialKeys(run.id).begin()->selection, kSelectionRaw);
    const std::vector<AffordanceMapRecord> maps = store.LoadAffordanceMaps(run.id);
    ASSERT_EQ(maps.size(), 1u);
    EXPECT_EQ(maps[0].selection, kSelectionRaw);
    EXPECT_EQ(maps[0].predicted_poses.size(), 1u);
    EXPECT_TRUE(store.LoadDetectionTimes(run.id).empty());
  }
  EXPECT_EQ(testing::UserVersion(path), 5);
  {
    ResultsStore store(path);  // rebuilt in place
    const int64_t run = store.FindRun("").id;
    std::vector<TrialRecord> trials = store.LoadTrials(run);
    ASSERT_EQ(trials.size(), 1u);
    EXPECT_EQ(trials[0].output_digest, digest);
    EXPECT_EQ(trials[0].contacts_after_close.size(), 3u);  // its contacts still belong to it
    EXPECT_EQ(TrialOutputDigest(trials[0]), digest);
    TrialRecord evaluated = TestTrial(run, "mug_1", "grasp", 2);
    evaluated.key.selection = kSelectionEvaluator;
    ASSERT_TRUE(store.InsertTrial(evaluated));
    EXPECT_FALSE(store.InsertTrial(TestTrial(run, "mug_1", "grasp", 2)));
    EXPECT_EQ(store.LoadTrials(run).size(), 2u);
    EXPECT_EQ(store.LoadAffordanceMaps(run).size(), 1u);
    store.PutDetectionTime(run, {"mug_1", kSelectionRaw, 1.0, 1.0});
    EXPECT_EQ(store.LoadDetectionTimes(run).size(), 1u);
  }
  EXPECT_EQ(testing::UserVersion(path), kStoreSchemaVersion);
  sqlite3* check = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &check), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(check, "PRAGMA foreign_key_check", -1, &s, nullptr), SQLITE_OK);
  EXPECT_EQ(sqlite3_step(s), SQLITE_DONE) << "a foreign key points nowhere after the rebuild";
  sqlite3_finalize(s);
  sqlite3_close(check);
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
