#include "affordbench/metrics/bench.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

#include "affordbench/core/error.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/grasp_stats.h"
#include "affordbench/metrics/report.h"
#include "affordbench/metrics/store.h"

namespace affordbench::metrics {
namespace {

using nlohmann::json;

void Appendf(std::string& out, const char* format, ...) __attribute__((format(printf, 2, 3)));
void Appendf(std::string& out, const char* format, ...) {
  char buffer[1024];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof(buffer), format, args);
  va_end(args);
  out += buffer;
}

std::string FingerprintValue(const json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_array()) {
    std::string joined;
    for (const json& v : value) joined += (joined.empty() ? "" : " ") + FingerprintValue(v);
    return joined;
  }
  return value.dump();
}

json ParseOrThrow(const std::string& text, const std::string& file, const std::string& field) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(file, field, std::string("malformed JSON: ") + e.what());
  }
}

BenchPerformance PerformanceFromJson(const json& p) {
  BenchPerformance out;
  out.trials_measured = p.value("trials_measured", int64_t{0});
  out.trials_per_s = p.value("trials_per_s", 0.0);
  out.detect_ms = p.value("detect_ms", 0.0);
  out.bullet_calibration_ms = p.value("bullet_calibration_ms", 0.0);
  out.matmul_calibration_ms = p.value("matmul_calibration_ms", 0.0);
  out.trial_cost_ratio = p.value("trial_cost_ratio", 0.0);
  out.trial_cpu_cost_ratio = p.value("trial_cpu_cost_ratio", 0.0);
  out.detect_cost_ratio = p.value("detect_cost_ratio", 0.0);
  out.detect_cpu_cost_ratio = p.value("detect_cpu_cost_ratio", 0.0);
  return out;
}

using PairKey = std::tuple<std::string, std::string, std::string>;  // (object, query, selection)
using TrialKeyTuple = std::tuple<std::string, std::string, std::string, int>;

std::map<PairKey, int64_t> PairCounts(const BenchFacts& facts) {
  std::map<PairKey, int64_t> counts;
  for (const BenchTrial& t : facts.trials) ++counts[{t.object, t.query, t.selection}];
  return counts;
}

// A text as the comparison names it: raw's bare, another selection's with it ("grasp
// [evaluator]"), so a raw-only run's output is what it was before selections existed.
std::string Label(const std::string& text, const std::string& selection) {
  return selection == kSelectionRaw ? text : text + " [" + selection + "]";
}
std::string PairName(const PairKey& pair) {
  return "(" + std::get<0>(pair) + ", " + Label(std::get<1>(pair), std::get<2>(pair)) + ")";
}

std::string Percent(int64_t k, int64_t n) {
  char text[32];
  std::snprintf(text, sizeof(text), "%lld/%lld %5.1f%%", static_cast<long long>(k),
                static_cast<long long>(n), n > 0 ? 100.0 * k / n : 0.0);
  return text;
}

}  // namespace

