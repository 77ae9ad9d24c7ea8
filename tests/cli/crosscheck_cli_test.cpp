// `affordbench crosscheck` as a user runs it: bad input, the JSON output, and replaying a stored
// run (the shared tiny world's store, copied first: crosscheck writes its result into it).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using namespace clitest;

class CrosscheckCli : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir("crosscheckcli"); }
  void TearDown() override { fs::remove_all(dir_); }

  Result Run(const std::vector<std::string>& args) const {
    std::vector<std::string> full = {"crosscheck", "--quiet", "--threads", "2"};
    full.insert(full.end(), args.begin(), args.end());
    return RunAffordbench(full, dir_ + "/capture");
  }
  std::string Write(const std::string& name, const std::string& text) const {
    WriteBytes(dir_ + "/" + name, text);
    return dir_ + "/" + name;
  }

  std::string dir_;
};

#ifdef AFFORDBENCH_HAVE_MUJOCO

// Top-down grasps of a 40 mm box (X_OG: G's +z = -z of O, scalar-last quaternion): one on the
// box, one 30 cm beside it.
constexpr const char* kBoxPoses =
    "# qx qy qz qw tx ty tz\n"
    "1 0 0 0 0 0 0.13\n"
    "\n"
    "1 0 0 0 0.3 0 0.13\n";

