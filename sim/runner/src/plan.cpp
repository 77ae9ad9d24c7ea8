// The plans: which (object, query) pairs get trials, and which trials are still to run.
#include "affordbench/runner/stages.h"

namespace affordbench::runner {

QueryPlan PlanQueries(const Scenario& scenario, const std::vector<RunObject>& objects) {
  QueryPlan plan;
  for (int o = 0; o < static_cast<int>(objects.size()); ++o) {
    for (int q = 0; q < static_cast<int>(scenario.queries.size()); ++q) {
      QueryPair pair{o, q, objects[o].cloud.FindAffordance(scenario.queries[q].ground_truth)};
      if (objects[o].labelled && pair.gt_affordance < 0) {
        ++plan.skipped;  // the object has labels, but not this affordance
        continue;
      }
      plan.pairs.push_back(pair);
    }
  }
  return plan;
}

std::vector<TrialJob> PlanTrials(const Scenario& scenario, const std::vector<RunObject>& objects,
                                 const QueryPlan& plan, const AffordanceMaps& maps, int64_t run_id,
                                 const std::set<metrics::TrialKey>& done) {
  std::vector<TrialJob> jobs;
  for (const QueryPair& pair : plan.pairs) {
    const std::string& id = objects[pair.object].id;
    const std::string& text = scenario.queries[pair.query].text;
    for (const std::string& selection : scenario.sampler.select) {
      const metrics::AffordanceMapRecord& map = maps.at({id, text, selection});
      for (int i = 0; i < static_cast<int>(map.predicted_poses.size()); ++i) {
        if (done.count({run_id, id, text, i, selection})) continue;
        jobs.push_back({pair.object, text, map.kind, i, map.predicted_poses[i],
                        scenario.queries[pair.query].ground_truth, pair.gt_affordance, selection});
      }
    }
  }
  return jobs;
}

}  // namespace affordbench::runner
