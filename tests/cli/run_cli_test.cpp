// `affordbench run` and `affordbench bench` as a user runs them, on a tiny model trained here.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>

#include "affordbench/core/random.h"
#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using namespace clitest;  // Result, Slurp, MakeTempDir, SharedTinyWorld

// The trials of a store without timings, one line each, in key order: what must not depend on
// threads or interruptions.
std::string DumpTrials(const std::string& store, const std::string& scratch) {
  const Result r = RunShell(
      "sqlite3 -separator ' ' " + store +
          " \"SELECT t.object_id, t.affordance, t.pose_index, t.outcome, t.qx, t.qy, t.qz, t.qw, "
          "t.tx, t.ty, t.tz, t.object_translation_m, t.steps, (SELECT count(*) FROM contacts c "
          "WHERE c.trial_id = t.trial_id), (SELECT total(c.impulse) FROM contacts c WHERE "
          "c.trial_id = t.trial_id) FROM trials t ORDER BY t.object_id, t.affordance, "
          "t.pose_index\"",
      scratch);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return r.out;
}

// The run digest a completed run stored (store schema v3).
std::string RunDigest(const std::string& store, const std::string& scratch) {
  const Result r = RunShell("sqlite3 " + store + " 'SELECT run_digest FROM run_replay'", scratch);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return r.out;
}

long CountTrials(const std::string& store, const std::string& scratch) {
  const Result r = RunShell("sqlite3 " + store + " 'SELECT count(*) FROM trials'", scratch);
  return r.exit_code == 0 ? std::atol(r.out.c_str()) : -1;
}

class RunCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = MakeTempDir("runcli");
    const TinyWorld& world = SharedTinyWorld();  // tiny dataset + tiny model, cached per binary
    ASSERT_TRUE(world.ok) << world.error;
    model_ = world.model;
    WriteScenario("tiny.yaml", "poses_per_query: 5\n");
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static constexpr const char* kObjects =
      "objects:\n"
      "  - generated: {category: mug, count: 1, seed: 1}\n"
      "  - generated: {category: knife, count: 1, seed: 2}\n";
  static constexpr const char* kQueries =
      "queries: [grasp, cut, {text: grip, ground_truth: grasp}]\n";

  static std::string ScenarioText(const std::string& objects, const std::string& queries,
                                  const std::string& extra) {
    return "name: tiny\nseed: 3\nmodel: " + model_ + "\nsampler: {name: ddim, steps: 5}\n" +
           objects + queries + extra;
  }

  static void WriteScenario(const std::string& name, const std::string& extra) {
    std::ofstream(dir_ + "/" + name) << ScenarioText(kObjects, kQueries, extra);
  }

  Result Run(const std::string& args) const {
    return RunShell(std::string(AFFORDBENCH_EXE) + " " + args, dir_ + "/cmd");
  }

  static std::string dir_;
  static std::string model_;
};
std::string RunCli::dir_;
std::string RunCli::model_;

TEST_F(RunCli, SchemaErrorsExitTwoNamingFileAndKeyAndWriteNothing) {
  const struct {
    std::string text;
    const char* expected;
  } cases[] = {
      {ScenarioText(kObjects, kQueries, "colour: red\n"), "colour: unknown key"},
      {ScenarioText(kObjects, kQueries, "poses_per_query: lots\n"),
       "poses_per_query: expected an integer"},
      {ScenarioText(kObjects, kQueries, "protocol: {close_force_n: -5}\n"), "close_force_n"},
      {ScenarioText("objects: [{mesh: {file: nowhere.obj}}]\n", kQueries, ""),
       "mesh.file: file 'nowhere.obj' not found"},
      {ScenarioText("objects: [{generated: {category: teapot}}]\n", kQueries, ""),
       "unknown category 'teapot'"},
      {ScenarioText(kObjects, "queries: []\n", ""), "queries: expected a non-empty list"},
  };
  for (const auto& c : cases) {
    std::ofstream(dir_ + "/bad.yaml") << c.text;
    const Result r = Run("run " + dir_ + "/bad.yaml --out " + dir_ + "/bad_out --quiet");
    EXPECT_EQ(r.exit_code, 2) << c.text << r.err;
    EXPECT_THAT(r.err, HasSubstr("bad.yaml")) << c.text;
    EXPECT_THAT(r.err, HasSubstr(c.expected)) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir_ + "/bad_out")) << c.text;
  }
}