TEST_F(CrosscheckCli, BadInputExitsTwoWithOneMessageAndWritesNothing) {
  const std::string poses = Write("poses.txt", kBoxPoses);
  const std::string out = dir_ + "/out.json";
  const struct {
    std::vector<std::string> args;
    std::string expect;
  } cases[] = {
      {{}, "give either --store"},
      {{"--box", "0.04 0.04", "--poses", poses}, "--box"},
      {{"--box", "0.04 0.04 0.04"}, "exactly one of --poses FILE or --candidates N"},
      {{"--box", "0.04 0.04 0.04", "--poses", poses, "--candidates", "3"}, "exactly one"},
      {{"--box", "0.04 0.04 0.04", "--poses",
        Write("nan.txt", "1 0 0 0 0 0 0.13\n0 0 0 1 nan 0 0\n")},
       "nan.txt:2"},
      {{"--box", "0.04 0.04 0.04", "--poses", Write("short.txt", "0 0 0 1 0 0\n")}, "short.txt:1"},
      {{"--box", "0.04 0.04 0.04", "--poses", dir_ + "/missing.txt"}, "missing.txt"},
      {{"--box", "0.04 0.04 0.04", "--box", "0.02 0.02 0.02", "--poses", poses},
       "a pose file is for one object"},
      {{"--box", "0.04 0.04 0.04", "--poses", poses, "--mujoco", "time_step=0.001"},
       "known keys: time_step_s"},
      {{"--generated", "teapot", "--candidates", "2"}, "unknown category 'teapot'"},
      {{"--object", Write("broken.obj", "v 0 0 0\nf 1 2 3\n"), "--candidates", "2"}, "broken.obj"},
      {{"--store", dir_ + "/none.sqlite"}, "none.sqlite"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> args = c.args;
    args.insert(args.end(), {"--out", out});
    const Result r = Run(args);
    EXPECT_EQ(r.exit_code, 2) << c.expect << "\n" << r.Describe();
    ASSERT_EQ(r.ErrorLines().size(), 1u) << r.Describe();
    EXPECT_THAT(r.ErrorLines()[0], HasSubstr(c.expect));
    EXPECT_FALSE(fs::exists(out)) << c.expect;
  }
}

TEST_F(CrosscheckCli, PoseFileRunsBothEnginesAndWritesTheJson) {
  const std::string out = dir_ + "/box.json";
  const Result r =
      Run({"--box", "0.04 0.04 0.04", "--poses", Write("poses.txt", kBoxPoses), "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  EXPECT_THAT(r.out, HasSubstr("rows: Bullet, columns: MuJoCo"));
  EXPECT_THAT(r.out, HasSubstr("success/failure agreement: 100.0%"));
  EXPECT_THAT(r.out, HasSubstr("disagreeing trials (0)"));
  const nlohmann::json j = nlohmann::json::parse(Slurp(out));
  EXPECT_EQ(j["format"], "affordbench-crosscheck");
  EXPECT_EQ(j["version"], 1);
  EXPECT_THAT(j["engine"].get<std::string>(), HasSubstr("MuJoCo 2."));
  EXPECT_EQ(j["bullet_source"], "rerun");
  EXPECT_EQ(j["settings"]["time_step_s"], 0.001);
  const nlohmann::json& s = j["summary"];
  EXPECT_EQ(s["trials"], 2);
  EXPECT_EQ(s["confusion_bullet_by_mujoco"]["success"]["success"], 1);
  EXPECT_EQ(s["confusion_bullet_by_mujoco"]["empty"]["empty"], 1);
  EXPECT_EQ(s["agreement"]["k"], 2);
  EXPECT_EQ(s["mujoco_unstable"], 0);
  ASSERT_EQ(j["trials"].size(), 2u);
  EXPECT_EQ(j["trials"][0]["object"], "box_40x40x40mm");
  EXPECT_EQ(j["trials"][0]["pose_index"], 0);
  EXPECT_EQ(j["trials"][0]["mujoco"]["outcome"], "success");
  EXPECT_EQ(j["trials"][1]["mujoco"]["outcome"], "empty");
  EXPECT_GT(j["trials"][0]["mujoco"]["steps"].get<int>(), 1000);
}

// The trials without their timings: what must not depend on the thread count.
std::string Verdicts(const nlohmann::json& j) {
  std::string out;
  for (const auto& t : j["trials"]) {
    out += t["object"].get<std::string>() + " " + std::to_string(t["pose_index"].get<int>()) + " " +
           t["bullet"]["outcome"].get<std::string>() + " " +
           t["mujoco"]["outcome"].get<std::string>() + " " +
           t["mujoco"]["object_translation_m"].dump() + " " + t["mujoco"]["steps"].dump() + "\n";
  }
  return out;
}

TEST_F(CrosscheckCli, GeneratedObjectsWithSamplerCandidatesAnyThreadCount) {
  std::string verdicts[2];
  for (int threads : {1, 2}) {
    const std::string out = dir_ + "/gen" + std::to_string(threads) + ".json";
    const Result r = RunAffordbench(
        {"crosscheck", "--quiet", "--threads", std::to_string(threads), "--generated", "bottle:2",
         "--candidates", "2", "--seed", "4", "--out", out},
        dir_ + "/capture");
    ASSERT_EQ(r.exit_code, 0) << r.Describe();
    const nlohmann::json j = nlohmann::json::parse(Slurp(out));
    ASSERT_FALSE(j["trials"].empty());
    EXPECT_LE(j["trials"].size(), 4u) << "2 instances x 2 candidates, pre-check collisions dropped";
    EXPECT_EQ(j["trials"][0]["category"], "bottle");
    EXPECT_THAT(j["trials"][0]["object"].get<std::string>(), HasSubstr("bottle_s4_00"));
    verdicts[threads - 1] = Verdicts(j);
  }
  EXPECT_EQ(verdicts[0], verdicts[1]);
}

TEST_F(CrosscheckCli, ReplayingAStoredRunRecordsTheCrosscheckInTheStore) {
  const TinyWorld& world = SharedTinyWorld();
  ASSERT_TRUE(world.ok) << world.error;
  const std::string store = dir_ + "/results.sqlite";
  fs::copy_file(world.store, store);
  const std::string out = dir_ + "/replay.json";
  const Result r = Run({"--store", store, "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  EXPECT_THAT(r.out, HasSubstr("stored in " + store));
  const nlohmann::json j = nlohmann::json::parse(Slurp(out));
  EXPECT_EQ(j["store"]["run"], "tiny");
  EXPECT_EQ(j["bullet_source"], "stored");
  EXPECT_EQ(j["summary"]["trials"], 6) << "1 mug x 2 queries x 3 poses";
  EXPECT_EQ(j["trials"][0]["affordance"].get<std::string>().empty(), false);

  const Result rows = RunShell("sqlite3 " + store +
                                   " \"SELECT count(*), min(bullet_source) FROM crosschecks; "
                                   "SELECT count(*) FROM crosscheck_trials; PRAGMA user_version\"",
                               dir_ + "/sql");
  ASSERT_EQ(rows.exit_code, 0) << rows.err;
  EXPECT_EQ(rows.out, "1|stored\n6\n8\n") << "8: the store's schema version";

  // Bullet re-run by this binary, on a spread sample: a second crosscheck in the store.
  const Result rerun = Run({"--store", store, "--rerun-bullet", "--limit", "3"});
  ASSERT_EQ(rerun.exit_code, 0) << rerun.Describe();
  const Result both = RunShell("sqlite3 " + store +
                                   " \"SELECT group_concat(bullet_source) FROM crosschecks; SELECT "
                                   "count(*) FROM crosscheck_trials\"",
                               dir_ + "/sql");
  EXPECT_EQ(both.out, "stored,rerun\n9\n");

  // The scenario moved or changed: refused, naming what is needed.
  const Result moved = Run({"--store", store, "--scenario", dir_ + "/nowhere.yaml"});
  EXPECT_EQ(moved.exit_code, 2);
  EXPECT_THAT(moved.err, HasSubstr("runs.scenario"));
  const std::string changed = Write("changed.yaml", Slurp(world.dir + "/tiny.yaml") + "# edit\n");
  const Result edited = Run({"--store", store, "--scenario", changed});
  EXPECT_EQ(edited.exit_code, 2);
  EXPECT_THAT(edited.err, HasSubstr("changed since run 'tiny'"));
}

#else  // a build without MuJoCo: the command exists and says so

TEST_F(CrosscheckCli, WithoutMujocoTheCommandSaysSoAndExitsTwo) {
  const Result r = Run({"--box", "0.04 0.04 0.04", "--poses", Write("p.txt", "0 0 0 1 0 0 0.2\n")});
  EXPECT_EQ(r.exit_code, 2) << r.Describe();
  ASSERT_EQ(r.ErrorLines().size(), 1u) << r.Describe();
  EXPECT_THAT(r.ErrorLines()[0], HasSubstr("built without MuJoCo"));
}

#endif

}  // namespace
}  // namespace affordbench
