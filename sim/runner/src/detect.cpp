// Stage: the engine's affordance maps and poses for every planned pair (affordbench_runner only).
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "affordbench/engine/engine.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/trial.h"

namespace affordbench::runner {

Detections DetectAffordances(const engine::Model& model, const Scenario& scenario,
                             const std::vector<RunObject>& objects, const QueryPlan& plan,
                             const PosesByPair& ground_truth, metrics::ResultsStore& store,
                             int64_t run_id, bool progress) {
  Detections out;
  for (auto& map : store.LoadAffordanceMaps(run_id)) {
    out.maps[{map.object_id, map.text}] = std::move(map);
  }
  ProgressBar bar("detect", objects.size(), "objects", progress);
  for (int o = 0; o < static_cast<int>(objects.size()); ++o) {
    const RunObject& object = objects[o];
    std::vector<const QueryPair*> todo;
    for (const QueryPair& pair : plan.pairs) {
      if (pair.object == o && !out.maps.count({object.id, scenario.queries[pair.query].text})) {
        todo.push_back(&pair);
      }
    }
    if (!todo.empty()) {
      std::vector<std::string> texts;
      for (const QueryPair* pair : todo) texts.push_back(scenario.queries[pair->query].text);
      engine::DetectOptions detect;
      detect.num_poses = scenario.poses_per_query;
      detect.sampler = engine::ParseSampler(scenario.sampler.name);
      detect.steps = scenario.sampler.steps;
      detect.guidance = scenario.sampler.guidance;
      detect.seed = DeriveSeed(scenario.seed, {HashString(object.id)});
      const CalibrationTime calibration = RunMatmulCalibration();  // same thread, same load
      out.calibration_wall_ms.push_back(1e3 * calibration.wall_s);
      out.calibration_cpu_ms.push_back(1e3 * calibration.cpu_s);
      const double cpu_start = ThreadCpuSeconds();
      const engine::Detection detection = model.Detect(object.cloud.points, texts, detect);
      out.detect_cpu_ms.push_back(1e3 * (ThreadCpuSeconds() - cpu_start));
      out.detect_ms.push_back(detection.timing.total);
      store.PutObjectCloud(run_id, {object.id, object.category, object.cloud.points});
      for (size_t t = 0; t < todo.size(); ++t) {
        metrics::AffordanceMapRecord map;
        map.object_id = object.id;
        map.text = texts[t];
        map.predicted = detection.affordance[t].mask;
        map.scores = detection.affordance[t].scores;
        if (todo[t]->gt_affordance >= 0) {
          const AffordanceLabels& gt = object.cloud.affordances[todo[t]->gt_affordance];
          map.kind =
              gt.grasp_type ? metrics::AffordanceKind::kGrasp : metrics::AffordanceKind::kFunction;
          map.gt_region = gt.region;
          map.gt_grasp_region = gt.grasp_region;
        }
        const auto gt_poses = ground_truth.find({object.id, texts[t]});
        if (gt_poses != ground_truth.end()) map.gt_poses = gt_poses->second;
        map.predicted_poses = detection.poses[t];
        store.PutAffordanceMap(run_id, map);
        out.maps[{object.id, texts[t]}] = std::move(map);
      }
    }
    bar.Advance();
  }
  bar.Finish();
  return out;
}

}  // namespace affordbench::runner
