#include "affordbench/metrics/store.h"

#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>

#include "affordbench/core/error.h"
#include "affordbench/metrics/digest.h"

namespace affordbench::metrics {
namespace {

// Schema version 1 (metrics/README.md documents every column); version 2 adds kCrosscheckSchema,
// version 3 kObjectChecksSchema (each object's hull fit and plausibility notes).
constexpr const char* kObjectChecksSchema = R"SQL(
CREATE TABLE IF NOT EXISTS object_checks(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  source TEXT NOT NULL,
  scale REAL NOT NULL,
  up TEXT NOT NULL,
  extent_m REAL NOT NULL,
  mass_kg REAL NOT NULL,
  mass_model TEXT NOT NULL,
  hulls INTEGER NOT NULL,
  samples INTEGER NOT NULL,
  tolerance_m REAL NOT NULL,
  outside_share REAL NOT NULL,
  buried_share REAL NOT NULL,
  overhang_share REAL NOT NULL,
  max_outside_m REAL NOT NULL,
  max_buried_m REAL NOT NULL,
  max_overhang_m REAL NOT NULL,
  meets_goal INTEGER NOT NULL,
  load_ms REAL NOT NULL,
  notes TEXT NOT NULL,
  PRIMARY KEY(run_id, object_id));
)SQL";
constexpr const char* kSchema = R"SQL(
CREATE TABLE IF NOT EXISTS runs(
  run_id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  scenario TEXT NOT NULL,
  scenario_hash TEXT NOT NULL,
  checkpoint_hash TEXT NOT NULL,
  protocol TEXT NOT NULL,
  seed INTEGER NOT NULL,
  seeds_json TEXT NOT NULL,
  bullet_version TEXT NOT NULL,
  binary_version TEXT NOT NULL,
  schema_version INTEGER NOT NULL,
  created_utc TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS objects(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  category TEXT NOT NULL,
  n_points INTEGER NOT NULL,
  points BLOB NOT NULL,
  PRIMARY KEY(run_id, object_id));
CREATE TABLE IF NOT EXISTS affordance_maps(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  text TEXT NOT NULL,
  kind TEXT NOT NULL CHECK(kind IN ('grasp', 'function')),
  predicted BLOB NOT NULL,
  scores BLOB NOT NULL,
  gt_region BLOB NOT NULL,
  gt_grasp_region BLOB NOT NULL,
  gt_poses BLOB NOT NULL,
  predicted_poses BLOB NOT NULL,
  PRIMARY KEY(run_id, object_id, text));
CREATE TABLE IF NOT EXISTS trials(
  trial_id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  category TEXT NOT NULL,
  affordance TEXT NOT NULL,
  kind TEXT NOT NULL CHECK(kind IN ('grasp', 'function')),
  pose_index INTEGER NOT NULL,
  qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL, qw REAL NOT NULL,
  tx REAL NOT NULL, ty REAL NOT NULL, tz REAL NOT NULL,
  outcome TEXT NOT NULL,
  spawn_penetration_m REAL NOT NULL,
  opening_after_close_m REAL NOT NULL,
  object_translation_m REAL NOT NULL,
  object_rotation_rad REAL NOT NULL,
  sim_time_s REAL NOT NULL,
  wall_time_s REAL NOT NULL,
  steps INTEGER NOT NULL,
  UNIQUE(run_id, object_id, affordance, pose_index));
CREATE TABLE IF NOT EXISTS contacts(
  trial_id INTEGER NOT NULL REFERENCES trials(trial_id),
  phase TEXT NOT NULL CHECK(phase IN ('after_close', 'final')),
  seq INTEGER NOT NULL,
  pad INTEGER NOT NULL,
  px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL,
  nx REAL NOT NULL, ny REAL NOT NULL, nz REAL NOT NULL,
  impulse REAL NOT NULL,
  PRIMARY KEY(trial_id, phase, seq));
)SQL";

// Version 2: `affordbench crosscheck` results (a second engine's verdicts on stored trials).
constexpr const char* kCrosscheckSchema = R"SQL(
CREATE TABLE IF NOT EXISTS crosschecks(
  crosscheck_id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  engine TEXT NOT NULL,
  settings_json TEXT NOT NULL,
  protocol TEXT NOT NULL,
  bullet_source TEXT NOT NULL CHECK(bullet_source IN ('stored', 'rerun')),
  binary_version TEXT NOT NULL,
  created_utc TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS crosscheck_trials(
  crosscheck_id INTEGER NOT NULL REFERENCES crosschecks(crosscheck_id),
  seq INTEGER NOT NULL,
  object_id TEXT NOT NULL,
  category TEXT NOT NULL,
  affordance TEXT NOT NULL,
  pose_index INTEGER NOT NULL,
  qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL, qw REAL NOT NULL,
  tx REAL NOT NULL, ty REAL NOT NULL, tz REAL NOT NULL,
  bullet_outcome TEXT NOT NULL,
  bullet_object_translation_m REAL NOT NULL,
  bullet_object_rotation_rad REAL NOT NULL,
  bullet_opening_after_close_m REAL NOT NULL,
  mujoco_outcome TEXT NOT NULL,
  mujoco_spawn_penetration_m REAL NOT NULL,
  mujoco_opening_after_close_m REAL NOT NULL,
  mujoco_object_translation_m REAL NOT NULL,
  mujoco_object_rotation_rad REAL NOT NULL,
  mujoco_steps INTEGER NOT NULL,
  mujoco_wall_time_s REAL NOT NULL,
  mujoco_cpu_time_s REAL NOT NULL,
  PRIMARY KEY(crosscheck_id, seq));
)SQL";

// Version 4: replay digests (metrics/README.md §"Replay digests"), in tables of their own so
// that older tables and rows stay exactly as they were.
constexpr const char* kReplaySchema = R"SQL(
CREATE TABLE IF NOT EXISTS run_replay(
  run_id INTEGER PRIMARY KEY REFERENCES runs(run_id),
  gripper_hash TEXT NOT NULL,
  protocol_name TEXT NOT NULL,
  physics_version INTEGER NOT NULL,
  fingerprint_json TEXT NOT NULL,
  run_digest TEXT NOT NULL,
  performance_json TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS object_assets(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  asset_hash TEXT NOT NULL,
  PRIMARY KEY(run_id, object_id));
CREATE TABLE IF NOT EXISTS trial_digests(
  trial_id INTEGER PRIMARY KEY REFERENCES trials(trial_id),
  input_digest TEXT NOT NULL,
  output_digest TEXT NOT NULL);
)SQL";

// Version 5: the functional test of each trial (function-v1), in a table of its own. A trial
// without a row (older stores, or a run without function-v1) has the test off.
constexpr const char* kFunctionSchema = R"SQL(
CREATE TABLE IF NOT EXISTS trial_functions(
  trial_id INTEGER PRIMARY KEY REFERENCES trials(trial_id),
  function_test TEXT NOT NULL,
  functional_outcome TEXT NOT NULL
    CHECK(functional_outcome IN ('not_tested', 'pass', 'fail_dropped', 'fail_obstructed')),
  function_clearance_m REAL);
)SQL";

// Version 6: shards of a run (metrics/merge.h), in tables of their own. A store without a
// run_shard row is a whole run.
constexpr const char* kShardSchema = R"SQL(
CREATE TABLE IF NOT EXISTS run_shard(
  run_id INTEGER PRIMARY KEY REFERENCES runs(run_id),
  scheme TEXT NOT NULL CHECK(scheme IN ('static', 'mpi')),
  shard_index INTEGER NOT NULL,
  shard_count INTEGER NOT NULL,
  plan_objects INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS shard_objects(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  trials INTEGER NOT NULL,
  PRIMARY KEY(run_id, object_id));
)SQL";

// Version 7: pose selections (raw, evaluator). The keys of `trials` and `affordance_maps` gain
// the selection, so both tables are rebuilt (every old row copied unchanged, as `raw`); the
// run's selections and each object's detection time per selection get tables of their own.
constexpr const char* kSelectionTables = R"SQL(
CREATE TABLE IF NOT EXISTS run_selections(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  position INTEGER NOT NULL,
  selection TEXT NOT NULL,
  PRIMARY KEY(run_id, position));
CREATE TABLE IF NOT EXISTS object_detections(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  selection TEXT NOT NULL,
  detect_ms REAL NOT NULL,
  detect_cpu_ms REAL NOT NULL,
  PRIMARY KEY(run_id, object_id, selection));
)SQL";
// Run with foreign keys off (contacts, trial_digests and trial_functions keep referring to
// `trials` by trial_id, which the copy keeps), inside the upgrade's transaction.
constexpr const char* kSelectionRebuild = R"SQL(
CREATE TABLE trials_v7(
  trial_id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  category TEXT NOT NULL,
  affordance TEXT NOT NULL,
  kind TEXT NOT NULL CHECK(kind IN ('grasp', 'function')),
  pose_index INTEGER NOT NULL,
  qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL, qw REAL NOT NULL,
  tx REAL NOT NULL, ty REAL NOT NULL, tz REAL NOT NULL,
  outcome TEXT NOT NULL,
  spawn_penetration_m REAL NOT NULL,
  opening_after_close_m REAL NOT NULL,
  object_translation_m REAL NOT NULL,
  object_rotation_rad REAL NOT NULL,
  sim_time_s REAL NOT NULL,
  wall_time_s REAL NOT NULL,
  steps INTEGER NOT NULL,
  selection TEXT NOT NULL DEFAULT 'raw',
  UNIQUE(run_id, object_id, affordance, selection, pose_index));
