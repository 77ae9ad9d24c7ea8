// RunScenario: the stages of stages.h in order.
#include "affordbench/runner/runner.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/stats.h"
#include "affordbench/engine/engine.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/report.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/report_files.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/trial.h"

namespace affordbench::runner {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double Ratio(double numerator, double denominator) {
  return numerator > 0 && denominator > 0 ? numerator / denominator : 0.0;
}

// The calibrated speed figures (runner.h) from the interleaved measurements.
void FillSpeedRatios(const Detections& detections, const TrialTimings& timings,
                     RunSummary& summary) {
  summary.matmul_calibration_ms = Median(detections.calibration_wall_ms);
  summary.detect_cpu_cost_ratio =
      Ratio(Median(detections.detect_cpu_ms), Median(detections.calibration_cpu_ms));
  summary.bullet_calibration_ms = 1e3 * Median(timings.calibration_wall_s);
  summary.trial_cost_ratio =
      Ratio(Median(timings.trial_wall_s), Median(timings.calibration_wall_s));
  summary.trial_cpu_cost_ratio =
      Ratio(Median(timings.trial_cpu_s), Median(timings.calibration_cpu_s));
  summary.detect_cost_ratio = Ratio(summary.detect_ms_median, summary.matmul_calibration_ms);
  nlohmann::json performance =
      nlohmann::json{{"trials_measured", timings.trial_wall_s.size()},
                     {"trials_per_s", summary.trials_per_s},
                     {"detect_ms", summary.detect_ms_median},
                     {"bullet_calibration_ms", summary.bullet_calibration_ms},
                     {"matmul_calibration_ms", summary.matmul_calibration_ms},
                     {"trial_cost_ratio", summary.trial_cost_ratio},
                     {"trial_cpu_cost_ratio", summary.trial_cpu_cost_ratio},
                     {"detect_cost_ratio", summary.detect_cost_ratio},
                     {"detect_cpu_cost_ratio", summary.detect_cpu_cost_ratio}};
  // Runs with several selections: each one's median detection time per object (this call's).
  for (const auto& [selection, ms] : summary.detect_ms_by_selection) {
    performance["detect_ms_by_selection"][selection] = ms;
  }
  summary.performance_json = performance.dump();
}

// A scenario's evaluator selection needs a checkpoint with a grasp evaluator (checked before
// the store is touched).
void RequireSelectionsOf(const Scenario& scenario, const engine::Model& model) {
  for (const std::string& selection : scenario.sampler.select) {
    if (engine::ParseSelection(selection) == engine::Selection::kEvaluator &&
        !model.has_evaluator()) {
      throw InputError(scenario.source, "sampler.select",
                       "selection 'evaluator' needs a checkpoint with a grasp evaluator; " +
                           scenario.model +
                           " has none (select raw, or use a checkpoint trained with one)");
    }
  }
}

}  // namespace

std::vector<int> StaticShardObjects(int object_count, int index, int count) {
  std::vector<int> positions;
  for (int p = 0; p < object_count; ++p) {
    if (p % count == index) positions.push_back(p);
  }
  return positions;
}

namespace {

// Appends the measurements of one batch of objects to the run's.
void AppendDetections(Detections& total, const Detections& part) {
  auto append = [](std::vector<double>& to, const std::vector<double>& from) {
    to.insert(to.end(), from.begin(), from.end());
  };
  append(total.detect_ms, part.detect_ms);
  append(total.detect_cpu_ms, part.detect_cpu_ms);
  append(total.calibration_wall_ms, part.calibration_wall_ms);
  append(total.calibration_cpu_ms, part.calibration_cpu_ms);
  total.detect_selection.insert(total.detect_selection.end(), part.detect_selection.begin(),
                                part.detect_selection.end());
}

// A store that already holds the run must hold the same shard (or, for a whole run, none).
void CheckShardOfStore(const metrics::ResultsStore& store, int64_t run_id,
                       const std::optional<metrics::ShardInfo>& shard) {
  const std::optional<metrics::ShardInfo> stored = store.LoadRunShard(run_id);
  auto name = [](const std::optional<metrics::ShardInfo>& s) {
    return s ? s->scheme + " shard " + std::to_string(s->index) + "/" + std::to_string(s->count)
             : std::string("a whole run");
  };
  if (stored) {
    if (shard && stored->scheme == shard->scheme && stored->index == shard->index &&
        stored->count == shard->count && stored->plan_objects == shard->plan_objects) {
      return;
    }
  } else if (!shard || (store.TrialCount(run_id) == 0 && store.LoadObjectChecks(run_id).empty())) {
    return;  // a whole run, or nothing of the run stored yet
  }
  throw InputError(store.path(), "run_shard",
                   "holds " + name(stored) + " of this run; this is " + name(shard) +
                       "; resume it with the same --shard (or mpirun -np), or use another --out");
}

}  // namespace