BenchFacts LoadBenchFacts(const std::string& store_path, const std::string& run_name) {
  const Report report = ComputeReport(LoadReportInputs(store_path, run_name));
  const ReportInputs& in = report.inputs;
  ResultsStore store(store_path, ResultsStore::Mode::kReadOnly);
  const std::optional<RunReplayInfo> replay = store.LoadRunReplay(in.run.id);
  if (!replay) {
    throw InputError(store_path, "run_replay",
                     "run '" + in.run.info.name +
                         "' has no replay record (a store older than schema version 4): rerun "
                         "it with this affordbench to bench it");
  }
  if (replay->run_digest.empty()) {
    throw InputError(store_path, "run_replay.run_digest",
                     "run '" + in.run.info.name + "' is incomplete (resume it first)");
  }
  BenchFacts facts;
  facts.scenario = in.run.info.name;
  facts.protocol_name = replay->protocol_name;
  facts.physics_version = replay->physics_version;
  facts.function_v1 = report.function_enabled;
  facts.selections = report.selections;
  facts.protocol_digest = Digest().Add(in.run.info.protocol).Hex();
  facts.model_hash = in.run.info.checkpoint_hash;
  facts.gripper_hash = replay->gripper_hash;
  const json fingerprint = ParseOrThrow(replay->fingerprint_json, store_path, "fingerprint_json");
  for (const auto& [key, value] : fingerprint.items())
    facts.fingerprint[key] = FingerprintValue(value);
  facts.performance =
      PerformanceFromJson(ParseOrThrow(replay->performance_json, store_path, "performance_json"));
  facts.object_assets = store.LoadObjectAssetHashes(in.run.id);

  // Every digest from the stored values, checked against the stored one.
  for (const TrialRecord& t : in.trials) {
    const std::string where = "trials[" + t.key.object_id + ", " + t.key.affordance + ", pose " +
                              std::to_string(t.key.pose_index) + "]";
    const auto asset = facts.object_assets.find(t.key.object_id);
    const std::string input =
        TrialInputDigest(asset == facts.object_assets.end() ? "" : asset->second,
                         facts.gripper_hash, in.run.info.protocol, t.X_OG);
    const std::string output = TrialOutputDigest(t);
    if (t.input_digest != input || t.output_digest != output) {
      throw InputError(store_path, where,
                       std::string("stored ") + (t.input_digest != input ? "input" : "output") +
                           " digest does not match the stored values: the store was changed "
                           "after the run or is damaged");
    }
    facts.trials.push_back({t.key.object_id, t.key.affordance, t.key.pose_index, PoseDigest(t.X_OG),
                            input, output, t.outcome, t.key.selection});
  }
  for (const AffordanceMapRecord& m : in.maps)
    facts.maps.push_back({m.object_id, m.text, MapDigest(m), m.selection});
  facts.run_digest = RunDigest(in.trials, in.maps, in.clouds);
  if (facts.run_digest != replay->run_digest) {
    throw InputError(store_path, "run_replay.run_digest",
                     "does not match the stored trials, maps and clouds: the store was changed "
                     "after the run or is damaged");
  }
  for (const SelectionReport& sr : report.by_selection) {
    for (const GroupStats& g : sr.by_affordance) {
      BenchAffordance a;
      a.selection = sr.selection;
      a.text = g.name;
      a.kind = g.kind;
      a.trials = g.trials;
      a.successes = g.success.k;
      a.consistent = g.consistent_success.k;
      a.function_tested = g.functional_success.n;
      a.functional = g.functional_success.k;
      const auto per_text = report.affordance.per_text.find(g.name);
      if (per_text != report.affordance.per_text.end()) a.map_iou = per_text->second.iou;
      facts.affordances.push_back(a);
    }
  }
  return facts;
}