INSERT INTO trials_v7(trial_id, run_id, object_id, category, affordance, kind, pose_index, qx, qy,
  qz, qw, tx, ty, tz, outcome, spawn_penetration_m, opening_after_close_m, object_translation_m,
  object_rotation_rad, sim_time_s, wall_time_s, steps, selection)
  SELECT trial_id, run_id, object_id, category, affordance, kind, pose_index, qx, qy, qz, qw, tx,
  ty, tz, outcome, spawn_penetration_m, opening_after_close_m, object_translation_m,
  object_rotation_rad, sim_time_s, wall_time_s, steps, 'raw' FROM trials;
DROP TABLE trials;
ALTER TABLE trials_v7 RENAME TO trials;
CREATE TABLE affordance_maps_v7(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  text TEXT NOT NULL,
  kind TEXT NOT NULL CHECK(kind IN ('grasp', 'function')),
  predicted BLOB NOT NULL,
  scores BLOB NOT NULL,
  gt_region BLOB NOT NULL,
  gt_grasp_region BLOB NOT NULL,
  gt_poses BLOB NOT NULL,
  predicted_poses BLOB NOT NULL,
  selection TEXT NOT NULL DEFAULT 'raw',
  pose_scores BLOB NOT NULL DEFAULT x'',
  pose_collides BLOB NOT NULL DEFAULT x'',
  candidates INTEGER NOT NULL DEFAULT 0,
  collision_dropped INTEGER NOT NULL DEFAULT 0,
  PRIMARY KEY(run_id, object_id, text, selection));
INSERT INTO affordance_maps_v7(run_id, object_id, text, kind, predicted, scores, gt_region,
  gt_grasp_region, gt_poses, predicted_poses, selection)
  SELECT run_id, object_id, text, kind, predicted, scores, gt_region, gt_grasp_region, gt_poses,
  predicted_poses, 'raw' FROM affordance_maps;
DROP TABLE affordance_maps;
ALTER TABLE affordance_maps_v7 RENAME TO affordance_maps;
)SQL";

// Version 8: partial views (a virtual depth camera's cloud instead of the full one): which run
// object is a view of which object, the camera, how much it saw, and the full labelled cloud
// its trials' contacts are judged against. Objects without a row were shown the full cloud.
constexpr const char* kViewSchema = R"SQL(
CREATE TABLE IF NOT EXISTS object_views(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  base_object_id TEXT NOT NULL,
  view TEXT NOT NULL,
  view_json TEXT NOT NULL,
  seen_points INTEGER NOT NULL,
  distinct_points INTEGER NOT NULL,
  render_ms REAL NOT NULL,
  n_gt_points INTEGER NOT NULL,
  gt_points BLOB NOT NULL,
  PRIMARY KEY(run_id, object_id));
CREATE TABLE IF NOT EXISTS object_view_labels(
  run_id INTEGER NOT NULL REFERENCES runs(run_id),
  object_id TEXT NOT NULL,
  text TEXT NOT NULL,
  gt_region BLOB NOT NULL,
  gt_grasp_region BLOB NOT NULL,
  PRIMARY KEY(run_id, object_id, text));
)SQL";

// A prepared statement with 1-based binds and 0-based column reads.
class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& path, const char* sql) : db_(db), path_(path) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK) {
      throw InputError(path_, "sql",
                       std::string("cannot prepare statement: ") + sqlite3_errmsg(db));
    }
  }
  ~Stmt() { sqlite3_finalize(stmt_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  Stmt& Bind(int i, const std::string& v) {
    Check(sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    return *this;
  }
  Stmt& Bind(int i, int64_t v) {
    Check(sqlite3_bind_int64(stmt_, i, v));
    return *this;
  }
  Stmt& Bind(int i, double v) {
    Check(sqlite3_bind_double(stmt_, i, v));
    return *this;
  }
  Stmt& BindNull(int i) {
    Check(sqlite3_bind_null(stmt_, i));
    return *this;
  }
  bool IsNull(int c) const { return sqlite3_column_type(stmt_, c) == SQLITE_NULL; }
  Stmt& BindBlob(int i, const void* data, size_t bytes) {
    // A zero-length blob must still be a blob, not NULL (the columns are NOT NULL).
    static const char kEmpty = 0;
    Check(sqlite3_bind_blob64(stmt_, i, bytes ? data : &kEmpty, bytes, SQLITE_TRANSIENT));
    return *this;
  }
  // True while rows come; false when done.
  bool Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw InputError(path_, "sql", sqlite3_errmsg(db_));
  }
  int StepRaw() { return sqlite3_step(stmt_); }
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  int64_t Int(int c) const { return sqlite3_column_int64(stmt_, c); }
  double Real(int c) const { return sqlite3_column_double(stmt_, c); }
  std::string Text(int c) const {
    const auto* p = sqlite3_column_text(stmt_, c);
    return p ? std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(stmt_, c)) : "";
  }
  template <typename T>
  std::vector<T> Blob(int c) const {
    const void* p = sqlite3_column_blob(stmt_, c);
    const size_t bytes = static_cast<size_t>(sqlite3_column_bytes(stmt_, c));
    std::vector<T> out(bytes / sizeof(T));
    if (p && !out.empty()) std::memcpy(out.data(), p, out.size() * sizeof(T));
    return out;
  }

 private:
  void Check(int rc) {
    if (rc != SQLITE_OK) throw InputError(path_, "sql", sqlite3_errmsg(db_));
  }
  sqlite3* db_;
  const std::string& path_;
  sqlite3_stmt* stmt_ = nullptr;
};

// BLOB encodings (native little-endian; README): points float32 x,y,z; masks uint8; scores
// float32; poses float64 [qx,qy,qz,qw,tx,ty,tz].
std::vector<float> FlattenPoints(const std::vector<Eigen::Vector3f>& points) {
  std::vector<float> flat;
  flat.reserve(points.size() * 3);
  for (const auto& p : points) flat.insert(flat.end(), {p.x(), p.y(), p.z()});
  return flat;
}
std::vector<double> FlattenPoses(const std::vector<Pose7>& poses) {
  std::vector<double> flat;
  flat.reserve(poses.size() * 7);
  for (const Pose7& p : poses) flat.insert(flat.end(), p.begin(), p.end());
  return flat;
}
std::vector<Pose7> UnflattenPoses(const std::vector<double>& flat) {
  std::vector<Pose7> poses(flat.size() / 7);
  for (size_t i = 0; i < poses.size(); ++i) {
    for (int j = 0; j < 7; ++j) poses[i][j] = flat[i * 7 + j];
  }
  return poses;
}

// RAII transaction: rolls back unless committed.
class Transaction {
 public:
  Transaction(sqlite3* db, const std::string& path) : db_(db), path_(path) {
    Exec("BEGIN IMMEDIATE");
  }
  ~Transaction() {
    if (!done_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }
  void Commit() {
    Exec("COMMIT");
    done_ = true;
  }

 private:
  void Exec(const char* sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string message = err ? err : "unknown error";
      sqlite3_free(err);
      throw InputError(path_, "transaction", message);
    }
  }
  sqlite3* db_;
  const std::string& path_;
  bool done_ = false;
};

// A points blob (x y z floats) whose row says it holds `n` points; `count_column` names that
// column in the error.
std::vector<Eigen::Vector3f> PointsFromBlob(const std::vector<float>& flat, int64_t n,
                                            const std::string& path, const std::string& field,
                                            const std::string& count_column) {
  if (static_cast<int64_t>(flat.size()) != 3 * n) {
    throw InputError(
        path, field,
        "blob holds " + std::to_string(flat.size()) + " floats; expected 3 x " + count_column);
  }
  std::vector<Eigen::Vector3f> points(flat.size() / 3);
  for (size_t i = 0; i < points.size(); ++i) {
    points[i] = Eigen::Vector3f(flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]);
  }
  return points;
}

}  // namespace

bool ResultsStore::IsBlank(const std::string& path) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX, nullptr) !=
      SQLITE_OK) {
    sqlite3_close(db);
    return false;
  }
  bool blank = false;
  try {
    Stmt version(db, path, "PRAGMA user_version");
    Stmt tables(db, path, "SELECT count(*) FROM sqlite_master");
    blank = version.Step() && version.Int(0) == 0 && tables.Step() && tables.Int(0) == 0;
  } catch (const InputError&) {
    blank = false;  // not SQLite at all: the normal open reports it
  }
  sqlite3_close(db);
  return blank;
}

