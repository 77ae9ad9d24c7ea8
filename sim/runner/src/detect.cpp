// Stage: the engine's affordance maps and poses for every planned pair (affordbench_runner only).
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "affordbench/engine/engine.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/trial.h"

namespace affordbench::runner {

Detections DetectAffordances(const engine::Model& model, const Scenario& scenario,
                             const std::vector<RunObject>& objects, const QueryPlan& plan,
                             const PosesByPair& ground_truth, metrics::ResultsStore& store,
                             int64_t run_id, bool progress, const GripperModel* gripper) {
  Detections out;
  for (auto& map : store.LoadAffordanceMaps(run_id)) {
    out.maps[{map.object_id, map.text, map.selection}] = std::move(map);
  }
  // The open gripper's collision boxes, for the evaluator's cloud-collision filter.
  std::vector<engine::GripperBoxG> boxes_G;
  if (gripper) {
    for (const auto& [X_GB, size_m] : gripper->CollisionBoxesInG(0.0)) {
      engine::GripperBoxG box;
      box.X_GB = X_GB;
      box.size_m = size_m;
      boxes_G.push_back(box);
    }
  }
  ProgressBar bar("detect", objects.size(), "objects", progress);
  for (int o = 0; o < static_cast<int>(objects.size()); ++o) {
    const RunObject& object = objects[o];
    for (const std::string& selection : scenario.sampler.select) {
      std::vector<const QueryPair*> todo;
      for (const QueryPair& pair : plan.pairs) {
        if (pair.object == o &&
            !out.maps.count({object.id, scenario.queries[pair.query].text, selection})) {
          todo.push_back(&pair);
        }
      }
      if (todo.empty()) continue;
      std::vector<std::string> texts;
      for (const QueryPair* pair : todo) texts.push_back(scenario.queries[pair->query].text);
      engine::DetectOptions detect;
      detect.num_poses = scenario.poses_per_query;
      detect.sampler = engine::ParseSampler(scenario.sampler.name);
      detect.steps = scenario.sampler.steps;
      detect.guidance = scenario.sampler.guidance;
      // The same seed for every selection: raw's poses under [raw, evaluator] are a raw-only
      // run's.
      detect.seed = DeriveSeed(scenario.seed, {HashString(object.id)});
      detect.select = engine::ParseSelection(selection);
      if (detect.select == engine::Selection::kEvaluator) {
        detect.oversample = scenario.sampler.oversample;
        detect.refine_steps = scenario.sampler.refine_steps;
        detect.pool_steps = scenario.sampler.pool_steps;
        detect.pool_guidance = scenario.sampler.pool_guidance;
        detect.gripper_boxes_G = boxes_G;
      }
      const CalibrationTime calibration = RunMatmulCalibration();  // same thread, same load
      out.calibration_wall_ms.push_back(1e3 * calibration.wall_s);
      out.calibration_cpu_ms.push_back(1e3 * calibration.cpu_s);
      const double cpu_start = ThreadCpuSeconds();
      const engine::Detection detection = model.Detect(object.cloud.points, texts, detect);
      const double cpu_ms = 1e3 * (ThreadCpuSeconds() - cpu_start);
      out.detect_cpu_ms.push_back(cpu_ms);
      out.detect_ms.push_back(detection.timing.total);
      out.detect_selection.push_back(selection);
      store.PutObjectCloud(run_id, {object.id, object.category, object.cloud.points});
      // Every selection shows the same map: the first selection's (one backbone).
      const bool first = selection == scenario.sampler.select.front();
      for (size_t t = 0; t < todo.size(); ++t) {
        metrics::AffordanceMapRecord map;
        map.object_id = object.id;
        map.text = texts[t];
        map.selection = selection;
        const auto same = out.maps.find({object.id, texts[t], scenario.sampler.select.front()});
        if (first || same == out.maps.end()) {
          map.predicted = detection.affordance[t].mask;
          map.scores = detection.affordance[t].scores;
        } else {
          map.predicted = same->second.predicted;
          map.scores = same->second.scores;
        }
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
        if (t < detection.pose_scores.size()) map.pose_scores = detection.pose_scores[t];
        if (t < detection.pose_collides.size()) map.pose_collides = detection.pose_collides[t];
        if (t < detection.candidates.size()) map.candidates = detection.candidates[t];
        if (t < detection.collision_dropped.size()) {
          map.collision_dropped = detection.collision_dropped[t];
        }
        store.PutAffordanceMap(run_id, map);
        out.maps[{object.id, texts[t], selection}] = std::move(map);
      }
      store.PutDetectionTime(run_id, {object.id, selection, detection.timing.total, cpu_ms});
    }
    bar.Advance();
  }
  bar.Finish();
  return out;
}

}  // namespace affordbench::runner