std::string BenchFactsToJson(const BenchFacts& f) {
  json affordances = json::array();
  for (const BenchAffordance& a : f.affordances) {
    const double n = a.trials > 0 ? static_cast<double>(a.trials) : 1.0;
    json row = {{"text", a.text},
                {"selection", a.selection},
                {"kind", a.kind},
                {"trials", a.trials},
                {"successes", a.successes},
                {"consistent", a.consistent},
                {"success_rate", a.successes / n},
                {"consistent_rate", a.consistent / n},
                {"map_iou", a.map_iou ? json(*a.map_iou) : json(nullptr)}};
    if (f.function_v1) {
      row["function_tested"] = a.function_tested;
      row["functional"] = a.functional;
    }
    affordances.push_back(row);
  }
  json maps = json::array();
  for (const BenchMap& m : f.maps) maps.push_back({m.object, m.text, m.digest, m.selection});
  const BenchPerformance& p = f.performance;
  json doc = {{"format", kBaselineFormat},
              {"version", kBaselineVersion},
              {"scenario", f.scenario},
              {"selections", f.selections},
              {"protocol",
               {{"name", f.protocol_name},
                {"physics_version", f.physics_version},
                {"function_v1", f.function_v1},
                {"digest", f.protocol_digest}}},
              {"model_hash", f.model_hash},
              {"gripper_hash", f.gripper_hash},
              {"fingerprint", f.fingerprint},
              {"run_digest", f.run_digest},
              {"objects", f.object_assets},
              {"affordances", affordances},
              {"performance",
               {{"trials_measured", p.trials_measured},
                {"trials_per_s", p.trials_per_s},
                {"detect_ms", p.detect_ms},
                {"bullet_calibration_ms", p.bullet_calibration_ms},
                {"matmul_calibration_ms", p.matmul_calibration_ms},
                {"trial_cost_ratio", p.trial_cost_ratio},
                {"trial_cpu_cost_ratio", p.trial_cpu_cost_ratio},
                {"detect_cost_ratio", p.detect_cost_ratio},
                {"detect_cpu_cost_ratio", p.detect_cpu_cost_ratio}}},
              {"maps", maps}};
  // One line per trial keeps the file readable and its diffs small.
  std::string text = doc.dump(2);
  text.erase(text.find_last_of('}'));
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  text +=
      ",\n  \"trials_columns\": [\"object\", \"query\", \"pose_index\", \"pose_digest\", "
      "\"input_digest\", \"output_digest\", \"outcome\", \"selection\"],\n  \"trials\": [";
  for (size_t i = 0; i < f.trials.size(); ++i) {
    const BenchTrial& t = f.trials[i];
    text += (i ? ",\n    " : "\n    ") +
            json::array({t.object, t.query, t.pose_index, t.pose_digest, t.input_digest,
                         t.output_digest, t.outcome, t.selection})
                .dump();
  }
  text += "\n  ]\n}\n";
  return text;
}

