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

// The shards, checked: everything MergeShardStores refuses is refused here, before anything is
// written. `owner`: each finished object's shard path.
struct CheckedShards {
  std::vector<Shard> shards;
  std::map<std::string, std::string> owner;
  int64_t objects = 0;
};

CheckedShards CheckShards(const std::vector<std::string>& shard_paths, const std::string& out_path,
                          const MergeOptions& options) {
  if (shard_paths.empty()) throw InputError("merge", "", "no shards given");
  CheckedShards checked;
  std::vector<Shard>& shards = checked.shards;
  for (const std::string& path : shard_paths) shards.push_back(OpenShard(path));
  const Shard& first = shards[0];
  std::map<int, std::string> by_index;
  std::map<std::string, std::string>& owner = checked.owner;  // object id -> shard path
  int64_t& objects = checked.objects;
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
  return checked;
}

// Copies run `src_run` of the store `src` (at `src_path`: a shard, or a pack) into run `run_id`
// of `out`: every object's rows, or only those of `only`. The maps and clouds copied are
// appended to `maps` and `clouds` (the digest's). Returns the trials copied.
int64_t CopyObjects(ResultsStore& out, int64_t run_id, const ResultsStore& src,
                    const std::string& src_path, int64_t src_run, const std::set<std::string>* only,
                    std::vector<AffordanceMapRecord>& maps,
                    std::vector<ObjectCloudRecord>& clouds) {
  auto take = [only](const std::string& id) { return !only || only->count(id) > 0; };
  for (const ObjectCheckRecord& c : src.LoadObjectChecks(src_run)) {
    if (take(c.object_id)) out.PutObjectCheck(run_id, c);
  }
  for (const auto& [id, hash] : src.LoadObjectAssetHashes(src_run)) {
    if (take(id)) out.PutObjectAssetHash(run_id, id, hash);
  }
  for (ObjectCloudRecord& c : src.LoadObjectClouds(src_run)) {
    if (!take(c.object_id)) continue;
    out.PutObjectCloud(run_id, c);
    clouds.push_back(std::move(c));
  }
  for (AffordanceMapRecord& m : src.LoadAffordanceMaps(src_run)) {
    if (!take(m.object_id)) continue;
    out.PutAffordanceMap(run_id, m);
    maps.push_back(std::move(m));
  }
  for (const DetectionTimeRecord& d : src.LoadDetectionTimes(src_run)) {
    if (take(d.object_id)) out.PutDetectionTime(run_id, d);
  }
  for (const ObjectViewRecord& v : src.LoadObjectViews(src_run)) {
    if (take(v.object_id)) out.PutObjectView(run_id, v);  // partial views (store v8)
  }
  // By SQL, source to store (the merge's cost is the trials').
  return out.CopyTrialsFrom(src_path, src_run, run_id, only);
}

// The merged run's digest (every trial of `out`'s run and the given maps and clouds).
std::string DigestOfStored(const ResultsStore& out, int64_t run_id,
                           std::vector<AffordanceMapRecord> maps,
                           std::vector<ObjectCloudRecord> clouds, int64_t& trials) {
  // The digest needs only each trial's key and digests (~100 B a trial).
  std::vector<TrialRecord> all_trials = out.LoadTrialDigests(run_id);
  trials = static_cast<int64_t>(all_trials.size());
  return RunDigest(std::move(all_trials), std::move(maps), std::move(clouds));
}

// The merged run's digest and replay record (the merge's last writes).
void FinishRun(ResultsStore& out, int64_t run_id, const std::vector<Shard>& shards,
               const std::string& run_digest, int64_t trials, MergeResult& result) {
  result.trials = trials;
  result.run_digest = run_digest;
  const Shard& first = shards[0];
  if (first.replay) {
    RunReplayInfo replay = *first.replay;
    replay.run_digest = result.run_digest;
    replay.performance_json = result.performance_json = MergedPerformance(shards);
    out.PutRunReplay(run_id, replay);
  }
}

