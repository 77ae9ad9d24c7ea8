// `affordbench merge DIR... --out DIR`: the shards of a run (run --shard K/N in a job array,
// or the MPI ranks' stores) as one results store, then its table and report.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "affordbench/core/error.h"
#include "affordbench/metrics/merge.h"
#include "affordbench/metrics/report.h"
#include "affordbench/runner/report_files.h"
#include "affordbench/runner/runner.h"
#include "commands.h"

namespace affordbench::cli {
namespace {

struct MergeArgs {
  std::vector<std::string> shards;
  std::string out;
  bool no_report = false;
};

// A shard folder (run --out DIR) or its results.sqlite.
std::string StoreOf(const std::string& path) {
  std::error_code error;
  return std::filesystem::is_directory(path, error) ? path + "/results.sqlite" : path;
}

}  // namespace

double MergeAndReport(const std::vector<std::string>& stores, const std::string& out_dir,
                      bool replace, bool report, metrics::StreamMerge* stream) {
  const auto start = std::chrono::steady_clock::now();
  metrics::MergeOptions options;
  options.replace = replace;
  const std::string out_store = out_dir + "/results.sqlite";
  const metrics::MergeResult merged = stream
                                          ? stream->Finish(stores, options)
                                          : metrics::MergeShardStores(stores, out_store, options);
  const double merge_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  runner::RunSummary summary;
  summary.out_dir = out_dir;
  summary.store_path = out_store;
  summary.trials_total = merged.trials;
  summary.run_digest = merged.run_digest;
  const metrics::Report computed =
      metrics::ComputeReport(metrics::LoadReportInputs(out_store, merged.run_name));
  summary.affordances = runner::SummariseRun(computed);
  {  // the shards' speed (their trial-weighted means)
    const nlohmann::json p = nlohmann::json::parse(merged.performance_json, nullptr, false);
    if (p.is_object()) {
      summary.trials_per_s = p.value("trials_per_s", 0.0);
      summary.detect_ms_median = p.value("detect_ms", 0.0);
    }
  }
  if (report) {
    summary.report_dir = out_dir + "/report";
    runner::WriteRunReport(computed, summary.report_dir);
  }
  summary.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  runner::PrintAffordanceTable(summary);
  std::printf("merged %d shards of run '%s': %lld objects, %lld trials in %.2f s (merge %.2f s)\n",
              merged.shards, merged.run_name.c_str(), static_cast<long long>(merged.objects),
              static_cast<long long>(merged.trials), summary.wall_s, merge_s);
  return merge_s;
}

void AddMergeCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<MergeArgs>();
  CLI::App* cmd = app.add_subcommand(
      "merge",
      "Merge the shards of one run (the folders of `run --shard K/N`, every K of one N) into "
      "one results store equal to a single-process run (same trials and run digest), then print "
      "its table and write its report. Refuses shards of different scenarios, models, protocols "
      "or partitions, overlapping, missing or unfinished shards (exit 2)");
  cmd->add_option("shards", args->shards, "shard folders (or their results.sqlite)")->required();
  cmd->add_option("--out", args->out, "output folder for results.sqlite and report/")->required();
  cmd->add_flag("--no-report", args->no_report, "do not write DIR/report/");
  cmd->callback([args, &exit_code] {
    std::vector<std::string> stores;
    for (const std::string& shard : args->shards) stores.push_back(StoreOf(shard));
    MergeAndReport(stores, args->out, false, !args->no_report);
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