BenchFacts BenchFactsFromJson(const std::string& text, const std::string& file) {
  const json doc = ParseOrThrow(text, file, "");
  if (!doc.is_object() || doc.value("format", "") != kBaselineFormat) {
    throw InputError(file, "format", std::string("expected \"") + kBaselineFormat + "\"");
  }
  const int version = doc.value("version", 0);
  if (version != kBaselineVersion && version != 2 && version != 3) {
    throw InputError(file, "version",
                     "is " + std::to_string(version) + ", this affordbench reads version " +
                         std::to_string(kBaselineVersion) +
                         " (with replay digests); regenerate it with --update-baseline");
  }
  BenchFacts f;
  std::string field;
  try {
    field = "scenario";
    f.scenario = doc.at("scenario").get<std::string>();
    field = "protocol";
    f.protocol_name = doc.at("protocol").at("name").get<std::string>();
    f.physics_version = doc.at("protocol").at("physics_version").get<int>();
    // Version 2 predates function-v1: its runs had it off.
    f.function_v1 = version >= 3 && doc.at("protocol").at("function_v1").get<bool>();
    f.protocol_digest = doc.at("protocol").at("digest").get<std::string>();
    // Versions 2 and 3 predate pose selections: their runs were raw only.
    field = "selections";
    if (version >= 4) {
      f.selections = doc.at("selections").get<std::vector<std::string>>();
      if (f.selections.empty()) throw InputError(file, field, "expected at least one selection");
    }
    field = "model_hash";
    f.model_hash = doc.at("model_hash").get<std::string>();
    field = "gripper_hash";
    f.gripper_hash = doc.at("gripper_hash").get<std::string>();
    field = "fingerprint";
    f.fingerprint = doc.at("fingerprint").get<std::map<std::string, std::string>>();
    field = "run_digest";
    f.run_digest = doc.at("run_digest").get<std::string>();
    field = "objects";
    f.object_assets = doc.at("objects").get<std::map<std::string, std::string>>();
    field = "affordances";
    for (const json& a : doc.at("affordances")) {
      BenchAffordance row;
      row.text = a.at("text").get<std::string>();
      row.kind = a.at("kind").get<std::string>();
      row.trials = a.at("trials").get<int64_t>();
      row.successes = a.at("successes").get<int64_t>();
      row.consistent = a.at("consistent").get<int64_t>();
      if (version >= 4) row.selection = a.at("selection").get<std::string>();
      if (row.trials < 0 || row.successes < 0 || row.successes > row.trials || row.consistent < 0 ||
          row.consistent > row.successes) {
        throw InputError(file, "affordances." + row.text,
                         "expected 0 <= consistent <= successes <= trials");
      }
      if (f.function_v1) {
        row.function_tested = a.at("function_tested").get<int64_t>();
        row.functional = a.at("functional").get<int64_t>();
        if (row.function_tested < 0 || row.function_tested > row.trials || row.functional < 0 ||
            row.functional > row.function_tested || row.functional > row.successes) {
          throw InputError(file, "affordances." + row.text,
                           "expected 0 <= functional <= successes and functional <= "
                           "function_tested <= trials");
        }
      }
      if (a.at("map_iou").is_number()) row.map_iou = a.at("map_iou").get<double>();
      f.affordances.push_back(row);
    }
    field = "performance";
    f.performance = PerformanceFromJson(doc.at("performance"));
    field = "maps";
    for (const json& m : doc.at("maps")) {
      f.maps.push_back({m.at(0).get<std::string>(), m.at(1).get<std::string>(),
                        m.at(2).get<std::string>(),
                        version >= 4 ? m.at(3).get<std::string>() : std::string(kSelectionRaw)});
    }
    field = "trials";
    for (const json& t : doc.at("trials")) {
      f.trials.push_back({t.at(0).get<std::string>(), t.at(1).get<std::string>(),
                          t.at(2).get<int>(), t.at(3).get<std::string>(),
                          t.at(4).get<std::string>(), t.at(5).get<std::string>(),
                          t.at(6).get<std::string>(),
                          version >= 4 ? t.at(7).get<std::string>() : std::string(kSelectionRaw)});
    }
  } catch (const json::exception& e) {
    throw InputError(file, field, std::string("missing or of the wrong type: ") + e.what());
  }
  return f;
}

void CheckComparable(const BenchFacts& baseline, const std::string& file,
                     const std::string& protocol_name, int physics_version, bool function_v1,
                     const std::vector<std::string>& selections) {
  if (baseline.protocol_name == protocol_name && baseline.physics_version == physics_version) {
    if (baseline.function_v1 == function_v1 && baseline.selections == selections) return;
    if (baseline.function_v1 == function_v1) {
      throw InputError(file, "selections",
                       "recorded with pose selections " + JoinSelections(baseline.selections) +
                           "; this run has " + JoinSelections(selections) +
                           ": rates of one selection are no baseline for another's (use a "
                           "baseline of the same sampler.select, or record a new one with "
                           "--update-baseline)");
    }
    throw InputError(
        file, "protocol.function_v1",
        std::string("recorded with the functional test (function-v1) ") +
            (baseline.function_v1 ? "enabled" : "off") + "; this run has it " +
            (function_v1 ? "enabled" : "off") +
            ": functional success exists on one side only, so the runs are not comparable "
            "(use a baseline made with the same protocol, or record a new one with "
            "--update-baseline)");
  }
  throw InputError(file, "protocol",
                   "recorded with protocol " + baseline.protocol_name + " on physics version " +
                       std::to_string(baseline.physics_version) + "; this run is " + protocol_name +
                       " on physics version " + std::to_string(physics_version) +
                       ": verdicts of different versions are not comparable (record a new "
                       "baseline with --update-baseline)");
}