std::string PartialPath(const std::string& out_path) {
  return out_path + ".partial-" + std::to_string(getpid());
}

void RemoveStore(const std::string& path) {
  std::error_code error;
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(path + suffix, error);
}

// Closes `out` (its WAL checkpointed into the file) and renames `partial` into place.
void Publish(std::unique_ptr<ResultsStore>& out, const std::string& partial,
             const std::string& out_path) {
  out->SetBulkLoad(false);  // the store's own journal mode again
  out.reset();              // closed: the WAL is checkpointed into the file
  for (const char* suffix : {"-wal", "-shm"}) fs::remove(out_path + suffix);  // a replaced store's
  fs::rename(partial, out_path);
}

}  // namespace

MergeResult MergeShardStores(const std::vector<std::string>& shard_paths,
                             const std::string& out_path, const MergeOptions& options) {
  const CheckedShards checked = CheckShards(shard_paths, out_path, options);
  const std::vector<Shard>& shards = checked.shards;
  const Shard& first = shards[0];
  const fs::path out_dir = fs::path(out_path).parent_path();
  if (!out_dir.empty()) fs::create_directories(out_dir);
  const std::string partial = PartialPath(out_path);
  RemoveStore(partial);
  MergeResult result;
  result.out_path = out_path;
  result.run_name = first.run.info.name;
  result.shards = static_cast<int>(shards.size());
  result.objects = checked.objects;
  try {
    auto out = std::make_unique<ResultsStore>(partial);
    out->SetBulkLoad(true);  // a new private file: renamed into place only when complete
    const int64_t run_id = out->OpenRun(first.run.info);
    std::vector<AffordanceMapRecord> maps;
    std::vector<ObjectCloudRecord> clouds;
    for (const Shard& s : shards) {
      CopyObjects(*out, run_id, *s.store, s.path, s.run.id, nullptr, maps, clouds);
    }
    int64_t trials = 0;
    const std::string digest =
        DigestOfStored(*out, run_id, std::move(maps), std::move(clouds), trials);
    FinishRun(*out, run_id, shards, digest, trials, result);
    Publish(out, partial, out_path);
  } catch (...) {
    RemoveStore(partial);
    throw;
  }
  return result;
}

StreamMerge::StreamMerge(std::string out_path)
    : out_path_(std::move(out_path)), partial_(PartialPath(out_path_)) {}

StreamMerge::~StreamMerge() {
  out_.reset();
  if (!finished_) RemoveStore(partial_);
}

void StreamMerge::Open(const RunInfo& info) {
  const fs::path out_dir = fs::path(out_path_).parent_path();
  if (!out_dir.empty()) fs::create_directories(out_dir);
  RemoveStore(partial_);
  out_ = std::make_unique<ResultsStore>(partial_);
  out_->SetBulkLoad(true);  // a new private file: renamed into place only when complete
  run_id_ = out_->OpenRun(info);
  run_name_ = info.name;
}

void StreamMerge::AddPack(const std::string& pack) {
  if (finished_) throw InputError(out_path_, "", "the streaming merge is already finished");
  const std::unique_ptr<ResultsStore> src = ResultsStore::FromImage(pack);
  const std::vector<StoredRun> runs = src->Runs();
  if (runs.size() != 1) throw InputError(out_path_, "runs", "an object pack holds exactly one run");
  if (!out_) Open(runs[0].info);  // the first pack: its run's row opens the output's run
  // By SQL on the output's connection, the pack attached in memory (bench/merge_bench).
  std::map<std::string, int64_t> done;
  trials_ += out_->ImportObjects(
      pack, run_id_, [&](const std::string& name, const std::map<std::string, int64_t>& objects) {
        if (name != run_name_) {
          throw InputError(out_path_, "runs.name",
                           "an object pack of run '" + name + "', not '" + run_name_ + "'");
        }
        for (const auto& [id, trials] : objects) {
          if (streamed_.count(id)) {
            throw InputError(out_path_, "shard_objects." + id,
                             "object arrived twice while streaming");
          }
        }
        done = objects;
      });
  for (const auto& [id, trials] : done) streamed_[id] = trials;
  const int64_t run = runs[0].id;
  for (TrialRecord& t : src->LoadTrialDigests(run)) trial_digests_.push_back(std::move(t));
  for (const AffordanceMapRecord& m : src->LoadAffordanceMaps(run)) {
    map_digests_.push_back(MapPartDigestOf(m));
  }
  for (const ObjectCloudRecord& c : src->LoadObjectClouds(run)) {
    cloud_digests_.push_back(CloudPartDigestOf(c));
  }
}

