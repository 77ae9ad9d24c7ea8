// The results store: one SQLite file (WAL journal) holding runs, trials, their contacts, and
// what the report's pictures and metrics need (clouds, predicted and ground-truth masks,
// poses). The schema is documented in metrics/README.md.
//
// Guarantees: each trial and its contacts are written in one transaction, so a killed process
// leaves only whole trials; (run, object, affordance, pose index) is unique, so a resumed run
// skips done trials and never counts one twice. Thread-safe (one connection, serialised).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "affordbench/metrics/crosscheck.h"
#include "affordbench/metrics/records.h"

struct sqlite3;

namespace affordbench::metrics {

// Version 5: the schema in metrics/README.md (version 1, plus the crosscheck tables in 2, the
// `object_checks` table in 3, the replay-digest tables run_replay, object_assets,
// trial_digests in 4, the functional tests' table trial_functions in 5, and the shard tables
// run_shard and shard_objects in 6: `run --shard K/N` and MPI ranks). An older store is
// read as before (no object checks; no digests: LoadTrials recomputes output digests from the
// stored columns, LoadRunReplay is empty; every trial's function test off) and
// upgraded in place (the new, empty tables) when opened for writing. A store written by a newer
// binary (higher PRAGMA user_version) is refused with InputError rather than misread.

// Schema v6: the store is one shard of a run (`run --shard K/N`, or one MPI rank's part of
// `mpirun -np N affordbench run`), to be merged with the others (metrics/merge.h).
struct ShardInfo {
  std::string scheme;        // "static" (run --shard K/N) or "mpi" (rank K of N, dynamic hand-out)
  int index = 0;             // K, 0-based
  int count = 1;             // N
  int64_t plan_objects = 0;  // objects of the whole run (every shard)
};

// Version 7: pose selections. `trials` and `affordance_maps` carry the selection in their keys
// (rebuilt on upgrade, every old row as raw), `run_selections` the run's selections and
// `object_detections` each object's detection time per selection.
// Version 8 adds the partial views (object_views, object_view_labels; none for full clouds).
inline constexpr int kStoreSchemaVersion = 8;

// "raw, evaluator".
std::string JoinSelections(const std::vector<std::string>& selections);

struct StoredCrosscheck {
  int64_t id = 0;
  int64_t run_id = 0;
  CrosscheckInfo info;
  std::vector<CrosscheckTrialRecord> trials;  // in the order they were inserted
};

struct StoredRun {
  int64_t id = 0;
  RunInfo info;
  int schema_version = 0;
  int64_t trials = 0;
};

class ResultsStore {
 public:
  enum class Mode { kReadWrite, kReadOnly };
  // kReadWrite creates the file and schema if missing. Throws InputError(path, ...) for files
  // that are not SQLite stores, newer schema versions, or I/O errors.
  explicit ResultsStore(const std::string& path, Mode mode = Mode::kReadWrite);
  ~ResultsStore();
  ResultsStore(const ResultsStore&) = delete;
  ResultsStore& operator=(const ResultsStore&) = delete;

  const std::string& path() const { return path_; }
  // True if `path` is an SQLite file with no tables and schema version 0, as a first run
  // killed between creating the file and writing the schema leaves it: nothing is stored.
  static bool IsBlank(const std::string& path);

  // Creates the run, or returns the id of the existing run with the same name (resume). A
  // run with that name but a different checkpoint hash, protocol or seed is an InputError:
  // resuming it would mix incomparable trials.
  int64_t OpenRun(const RunInfo& info);
  std::vector<StoredRun> Runs() const;
  // The run named `name`, or the most recently created one if `name` is empty. Throws
  // InputError if there is none.
  StoredRun FindRun(const std::string& name) const;

  // Insert or replace the cloud of an object / the maps and poses of an (object, text).
  void PutObjectCloud(int64_t run_id, const ObjectCloudRecord& cloud);
  void PutAffordanceMap(int64_t run_id, const AffordanceMapRecord& map);
  void PutObjectCheck(int64_t run_id, const ObjectCheckRecord& check);
  // One object's detection time for one selection (schema v7), insert or replace; loaded in
  // (object, selection) order, none from an older store.
  void PutDetectionTime(int64_t run_id, const DetectionTimeRecord& time);
  std::vector<DetectionTimeRecord> LoadDetectionTimes(int64_t run_id) const;

  // Writes the trial and its contacts in one transaction. Returns false (and writes nothing)
  // if a trial with the same key is already stored.
  bool InsertTrial(const TrialRecord& trial);

  std::set<TrialKey> DoneTrialKeys(int64_t run_id) const;
  int64_t TrialCount(int64_t run_id) const;

  // Many trials in one transaction (the merge); those whose key is already stored are skipped.
  // Returns how many were inserted.
  int64_t InsertTrials(const std::vector<TrialRecord>& trials);

