// The cost of `affordbench merge` (metrics::MergeShardStores) per trial: 4 synthetic shards of
// one run, each object with one map of 2048 points and its trials, every trial with 26 contacts
// (13 per phase: the mean of a real run's trials, scenarios/scaling.yaml). The figure for the
// README's cluster estimate is the time per merged trial (`per_trial_us`).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/merge.h"
#include "affordbench/metrics/store.h"

namespace affordbench::metrics {
namespace {

namespace fs = std::filesystem;
constexpr int kShards = 4;
constexpr int kPosesPerObject = 64;

void WriteShard(const std::string& path, int index, int trials) {
  ResultsStore store(path);
  RunInfo info;
  info.name = "merge-bench";
  info.scenario = "bench.yaml";
  info.scenario_hash = "s";
  info.checkpoint_hash = "c";
  info.protocol = "p";
  const int64_t run = store.OpenRun(info);
  const int objects = trials / kPosesPerObject;
  store.PutRunShard(run, {"static", index, kShards, static_cast<int64_t>(objects * kShards)});
  RunReplayInfo replay;
  replay.performance_json = "{}";
  store.PutRunReplay(run, replay);
  std::vector<TrialRecord> batch;
  for (int o = 0; o < objects; ++o) {
    const std::string id = "obj_" + std::to_string(index) + "_" + std::to_string(o);
    ObjectCheckRecord check;
    check.object_id = id;
    store.PutObjectCheck(run, check);
    ObjectCloudRecord cloud{id, "mug",
                            std::vector<Eigen::Vector3f>(2048, Eigen::Vector3f(1, 2, 3))};
    store.PutObjectCloud(run, cloud);
    AffordanceMapRecord map;
    map.object_id = id;
    map.text = "grasp";
    map.predicted.assign(2048, 1);
    map.scores.assign(2048, 0.5f);
    map.predicted_poses.assign(kPosesPerObject, Pose7{0, 0, 0, 1, 0, 0, 0});
    store.PutAffordanceMap(run, map);
    for (int i = 0; i < kPosesPerObject; ++i) {
      TrialRecord t;
      t.key = {run, id, "grasp", i};
      t.category = "mug";
      t.X_OG = {0, 0, 0, 1, 0.001 * i, 0, 0.1};
      t.outcome = "success";
      for (int k = 0; k < 13; ++k) {
        ContactRecord c;
        c.pad = k % 2;
        c.p_O = Eigen::Vector3d(0.001 * k, 0.002, 0.003);
        c.n_O = Eigen::Vector3d(1, 0, 0);
        c.impulse = 0.1 * k;
        t.contacts_after_close.push_back(c);
        t.contacts_final.push_back(c);
      }
      t.steps = 2000;
      t.input_digest = "i";
      t.output_digest = TrialOutputDigest(t);
      batch.push_back(std::move(t));
    }
    store.PutShardObjectDone(run, id, kPosesPerObject);
  }
  store.InsertTrials(batch);
}

void BM_MergeShards(benchmark::State& state) {
  const int per_shard = static_cast<int>(state.range(0));
  const std::string dir = "/tmp/affordbench-merge-bench-" + std::to_string(getpid());
  fs::create_directories(dir);
  std::vector<std::string> shards;
  for (int k = 0; k < kShards; ++k) {
    shards.push_back(dir + "/s" + std::to_string(k) + ".sqlite");
    WriteShard(shards.back(), k, per_shard);
  }
  for (auto _ : state) {
    fs::remove(dir + "/out.sqlite");
    const MergeResult r = MergeShardStores(shards, dir + "/out.sqlite");
    benchmark::DoNotOptimize(r.trials);
  }
  const double trials = static_cast<double>(per_shard) * kShards;
  state.counters["trials"] = trials;
  state.counters["per_trial_us"] =
      benchmark::Counter(trials * state.iterations() * 1e-6,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["out_MB"] = static_cast<double>(fs::file_size(dir + "/out.sqlite")) / 1e6;
  fs::remove_all(dir);
}
BENCHMARK(BM_MergeShards)->Arg(1024)->Arg(8192)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace
}  // namespace affordbench::metrics

BENCHMARK_MAIN();
