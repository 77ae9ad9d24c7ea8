// Merging the shards of a run (`affordbench run --shard K/N`, or the per-rank stores of
// `mpirun -np N affordbench run`) into one results store that equals a single-process run of
// the same scenario: the same trials, maps, clouds, object checks and asset hashes, and so the
// same run digest (digest.h). Knows nothing of how the shards were made.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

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

}  // namespace affordbench::metrics
