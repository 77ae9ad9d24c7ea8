// The regression benchmark's comparison (`affordbench bench`): what a run is, as its baseline
// file keeps it (BenchFacts), and the verdict of a run against a baseline. Order of the checks
// (metrics/README.md §"The regression benchmark"):
//   1. versions: protocol name, physics version and whether function-v1 ran must be equal
//      (else InputError: refused);
//   2. replay: the run digests; equal = bit-identical, else the first differing trials/maps;
//   3. structure: the (object, query) pairs and each pair's trial count must be equal;
//   4. quality, two-sided: Fisher's exact test per affordance on success, on consistent
//      success and (function-v1 runs) on functional success, Holm across all of them; map IoU
//      within a tolerance either way;
//   5. speed: trial and detection cost in calibration units (ratios) within a tolerance.
// Which of 2 and 4 decides depends on the machines: equal fingerprints and models expect
// bit-identical replay; otherwise the statistical checks apply.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace affordbench::metrics {

inline constexpr const char* kBaselineFormat = "affordbench-bench-baseline";
// 1: rates and Wilson intervals only (refused); 2: replay digests (read: function-v1 off);
// 3: whether function-v1 ran, and each affordance's functional success; 4: the pose selections
// (per affordance row, map and trial; versions 2 and 3 read as raw only).
inline constexpr int kBaselineVersion = 4;

struct BenchTrial {
  std::string object;
  std::string query;
  int pose_index = 0;
  std::string pose_digest;    // the pose's bits (what the engine gave the physics)
  std::string input_digest;   // pose + object asset + gripper + protocol
  std::string output_digest;  // every deterministic output
  std::string outcome;
  std::string selection = "raw";  // whose poses (the trial key's)
};

struct BenchMap {
  std::string object;
  std::string text;
  std::string digest;  // MapDigest
  std::string selection = "raw";
};

struct BenchAffordance {
  std::string text;
  std::string kind;
  int64_t trials = 0;
  int64_t successes = 0;
  int64_t consistent = 0;
  int64_t function_tested = 0;    // function-v1: trials with a functional test (0: off / no test)
  int64_t functional = 0;         // ... whose functional verdict is pass
  std::optional<double> map_iou;  // pooled foreground IoU; nullopt without ground truth
  std::string selection = "raw";  // rates of this selection's trials (one row per selection)
};

// Speed in calibration units (runner.h); 0 = not measured.
struct BenchPerformance {
  int64_t trials_measured = 0;
  double trials_per_s = 0;
  double detect_ms = 0;
  double bullet_calibration_ms = 0;
  double matmul_calibration_ms = 0;
  double trial_cost_ratio = 0;
  double trial_cpu_cost_ratio = 0;
  double detect_cost_ratio = 0;
  double detect_cpu_cost_ratio = 0;
};

struct BenchFacts {
  std::string scenario;  // run name
  std::string protocol_name;
  int physics_version = 0;
  bool function_v1 = false;                       // the run's protocol enabled the functional test
  std::vector<std::string> selections = {"raw"};  // the run's pose selections, in its order
  std::string protocol_digest;                    // of the protocol text (every parameter)
  std::string model_hash;                         // checkpoint
  std::string gripper_hash;
  std::map<std::string, std::string> fingerprint;  // machine and libraries
  std::string run_digest;
  std::map<std::string, std::string> object_assets;  // object id -> asset hash
  std::vector<BenchMap> maps;                        // (object, text) order
  std::vector<BenchTrial> trials;                    // key order
  std::vector<BenchAffordance> affordances;          // text order
  BenchPerformance performance;
};

// The facts of run `run_name` of a schema-v3 store. Every digest is recomputed from the stored
// values and checked against the stored one: a store whose values were edited after the run
// (or a damaged one) throws InputError naming the trial. A run of an older store (no replay
// tables) throws InputError: it cannot be benched (rerun it).
BenchFacts LoadBenchFacts(const std::string& store_path, const std::string& run_name);

// The baseline file (JSON; metrics/README.md). FromJson throws InputError naming `file` and the
// field on a malformed file, another format or version.
std::string BenchFactsToJson(const BenchFacts& facts);
BenchFacts BenchFactsFromJson(const std::string& text, const std::string& file);

// Throws InputError (naming `file`) if a run of `protocol_name` / `physics_version` /
// `function_v1` cannot be compared with the baseline's: verdicts of different protocol or
// physics versions differ by construction, and a run with the functional test has a rate the
// other lacks.
// Also refuses a run of other pose selections than the baseline's (a rate of one selection is
// no baseline for another's).
void CheckComparable(const BenchFacts& baseline, const std::string& file,
                     const std::string& protocol_name, int physics_version,
                     bool function_v1 = false,
                     const std::vector<std::string>& selections = {"raw"});

struct BenchOptions {
  double alpha = 0.05;           // family-wise false-alarm rate of the rate tests (Holm)
  double iou_tolerance = 0.02;   // allowed absolute change of an affordance's map IoU
  double speed_tolerance = 1.5;  // allowed slow-down of a cost ratio (now / baseline)
  int max_listed = 10;           // differing trials listed
};

struct BenchVerdict {
  bool bit_identical = false;
  bool digest_expected = false;       // same fingerprint and model: bit-identical replay expected
  std::vector<std::string> failures;  // one line each; empty = pass
  std::string text;                   // the whole printed comparison
};
BenchVerdict CompareBench(const BenchFacts& baseline, const BenchFacts& now,
                          const BenchOptions& options);

}  // namespace affordbench::metrics
