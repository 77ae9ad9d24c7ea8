// Merging the shards of a run (`affordbench run --shard K/N`, or the per-rank stores of
// `mpirun -np N affordbench run`) into one results store that equals a single-process run of
// the same scenario: the same trials, maps, clouds, object checks and asset hashes, and so the
// same run digest (digest.h). Knows nothing of how the shards were made.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/records.h"

namespace affordbench::metrics {

struct MergeOptions {
  // Replace an existing store at the output path (the MPI job re-merging after --resume).
  // Without it an existing output is refused.
  bool replace = false;
};

struct MergeResult {
  std::string out_path;
  std::string run_name;
  int shards = 0;
  int64_t objects = 0;
  int64_t trials = 0;
  std::string run_digest;        // RunDigest of the merged run
  std::string performance_json;  // as stored in its run_replay ("" without replay records)
};

// Merges the stores `shard_paths` (each a results.sqlite holding one shard of one run) into a
// new store at `out_path`, written beside it and renamed into place (nothing half-written).
// Refused with an InputError naming the file (exit 2), before anything is written:
//   - a store that is not a shard (no run_shard row) or holds other than one run;
//   - shards of different runs: run name, scenario file content, model checkpoint, protocol,
//     seed, sampler settings, gripper or physics version;
//   - shards of different partitions (scheme or count), a shard index given twice, a missing
//     shard index, or an object present in two shards (overlap);
//   - an unfinished shard: an object claimed but not finished (a killed shard; rerun it with
//     --resume), or fewer objects than the run planned.
MergeResult MergeShardStores(const std::vector<std::string>& shard_paths,
                             const std::string& out_path, const MergeOptions& options = {});

class ResultsStore;

// The merge while a run goes (`mpirun -np N affordbench run`, README "Running on a cluster"):
// each object a rank finishes arrives as a pack (ResultsStore::ExportObjects: that object's rows
// as a self-contained store image) and is copied into the partial output at once, with the
// merge's own copy code; Finish then copies only what did not arrive (objects stored before a
// --resume), checks the shards exactly as MergeShardStores does, writes the digest and renames
// the output into place. The result equals MergeShardStores(shard_paths, out_path) (same rows
// but trial ids; same run digest). Live shards are never read: only packs until Finish, which
// the caller calls once every rank has finished. Not thread-safe: one caller at a time.
class StreamMerge {
 public:
  explicit StreamMerge(std::string out_path);
  ~StreamMerge();  // removes the partial output unless Finish succeeded
  StreamMerge(const StreamMerge&) = delete;
  StreamMerge& operator=(const StreamMerge&) = delete;

  // Copies the pack's objects into the partial output (written beside out_path), by SQL with the
  // pack attached in memory (ResultsStore::ImportObjects), and keeps what the run digest needs of
  // them (each trial's key and digests, each map's and cloud's digest), so that Finish reads
  // nothing back. Refused (InputError, nothing copied): an object already merged, a pack of
  // another run.
  void AddPack(const std::string& pack);
  int64_t objects() const { return static_cast<int64_t>(streamed_.size()); }
  int64_t trials() const { return trials_; }

  // The shards' checks (as MergeShardStores, plus: every streamed object is a finished object of
  // a shard, with the same trial count), the objects that were not streamed copied from the
  // shards, the digest and the replay record, then the rename. Once: the merge is then done.
  MergeResult Finish(const std::vector<std::string>& shard_paths, const MergeOptions& options = {});
  int64_t copied_at_end() const { return copied_at_end_; }  // objects Finish copied from shards

 private:
  void Open(const RunInfo& info);

  std::string out_path_, partial_;
  std::unique_ptr<ResultsStore> out_;
  int64_t run_id_ = 0;
  std::string run_name_;
  std::map<std::string, int64_t> streamed_;  // object id -> trials
  // The run digest's parts of the streamed objects (as MergeShardStores keeps them in memory).
  std::vector<TrialRecord> trial_digests_;
  std::vector<MapPartDigest> map_digests_;
  std::vector<CloudPartDigest> cloud_digests_;
  int64_t trials_ = 0;
  int64_t copied_at_end_ = 0;
  bool finished_ = false;
};

}  // namespace affordbench::metrics
