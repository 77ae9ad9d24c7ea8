// Scale-out as a user runs it (README "Running on a cluster"): `run --shard K/N` + `merge`, and
// `mpirun -np 2 affordbench run`, each equal to a single-process run of the same scenario (same
// run digest, same trials); the refusals; a killed shard or rank resumed without redoing
// anything stored. On the tiny model trained by the shared fixture.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using namespace clitest;

class ShardCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = MakeTempDir("shardcli");
    const TinyWorld& world = SharedTinyWorld();
    ASSERT_TRUE(world.ok) << world.error;
    model_ = world.model;
    WriteScenario("three.yaml", 3);
    WriteScenario("other.yaml", 4);  // another seed: another run of the same name
    // The reference: one process.
    const Result r = Run("run " + dir_ + "/three.yaml --out " + dir_ + "/single --quiet");
    ASSERT_EQ(r.exit_code, 0) << r.Describe();
    single_digest_ = Query(dir_ + "/single/results.sqlite", "SELECT run_digest FROM run_replay");
    single_trials_ = Trials(dir_ + "/single/results.sqlite");
    ASSERT_EQ(single_digest_.size(), 17u) << single_digest_;  // 16 hex digits and a newline
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  // Three objects (shards of 2 are uneven), two queries, three poses each.
  static void WriteScenario(const std::string& name, int seed) {
    std::ofstream(dir_ + "/" + name)
        << "name: three\nseed: " << seed << "\nmodel: " << model_
        << "\nthreads: 1\nreport: false\nsampler: {name: ddim, steps: 3}\nobjects:\n"
           "  - generated: {category: mug, count: 2, seed: 1}\n"
           "  - generated: {category: knife, count: 1, seed: 2}\n"
           "queries: [grasp, {text: grip, ground_truth: grasp}]\nposes_per_query: 3\n";
  }
  static Result Run(const std::string& args) {
    return RunShell(std::string(AFFORDBENCH_EXE) + " " + args, dir_ + "/cmd");
  }
  static std::string Query(const std::string& store, const std::string& sql) {
    const Result r = RunShell("sqlite3 -separator ' ' " + store + " \"" + sql + "\"", dir_ + "/q");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return r.out;
  }
  // Every trial's deterministic values and its contacts, in key order.
  static std::string Trials(const std::string& store) {
    return Query(store,
                 "SELECT t.object_id, t.affordance, t.pose_index, t.outcome, t.qx, t.qy, t.qz, "
                 "t.qw, t.tx, t.ty, t.tz, t.object_translation_m, t.steps, d.output_digest, "
                 "(SELECT count(*) FROM contacts c WHERE c.trial_id = t.trial_id) FROM trials t "
                 "JOIN trial_digests d ON d.trial_id = t.trial_id ORDER BY t.object_id, "
                 "t.affordance, t.pose_index");
  }
  static int Lines(const std::string& text) {
    return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
  }

  static std::string dir_, model_, single_digest_, single_trials_;
};
std::string ShardCli::dir_, ShardCli::model_, ShardCli::single_digest_, ShardCli::single_trials_;

TEST_F(ShardCli, ShardsMergedEqualASingleRun) {
  const std::string scenario = dir_ + "/three.yaml";
  for (int k = 0; k < 2; ++k) {
    const Result r = Run("run " + scenario + " --shard " + std::to_string(k) + "/2 --out " + dir_ +
                         "/s" + std::to_string(k) + " --quiet");
    ASSERT_EQ(r.exit_code, 0) << r.Describe();
    EXPECT_THAT(r.out, HasSubstr("shard " + std::to_string(k) +
                                 "/2 of run: " + std::to_string(k == 0 ? 2 : 1) + " objects"));
  }
  EXPECT_EQ(Query(dir_ + "/s0/results.sqlite", "SELECT count(*) FROM shard_objects"), "2\n");
  EXPECT_FALSE(fs::exists(dir_ + "/s0/report"));  // the report is the merged run's
  const Result merged =
      Run("merge " + dir_ + "/s1 " + dir_ + "/s0/results.sqlite --out " + dir_ + "/merged");
  ASSERT_EQ(merged.exit_code, 0) << merged.Describe();
  EXPECT_THAT(merged.out, HasSubstr("merged 2 shards of run 'three': 3 objects, 18 trials"));
  const std::string store = dir_ + "/merged/results.sqlite";
  EXPECT_EQ(Query(store, "SELECT run_digest FROM run_replay"), single_digest_);
  EXPECT_EQ(Trials(store), single_trials_);
  EXPECT_EQ(Lines(single_trials_), 18);
  EXPECT_EQ(Query(store, "SELECT count(*) FROM run_shard"), "0\n");  // a whole run
  EXPECT_EQ(Query(store, "SELECT count(*) FROM object_checks"), "3\n");
  EXPECT_TRUE(fs::exists(dir_ + "/merged/report/report.html"));
  // The default folder of a shard is per shard, under the scenario's out.
  // A merge onto an existing store is refused.
  const Result again = Run("merge " + dir_ + "/s0 " + dir_ + "/s1 --out " + dir_ + "/merged");
  EXPECT_EQ(again.exit_code, 2) << again.Describe();
  EXPECT_THAT(again.err, HasSubstr("merged/results.sqlite: already exists"));
}