// Engine commands pin OpenBLAS's kernels to Haswell (and ATen's to avx2) on processors with AVX2
// and FMA, unless the environment chose them (docs/reproducibility.md); the stored fingerprint
// says which ran. (On the project's AMD EPYC machines OpenBLAS would pick Cooperlake itself.)
TEST_F(RunCli, EngineKernelsArePinnedUnlessTheEnvironmentChoosesThem) {
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) {
    GTEST_SKIP() << "this processor lacks AVX2 or FMA: the kernels are left to it";
  }
  const auto core = [&](const std::string& env, const std::string& out) {
    const Result r =
        RunShell("env -u OPENBLAS_CORETYPE -u ATEN_CPU_CAPABILITY -u AFFORDBENCH_KERNELS " + env +
                     " " + AFFORDBENCH_EXE + " run " + dir_ + "/tiny.yaml --out " + dir_ + "/" +
                     out + " --quiet --no-report",
                 dir_ + "/cmd");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return RunShell("sqlite3 " + dir_ + "/" + out +
                        "/results.sqlite \"SELECT json_extract(fingerprint_json, "
                        "'$.openblas_core') FROM run_replay\"",
                    dir_ + "/q")
        .out;
  };
  EXPECT_EQ(core("", "pinned"), "Haswell\n");
  EXPECT_EQ(core("OPENBLAS_CORETYPE=Sandybridge", "chosen"), "Sandybridge\n");
}

TEST_F(RunCli, OneAndTwoThreadsGiveIdenticalStoresAndAReport) {
  const Result one = Run("run " + dir_ + "/tiny.yaml --out " + dir_ + "/t1 --threads 1 --quiet");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const Result two = Run("run " + dir_ + "/tiny.yaml --out " + dir_ + "/t2 --threads 2 --quiet");
  ASSERT_EQ(two.exit_code, 0) << two.err;
  const std::string a = DumpTrials(dir_ + "/t1/results.sqlite", dir_ + "/q");
  EXPECT_EQ(a, DumpTrials(dir_ + "/t2/results.sqlite", dir_ + "/q"));
  const std::string digest = RunDigest(dir_ + "/t1/results.sqlite", dir_ + "/q");
  EXPECT_EQ(digest.size(), 17u) << digest;  // 16 hex digits and a newline
  EXPECT_EQ(digest, RunDigest(dir_ + "/t2/results.sqlite", dir_ + "/q"));
  // mug: grasp, grip (no cut label); knife: grasp, cut, grip -> 5 pairs x 5 poses.
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 25) << a;
  EXPECT_THAT(one.out, HasSubstr("grip"));
  EXPECT_THAT(one.out, HasSubstr("1 (object, query) pairs skipped"));
  const nlohmann::json report = nlohmann::json::parse(Slurp(dir_ + "/t1/report/report.json"));
  ASSERT_EQ(report["affordances"].size(), 3u);
  for (const auto& row : report["affordances"]) {
    EXPECT_GE(row["success_rate"].get<double>(), 0.0);
    EXPECT_LE(row["success_rate"].get<double>(), 1.0);
  }
  EXPECT_TRUE(fs::exists(dir_ + "/t1/report/report.html"));
  // A second run of the same name into the same store needs --resume.
  const Result again = Run("run " + dir_ + "/tiny.yaml --out " + dir_ + "/t1 --quiet");
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_THAT(again.err, HasSubstr("--resume"));
  EXPECT_EQ(DumpTrials(dir_ + "/t1/results.sqlite", dir_ + "/q"), a);
}

