// Merging shards of a run (metrics/merge.h) and the shard tables of store schema v6.
#include "affordbench/metrics/merge.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <filesystem>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/store.h"
#include "metrics/test_fixtures.h"

namespace affordbench::metrics {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::TempDir;
using testing::TestRun;
using testing::TestTrial;

constexpr int kPoses = 3;

// Stores `objects` of a run as the runner does (check, asset hash, cloud, one map with kPoses
// poses, kPoses trials with digests); as shard `shard` if given, each object marked done unless
// it is in `unfinished`.
void WriteRun(const std::string& path, const RunInfo& info, const std::vector<std::string>& objects,
              const std::optional<ShardInfo>& shard, const std::set<std::string>& unfinished = {}) {
  ResultsStore store(path);
  const int64_t run = store.OpenRun(info);
  if (shard) store.PutRunShard(run, *shard);
  RunReplayInfo replay;
  replay.gripper_hash = "gripper-1";
  replay.protocol_name = "shake-v2";
  replay.physics_version = 3;
  replay.fingerprint_json = "{}";
  replay.performance_json = "{\"trials_measured\": 3, \"trial_cost_ratio\": 2.0}";
  store.PutRunReplay(run, replay);
  for (const std::string& id : objects) {
    ObjectCheckRecord check;
    check.object_id = id;
    check.source = "generated mug";
    store.PutObjectCheck(run, check);
    store.PutObjectAssetHash(run, id, "asset-" + id);
    const float offset = static_cast<float>(id.size());
    store.PutObjectCloud(run, {id, "mug", {Eigen::Vector3f(offset, 0, 0), {0, offset, 1}}});
    AffordanceMapRecord map;
    map.object_id = id;
    map.text = "grasp";
    map.predicted = {1, 0};
    map.scores = {0.9f, 0.1f};
    for (int i = 0; i < kPoses; ++i) map.predicted_poses.push_back({0, 0, 0, 1, 0.01 * i, 0, 0});
    store.PutAffordanceMap(run, map);
    if (unfinished.count(id)) continue;  // claimed, killed before its trials
    for (int i = 0; i < kPoses; ++i) {
      TrialRecord t = TestTrial(run, id, "grasp", i);
      t.input_digest = TrialInputDigest("asset-" + id, "gripper-1", info.protocol, t.X_OG);
      t.output_digest = TrialOutputDigest(t);
      ASSERT_TRUE(store.InsertTrial(t));
    }
    if (shard) store.PutShardObjectDone(run, id, kPoses);
  }
}

ShardInfo Static(int index, int count, int64_t plan_objects = 3) {
  return {"static", index, count, plan_objects};
}

std::string DigestOf(const std::string& path) {
  ResultsStore store(path, ResultsStore::Mode::kReadOnly);
  const int64_t run = store.FindRun("").id;
  return RunDigest(store.LoadTrials(run), store.LoadAffordanceMaps(run),
                   store.LoadObjectClouds(run));
}

TEST(Merge, TwoShardsMergeIntoTheWholeRun) {
  TempDir dir;
  WriteRun(dir / "whole.sqlite", TestRun(), {"a", "bb", "ccc"}, std::nullopt);
  WriteRun(dir / "s0.sqlite", TestRun(), {"a", "ccc"}, Static(0, 2));
  WriteRun(dir / "s1.sqlite", TestRun(), {"bb"}, Static(1, 2));
  const MergeResult merged =
      MergeShardStores({dir / "s1.sqlite", dir / "s0.sqlite"}, dir / "out/results.sqlite");
  EXPECT_EQ(merged.shards, 2);
  EXPECT_EQ(merged.objects, 3);
  EXPECT_EQ(merged.trials, 3 * kPoses);
  EXPECT_EQ(merged.run_name, "run-a");
  EXPECT_FALSE(fs::exists(dir / "out/results.sqlite-wal"));  // closed and checkpointed
  EXPECT_FALSE(fs::exists(dir / "out/results.sqlite.partial-" + std::to_string(getpid())));
  const std::string whole = DigestOf(dir / "whole.sqlite");
  EXPECT_EQ(merged.run_digest, whole);
  EXPECT_EQ(DigestOf(dir / "out/results.sqlite"), whole);

  ResultsStore out(dir / "out/results.sqlite", ResultsStore::Mode::kReadOnly);
  const StoredRun run = out.FindRun("run-a");
  EXPECT_EQ(run.trials, 3 * kPoses);
  EXPECT_EQ(run.info.checkpoint_hash, "ckpt-1");
  EXPECT_FALSE(out.LoadRunShard(run.id).has_value());  // a whole run again
  EXPECT_EQ(out.LoadObjectChecks(run.id).size(), 3u);
  EXPECT_EQ(out.LoadObjectAssetHashes(run.id).at("bb"), "asset-bb");
  const std::vector<TrialRecord> trials = out.LoadTrials(run.id);
  ASSERT_EQ(trials.size(), 9u);
  EXPECT_EQ(trials[4].key.object_id, "bb");
  EXPECT_EQ(trials[4].contacts_final.size(), 2u);  // TestTrial(1): 2 contacts per phase
  const std::optional<RunReplayInfo> replay = out.LoadRunReplay(run.id);
  ASSERT_TRUE(replay.has_value());
  EXPECT_EQ(replay->run_digest, whole);
  EXPECT_EQ(replay->gripper_hash, "gripper-1");
  EXPECT_THAT(replay->performance_json, HasSubstr("\"merged_shards\":2"));
}

// The refusal's message, and that nothing was written.
std::string Refusal(const std::vector<std::string>& shards, const std::string& out) {
  try {
    MergeShardStores(shards, out);
  } catch (const InputError& e) {
    EXPECT_FALSE(fs::exists(out)) << out;
    return e.what();
  }
  ADD_FAILURE() << "merge was not refused";
  return "";
}

TEST(Merge, ShardsOfAnotherScenarioModelOrProtocolAreRefused) {
  TempDir dir;
  WriteRun(dir / "s0.sqlite", TestRun(), {"a", "ccc"}, Static(0, 2));
  RunInfo scenario = TestRun();
  scenario.scenario_hash = "other";
  WriteRun(dir / "scenario.sqlite", scenario, {"bb"}, Static(1, 2));
  RunInfo model = TestRun();
  model.checkpoint_hash = "ckpt-2";
  WriteRun(dir / "model.sqlite", model, {"bb"}, Static(1, 2));
  RunInfo protocol = TestRun();
  protocol.protocol = "{\"name\":\"shake-v2\"}";
  WriteRun(dir / "protocol.sqlite", protocol, {"bb"}, Static(1, 2));
  RunInfo name = TestRun("run-b");
  WriteRun(dir / "name.sqlite", name, {"bb"}, Static(1, 2));
  const std::string out = dir / "out.sqlite";
  std::string m = Refusal({dir / "s0.sqlite", dir / "scenario.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("scenario.sqlite"));
  EXPECT_THAT(m, HasSubstr("scenario"));
  m = Refusal({dir / "s0.sqlite", dir / "model.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("model.sqlite"));
  EXPECT_THAT(m, HasSubstr("another model"));
  m = Refusal({dir / "s0.sqlite", dir / "protocol.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("another protocol"));
  m = Refusal({dir / "s0.sqlite", dir / "name.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("another run"));
}

TEST(Merge, OverlappingMissingAndUnfinishedShardsAreRefused) {
  TempDir dir;
  WriteRun(dir / "s0.sqlite", TestRun(), {"a", "ccc"}, Static(0, 2));
  WriteRun(dir / "s1.sqlite", TestRun(), {"bb"}, Static(1, 2));
  WriteRun(dir / "s1-overlap.sqlite", TestRun(), {"bb", "ccc"}, Static(1, 2));
  WriteRun(dir / "s1-wrong.sqlite", TestRun(), {"bb", "ccc"}, Static(1, 3));
  WriteRun(dir / "s1-killed.sqlite", TestRun(), {"bb"}, Static(1, 2), {"bb"});
  WriteRun(dir / "whole.sqlite", TestRun(), {"a", "bb", "ccc"}, std::nullopt);
  const std::string out = dir / "out.sqlite";
  std::string m = Refusal({dir / "s0.sqlite", dir / "s0.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("overlapping"));
  // Shard 1 holding an object of shard 0 (copied by hand, say).
  ASSERT_NO_THROW(ResultsStore(dir / "s1-overlap.sqlite"));
  m = Refusal({dir / "s0.sqlite", dir / "s1-overlap.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("object also in"));
  EXPECT_THAT(m, HasSubstr("overlapping"));
  m = Refusal({dir / "s0.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("shard 1/2"));
  EXPECT_THAT(m, HasSubstr("missing"));
  m = Refusal({dir / "s0.sqlite", dir / "s1-wrong.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("partition into 2"));
  m = Refusal({dir / "s0.sqlite", dir / "s1-killed.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("s1-killed.sqlite"));
  EXPECT_THAT(m, HasSubstr("not finished"));
  EXPECT_THAT(m, HasSubstr("--resume"));
  m = Refusal({dir / "s0.sqlite", dir / "whole.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("is not a shard"));
  m = Refusal({dir / "s0.sqlite", dir / "nothing.sqlite"}, out);
  EXPECT_THAT(m, HasSubstr("nothing.sqlite"));
  // An existing output is not overwritten.
  WriteRun(out, TestRun(), {"a"}, std::nullopt);
  EXPECT_THROW(MergeShardStores({dir / "s0.sqlite", dir / "s1.sqlite"}, out), InputError);
  ResultsStore kept(out, ResultsStore::Mode::kReadOnly);
  EXPECT_EQ(kept.FindRun("").trials, kPoses);
}

TEST(Merge, ShardTablesRoundTripAndAVersion5StoreReadsAsAWholeRun) {
  TempDir dir;
  const std::string path = dir / "v5.sqlite";
  {
    ResultsStore store(path);
    const int64_t run = store.OpenRun(TestRun());
    store.PutRunShard(run, {"mpi", 2, 4, 17});
    store.PutShardObjectDone(run, "mug_1", 12);
    const std::optional<ShardInfo> shard = store.LoadRunShard(run);
    ASSERT_TRUE(shard.has_value());
    EXPECT_EQ(shard->scheme, "mpi");
    EXPECT_EQ(shard->index, 2);
    EXPECT_EQ(shard->count, 4);
    EXPECT_EQ(shard->plan_objects, 17);
    EXPECT_EQ(store.LoadShardObjectsDone(run).at("mug_1"), 12);
    ASSERT_TRUE(store.InsertTrial(TestTrial(run, "mug_1", "grasp", 0)));
  }
  EXPECT_EQ(testing::UserVersion(path), kStoreSchemaVersion);
  EXPECT_EQ(kStoreSchemaVersion, 8);  // shard tables since 6, selections since 7, views since 8
  // What a version-5 binary wrote: no shard tables.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "DROP TABLE run_shard; DROP TABLE shard_objects; "
                         "PRAGMA user_version = 5",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  {
    ResultsStore store(path, ResultsStore::Mode::kReadOnly);
    const int64_t run = store.FindRun("").id;
    EXPECT_FALSE(store.LoadRunShard(run).has_value());
    EXPECT_TRUE(store.LoadShardObjectsDone(run).empty());
    EXPECT_EQ(store.LoadTrials(run).size(), 1u);
  }
  EXPECT_EQ(testing::UserVersion(path), 5);
  {
    ResultsStore store(path);  // upgraded in place: the empty shard tables
    const int64_t run = store.FindRun("").id;
    EXPECT_FALSE(store.LoadRunShard(run).has_value());
    store.PutShardObjectDone(run, "mug_1", 1);
    EXPECT_EQ(store.LoadShardObjectsDone(run).size(), 1u);
  }
  EXPECT_EQ(testing::UserVersion(path), kStoreSchemaVersion);
}

TEST(Merge, InsertTrialsSkipsStoredKeysInOneTransaction) {
  TempDir dir;
  ResultsStore store(dir / "r.sqlite");
  const int64_t run = store.OpenRun(TestRun());
  ASSERT_TRUE(store.InsertTrial(TestTrial(run, "a", "grasp", 1)));
  const std::vector<TrialRecord> trials = {TestTrial(run, "a", "grasp", 0),
                                           TestTrial(run, "a", "grasp", 1),
                                           TestTrial(run, "a", "grasp", 2)};
  EXPECT_EQ(store.InsertTrials(trials), 2);
  EXPECT_EQ(store.TrialCount(run), 3);
  EXPECT_EQ(store.LoadTrials(run)[2].contacts_after_close.size(), 3u);
}

// What an MPI rank sends rank 0 when it has finished `id` (on the shard's own connection).
std::string PackOf(const std::string& shard, const std::string& id) {
  ResultsStore store(shard);
  return store.ExportObjects(store.FindRun("").id, {id});
}

// Every row a merged store holds of its run, trial ids aside (they follow arrival order).
std::string ContentOf(const std::string& path) {
  ResultsStore store(path, ResultsStore::Mode::kReadOnly);
  const StoredRun run = store.FindRun("");
  std::string text = run.info.name + "|" + run.info.created_utc + "|" + run.info.scenario_hash;
  for (const TrialRecord& t : store.LoadTrials(run.id)) {
    text += "|" + t.key.object_id + "/" + std::to_string(t.key.pose_index) + ":" + t.input_digest +
            ":" + t.output_digest + ":" + std::to_string(t.contacts_final.size());
  }
  for (const ObjectCheckRecord& c : store.LoadObjectChecks(run.id)) text += "|" + c.object_id;
  for (const auto& [id, hash] : store.LoadObjectAssetHashes(run.id)) text += "|" + id + hash;
  const std::optional<RunReplayInfo> replay = store.LoadRunReplay(run.id);
  if (replay) text += "|" + replay->run_digest + "|" + replay->performance_json;
  return text + "|" +
         RunDigest(store.LoadTrials(run.id), store.LoadAffordanceMaps(run.id),
                   store.LoadObjectClouds(run.id));
}

TEST(StreamMerge, PacksMergeIntoWhatTheMergeAtTheEndWrites) {
  TempDir dir;
  WriteRun(dir / "whole.sqlite", TestRun(), {"a", "bb", "ccc"}, std::nullopt);
  WriteRun(dir / "s0.sqlite", TestRun(), {"a", "ccc"}, Static(0, 2));
  WriteRun(dir / "s1.sqlite", TestRun(), {"bb"}, Static(1, 2));
  MergeShardStores({dir / "s0.sqlite", dir / "s1.sqlite"}, dir / "end.sqlite");
  const std::string out = dir / "out/results.sqlite";
  MergeResult merged;
  {
    StreamMerge stream(out);
    // In the order the objects finish, shard 1's first.
    stream.AddPack(PackOf(dir / "s1.sqlite", "bb"));
    stream.AddPack(PackOf(dir / "s0.sqlite", "ccc"));
    stream.AddPack(PackOf(dir / "s0.sqlite", "a"));
    EXPECT_EQ(stream.objects(), 3);
    EXPECT_EQ(stream.trials(), 3 * kPoses);
    EXPECT_FALSE(fs::exists(out));  // only the partial output so far
    merged = stream.Finish({dir / "s0.sqlite", dir / "s1.sqlite"});
    EXPECT_EQ(stream.copied_at_end(), 0);  // everything had arrived
  }
  EXPECT_EQ(merged.objects, 3);
  EXPECT_EQ(merged.trials, 3 * kPoses);
  EXPECT_EQ(merged.run_digest, DigestOf(dir / "whole.sqlite"));
  EXPECT_FALSE(fs::exists(out + "-wal"));  // closed and checkpointed
  for (const auto& entry : fs::directory_iterator(dir / "out")) {
    EXPECT_EQ(entry.path().filename(), "results.sqlite");  // no partial output left
  }
  EXPECT_EQ(ContentOf(out), ContentOf(dir / "end.sqlite"));
}

TEST(StreamMerge, ObjectsThatDidNotArriveComeFromTheShardsAtTheEnd) {
  TempDir dir;  // a resumed job: "ccc" and "bb" were stored before it, only "a" streams
  WriteRun(dir / "s0.sqlite", TestRun(), {"a", "ccc"}, Static(0, 2));
  WriteRun(dir / "s1.sqlite", TestRun(), {"bb"}, Static(1, 2));
  MergeShardStores({dir / "s0.sqlite", dir / "s1.sqlite"}, dir / "end.sqlite");
  const std::string out = dir / "results.sqlite";
  StreamMerge stream(out);
  stream.AddPack(PackOf(dir / "s0.sqlite", "a"));
  const MergeResult merged = stream.Finish({dir / "s0.sqlite", dir / "s1.sqlite"});
  EXPECT_EQ(stream.objects(), 1);
  EXPECT_EQ(stream.copied_at_end(), 2);
  EXPECT_EQ(merged.trials, 3 * kPoses);
  EXPECT_EQ(ContentOf(out), ContentOf(dir / "end.sqlite"));
}

TEST(StreamMerge, AnObjectTwiceOrOutsideTheShardsIsRefusedAndNothingIsLeft) {
  TempDir dir;
  WriteRun(dir / "s0.sqlite", TestRun(), {"a", "ccc"}, Static(0, 2));
  WriteRun(dir / "s1.sqlite", TestRun(), {"bb"}, Static(1, 2));
  WriteRun(dir / "other.sqlite", TestRun(), {"dddd"}, Static(1, 2));
  WriteRun(dir / "b.sqlite", TestRun("run-b"), {"a"}, Static(0, 2));
  const std::string out = dir / "out/results.sqlite";
  {
    StreamMerge stream(out);
    stream.AddPack(PackOf(dir / "s0.sqlite", "a"));
    try {
      stream.AddPack(PackOf(dir / "s0.sqlite", "a"));
      ADD_FAILURE() << "an object merged twice";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("arrived twice"));
    }
    try {
      stream.AddPack(PackOf(dir / "b.sqlite", "a"));
      ADD_FAILURE() << "a pack of another run merged";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("run-b"));
    }
    stream.AddPack(PackOf(dir / "other.sqlite", "dddd"));  // in no shard given to Finish
    try {
      stream.Finish({dir / "s0.sqlite", dir / "s1.sqlite"});
      ADD_FAILURE() << "an object no shard has was kept";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("dddd"));
      EXPECT_THAT(e.what(), HasSubstr("no shard has it"));
    }
  }
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::is_empty(dir / "out"));  // the partial output removed
  {  // the shards' own refusals stay (an unfinished shard here)
    WriteRun(dir / "s1-killed.sqlite", TestRun(), {"bb"}, Static(1, 2), {"bb"});
    StreamMerge stream(out);
    stream.AddPack(PackOf(dir / "s0.sqlite", "a"));
    EXPECT_THROW(stream.Finish({dir / "s0.sqlite", dir / "s1-killed.sqlite"}), InputError);
  }
  EXPECT_TRUE(fs::is_empty(dir / "out"));
}

TEST(StreamMerge, APackIsAStoreOfTheObjectOnly) {
  TempDir dir;
  WriteRun(dir / "s0.sqlite", TestRun(), {"a", "ccc"}, Static(0, 2));
  const std::string pack = PackOf(dir / "s0.sqlite", "ccc");
  const std::string path = dir / "pack.sqlite";
  {
    FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fwrite(pack.data(), 1, pack.size(), f);
    std::fclose(f);
  }
  EXPECT_EQ(testing::UserVersion(path), kStoreSchemaVersion);
  ResultsStore store(path, ResultsStore::Mode::kReadOnly);
  const StoredRun run = store.FindRun("run-a");
  EXPECT_EQ(run.trials, kPoses);
  EXPECT_EQ(store.LoadShardObjectsDone(run.id).size(), 1u);
  EXPECT_EQ(store.LoadShardObjectsDone(run.id).count("ccc"), 1u);
  EXPECT_EQ(store.LoadAffordanceMaps(run.id).size(), 1u);
  EXPECT_EQ(store.LoadObjectClouds(run.id).size(), 1u);
  EXPECT_EQ(store.LoadObjectAssetHashes(run.id).at("ccc"), "asset-ccc");
  const std::vector<TrialRecord> trials = store.LoadTrials(run.id);
  ASSERT_EQ(trials.size(), static_cast<size_t>(kPoses));
  EXPECT_EQ(trials[0].key.object_id, "ccc");
  EXPECT_EQ(trials[1].contacts_after_close.size(), 2u);  // contacts travel with their trials
  EXPECT_FALSE(trials[0].input_digest.empty());
  // The same rows from the image in memory; what is not a store image is refused.
  const std::unique_ptr<ResultsStore> image = ResultsStore::FromImage(pack);
  EXPECT_EQ(image->LoadTrials(image->FindRun("run-a").id).size(), static_cast<size_t>(kPoses));
  EXPECT_EQ(image->LoadAffordanceMaps(image->FindRun("run-a").id).size(), 1u);
  EXPECT_THROW(ResultsStore::FromImage(std::string(4096, 'x')), InputError);
}

}  // namespace
}  // namespace affordbench::metrics