TEST_F(ShardCli, BadShardFlagsExitTwoAndWriteNothing) {
  for (const std::string bad : {"2/2", "0/0", "-1/2", "1", "a/b", "1/2/3", "/2", "0/ 2", ""}) {
    const Result r =
        Run("run " + dir_ + "/three.yaml --shard '" + bad + "' --out " + dir_ + "/bad --quiet");
    EXPECT_EQ(r.exit_code, 2) << bad << r.Describe();
    ASSERT_EQ(r.ErrorLines().size(), 1u) << r.err;
    EXPECT_THAT(r.ErrorLines()[0], HasSubstr("--shard")) << bad;
    EXPECT_FALSE(fs::exists(dir_ + "/bad")) << bad;
  }
}

TEST_F(ShardCli, MergeRefusesOtherRunsOverlapsAndMissingShards) {
  const std::string scenario = dir_ + "/three.yaml";
  ASSERT_EQ(Run("run " + scenario + " --shard 0/2 --out " + dir_ + "/r0 --quiet").exit_code, 0);
  ASSERT_EQ(Run("run " + dir_ + "/other.yaml --shard 1/2 --out " + dir_ + "/o1 --quiet").exit_code,
            0);
  ASSERT_EQ(Run("run " + scenario + " --shard 1/3 --out " + dir_ + "/t1 --quiet").exit_code, 0);
  const struct {
    std::string shards;
    std::string expected;
  } cases[] = {
      {dir_ + "/r0 " + dir_ + "/o1",
       "o1/results.sqlite: runs.scenario_hash: is a shard of "
       "another scenario"},
      {dir_ + "/r0 " + dir_ + "/r0", "overlapping shards"},
      {dir_ + "/r0", "shard 1/2 of run 'three' is missing"},
      {dir_ + "/r0 " + dir_ + "/t1", "partition into 2"},
      {dir_ + "/r0 " + dir_ + "/single", "single/results.sqlite: run_shard: is not a shard"},
      {dir_ + "/r0 " + dir_ + "/nowhere", "nowhere: no results store here"},
  };
  for (const auto& c : cases) {
    const Result r = Run("merge " + c.shards + " --out " + dir_ + "/refused");
    EXPECT_EQ(r.exit_code, 2) << c.shards << r.Describe();
    ASSERT_EQ(r.ErrorLines().size(), 1u) << r.err;
    EXPECT_THAT(r.ErrorLines()[0], HasSubstr(c.expected));
    EXPECT_FALSE(fs::exists(dir_ + "/refused")) << c.shards;
  }
  // Resuming a shard folder as another shard is refused too.
  const Result wrong =
      Run("run " + scenario + " --shard 1/2 --out " + dir_ + "/r0 --resume --quiet");
  EXPECT_EQ(wrong.exit_code, 2) << wrong.Describe();
  EXPECT_THAT(wrong.err, HasSubstr("holds static shard 0/2 of this run; this is static shard 1/2"));
}