ResultsStore::ResultsStore(const std::string& path, Mode mode)
    : path_(path), read_only_(mode == Mode::kReadOnly) {
  const int flags =
      read_only_ ? SQLITE_OPEN_READONLY : (SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  if (sqlite3_open_v2(path.c_str(), &db_, flags | SQLITE_OPEN_NOMUTEX, nullptr) != SQLITE_OK) {
    const std::string message = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw InputError(path, "", "cannot open results store: " + message);
  }
  try {
    sqlite3_busy_timeout(db_, 10000);
    int version = 0;
    int tables = 0;
    {
      Stmt s(db_, path_, "PRAGMA user_version");
      if (s.Step()) version = static_cast<int>(s.Int(0));
      Stmt t(db_, path_, "SELECT count(*) FROM sqlite_master WHERE type = 'table'");
      if (t.Step()) tables = static_cast<int>(t.Int(0));
    }
    if (version > kStoreSchemaVersion) {
      throw InputError(path, "schema_version",
                       "results store has schema version " + std::to_string(version) +
                           ", newer than this binary reads (" +
                           std::to_string(kStoreSchemaVersion) + "); use a newer affordbench");
    }
    if (version == 0 && tables > 0) {
      throw InputError(
          path, "", "is an SQLite file but not an AffordBench results store (no schema version)");
    }
    if (version == 0 && read_only_) {
      throw InputError(path, "", "is empty; expected an AffordBench results store");
    }
    has_object_checks_ = version >= 3;
    if (!read_only_) {
      Exec("PRAGMA journal_mode = WAL");
      // WAL + NORMAL: a committed trial survives a killed process; only a power loss may drop
      // the last commits (never leave a partial one).
      Exec("PRAGMA synchronous = NORMAL");
      if (version < kStoreSchemaVersion) {
        // A new store gets every table; an older store gains the tables of the later versions
        // (its rows are untouched, so it reads exactly as before; version 7 rebuilds `trials`
        // and `affordance_maps` with the selection in their keys, every old row as raw). Foreign
        // keys are off during the rebuild (SQLite cannot switch them inside a transaction).
        Exec("PRAGMA foreign_keys = OFF");
        Transaction tx(db_, path_);
        if (version == 0) Exec(kSchema);
        if (version < 2) Exec(kCrosscheckSchema);
        if (version < 3) Exec(kObjectChecksSchema);
        if (version < 4) Exec(kReplaySchema);
        if (version < 5) Exec(kFunctionSchema);
        if (version < 6) Exec(kShardSchema);
        if (version < 7) {
          Exec(kSelectionRebuild);
          Exec(kSelectionTables);
        }
        if (version < 8) Exec(kViewSchema);
        Exec(("PRAGMA user_version = " + std::to_string(kStoreSchemaVersion)).c_str());
        tx.Commit();
        version = kStoreSchemaVersion;
        has_object_checks_ = true;
      }
      Exec("PRAGMA foreign_keys = ON");
    }
    Stmt replay(db_, path_, "SELECT 1 FROM sqlite_master WHERE name = 'trial_digests'");
    has_replay_ = replay.Step();
    Stmt functions(db_, path_, "SELECT 1 FROM sqlite_master WHERE name = 'trial_functions'");
    has_functions_ = functions.Step();
    Stmt shards(db_, path_, "SELECT 1 FROM sqlite_master WHERE name = 'run_shard'");
    has_shards_ = shards.Step();
    has_selections_ = version >= 7;
    Stmt views(db_, path_, "SELECT 1 FROM sqlite_master WHERE name = 'object_views'");
    has_views_ = views.Step();
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

ResultsStore::~ResultsStore() {
  if (db_) sqlite3_close(db_);
}

void ResultsStore::Exec(const char* sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string message = err ? err : sqlite3_errmsg(db_);
    sqlite3_free(err);
    throw InputError(path_, "sql", message);
  }
}

int64_t ResultsStore::OpenRun(const RunInfo& info) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (info.name.empty()) throw InputError(path_, "runs.name", "a run needs a non-empty name");
  {
    Stmt s(db_, path_, "SELECT run_id, checkpoint_hash, protocol, seed FROM runs WHERE name = ?");
    s.Bind(1, info.name);
    if (s.Step()) {
      const int64_t id = s.Int(0);
      if (s.Text(1) != info.checkpoint_hash || s.Text(2) != info.protocol ||
          static_cast<uint64_t>(s.Int(3)) != info.seed) {
        throw InputError(
            path_, "runs." + info.name,
            "a run with this name exists with a different checkpoint, protocol or "
            "seed; resuming it would mix incomparable trials (choose another run name)");
      }
      if (RunSelectionsLocked(id) != info.selections) {
        throw InputError(path_, "runs." + info.name,
                         "a run with this name exists with other pose selections (" +
                             JoinSelections(RunSelectionsLocked(id)) + ", now " +
                             JoinSelections(info.selections) +
                             "); resuming it would mix runs (choose another run name)");
      }
      return id;
    }
  }
  if (info.selections.empty()) {
    throw InputError(path_, "runs." + info.name, "a run needs at least one pose selection");
  }
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Transaction tx(db_, path_);
  Stmt s(db_, path_,
         "INSERT INTO runs(name, scenario, scenario_hash, checkpoint_hash, protocol, seed, "
         "seeds_json, bullet_version, binary_version, schema_version, created_utc) VALUES "
         "(?,?,?,?,?,?,?,?,?,?, CASE WHEN ? = '' THEN strftime('%Y-%m-%dT%H:%M:%SZ', 'now') "
         "ELSE ? END)");
  s.Bind(1, info.name).Bind(2, info.scenario).Bind(3, info.scenario_hash);
  s.Bind(4, info.checkpoint_hash).Bind(5, info.protocol).Bind(6, static_cast<int64_t>(info.seed));
  s.Bind(7, info.seeds_json).Bind(8, info.bullet_version).Bind(9, info.binary_version);
  s.Bind(10, static_cast<int64_t>(kStoreSchemaVersion))
      .Bind(11, info.created_utc)
      .Bind(12, info.created_utc);
  s.Step();
  const int64_t id = sqlite3_last_insert_rowid(db_);
  Stmt sel(db_, path_, "INSERT INTO run_selections(run_id, position, selection) VALUES (?,?,?)");
  for (size_t i = 0; i < info.selections.size(); ++i) {
    sel.Reset();
    sel.Bind(1, id).Bind(2, static_cast<int64_t>(i)).Bind(3, info.selections[i]);
    sel.Step();
  }
  tx.Commit();
  return id;
}

std::vector<std::string> ResultsStore::RunSelectionsLocked(int64_t run_id) const {
  std::vector<std::string> out;
  if (has_selections_) {
    Stmt s(db_, path_, "SELECT selection FROM run_selections WHERE run_id = ? ORDER BY position");
    s.Bind(1, run_id);
    while (s.Step()) out.push_back(s.Text(0));
  }
  if (out.empty()) out.push_back(kSelectionRaw);  // a run stored before schema v7
  return out;
}

std::string JoinSelections(const std::vector<std::string>& selections) {
  std::string out;
  for (const std::string& s : selections) out += (out.empty() ? "" : ", ") + s;
  return out;
}

std::vector<StoredRun> ResultsStore::Runs() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, path_,
         "SELECT run_id, name, scenario, scenario_hash, checkpoint_hash, protocol, seed, "
         "seeds_json, bullet_version, binary_version, schema_version, created_utc, "
         "(SELECT count(*) FROM trials t WHERE t.run_id = runs.run_id) FROM runs ORDER BY run_id");
  std::vector<StoredRun> runs;
  while (s.Step()) {
    StoredRun r;
    r.id = s.Int(0);
    r.info.name = s.Text(1);
    r.info.scenario = s.Text(2);
    r.info.scenario_hash = s.Text(3);
    r.info.checkpoint_hash = s.Text(4);
    r.info.protocol = s.Text(5);
    r.info.seed = static_cast<uint64_t>(s.Int(6));
    r.info.seeds_json = s.Text(7);
    r.info.bullet_version = s.Text(8);
    r.info.binary_version = s.Text(9);
    r.schema_version = static_cast<int>(s.Int(10));
    r.info.created_utc = s.Text(11);
    r.trials = s.Int(12);
    runs.push_back(r);
  }
  for (StoredRun& r : runs) r.info.selections = RunSelectionsLocked(r.id);
  return runs;
}

StoredRun ResultsStore::FindRun(const std::string& name) const {
  const std::vector<StoredRun> runs = Runs();
  if (runs.empty()) throw InputError(path_, "runs", "the store holds no runs");
  if (name.empty()) return runs.back();
  std::string names;
  for (const StoredRun& r : runs) {
    if (r.info.name == name) return r;
    names += (names.empty() ? "" : ", ") + r.info.name;
  }
  throw InputError(path_, "runs", "no run named '" + name + "'; the store has: " + names);
}

void ResultsStore::PutObjectCloud(int64_t run_id, const ObjectCloudRecord& cloud) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::vector<float> flat = FlattenPoints(cloud.points);
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO objects(run_id, object_id, category, n_points, points) "
         "VALUES (?,?,?,?,?)");
  s.Bind(1, run_id).Bind(2, cloud.object_id).Bind(3, cloud.category);
  s.Bind(4, static_cast<int64_t>(cloud.points.size()));
  s.BindBlob(5, flat.data(), flat.size() * sizeof(float));
  s.Step();
}

void ResultsStore::PutAffordanceMap(int64_t run_id, const AffordanceMapRecord& m) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::vector<double> gt = FlattenPoses(m.gt_poses), pred = FlattenPoses(m.predicted_poses);
  if (!has_selections_) throw InputError(path_, "", "store was opened read-only");
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO affordance_maps(run_id, object_id, text, kind, predicted, scores, "
         "gt_region, gt_grasp_region, gt_poses, predicted_poses, selection, pose_scores, "
         "pose_collides, candidates, collision_dropped) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
  s.Bind(1, run_id)
      .Bind(2, m.object_id)
      .Bind(3, m.text)
      .Bind(4, std::string(AffordanceKindName(m.kind)));
  s.BindBlob(5, m.predicted.data(), m.predicted.size());
  s.BindBlob(6, m.scores.data(), m.scores.size() * sizeof(float));
  s.BindBlob(7, m.gt_region.data(), m.gt_region.size());
  s.BindBlob(8, m.gt_grasp_region.data(), m.gt_grasp_region.size());
  s.BindBlob(9, gt.data(), gt.size() * sizeof(double));
  s.BindBlob(10, pred.data(), pred.size() * sizeof(double));
  s.Bind(11, m.selection);
  s.BindBlob(12, m.pose_scores.data(), m.pose_scores.size() * sizeof(float));
  s.BindBlob(13, m.pose_collides.data(), m.pose_collides.size());
  s.Bind(14, m.candidates).Bind(15, m.collision_dropped);
  s.Step();
}