BenchVerdict CompareBench(const BenchFacts& base, const BenchFacts& now,
                          const BenchOptions& options) {
  BenchVerdict v;
  std::string& out = v.text;
  auto fail = [&v](const std::string& line) { v.failures.push_back(line); };

  // --- which comparison applies ---
  const bool same_model = base.model_hash == now.model_hash;
  std::string machine_changes;
  std::set<std::string> keys;
  for (const auto& [k, value] : base.fingerprint) keys.insert(k);
  for (const auto& [k, value] : now.fingerprint) keys.insert(k);
  for (const std::string& k : keys) {
    const auto a = base.fingerprint.find(k), b = now.fingerprint.find(k);
    const std::string va = a == base.fingerprint.end() ? "-" : a->second;
    const std::string vb = b == now.fingerprint.end() ? "-" : b->second;
    if (va != vb) {
      machine_changes += "\n            " + k + ": \"" + va + "\" -> \"" + vb + "\"";
    }
  }
  v.digest_expected = same_model && machine_changes.empty();
  Appendf(out, "protocol:   %s%s, physics version %d (same as the baseline)\n",
          now.protocol_name.c_str(), now.function_v1 ? " + function-v1" : "", now.physics_version);
  if (same_model) {
    Appendf(out, "model:      same checkpoint (%s)\n", now.model_hash.c_str());
  } else {
    Appendf(out, "model:      changed: %s -> %s\n", base.model_hash.c_str(),
            now.model_hash.c_str());
  }
  if (machine_changes.empty()) {
    Appendf(out, "machine:    same fingerprint (%s; %s)\n",
            now.fingerprint.count("cpu_model") ? now.fingerprint.at("cpu_model").c_str() : "?",
            now.fingerprint.count("openblas_core")
                ? ("OpenBLAS " + now.fingerprint.at("openblas_core")).c_str()
                : "?");
  } else {
    Appendf(out, "machine:    fingerprint differs:%s\n", machine_changes.c_str());
  }
  Appendf(out, "comparison: %s\n",
          v.digest_expected
              ? "same machine and model: bit-identical replay expected"
              : "another machine or model: digests need not match; the statistical checks decide");

  // --- replay digests ---
  v.bit_identical = base.run_digest == now.run_digest;
  if (v.bit_identical) {
    Appendf(out, "replay:     bit-identical (run digest %s: %zu trials, %zu maps)\n",
            now.run_digest.c_str(), now.trials.size(), now.maps.size());
  } else {
    std::map<TrialKeyTuple, const BenchTrial*> now_trials;
    for (const BenchTrial& t : now.trials) {
      now_trials[{t.object, t.query, t.selection, t.pose_index}] = &t;
    }
    // Trials whose outcome changed are listed first: they are what moves the rates.
    std::vector<std::string> listed, listed_same_outcome;
    int differing = 0, outcome_changed = 0;
    for (const BenchTrial& a : base.trials) {
      const auto it = now_trials.find({a.object, a.query, a.selection, a.pose_index});
      if (it == now_trials.end()) continue;  // the structure check reports it
      const BenchTrial& b = *it->second;
      if (a.input_digest == b.input_digest && a.output_digest == b.output_digest) continue;
      ++differing;
      outcome_changed += a.outcome != b.outcome;
      std::vector<std::string>& list = a.outcome != b.outcome ? listed : listed_same_outcome;
      if (static_cast<int>(list.size()) >= options.max_listed) continue;
      std::string what;
      if (a.input_digest != b.input_digest) {
        std::vector<std::string> inputs;
        if (a.pose_digest != b.pose_digest) inputs.push_back("pose bits (the engine's output)");
        const auto asset_a = base.object_assets.find(a.object);
        const auto asset_b = now.object_assets.find(b.object);
        if (asset_a == base.object_assets.end() || asset_b == now.object_assets.end() ||
            asset_a->second != asset_b->second) {
          inputs.push_back("object asset");
        }
        if (base.gripper_hash != now.gripper_hash) inputs.push_back("gripper model");
        if (base.protocol_digest != now.protocol_digest) inputs.push_back("protocol parameters");
        what = "inputs changed (";
        for (size_t i = 0; i < inputs.size(); ++i) what += (i ? ", " : "") + inputs[i];
        what += ")";
      } else {
        what = "same inputs, outputs changed";
      }
      what += a.outcome != b.outcome ? "; outcome " + a.outcome + " -> " + b.outcome
                                     : "; same outcome (" + a.outcome + "), values differ";
      char line[512];
      std::snprintf(line, sizeof(line), "  %s · %s · pose %d: %s", a.object.c_str(),
                    Label(a.query, a.selection).c_str(), a.pose_index, what.c_str());
      list.push_back(line);
    }
    listed.insert(listed.end(), listed_same_outcome.begin(), listed_same_outcome.end());
    listed.resize(std::min<size_t>(listed.size(), options.max_listed));
    std::map<PairKey, std::string> now_maps;
    for (const BenchMap& m : now.maps) now_maps[{m.object, m.text, m.selection}] = m.digest;
    int maps_differing = 0;
    for (const BenchMap& m : base.maps) {
      const auto it = now_maps.find({m.object, m.text, m.selection});
      if (it != now_maps.end() && it->second != m.digest) ++maps_differing;
    }
    Appendf(out,
            "replay:     NOT bit-identical: %d of %zu trials (%d with another outcome) and %d of "
            "%zu maps differ%s\n",
            differing, base.trials.size(), outcome_changed, maps_differing, base.maps.size(),
            listed.empty() ? "" : "; first:");
    for (const std::string& line : listed) out += line + "\n";
    if (v.digest_expected) {
      const bool same_setup = base.protocol_digest == now.protocol_digest &&
                              base.gripper_hash == now.gripper_hash &&
                              base.object_assets == now.object_assets;
      out += same_setup ? "            (same machine, model, protocol, gripper and objects, so the "
                          "build changed the engine or the physics: the statistical checks "
                          "decide)\n"
                        : "            (the protocol parameters, gripper or objects changed: the "
                          "statistical checks decide)\n";
    }
  }

  // --- structure: the pair set and trial counts, exactly ---
  const auto base_pairs = PairCounts(base), now_pairs = PairCounts(now);
  for (const auto& [pair, n] : base_pairs) {
    const auto it = now_pairs.find(pair);
    if (it == now_pairs.end()) {
      fail("pair missing: " + PairName(pair) + " had " + std::to_string(n) +
           " trials in the baseline, none now");
    } else if (it->second != n) {
      fail("trial count differs: " + PairName(pair) + " " + std::to_string(n) +
           " in the baseline, " + std::to_string(it->second) + " now");
    }
  }
  for (const auto& [pair, n] : now_pairs) {
    if (!base_pairs.count(pair)) {
      fail("pair added: " + PairName(pair) + " has " + std::to_string(n) +
           " trials, none in the baseline");
    }
  }
  Appendf(out,
          "structure:  %zu (object, query) pairs, %zu trials in the baseline; %zu, %zu now%s\n",
          base_pairs.size(), base.trials.size(), now_pairs.size(), now.trials.size(),
          v.failures.empty() ? ": identical" : "");

  // --- quality: two-sided Fisher tests, Holm over every (affordance, metric) ---
  struct Test {
    std::string text, metric;
    int64_t k0, n0, k1, n1;
    double p = 1;
  };
  std::vector<Test> tests;
  // Per (affordance, selection): each selection's rates against the baseline's same selection.
  std::map<std::string, const BenchAffordance*> now_rows;
  for (const BenchAffordance& a : now.affordances) now_rows[Label(a.text, a.selection)] = &a;
  for (const BenchAffordance& a : base.affordances) {
    const std::string label = Label(a.text, a.selection);
    const auto it = now_rows.find(label);
    if (it == now_rows.end()) {
      fail("affordance missing: '" + label + "' has no trials now");
      continue;
    }
    const BenchAffordance& b = *it->second;
    tests.push_back({label, "success", a.successes, a.trials, b.successes, b.trials});
    tests.push_back({label, "consistent", a.consistent, a.trials, b.consistent, b.trials});
    if (base.function_v1 && now.function_v1 && (a.function_tested > 0 || b.function_tested > 0)) {
      tests.push_back(
          {label, "functional", a.functional, a.function_tested, b.functional, b.function_tested});
    }
  }
  for (const BenchAffordance& b : now.affordances) {
    bool known = false;
    for (const BenchAffordance& a : base.affordances) {
      known |= Label(a.text, a.selection) == Label(b.text, b.selection);
    }
    if (!known) {
      fail("affordance added: '" + Label(b.text, b.selection) + "' is not in the baseline");
    }
  }
  std::vector<double> p_values;
  for (Test& t : tests) p_values.push_back(t.p = FisherExactTwoSided(t.k0, t.n0, t.k1, t.n1));
  const std::vector<bool> reject = HolmReject(p_values, options.alpha);
  const double strictest = tests.empty() ? options.alpha : options.alpha / tests.size();
  Appendf(out, "\n%-18s %-11s %15s %15s %8s  %-22s %s\n", "affordance", "metric", "baseline", "now",
          "p", "detectable change", "verdict");
  for (size_t i = 0; i < tests.size(); ++i) {
    const Test& t = tests[i];
    const DetectableCounts d = SmallestDetectableChange(t.k0, t.n0, strictest);
    char detectable[64];
    const double rate = t.n0 > 0 ? 100.0 * t.k0 / t.n0 : 0.0;
    std::snprintf(
        detectable, sizeof(detectable), "%s / %s",
        d.k_down >= 0
            ? (std::to_string(static_cast<int>(std::lround(100.0 * d.k_down / t.n0 - rate))) +
               " pp")
                  .c_str()
            : "none",
        d.k_up <= t.n0
            ? ("+" + std::to_string(static_cast<int>(std::lround(100.0 * d.k_up / t.n0 - rate))) +
               " pp")
                  .c_str()
            : "none");
    std::string verdict = "ok";
    if (reject[i]) {
      const bool worse = t.k1 * t.n0 < t.k0 * t.n1;
      verdict = worse ? "WORSE" : "BETTER: update the baseline with --update-baseline if intended";
      char line[256];
      std::snprintf(line, sizeof(line), "%s %s %s: %s -> %s (Fisher p = %.2g, Holm)",
                    t.text.c_str(), t.metric.c_str(), worse ? "worse" : "better",
                    Percent(t.k0, t.n0).c_str(), Percent(t.k1, t.n1).c_str(), t.p);
      fail(std::string(line) +
           (worse ? "" : "; update the baseline with --update-baseline if intended"));
    }
    Appendf(out, "%-18s %-11s %15s %15s %8.3f  %-22s %s\n", t.text.c_str(), t.metric.c_str(),
            Percent(t.k0, t.n0).c_str(), Percent(t.k1, t.n1).c_str(), t.p, detectable,
            verdict.c_str());
  }
  Appendf(out,
          "(Fisher's exact test, two-sided, Holm over %zu tests at a family-wise %.2f; the "
          "detectable change is the smallest a test at %.4f finds with this many trials)\n",
          tests.size(), options.alpha, strictest);
  for (const BenchAffordance& a : base.affordances) {
    // The map is the same for every selection: one IoU check per text.
    if (a.selection != base.affordances.front().selection) continue;
    const auto it = now_rows.find(Label(a.text, a.selection));
    if (it == now_rows.end() || (!a.map_iou && !it->second->map_iou)) continue;
    const std::optional<double> b = it->second->map_iou;
    std::string verdict = "ok";
    if (!a.map_iou || !b) {
      verdict = "CHANGED: defined on one side only";
      fail(a.text + " map IoU defined on one side only");
    } else if (std::fabs(*b - *a.map_iou) > options.iou_tolerance) {
      const bool worse = *b < *a.map_iou;
      verdict = worse ? "WORSE" : "BETTER: update the baseline with --update-baseline if intended";
      char line[200];
      std::snprintf(line, sizeof(line), "%s map IoU %s: %.1f%% -> %.1f%% (tolerance %.1f points)",
                    a.text.c_str(), worse ? "worse" : "better", 100 * *a.map_iou, 100 * *b,
                    100 * options.iou_tolerance);
      fail(std::string(line) +
           (worse ? "" : "; update the baseline with --update-baseline if intended"));
    }
    Appendf(out, "%-18s %-11s %14.1f%% %14.1f%% %8s  %-22s %s\n", a.text.c_str(), "map IoU",
            a.map_iou ? 100 * *a.map_iou : -1.0, b ? 100 * *b : -1.0, "",
            ("+/-" + std::to_string(static_cast<int>(std::lround(100 * options.iou_tolerance))) +
             " pp (tolerance)")
                .c_str(),
            verdict.c_str());
  }

  // --- speed, in calibration units ---
  Appendf(out,
          "\nspeed in calibration units (trial: per Bullet calibration slice; detection: per "
          "matrix-product calibration; tolerance %.2fx):\n",
          options.speed_tolerance);
  struct Speed {
    const char* name;
    double base, now;
    bool gated;
  };
  const BenchPerformance& pb = base.performance;
  const BenchPerformance& pn = now.performance;
  // Gated: the ratios measured stable on a loaded machine (scenarios/README.md: max/min over six
  // ci-smoke runs at load 15 on 2 cores: trial wall 1.14, trial CPU 1.02, detect CPU 1.09).
  // Detection's wall ratio is shown only: one call per object against a 5 ms calibration varied
  // 1.9x there.
  const Speed speeds[] = {
      {"trial cost (wall, trials/s)", pb.trial_cost_ratio, pn.trial_cost_ratio, true},
      {"trial cost (thread CPU)", pb.trial_cpu_cost_ratio, pn.trial_cpu_cost_ratio, true},
      {"detect cost (thread CPU)", pb.detect_cpu_cost_ratio, pn.detect_cpu_cost_ratio, true},
      {"detect cost (wall)", pb.detect_cost_ratio, pn.detect_cost_ratio, false}};
  for (const Speed& s : speeds) {
    if (s.base <= 0 || s.now <= 0 || pn.trials_measured == 0) {
      Appendf(out, "  %-28s not measured in %s\n", s.name,
              s.base <= 0 ? "the baseline" : "this run");
      continue;
    }
    const double factor = s.now / s.base;
    std::string verdict = s.gated ? "ok" : "(not gated)";
    if (s.gated && factor > options.speed_tolerance) {
      verdict = "SLOWER";
      char line[200];
      std::snprintf(line, sizeof(line),
                    "%s slower: %.2f -> %.2f calibration units (x%.2f, "
                    "tolerance %.2fx)",
                    s.name, s.base, s.now, factor, options.speed_tolerance);
      fail(line);
    } else if (s.gated && factor < 1.0 / options.speed_tolerance) {
      verdict = "faster: update the baseline with --update-baseline if intended";
    }
    Appendf(out, "  %-28s %8.2f -> %8.2f (x%.2f): %s\n", s.name, s.base, s.now, factor,
            verdict.c_str());
  }
  Appendf(out,
          "  (raw: %.1f -> %.1f trials/s, detect %.0f -> %.0f ms; Bullet calibration %.2f -> "
          "%.2f ms, matmul calibration %.2f -> %.2f ms)\n",
          pb.trials_per_s, pn.trials_per_s, pb.detect_ms, pn.detect_ms, pb.bullet_calibration_ms,
          pn.bullet_calibration_ms, pb.matmul_calibration_ms, pn.matmul_calibration_ms);
  return v;
}

}  // namespace affordbench::metrics