// What a shard killed in the middle of an object leaves: that object's maps and some of its
// trials, without its done mark. Merge refuses it; --resume finishes only what is missing.
TEST_F(ShardCli, AKilledShardIsRefusedThenResumedWithoutRedoingStoredTrials) {
  const std::string scenario = dir_ + "/three.yaml";
  ASSERT_EQ(Run("run " + scenario + " --shard 0/2 --out " + dir_ + "/k0 --quiet").exit_code, 0);
  ASSERT_EQ(Run("run " + scenario + " --shard 1/2 --out " + dir_ + "/k1 --quiet").exit_code, 0);
  const std::string store = dir_ + "/k0/results.sqlite";
  const std::string kept =
      "SELECT trial_id, wall_time_s FROM trials WHERE object_id = "
      "'knife_s2_00' AND pose_index < 2 ORDER BY 1";
  const std::string kept_before = Query(store, kept);
  Query(store,
        "DELETE FROM shard_objects WHERE object_id = 'knife_s2_00'; "
        "DELETE FROM contacts WHERE trial_id IN (SELECT trial_id FROM trials WHERE object_id = "
        "'knife_s2_00' AND pose_index = 2); DELETE FROM trial_digests WHERE trial_id IN (SELECT "
        "trial_id FROM trials WHERE object_id = 'knife_s2_00' AND pose_index = 2); DELETE FROM "
        "trials WHERE object_id = 'knife_s2_00' AND pose_index = 2");
  const Result refused = Run("merge " + dir_ + "/k0 " + dir_ + "/k1 --out " + dir_ + "/kmerged");
  EXPECT_EQ(refused.exit_code, 2) << refused.Describe();
  EXPECT_THAT(refused.err, HasSubstr("shard_objects.knife_s2_00: object not finished"));
  EXPECT_THAT(refused.err, HasSubstr("--resume"));
  const Result resumed =
      Run("run " + scenario + " --shard 0/2 --out " + dir_ + "/k0 --resume --quiet");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.Describe();
  EXPECT_THAT(resumed.out, HasSubstr("12 trials (2 run now"));  // the two deleted, nothing else
  EXPECT_EQ(Lines(kept_before), 4);
  EXPECT_EQ(Query(store, kept), kept_before);  // the stored trials were not redone
  const Result merged =
      Run("merge " + dir_ + "/k0 " + dir_ + "/k1 --out " + dir_ + "/kmerged --no-report");
  ASSERT_EQ(merged.exit_code, 0) << merged.Describe();
  EXPECT_EQ(Query(dir_ + "/kmerged/results.sqlite", "SELECT run_digest FROM run_replay"),
            single_digest_);
  EXPECT_EQ(Trials(dir_ + "/kmerged/results.sqlite"), single_trials_);
}

#ifndef AFFORDBENCH_MPIEXEC
#define AFFORDBENCH_MPIEXEC ""
#endif

// mpirun as CI runs it: as root, two ranks on one machine.
std::string Mpirun(int ranks) {
  return std::string(AFFORDBENCH_MPIEXEC) + " --allow-run-as-root --oversubscribe -np " +
         std::to_string(ranks) + " " + AFFORDBENCH_EXE;
}

#define SKIP_WITHOUT_MPI()                                                               \
  do {                                                                                   \
    if (std::string(AFFORDBENCH_MPIEXEC).empty() || !fs::exists(AFFORDBENCH_MPIEXEC)) {  \
      GTEST_SKIP() << "mpirun not found at configure time (apt-get install openmpi-bin " \
                      "libopenmpi-dev, or scripts/setup.sh)";                            \
    }                                                                                    \
    if (Run("--version").out.find("(MPI)") == std::string::npos) {                       \
      GTEST_SKIP() << "this affordbench was built without MPI";                          \
    }                                                                                    \
  } while (0)

