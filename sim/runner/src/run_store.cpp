// The results store of a run: its identity (RunInfo) and opening it for writing.
#include <LinearMath/btScalar.h>
#include <sys/stat.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/random.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/stages.h"

#ifndef AFFORDBENCH_VERSION
#define AFFORDBENCH_VERSION "dev"
#endif

namespace affordbench::runner {
namespace {

std::string Hex(uint64_t value) {
  char buffer[17];
  std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(value));
  return buffer;
}

std::string ParentFolder(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? "." : path.substr(0, slash);
}

}  // namespace

std::string ScenarioHash(const std::string& scenario_text) {
  return Hex(HashString(scenario_text));
}

metrics::RunInfo MakeRunInfo(const Scenario& scenario, const std::string& scenario_text,
                             const std::string& checkpoint_bytes) {
  metrics::RunInfo info;
  info.name = scenario.name;
  info.scenario = scenario.source;
  info.scenario_hash = ScenarioHash(scenario_text);
  info.checkpoint_hash = Hex(HashString(checkpoint_bytes));
  info.protocol = ProtocolToYaml(scenario.protocol);
  info.seed = scenario.seed;
  char seeds[256];
  std::snprintf(
      seeds, sizeof(seeds),
      "{\"sampler\": \"%s\", \"steps\": %d, \"guidance\": %.17g, \"poses_per_query\": %d}",
      scenario.sampler.name.c_str(), scenario.sampler.steps, scenario.sampler.guidance,
      scenario.poses_per_query);
  info.seeds_json = seeds;
  info.selections = scenario.sampler.select;
  if (!metrics::IsRawOnly(info.selections)) {  // a raw-only run's row stays what it was
    nlohmann::json j = nlohmann::json::parse(info.seeds_json);
    j["select"] = info.selections;
    j["oversample"] = scenario.sampler.oversample;
    j["refine_steps"] = scenario.sampler.refine_steps;
    j["pool_steps"] = scenario.sampler.pool_steps;
    j["pool_guidance"] = scenario.sampler.pool_guidance;
    info.seeds_json = j.dump();
  }
  info.bullet_version = std::to_string(btGetVersion());
  info.binary_version = AFFORDBENCH_VERSION;
  return info;
}

OpenedRun OpenRunStore(const std::string& store_path, const metrics::RunInfo& info, bool resume) {
  struct stat st {};
  const bool store_existed = stat(store_path.c_str(), &st) == 0;
  if (store_existed && !resume && !metrics::ResultsStore::IsBlank(store_path)) {
    metrics::ResultsStore existing(store_path, metrics::ResultsStore::Mode::kReadOnly);
    for (const auto& run : existing.Runs()) {
      if (run.info.name == info.name) {
        throw InputError(store_path, "",
                         "already holds run '" + info.name + "' (" + std::to_string(run.trials) +
                             " trials); pass --resume to continue it, or --out to write "
                             "elsewhere");
      }
    }
  }
  CreateDirectories(ParentFolder(store_path));
  OpenedRun opened;
  opened.store = std::make_unique<metrics::ResultsStore>(store_path);
  for (const auto& run : opened.store->Runs()) {
    if (run.info.name == info.name && run.info.scenario_hash != info.scenario_hash) {
      throw InputError(store_path, "",
                       "run '" + info.name + "' was made from a different version of " +
                           info.scenario + "; resuming would mix incomparable trials");
    }
  }
  opened.run_id = opened.store->OpenRun(info);
  return opened;
}

}  // namespace affordbench::runner
