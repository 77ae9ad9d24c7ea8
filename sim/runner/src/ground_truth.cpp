// Stage: ground-truth poses for the labelled objects, by the dataset builder's verification
// (VerifyCandidates) on the run's own instances.
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "affordbench/metrics/grasp_stats.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/grasp_sampler.h"

namespace affordbench::runner {
namespace {

// The surface samples where a ground-truth affordance's antipodal attempts should start: those
// whose nearest cloud point lies in its grasp region (generated objects' clouds are thinned
// from these very samples; a labelled mesh's cloud lies on its surface).
std::vector<uint8_t> GraspRegionSamples(const metrics::CloudIndex& index,
                                        const AffordanceLabels& affordance,
                                        const SurfaceSamples& dense) {
  std::vector<uint8_t> preferred(dense.p_O.size(), 0);
  for (size_t i = 0; i < preferred.size(); ++i) {
    const int nearest = index.Nearest(dense.p_O[i]);
    preferred[i] = nearest >= 0 && affordance.grasp_region[nearest];
  }
  return preferred;
}

// Per ground-truth affordance text of `object`: its verified poses.
std::map<std::string, std::vector<Pose7>> VerifyObject(const RunObject& object,
                                                       const std::set<int>& affordances,
                                                       const GripperModel& gripper,
                                                       const ProtocolParams& protocol,
                                                       int candidates, int threads) {
  const ObjectSolid solid = object.procedural
                                ? ObjectSolid(*object.procedural)
                                : ObjectSolid(object.id, object.category, object.asset.mesh);
  // A generated object's candidates start on the samples its cloud was thinned from (MakeClouds'
  // seed), as the builder's do.
  const SurfaceSamples dense = SampleSurface(solid, kDenseSamples, object.cloud_seed);
  const LabelledCloud& cloud = object.TruthCloud();  // a partial view's: the full cloud
  const metrics::CloudIndex index(cloud.points);
  std::map<std::string, std::vector<Pose7>> poses;
  for (int k : affordances) {
    // Each affordance gets its own candidates, started on its grasp region: a small region (a
    // mug's handle) would otherwise get few of a shared budget.
    const AffordanceLabels& affordance = cloud.affordances[k];
    const std::vector<uint8_t> preferred = GraspRegionSamples(index, affordance, dense);
    const std::vector<GraspCandidate> sampled = SampleAntipodalCandidates(
        solid, dense, gripper, candidates,
        DeriveSeed(object.cloud_seed, {HashString("gt poses"), HashString(affordance.text)}),
        AntipodalOptions{}, nullptr, &preferred);
    const VerifiedCandidates verified =
        VerifyCandidates(sampled, object.asset, cloud, gripper, protocol,
                         DatasetBuildOptions{}.contact_tolerance_m, threads);
    std::vector<Pose7>& out = poses[affordance.text];
    for (int i : verified.affordance_poses.at(affordance.text)) {
      out.push_back(verified.candidates[i].pose);
    }
  }
  return poses;
}

}  // namespace

PosesByPair VerifyGroundTruthPoses(const Scenario& scenario, const std::vector<RunObject>& objects,
                                   const QueryPlan& plan, const GripperModel& gripper,
                                   const std::set<MapKey>& stored, int threads, bool progress) {
  PosesByPair out;
  if (scenario.ground_truth_candidates <= 0) return out;
  // The objects with a pair that has ground truth and is not stored yet.
  std::vector<std::vector<const QueryPair*>> todo(objects.size());
  size_t count = 0;
  for (const QueryPair& pair : plan.pairs) {
    const MapKey key{objects[pair.object].id, scenario.queries[pair.query].text};
    if (pair.gt_affordance < 0 || stored.count(key)) continue;
    count += todo[pair.object].empty();
    todo[pair.object].push_back(&pair);
  }
  ProgressBar bar("ground truth", count, "objects", progress);
  // The views of one object share its ground truth (same asset, full cloud and seeds, so the
  // same poses): verified once per (object, affordances).
  std::map<std::pair<std::string, std::set<int>>, std::map<std::string, std::vector<Pose7>>> done;
  for (size_t o = 0; o < objects.size(); ++o) {
    if (todo[o].empty()) continue;
    const RunObject& object = objects[o];
    std::set<int> affordances;
    for (const QueryPair* pair : todo[o]) affordances.insert(pair->gt_affordance);
    const std::string base = object.base_id.empty() ? object.id : object.base_id;
    auto cached = done.find({base, affordances});
    if (cached == done.end()) {
      cached = done.emplace(std::make_pair(base, affordances),
                            VerifyObject(object, affordances, gripper, scenario.protocol,
                                         scenario.ground_truth_candidates, threads))
                   .first;
    }
    const std::map<std::string, std::vector<Pose7>>& verified = cached->second;
    for (const QueryPair* pair : todo[o]) {
      out[{object.id, scenario.queries[pair->query].text}] =
          verified.at(object.TruthCloud().affordances[pair->gt_affordance].text);
    }
    bar.Advance();
  }
  bar.Finish();
  return out;
}

}  // namespace affordbench::runner