TEST_F(ShardCli, TwoMpiRanksEqualASingleRun) {
  SKIP_WITHOUT_MPI();
  const Result r = RunShell(
      Mpirun(2) + " run " + dir_ + "/three.yaml --out " + dir_ + "/mpi --quiet", dir_ + "/mpirun");
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  EXPECT_THAT(r.out, HasSubstr("merged 2 shards of run 'three': 3 objects, 18 trials"));
  // The streaming merge: every object reached rank 0 while the job ran (none was read from a
  // shard at the end), and the store is still the single-process run's.
  EXPECT_THAT(r.out, HasSubstr("streaming merge: 3 objects (18 trials) merged while the run went"));
  EXPECT_THAT(r.out, HasSubstr("0 copied from the shards at the end"));
  const std::string store = dir_ + "/mpi/results.sqlite";
  EXPECT_EQ(Query(store, "SELECT run_digest FROM run_replay"), single_digest_);
  EXPECT_EQ(Trials(store), single_trials_);
  long objects = 0;
  for (int rank = 0; rank < 2; ++rank) {
    const std::string shard = dir_ + "/mpi/shards/rank-" + std::to_string(rank) + ".sqlite";
    ASSERT_TRUE(fs::exists(shard));
    EXPECT_EQ(Query(shard, "SELECT scheme, shard_index, shard_count, plan_objects FROM run_shard"),
              "mpi " + std::to_string(rank) + " 2 3\n");
    objects += std::stol(Query(shard, "SELECT count(*) FROM shard_objects"));
  }
  EXPECT_EQ(objects, 3);  // every object exactly once
  // A second job into the same folder is refused (exit 2, one message), nothing changes.
  const uint64_t before = FileChecksum(store);
  const Result again = RunShell(
      Mpirun(2) + " run " + dir_ + "/three.yaml --out " + dir_ + "/mpi --quiet", dir_ + "/mpirun");
  EXPECT_EQ(again.exit_code, 2) << again.Describe();
  EXPECT_THAT(again.err, HasSubstr("pass --resume"));
  EXPECT_EQ(FileChecksum(store), before);
  // Nothing but the store, its report and the shards (no partial output, no pack left).
  for (const auto& entry : fs::directory_iterator(dir_ + "/mpi")) {
    EXPECT_THAT(entry.path().filename().string(),
                ::testing::AnyOf("results.sqlite", "report", "shards"));
  }
}

// The merge after the run (--merge-at-end, the job as it was before streaming) gives the same.
TEST_F(ShardCli, TwoMpiRanksMergingAtTheEndEqualASingleRun) {
  SKIP_WITHOUT_MPI();
  const Result r = RunShell(
      Mpirun(2) + " run " + dir_ + "/three.yaml --out " + dir_ + "/mpiend --merge-at-end --quiet",
      dir_ + "/mpirun");
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  EXPECT_THAT(r.out, HasSubstr("merged 2 shards of run 'three': 3 objects, 18 trials"));
  EXPECT_THAT(r.out, ::testing::Not(HasSubstr("streaming merge")));
  const std::string store = dir_ + "/mpiend/results.sqlite";
  EXPECT_EQ(Query(store, "SELECT run_digest FROM run_replay"), single_digest_);
  EXPECT_EQ(Trials(store), single_trials_);
}

// A rank killed in the middle of an object (as tests/soak/ does with SIGKILL; here the store is
// cut back to what such a kill leaves, so that the test is deterministic): --resume with the
// same rank count gives the object back to that rank, which runs only the missing trials.
TEST_F(ShardCli, AKilledRankIsResumedWithoutRedoingStoredTrials) {
  SKIP_WITHOUT_MPI();
  const std::string out = dir_ + "/mpikill";
  const std::string job = Mpirun(2) + " run " + dir_ + "/three.yaml --out " + out + " --quiet";
  ASSERT_EQ(RunShell(job, dir_ + "/mpirun").exit_code, 0);
  const std::string shard = out + "/shards/rank-1.sqlite";
  const std::string victim =
      Query(shard, "SELECT object_id FROM shard_objects ORDER BY object_id LIMIT 1");
  ASSERT_FALSE(victim.empty()) << "rank 1 got no object";
  const std::string id = victim.substr(0, victim.size() - 1);
  const std::string last =
      "(SELECT trial_id FROM trials WHERE object_id = '" + id + "' AND pose_index = 2)";
  Query(shard, "DELETE FROM shard_objects WHERE object_id = '" + id +
                   "'; DELETE FROM contacts "
                   "WHERE trial_id IN " +
                   last + "; DELETE FROM trial_digests WHERE trial_id IN " + last +
                   "; DELETE FROM trials WHERE trial_id IN " + last);
  fs::remove(out + "/results.sqlite");
  const std::string stored = Query(shard, "SELECT trial_id, wall_time_s FROM trials ORDER BY 1");
  // Another rank count is refused; the same resumes.
  const Result three =
      RunShell(Mpirun(3) + " run " + dir_ + "/three.yaml --out " + out + " --resume --quiet",
               dir_ + "/mpirun");
  EXPECT_EQ(three.exit_code, 2) << three.Describe();
  EXPECT_THAT(three.err, HasSubstr("resume it with mpirun -np 2"));
  const Result resumed = RunShell(job + " --resume", dir_ + "/mpirun");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.Describe();
  // The object finished now streamed; the two finished before the kill came from the shards.
  EXPECT_THAT(resumed.out, HasSubstr("streaming merge: 1 objects"));
  EXPECT_THAT(resumed.out, HasSubstr("2 copied from the shards at the end"));
  EXPECT_EQ(Query(out + "/results.sqlite", "SELECT run_digest FROM run_replay"), single_digest_);
  EXPECT_EQ(Trials(out + "/results.sqlite"), single_trials_);
  const std::string after = Query(shard, "SELECT trial_id, wall_time_s FROM trials ORDER BY 1");
  EXPECT_EQ(after.substr(0, stored.size()), stored);  // nothing stored was redone
  EXPECT_EQ(Lines(after), Lines(stored) + 2);         // the two missing trials, once
}

