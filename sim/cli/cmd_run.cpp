// `affordbench run SCENARIO` (the main job) and `affordbench bench SCENARIO --baseline FILE`
// (the regression benchmark; its comparison is metrics/bench.h).
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/metrics/bench.h"
#include "affordbench/runner/runner.h"
#include "affordbench/sim/scenario.h"
#include "affordbench/sim/trial.h"
#include "commands.h"

namespace affordbench::cli {
namespace {

struct RunArgs {
  std::string scenario;
  std::string out;
  int threads = -1;
  bool resume = false;
  bool no_report = false;
  bool merge_at_end = false;
  bool quiet = false;
  std::optional<std::string> shard;  // K/N (run only)
};

struct BenchArgs {
  RunArgs run;
  std::string baseline;
  std::string store;  // compare this stored run instead of running the scenario
  bool update_baseline = false;
  metrics::BenchOptions options;
};

// `--shard K/N`: 0 <= K < N.
metrics::ShardInfo ParseShard(const std::string& text) {
  const size_t slash = text.find('/');
  auto number = [](const std::string& digits, long* value) {
    if (digits.empty() || digits.size() > 7 ||
        digits.find_first_not_of("0123456789") != std::string::npos) {
      return false;
    }
    *value = std::stol(digits);
    return true;
  };
  long k = -1, n = -1;
  if (slash == std::string::npos || !number(text.substr(0, slash), &k) ||
      !number(text.substr(slash + 1), &n) || n < 1 || k >= n) {
    throw InputError("--shard", "",
                     "expected K/N with 0 <= K < N (shard K of N, counted from 0, e.g. "
                     "--shard 0/4), got '" +
                         text + "'");
  }
  metrics::ShardInfo shard;
  shard.scheme = "static";
  shard.index = static_cast<int>(k);
  shard.count = static_cast<int>(n);
  return shard;
}

runner::RunSummary Execute(const RunArgs& args) {
  std::optional<metrics::ShardInfo> shard;
  if (args.shard) shard = ParseShard(*args.shard);  // before the scenario: cheap first
  const Scenario scenario = LoadScenario(args.scenario);
  runner::RunOptions options;
  options.out_dir = args.out;
  if (shard) {
    shard->plan_objects = static_cast<int64_t>(runner::PlanObjectIds(scenario).size());
    options.shard = shard;
    if (options.out_dir.empty()) {  // shards of one machine must not share a store
      options.out_dir = scenario.out_dir + "/shards/" + std::to_string(shard->index) + "-of-" +
                        std::to_string(shard->count);
    }
  }
  options.threads = args.threads;
  options.resume = args.resume;
  options.report = !args.no_report;
  options.progress = !args.quiet;
  return runner::RunScenario(scenario, options);
}

// Runs the scenario (into a scratch folder unless --out is given) and returns the run's facts.
metrics::BenchFacts RunForBench(RunArgs args, const std::string& run_name) {
  std::string scratch;  // removed at the end: a bench run is measured, not kept
  if (args.out.empty()) {
    char pattern[] = "/tmp/affordbench-bench-XXXXXX";
    const char* dir = mkdtemp(pattern);
    if (dir == nullptr) throw InputError("/tmp", "", "cannot create a temporary folder");
    args.out = scratch = dir;
    args.no_report = true;
  }
  try {
    runner::RunSummary summary = Execute(args);
    if (!scratch.empty()) summary.store_path.clear();  // about to be removed
    runner::PrintAffordanceTable(summary);
    metrics::BenchFacts facts = metrics::LoadBenchFacts(args.out + "/results.sqlite", run_name);
    if (!scratch.empty()) std::filesystem::remove_all(scratch);
    return facts;
  } catch (...) {
    if (!scratch.empty()) std::filesystem::remove_all(scratch);
    throw;
  }
}

void AddRunOptions(CLI::App* cmd, RunArgs& args) {
  cmd->add_option("scenario", args.scenario, "scenario file (YAML; schema in scenarios/README.md)")
      ->required();
  cmd->add_option("--out", args.out,
                  "output folder for results.sqlite and report/ (default: the scenario's `out`, "
                  "runs/<scenario name>)");
  cmd->add_option("--threads", args.threads,
                  "trial threads (default: the scenario's; 0 = all cores)")
      ->check(CLI::Range(0, 256));
  cmd->add_flag("--no-report", args.no_report, "do not write DIR/report/");
  cmd->add_flag("--quiet", args.quiet, "no progress bars");
}

}  // namespace

void AddRunCommands(CLI::App& app, int& exit_code) {
  auto run_args = std::make_shared<RunArgs>();
  CLI::App* run = app.add_subcommand(
      "run",
      "Run a scenario end to end: objects -> clouds -> 3DAPNet (affordance maps, poses) -> "
      "Bullet trials -> results.sqlite -> report");
  AddRunOptions(run, *run_args);
  run->add_flag("--resume", run_args->resume,
                "continue the scenario's run in DIR/results.sqlite, skipping stored trials");
  run->add_option("--shard", run_args->shard,
                  "run only shard K of N (0 <= K < N; objects at positions p with p % N == K) "
                  "into a shard store, default DIR = <scenario out>/shards/K-of-N; join the N "
                  "shards with `affordbench merge`. Under mpirun (MPI) the ranks share the work "
                  "dynamically instead");
  run->add_flag("--merge-at-end", run_args->merge_at_end,
                "under mpirun: merge the shards after the run instead of while it goes (the "
                "streaming merge, README \"Running on a cluster\"); for comparison");
  run->callback([run_args, &exit_code] {
    const RunArgs& args = *run_args;
    const int launched = MpiLaunchSize();
    if (launched > 1) {
      if (args.shard) {
        throw InputError("--shard", "",
                         "is for job arrays without MPI; under mpirun the ranks share the work "
                         "themselves (drop --shard)");
      }
      if (!MpiBuilt()) {
        throw InputError("mpirun", "",
                         "this affordbench was built without MPI (libopenmpi-dev missing at "
                         "configure time, or AFFORDBENCH_WITH_MPI=OFF): " +
                             std::to_string(launched) +
                             " processes would each run the whole scenario. Rebuild after "
                             "scripts/setup.sh, or use run --shard K/N and merge");
      }
      exit_code = RunMpiJob({args.scenario, args.out, args.threads, args.resume, args.no_report,
                             args.quiet, args.merge_at_end});
      return;
    }
    const runner::RunSummary summary = Execute(args);
    if (summary.shard) {
      std::printf(
          "shard %d/%d of run: %ld objects, %ld trials (%ld run now, %.1f trials/s), %.1f s\n"
          "shard store: %s\nmerge every shard: affordbench merge <the %d shard folders> --out "
          "DIR\n",
          summary.shard->index, summary.shard->count, summary.objects, summary.trials_total,
          summary.trials_run_now, summary.trials_per_s, summary.wall_s, summary.store_path.c_str(),
          summary.shard->count);
    } else {
      runner::PrintAffordanceTable(summary);
    }
    exit_code = kExitOk;
  });

  auto bench_args = std::make_shared<BenchArgs>();
  CLI::App* bench = app.add_subcommand(
      "bench",
      "Regression benchmark: run a scenario afresh (or take a stored run, --store) and compare "
      "it with a baseline: replay digests first (bit-identical, or the first differing trials), "
      "then the (object, query) pairs and trial counts (exactly), per-affordance success, "
      "consistent success and (function-v1) functional success (two-sided Fisher exact tests, "
      "Holm), map IoU (either way) and speed "
      "in calibration units. Exit 1 if anything changed beyond chance or tolerance; exit 2 if "
      "the baseline was recorded with another protocol or physics version, or with the "
      "functional test (function-v1) on one side only.");
  AddRunOptions(bench, bench_args->run);
  bench->add_option("--baseline", bench_args->baseline, "baseline JSON")->required();
  bench->add_option("--store", bench_args->store,
                    "compare the scenario's run stored in this results.sqlite instead of "
                    "running it");
  // Without --out the run goes to a scratch folder that is removed at the end.
  bench->add_flag("--update-baseline", bench_args->update_baseline,
                  "write this run as the new baseline instead of comparing");
  bench
      ->add_option("--tolerance", bench_args->options.speed_tolerance,
                   "allowed slow-down of the trial and detection cost in calibration units "
                   "(default 1.5: fail if either costs 1.5x the baseline's; scenarios/README.md)")
      ->check(CLI::Range(1.0, 1000.0));
  bench
      ->add_option("--iou-tolerance", bench_args->options.iou_tolerance,
                   "allowed absolute change, either way, of an affordance's predicted-map IoU "
                   "(default 0.02)")
      ->check(CLI::Range(0.0, 1.0));
  bench
      ->add_option("--alpha", bench_args->options.alpha,
                   "family-wise false-alarm rate of the rate tests (default 0.05)")
      ->check(CLI::Range(1e-9, 0.5));
  bench->callback([bench_args, &exit_code] {
    const BenchArgs& args = *bench_args;
    const Scenario scenario = LoadScenario(args.run.scenario);
    std::optional<metrics::BenchFacts> baseline;
    if (!args.update_baseline) {  // fail before running
      baseline = metrics::BenchFactsFromJson(ReadFileOrThrow(args.baseline), args.baseline);
      metrics::CheckComparable(*baseline, args.baseline, scenario.protocol.name, kPhysicsVersion,
                               scenario.protocol.function.enabled, scenario.sampler.select);
      if (baseline->scenario != scenario.name) {
        throw InputError(
            args.baseline, "scenario",
            "is a baseline of '" + baseline->scenario + "', not of '" + scenario.name + "'");
      }
    }
    const metrics::BenchFacts now = args.store.empty()
                                        ? RunForBench(args.run, scenario.name)
                                        : metrics::LoadBenchFacts(args.store, scenario.name);
    if (args.update_baseline) {
      WriteFileAtomic(args.baseline, metrics::BenchFactsToJson(now));
      std::printf("baseline written: %s (run digest %s, %zu trials)\n", args.baseline.c_str(),
                  now.run_digest.c_str(), now.trials.size());
      exit_code = kExitOk;
      return;
    }
    // A stored run may have been made by another build: its own versions count.
    metrics::CheckComparable(*baseline, args.baseline, now.protocol_name, now.physics_version,
                             now.function_v1, now.selections);
    const metrics::BenchVerdict verdict = metrics::CompareBench(*baseline, now, args.options);
    std::printf("\nbench against %s\n%s\n", args.baseline.c_str(), verdict.text.c_str());
    if (verdict.failures.empty()) {
      std::printf("bench: pass (%s)\n",
                  verdict.bit_identical ? "bit-identical" : "no change beyond chance or tolerance");
      exit_code = kExitOk;
    } else {
      std::printf("bench: FAIL (%zu)\n", verdict.failures.size());
      for (const std::string& line : verdict.failures) std::printf("  %s\n", line.c_str());
      exit_code = kExitRegression;
    }
  });
}

}  // namespace affordbench::cli