  // Copies every trial of run `from_run` of the store at `from_path` (schema v4 or newer) into
  // run `run_id` with its contacts, digests and functional tests, in one transaction, by SQL
  // (the merge: ~10x faster than InsertTrials). A key already stored here is an InputError and
  // nothing is copied. Returns the number of trials copied.
  // With `only_objects`, only the trials of those objects (the streaming merge's end: a shard's
  // objects that did not reach it during the run).
  int64_t CopyTrialsFrom(const std::string& from_path, int64_t from_run, int64_t run_id,
                         const std::set<std::string>* only_objects = nullptr);
  // The rows of run `run_id`'s objects `object_ids` (their trials with contacts, digests and
  // functional tests, maps, clouds, object checks, asset hashes, detection times, views, done
  // marks) and the run's own row and selections, as a self-contained store of this schema
  // (an SQLite database image, sqlite3_serialize): what an MPI rank sends rank 0 when it has
  // finished an object (the streaming merge, metrics/merge.h). Made on this store's own
  // connection (a writer's shard is never opened twice); written to a file it is a store that
  // opens read-only like any other.
  std::string ExportObjects(int64_t run_id, const std::vector<std::string>& object_ids) const;
  // A read-only store over such an image, in memory (no file): its rows read as any store's.
  // Refused (InputError) unless it is a store of this schema version.
  static std::unique_ptr<ResultsStore> FromImage(const std::string& image);
  // Copies a pack (ExportObjects, made by this schema version) into run `run_id`, by SQL on this
  // connection (the image attached in memory, no file): the objects' rows, then their trials as
  // CopyTrialsFrom copies them. `check` sees the pack's run name and finished objects with their
  // trial counts (its shard_objects, which are not copied) before anything is copied, and may
  // refuse it by throwing. Returns the trials copied.
  using PackCheck =
      std::function<void(const std::string& run_name, const std::map<std::string, int64_t>& done)>;
  int64_t ImportObjects(const std::string& pack, int64_t run_id, const PackCheck& check = {});
  // Sets the run's row (everything but its id) to `info`: the streaming merge's output takes the
  // first shard's row, as the merge at the end does.
  void UpdateRunRow(int64_t run_id, const RunInfo& info);
  // For a new file nobody else reads, renamed into place only when complete (the merge's output):
  // no journal, no syncs (a crash leaves a file that is thrown away). Off again: WAL + NORMAL.
  void SetBulkLoad(bool on);
  // Each trial's key and digests only (what RunDigest needs), in key order; schema v4 or newer.
  std::vector<TrialRecord> LoadTrialDigests(int64_t run_id) const;

  // Shards (schema v7): the run's shard identity (nullopt: not a shard, or an older store), and
  // the objects this shard has finished (every trial stored), with their trial counts. An object
  // with an object_checks row but no done row was claimed and not finished (a killed rank).
  void PutRunShard(int64_t run_id, const ShardInfo& shard);
  std::optional<ShardInfo> LoadRunShard(int64_t run_id) const;
  void PutShardObjectDone(int64_t run_id, const std::string& object_id, int64_t trials);
  std::map<std::string, int64_t> LoadShardObjectsDone(int64_t run_id) const;

  // In key order; with their digests (an older store's trials: output digest recomputed, input
  // digest empty).
  std::vector<TrialRecord> LoadTrials(int64_t run_id) const;

  // The run's replay record (schema v3): insert or replace. nullopt for runs of older stores.
  void PutRunReplay(int64_t run_id, const RunReplayInfo& info);
  std::optional<RunReplayInfo> LoadRunReplay(int64_t run_id) const;
  // Each object's asset hash (what its trials' input digests were made from).
  void PutObjectAssetHash(int64_t run_id, const std::string& object_id,
                          const std::string& asset_hash);
  std::map<std::string, std::string> LoadObjectAssetHashes(int64_t run_id) const;

  // A crosscheck of trials of `run_id` (each names a stored trial by object, affordance and
  // pose index), in one transaction. Returns its id.
  int64_t InsertCrosscheck(int64_t run_id, const CrosscheckInfo& info,
                           const std::vector<CrosscheckTrialRecord>& trials);
  // Every crosscheck of the run, oldest first (none in a version-1 store).
  std::vector<StoredCrosscheck> LoadCrosschecks(int64_t run_id) const;
  std::vector<ObjectCloudRecord> LoadObjectClouds(int64_t run_id) const;
  std::vector<AffordanceMapRecord> LoadAffordanceMaps(int64_t run_id) const;
  // Empty for runs stored before schema version 3.
  std::vector<ObjectCheckRecord> LoadObjectChecks(int64_t run_id) const;
  // Partial views (schema v8): insert or replace; every view of the run, by object id (none
  // in an older store or a run of full clouds).
  void PutObjectView(int64_t run_id, const ObjectViewRecord& view);
  std::vector<ObjectViewRecord> LoadObjectViews(int64_t run_id) const;

 private:
  // FromImage's: an open connection, read-only.
  ResultsStore(sqlite3* db, std::string path);
  bool InsertTrialLocked(const TrialRecord& trial);
  // CopyTrialsFrom's copy, from the store attached as `shard` (`from_path` names it in errors).
  int64_t CopyAttachedTrialsLocked(const std::string& from_path, int64_t from_run, int64_t run_id,
                                   const std::set<std::string>* only_objects);
  std::vector<std::string> RunSelectionsLocked(int64_t run_id) const;
  void Exec(const char* sql) const;

  std::string path_;
  sqlite3* db_ = nullptr;
  bool read_only_ = false;
  bool has_object_checks_ = false;  // the table exists (version >= 3, or upgraded)
  bool has_replay_ = false;         // the schema-v4 tables exist (not in an older store read-only)
  bool has_functions_ = false;      // the schema-v5 table trial_functions exists
  bool has_shards_ = false;         // the schema-v6 tables run_shard, shard_objects exist
  bool has_selections_ = false;     // schema v7: selection columns and tables exist
  bool has_views_ = false;          // the schema-v8 tables object_views, object_view_labels exist
  mutable std::mutex mutex_;
};

}  // namespace affordbench::metrics