RunSummary RunScenario(const Scenario& scenario, const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  RunSummary summary;
  summary.out_dir = options.out_dir.empty() ? scenario.out_dir : options.out_dir;
  summary.store_path =
      options.store_path.empty() ? summary.out_dir + "/results.sqlite" : options.store_path;
  summary.shard = options.shard;
  int threads = options.threads >= 0 ? options.threads : scenario.threads;
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));

  // Everything that can fail on bad input happens before the store is touched (for a dynamic
  // hand-out, an object's own mesh is read when it is handed out).
  const std::string scenario_text = ReadFileOrThrow(scenario.source);
  const std::string checkpoint_bytes = ReadFileOrThrow(scenario.model);
  const std::shared_ptr<const GripperModel> gripper =
      GripperModel::Load(GripperModel::DefaultUrdfPath());
  const std::vector<std::string> object_ids = PlanObjectIds(scenario);
  auto materialize = [&](const std::vector<int>* only) {
    std::vector<RunObject> objects = MaterializeObjects(scenario, threads, only);
    summary.objects += static_cast<long>(objects.size());
    summary.objects_with_warnings += ReportObjectChecks(scenario, objects, false);
    MakeClouds(objects);
    return ExpandViews(std::move(objects));  // one object per (object, view)
  };
  std::vector<RunObject> first_objects;  // all objects, or the static shard's
  std::vector<int> static_shard;
  if (options.shard && !options.next_object) {
    static_shard = StaticShardObjects(static_cast<int>(object_ids.size()), options.shard->index,
                                      options.shard->count);
  }
  if (!options.next_object) first_objects = materialize(options.shard ? &static_shard : nullptr);
  // Detection runs on one LibTorch thread whatever `threads` is: a run's batches are small
  // (tens of poses), so OpenMP's second thread buys little on an idle machine and costs 10-100x
  // on a busy one (spin barriers; measured: quickstart median detect 29 s at 2 threads under
  // load vs 1.8 s at 1), and the poses (float reduction order) then never depend on `threads`.
  engine::SetNumThreads(1);
  const std::shared_ptr<engine::Model> model = engine::Model::Load(scenario.model);
  RequireSelectionsOf(scenario, *model);

  const metrics::RunInfo info = MakeRunInfo(scenario, scenario_text, checkpoint_bytes);
  const OpenedRun run = OpenRunStore(summary.store_path, info, options.resume);
  metrics::ResultsStore& store = *run.store;
  CheckShardOfStore(store, run.run_id, options.shard);
  if (options.shard) store.PutRunShard(run.run_id, *options.shard);
  metrics::RunReplayInfo replay;
  replay.gripper_hash = GripperHash(*gripper);
  replay.protocol_name = scenario.protocol.name;
  replay.physics_version = kPhysicsVersion;
  replay.fingerprint_json = summary.fingerprint_json = MachineFingerprintJson(info.bullet_version);
  replay.performance_json = "{}";
  store.PutRunReplay(run.run_id, replay);  // the digest once the run is complete

  // The stages for a batch of objects (all of them in a whole run).
  Detections detections;
  TrialTimings timings;
  double trial_seconds = 0;
  auto run_objects = [&](const std::vector<RunObject>& objects) {
    const QueryPlan plan = PlanQueries(scenario, objects);
    summary.pairs_skipped += plan.skipped;
    std::vector<std::map<std::string, int>> gt_of_text(objects.size());
    for (const QueryPair& pair : plan.pairs) {
      gt_of_text[pair.object][scenario.queries[pair.query].text] = pair.gt_affordance;
    }
    for (size_t o = 0; o < objects.size(); ++o) {
      const RunObject& object = objects[o];
      store.PutObjectCheck(run.run_id, ObjectCheckRecordOf(object));
      store.PutObjectAssetHash(run.run_id, object.id, object.asset_hash);
      if (!object.view.full) {
        store.PutObjectView(run.run_id, ObjectViewRecordOf(object, gt_of_text[o]));
      }
    }
    std::set<MapKey> stored;  // ground-truth poses are the same for every selection
    for (const auto& map : store.LoadAffordanceMaps(run.run_id)) {
      stored.insert({map.object_id, map.text});
    }
    const PosesByPair ground_truth = VerifyGroundTruthPoses(scenario, objects, plan, *gripper,
                                                            stored, threads, options.progress);
    // Predicted maps and poses are stored before any trial runs: a resumed run trials them.
    const Detections part = DetectAffordances(*model, scenario, objects, plan, ground_truth, store,
                                              run.run_id, options.progress, gripper.get());
    AppendDetections(detections, part);
    const std::vector<TrialJob> jobs =
        PlanTrials(scenario, objects, plan, part.maps, run.run_id, store.DoneTrialKeys(run.run_id));
    const auto trials_start = std::chrono::steady_clock::now();
    RunTrials(
        *gripper, scenario.protocol, objects, jobs, run.run_id, threads,
        [&store](const metrics::TrialRecord& record) { store.InsertTrial(record); },
        options.progress, &timings);
    trial_seconds += SecondsSince(trials_start);
    summary.trials_run_now += static_cast<long>(jobs.size());
    if (!options.shard) return;
    // The shard's objects are finished: every sampled pose of every pair is stored.
    std::vector<std::string> done_ids;
    for (int o = 0; o < static_cast<int>(objects.size()); ++o) {
      int64_t trials = 0;
      for (const QueryPair& pair : plan.pairs) {
        if (pair.object != o) continue;
        for (const std::string& selection : scenario.sampler.select) {
          trials += static_cast<int64_t>(
              part.maps.at({objects[o].id, scenario.queries[pair.query].text, selection})
                  .predicted_poses.size());
        }
      }
      store.PutShardObjectDone(run.run_id, objects[o].id, trials);
      done_ids.push_back(objects[o].id);
    }
    if (options.on_objects_done) options.on_objects_done(store, run.run_id, done_ids);
  };
  if (!options.next_object) {
    run_objects(first_objects);
  } else {
    for (int position = options.next_object(); position >= 0; position = options.next_object()) {
      const std::vector<int> only = {position};
      run_objects(materialize(&only));
    }
  }
  summary.detect_ms_median = Median(detections.detect_ms);
  if (scenario.sampler.select.size() > 1) {
    for (const std::string& selection : scenario.sampler.select) {
      std::vector<double> ms;
      for (size_t i = 0; i < detections.detect_ms.size(); ++i) {
        if (detections.detect_selection[i] == selection) ms.push_back(detections.detect_ms[i]);
      }
      summary.detect_ms_by_selection.emplace_back(selection, ms.empty() ? 0.0 : Median(ms));
    }
  }
  summary.trials_per_s = trial_seconds > 0 ? summary.trials_run_now / trial_seconds : 0.0;
  summary.trials_total = store.TrialCount(run.run_id);
  FillSpeedRatios(detections, timings, summary);
  replay.performance_json = summary.performance_json;
  replay.run_digest = summary.run_digest =
      metrics::RunDigest(store.LoadTrials(run.run_id), store.LoadAffordanceMaps(run.run_id),
                         store.LoadObjectClouds(run.run_id));
  store.PutRunReplay(run.run_id, replay);
  if (options.shard) {  // the report is the merged run's
    summary.wall_s = SecondsSince(start);
    return summary;
  }

  // The summary table comes from the same computation as the report.
  const metrics::Report report =
      metrics::ComputeReport(metrics::LoadReportInputs(summary.store_path, scenario.name));
  summary.affordances = SummariseRun(report);
  summary.views = SummariseViews(report);
  if (options.report && scenario.report) {
    summary.report_dir = summary.out_dir + "/report";
    WriteRunReport(report, summary.report_dir);
  }
  summary.wall_s = SecondsSince(start);
  return summary;
}

