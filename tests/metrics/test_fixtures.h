// Small fixtures for the metrics tests: a temp folder and a synthetic run.
#pragma once

#include <sqlite3.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "affordbench/metrics/records.h"

namespace affordbench::metrics::testing {

// PRAGMA user_version of an SQLite file (the store's schema version), read without the store.
inline int UserVersion(const std::string& path) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &s, nullptr);
  sqlite3_step(s);
  const int version = sqlite3_column_int(s, 0);
  sqlite3_finalize(s);
  sqlite3_close(db);
  return version;
}

// A fresh folder under $TMPDIR, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "affordbench_metrics_XXXXXX").string();
    path_ = mkdtemp(pattern.data());
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

inline RunInfo TestRun(const std::string& name = "run-a") {
  RunInfo r;
  r.name = name;
  r.scenario = "scenarios/test.yaml";
  r.scenario_hash = "abc123";
  r.checkpoint_hash = "ckpt-1";
  r.protocol = "{\"name\":\"shake-v1\"}";
  r.seed = 7;
  r.bullet_version = "3.24";
  r.binary_version = "0.1.0";
  return r;
}

// Trial `i` of (object, text) with i % 3 + 1 contacts per phase, so a half-written trial
// would be visible as a wrong contact count.
inline TrialRecord TestTrial(int64_t run_id, const std::string& object, const std::string& text,
                             int i) {
  TrialRecord t;
  t.key = {run_id, object, text, i};
  t.category = "mug";
  t.X_OG = {0, 0, 0, 1, 0.01 * i, 0, 0.1};
  t.outcome = i % 2 == 0 ? kOutcomeSuccess : kOutcomeSlipped;
  for (int k = 0; k < i % 3 + 1; ++k) {
    ContactRecord c;
    c.pad = k % 2;
    c.p_O = Eigen::Vector3d(0.001 * k, 0.002, 0.003);
    c.n_O = Eigen::Vector3d(1, 0, 0);
    c.impulse = 0.5 + k;
    t.contacts_after_close.push_back(c);
    t.contacts_final.push_back(c);
  }
  t.sim_time_s = 2.5;
  t.wall_time_s = 0.01 * i;
  t.steps = 600;
  return t;
}

}  // namespace affordbench::metrics::testing
