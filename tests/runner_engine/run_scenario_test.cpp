// Specs of the stages that need the engine (affordbench_runner): DetectAffordances, and
// RunScenario as the sequence of all stages, on a tiny untrained model (the poses are noise;
// what is specified is what gets detected, stored, trialled and resumed).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <tuple>

#include "affordbench/core/error.h"
#include "affordbench/engine/engine.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/runner.h"
#include "runner/runner_fixtures.h"

namespace affordbench::runner {
namespace {

using testing::TempDir;

std::shared_ptr<engine::Model> TinyModel() {
  static const auto model = [] {
    engine::ModelConfig config = engine::TinyConfig();
    config.diffusion_steps = 20;
    return engine::Model::Create(config, engine::MakeWordNetTextEncoder(256), 5);
  }();
  return model;
}

// A scenario file written to `dir` (RunScenario reads its text for the run's hash).
Scenario WriteScenario(const TempDir& dir, const std::string& model_path,
                       const std::string& extra = "") {
  const std::string yaml = "name: tiny\nseed: 3\nmodel: " + model_path +
                           "\nobjects:\n  - generated: {category: mug, count: 2, seed: 9}\n"
                           "queries: [grasp, pour, cut]\nposes_per_query: 3\n"
                           "sampler: {name: ddim, steps: 5}\n" +
                           extra;
  std::ofstream(dir / "tiny.yaml") << yaml;
  return LoadScenario(dir / "tiny.yaml");
}

TEST(DetectAffordances, StoresEveryPlannedMapOnceAndReusesThemOnResume) {
  TempDir dir;
  TinyModel()->Save(dir / "tiny.abck");
  const Scenario s = WriteScenario(dir, dir / "tiny.abck");
  std::vector<RunObject> objects = MaterializeObjects(s);
  MakeClouds(objects);
  const QueryPlan plan = PlanQueries(s, objects);
  ASSERT_EQ(plan.pairs.size(), 4u);  // 2 mugs x {grasp, pour}; mugs have no "cut"
  const OpenedRun run = OpenRunStore(dir / "results.sqlite", MakeRunInfo(s, "a", "b"), false);
  const Detections first =
      DetectAffordances(*TinyModel(), s, objects, plan, {}, *run.store, run.run_id, false);
  EXPECT_EQ(first.detect_ms.size(), 2u);  // one engine call per object
  ASSERT_EQ(first.maps.size(), 4u);
  for (const auto& [key, map] : first.maps) {
    EXPECT_EQ(map.predicted_poses.size(), 3u) << key.object_id << " " << key.text;
    EXPECT_EQ(map.predicted.size(), static_cast<size_t>(kCloudPoints));
    EXPECT_EQ(map.gt_region.size(), static_cast<size_t>(kCloudPoints));
    EXPECT_EQ(map.kind, key.text == "pour" ? metrics::AffordanceKind::kFunction
                                           : metrics::AffordanceKind::kGrasp);
  }
  EXPECT_EQ(run.store->LoadAffordanceMaps(run.run_id).size(), 4u);
  EXPECT_EQ(run.store->LoadObjectClouds(run.run_id).size(), 2u);

  const Detections again =
      DetectAffordances(*TinyModel(), s, objects, plan, {}, *run.store, run.run_id, false);
  EXPECT_TRUE(again.detect_ms.empty());  // nothing left to detect
  ASSERT_EQ(again.maps.size(), 4u);
  for (const auto& [key, map] : first.maps) {
    EXPECT_EQ(again.maps.at(key).predicted_poses, map.predicted_poses);
  }
}

TEST(RunScenario, RunsEveryStageAndAResumedRunOnlyReportsWhatIsStored) {
  TempDir dir;
  TinyModel()->Save(dir / "tiny.abck");
  const Scenario s = WriteScenario(dir, dir / "tiny.abck");
  RunOptions options;
  options.out_dir = dir / "out";
  options.threads = 2;
  options.progress = false;
  const RunSummary first = RunScenario(s, options);
  EXPECT_EQ(first.trials_total, 12);  // 4 pairs x 3 poses
  EXPECT_EQ(first.trials_run_now, 12);
  EXPECT_EQ(first.pairs_skipped, 2);
  ASSERT_EQ(first.affordances.size(), 2u);
  EXPECT_EQ(first.affordances[0].text, "grasp");
  EXPECT_EQ(first.affordances[0].trials, 6);
  EXPECT_TRUE(std::filesystem::exists(dir / "out/report/report.html"));
  EXPECT_EQ(first.store_path, dir / "out/results.sqlite");

  options.resume = true;
  const RunSummary resumed = RunScenario(s, options);
  EXPECT_EQ(resumed.trials_total, 12);
  EXPECT_EQ(resumed.trials_run_now, 0);
  EXPECT_EQ(resumed.affordances[1].successes, first.affordances[1].successes);
}

TEST(RunScenario, WithFunctionV1TheRunStoresAndReportsEveryTrialsFunctionalTest) {
  TempDir dir;
  TinyModel()->Save(dir / "tiny.abck");
  const Scenario s =
      WriteScenario(dir, dir / "tiny.abck", "protocol: {function: {enabled: true}}\n");
  ASSERT_TRUE(s.protocol.function.enabled);
  RunOptions options;
  options.out_dir = dir / "out";
  options.threads = 2;
  options.progress = false;
  const RunSummary summary = RunScenario(s, options);
  EXPECT_EQ(summary.trials_total, 12);
  ASSERT_EQ(summary.affordances.size(), 2u);
  for (const AffordanceRow& row : summary.affordances) {
    EXPECT_EQ(row.function_trials, row.trials) << row.text;
    EXPECT_EQ(row.function_tested, row.trials) << row.text;  // grasp-type and pour both have one
    EXPECT_LE(row.functional, row.successes) << row.text;
    long verdicts = 0;
    for (const auto& [verdict, count] : row.functional_outcomes) verdicts += count;
    EXPECT_EQ(verdicts, row.trials) << row.text;
  }
  const metrics::ResultsStore store(summary.store_path, metrics::ResultsStore::Mode::kReadOnly);
  for (const metrics::TrialRecord& t : store.LoadTrials(store.FindRun("tiny").id)) {
    EXPECT_EQ(t.function_test, t.key.affordance == "pour" ? "pour" : "grasp-type");
    if (!t.success()) {
      EXPECT_EQ(t.functional_outcome, metrics::kFunctionalNotTested);
    }
  }
  std::ifstream json(dir / "out/report/report.json");
  const std::string text((std::istreambuf_iterator<char>(json)), {});
  EXPECT_NE(text.find("\"functional_success_rate\""), std::string::npos);
}

TEST(RunScenario, AViewSweepStoresEachViewPerObjectAndQueryAndReportsPerView) {
  TempDir dir;
  TinyModel()->Save(dir / "tiny.abck");
  const Scenario s = WriteScenario(
      dir, dir / "tiny.abck",
      "ground_truth_candidates: 4\n"
      "view: [full, {azimuth_deg: 45, elevation_deg: 30, distance_m: 0.5, noise: true}]\n");
  RunOptions options;
  options.out_dir = dir / "out";
  options.threads = 2;
  options.progress = false;
  const RunSummary summary = RunScenario(s, options);
  EXPECT_EQ(summary.objects, 2);        // scenario objects, before the views
  EXPECT_EQ(summary.trials_total, 24);  // 2 mugs x 2 views x {grasp, pour} x 3 poses
  ASSERT_EQ(summary.views.size(), 2u);
  EXPECT_EQ(summary.views[0].view, "full");
  EXPECT_EQ(summary.views[1].view, "d435_az45_el30_d0.5_noise");
  EXPECT_EQ(summary.views[0].trials, 12);
  EXPECT_EQ(summary.views[1].trials, 12);
  EXPECT_EQ(summary.views[1].objects, 2);
  EXPECT_TRUE(summary.views[1].has_drop);
  EXPECT_GT(summary.views[1].seen_points_median, 500);
  const metrics::ResultsStore store(summary.store_path, metrics::ResultsStore::Mode::kReadOnly);
  const int64_t run = store.FindRun("tiny").id;
  const std::vector<metrics::ObjectViewRecord> views = store.LoadObjectViews(run);
  ASSERT_EQ(views.size(), 2u);                        // one per mug's partial view
  EXPECT_EQ(store.LoadObjectChecks(run).size(), 4u);  // one per run object (shards count them)
  std::map<std::string, std::vector<Pose7>> gt_poses;
  for (const auto& m : store.LoadAffordanceMaps(run))
    gt_poses[m.object_id + "/" + m.text] = m.gt_poses;
  for (const metrics::ObjectViewRecord& v : views) {
    EXPECT_EQ(v.object_id, v.base_object_id + "@d435_az45_el30_d0.5_noise");
    EXPECT_EQ(v.gt_points.size(), static_cast<size_t>(kCloudPoints));
    ASSERT_EQ(v.gt_labels.size(), 2u);  // the planned texts: grasp, pour
    EXPECT_EQ(v.gt_labels[0].text, "grasp");
    EXPECT_EQ(v.gt_labels[1].text, "pour");
    // The ground-truth poses are the object's, whatever the view.
    EXPECT_EQ(gt_poses[v.object_id + "/grasp"], gt_poses[v.base_object_id + "/grasp"]);
  }
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

// A scenario asking for the evaluator selection with a checkpoint that has no grasp evaluator
// is refused before anything is written (exit 2 in the CLI).
TEST(RunScenario, TheEvaluatorSelectionNeedsACheckpointWithAnEvaluator) {
  engine::ModelConfig config = engine::TinyConfig();
  config.diffusion_steps = 20;
  config.evaluator.enabled = false;  // a checkpoint without a grasp evaluator
  const auto model = engine::Model::Create(config, engine::MakeWordNetTextEncoder(256), 5);
  ASSERT_FALSE(model->has_evaluator());
  TempDir dir;
  model->Save(dir / "tiny.abck");
  std::ofstream(dir / "both.yaml") << "name: both\nmodel: " << dir / "tiny.abck"
                                   << "\nobjects: [{generated: {category: mug}}]\n"
                                      "queries: [grasp]\nsampler: {select: [raw, evaluator]}\n";
  const Scenario s = LoadScenario(dir / "both.yaml");
  RunOptions options;
  options.out_dir = dir / "out";
  options.progress = false;
  try {
    RunScenario(s, options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sampler.select: selection 'evaluator' needs a "
                                         "checkpoint with a grasp evaluator"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "out/results.sqlite"));
}

// select: [raw, evaluator] trials both selections on the same objects and queries: raw's maps,
// poses and trials are a raw-only run's (same detection seed), the evaluator's poses carry
// scores and collision flags, every object has a detection time per selection, and the
// report shows both.
TEST(RunScenario, RawAndEvaluatorSelectionsTrialTheSameObjectsAndRawIsARawOnlyRun) {
  if (!TinyModel()->has_evaluator()) {
    GTEST_SKIP() << "the engine's grasp evaluator has not landed (Model::has_evaluator() is "
                    "false): the evaluator selection cannot run yet";
  }
  TempDir dir;
  TinyModel()->Save(dir / "tiny.abck");
  RunOptions options;
  options.threads = 2;
  options.progress = false;
  options.out_dir = dir / "raw";
  const RunSummary raw = RunScenario(WriteScenario(dir, dir / "tiny.abck"), options);
  options.out_dir = dir / "both";
  const Scenario s = [&] {  // the same scenario (name, seed, objects) with both selections
    std::string yaml = Slurp(dir / "tiny.yaml");
    const std::string sampler = "sampler: {name: ddim, steps: 5}\n";
    yaml.replace(yaml.find(sampler), sampler.size(),
                 "sampler: {name: ddim, steps: 5, select: [raw, evaluator], oversample: 2}\n");
    std::ofstream(dir / "both.yaml") << yaml;
    return LoadScenario(dir / "both.yaml");
  }();
  ASSERT_EQ(s.sampler.select.size(), 2u);
  const RunSummary both = RunScenario(s, options);
  EXPECT_EQ(raw.trials_total, 12);
  EXPECT_EQ(both.trials_total, 24);  // every pair's poses under each selection
  EXPECT_NE(both.run_digest, raw.run_digest);
  ASSERT_EQ(both.detect_ms_by_selection.size(), 2u);
  EXPECT_GT(both.detect_ms_by_selection[1].second, 0.0);
  ASSERT_EQ(both.affordances.size(), 4u);  // (grasp, pour) x (raw, evaluator), side by side
  EXPECT_EQ(both.affordances[0].selection, "raw");
  EXPECT_EQ(both.affordances[1].selection, "evaluator");
  EXPECT_EQ(both.affordances[0].text, both.affordances[1].text);

  const metrics::ResultsStore a(raw.store_path, metrics::ResultsStore::Mode::kReadOnly);
  const metrics::ResultsStore b(both.store_path, metrics::ResultsStore::Mode::kReadOnly);
  const int64_t ra = a.FindRun("tiny").id, rb = b.FindRun("tiny").id;
  EXPECT_EQ(b.FindRun("tiny").info.selections, s.sampler.select);
  std::map<std::pair<std::string, std::string>, metrics::AffordanceMapRecord> raw_maps;
  for (auto& m : a.LoadAffordanceMaps(ra)) raw_maps[{m.object_id, m.text}] = m;
  int evaluator_maps = 0;
  for (const metrics::AffordanceMapRecord& m : b.LoadAffordanceMaps(rb)) {
    const metrics::AffordanceMapRecord& r = raw_maps.at({m.object_id, m.text});
    EXPECT_EQ(m.predicted, r.predicted);  // the same map for both selections
    if (m.selection == "raw") {
      EXPECT_EQ(m.predicted_poses, r.predicted_poses);
      EXPECT_TRUE(m.pose_scores.empty());
    } else {
      ++evaluator_maps;
      ASSERT_EQ(m.predicted_poses.size(), 3u);
      ASSERT_EQ(m.pose_scores.size(), 3u);
      ASSERT_EQ(m.pose_collides.size(), 3u);
      EXPECT_EQ(m.candidates, 6);  // poses_per_query x oversample
      for (float score : m.pose_scores) EXPECT_TRUE(score >= 0 && score <= 1);
    }
  }
  EXPECT_EQ(evaluator_maps, 4);
  std::map<std::tuple<std::string, std::string, int>, std::string> raw_outputs;
  for (const auto& t : a.LoadTrials(ra)) {
    raw_outputs[{t.key.object_id, t.key.affordance, t.key.pose_index}] = t.output_digest;
  }
  int raw_trials = 0;
  for (const auto& t : b.LoadTrials(rb)) {
    if (t.key.selection != "raw") continue;
    ++raw_trials;
    EXPECT_EQ(t.output_digest,
              raw_outputs.at({t.key.object_id, t.key.affordance, t.key.pose_index}));
  }
  EXPECT_EQ(raw_trials, 12);
  EXPECT_EQ(b.LoadDetectionTimes(rb).size(), 4u);  // 2 objects x 2 selections
  const std::string report = Slurp(dir / "both/report/report.json");
  EXPECT_NE(report.find("\"selections\""), std::string::npos);
  EXPECT_NE(Slurp(dir / "both/report/summary.md").find("Pose selections side by side"),
            std::string::npos);
}

}  // namespace
}  // namespace affordbench::runner