// `mpirun -np 2 affordbench dataset build` writes the folder a single process writes: the same
// files, byte for byte (clouds, grasps files, manifest), whichever rank built which object.
// Procedural objects, two meshes (loaded and checked where they are handed out), rotated copies
// and scan-like defects.
void WriteBoxObj(const std::string& path, double scale) {
  std::ofstream out(path);
  for (int i = 0; i < 8; ++i) {
    out << "v " << scale * (i & 1 ? 0.015 : -0.015) << " " << scale * (i & 2 ? 0.02 : -0.02) << " "
        << scale * (i & 4 ? 0.03 : -0.03) << "\n";
  }
  out << "f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\n"
      << "f 3 7 8\nf 3 8 4\nf 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n";
}

TEST_F(ShardCli, TwoMpiRanksBuildTheSingleProcessDataset) {
  SKIP_WITHOUT_MPI();
  fs::create_directories(dir_ + "/scans");
  WriteBoxObj(dir_ + "/scans/box_1.obj", 1.0);
  WriteBoxObj(dir_ + "/scans/box_2.obj", 1.4);
  const std::string args = " --objects 3 --meshes " + dir_ +
                           "/scans --candidates 4 --rotations 1 --defects 0.5 --seed 5 "
                           "--threads 1 --quiet";
  const Result single = Run("dataset build --out " + dir_ + "/ds1" + args);
  ASSERT_EQ(single.exit_code, 0) << single.Describe();
  const Result mpi =
      RunShell(Mpirun(2) + " dataset build --out " + dir_ + "/ds2" + args, dir_ + "/mpirun");
  ASSERT_EQ(mpi.exit_code, 0) << mpi.Describe();
  EXPECT_THAT(mpi.err, HasSubstr("10 objects (2 from meshes, 5 rotated copies, 0 partial views)"));
  EXPECT_THAT(mpi.err, HasSubstr("MPI: 2 ranks, 1 threads each"));
  const auto expected = Snapshot(dir_ + "/ds1");
  EXPECT_EQ(expected.size(), 22u);  // manifest.json, objects/, 10 clouds, 10 grasps files
  EXPECT_EQ(Snapshot(dir_ + "/ds2"), expected);
  EXPECT_EQ(Slurp(dir_ + "/ds2/manifest.json"), Slurp(dir_ + "/ds1/manifest.json"));

  // Bad input on the command line, or a mesh that does not load on whichever rank got it: one
  // message, exit 2 on every rank, nothing written.
  std::ofstream(dir_ + "/scans/broken_1.obj") << "v 0 0 0\nv 1 0 0\nf 1 2 3\n";
  for (const auto& [flags, expected_error] : std::vector<std::pair<std::string, std::string> >{
           {" --objects 1 --meshes " + dir_ + "/nowhere", "nowhere"},
           {" --objects 1 --meshes " + dir_ + "/scans --candidates 4", "broken_1.obj"}}) {
    const Result bad = RunShell(Mpirun(2) + " dataset build --out " + dir_ + "/ds3 --quiet" + flags,
                                dir_ + "/mpirun");
    EXPECT_EQ(bad.exit_code, 2) << bad.Describe();
    ASSERT_EQ(bad.ErrorLines().size(), 1u) << bad.err;
    EXPECT_THAT(bad.ErrorLines()[0], HasSubstr(expected_error));
    EXPECT_FALSE(fs::exists(dir_ + "/ds3")) << flags;
  }
}

}  // namespace
}  // namespace affordbench