void PrintAffordanceTable(const RunSummary& summary) {
  // The third rate only for a run with function-v1 enabled.
  bool function = false, selections = false;
  for (const AffordanceRow& row : summary.affordances) {
    function |= row.function_trials > 0;
    selections |= row.selection != summary.affordances.front().selection;
  }
  std::printf("\n%-22s %s%-8s %7s  %-22s  %-22s  %s", "affordance", selections ? "select     " : "",
              "kind", "trials", "success [95% CI]", "consistent [95% CI]",
              function ? "functional [95% CI]     " : "");
  std::printf("%s\n", "map IoU");
  auto rate = [](long k, long n, double lo, double hi) {
    char text[64];
    std::snprintf(text, sizeof(text), "%5.1f%% [%4.1f, %5.1f]", 100.0 * k / std::max(1L, n),
                  100 * lo, 100 * hi);
    return std::string(text);
  };
  std::string why;  // why functional tests failed, per affordance
  std::string view_table;
  if (!summary.views.empty()) {
    char line[320];
    std::snprintf(line, sizeof(line), "\n%-28s %7s %7s  %-22s  %-22s  %-8s %-12s %s\n", "view",
                  "objects", "trials", "success [95% CI]", "consistent [95% CI]", "map IoU",
                  "drop (pts)", "seen points");
    view_table += line;
    for (const ViewRow& v : summary.views) {
      char iou[16] = "-", drop[16] = "-", seen[24] = "-";
      if (v.map_iou >= 0) std::snprintf(iou, sizeof(iou), "%5.1f%%", 100 * v.map_iou);
      if (v.has_drop) std::snprintf(drop, sizeof(drop), "%+.1f", 100 * v.success_drop);
      if (v.seen_points_median >= 0) {
        std::snprintf(seen, sizeof(seen), "%.0f", v.seen_points_median);
      }
      const auto pct = [](long k, long n, double lo, double hi) {
        char text[64];
        std::snprintf(text, sizeof(text), "%5.1f%% [%4.1f, %5.1f]", 100.0 * k / std::max(1L, n),
                      100 * lo, 100 * hi);
        return std::string(text);
      };
      std::snprintf(
          line, sizeof(line), "%-28s %7ld %7ld  %-22s  %-22s  %-8s %-12s %s\n", v.view.c_str(),
          v.objects, v.trials, pct(v.successes, v.trials, v.success_lo, v.success_hi).c_str(),
          pct(v.consistent, v.trials, v.consistent_lo, v.consistent_hi).c_str(), iou, drop, seen);
      view_table += line;
    }
  }
  for (const AffordanceRow& row : summary.affordances) {
    const std::string success = rate(row.successes, row.trials, row.success_lo, row.success_hi);
    const std::string consistent =
        rate(row.consistent, row.trials, row.consistent_lo, row.consistent_hi);
    std::string functional;
    if (function) {
      functional = row.function_tested > 0 ? rate(row.functional, row.function_tested,
                                                  row.functional_lo, row.functional_hi)
                                           : std::string("no test");
      char padded[64];
      std::snprintf(padded, sizeof(padded), "%-22s  ", functional.c_str());
      functional = padded;
      if (row.function_tested > 0 && row.functional < row.function_tested) {
        why += "  " + row.text + (selections ? " (" + row.selection + ")" : "") + ":";
        for (const auto& [verdict, count] : row.functional_outcomes) {
          if (verdict != "pass" && count > 0) why += " " + verdict + " " + std::to_string(count);
        }
        why += "\n";
      }
    }
    char iou[16] = "-";
    if (row.map_iou >= 0) std::snprintf(iou, sizeof(iou), "%5.1f%%", 100 * row.map_iou);
    char selection[32] = "";
    if (selections) std::snprintf(selection, sizeof(selection), "%-10s ", row.selection.c_str());
    std::printf("%-22s %s%-8s %7ld  %-22s  %-22s  %s%s\n", row.text.c_str(), selection,
                row.kind.c_str(), row.trials, success.c_str(), consistent.c_str(),
                functional.c_str(), iou);
  }
  if (!why.empty()) {
    std::printf(
        "\nfunctional tests failed (function-v1; not_tested = the grasp failed first or no "
        "ground-truth region):\n%s",
        why.c_str());
  }
  std::printf("%s", view_table.c_str());
  std::printf("\n%ld trials (%ld run now, %.1f trials/s), median detect %.0f ms, %.1f s in total\n",
              summary.trials_total, summary.trials_run_now, summary.trials_per_s,
              summary.detect_ms_median, summary.wall_s);
  if (!summary.detect_ms_by_selection.empty()) {
    std::printf("median detect per object and selection:");
    for (const auto& [selection, ms] : summary.detect_ms_by_selection) {
      std::printf(" %s %.0f ms", selection.c_str(), ms);
    }
    std::printf("\n");
  }
  if (summary.objects_with_warnings > 0) {
    std::printf(
        "%ld of %ld objects had warnings (listed above and in the report's warnings "
        "section)\n",
        summary.objects_with_warnings, summary.objects);
  }
  if (summary.pairs_skipped > 0) {
    std::printf("%ld (object, query) pairs skipped: the object has no such labelled affordance\n",
                summary.pairs_skipped);
  }
  if (!summary.run_digest.empty()) std::printf("run digest: %s\n", summary.run_digest.c_str());
  if (!summary.store_path.empty()) std::printf("results: %s\n", summary.store_path.c_str());
  if (!summary.report_dir.empty()) {
    std::printf("report:  %s/report.html\n", summary.report_dir.c_str());
  }
}

}  // namespace affordbench::runner