void ResultsStore::PutDetectionTime(int64_t run_id, const DetectionTimeRecord& d) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_ || !has_selections_) throw InputError(path_, "", "store was opened read-only");
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO object_detections(run_id, object_id, selection, detect_ms, "
         "detect_cpu_ms) VALUES (?,?,?,?,?)");
  s.Bind(1, run_id).Bind(2, d.object_id).Bind(3, d.selection).Bind(4, d.detect_ms);
  s.Bind(5, d.detect_cpu_ms);
  s.Step();
}

std::vector<DetectionTimeRecord> ResultsStore::LoadDetectionTimes(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<DetectionTimeRecord> out;
  if (!has_selections_) return out;  // a store older than v7, opened read-only
  Stmt s(db_, path_,
         "SELECT object_id, selection, detect_ms, detect_cpu_ms FROM object_detections WHERE "
         "run_id = ? ORDER BY object_id, selection");
  s.Bind(1, run_id);
  while (s.Step()) out.push_back({s.Text(0), s.Text(1), s.Real(2), s.Real(3)});
  return out;
}

void ResultsStore::PutObjectCheck(int64_t run_id, const ObjectCheckRecord& c) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  nlohmann::json notes = nlohmann::json::array();
  for (const ObjectNoteRecord& n : c.notes) {
    notes.push_back({{"level", n.level}, {"code", n.code}, {"message", n.message}});
  }
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO object_checks(run_id, object_id, source, scale, up, extent_m, "
         "mass_kg, mass_model, hulls, samples, tolerance_m, outside_share, buried_share, "
         "overhang_share, max_outside_m, max_buried_m, max_overhang_m, meets_goal, load_ms, "
         "notes) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
  s.Bind(1, run_id).Bind(2, c.object_id).Bind(3, c.source).Bind(4, c.scale).Bind(5, c.up);
  s.Bind(6, c.extent_m).Bind(7, c.mass_kg).Bind(8, c.mass_model);
  s.Bind(9, static_cast<int64_t>(c.hulls)).Bind(10, static_cast<int64_t>(c.samples));
  s.Bind(11, c.tolerance_m).Bind(12, c.outside_share).Bind(13, c.buried_share);
  s.Bind(14, c.overhang_share).Bind(15, c.max_outside_m).Bind(16, c.max_buried_m);
  s.Bind(17, c.max_overhang_m).Bind(18, static_cast<int64_t>(c.meets_goal)).Bind(19, c.load_ms);
  s.Bind(20, notes.dump());
  s.Step();
}

std::vector<ObjectCheckRecord> ResultsStore::LoadObjectChecks(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<ObjectCheckRecord> checks;
  if (!has_object_checks_) return checks;  // a version-1 or -2 store, opened read-only
  Stmt s(db_, path_,
         "SELECT object_id, source, scale, up, extent_m, mass_kg, mass_model, hulls, samples, "
         "tolerance_m, outside_share, buried_share, overhang_share, max_outside_m, "
         "max_buried_m, max_overhang_m, meets_goal, load_ms, notes FROM object_checks WHERE "
         "run_id = ? ORDER BY object_id");
  s.Bind(1, run_id);
  while (s.Step()) {
    ObjectCheckRecord c;
    c.object_id = s.Text(0);
    c.source = s.Text(1);
    c.scale = s.Real(2);
    c.up = s.Text(3);
    c.extent_m = s.Real(4);
    c.mass_kg = s.Real(5);
    c.mass_model = s.Text(6);
    c.hulls = static_cast<int>(s.Int(7));
    c.samples = static_cast<int>(s.Int(8));
    c.tolerance_m = s.Real(9);
    c.outside_share = s.Real(10);
    c.buried_share = s.Real(11);
    c.overhang_share = s.Real(12);
    c.max_outside_m = s.Real(13);
    c.max_buried_m = s.Real(14);
    c.max_overhang_m = s.Real(15);
    c.meets_goal = s.Int(16) != 0;
    c.load_ms = s.Real(17);
    const nlohmann::json notes = nlohmann::json::parse(s.Text(18), nullptr, false);
    if (!notes.is_array()) {
      throw InputError(path_, "object_checks." + c.object_id + ".notes",
                       "expected a JSON array of notes");
    }
    for (const auto& n : notes) {
      if (!n.is_object() || !n.contains("level") || !n.contains("message") ||
          !n["level"].is_string() || !n["message"].is_string()) {
        throw InputError(path_, "object_checks." + c.object_id + ".notes",
                         "expected notes with a level and a message");
      }
      c.notes.push_back({n["level"].get<std::string>(), n.value("code", std::string()),
                         n["message"].get<std::string>()});
    }
    checks.push_back(std::move(c));
  }
  return checks;
}

bool ResultsStore::InsertTrialLocked(const TrialRecord& t) {
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  {
    Stmt exists(db_, path_,
                "SELECT 1 FROM trials WHERE run_id = ? AND object_id = ? AND affordance = ? AND "
                "pose_index = ? AND selection = ?");
    exists.Bind(1, t.key.run_id).Bind(2, t.key.object_id).Bind(3, t.key.affordance);
    exists.Bind(4, static_cast<int64_t>(t.key.pose_index)).Bind(5, t.key.selection);
    if (exists.Step()) return false;
  }
  Stmt s(
      db_, path_,
      "INSERT INTO trials(run_id, object_id, category, affordance, kind, pose_index, qx, qy, qz, "
      "qw, tx, ty, tz, outcome, spawn_penetration_m, opening_after_close_m, "
      "object_translation_m, object_rotation_rad, sim_time_s, wall_time_s, steps, selection) "
      "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
  s.Bind(1, t.key.run_id).Bind(2, t.key.object_id).Bind(3, t.category).Bind(4, t.key.affordance);
  s.Bind(5, std::string(AffordanceKindName(t.kind)))
      .Bind(6, static_cast<int64_t>(t.key.pose_index));
  for (int i = 0; i < 7; ++i) s.Bind(7 + i, t.X_OG[i]);
  s.Bind(14, t.outcome).Bind(15, t.spawn_penetration_m).Bind(16, t.opening_after_close_m);
  s.Bind(17, t.object_translation_m).Bind(18, t.object_rotation_rad).Bind(19, t.sim_time_s);
  s.Bind(20, t.wall_time_s).Bind(21, t.steps).Bind(22, t.key.selection);
  s.Step();
  const int64_t trial_id = sqlite3_last_insert_rowid(db_);
  Stmt c(db_, path_,
         "INSERT INTO contacts(trial_id, phase, seq, pad, px, py, pz, nx, ny, nz, impulse) VALUES "
         "(?,?,?,?,?,?,?,?,?,?,?)");
  auto put = [&](const std::vector<ContactRecord>& contacts, const std::string& phase) {
    for (size_t i = 0; i < contacts.size(); ++i) {
      const ContactRecord& k = contacts[i];
      c.Reset();
      c.Bind(1, trial_id)
          .Bind(2, phase)
          .Bind(3, static_cast<int64_t>(i))
          .Bind(4, static_cast<int64_t>(k.pad));
      c.Bind(5, k.p_O.x()).Bind(6, k.p_O.y()).Bind(7, k.p_O.z());
      c.Bind(8, k.n_O.x()).Bind(9, k.n_O.y()).Bind(10, k.n_O.z()).Bind(11, k.impulse);
      c.Step();
    }
  };
  put(t.contacts_after_close, "after_close");
  put(t.contacts_final, "final");
  if (has_replay_) {
    Stmt d(db_, path_,
           "INSERT INTO trial_digests(trial_id, input_digest, output_digest) VALUES (?,?,?)");
    d.Bind(1, trial_id).Bind(2, t.input_digest);
    d.Bind(3, t.output_digest.empty() ? TrialOutputDigest(t) : t.output_digest);
    d.Step();
  }
  if (t.function_enabled()) {
    if (!has_functions_) {
      throw InputError(path_, "trial_functions",
                       "this store predates schema version 5 and was opened read-only");
    }
    Stmt f(db_, path_,
           "INSERT INTO trial_functions(trial_id, function_test, functional_outcome, "
           "function_clearance_m) VALUES (?,?,?,?)");
    f.Bind(1, trial_id).Bind(2, t.function_test).Bind(3, t.functional_outcome);
    if (std::isnan(t.function_clearance_m)) {
      f.BindNull(4);  // not measured
    } else {
      f.Bind(4, t.function_clearance_m);
    }
    f.Step();
  }
  return true;
}

bool ResultsStore::InsertTrial(const TrialRecord& trial) {
  std::lock_guard<std::mutex> lock(mutex_);
  Transaction tx(db_, path_);
  const bool inserted = InsertTrialLocked(trial);
  tx.Commit();
  return inserted;
}

std::set<TrialKey> ResultsStore::DoneTrialKeys(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, path_,
         has_selections_
             ? "SELECT object_id, affordance, pose_index, selection FROM trials WHERE run_id = ?"
             : "SELECT object_id, affordance, pose_index, 'raw' FROM trials WHERE run_id = ?");
  s.Bind(1, run_id);
  std::set<TrialKey> keys;
  while (s.Step()) {
    keys.insert(TrialKey{run_id, s.Text(0), s.Text(1), static_cast<int>(s.Int(2)), s.Text(3)});
  }
  return keys;
}

