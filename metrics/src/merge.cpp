#include "affordbench/metrics/merge.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>

#include "affordbench/core/error.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/store.h"

namespace affordbench::metrics {
namespace {

namespace fs = std::filesystem;

struct Shard {
  std::string path;
  std::unique_ptr<ResultsStore> store;
  StoredRun run;
  ShardInfo info;
  std::optional<RunReplayInfo> replay;
  std::map<std::string, int64_t> done;  // finished objects -> trials
};

Shard OpenShard(const std::string& path) {
  if (!fs::is_regular_file(path)) {
    throw InputError(path, "", "no results store here (expected a shard's results.sqlite)");
  }
  Shard s;
  s.path = path;
  s.store = std::make_unique<ResultsStore>(path, ResultsStore::Mode::kReadOnly);
  const std::vector<StoredRun> runs = s.store->Runs();
  if (runs.size() != 1) {
    throw InputError(path, "runs",
                     "holds " + std::to_string(runs.size()) +
                         " runs; a shard holds exactly one (made by run --shard K/N or mpirun)");
  }
  s.run = runs[0];
  const std::optional<ShardInfo> info = s.store->LoadRunShard(s.run.id);
  if (!info) {
    throw InputError(path, "run_shard",
                     "is not a shard (a whole run, or a store older than schema version 6); "
                     "merge takes the stores of run --shard K/N");
  }
  s.info = *info;
  s.replay = s.store->LoadRunReplay(s.run.id);
  s.done = s.store->LoadShardObjectsDone(s.run.id);
  return s;
}

// Refuses `b` unless it is a shard of the same run as `a`.
void CheckSameRun(const Shard& a, const Shard& b) {
  auto refuse = [&](const std::string& field, const std::string& what, const std::string& va,
                    const std::string& vb) {
    throw InputError(b.path, field,
                     "is a shard of another " + what + " than " + a.path + " ('" + vb +
                         "' here, '" + va + "' there); merge only shards of one run");
  };
  const RunInfo &x = a.run.info, &y = b.run.info;
  if (x.name != y.name) refuse("runs.name", "run", x.name, y.name);
  if (x.scenario_hash != y.scenario_hash) {
    refuse("runs.scenario_hash", "scenario (file content)", x.scenario_hash, y.scenario_hash);
  }
  if (x.checkpoint_hash != y.checkpoint_hash) {
    refuse("runs.checkpoint_hash", "model", x.checkpoint_hash, y.checkpoint_hash);
  }
  if (x.protocol != y.protocol) {
    throw InputError(b.path, "runs.protocol",
                     "is a shard of another protocol than " + a.path +
                         " (the protocol parameters differ); merge only shards of one run");
  }
  if (x.seed != y.seed) {
    refuse("runs.seed", "seed", std::to_string(x.seed), std::to_string(y.seed));
  }
  if (x.seeds_json != y.seeds_json) {
    refuse("runs.seeds_json", "sampler setting", x.seeds_json, y.seeds_json);
  }
  if (a.replay.has_value() != b.replay.has_value()) {
    throw InputError(b.path, "run_replay", "replay record present in one shard only");
  }
  if (a.replay) {
    if (a.replay->gripper_hash != b.replay->gripper_hash) {
      refuse("run_replay.gripper_hash", "gripper", a.replay->gripper_hash, b.replay->gripper_hash);
    }
    if (a.replay->protocol_name != b.replay->protocol_name ||
        a.replay->physics_version != b.replay->physics_version) {
      refuse("run_replay.physics_version", "protocol or physics version",
             a.replay->protocol_name + " v" + std::to_string(a.replay->physics_version),
             b.replay->protocol_name + " v" + std::to_string(b.replay->physics_version));
    }
  }
  if (a.info.scheme != b.info.scheme || a.info.count != b.info.count) {
    throw InputError(b.path, "run_shard",
                     "is shard " + std::to_string(b.info.index) + "/" +
                         std::to_string(b.info.count) + " (" + b.info.scheme + "), but " + a.path +
                         " is of a partition into " + std::to_string(a.info.count) + " (" +
                         a.info.scheme + ")");
  }
}

// The merged run's speed figures: each shard's, and their trial-weighted means (a shard's
// figures are medians over its own trials).
std::string MergedPerformance(const std::vector<Shard>& shards) {
  nlohmann::json merged = nlohmann::json::object();
  nlohmann::json parts = nlohmann::json::array();
  std::map<std::string, double> sums;
  double weight = 0, trials_per_s = 0;
  for (const Shard& s : shards) {
    if (!s.replay) continue;
    const nlohmann::json p = nlohmann::json::parse(s.replay->performance_json, nullptr, false);
    if (!p.is_object()) continue;
    parts.push_back(p);
    const double w = p.value("trials_measured", 0.0);
    weight += w;
    trials_per_s += p.value("trials_per_s", 0.0);
    for (const char* key :
         {"detect_ms", "bullet_calibration_ms", "matmul_calibration_ms", "trial_cost_ratio",
          "trial_cpu_cost_ratio", "detect_cost_ratio", "detect_cpu_cost_ratio"}) {
      sums[key] += w * p.value(key, 0.0);
    }
  }
  merged["trials_measured"] = static_cast<int64_t>(weight);
  merged["trials_per_s"] = trials_per_s;  // shards ran side by side: their rates add
  for (const auto& [key, sum] : sums) merged[key] = weight > 0 ? sum / weight : 0.0;
  merged["merged_shards"] = static_cast<int64_t>(shards.size());
  merged["shards"] = parts;
  return merged.dump();
}

}  // namespace

MergeResult MergeShardStores(const std::vector<std::string>& shard_paths,
                             const std::string& out_path, const MergeOptions& options) {
  if (shard_paths.empty()) throw InputError("merge", "", "no shards given");
  std::vector<Shard> shards;
  for (const std::string& path : shard_paths) shards.push_back(OpenShard(path));
  const Shard& first = shards[0];
  std::map<int, std::string> by_index;
  std::map<std::string, std::string> owner;  // object id -> shard path
  int64_t objects = 0;
  for (const Shard& s : shards) {
    if (&s != &first) CheckSameRun(first, s);
    const auto [it, fresh] = by_index.insert({s.info.index, s.path});
    if (!fresh) {
      throw InputError(s.path, "run_shard",
                       "is shard " + std::to_string(s.info.index) + "/" +
                           std::to_string(s.info.count) + ", like " + it->second +
                           " (overlapping shards)");
    }
    // Every object the shard claimed (its object_checks rows) must be finished.
    for (const ObjectCheckRecord& check : s.store->LoadObjectChecks(s.run.id)) {
      if (!s.done.count(check.object_id)) {
        throw InputError(s.path, "shard_objects." + check.object_id,
                         "object not finished (the shard was stopped); rerun that shard with "
                         "--resume, then merge");
      }
    }
    for (const auto& [id, trials] : s.done) {
      const auto [other, unique] = owner.insert({id, s.path});
      if (!unique) {
        throw InputError(s.path, "shard_objects." + id,
                         "object also in " + other->second + " (overlapping shards)");
      }
      ++objects;
    }
  }
  for (int k = 0; k < first.info.count; ++k) {
    if (!by_index.count(k)) {
      throw InputError(first.path, "run_shard",
                       "shard " + std::to_string(k) + "/" + std::to_string(first.info.count) +
                           " of run '" + first.run.info.name +
                           "' is missing; merge needs every shard");
    }
  }
  if (objects != first.info.plan_objects) {
    throw InputError(first.path, "run_shard.plan_objects",
                     "the shards hold " + std::to_string(objects) +
                         " finished objects; the run "
                         "planned " +
                         std::to_string(first.info.plan_objects));
  }
  if (fs::exists(out_path) && !options.replace) {
    throw InputError(out_path, "",
                     "already exists; merge writes a new store (remove it or choose another "
                     "--out)");
  }

  const fs::path out_dir = fs::path(out_path).parent_path();
  if (!out_dir.empty()) fs::create_directories(out_dir);
  const std::string partial = out_path + ".partial-" + std::to_string(getpid());
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(partial + suffix);
  MergeResult result;
  result.out_path = out_path;
  result.run_name = first.run.info.name;
  result.shards = static_cast<int>(shards.size());
  result.objects = objects;
  try {
    {
      ResultsStore out(partial);
      out.SetBulkLoad(true);  // a new private file: renamed into place only when complete
      RunInfo info = first.run.info;
      const int64_t run_id = out.OpenRun(info);
      std::vector<AffordanceMapRecord> all_maps;
      std::vector<ObjectCloudRecord> all_clouds;
      for (const Shard& s : shards) {
        for (const ObjectCheckRecord& c : s.store->LoadObjectChecks(s.run.id)) {
          out.PutObjectCheck(run_id, c);
        }
        for (const auto& [id, hash] : s.store->LoadObjectAssetHashes(s.run.id)) {
          out.PutObjectAssetHash(run_id, id, hash);
        }
        for (ObjectCloudRecord& c : s.store->LoadObjectClouds(s.run.id)) {
          out.PutObjectCloud(run_id, c);
          all_clouds.push_back(std::move(c));
        }
        for (AffordanceMapRecord& m : s.store->LoadAffordanceMaps(s.run.id)) {
          out.PutAffordanceMap(run_id, m);
          all_maps.push_back(std::move(m));
        }
        for (const DetectionTimeRecord& d : s.store->LoadDetectionTimes(s.run.id)) {
          out.PutDetectionTime(run_id, d);
        }
        for (const ObjectViewRecord& v : s.store->LoadObjectViews(s.run.id)) {
          out.PutObjectView(run_id, v);  // partial views (store v8)
        }
        // By SQL, shard to store (the merge's cost is the trials').
        out.CopyTrialsFrom(s.path, s.run.id, run_id);
      }
      // The digest needs only each trial's key and digests (~100 B a trial).
      std::vector<TrialRecord> all_trials = out.LoadTrialDigests(run_id);
      result.trials = static_cast<int64_t>(all_trials.size());
      result.run_digest =
          RunDigest(std::move(all_trials), std::move(all_maps), std::move(all_clouds));
      if (first.replay) {
        RunReplayInfo replay = *first.replay;
        replay.run_digest = result.run_digest;
        replay.performance_json = result.performance_json = MergedPerformance(shards);
        out.PutRunReplay(run_id, replay);
      }
      out.SetBulkLoad(false);  // the store's own journal mode again
    }                          // closed: the WAL is checkpointed into the file
    for (const char* suffix : {"-wal", "-shm"})
      fs::remove(out_path + suffix);  // a replaced store's
    fs::rename(partial, out_path);
  } catch (...) {
    for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(partial + suffix);
    throw;
  }
  return result;
}

}  // namespace affordbench::metrics