// The kill-and-resume test's child: `affordbench run SCENARIO --out OUT [--resume] --quiet
// --no-report --threads N`, output to /dev/null.
pid_t StartRun(const std::string& scenario, const std::string& out, bool resume, int threads) {
  const std::string thread_count = std::to_string(threads);
  std::fflush(nullptr);
  const pid_t child = fork();
  if (child == 0) {
    const int null_fd = ::open("/dev/null", O_WRONLY);
    dup2(null_fd, 1);
    dup2(null_fd, 2);
    execl(AFFORDBENCH_EXE, AFFORDBENCH_EXE, "run", scenario.c_str(), "--out", out.c_str(),
          "--quiet", "--no-report", "--threads", thread_count.c_str(),
          resume ? "--resume" : static_cast<char*>(nullptr), static_cast<char*>(nullptr));
    _exit(127);
  }
  return child;
}

// Polls the child until `kill_now()` says so (then SIGKILLs it) or it exits. True iff the kill
// hit a live process (the wait status says SIGKILL; an exit just before the kill does not count).
template <typename Predicate>
bool KillWhen(pid_t child, Predicate kill_now) {
  int status = 0;
  while (waitpid(child, &status, WNOHANG) != child) {
    if (kill_now()) {
      kill(child, SIGKILL);
      waitpid(child, &status, 0);
      return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Three SIGKILLs at seeded random moments: during start-up and detection (at the latest at the
// first trial), mid-trials on 2 threads, and near the end on 1 thread; after each the store is
// intact and holds no doubled trial; the final resume equals the uninterrupted run. Kills wait on
// the store's trial count, not on wall time, so they land before the end on a loaded machine too
// (scripts/soak.sh does 20 kills at purely timed moments).
TEST_F(RunCli, ARunKilledMidwayAndResumedEqualsAnUninterruptedRun) {
  constexpr int kPosesPerQuery = 60;
  WriteScenario("long.yaml", "poses_per_query: " + std::to_string(kPosesPerQuery) + "\n");
  const std::string scenario = dir_ + "/long.yaml", q = dir_ + "/q";
  const std::string whole_store = dir_ + "/whole/results.sqlite";

  // The uninterrupted run, timing when its first trial is stored (the end of detection).
  const auto whole_start = std::chrono::steady_clock::now();
  double first_trial_s = -1;
  const pid_t whole = StartRun(scenario, dir_ + "/whole", false, 1);
  ASSERT_GT(whole, 0);
  EXPECT_FALSE(KillWhen(whole, [&] {
    if (first_trial_s < 0 && fs::exists(whole_store) && CountTrials(whole_store, q) > 0) {
      first_trial_s = SecondsSince(whole_start);
    }
    return false;
  }));
  const std::string expected = DumpTrials(whole_store, q);
  const std::string expected_digest = RunDigest(whole_store, q);
  const long total = std::count(expected.begin(), expected.end(), '\n');
  ASSERT_EQ(total, 5 * kPosesPerQuery);
  ASSERT_GT(first_trial_s, 0);

  const std::string store = dir_ + "/killed/results.sqlite";
  auto stored = [&] { return fs::exists(store) ? CountTrials(store, q) : 0; };
  Rng rng(DeriveSeed(20240607, {HashString("kill moments")}));
  int kills = 0;
  long after_kill[3] = {0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    const long before = stored();
    const int threads = k == 1 ? 2 : 1;
    const auto start = std::chrono::steady_clock::now();
    const pid_t child = StartRun(scenario, dir_ + "/killed", true, threads);
    ASSERT_GT(child, 0);
    bool hit = false;
    if (k == 0) {  // start-up/detection: a random share of the first run's time to a trial,
                   // or at the latest when this run stores its first trial
      const double delay_s = rng.Uniform(0.3, 0.95) * first_trial_s;
      hit = KillWhen(child, [&] { return SecondsSince(start) >= delay_s || stored() > 0; });
    } else {  // mid-trials, then near the end: at a random stored count
      const long target = k == 1 ? before + std::lround(rng.Uniform(0.2, 0.4) * (total - before))
                                 : total - std::lround(rng.Uniform(0.15, 0.25) * total);
      hit = KillWhen(child, [&] { return stored() >= target; });
    }
    if (hit) ++kills;
    after_kill[k] = stored();
    EXPECT_LT(after_kill[k], total) << "kill " << k + 1 << " came after the last trial";
    EXPECT_GE(after_kill[k], before) << "kill " << k + 1 << " lost stored trials";
    if (fs::exists(store)) {
      const Result check = RunShell("sqlite3 " + store + " 'PRAGMA integrity_check'", q);
      EXPECT_EQ(check.out, "ok\n") << "after kill " << k + 1 << ": " << check.err;
      const Result keys = RunShell(
          "sqlite3 " + store +
              " 'SELECT count(*) - (SELECT count(*) FROM (SELECT DISTINCT object_id, affordance, "
              "pose_index FROM trials)) FROM trials'",
          q);
      EXPECT_EQ(keys.out, "0\n") << "doubled trials after kill " << k + 1 << keys.err;
    }
  }
  EXPECT_EQ(kills, 3) << "trials stored after the kills: " << after_kill[0] << ", " << after_kill[1]
                      << ", " << after_kill[2] << " of " << total;
  const Result resumed =
      Run("run " + dir_ + "/long.yaml --out " + dir_ + "/killed --resume --quiet");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_EQ(DumpTrials(store, q), expected);
  EXPECT_EQ(RunDigest(store, q), expected_digest) << "the run digest survives kills and resumes";
}

// A rerun on the same machine is bit-identical; each changed baseline fails with its message.
TEST_F(RunCli, BenchIsBitIdenticalOnARerunAndFailsOnEveryKindOfChange) {
  const std::string baseline = dir_ + "/baseline.json";
  Result r =
      Run("bench " + dir_ + "/tiny.yaml --baseline " + baseline + " --update-baseline --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json b = nlohmann::json::parse(Slurp(baseline));
  ASSERT_EQ(b["affordances"].size(), 3u);
  ASSERT_EQ(b["trials"].size(), 25u);
  ASSERT_EQ(b["version"], 4);
  EXPECT_EQ(b["selections"], nlohmann::json::array({"raw"}));
  EXPECT_EQ(b["affordances"][0]["selection"], "raw");
  EXPECT_EQ(b["protocol"]["name"], "shake-v2");
  EXPECT_EQ(b["protocol"]["function_v1"], false);
  EXPECT_GT(b["performance"]["trial_cost_ratio"].get<double>(), 0.0);
  EXPECT_GT(b["performance"]["detect_cost_ratio"].get<double>(), 0.0);
  EXPECT_FALSE(b["fingerprint"]["cpu_model"].get<std::string>().empty());

  // The speed check is exercised below with an edited baseline; a loaded test machine must not
  // make the rerun's verdict depend on its timing.
  const std::string bench = "bench " + dir_ + "/tiny.yaml --quiet --tolerance 100 --baseline ";
  r = Run(bench + baseline);
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("replay:     bit-identical"));
  EXPECT_THAT(r.out, HasSubstr("same machine and model: bit-identical replay expected"));
  EXPECT_THAT(r.out, HasSubstr("bench: pass (bit-identical)"));
  EXPECT_THAT(r.out, HasSubstr("detectable change"));

  // A stored run benches like a fresh one.
  ASSERT_EQ(
      Run("run " + dir_ + "/tiny.yaml --out " + dir_ + "/stored --quiet --no-report").exit_code, 0);
  r = Run(bench + baseline + " --store " + dir_ + "/stored/results.sqlite");
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("bench: pass (bit-identical)"));

  const auto bench_edited = [&](const std::string& name, const nlohmann::json& edited) {
    std::ofstream(dir_ + "/" + name) << edited.dump(2);
    return Run(bench + dir_ + "/" + name + " --store " + dir_ + "/stored/results.sqlite");
  };
  // Inflated successes: the baseline's grasp rate far above the run's (the tiny model's
  // grasps rarely hold, so the other direction is shown on map IoU here and on rates in
  // tests/metrics/bench_test.cpp).
  nlohmann::json higher = b;
  ASSERT_EQ(higher["affordances"][1]["text"], "grasp");
  const int n = higher["affordances"][1]["trials"];
  ASSERT_LE(higher["affordances"][1]["successes"].get<int>(), 3) << b.dump(2);
  higher["affordances"][1]["successes"] = n;
  higher["affordances"][1]["consistent"] = n;
  r = bench_edited("higher.json", higher);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("grasp success worse"));
  // Maps better than the baseline's: fails too, asking for an intended update.
  nlohmann::json blurred = b;
  ASSERT_TRUE(blurred["affordances"][1]["map_iou"].is_number()) << b.dump(2);
  blurred["affordances"][1]["map_iou"] = b["affordances"][1]["map_iou"].get<double>() - 0.1;
  r = bench_edited("blurred.json", blurred);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("grasp map IoU better"));
  EXPECT_THAT(r.out, HasSubstr("update the baseline with --update-baseline if intended"));
  // A pair the run no longer has.
  nlohmann::json missing = b;
  missing["trials"].push_back({"bottle_s9_00", "grasp", 0, "0", "0", "0", "success", "raw"});
  r = bench_edited("missing.json", missing);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("pair missing: (bottle_s9_00, grasp) had 1 trials"));
  // Fewer trials in the run than in the baseline.
  nlohmann::json more = b;
  nlohmann::json extra = more["trials"][0];
  extra[2] = 99;
  more["trials"].push_back(extra);
  r = bench_edited("more.json", more);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("trial count differs: (" + extra[0].get<std::string>() + ", " +
                               extra[1].get<std::string>() + ") 6 in the baseline, 5 now"));
  // A slower calibrated trial cost than the baseline's (at the default tolerance). The baseline
  // claims ten times the speed: wall ratios on a shared CI machine moved 1.6x between two runs of
  // this test (Bullet calibration 3.6 -> 8.1 ms), so a factor of 2 made the verdict timing-bound.
  nlohmann::json faster = b;
  faster["performance"]["trial_cost_ratio"] =
      b["performance"]["trial_cost_ratio"].get<double>() / 10;
  std::ofstream(dir_ + "/faster.json") << faster.dump(2);
  r = Run("bench " + dir_ + "/tiny.yaml --quiet --baseline " + dir_ + "/faster.json --store " +
          dir_ + "/stored/results.sqlite");
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("trial cost (wall, trials/s) slower"));
  // Another physics version is refused before anything runs.
  nlohmann::json old_physics = b;
  old_physics["protocol"]["physics_version"] = 1;
  r = bench_edited("old_physics.json", old_physics);
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("physics version 1; this run is shake-v2 on physics version 3"));
  // A baseline made with function-v1 against a run without it, and a run with it against a
  // baseline without it (refused before the run starts): functional success exists on one side.
  nlohmann::json with_function = b;
  with_function["protocol"]["function_v1"] = true;
  for (auto& a : with_function["affordances"]) {
    a["function_tested"] = a["trials"];
    a["functional"] = 0;
  }
  r = bench_edited("with_function.json", with_function);
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("with_function.json: protocol.function_v1: recorded with the "
                               "functional test (function-v1) enabled; this run has it off"));
  WriteScenario("tiny-function.yaml",
                "poses_per_query: 5\nprotocol: {function: {enabled: true}}\n");
  r = Run("bench " + dir_ + "/tiny-function.yaml --quiet --baseline " + baseline);
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("function-v1) off; this run has it enabled"));
  EXPECT_THAT(r.out, Not(HasSubstr("trials/s")));  // nothing ran
  // A stored run edited after the fact is refused.
  fs::copy(dir_ + "/stored", dir_ + "/edited", fs::copy_options::recursive);
  ASSERT_EQ(RunShell("sqlite3 " + dir_ +
                         "/edited/results.sqlite \"UPDATE trials SET outcome = "
                         "'success'\"",
                     dir_ + "/q")
                .exit_code,
            0);
  r = Run(bench + baseline + " --store " + dir_ + "/edited/results.sqlite");
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("the store was changed after the run or is damaged"));

  std::ofstream(dir_ + "/broken.json") << "{\"format\": 3";
  r = Run(bench + dir_ + "/broken.json");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("broken.json"));
}

}  // namespace
}  // namespace affordbench