int64_t ResultsStore::TrialCount(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, path_, "SELECT count(*) FROM trials WHERE run_id = ?");
  s.Bind(1, run_id);
  return s.Step() ? s.Int(0) : 0;
}

std::vector<TrialRecord> ResultsStore::LoadTrials(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  // In key order (TrialKey::operator<); a store older than v7 has raw trials only.
  const std::string selection = has_selections_ ? "t.selection" : "'raw'";
  const std::string sql =
      has_replay_
          ? "SELECT t.trial_id, object_id, category, affordance, kind, pose_index, qx, qy, qz, "
            "qw, tx, ty, tz, outcome, spawn_penetration_m, opening_after_close_m, "
            "object_translation_m, object_rotation_rad, sim_time_s, wall_time_s, steps, "
            "coalesce(d.input_digest, ''), coalesce(d.output_digest, ''), " +
                selection +
                " FROM trials t LEFT JOIN trial_digests d ON d.trial_id = t.trial_id WHERE run_id "
                "= ? ORDER BY object_id, affordance, " +
                selection + ", pose_index"
          : "SELECT trial_id, object_id, category, affordance, kind, pose_index, qx, qy, qz, "
            "qw, tx, ty, tz, outcome, spawn_penetration_m, opening_after_close_m, "
            "object_translation_m, object_rotation_rad, sim_time_s, wall_time_s, steps, '', "
            "'', 'raw' FROM trials t WHERE run_id = ? ORDER BY object_id, affordance, pose_index";
  Stmt s(db_, path_, sql.c_str());
  s.Bind(1, run_id);
  std::vector<TrialRecord> trials;
  std::map<int64_t, size_t> by_id;
  while (s.Step()) {
    TrialRecord t;
    t.key = TrialKey{run_id, s.Text(1), s.Text(3), static_cast<int>(s.Int(5)), s.Text(23)};
    t.category = s.Text(2);
    t.kind = ParseAffordanceKind(s.Text(4), path_);
    for (int i = 0; i < 7; ++i) t.X_OG[i] = s.Real(6 + i);
    t.outcome = s.Text(13);
    t.spawn_penetration_m = s.Real(14);
    t.opening_after_close_m = s.Real(15);
    t.object_translation_m = s.Real(16);
    t.object_rotation_rad = s.Real(17);
    t.sim_time_s = s.Real(18);
    t.wall_time_s = s.Real(19);
    t.steps = s.Int(20);
    t.input_digest = s.Text(21);
    t.output_digest = s.Text(22);
    by_id[s.Int(0)] = trials.size();
    trials.push_back(std::move(t));
  }
  Stmt c(db_, path_,
         "SELECT c.trial_id, c.phase, c.pad, c.px, c.py, c.pz, c.nx, c.ny, c.nz, c.impulse FROM "
         "contacts c JOIN trials t ON t.trial_id = c.trial_id WHERE t.run_id = ? "
         "ORDER BY c.trial_id, c.phase, c.seq");
  c.Bind(1, run_id);
  while (c.Step()) {
    auto it = by_id.find(c.Int(0));
    if (it == by_id.end()) continue;
    ContactRecord k;
    k.pad = static_cast<int>(c.Int(2));
    k.p_O = Eigen::Vector3d(c.Real(3), c.Real(4), c.Real(5));
    k.n_O = Eigen::Vector3d(c.Real(6), c.Real(7), c.Real(8));
    k.impulse = c.Real(9);
    TrialRecord& t = trials[it->second];
    (c.Text(1) == "final" ? t.contacts_final : t.contacts_after_close).push_back(k);
  }
  if (has_functions_) {
    Stmt f(db_, path_,
           "SELECT f.trial_id, f.function_test, f.functional_outcome, f.function_clearance_m "
           "FROM trial_functions f JOIN trials t ON t.trial_id = f.trial_id WHERE t.run_id = ?");
    f.Bind(1, run_id);
    while (f.Step()) {
      auto it = by_id.find(f.Int(0));
      if (it == by_id.end()) continue;
      TrialRecord& t = trials[it->second];
      t.function_test = f.Text(1);
      t.functional_outcome = f.Text(2);
      t.function_clearance_m = f.IsNull(3) ? std::numeric_limits<double>::quiet_NaN() : f.Real(3);
    }
  }
  // A trial of an older store has no stored output digest: it is recomputed from the stored
  // columns (the same values, so the same digest); its input digest stays empty.
  for (TrialRecord& t : trials) {
    if (t.output_digest.empty()) t.output_digest = TrialOutputDigest(t);
  }
  return trials;
}

int64_t ResultsStore::InsertTrials(const std::vector<TrialRecord>& trials) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Transaction tx(db_, path_);
  int64_t inserted = 0;
  for (const TrialRecord& t : trials) inserted += InsertTrialLocked(t);
  tx.Commit();
  return inserted;
}

int64_t ResultsStore::CopyTrialsFrom(const std::string& from_path, int64_t from_run, int64_t run_id,
                                     const std::set<std::string>* only_objects) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  {
    Stmt attach(db_, path_, "ATTACH DATABASE ? AS shard");
    attach.Bind(1, from_path);
    attach.Step();
  }
  struct Detach {
    sqlite3* db;
    ~Detach() { sqlite3_exec(db, "DETACH DATABASE shard", nullptr, nullptr, nullptr); }
  } detach{db_};
  return CopyAttachedTrialsLocked(from_path, from_run, run_id, only_objects);
}

int64_t ResultsStore::CopyAttachedTrialsLocked(const std::string& from_path, int64_t from_run,
                                               int64_t run_id,
                                               const std::set<std::string>* only_objects) {
  bool shard_functions = false, shard_selections = false, only_run = false;
  {
    Stmt version(db_, path_, "PRAGMA shard.user_version");
    if (!version.Step() || version.Int(0) < 4) {
      throw InputError(from_path, "schema_version",
                       "copying trials needs schema version 4 or newer");
    }
    shard_selections = version.Int(0) >= 7;  // older shards hold raw trials only
    Stmt f(db_, path_, "SELECT 1 FROM shard.sqlite_master WHERE name = 'trial_functions'");
    shard_functions = f.Step();
    // A shard holds one run (the merge checks it): its rows need no join to be picked by run,
    // which saves a lookup per contact row (a fifth of the merge's time, bench/merge_bench).
    Stmt runs(db_, path_, "SELECT count(*) FROM shard.runs WHERE run_id != ?");
    runs.Bind(1, from_run);
    only_run = runs.Step() && runs.Int(0) == 0 && !only_objects;
  }
  struct DropFilter {
    sqlite3* db;
    bool on;
    ~DropFilter() {
      if (on) sqlite3_exec(db, "DROP TABLE IF EXISTS temp.copy_objects", nullptr, nullptr, nullptr);
    }
  } drop_filter{db_, only_objects != nullptr};
  if (only_objects) {
    Exec("DROP TABLE IF EXISTS temp.copy_objects");
    Exec("CREATE TEMP TABLE copy_objects(object_id TEXT PRIMARY KEY)");
    Stmt add(db_, path_, "INSERT INTO temp.copy_objects(object_id) VALUES (?)");
    for (const std::string& id : *only_objects) {
      add.Reset();
      add.Bind(1, id);
      add.Step();
    }
  }
  const std::string object_filter =
      only_objects ? " AND object_id IN (SELECT object_id FROM temp.copy_objects)" : "";
  Transaction tx(db_, path_);
  int64_t offset = 0;
  {
    Stmt max(db_, path_, "SELECT coalesce(max(trial_id), 0) FROM main.trials");
    if (max.Step()) offset = max.Int(0);
  }
  const std::string trials_sql =
      std::string(
          "INSERT INTO main.trials(trial_id, run_id, object_id, category, affordance, kind, "
          "pose_index, qx, qy, qz, qw, tx, ty, tz, outcome, spawn_penetration_m, "
          "opening_after_close_m, object_translation_m, object_rotation_rad, sim_time_s, "
          "wall_time_s, steps, selection) SELECT trial_id + ?1, ?2, object_id, category, "
          "affordance, kind, pose_index, qx, qy, qz, qw, tx, ty, tz, outcome, "
          "spawn_penetration_m, opening_after_close_m, object_translation_m, "
          "object_rotation_rad, sim_time_s, wall_time_s, steps, ") +
      (shard_selections ? "selection" : "'raw'") + " FROM shard.trials WHERE run_id = ?3" +
      object_filter;
  const char* kTrials = trials_sql.c_str();
  // The rows of the trials of run ?3 (alias x), by a join unless the shard holds that run only.
  const std::string of_run =
      only_run ? std::string(" WHERE ?3 = ?3 AND ?2 = ?2")
               : std::string(
                     " JOIN shard.trials t ON t.trial_id = x.trial_id WHERE t.run_id = ?3 "
                     "AND ?2 = ?2" +
                     (only_objects ? std::string(" AND t.object_id IN (SELECT object_id FROM "
                                                 "temp.copy_objects)")
                                   : std::string()));
  const std::string contacts_sql =
      "INSERT INTO main.contacts(trial_id, phase, seq, pad, px, py, pz, nx, ny, nz, impulse) "
      "SELECT x.trial_id + ?1, x.phase, x.seq, x.pad, x.px, x.py, x.pz, x.nx, x.ny, x.nz, "
      "x.impulse FROM shard.contacts x" +
      of_run;
  const std::string digests_sql =
      "INSERT INTO main.trial_digests(trial_id, input_digest, output_digest) SELECT x.trial_id "
      "+ ?1, x.input_digest, x.output_digest FROM shard.trial_digests x" +
      of_run;
  const std::string functions_sql =
      "INSERT INTO main.trial_functions(trial_id, function_test, functional_outcome, "
      "function_clearance_m) SELECT x.trial_id + ?1, x.function_test, x.functional_outcome, "
      "x.function_clearance_m FROM shard.trial_functions x" +
      of_run;
  const char* kContacts = contacts_sql.c_str();
  const char* kDigests = digests_sql.c_str();
  const char* kFunctions = functions_sql.c_str();
  int64_t copied = 0;
  for (const char* sql : {kTrials, kContacts, kDigests, kFunctions}) {
    if (sql == kFunctions && !shard_functions) continue;
    Stmt s(db_, path_, sql);
    s.Bind(1, offset).Bind(2, run_id).Bind(3, from_run);
    if (s.StepRaw() != SQLITE_DONE) {
      throw InputError(from_path, "trials",
                       std::string("cannot copy its trials: ") + sqlite3_errmsg(db_) +
                           " (a trial key stored twice?)");
    }
    if (sql == kTrials) copied = sqlite3_changes(db_);
  }
  tx.Commit();
  return copied;
}