MergeResult StreamMerge::Finish(const std::vector<std::string>& shard_paths,
                                const MergeOptions& options) {
  if (finished_) throw InputError(out_path_, "", "the streaming merge is already finished");
  const CheckedShards checked = CheckShards(shard_paths, out_path_, options);
  const std::vector<Shard>& shards = checked.shards;
  const Shard& first = shards[0];
  std::map<std::string, const Shard*> by_path;
  for (const Shard& s : shards) by_path[s.path] = &s;
  // Every streamed object is a finished object of exactly one shard, with its trials.
  std::map<std::string, int64_t> streamed_of_shard;  // shard path -> objects streamed
  for (const auto& [id, trials] : streamed_) {
    const auto owner = checked.owner.find(id);
    if (owner == checked.owner.end()) {
      throw InputError(out_path_, "shard_objects." + id,
                       "object merged while the run went, but no shard has it finished");
    }
    const Shard& s = *by_path.at(owner->second);
    if (s.done.at(id) != trials) {
      throw InputError(s.path, "shard_objects." + id,
                       "object has " + std::to_string(s.done.at(id)) +
                           " trials here, but arrived with " + std::to_string(trials));
    }
    ++streamed_of_shard[s.path];
  }
  if (!out_) Open(first.run.info);
  MergeResult result;
  result.out_path = out_path_;
  result.run_name = first.run.info.name;
  result.shards = static_cast<int>(shards.size());
  result.objects = checked.objects;
  int64_t at_end = 0;
  std::vector<AffordanceMapRecord> unused_maps;  // loaded again below with the streamed ones
  std::vector<ObjectCloudRecord> unused_clouds;
  for (const Shard& s : shards) {  // what did not arrive: objects stored before a --resume
    if (!streamed_of_shard.count(s.path)) {
      CopyObjects(*out_, run_id_, *s.store, s.path, s.run.id, nullptr, unused_maps, unused_clouds);
      at_end += static_cast<int64_t>(s.done.size());
      continue;
    }
    std::set<std::string> missing;
    for (const auto& [id, trials] : s.done) {
      if (!streamed_.count(id)) missing.insert(id);
    }
    if (missing.empty()) continue;
    CopyObjects(*out_, run_id_, *s.store, s.path, s.run.id, &missing, unused_maps, unused_clouds);
    at_end += static_cast<int64_t>(missing.size());
  }
  out_->UpdateRunRow(run_id_, first.run.info);  // the first shard's row, as MergeShardStores
  int64_t trials = 0;
  std::string digest;
  if (at_end == 0) {  // every object streamed: the digest from what arrived, nothing read back
    trials = static_cast<int64_t>(trial_digests_.size());
    digest = RunDigestOfParts(std::move(trial_digests_), std::move(map_digests_),
                              std::move(cloud_digests_));
  } else {  // with objects from the shards: from every object as the output now holds it
    digest = DigestOfStored(*out_, run_id_, out_->LoadAffordanceMaps(run_id_),
                            out_->LoadObjectClouds(run_id_), trials);
  }
  FinishRun(*out_, run_id_, shards, digest, trials, result);
  Publish(out_, partial_, out_path_);
  finished_ = true;
  copied_at_end_ = at_end;
  return result;
}

}  // namespace affordbench::metrics