int64_t ResultsStore::ImportObjects(const std::string& pack, int64_t run_id,
                                    const PackCheck& check) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  const std::string label = "object pack";
  Exec("ATTACH DATABASE ':memory:' AS shard");
  struct Detach {
    sqlite3* db;
    ~Detach() { sqlite3_exec(db, "DETACH DATABASE shard", nullptr, nullptr, nullptr); }
  } detach{db_};
  {
    auto* image = static_cast<unsigned char*>(sqlite3_malloc64(pack.size()));
    if (!image && !pack.empty()) throw InputError(label, "", "out of memory");
    std::copy(pack.begin(), pack.end(), image);
    if (sqlite3_deserialize(db_, "shard", image, static_cast<sqlite3_int64>(pack.size()),
                            static_cast<sqlite3_int64>(pack.size()),
                            SQLITE_DESERIALIZE_FREEONCLOSE) != SQLITE_OK) {
      throw InputError(label, "", std::string("not a store image: ") + sqlite3_errmsg(db_));
    }
  }
  int64_t from_run = 0, pack_version = 0;
  std::string run_name;
  {
    Stmt v(db_, path_, "PRAGMA shard.user_version");
    if (v.Step()) pack_version = v.Int(0);
    if (pack_version < 7 || pack_version > kStoreSchemaVersion) {
      throw InputError(label, "schema_version",
                       "an object pack of another store version (this binary: " +
                           std::to_string(kStoreSchemaVersion) + ")");
    }
    Stmt runs(db_, path_, "SELECT run_id, name FROM shard.runs");
    if (!runs.Step()) throw InputError(label, "runs", "an object pack holds exactly one run");
    from_run = runs.Int(0);
    run_name = runs.Text(1);
    if (runs.Step()) throw InputError(label, "runs", "an object pack holds exactly one run");
  }
  {
    std::map<std::string, int64_t> done;
    Stmt s(db_, path_, "SELECT object_id, trials FROM shard.shard_objects WHERE run_id = ?");
    s.Bind(1, from_run);
    while (s.Step()) done[s.Text(0)] = s.Int(1);
    if (check) check(run_name, done);  // may refuse it: nothing copied yet
  }
  // The objects' own rows, column by column as both schemas name them, run_id set to the
  // output's (the rows are the shard's as written: the same bytes the merge's Load/Put gives).
  auto columns = [&](const std::string& schema, const std::string& table) {
    std::vector<std::string> names;
    Stmt s(db_, path_, ("PRAGMA " + schema + ".table_info(" + table + ")").c_str());
    while (s.Step()) names.push_back(s.Text(1));
    return names;
  };
  // The statements depend only on the pack's schema version (this store's is the current one,
  // upgraded when opened for writing), so they are built once per process and version.
  static std::mutex cache_mutex;
  static std::map<std::pair<std::string, int64_t>, std::string> cache;  // (table, version) -> SQL
  auto insert_sql = [&](const std::string& table) {
    std::lock_guard<std::mutex> cache_lock(cache_mutex);
    const auto key = std::make_pair(table, pack_version);
    const auto found = cache.find(key);
    if (found != cache.end()) return found->second;
    const std::vector<std::string> ours = columns("main", table);
    const std::vector<std::string> theirs = columns("shard", table);
    std::string sql;  // empty: a table the pack or this store lacks
    if (!ours.empty() && !theirs.empty()) {
      const std::set<std::string> in_pack(theirs.begin(), theirs.end());
      std::string into, select;
      for (const std::string& c : ours) {
        if (c != "run_id" && !in_pack.count(c)) continue;  // the output's default
        into += (into.empty() ? "" : ", ") + c;
        select += (select.empty() ? "" : ", ") + (c == "run_id" ? std::string("?1") : c);
      }
      sql = "INSERT INTO main." + table + "(" + into + ") SELECT " + select + " FROM shard." +
            table + " WHERE run_id = ?2";
    }
    return cache[key] = sql;
  };
  {
    Transaction tx(db_, path_);
    for (const char* table : {"object_checks", "objects", "affordance_maps", "object_assets",
                              "object_detections", "object_views", "object_view_labels"}) {
      const std::string sql = insert_sql(table);
      if (sql.empty()) continue;
      Stmt s(db_, path_, sql.c_str());
      s.Bind(1, run_id).Bind(2, from_run);
      if (s.StepRaw() != SQLITE_DONE) {
        throw InputError(label, table,
                         std::string("cannot copy its rows: ") + sqlite3_errmsg(db_) +
                             " (an object stored twice?)");
      }
    }
    tx.Commit();
  }
  return CopyAttachedTrialsLocked(label, from_run, run_id, nullptr);
}

std::string ResultsStore::ExportObjects(int64_t run_id,
                                        const std::vector<std::string>& object_ids) const {
  std::lock_guard<std::mutex> lock(mutex_);
  Exec("ATTACH DATABASE ':memory:' AS pack");
  struct Detach {
    sqlite3* db;
    ~Detach() { sqlite3_exec(db, "DETACH DATABASE pack", nullptr, nullptr, nullptr); }
  } detach{db_};
  // This store's own schema (its tables as they are, so every column copies by position).
  std::vector<std::pair<std::string, std::string>> tables;  // name, CREATE TABLE text
  {
    Stmt s(db_, path_,
           "SELECT name, sql FROM main.sqlite_master WHERE type = 'table' AND sql IS NOT NULL "
           "AND name NOT LIKE 'sqlite_%' ORDER BY rowid");
    while (s.Step()) tables.emplace_back(s.Text(0), s.Text(1));
  }
  const std::string kCreate = "CREATE TABLE ";
  std::set<std::string> names;
  for (const auto& [name, sql] : tables) {
    if (sql.compare(0, kCreate.size(), kCreate) != 0) {
      throw InputError(path_, name, "unexpected table definition: " + sql);
    }
    Exec((kCreate + "pack." + sql.substr(kCreate.size())).c_str());
    names.insert(name);
  }
  {
    Stmt v(db_, path_, "PRAGMA main.user_version");
    const int64_t version = v.Step() ? v.Int(0) : 0;
    Exec(("PRAGMA pack.user_version = " + std::to_string(version)).c_str());
  }
  auto copy = [&](const std::string& sql, const std::string* object_id) {
    Stmt s(db_, path_, sql.c_str());
    s.Bind(1, run_id);
    if (object_id) s.Bind(2, *object_id);
    if (s.StepRaw() != SQLITE_DONE) {
      throw InputError(path_, "export", std::string("cannot pack objects: ") + sqlite3_errmsg(db_));
    }
  };
  for (const char* table : {"runs", "run_selections"}) {
    if (names.count(table)) {
      copy(std::string("INSERT INTO pack.") + table + " SELECT * FROM main." + table +
               " WHERE run_id = ?1",
           nullptr);
    }
  }
  for (const std::string& id : object_ids) {
    for (const char* table :
         {"object_checks", "objects", "affordance_maps", "trials", "object_assets", "shard_objects",
          "object_detections", "object_views", "object_view_labels"}) {
      if (!names.count(table)) continue;
      copy(std::string("INSERT INTO pack.") + table + " SELECT * FROM main." + table +
               " WHERE run_id = ?1 AND object_id = ?2",
           &id);
    }
    for (const char* table : {"contacts", "trial_digests", "trial_functions"}) {
      if (!names.count(table)) continue;
      copy(std::string("INSERT INTO pack.") + table + " SELECT x.* FROM main." + table +
               " x JOIN main.trials t ON t.trial_id = x.trial_id WHERE t.run_id = ?1 AND "
               "t.object_id = ?2",
           &id);
    }
  }
  sqlite3_int64 bytes = 0;
  unsigned char* image = sqlite3_serialize(db_, "pack", &bytes, 0);
  if (!image) throw InputError(path_, "export", "cannot serialize the packed objects");
  std::string blob(reinterpret_cast<const char*>(image), static_cast<size_t>(bytes));
  sqlite3_free(image);
  return blob;
}

ResultsStore::ResultsStore(sqlite3* db, std::string path)
    : path_(std::move(path)), db_(db), read_only_(true) {}

std::unique_ptr<ResultsStore> ResultsStore::FromImage(const std::string& image) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(":memory:", &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX, nullptr) !=
      SQLITE_OK) {
    sqlite3_close(db);
    throw InputError("object pack", "", "cannot open an in-memory database");
  }
  std::unique_ptr<ResultsStore> store(new ResultsStore(db, "object pack"));
  auto* bytes = static_cast<unsigned char*>(sqlite3_malloc64(image.size()));
  if (!bytes && !image.empty()) throw InputError(store->path_, "", "out of memory");
  std::copy(image.begin(), image.end(), bytes);
  if (sqlite3_deserialize(store->db_, "main", bytes, static_cast<sqlite3_int64>(image.size()),
                          static_cast<sqlite3_int64>(image.size()),
                          SQLITE_DESERIALIZE_FREEONCLOSE | SQLITE_DESERIALIZE_READONLY) !=
      SQLITE_OK) {
    throw InputError(store->path_, "",
                     std::string("not a store image: ") + sqlite3_errmsg(store->db_));
  }
  Stmt v(store->db_, store->path_, "PRAGMA user_version");
  if (!v.Step() || v.Int(0) != kStoreSchemaVersion) {
    throw InputError(store->path_, "schema_version",
                     "an object pack of another store version (this binary: " +
                         std::to_string(kStoreSchemaVersion) + ")");
  }
  // This version's tables, all of them (ExportObjects copies every table of a current store).
  store->has_object_checks_ = store->has_replay_ = store->has_functions_ = true;
  store->has_shards_ = store->has_selections_ = store->has_views_ = true;
  return store;
}

void ResultsStore::UpdateRunRow(int64_t run_id, const RunInfo& info) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Stmt s(db_, path_,
         "UPDATE runs SET name = ?, scenario = ?, scenario_hash = ?, checkpoint_hash = ?, "
         "protocol = ?, seed = ?, seeds_json = ?, bullet_version = ?, binary_version = ?, "
         "created_utc = ? WHERE run_id = ?");
  s.Bind(1, info.name).Bind(2, info.scenario).Bind(3, info.scenario_hash);
  s.Bind(4, info.checkpoint_hash).Bind(5, info.protocol).Bind(6, static_cast<int64_t>(info.seed));
  s.Bind(7, info.seeds_json).Bind(8, info.bullet_version).Bind(9, info.binary_version);
  s.Bind(10, info.created_utc).Bind(11, run_id);
  s.Step();
}

std::vector<TrialRecord> ResultsStore::LoadTrialDigests(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<TrialRecord> trials;
  if (!has_replay_) throw InputError(path_, "trial_digests", "the store predates schema version 4");
  Stmt s(db_, path_,
         has_selections_
             ? "SELECT t.object_id, t.affordance, t.pose_index, d.input_digest, d.output_digest, "
               "t.selection FROM trials t JOIN trial_digests d ON d.trial_id = t.trial_id WHERE "
               "t.run_id = ? ORDER BY t.object_id, t.affordance, t.selection, t.pose_index"
             : "SELECT t.object_id, t.affordance, t.pose_index, d.input_digest, d.output_digest, "
               "'raw' FROM trials t JOIN trial_digests d ON d.trial_id = t.trial_id WHERE "
               "t.run_id = ? ORDER BY t.object_id, t.affordance, t.pose_index");
  s.Bind(1, run_id);
  while (s.Step()) {
    TrialRecord t;
    t.key = {run_id, s.Text(0), s.Text(1), static_cast<int>(s.Int(2)), s.Text(5)};
    t.input_digest = s.Text(3);
    t.output_digest = s.Text(4);
    trials.push_back(std::move(t));
  }
  return trials;
}

void ResultsStore::SetBulkLoad(bool on) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  // Bulk: also no CHECK constraints evaluated again (the rows come from stores that checked
  // them when they were written): a sixth of the merge's time (bench/merge_bench).
  if (on) {
    Exec("PRAGMA journal_mode = OFF");
    Exec("PRAGMA synchronous = OFF");
    Exec("PRAGMA ignore_check_constraints = ON");
  } else {
    Exec("PRAGMA ignore_check_constraints = OFF");
    Exec("PRAGMA journal_mode = WAL");
    Exec("PRAGMA synchronous = NORMAL");
  }
}

void ResultsStore::PutRunShard(int64_t run_id, const ShardInfo& shard) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO run_shard(run_id, scheme, shard_index, shard_count, "
         "plan_objects) VALUES (?,?,?,?,?)");
  s.Bind(1, run_id).Bind(2, shard.scheme).Bind(3, static_cast<int64_t>(shard.index));
  s.Bind(4, static_cast<int64_t>(shard.count)).Bind(5, shard.plan_objects);
  s.Step();
}

std::optional<ShardInfo> ResultsStore::LoadRunShard(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!has_shards_) return std::nullopt;
  Stmt s(db_, path_,
         "SELECT scheme, shard_index, shard_count, plan_objects FROM run_shard WHERE run_id = ?");
  s.Bind(1, run_id);
  if (!s.Step()) return std::nullopt;
  ShardInfo shard;
  shard.scheme = s.Text(0);
  shard.index = static_cast<int>(s.Int(1));
  shard.count = static_cast<int>(s.Int(2));
  shard.plan_objects = s.Int(3);
  return shard;
}

void ResultsStore::PutShardObjectDone(int64_t run_id, const std::string& object_id,
                                      int64_t trials) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO shard_objects(run_id, object_id, trials) VALUES (?,?,?)");
  s.Bind(1, run_id).Bind(2, object_id).Bind(3, trials);
  s.Step();
}

std::map<std::string, int64_t> ResultsStore::LoadShardObjectsDone(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<std::string, int64_t> done;
  if (!has_shards_) return done;
  Stmt s(db_, path_, "SELECT object_id, trials FROM shard_objects WHERE run_id = ?");
  s.Bind(1, run_id);
  while (s.Step()) done[s.Text(0)] = s.Int(1);
  return done;
}

void ResultsStore::PutRunReplay(int64_t run_id, const RunReplayInfo& info) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO run_replay(run_id, gripper_hash, protocol_name, physics_version, "
         "fingerprint_json, run_digest, performance_json) VALUES (?,?,?,?,?,?,?)");
  s.Bind(1, run_id).Bind(2, info.gripper_hash).Bind(3, info.protocol_name);
  s.Bind(4, static_cast<int64_t>(info.physics_version)).Bind(5, info.fingerprint_json);
  s.Bind(6, info.run_digest).Bind(7, info.performance_json);
  s.Step();
}

std::optional<RunReplayInfo> ResultsStore::LoadRunReplay(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!has_replay_) return std::nullopt;
  Stmt s(db_, path_,
         "SELECT gripper_hash, protocol_name, physics_version, fingerprint_json, run_digest, "
         "performance_json FROM run_replay WHERE run_id = ?");
  s.Bind(1, run_id);
  if (!s.Step()) return std::nullopt;
  RunReplayInfo info;
  info.gripper_hash = s.Text(0);
  info.protocol_name = s.Text(1);
  info.physics_version = static_cast<int>(s.Int(2));
  info.fingerprint_json = s.Text(3);
  info.run_digest = s.Text(4);
  info.performance_json = s.Text(5);
  return info;
}

void ResultsStore::PutObjectView(int64_t run_id, const ObjectViewRecord& v) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  for (const ViewLabelsRecord& l : v.gt_labels) {
    if (l.region.size() != v.gt_points.size() || l.grasp_region.size() != v.gt_points.size()) {
      throw InputError(path_, "object_view_labels." + v.object_id + "." + l.text,
                       "labels must have one value per ground-truth point");
    }
  }
  Transaction tx(db_, path_);
  const std::vector<float> flat = FlattenPoints(v.gt_points);
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO object_views(run_id, object_id, base_object_id, view, "
         "view_json, seen_points, distinct_points, render_ms, n_gt_points, gt_points) VALUES "
         "(?,?,?,?,?,?,?,?,?,?)");
  s.Bind(1, run_id).Bind(2, v.object_id).Bind(3, v.base_object_id).Bind(4, v.view);
  s.Bind(5, v.view_json).Bind(6, v.seen_points).Bind(7, v.distinct_points).Bind(8, v.render_ms);
  s.Bind(9, static_cast<int64_t>(v.gt_points.size()));
  s.BindBlob(10, flat.data(), flat.size() * sizeof(float));
  s.Step();
  Stmt d(db_, path_, "DELETE FROM object_view_labels WHERE run_id = ? AND object_id = ?");
  d.Bind(1, run_id).Bind(2, v.object_id);
  d.Step();
  Stmt l(db_, path_,
         "INSERT INTO object_view_labels(run_id, object_id, text, gt_region, gt_grasp_region) "
         "VALUES (?,?,?,?,?)");
  for (const ViewLabelsRecord& label : v.gt_labels) {
    l.Reset();
    l.Bind(1, run_id).Bind(2, v.object_id).Bind(3, label.text);
    l.BindBlob(4, label.region.data(), label.region.size());
    l.BindBlob(5, label.grasp_region.data(), label.grasp_region.size());
    l.Step();
  }
  tx.Commit();
}

std::vector<ObjectViewRecord> ResultsStore::LoadObjectViews(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<ObjectViewRecord> views;
  if (!has_views_) return views;  // an older store opened read-only
  Stmt s(db_, path_,
         "SELECT object_id, base_object_id, view, view_json, seen_points, distinct_points, "
         "render_ms, n_gt_points, gt_points FROM object_views WHERE run_id = ? ORDER BY "
         "object_id");
  s.Bind(1, run_id);
  Stmt l(db_, path_,
         "SELECT text, gt_region, gt_grasp_region FROM object_view_labels WHERE run_id = ? AND "
         "object_id = ? ORDER BY text");
  while (s.Step()) {
    ObjectViewRecord v;
    v.object_id = s.Text(0);
    v.base_object_id = s.Text(1);
    v.view = s.Text(2);
    v.view_json = s.Text(3);
    v.seen_points = s.Int(4);
    v.distinct_points = s.Int(5);
    v.render_ms = s.Real(6);
    v.gt_points = PointsFromBlob(s.Blob<float>(8), s.Int(7), path_,
                                 "object_views." + v.object_id + ".gt_points", "n_gt_points");
    l.Reset();
    l.Bind(1, run_id).Bind(2, v.object_id);
    while (l.Step()) {
      ViewLabelsRecord label{l.Text(0), l.Blob<uint8_t>(1), l.Blob<uint8_t>(2)};
      if (label.region.size() != v.gt_points.size() ||
          label.grasp_region.size() != v.gt_points.size()) {
        throw InputError(path_, "object_view_labels." + v.object_id + "." + label.text,
                         "labels must have one value per ground-truth point");
      }
      v.gt_labels.push_back(std::move(label));
    }
    views.push_back(std::move(v));
  }
  return views;
}

void ResultsStore::PutObjectAssetHash(int64_t run_id, const std::string& object_id,
                                      const std::string& asset_hash) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Stmt s(db_, path_,
         "INSERT OR REPLACE INTO object_assets(run_id, object_id, asset_hash) VALUES (?,?,?)");
  s.Bind(1, run_id).Bind(2, object_id).Bind(3, asset_hash);
  s.Step();
}

std::map<std::string, std::string> ResultsStore::LoadObjectAssetHashes(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<std::string, std::string> hashes;
  if (!has_replay_) return hashes;
  Stmt s(db_, path_, "SELECT object_id, asset_hash FROM object_assets WHERE run_id = ?");
  s.Bind(1, run_id);
  while (s.Step()) hashes[s.Text(0)] = s.Text(1);
  return hashes;
}

std::vector<ObjectCloudRecord> ResultsStore::LoadObjectClouds(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, path_,
         "SELECT object_id, category, n_points, points FROM objects WHERE run_id = ? ORDER BY "
         "object_id");
  s.Bind(1, run_id);
  std::vector<ObjectCloudRecord> clouds;
  while (s.Step()) {
    ObjectCloudRecord r;
    r.object_id = s.Text(0);
    r.category = s.Text(1);
    r.points = PointsFromBlob(s.Blob<float>(3), s.Int(2), path_,
                              "objects." + r.object_id + ".points", "n_points");
    clouds.push_back(std::move(r));
  }
  return clouds;
}

std::vector<AffordanceMapRecord> ResultsStore::LoadAffordanceMaps(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, path_,
         has_selections_
             ? "SELECT object_id, text, kind, predicted, scores, gt_region, gt_grasp_region, "
               "gt_poses, predicted_poses, selection, pose_scores, pose_collides, candidates, "
               "collision_dropped FROM affordance_maps WHERE run_id = ? ORDER BY object_id, text, "
               "selection"
             : "SELECT object_id, text, kind, predicted, scores, gt_region, gt_grasp_region, "
               "gt_poses, predicted_poses, 'raw', x'', x'', 0, 0 FROM affordance_maps WHERE "
               "run_id = ? ORDER BY object_id, text");
  s.Bind(1, run_id);
  std::vector<AffordanceMapRecord> maps;
  while (s.Step()) {
    AffordanceMapRecord m;
    m.object_id = s.Text(0);
    m.text = s.Text(1);
    m.kind = ParseAffordanceKind(s.Text(2), path_);
    m.predicted = s.Blob<uint8_t>(3);
    m.scores = s.Blob<float>(4);
    m.gt_region = s.Blob<uint8_t>(5);
    m.gt_grasp_region = s.Blob<uint8_t>(6);
    m.gt_poses = UnflattenPoses(s.Blob<double>(7));
    m.predicted_poses = UnflattenPoses(s.Blob<double>(8));
    m.selection = s.Text(9);
    m.pose_scores = s.Blob<float>(10);
    m.pose_collides = s.Blob<uint8_t>(11);
    m.candidates = s.Int(12);
    m.collision_dropped = s.Int(13);
    maps.push_back(std::move(m));
  }
  return maps;
}

int64_t ResultsStore::InsertCrosscheck(int64_t run_id, const CrosscheckInfo& info,
                                       const std::vector<CrosscheckTrialRecord>& trials) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (read_only_) throw InputError(path_, "", "store was opened read-only");
  Transaction tx(db_, path_);
  Stmt run(db_, path_,
           "INSERT INTO crosschecks(run_id, engine, settings_json, protocol, bullet_source, "
           "binary_version, created_utc) VALUES (?,?,?,?,?,?, CASE WHEN ? = '' THEN "
           "strftime('%Y-%m-%dT%H:%M:%SZ', 'now') ELSE ? END)");
  run.Bind(1, run_id).Bind(2, info.engine).Bind(3, info.settings_json).Bind(4, info.protocol);
  run.Bind(5, info.bullet_source).Bind(6, info.binary_version);
  run.Bind(7, info.created_utc).Bind(8, info.created_utc);
  run.Step();
  const int64_t id = sqlite3_last_insert_rowid(db_);
  Stmt s(db_, path_,
         "INSERT INTO crosscheck_trials(crosscheck_id, seq, object_id, category, affordance, "
         "pose_index, qx, qy, qz, qw, tx, ty, tz, bullet_outcome, bullet_object_translation_m, "
         "bullet_object_rotation_rad, bullet_opening_after_close_m, mujoco_outcome, "
         "mujoco_spawn_penetration_m, mujoco_opening_after_close_m, mujoco_object_translation_m, "
         "mujoco_object_rotation_rad, mujoco_steps, mujoco_wall_time_s, mujoco_cpu_time_s) "
         "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
  for (size_t i = 0; i < trials.size(); ++i) {
    const CrosscheckTrialRecord& t = trials[i];
    s.Reset();
    s.Bind(1, id).Bind(2, static_cast<int64_t>(i)).Bind(3, t.object_id).Bind(4, t.category);
    s.Bind(5, t.affordance).Bind(6, static_cast<int64_t>(t.pose_index));
    for (int k = 0; k < 7; ++k) s.Bind(7 + k, t.X_OG[k]);
    s.Bind(14, t.bullet_outcome).Bind(15, t.bullet_object_translation_m);
    s.Bind(16, t.bullet_object_rotation_rad).Bind(17, t.bullet_opening_after_close_m);
    s.Bind(18, t.mujoco_outcome).Bind(19, t.mujoco_spawn_penetration_m);
    s.Bind(20, t.mujoco_opening_after_close_m).Bind(21, t.mujoco_object_translation_m);
    s.Bind(22, t.mujoco_object_rotation_rad).Bind(23, t.mujoco_steps);
    s.Bind(24, t.mujoco_wall_time_s).Bind(25, t.mujoco_cpu_time_s);
    s.Step();
  }
  tx.Commit();
  return id;
}

std::vector<StoredCrosscheck> ResultsStore::LoadCrosschecks(int64_t run_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<StoredCrosscheck> out;
  {
    Stmt exists(db_, path_, "SELECT 1 FROM sqlite_master WHERE name = 'crosschecks'");
    if (!exists.Step()) return out;  // a version-1 store opened read-only
  }
  Stmt runs(db_, path_,
            "SELECT crosscheck_id, engine, settings_json, protocol, bullet_source, "
            "binary_version, created_utc FROM crosschecks WHERE run_id = ? ORDER BY "
            "crosscheck_id");
  runs.Bind(1, run_id);
  while (runs.Step()) {
    StoredCrosscheck c;
    c.id = runs.Int(0);
    c.run_id = run_id;
    c.info = {runs.Text(1), runs.Text(2), runs.Text(3), runs.Text(4), runs.Text(5), runs.Text(6)};
    out.push_back(c);
  }
  Stmt s(db_, path_,
         "SELECT object_id, category, affordance, pose_index, qx, qy, qz, qw, tx, ty, tz, "
         "bullet_outcome, bullet_object_translation_m, bullet_object_rotation_rad, "
         "bullet_opening_after_close_m, mujoco_outcome, mujoco_spawn_penetration_m, "
         "mujoco_opening_after_close_m, mujoco_object_translation_m, mujoco_object_rotation_rad, "
         "mujoco_steps, mujoco_wall_time_s, mujoco_cpu_time_s FROM crosscheck_trials WHERE "
         "crosscheck_id = ? ORDER BY seq");
  for (StoredCrosscheck& c : out) {
    s.Reset();
    s.Bind(1, c.id);
    while (s.Step()) {
      CrosscheckTrialRecord t;
      t.object_id = s.Text(0);
      t.category = s.Text(1);
      t.affordance = s.Text(2);
      t.pose_index = static_cast<int>(s.Int(3));
      for (int k = 0; k < 7; ++k) t.X_OG[k] = s.Real(4 + k);
      t.bullet_outcome = s.Text(11);
      t.bullet_object_translation_m = s.Real(12);
      t.bullet_object_rotation_rad = s.Real(13);
      t.bullet_opening_after_close_m = s.Real(14);
      t.mujoco_outcome = s.Text(15);
      t.mujoco_spawn_penetration_m = s.Real(16);
      t.mujoco_opening_after_close_m = s.Real(17);
      t.mujoco_object_translation_m = s.Real(18);
      t.mujoco_object_rotation_rad = s.Real(19);
      t.mujoco_steps = s.Int(20);
      t.mujoco_wall_time_s = s.Real(21);
      t.mujoco_cpu_time_s = s.Real(22);
      c.trials.push_back(t);
    }
  }
  return out;
}

}  // namespace affordbench::metrics
